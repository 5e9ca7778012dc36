import math

import numpy as np
import pytest

from cobot_design.tuning import Requirements, task_completed

GOOD = {
    "status": "ok",
    "rms_path_error_mm": 2.0,
    "max_path_error_mm": 6.0,
    "progress": 1.0,
    "end_reached": True,
    "peak_motor_speed_rad_s": 40.0,
    "rms_motor_speed_rad_s": 20.0,
}


def test_cost_of_a_completed_run():
    r = Requirements()
    assert r.run_cost(GOOD) == pytest.approx(2.0 + 0.1 * 6.0 + 1.0 * 20.0 / 100.0)
    assert r.task_completed(GOOD)
    assert r.constraint(GOOD) == pytest.approx(0.4 - 0.95)


def test_incomplete_and_off_path_runs_pay():
    r = Requirements()
    half = {**GOOD, "end_reached": False, "progress": 0.5}
    assert r.run_cost(half) == pytest.approx(r.run_cost(GOOD) + 100.0 * 0.5 + 20.0)
    off = {**GOOD, "max_path_error_mm": 25.0}  # end reached but left the path: not the task
    assert not r.task_completed(off) and not task_completed(off)
    assert r.run_cost(off) == pytest.approx(2.0 + 2.5 + 0.2 + 20.0)
    assert Requirements(task_max_path_error_mm=30.0).task_completed(off)


@pytest.mark.parametrize("bad", [math.inf, math.nan, None])
def test_diverged_and_non_finite_runs_are_finite(bad):
    r = Requirements()
    div = {
        "status": "diverged",
        "progress": 0.25,
        "rms_path_error_mm": bad,
        "max_path_error_mm": bad,
        "peak_motor_speed_rad_s": bad,
    }
    assert r.run_cost(div) == pytest.approx(1000.0 + 75.0)
    assert r.constraint(div) == 1.0
    weird = {
        "status": "ok",
        "rms_path_error_mm": bad,
        "max_path_error_mm": bad,
        "progress": bad,
        "peak_motor_speed_rad_s": bad,
        "rms_motor_speed_rad_s": bad,
    }
    c = r.run_cost(weird)
    assert math.isfinite(c) and c >= 1000.0  # capped errors + uncovered path
    assert math.isfinite(r.constraint(weird)) and r.constraint(weird) > 0


def test_saturated_run_violates_the_constraint_and_pays_a_finite_penalty():
    r = Requirements(max_motor_fraction=0.9, constraint_penalty=50.0)
    sat = {**GOOD, "status": "saturated", "peak_motor_speed_rad_s": 100.0}
    g = r.constraint(sat)
    assert g == pytest.approx(0.1)
    assert r.penalised(r.run_cost(sat), g) == pytest.approx(r.run_cost(sat) + 5.0)
    assert r.penalised(1.0, -0.3) == 1.0


def test_aggregates_on_known_arrays():
    c = np.array([[1.0, 2.0, 3.0, 10.0], [4.0, 4.0, 4.0, 4.0]])
    assert Requirements(aggregate="mean").aggregate_costs(c).tolist() == [4.0, 4.0]
    assert Requirements(aggregate="worst").aggregate_costs(c).tolist() == [10.0, 4.0]
    cv = Requirements(aggregate="cvar", cvar_alpha=0.5).aggregate_costs(c)
    assert cv.tolist() == [6.5, 4.0]
    assert Requirements(aggregate="cvar", cvar_alpha=0.25).aggregate_costs(c[0]) == 10.0
    assert Requirements(aggregate="cvar", cvar_alpha=1.0).aggregate_costs(c[0]) == 4.0
    assert Requirements().aggregate_constraints([[-1.0, 0.2], [-0.5, -0.1]]).tolist() == [
        0.2,
        -0.1,
    ]


def test_result_objects_are_accepted():
    from cobot_design.simulation import simulate

    res = simulate("circle", "hold-ratio", t_f=0.2)
    r = Requirements()
    assert r.run_cost(res) == r.run_cost(res.metrics, res.status)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"w_rms": -1.0}, "w_rms"),
        ({"aggregate": "median"}, "aggregate"),
        ({"cvar_alpha": 0.0}, "cvar_alpha"),
        ({"max_motor_fraction": 1.5}, "max_motor_fraction"),
        ({"divergence_penalty": math.inf}, "divergence_penalty"),
        ({"w_max": True}, "w_max"),
    ],
)
def test_bad_requirements(kw, match):
    with pytest.raises(ValueError, match=match):
        Requirements(**kw)


def test_dict_round_trip():
    r = Requirements(aggregate="cvar", cvar_alpha=0.3, w_effort=2.0)
    assert Requirements.from_dict(r.to_dict()) == r
    with pytest.raises(ValueError, match="'w_speed'"):
        Requirements.from_dict({"w_speed": 1.0})


