"""Linear analysis of the sampled closed loop: Jacobians, structural modes, maps, bad input.

Tolerances:

- the Jacobians equal central finite differences of the nonlinear step to
  ``atol = 1e-6 + rtol = 1e-6`` (relative to each entry): central differences with
  ``h = 1e-6`` have a truncation error ``h^2 |f'''| / 6`` (about 1e-11 here) and a
  round-off error ``eps |f| / h`` (about 1e-10 for ``|f|`` of order 1-30); the margin
  covers the stiffer entries (joint accelerations, ~30 per rad);
- the gear invariant holds as ``|G A - G| <= 1e-12`` (RK4 preserves it to round-off);
- the reduced eigenvalues are those of the full Jacobian minus the structural ones,
  to 1e-9.

Every run is short (t_f <= 1 s) and uses CasADi's virtual machine (no compilation).
"""

import dataclasses

import casadi as ca
import control
import numpy as np
import pytest

from cobot_design.analysis.linear import (
    LinearisedLoop,
    continuous_poles,
    damping_ratio,
    linearise_loop,
)
from cobot_design.analysis.linear_maps import (
    StabilityMap,
    TimingSweep,
    stability_map,
    timing_sweep,
)
from cobot_design.simulation import simulate
from cobot_design.simulation.human import get_human
from cobot_design.simulation.motor import Motor
from cobot_design.simulation.run import prepare
from cobot_design.simulation.sensors import Sensors

#: Short runs with exact sensing: the loop these tests were derived for (the default is
#: the prototype encoders, whose delay states have zero eigenvalues).
SHORT = {"t_f": 1.0, "backend": "vm", "settings": "ideal"}
#: Gains whose joint-2 position gain K12 drives the loop unstable early on the circle.
HIGH = (1000.0, 1000.0, 0.001, 0.001)
LOW = (1000.0, 10.0, 0.001, 0.001)


@pytest.fixture(scope="module")
def lin():
    return linearise_loop("circle", "velocity-ratio", times=[0.0, 0.3, 0.6], **SHORT)


@pytest.fixture(scope="module")
def lin_encoder():
    return linearise_loop(
        "circle", "velocity-ratio", times=[0.4], sensors=Sensors.encoder(16384, 30.0), **SHORT
    )


