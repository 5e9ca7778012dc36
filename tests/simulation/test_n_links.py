"""Simulation of N-link chains (N = 3, 4) with the sampled-data loop, and N = 2 unchanged."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.params import ChainParams, CobotParams, example_chain
from cobot_design.simulation import Sensors, simulate
from tools.generate_c import version_mismatch

REFERENCE = Path(__file__).parent / "data" / "n2_reference.json"


def _frictionless(n: int) -> ChainParams:
    p = example_chain(n)
    return replace(p, links=tuple(replace(link, friction=0.0) for link in p.links))


def _null_velocity(p: ChainParams, speed: float) -> np.ndarray:
    """A joint velocity with A dq = 0 (every gear at w_s = 0), of norm ``speed``."""
    A, _ = numeric_model(p).gear_matrix()
    v = np.linalg.svd(A)[2][-1]
    return speed * v / np.linalg.norm(v)


@pytest.mark.parametrize("n", [3, 4])
def test_energy_is_conserved_without_friction_force_or_motor(n):
    p = _frictionless(n)
    r = simulate("ellipse", "hold-ratio", "none", params=p, dq0=_null_velocity(p, 1.0), t_f=10.0)
    T = r.kinetic_energy
    assert r.status == "ok" and T[0] > 1e-3
    assert np.max(np.abs(T / T[0] - 1)) < 1e-8
    assert np.max(np.abs(r.w_s)) < 1e-15  # the motors held at rest
    assert r.w_s.shape[1] == n - 1 and r.q.shape[1] == n
    assert np.ptp(r.q[:, 0]) > 1.0  # the arm really moved
    assert r.metrics["max_gear_residual"] < 1e-8


@pytest.mark.parametrize("n", [3, 4])
def test_energy_balance_with_human_and_motors(n):
    r = simulate(
        "ellipse", "velocity-ratio", "leader", params=example_chain(n), t_f=5.0, settings="ideal"
    )
    T, E = r.kinetic_energy, r.energy
    assert abs(E[-1, 0]) > 1e-5 and abs(E[-1, 1]) > 1e-6  # the human and the motors work
    assert np.max(np.abs(T - T[0] - (E[:, 0] + E[:, 1] - E[:, 2]))) < 1e-7 * np.max(np.abs(E))


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("human", ["leader", "pusher"])
def test_gear_residuals_stay_at_round_off_with_every_motor_moving(n, human):
    r = simulate(
        "ellipse",
        "velocity-ratio",
        human,
        params=example_chain(n),
        sensors=Sensors.encoder(16384, 30.0),
    )
    assert r.status in ("ok", "saturated")
    assert np.all(np.max(np.abs(r.w_s), axis=0) > 0.05)  # each of the N - 1 motors moves
    assert r.metrics["max_gear_residual"] < 1e-8
    assert r.q_meas.shape[1] == n  # an encoder on every joint
    assert np.all(np.abs(r.q_meas - r.q) <= np.pi / 16384 + 1e-12)


def test_three_link_run_starts_on_the_path_and_records_the_resolution():
    p = example_chain(3)
    r = simulate(
        "ellipse",
        "cartesian",
        "leader",
        params=p,
        redundancy="manipulability",
        t_f=2.0,
        settings="ideal",
    )
    assert r.metadata["start_used"] == "path" and r.metadata["start_mismatch_m"] < 1e-12
    assert r.metadata["redundancy"] == "manipulability"
    m = numeric_model(p)
    assert np.linalg.norm(m.forward_kinematics(r.q_d[500]) - r.X_d[500]) < 1e-9
    assert r.status == "ok" and r.metrics["rms_path_error_mm"] < 1.0


def test_chain_settings_are_checked():
    # it read "...; got redundancy='nominal'", naming no value it would accept
    msg = (
        r"redundancy applies to chains of N > 2 links \(one of \['nominal', "
        r"'manipulability'\]\); leave it None for this robot of N = 2, got redundancy='nominal'"
    )
    with pytest.raises(ValueError, match=msg):
        simulate("ellipse", params=CobotParams(), redundancy="nominal", t_f=0.1)
    bad = "redundancy must be 'nominal' or 'manipulability', got 'best'"
    with pytest.raises(ValueError, match=bad):
        simulate("ellipse", params=example_chain(3), redundancy="best", t_f=0.1)
    with pytest.raises(ValueError, match="suggested pose of 3 joints"):
        simulate("ellipse", params=example_chain(3), start="paper", t_f=0.1)
    with pytest.raises(ValueError, match="q0 must have 3 entries"):
        simulate("ellipse", params=example_chain(3), q0=[0.1, 0.2], t_f=0.1)


def _close(a, b, rtol=1e-12):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= rtol * np.maximum(np.abs(b), 1e-300)))


@pytest.mark.parametrize("key", sorted(json.loads(REFERENCE.read_text())))
def test_two_link_runs_reproduce_the_reference_numbers(key):
    """The paper cobot's preset runs give the numbers of main before N-link support.

    ``data/make_n2_reference.py`` wrote them. The gear residual is round-off and is only
    bounded; every other figure of merit and the final state agree to 1e-12 relative.
    """
    why = version_mismatch("casadi")
    if why:  # the reference numbers are those of the CasADi that wrote them
        pytest.skip(f"{why}: agreement to 1e-12 needs the CasADi the reference was made with")
    ref = json.loads(REFERENCE.read_text())[key]
    path, controller = key.split("/")
    r = simulate(path, controller, "leader", settings="ideal")  # as make_n2_reference.py
    assert r.status == ref["status"]
    for name, value in ref["metrics"].items():
        if name == "max_gear_residual":
            assert r.metrics[name] < 1e-8
        elif value is None or isinstance(value, bool):
            assert r.metrics[name] == value, name
        else:
            assert _close(r.metrics[name], value), (name, r.metrics[name], value)
    assert _close(r.q[-1], ref["q_end"]) and _close(r.w_s[-1], ref["w_s_end"])


def test_closed_path_start_is_not_its_end_with_manipulability_redundancy():
    # the redundancy-resolved start lands 1e-16 m off the circle's seam; its nearest
    # parameter came out at s1: progress 100 % at t = 0 and a run of zero duration
    # reported as "task completed" (Curve.nearest; tests/paths/test_curves.py)
    r = simulate(
        "circle", "cartesian", params=example_chain(3), redundancy="manipulability", t_f=0.05
    )
    assert r.metadata["progress_start"] == pytest.approx(0.0, abs=1e-9)
    assert r.metrics["duration_s"] == pytest.approx(0.05)
    assert not r.metrics["end_reached"] and r.metrics["progress"] < 0.01
