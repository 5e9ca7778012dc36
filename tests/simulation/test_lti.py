"""python-control is imported only when an LTI object is used (it costs ~0.9 s)."""

from __future__ import annotations

import subprocess
import sys

import control
import numpy as np
import pytest

from cobot_design.simulation import Motor, Sensors, first_order_servo
from cobot_design.simulation._lti import stable_strictly_proper
from cobot_design.simulation.settings import MotorSettings, SensingSettings


def _modules_after(code: str) -> str:
    probe = "; import sys; print('control' in sys.modules, 'scipy.signal' in sys.modules)"
    return subprocess.run(
        [sys.executable, "-c", code + probe], capture_output=True, text=True, check=True
    ).stdout.strip()


def test_importing_the_simulation_does_not_import_python_control():
    assert _modules_after("import cobot_design.simulation") == "False False"


def test_a_default_run_does_not_import_python_control():
    # the default is the prototype's first-order 30 Hz filter, discretised directly
    code = (
        "import cobot_design as cd; r = cd.simulate('circle', t_f=0.05); "
        "assert r.metadata['sensors']['filter'] == 30.0"
    )
    assert _modules_after(code) == "False False"
    ideal = "import cobot_design as cd; r = cd.simulate('circle', t_f=0.05, settings='ideal')"
    assert _modules_after(ideal) == "False False"


def test_a_filter_imports_it_when_its_lti_object_is_asked_for():
    make = "from cobot_design.simulation import Sensors; s = Sensors.encoder(4096, 20.0); "
    assert _modules_after(make + "s.n_filter_states, s.discrete_filter(1e-3)") == "False False"
    assert _modules_after(make + "s.filter_system()") == "True True"


@pytest.mark.parametrize("T", [1e-4, 0.003, 0.01, 1 / 3, 0.07, 2.5])
def test_first_order_servo_without_python_control_is_python_controls(T):
    """The same realisation and description, to the bit, as ``ss(tf([1], [T, 1]))``."""
    direct, lti = Motor(T), Motor(first_order_servo(T))
    for name in ("A", "B", "C"):
        assert np.array_equal(getattr(direct, name), getattr(lti, name)), name
    assert direct.dc_gain == lti.dc_gain
    assert direct.describe() == lti.describe()
    ss = control.ss(first_order_servo(T))
    assert np.array_equal(direct.A, ss.A) and np.array_equal(direct.C, ss.C)
    assert MotorSettings.from_motor(direct) == MotorSettings.from_motor(lti)
    assert MotorSettings.from_motor(direct).time_constant == T


def test_default_motor_is_the_settings_motor():
    m = MotorSettings().motor()
    assert isinstance(m.servo, float) and m.servo == 0.01
    assert np.array_equal(m.A, Motor(first_order_servo()).A)


@pytest.mark.parametrize("bad", [0.0, -0.01, float("nan"), True, "fast"])
def test_bad_servo_time_constant(bad):
    with pytest.raises(ValueError, match="servo"):
        Motor(bad)


def test_filter_built_on_first_use_is_python_controls():
    s = Sensors(velocity="difference", filter=20.0)
    w = 2 * np.pi * 20.0
    ref = control.ss(control.tf([w], [1.0, w]))
    fs = s.filter_system()
    assert fs is s.filter_system()  # built once
    assert np.array_equal(fs.A, ref.A) and np.array_equal(fs.C, ref.C)
    lti = control.tf([w], [1.0, w])
    assert SensingSettings.from_sensors(Sensors(velocity="difference", filter=lti)).filter_num


def test_stable_strictly_proper_realises_and_names_the_system():
    ss = stable_strictly_proper("probe", control.tf([6.0], [1.0, 5.0, 6.0]))
    assert ss.nstates == 2 and np.all(np.asarray(ss.D) == 0)
    assert np.allclose(sorted(np.linalg.eigvals(ss.A).real), [-3.0, -2.0])
    with pytest.raises(ValueError, match="probe must be a transfer function or state space"):
        stable_strictly_proper("probe", control.frd([1.0, 1.0], [1.0, 2.0]))
    with pytest.raises(ValueError, match=r"probe must be strictly proper \(why\)"):
        stable_strictly_proper("probe", control.tf([1.0, 0.0], [1.0, 1.0]), " (why)")