def _fd_jacobian(fun, x0, h=1e-6):
    cols = []
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = h
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("which", ["ideal", "encoder"])
def test_jacobians_match_finite_differences_of_the_step(which, lin, lin_encoder):
    res = lin if which == "ideal" else lin_encoder
    sensors = None if which == "ideal" else Sensors.encoder(16384, 30.0)
    prep = prepare("circle", "velocity-ratio", sensors=sensors, **SHORT)
    sim = prep.sim
    z0, c_run, _ = prep.initial_vectors(None, get_human("leader"))
    i = res.t.size - 1
    k = int(res.k[i])
    acc = sim.step.mapaccum(k)  # the nominal run, quantised encoders included
    zs, _ = acc(z0, ca.repmat(ca.DM(c_run), 1, k), prep.seq_ref[:k].T)
    zk = np.asarray(zs[:, -1]).ravel()
    c = c_run.copy()
    c[sim.c["resolution"]] = 0.0  # the linearisation's ideal angles (module notes)
    seq = prep.seq_ref[k].copy()

    def f_z(z):
        # the carried curve points follow the progresses (Simulator.carried)
        return np.asarray(sim.step(sim.fill_carried(z, c), c, seq)[0]).ravel()

    def f_u(u):
        s = seq.copy()
        s[sim.seq["noise"]] = u
        return np.asarray(sim.step(zk, c, s)[0]).ravel()

    A_fd = _fd_jacobian(f_z, zk)
    B_fd = _fd_jacobian(f_u, seq[sim.seq["noise"]])
    np.testing.assert_allclose(res.A[i], A_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(res.B[i], B_fd, rtol=1e-6, atol=1e-6)
    assert np.isfinite(res.A).all() and np.isfinite(res.C).all()


def test_operating_point_is_the_simulators_own_state(lin):
    # the packed z0/c and the step reproduce simulate()'s logs (same Function)
    r = simulate("circle", "velocity-ratio", "leader", **SHORT)
    np.testing.assert_allclose(lin.X, r.X[lin.k], rtol=0, atol=1e-12)


def test_structural_modes_are_masked_and_exact(lin):
    names = {s["state"] for s in lin.structural}
    assert {"E[0]", "E[1]", "E[2]", "s_r", "A dq - S w_s"} <= names
    inv = next(s for s in lin.structural if s["state"] == "A dq - S w_s")
    assert inv["eigenvalue"] == 1.0
    # the reduced spectrum is the full one without the structural eigenvalues (t > 0: at
    # rest, t = 0, the full matrix has a defective eigenvalue 1 of high multiplicity,
    # which the eigensolver resolves only to eps^(1/3): one more reason to mask)
    for i in range(1, lin.t.size):
        full = np.sort_complex(np.round(np.linalg.eigvals(lin.A[i]), 9))
        dropped = np.setdiff1d(np.arange(len(lin.state_names)), lin.keep)
        removed = [lin.A[i][j, j] for j in dropped] + [1.0]
        both = np.sort_complex(np.round(np.r_[lin.eigenvalues[i], removed], 9))
        np.testing.assert_allclose(both, full, atol=1e-8)
    # reduced model: orthonormal basis of the constraint-consistent subspace
    assert np.allclose(lin.V.T @ lin.V, np.eye(lin.V.shape[1]), atol=1e-12)
    assert lin.A_r.shape[1] == lin.keep.size - 1


def test_statespace_objects(lin):
    sys = lin.statespace(1)
    assert isinstance(sys, control.StateSpace)
    assert sys.dt == pytest.approx(1e-3)
    assert sys.ninputs == 2 and sys.noutputs == 4 and sys.nstates == lin.A_r.shape[1]
    assert sys.input_labels == ["F_x", "F_y"]
    full = lin.statespace(1, reduced=False)
    assert full.nstates == len(lin.state_names)
    # same input-output behaviour: the masked modes are unobservable or uncontrollable
    w = np.exp(1j * np.array([0.01, 0.3]))
    np.testing.assert_allclose(sys(w), full(w), rtol=1e-7, atol=1e-12)
    with pytest.raises(ValueError, match="point index"):
        lin.statespace(5)


def test_poles_damping_and_summary(lin):
    s = lin.continuous_poles
    assert np.all(np.isfinite(s.real) | (s.real == -np.inf))
    z = np.array([0.9, 0.95 * np.exp(0.1j), 0.0])
    sc = continuous_poles(z, 1e-3)
    np.testing.assert_allclose(np.exp(sc[:2] * 1e-3), z[:2])
    assert sc[2] == -np.inf
    np.testing.assert_allclose(
        damping_ratio(np.array([-1.0, 1j, -1 + 1j])), [1.0, 0.0, 1 / np.sqrt(2)]
    )
    summ = lin.summary()
    assert summ["points"] == 3 and np.isfinite(summ["rho_max"])
    # at rest (t = 0) the controller is gated off: the steering direction is neutral
    assert lin.spectral_radius[0] == pytest.approx(1.0, abs=1e-9)


def test_window_exponents_along_the_path():
    w = linearise_loop("circle", "velocity-ratio", times=[0.3, 0.5], window=0.2, **SHORT)
    assert np.isfinite(w.exponents).all() and w.metadata["window"] == 0.2
    assert np.all(np.diff(w.exponents, axis=1) <= 0)  # sorted decreasingly
    # the sum of the exponents is the mean log-determinant of the Jacobians
    k0, n = int(w.k[0]), 200
    inner = linearise_loop("circle", "velocity-ratio", times=(k0 + np.arange(n)) * 1e-3, **SHORT)
    logdet = np.log(np.abs(np.linalg.det(inner.A_r))).sum() / (n * 1e-3)
    assert w.exponents[0].sum() == pytest.approx(logdet, rel=1e-9, abs=1e-9)
    with pytest.raises(ValueError, match=r"past the end .* latest time with a window is 0.5"):
        linearise_loop("circle", "velocity-ratio", times=[0.9], window=0.5, **SHORT)


def test_default_points_leave_room_for_the_window():
    """Issue 11: ``linearise_loop(..., window=1.0, n_points=30)`` failed on its own points."""
    w = linearise_loop("circle", "velocity-ratio", window=0.4, n_points=3, **SHORT)
    assert w.t[0] == 0.0 and w.t[-1] + 0.4 <= SHORT["t_f"] + 1e-12
    assert np.isfinite(w.exponents).all()
    with pytest.raises(ValueError, match="window = 2.0 s is longer than the run"):
        linearise_loop("circle", "velocity-ratio", window=2.0, n_points=3, **SHORT)


def test_save_load_roundtrip(lin, tmp_path):
    lin.save(tmp_path / "lin")
    back = LinearisedLoop.load(tmp_path / "lin")
    for f in dataclasses.fields(LinearisedLoop):
        a, b = getattr(lin, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
    assert back.structural == lin.structural and back.metadata == lin.metadata


@pytest.fixture(scope="module")
def small_map():
    return stability_map(
        "circle",
        "velocity-ratio",
        names=("K12", "K22"),
        x_values=[LOW[1], HIGH[1]],
        y_values=[0.001],
        t=0.2,
        window=0.2,
        gains=HIGH,
        **SHORT,
    )


def test_map_unstable_grows_in_simulation_and_stable_does_not(small_map):
    # the map: K12 = 10 stable, K12 = 1000 unstable (tens of 1/s)
    assert small_map.stable[0, 0] and small_map.unstable[0, 1]
    assert small_map.growth_rate[0, 1] > 20.0
    motor = Motor(speed_limit=np.inf)  # let an instability show as growth
    bad = simulate("circle", "velocity-ratio", "leader", gains=HIGH, motor=motor, **SHORT)
    good = simulate("circle", "velocity-ratio", "leader", gains=LOW, motor=motor, **SHORT)
    assert np.abs(bad.w_s).max() > 100.0  # grows until the acceleration limit
    assert good.status == "ok" and np.abs(good.w_s).max() < 2.0
    assert good.metrics["max_path_error_mm"] < 5.0


def test_linear_growth_predicts_the_nonlinear_step():
    # a small perturbation along the most amplified direction of the window's transition
    # matrix grows in the nonlinear loop as the product of Jacobians predicts, to 1%
    # (eps = 1e-9: second-order terms and round-off are far below that; the window,
    # 0.15-0.2 s, ends before the motor's acceleration limit engages at 0.29 s, whose
    # kink would make the growth depend on eps)
    from cobot_design.analysis import _linearise as L

    loop = L.prepare_loop(
        "circle", "velocity-ratio", HIGH, "leader", ("force",), ("X",), dict(SHORT)
    )
    sim, k, n = loop.sim, 150, 50
    z = loop.states([k])[0]
    acc = sim.step.mapaccum(n)
    cs = ca.repmat(ca.DM(loop.c), 1, n)

    def run(z0):
        return np.asarray(acc(z0, cs, loop.prep.seq_ref[k : k + n].T)[0])

    Z0 = run(z)
    Zw = np.vstack([z[None], Z0.T[:-1]])
    A, _, C = L.step_jacobians(loop, Zw, np.repeat(loop.c_lin[None], n, 0), np.arange(k, k + n))
    keep, V, _, _ = L.reduce_structure(loop, A, C)
    Phi = np.eye(V.shape[1])
    for Ar in V.T @ A[:, keep][:, :, keep] @ V:
        Phi = Ar @ Phi
    _, sv, Wt = np.linalg.svd(Phi)
    assert sv[0] > 100.0  # the map's unstable pair: strong growth over 0.1 s
    dz = np.zeros(sim.z.size)
    dz[keep] = V @ Wt[0]
    eps = 1e-9
    for sign in (1.0, -1.0):
        Z1 = run(z + sign * eps * dz)
        growth = np.linalg.norm(V.T @ (Z1 - Z0)[keep][:, -1]) / eps
        assert growth == pytest.approx(sv[0], rel=0.01)


def test_map_batch_equals_single_points(small_map):
    one = stability_map(
        "circle",
        "velocity-ratio",
        names=("K12", "K22"),
        x_values=[HIGH[1]],
        y_values=[0.001],
        t=0.2,
        window=0.2,
        gains=HIGH,
        **SHORT,
    )
    np.testing.assert_allclose(one.growth_rate[0, 0], small_map.growth_rate[0, 1], rtol=1e-9)


def test_map_frozen_metric_and_save(small_map, tmp_path):
    fr = stability_map(
        "circle",
        "velocity-ratio",
        names=("K12", "K22"),
        x_values=[LOW[1], HIGH[1]],
        y_values=[0.001],
        t=0.2,
        metric="frozen",
        gains=HIGH,
        **SHORT,
    )
    assert fr.metric == "frozen"
    np.testing.assert_allclose(fr.spectral_radius, np.exp(fr.growth_rate * fr.T_s))
    small_map.save(tmp_path / "m")
    back = StabilityMap.load(tmp_path / "m")
    np.testing.assert_array_equal(back.growth_rate, small_map.growth_rate)
    assert back.names == ("K12", "K22") and back.metric == "window"
    assert back.summary()["stable_fraction"] == 0.5
    np.testing.assert_array_equal(back.boundary(), [HIGH[1]])


def test_timing_sweeps(tmp_path):
    ts = timing_sweep(
        "circle",
        "velocity-ratio",
        parameter="T_s",
        values=[5e-4, 2e-3],
        t=0.3,
        window=0.05,
        t_f=0.5,
        backend="vm",
    )
    assert np.all(np.isfinite(ts.spectral_radius)) and np.all(np.isfinite(ts.exponent))
    np.testing.assert_allclose(ts.T_s, [5e-4, 2e-3])
    mt = timing_sweep(
        "circle",
        "velocity-ratio",
        parameter="motor_tau",
        values=[5e-3, 2e-2],
        t=0.3,
        window=None,
        t_f=0.5,
    )
    assert np.all(np.isnan(mt.exponent)) and np.all(np.isfinite(mt.growth_rate))
    mt.save(tmp_path / "sw")
    back = TimingSweep.load(tmp_path / "sw")
    np.testing.assert_array_equal(back.poles, mt.poles)


def test_a_sample_period_sweep_past_the_motor_time_constant_integrates_finer():
    # notebook 04 swept T_s up to 20 ms against the 10 ms servo and failed: "longer than
    # the motor's time constant"; the sweep now takes the RK4 substeps the motor needs
    ts = timing_sweep(
        "circle", "velocity-ratio", parameter="T_s", values=[2e-2], t=0.3, window=None
    )
    assert np.all(np.isfinite(ts.growth_rate))
    with pytest.raises(ValueError, match="longer than the motor's time constant"):
        timing_sweep(  # an explicit substeps is the user's choice, checked as given
            "circle",
            "velocity-ratio",
            parameter="T_s",
            values=[2e-2],
            t=0.3,
            window=None,
            substeps=1,
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gains": (np.nan, 0.1, 0.005, 0.005)}, "K11"),
        ({"gains": {"K99": 1.0}}, "K99"),
        ({"times": [5.0]}, "t = 5.0"),
        ({"times": [-1.0]}, "within the run"),
        ({"times": [np.inf]}, "finite"),
        ({"controller": "no-such"}, "no-such"),
        ({"inputs": ("torque",)}, "torque"),
        ({"outputs": ("Z",)}, "'Z'"),
        ({"human": "nobody"}, "nobody"),
    ],
)
def test_linearise_bad_input(kwargs, match):
    args = {"controller": "velocity-ratio", **SHORT, **kwargs}
    if "times" not in args:
        args["times"] = [0.1]
    ctrl = args.pop("controller")
    with pytest.raises(ValueError, match=match):
        linearise_loop("circle", ctrl, **args)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x_values": [0.1, np.inf]}, "finite"),
        ({"names": ("K11", "K99")}, "K99"),
        ({"names": ("K11", "K11")}, "two different"),
        ({"t": 50.0}, "within the run"),
        ({"operating_point": "guess"}, "operating_point"),
        ({"metric": "vibes"}, "metric"),
        ({"gains": (1.0, np.inf, 0.1, 0.1)}, "K12"),
    ],
)
def test_map_bad_input(kwargs, match):
    args = {
        "x_values": [0.1],
        "y_values": [0.01],
        "t": 0.1,
        "window": 0.05,
        "t_f": 0.3,
        "backend": "vm",
        **kwargs,
    }
    with pytest.raises(ValueError, match=match):
        stability_map("circle", "velocity-ratio", **args)


