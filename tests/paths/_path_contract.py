"""The contract every registered path keeps (SymForce's test-mixin pattern, as a function).

``tests/paths/test_registry.py`` runs it over every name of ``PATHS`` and
``tests/test_extension.py`` over a toy path registered from outside the package.
"""

from __future__ import annotations

import numpy as np
import pytest

from cobot_design import simulate
from cobot_design.paths import Curve, get_path, inverse_kinematics


def check_curve(name: str) -> Curve:
    """The named path is a Curve that evaluates finite along its range (and loops if closed)."""
    curve = get_path(name)
    assert isinstance(curve, Curve)
    s = np.linspace(curve.s0, curve.s1, 101)
    for values in (curve.P(s), curve.dP(s), curve.ddP(s)):
        assert values.shape == (101, 2) and np.all(np.isfinite(values)), name
    if curve.closed:
        assert np.allclose(curve.P(curve.s1), curve.P(curve.s0), atol=1e-9), name
    assert curve.t_f > 0 and curve.length() > 0
    return curve


def check_start_reachable(curve: Curve) -> None:
    """The path's start is inside the Table 1 robot's workspace, or the test is skipped."""
    start = curve.P(curve.s0)
    _, reachable = inverse_kinematics(start)
    if not bool(reachable):
        pytest.skip(
            f"path {curve.name!r} starts at {start.round(4).tolist()} m, outside the "
            "workspace of the Table 1 robot: it is for another robot"
        )


def check_simulates(name: str, t_f: float = 1.0) -> None:
    """A short run by name: finite joint angles on the path's start, the name recorded."""
    r = simulate(name, "hold-ratio", "leader", t_f=t_f)
    assert r.status in ("ok", "incomplete"), (name, r.status)
    assert np.all(np.isfinite(r.q)) and r.t[-1] == pytest.approx(t_f)
    assert r.metadata["path"] == name
    assert np.allclose(r.X_d[0], get_path(name).P(get_path(name).s0), atol=1e-9)
