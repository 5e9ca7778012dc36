"""The gradient method: exact derivatives of the smooth run cost, its bounds, the solver.

Runs are short (0.5-1 s, ideal sensing so no encoder rounding, no motor limit reached)
so the rollout is smooth along the finite-difference steps: there the AD gradient
must equal central differences of the *same* surrogate to their truncation and
round-off error. With a relative step of 1e-4 on each design value the measured
difference is below 1e-6 of the gradient's largest entry (steps of 1e-3 and 1e-5 give
4e-6: truncation, then round-off), so the tolerance is 1e-5 relative to the largest
entry.
"""

import json
import math

import numpy as np
import pytest

from cobot_design.control.registry import get_controller
from cobot_design.simulation import simulate
from cobot_design.tuning import (
    DesignVariable,
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    tune,
)
from cobot_design.tuning import _sensitivity as sens
from cobot_design.tuning.gradient import gradient_method, scenario_gradient, unit_jacobian
from cobot_design.tuning.smooth_cost import SmoothCost, hinge, ramp

CTRL = get_controller("velocity-ratio")
G0 = np.asarray(CTRL.gain_vector(None), dtype=float)
SCEN = Scenario("c", "circle", human="leader", sensing="ideal", t_f=0.5)
VARS = tuple(
    DesignVariable(n, v / 10, v * 10, v) for n, v in zip(CTRL.gain_names, G0, strict=True)
) + (DesignVariable("r_s", 0.006, 0.009, 0.0075, scale="linear", kind="param"),)
X0 = np.r_[G0, 0.0075]
COST = SmoothCost(Requirements())


def _sg(x, mode="forward", scen=SCEN, variables=VARS):
    return scenario_gradient(scen, "velocity-ratio", G0, variables, x, COST, mode)


def test_gradient_equals_central_differences_for_gains_and_a_gear_radius():
    r = _sg(X0)
    assert r["n_done"] == r["n"] == 501
    # The constraint is differenced through its smooth peak (constraint + 0.95): the
    # rounding of the constant offset 0.95, divided by the step, would dominate.
    k = r["w_max"] / Requirements().motor_limit
    value = {"cost": lambda q: q["cost"], "constraint": lambda q: k * q["values"][4]}
    for key, dkey in (("cost", "dcost"), ("constraint", "dconstraint")):
        fd = np.empty(X0.size)
        for i in range(X0.size):
            h = 1e-4 * X0[i]
            xp, xm = X0.copy(), X0.copy()
            xp[i] += h
            xm[i] -= h
            fd[i] = (value[key](_sg(xp)) - value[key](_sg(xm))) / (2 * h)
        scale = np.abs(fd).max()
        assert scale > 0 and np.all(fd != 0)  # every variable, r_s included, acts
        np.testing.assert_allclose(r[dkey], fd, rtol=1e-5, atol=1e-5 * scale)


def test_reverse_mode_equals_forward_mode_and_the_virtual_machine():
    f = _sg(X0, "forward")
    b = _sg(X0, "reverse")
    assert b["cost"] == pytest.approx(f["cost"], rel=1e-13)
    np.testing.assert_allclose(b["dcost"], f["dcost"], rtol=1e-10)
    np.testing.assert_allclose(b["dconstraint"], f["dconstraint"], rtol=1e-10)
    # the compiled forward sensitivities are CasADi's AD of the same rollout
    from cobot_design.tuning.scenario_gradient import _prepared

    prep, z0, c, seq = _prepared(SCEN, "velocity-ratio")
    sim = prep.sim
    idx = tuple(range(sim.c["gains"].start, sim.c["gains"].stop))
    za0 = np.r_[z0, sens.initial_accumulators()]
    n = 200
    za_c, dza_c, done = sens.sensitivity(sim, "forward", idx, 0)(za0, c, seq, COST.temperatures, n)
    za_v, dza_v = sens.vm_value_and_jacobian(sim, idx, za0, c, seq, COST.temperatures, n)
    assert done == n
    np.testing.assert_allclose(za_c, za_v, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dza_c, dza_v, rtol=1e-9, atol=1e-12 * np.abs(dza_v).max())


