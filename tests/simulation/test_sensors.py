import casadi as ca
import control
import numpy as np
import pytest

from cobot_design.simulation import Sensors, simulate

T_S = 1e-3


def _run_sensor(sensors: Sensors, q_seq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feed a joint-angle sequence (n, 1) through the sensor model sample by sample."""
    nf = sensors.n_filter_states
    q, dq, qp = ca.SX.sym("q"), ca.SX.sym("dq"), ca.SX.sym("qp")
    xf = ca.SX.sym("xf", nf)
    Ad, Bd, Cd = sensors.discrete_filter(T_S)
    qm, dqm, xn = sensors.measure(
        q, dq, qp, xf, T_S, sensors.resolution, ca.DM(Ad), ca.DM(Bd), ca.DM(Cd)
    )
    f = ca.Function("f", [q, qp, xf], [qm, dqm, xn])
    x = np.zeros(nf)
    prev = float(f(q_seq[0], q_seq[0], x)[0])
    out_q, out_v = [], []
    for qk in q_seq:
        qm_, v_, x = f(qk, prev, x)
        prev = float(qm_)
        out_q.append(prev)
        out_v.append(float(v_))
    return np.array(out_q), np.array(out_v)


def test_quantisation_rounds_to_counts():
    s = Sensors.encoder(2000, None)
    q = np.linspace(-1, 1, 1001)
    qm, _ = _run_sensor(s, q)
    res = 2 * np.pi / 2000
    assert np.max(np.abs(qm - q)) <= res / 2 + 1e-15
    assert np.allclose(qm / res, np.round(qm / res), atol=1e-9)


def test_first_order_filter_on_a_ramp():
    v = 0.7
    s = Sensors(counts_per_rev=None, velocity="difference", filter=30.0)
    k = np.arange(200)
    _, est = _run_sensor(s, v * k * T_S)
    a = np.exp(-2 * np.pi * 30 * T_S)
    assert np.allclose(est, v * (1 - a**k), atol=1e-12)


def test_first_order_filter_on_a_step():
    s = Sensors(counts_per_rev=None, velocity="difference", filter=30.0)
    q = np.where(np.arange(100) >= 1, 0.01, 0.0)
    _, est = _run_sensor(s, q)
    a = np.exp(-2 * np.pi * 30 * T_S)
    k = np.arange(100)
    expected = np.where(k >= 1, (1 - a) * a ** np.maximum(k - 1, 0) * 0.01 / T_S, 0.0)
    assert np.allclose(est, expected, atol=1e-12)


def test_quantised_ramp_velocity_averages_to_the_slope():
    v = 0.05  # rad/s: about 0.13 counts per sample at 16384 counts/rev
    s = Sensors.encoder(16384, 30.0)
    k = np.arange(3000)
    _, est = _run_sensor(s, 0.1 + v * k * T_S)
    assert np.mean(est[1000:]) == pytest.approx(v, rel=0.02)
    raw = Sensors(16384, "difference", None)
    _, est_raw = _run_sensor(raw, 0.1 + v * k * T_S)
    # raw differences are 0 or one count per sample
    assert set(np.round(est_raw * T_S / raw.resolution).astype(int)) <= {0, 1}


def test_user_filter_second_order():
    w = 2 * np.pi * 30
    s = Sensors(velocity="difference", filter=control.tf([w * w], [1, 1.4 * w, w * w]))
    assert s.n_filter_states == 2
    _, est = _run_sensor(s, 0.3 * np.arange(400) * T_S)
    assert est[-1] == pytest.approx(0.3, rel=1e-6)


def test_bad_sensor_settings():
    with pytest.raises(ValueError, match="counts_per_rev"):
        Sensors(counts_per_rev=0)
    with pytest.raises(ValueError, match="velocity"):
        Sensors(velocity="magic")
    with pytest.raises(ValueError, match="cut-off"):
        Sensors(velocity="difference", filter=-3.0)
    with pytest.raises(ValueError, match="unit static gain"):
        Sensors(velocity="difference", filter=control.tf([2.0], [1.0, 1.0]))


@pytest.mark.parametrize(
    "lti, match",
    [
        (control.tf([1.0, 1.0], [1.0]), r"velocity filter must be proper .*\[1.0, 1.0\]"),
        (control.tf([-1.0], [1.0, -1.0]), r"velocity filter must be stable, poles \[1.\]"),
        (control.tf([1.0, 1.0], [1.0, 2.0]), r"velocity filter must be strictly proper"),
        (control.tf([1.0], [1.0]), r"velocity filter must be strictly proper.*static gain 1.0"),
        (control.tf([1.0], [1.0, 1.0], 1e-3), r"velocity filter must be continuous-time"),
        (control.tf([[[1.0]], [[1.0]]], [[[1.0, 1.0]], [[1.0, 1.0]]]), r"filter must be SISO"),
    ],
)
def test_bad_lti_filter_refused_when_built(lti, match):
    # improper, unstable, feed-through: accepted before, failing deep in python-control
    # at the first run (or running with an unstable estimate)
    with pytest.raises(ValueError, match=match):
        Sensors.encoder(16384, lti)


@pytest.mark.parametrize("filt", [5.0, control.tf([10.0], [1.0, 10.0])])
def test_a_filter_of_ideal_velocities_is_refused(filt):
    # was accepted, and the run bit-identical to filter=None: the filter never ran
    one_line = r"^filter = (5.0|a TransferFunction) has no effect with velocity='ideal'[^\n]*$"
    with pytest.raises(ValueError, match=one_line):
        Sensors(counts_per_rev=4096, velocity="ideal", filter=filt)
    assert Sensors(counts_per_rev=4096, velocity="difference", filter=filt).n_filter_states == 1


@pytest.mark.parametrize(
    "counts, match",
    [  # 10**309 was "OverflowError: int too large to convert to float"
        (
            10**309,
            r"^counts_per_rev must be a positive integer below 2\*\*1023, got one of about 310",
        ),
        (2**53 + 1, r"^counts_per_rev must be at most 2\*\*53 .*, got 9007199254740993$"),
        (10**300, r"^counts_per_rev must be at most 2\*\*53 .*, got 1e\+300$"),
    ],
    ids=["1e309", "2**53+1", "1e300"],
)
def test_an_encoder_too_fine_for_a_float_is_refused(counts, match):
    with pytest.raises(ValueError, match=match):
        Sensors.encoder(counts, 30.0)
    assert Sensors.encoder(2**53, 30.0).counts_per_rev == 2**53  # the finest accepted


def test_encoder_in_the_loop():
    r = simulate("circle", "hold-ratio", "leader", sensors=Sensors.encoder(2000, 30.0), t_f=2.0)
    res = 2 * np.pi / 2000
    assert np.allclose(r.q_meas / res, np.round(r.q_meas / res), atol=1e-9)
    assert np.max(np.abs(r.q_meas - r.q)) <= res / 2 + 1e-12
    # raw backward differences telescope: their sum is the measured displacement
    raw = simulate("circle", "hold-ratio", "leader", sensors=Sensors(2000, "difference"), t_f=2.0)
    assert np.allclose(
        np.sum(raw.dq_meas[1:], axis=0) * 1e-3, raw.q_meas[-1] - raw.q_meas[0], atol=1e-12
    )
    # the same physical run: sensing does not act on the plant under hold-ratio
    assert np.array_equal(raw.q, r.q)


def test_discrete_filter_is_computed_once_per_period_and_returned_as_copies():
    s = Sensors.encoder(16384, 30.0)
    Ad, Bd, Cd = s.discrete_filter(1e-3)
    Ad[:] = 0.0  # mutating a result does not reach the cache
    Ad2, Bd2, Cd2 = s.discrete_filter(1e-3)
    np.testing.assert_allclose(Ad2, [[np.exp(-2 * np.pi * 30.0 * 1e-3)]], rtol=1e-14)
    assert list(s._zoh) == [1e-3]
    assert s.discrete_filter(2e-3)[0][0, 0] < Ad2[0, 0] and len(s._zoh) == 2
    assert s == Sensors.encoder(16384, 30.0)  # the cache is not part of the value


@pytest.mark.parametrize("hz", [30.0, 0.3, 7.77, 1000.0])
@pytest.mark.parametrize("T_s", [1e-3, 2e-4, 5e-3, 1 / 3])
def test_first_order_filter_without_python_control_has_python_controls_bits(hz, T_s):
    """The default (prototype) filter is discretised without python-control (issue 23: it
    is the default now, and importing python-control costs about a second), to the bit."""
    direct = Sensors.encoder(16384, hz)
    via_lti = Sensors(16384, "difference", control.tf([2 * np.pi * hz], [1.0, 2 * np.pi * hz]))
    assert direct.n_filter_states == via_lti.n_filter_states == 1
    w = 2 * np.pi * hz
    Ad, Bd, _ = direct.discrete_filter(T_s)
    # the ZOH of w / (s + w), whatever scipy's expm does (scipy < 1.12 overflows, NaN,
    # for w T_s above ~700: 1000 Hz at 1/3 s)
    # (expm is accurate to ~1e-16 in norm, not relative to a settled exp(-w T_s) ~ 1e-14)
    want = [np.exp(-w * T_s), -np.expm1(-w * T_s) / w]
    np.testing.assert_allclose([Ad[0, 0], Bd[0, 0]], want, rtol=1e-9, atol=1e-15)
    try:
        via = via_lti.discrete_filter(T_s)
    except ValueError as e:  # python-control's c2d on that scipy: refused, not NaN
        assert "is not finite" in str(e) and w * T_s > 700
        return
    for a, b in zip(direct.discrete_filter(T_s), via, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    d = control.c2d(direct.filter_system(), T_s, method="zoh")
    assert np.array_equal(direct.discrete_filter(T_s)[0], d.A)


def test_a_cut_off_too_low_to_discretise_is_refused_naming_it():
    # 1e-300 Hz reached the filter's rest state: "Singular matrix", naming nothing
    from cobot_design.simulation.sensors import MIN_FILTER_HZ

    with pytest.raises(ValueError, match=r"cut-off frequency \(Hz\) must be at least 1e-06"):
        Sensors.encoder(16384, 1e-300)
    ok = Sensors.encoder(16384, MIN_FILTER_HZ)
    assert np.all(np.isfinite(ok.filter_steady_state(1e-3, 1.0)))
