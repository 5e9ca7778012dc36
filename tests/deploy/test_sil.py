"""Software in the loop: the exported C step, compiled, against the simulated plant.

The target of issue 22: the joint angles of the SIL run equal those of ``simulate`` with
the same settings to 1e-9 rad, on the circle, the ellipse and a waypoint path, in both
reference modes, for N = 2 and 3 links. Here over 2 s each (fast); the 30 s runs are in
``benchmarks/bench_onboard.py`` (figures in docs/code-export.md).
"""

import numpy as np
import pytest

from cobot_design.deploy import run_sil
from cobot_design.params import example_chain
from cobot_design.paths.curves import waypoint_spline
from cobot_design.simulation import simulate
from tests.codegen._clib import needs_cc

T_F = 2.0


def _waypoints():
    th = np.linspace(0.0, 2 * np.pi, 11)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th), -0.15 + 0.07 * np.sin(2 * th) + 0.05 * np.sin(th)]
    return waypoint_spline(pts, t_f=5.0, closed=False, name="wp")


PATHS = {"circle": "circle", "ellipse": "ellipse", "waypoints": _waypoints()}


@needs_cc
@pytest.mark.parametrize("links", [2, 3])
@pytest.mark.parametrize("reference", ["time", "path"])
@pytest.mark.parametrize("path", sorted(PATHS))
def test_sil_equals_simulate(path, reference, links):
    params = example_chain(3) if links == 3 else None
    human = "pusher" if reference == "path" else "leader"
    opts = {"reference": reference, "params": params, "t_f": T_F}
    r = run_sil(PATHS[path], "velocity-ratio", human, **opts)
    s = simulate(PATHS[path], "velocity-ratio", human, settings="prototype", **opts)
    assert r.metadata["backend"] == "sil" and r.status == s.status == "ok"
    assert r.q.shape == s.q.shape and np.ptp(r.X, axis=0).max() > 5e-3  # it moved, m
    assert np.max(np.abs(r.q - s.q)) <= 1e-9
    assert np.max(np.abs(r.w_s_cmd - s.w_s_cmd)) <= 1e-6
    if reference == "path":  # the reference itself comes out of the C step
        assert np.max(np.abs(r.q_d - s.q_d)) <= 1e-9


@needs_cc
def test_sil_with_other_gains_differs_from_the_defaults():
    """The gains reach the C step (a SIL run that ignored them would equal the default)."""
    gains = [0.2, 0.2, 0.01, 0.01]
    base = run_sil("circle", "velocity-ratio", "leader", t_f=0.5)
    other = run_sil("circle", "velocity-ratio", "leader", t_f=0.5, gains=gains)
    ref = simulate(
        "circle", "velocity-ratio", "leader", settings="prototype", t_f=0.5, gains=gains
    )
    assert np.max(np.abs(other.q - ref.q)) <= 1e-9
    assert np.max(np.abs(other.w_s_cmd - base.w_s_cmd)) > 1e-3


@needs_cc
def test_sil_with_ideal_velocity_sensing_passes_the_velocities():
    """Ideal sensing: the C step takes the measured velocities as its second input."""
    opts = {"reference": "path", "t_f": 0.5, "settings": "ideal"}
    r = run_sil("ellipse", "velocity-ratio", "pusher", **opts)
    s = simulate("ellipse", "velocity-ratio", "pusher", **opts)
    assert r.status == s.status == "ok"
    assert np.max(np.abs(r.q - s.q)) <= 1e-9 and np.max(np.abs(r.dq_meas - r.dq)) == 0.0


def _expression_curve():
    import casadi as ca

    from cobot_design.paths.curves import parametric_curve

    return parametric_curve(
        lambda s: ca.vertcat(0.38 + 0.06 * ca.cos(s), -0.1 + 0.04 * ca.sin(2 * s)),
        0.0,
        2 * np.pi,
        closed=True,
        t_f=8.0,
        name="lissajous",
    )


@needs_cc
@pytest.mark.parametrize("reference", ["time", "path"])
@pytest.mark.parametrize("path", ["generated:segment:7", "expression"])
def test_sil_equals_simulate_on_generated_and_parametric_paths(path, reference):
    curve = _expression_curve() if path == "expression" else path
    human = "pusher" if reference == "path" else "leader"
    opts = {"reference": reference, "t_f": 1.0}
    r = run_sil(curve, "velocity-ratio", human, **opts)
    s = simulate(curve, "velocity-ratio", human, settings="prototype", **opts)
    assert r.status == s.status
    assert np.max(np.abs(r.q - s.q)) <= 1e-9


def test_an_unknown_option_is_named_with_the_function_not_prepare():
    from cobot_design.deploy.onboard import onboard_step

    # it was "TypeError: prepare() got an unexpected keyword argument 'real_type'"
    with pytest.raises(ValueError, match=r"^run_sil: unknown option\(s\) \['real_type'\]"):
        run_sil("circle", real_type="half")
    with pytest.raises(ValueError, match=r"^onboard_step: unknown option\(s\) \['tf'\]"):
        onboard_step("circle", tf=1.0)