def test_compiled_reverse_gradient_equals_casadi_reverse_mode_in_the_vm():
    """The cached C library's adjoint sweep is CasADi's reverse-mode AD, to round-off.

    Gains and a parameter (12 would be the same code), two functionals as the method
    seeds them (the cost's accumulators, the constraint's).
    """
    from cobot_design.tuning.scenario_gradient import _prepared

    prep, z0, c, seq = _prepared(SCEN, "velocity-ratio")
    sim = prep.sim
    idx = (
        *range(sim.c["gains"].start, sim.c["gains"].stop),
        sim.c["p"].start + list(prep.model.param_names).index("r_s"),
    )
    za0 = np.r_[z0, sens.initial_accumulators()]
    n = 200
    seeds = np.zeros((za0.size, 2))
    seeds[sim.z.size + np.arange(sens.N_ACC), 0] = 1.0
    seeds[sim.z.size + 5, 1] = 1.0
    R = sens.sensitivity(sim, "reverse", (), 2)
    _, done, tape = R.record(za0, c, seq, COST.temperatures, n)
    got = R.backward(tape, seeds)[list(idx)]
    _, ref = sens.vm_gradient(sim, idx, za0, c, seq, COST.temperatures, n, seeds)
    assert done == n and np.abs(ref).max() > 0
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_straight_through_quantiser_is_the_exact_angle_derivative():
    from cobot_design.tuning.scenario_gradient import _prepared

    # 2^30 counts/rev (6e-9 rad): the quantised run is the exact-angle run to ~1e-8
    scen = Scenario("q", "circle", sensing={"counts_per_rev": 2**30, "cutoff_hz": 30.0}, t_f=0.5)
    prep, z0, c, seq = _prepared(scen, "velocity-ratio")
    sim = prep.sim
    idx = tuple(range(sim.c["gains"].start, sim.c["gains"].stop))
    exact = c.copy()
    exact[sim.c["resolution"]] = 0.0
    F = sens.sensitivity(sim, "forward", idx, 0)
    za0 = np.r_[z0, sens.initial_accumulators()]
    args = (seq, COST.temperatures, prep.n_samples)
    acc = slice(sim.z.size, None)
    _, d_exact, _ = F(za0, exact, *args)
    za_st, d_st, _ = F(za0, c, *args, c_deriv=exact)
    _, d_floor, _ = F(za0, c, *args)
    scale = np.abs(d_exact[acc]).max()
    np.testing.assert_allclose(d_st[acc], d_exact[acc], rtol=1e-4, atol=1e-4 * scale)
    # differentiating floor itself opens the loop: a different, wrong derivative
    assert np.abs(d_floor[acc] - d_exact[acc]).max() > 0.1 * scale


def test_surrogate_components_match_the_simulation_and_bound_its_maxima():
    x = X0.copy()
    x[-1] = 0.0080  # a gear radius other than Table 1's reaches the rollout
    r = _sg(x)
    run = simulate(
        controller="velocity-ratio",
        gains=G0,
        **{**SCEN.simulate_kwargs(), "params": SCEN.robot().__class__(r_s=0.0080)},
    )
    m = run.metrics
    assert not m["end_reached"]  # the metrics cover every sample, as the surrogate does
    v = r["values"]
    assert v[0] == pytest.approx(m["rms_path_error_mm"], rel=1e-10)
    assert v[3] == pytest.approx(m["rms_motor_speed_rad_s"], rel=1e-10)
    n = r["n"]
    # log-sum-exp upper bounds (smooth_cost module notes): max <= smooth <= max + tau ln N
    assert m["max_path_error_mm"] <= v[1] <= m["max_path_error_mm"] + COST.tau_e_mm * math.log(n)
    peak = m["peak_motor_speed_rad_s"] / r["w_max"]
    assert peak <= v[4] <= peak + COST.tau_r * math.log(2 * n)
    assert COST.constraint(v, r["w_max"])[0] >= Requirements().constraint(run)
    # progress at the last sample = the metric's largest progress on this monotone run
    assert v[2] == pytest.approx(m["progress"], rel=1e-9)


def test_hinge_and_ramp_are_c1():
    x = np.array([-1.0, 0.0, 0.005, 0.01, 0.02, 1.0])
    v, d = hinge(x, 0.01)
    np.testing.assert_allclose(v, [0, 0, 0.00125, 0.005, 0.015, 0.995])
    np.testing.assert_allclose(d, [0, 0, 0.5, 1, 1, 1])
    v, d = ramp(np.array([-0.5, 0.0, 0.5, 1.0, 2.0]))
    np.testing.assert_allclose(v, [0, 0, 0.5, 1, 1])
    np.testing.assert_allclose(d, [0, 0, 1.5, 0, 0])


def test_unit_jacobian_is_the_derivative_of_from_unit():
    u = np.array([0.3, 0.6, 0.5, 0.2, 0.7])
    from cobot_design.tuning import from_unit

    x = from_unit(VARS, u)
    fd = np.array(
        [
            (from_unit(VARS, u + 1e-7 * e) - from_unit(VARS, u - 1e-7 * e))[i] / 2e-7
            for i, e in enumerate(np.eye(5))
        ]
    )
    np.testing.assert_allclose(unit_jacobian(VARS, x), fd, rtol=1e-6)