def _run(max_err, progress, end_reached, status="ok"):
    return {
        **GOOD,
        "status": status,
        "max_path_error_mm": max_err,
        "progress": progress,
        "end_reached": end_reached,
    }


@pytest.mark.parametrize("bound", [20.0, 12.0])
def test_run_cost_has_no_jump_at_the_error_bound_or_when_the_end_is_reached(bound):
    """The old cost jumped by w_incomplete = 20 at the 20 mm bound and by the indicator
    plus w_uncovered (1 - p) when the end counted as reached."""
    r = Requirements(task_max_path_error_mm=bound)
    eps = 1e-6
    below, above = (
        r.run_cost(_run(bound - eps, 1.0, True)),
        r.run_cost(_run(bound + eps, 1.0, True)),
    )
    assert r.task_completed(_run(bound - eps, 1.0, True))  # the reported figure: thresholded
    assert not r.task_completed(_run(bound + eps, 1.0, True))
    assert abs(above - below) < 1e-4
    # the end reached or not, at the same progress: the same cost
    for p in (0.999, 0.99, 0.975, 0.9):
        reached, short = r.run_cost(_run(5.0, p, True)), r.run_cost(_run(5.0, p, False))
        assert reached == short
    # small changes anywhere around the bound and the dead band: small changes of cost
    rng = np.random.default_rng(0)
    lip_e = r.w_max + r.w_incomplete / r.incomplete_error_width_mm
    lip_u = r.w_uncovered + r.w_incomplete / r.incomplete_progress_width
    for _ in range(200):
        e = bound + rng.uniform(-10, 10)
        p = 1 - rng.uniform(0, 0.2)
        de, dp = rng.uniform(-1e-3, 1e-3, 2)
        c0 = r.run_cost(_run(e, p, bool(rng.integers(2))))
        c1 = r.run_cost(_run(e + de, min(p + dp, 1.0), bool(rng.integers(2))))
        assert abs(c1 - c0) <= lip_e * abs(de) + lip_u * abs(dp) + 1e-9


def test_run_cost_is_monotone_in_each_error_and_the_uncovered_path():
    r = Requirements()
    errs = np.linspace(0, 60, 241)
    for p in (1.0, 0.98, 0.95, 0.5):
        c = [r.run_cost(_run(e, p, p == 1.0)) for e in errs]
        assert np.all(np.diff(c) >= 0)
    progs = np.linspace(0, 1, 401)
    for e in (3.0, 19.0, 22.0, 40.0):
        c = [r.run_cost(_run(e, p, False)) for p in progs]
        assert np.all(np.diff(c) <= 0)  # more path covered, never dearer
    rms = [r.run_cost({**GOOD, "rms_path_error_mm": v}) for v in np.linspace(0, 30, 31)]
    assert np.all(np.diff(rms) > 0)
    # the ends of the ramps: the old cost's values
    assert r.incompletion(15.0, 0.0) == 0.0 and r.incompletion(20.0, 0.0) == 1.0
    assert r.incompletion(20.0 + 1e-9, 0.0) == 1.0  # every run off the bound: all of it
    assert r.incompletion(5.0, 0.025) == 0.0 and r.incompletion(5.0, 0.08) == 1.0
    assert r.incompletion(17.5, 0.05) == pytest.approx(1 - 0.5 * 0.5)


def test_diverged_runs_stay_finite_and_dearest_near_the_bound():
    r = Requirements()
    for p in (0.0, 0.5, 1.0):
        c = r.run_cost({"status": "diverged", "progress": p, "max_path_error_mm": math.inf})
        assert math.isfinite(c) and c >= r.divergence_penalty
    assert r.run_cost({"status": "diverged"}) == r.divergence_penalty + r.w_uncovered


def test_cvar_is_the_default_aggregate():
    r = Requirements()
    assert r.aggregate == "cvar"
    assert r.aggregate_costs([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]) == 9.5


@pytest.mark.parametrize(
    "key", ["rms_path_error_mm", "max_path_error_mm", "rms_motor_speed_rad_s"]
)
def test_a_negative_error_or_speed_is_refused_not_scored(key):
    """-1e9 mm of RMS error gave a cost of -1.1e9 (a forged worker result)."""
    m = {"rms_path_error_mm": 1.0, "max_path_error_mm": 2.0, "progress": 1.0, "end_reached": True}
    m[key] = -1e9
    with pytest.raises(ValueError, match=f"metric {key} must be >= 0"):
        Requirements().run_cost(m)


def test_requirements_from_old_names_warn_and_equal_the_new():
    from cobot_design.simulation.vocabulary import RenamedWarning

    with pytest.warns(RenamedWarning, match="'completion_max_path_error_mm' is the old name"):
        r = Requirements.from_dict({"completion_max_path_error_mm": 10.0})
    assert r == Requirements(task_max_path_error_mm=10.0)
    assert Requirements.from_dict(r.to_dict()) == r  # the current names: no warning
    assert "completion_max_path_error_mm" not in r.to_dict()
