import numpy as np
import pytest

from cobot_design import CobotParams, numeric_model
from cobot_design.control.registry import get_controller
from cobot_design.control.testing import ProportionalRatio

MODEL = numeric_model()


def _call(ctrl, **kw):
    args = dict(
        q=[-1.2, -4.5],
        dq=[0.0, 0.0],
        w_s=0.0,
        q_d=[-1.2, -4.5],
        dq_d=[0.0, 0.0],
        X_d=[0.3, -0.2],
        dX_d=[0.0, 0.0],
        t=0.0,
        gains=ctrl.gains,
        memory=[],
    )
    args.update(kw)
    return float(ctrl.function(MODEL)(**args)["w_s_cmd"])


def test_hold_ratio_returns_the_held_speed():
    c = get_controller("hold-ratio")
    assert _call(c, w_s=3.25, dq=[0.1, 0.2], q_d=[0.0, 0.0]) == 3.25


def test_proportional_ratio_is_the_gear_speed_without_error_and_off_at_rest():
    c = ProportionalRatio()
    p = CobotParams()
    dq = np.array([0.3, -0.1])
    gear = ((p.r_r + p.r_s) * dq[0] - p.r_r * dq[1]) / p.r_s  # Eq. 4
    assert _call(c, dq=dq.tolist()) == pytest.approx(gear, rel=1e-14)
    assert _call(c, q_d=[0.0, 0.0]) == 0.0  # large error, but the human does not move


def test_prescribed_speed():
    c = get_controller("prescribed-speed")
    assert _call(c, t=0.5, gains=[1.0, 2.0, 0.5]) == pytest.approx(1.0 + 2.0 * np.sin(np.pi / 2))


def test_unknown_controller():
    with pytest.raises(ValueError, match="unknown controller 'pid'; choose one of"):
        get_controller("pid")