def _problem(aggregate="mean"):
    train = ScenarioSet(
        [
            Scenario("a", "circle", human="leader", sensing="ideal", t_f=1.0),
            Scenario("b", "circle", human="leader", sensing="ideal", t_f=1.0, params={"m1": 0.72}),
        ]
    )
    return TuningProblem(
        "velocity-ratio", VARS[:2], train, requirements=Requirements(aggregate=aggregate)
    )


def test_method_reduces_the_true_objective_within_budget_and_resumes():
    p = _problem()
    seen, state = [], {}
    r = tune(p, "gradient", budget=60, callback=seen.append, state=state)
    assert r.method == "gradient" and r.n_simulations <= 60
    assert r.fun < r.fun0
    assert r.fun == pytest.approx(float(p.evaluate(r.x).objective[0]), rel=1e-12)
    assert [s["iteration"] for s in seen] == list(range(1, r.nit + 1))
    assert {"nfev", "best_fun", "best_x", "iteration", "elapsed_s"} <= set(seen[-1])
    saved = json.loads(json.dumps(state, allow_nan=False))
    assert saved["x"] == r.x.tolist() and saved["iteration"] == r.nit
    r2 = gradient_method(p, 90, state=saved)  # 30 more simulations, from the best point
    assert r2.nit > r.nit and r2.n_simulations <= 90 and r2.fun <= r.fun


@pytest.mark.parametrize("aggregate", ["worst", "cvar"])
def test_epigraph_aggregates_do_not_get_worse(aggregate):
    p = _problem(aggregate)
    r = tune(p, "gradient", budget=40)
    assert r.n_simulations <= 40 and r.fun <= r.fun0 and r.nit >= 2


@pytest.mark.parametrize("aggregate", ["mean", "worst"])
def test_descent_solver_improves_monotonically(aggregate):
    p = _problem(aggregate)
    seen = []
    r = tune(p, "gradient", budget=60, callback=seen.append, options={"solver": "descent"})
    assert r.n_simulations <= 60 and r.fun < r.fun0 and r.message.startswith("descent")
    sur = [s["surrogate"] for s in seen[1:]]  # accepted steps only: strictly decreasing
    assert len(sur) >= 2 and all(b < a for a, b in zip(sur, sur[1:], strict=False))


def test_refusals_name_the_problem():
    p = _problem()
    with pytest.raises(ValueError, match="unknown option.*'speed'"):
        gradient_method(p, 10, speed=2)
    with pytest.raises(ValueError, match="solver must be 'slsqp' or 'descent'"):
        gradient_method(p, 10, solver="newton")
    bad = TuningProblem(
        "velocity-ratio",
        (DesignVariable("L1", 0.3, 0.34, 0.32, scale="linear", kind="param"),),
        p.train,
    )
    with pytest.raises(ValueError, match="'L1'.*link lengths"):
        tune(bad, "gradient", budget=10)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"mode": "central"}, "option mode must be 'auto', 'forward' or 'reverse', got 'central'"),
        ({"step": 0}, r"option step must lie in \(0, 1\], got 0.0"),
        ({"step": 1.5}, r"option step must lie in \(0, 1\], got 1.5"),
        ({"maxiter": 0}, "option maxiter must be >= 1, got 0"),
        ({"tau_e_mm": -1.0}, "tau_e_mm must be positive"),
    ],
)
def test_bad_option_values_are_refused_before_any_run(options, match):
    with pytest.raises(ValueError, match=match):
        gradient_method(_problem(), 10, **options)


def test_a_state_of_another_run_is_refused_and_a_budget_below_one_run_fits_nothing():
    p = _problem()
    with pytest.raises(ValueError, match="resume state belongs to a different problem"):
        gradient_method(p, 10, state={"fingerprint": "another run"})
    r = gradient_method(p, 1)  # one design vector costs 2 (two training scenarios)
    assert (r.nit, r.nfev, r.n_simulations, r.history) == (0, 0, 0, [])
    assert not r.success and r.fun == math.inf and "budget of 1 simulations" in r.message


def test_compiled_sensitivities_are_cached_on_disk(tmp_path, monkeypatch):
    from cobot_design.tuning.scenario_gradient import _prepared

    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path))
    sim = _prepared(SCEN, "velocity-ratio")[0].sim
    idx = (sim.c["gains"].start,)
    monkeypatch.setattr(sens, "_LOADED", {})
    n0 = sens.compile_count()
    a = sens.sensitivity(sim, "forward", idx, 0)
    assert sens.compile_count() == n0 + 1 and a.library.parent == tmp_path
    monkeypatch.setattr(sens, "_LOADED", {})  # a new process: only the disk cache is left
    b = sens.sensitivity(sim, "forward", idx, 0)
    assert b is not a and b.library == a.library
    assert sens.compile_count() == n0 + 1  # loaded, not compiled


