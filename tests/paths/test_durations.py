"""Durations of generated-path tasks: the human's speed and the start-up allowance."""

import math

import numpy as np
import pytest

from cobot_design.paths import generate
from cobot_design.paths.durations import (
    STALL_INDEX_FLOOR,
    START_TIME_CONSTANT,
    human_speed,
    start_allowance,
    start_stall_index,
    traversal_duration,
)
from cobot_design.paths.generate import NOMINAL_SPEED, generated_path
from cobot_design.paths.ik import inverse_kinematics
from cobot_design.simulation.human import HUMANS, get_human


def _simulate(spec, human, reference, t_f):
    from cobot_design.experiments.gains import RETUNED_GAINS
    from cobot_design.simulation import simulate

    return simulate(
        spec,
        "velocity-ratio",
        human,
        settings="prototype",
        gains=RETUNED_GAINS["circle"]["velocity-ratio"],
        reference=reference,
        t_f=t_f,
        log_every=50,
    )


def test_a_leader_completes_a_few_generated_paths():
    # an 0.14 m segment and an 0.15 m ellipse (8.5 s and 8.9 s nominal), the shipped gains
    for spec in ("generated:segment:1", "generated:loop:0"):
        gp = generated_path(spec)
        t_f = traversal_duration(gp, HUMANS["leader"])
        assert t_f == pytest.approx(1.25 * (gp.length / NOMINAL_SPEED + start_allowance(gp)))
        assert t_f < 18
        r = _simulate(spec, "leader", "time", t_f)
        assert r.status == "ok" and r.task_completed(), (spec, r.summary())
        # the leader reaches the end near the nominal time, not before 90 % of it
        assert 0.9 * gp.nominal_time < r.metrics["end_reached_time_s"] <= t_f


def test_durations_follow_the_human_model():
    gp = generated_path("generated:segment:1")
    L = gp.length
    assert human_speed(HUMANS["leader"]) == NOMINAL_SPEED
    assert human_speed(HUMANS["slow-leader"]) == pytest.approx(0.8 * NOMINAL_SPEED)
    assert human_speed(HUMANS["pusher"]) == pytest.approx(0.5 / 30.0)
    assert human_speed(get_human("pusher", push_force=1.0)) == pytest.approx(1.0 / 30.0)
    assert human_speed(HUMANS["none"]) == 0.0
    t_start = start_allowance(gp)
    assert traversal_duration(gp, HUMANS["pusher"]) == pytest.approx(
        1.25 * (L * 30.0 / 0.5 + t_start)
    )
    assert traversal_duration(gp, HUMANS["pusher"], start=False) == pytest.approx(
        1.25 * L * 30.0 / 0.5
    )
    assert traversal_duration(gp, HUMANS["slow-leader"]) == pytest.approx(
        1.25 * (L / (0.8 * NOMINAL_SPEED) + t_start)
    )
    # a human that does not move the robot: the nominal time (it cannot finish anyway)
    assert traversal_duration(gp, HUMANS["none"]) == pytest.approx(1.25 * gp.nominal_time)
    with pytest.raises(ValueError, match="slack"):
        traversal_duration(gp, HUMANS["leader"], slack=0.5)


def test_a_pusher_finishes_in_the_sized_duration():
    # a 0.5 N pusher against 30 N s/m on a 0.11 m segment: the predicted 16.7 mm/s
    spec = "generated:segment:2"
    gp = generated_path(spec)
    human = HUMANS["pusher"]
    t_pred = gp.length / human_speed(human)
    r = _simulate(spec, human, "path", traversal_duration(gp, human))
    assert r.task_completed(), r.summary()
    assert r.metrics["end_reached_time_s"] == pytest.approx(t_pred, rel=0.1)


def test_the_start_allowance_follows_the_stall_index():
    # Eq. (S12) of derivations/velocity_ratio_startup.md: 2 tau ln(1 / kappa), kappa of
    # the start pose (Eq. S4), floored; a start along the admitted motion needs none
    along, across = "generated:segment:0", "generated:segment:9"
    k_along, k_across = start_stall_index(along), start_stall_index(across)
    assert 0.9 < k_along <= 1 and k_across < 0.05
    assert start_allowance(along) == pytest.approx(2 * START_TIME_CONSTANT * math.log(1 / k_along))
    assert start_allowance(across) == pytest.approx(
        2 * START_TIME_CONSTANT * math.log(1 / k_across)
    )
    assert start_allowance(across) > 10 * start_allowance(along)
    assert start_allowance(across, tau=0.5) == pytest.approx(0.5 * start_allowance(across))
    # the stall index is the cosine between the tangent and J n (n: gear's null direction)
    from cobot_design.model.numeric import NumericModel
    from cobot_design.params import CobotParams

    gp = generated_path(across)
    model = NumericModel(CobotParams())
    q0 = inverse_kinematics(gp.points[0], CobotParams())[0]
    A, S = model.gear_matrix()
    alpha = np.linalg.solve(S, A)[0]
    Jn = model.jacobian(q0) @ np.array([alpha[1], -alpha[0]])
    T = gp.points[1] - gp.points[0]
    assert k_across == pytest.approx(abs(Jn @ T) / np.linalg.norm(Jn) / np.linalg.norm(T))
    # no closed-form start pose for a chain: the largest allowance
    chain = "generated:segment:0:links=3"
    assert math.isnan(start_stall_index(chain))
    assert start_allowance(chain) == pytest.approx(
        2 * START_TIME_CONSTANT * math.log(1 / STALL_INDEX_FLOOR)
    )
    with pytest.raises(ValueError, match="tau"):
        start_allowance(along, tau=0.0)


def test_the_durations_are_importable_from_generate_too():
    # they lived in paths.generate until it grew past the module size limit
    assert generate.traversal_duration is traversal_duration
    assert generate.START_TIME_CONSTANT == START_TIME_CONSTANT
    with pytest.raises(AttributeError, match="no_such_name"):
        generate.no_such_name  # noqa: B018