def test_sweep_bad_input():
    with pytest.raises(ValueError, match="parameter"):
        timing_sweep(parameter="mass", values=[1.0], t=0.1, t_f=0.3, backend="vm")
    with pytest.raises(ValueError, match="positive"):
        timing_sweep(parameter="T_s", values=[-1e-3], t=0.1, t_f=0.3, backend="vm")


def test_docstring_examples_hold():
    import doctest
    import importlib

    module = importlib.import_module("cobot_design.analysis.linear")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 3 and result.failed == 0


def test_a_diverging_nominal_run_is_a_value_error_naming_the_time():
    # a valid but extreme robot (1 g links, 1e-7 kg m^2) diverges in the sampled loop
    # (simulate reports "diverged at t = 0.0010 s"); linearise_loop went on and failed
    # in numpy.linalg.eigvals: "LinAlgError: Array must not contain infs or NaNs"
    from cobot_design.params import CobotParams

    light = CobotParams(m1=1e-3, m2=1e-3, I1=1e-7, I2=1e-7)
    with pytest.raises(
        ValueError, match=r"nominal run diverges before t = 0\.2\d* s: joint speed"
    ):
        linearise_loop("circle", "velocity-ratio", params=light, n_points=3, t_f=0.5)


def test_stability_map_of_a_diverging_run_is_a_value_error():
    # the same robot: the map's frozen eigenvalues failed in numpy.linalg.eigvals
    # ("LinAlgError: Array must not contain infs or NaNs")
    from cobot_design.params import CobotParams

    light = CobotParams(m1=1e-3, m2=1e-3, I1=1e-7, I2=1e-7)
    with pytest.raises(ValueError, match=r"linearised step at t = 0\.1 s is not finite"):
        stability_map(
            "circle", "velocity-ratio", params=light, t=0.1, x_values=[0.1], y_values=[0.01]
        )