def test_auto_mode_follows_the_measured_rule():
    from cobot_design.tuning.gradient import FORWARD_MAX_VARIABLES, auto_mode

    # bench_gradient.py: forward mode cheaper than reverse at 1-2 variables, a tie at 4,
    # far dearer at 12; both cheaper than finite differences at 4 and 12
    assert FORWARD_MAX_VARIABLES == 5
    assert [auto_mode(n) for n in (1, 4, 5, 6, 12)] == ["forward"] * 3 + ["reverse"] * 2
    with pytest.raises(ValueError, match="n_variables must be >= 1"):
        auto_mode(0)


def test_a_full_disk_while_building_the_sensitivities_names_the_library(monkeypatch, tmp_path):
    """'cobot-design tune: error: File too large' named nothing (the soak's RLIMIT_FSIZE)."""
    import errno

    from cobot_design.tuning import _sensitivity as sens

    def full(*args, **kwargs):
        raise OSError(errno.EFBIG, "File too large")  # what write() raises: no file name

    monkeypatch.setattr(sens, "verified_library", full)
    with pytest.raises(OSError) as info:
        sens._verified(b"", "cc", [], tmp_path, "sens_x.so")
    assert info.value.filename == str(tmp_path / "sens_x.so")
    assert info.value.errno == errno.EFBIG


def test_a_run_that_starts_exactly_on_the_path_has_a_finite_gradient():
    # generated:arc:3118 starts with the arm exactly on the path: the derivative of the
    # path error |X - P_h| was 0/0 from the first samples on, NaN for every gain (5 of the
    # shipped example's 36 training scenarios), which made `tune` stop at its profiles
    ctrl = "velocity-ratio-no-omega-startup"
    g0 = np.asarray(get_controller(ctrl).gain_vector(None), dtype=float)
    variables = tuple(
        DesignVariable(n, v / 10, v * 10, v)
        for n, v in zip(get_controller(ctrl).gain_names, g0, strict=True)
    )
    scen = Scenario("a", "generated:arc:3118", human="leader", sensing="ideal", t_f=0.3)
    r = scenario_gradient(scen, ctrl, g0, variables, g0, COST, "forward")
    assert r["n_done"] == r["n"]
    assert np.all(np.isfinite(r["dcost"])) and np.any(r["dcost"] != 0)


def test_option_check_takes_a_refused_scenario_gradient_as_flat_and_counts_it():
    # derivations/smooth_run_cost.md section 10: a blown-up straight-through gradient
    from cobot_design.tuning.gradient import _GradientRun, _parse_options

    problem = TuningProblem(
        "velocity-ratio",
        VARS[:2],
        ScenarioSet([SCEN, Scenario("d", "circle", human="leader", sensing="ideal", t_f=0.5)]),
    )
    with pytest.raises(ValueError, match="option check must be true or false"):
        _parse_options(problem, {"check": "yes"})
    opts = _parse_options(problem, {"check": True})
    run = _GradientRun(problem, 10**6, opts, "threads", None, {}, "fp")
    try:
        assert run.per_grad == 2 * (1 + 2 + 4)  # the gradient and its check's 4 runs
        assert all(t["check"] is True for t in run._tasks(X0[:2]))
        base = {"n": 10, "n_done": 10, "progress": 1.0, "cost": 1.0, "constraint": -0.5}
        res = [
            {**base, "dcost": [5e9, 5e9], "dconstraint": [1e9, 1e9], "informative": False},
            {**base, "dcost": [2.0, -3.0], "dconstraint": [1.0, 0.0], "informative": True},
        ]
        c, dc, g, dg = run._assemble(res, X0[:2])
        assert run.refused == 1
        np.testing.assert_array_equal(c, [1.0, 1.0])  # its cost stays
        assert not dc[0].any() and not dg[0].any()  # its gradient is flat
        np.testing.assert_allclose(dc[1], np.array([2.0, -3.0]) * unit_jacobian(VARS[:2], X0[:2]))
    finally:
        run.close()
    state = {}
    res = gradient_method(problem, 60, check=True, maxiter=2, state=state)
    assert res.history[0]["uninformative"] is None  # the start: no surrogate yet
    assert [h["uninformative"] for h in res.history[1:]] == [0] * (len(res.history) - 1)
    assert len(res.history) >= 2
    json.dumps(state)  # the count is in the JSON resume state
