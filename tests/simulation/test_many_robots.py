"""Several robots in one process: each run uses its own robot's parameters.

The compiled loop's in-memory cache is keyed by the structure; the robot's parameters
are runtime inputs of the step (its constants ``c["p"]``), read there by the plant and by
every built-in controller. A run of robot B after a run of robot A must equal a run of
robot B in a process that never saw A (here: after ``clear_cache()``), for every
registered controller, sequentially and from threads.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

import cobot_design as cd
from cobot_design.control import Controller
from cobot_design.control.registry import CONTROLLERS, get_controller
from cobot_design.control.testing import ProportionalRatio
from cobot_design.simulation import clear_cache, prepare, simulate

#: Robot B of the issue: other lengths, other gear radii, masses doubled.
ROBOT_B = cd.CobotParams(
    L1=0.4, L2=0.3, r_r=0.03, r_s=0.01, m1=2 * cd.CobotParams().m1, m2=2 * cd.CobotParams().m2
)

CONTROLLER_NAMES = sorted(set(CONTROLLERS) | {"proportional-ratio"})


def _controller(name: str) -> Controller:
    return ProportionalRatio() if name == "proportional-ratio" else get_controller(name)


def _run(name: str, params: cd.CobotParams | None, t_f: float = 0.5):
    return simulate("circle", _controller(name), "leader", params=params, t_f=t_f)


def _same(a, b) -> None:
    assert a.status == b.status
    for field in ("q", "dq", "w_s", "w_s_cmd", "X", "path_error"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@pytest.fixture(scope="module")
def robot_b_alone():
    """Robot B's runs, each in a cache that never saw another robot."""
    out = {}
    for name in CONTROLLER_NAMES:
        clear_cache()
        out[name] = _run(name, ROBOT_B)
    clear_cache()
    return out


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_robot_b_after_robot_a_equals_robot_b_alone(name, robot_b_alone):
    _run(name, None)  # robot A (Table 1) builds and caches the loop first
    _same(_run(name, ROBOT_B), robot_b_alone[name])


def test_robot_b_in_threads_beside_robot_a(robot_b_alone):
    name = "velocity-ratio"
    clear_cache()
    with ThreadPoolExecutor(max_workers=4) as ex:
        runs = list(ex.map(lambda p: _run(name, p), [None, ROBOT_B, None, ROBOT_B]))
    _same(runs[1], robot_b_alone[name])
    _same(runs[3], robot_b_alone[name])
    _same(runs[0], runs[2])


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_logged_command_is_robot_b_controller_offline(name):
    """Every logged command equals the law built for robot B's numbers, evaluated offline."""
    ctrl = _controller(name)
    assert ctrl.n_memory == 0
    _run(name, None, t_f=0.2)  # robot A first
    r = _run(name, ROBOT_B, t_f=0.2)
    f = ctrl.function(cd.numeric_model(ROBOT_B))
    k = np.arange(1, r.t.size)
    u = f(
        q=r.q_meas[k].T,
        dq=r.dq_meas[k].T,
        w_s=r.w_s_applied[k - 1].T,
        q_d=r.q_d[k].T,
        dq_d=r.dq_d[k].T,
        X_d=r.X_d[k].T,
        dX_d=r.dX_d[k].T,
        t=r.t[k][None, :],
        gains=np.asarray(r.metadata["gains"]),
        memory=np.zeros(0),
    )["w_s_cmd"]
    np.testing.assert_allclose(r.w_s_cmd[k].T, np.array(u), rtol=1e-9, atol=1e-12)


class _BakedGear(Controller):
    """A third-party law that reads the model's numbers (bakes them in)."""

    name = "baked-gear"
    gain_names = ()
    gains = np.zeros(0)

    def law(self, model, io, gains, memory):
        A, S = model.gear_matrix()
        return ca.mtimes(ca.DM(np.linalg.solve(S, A)), io.dq), memory


def test_controller_that_bakes_parameters_gets_one_loop_per_robot():
    assert _BakedGear.runtime_params is False  # the safe default
    clear_cache()
    b_alone = simulate("circle", _BakedGear(), "leader", params=ROBOT_B, t_f=0.3)
    clear_cache()
    sim_a = prepare("circle", _BakedGear(), t_f=0.3).sim
    sim_b = prepare("circle", _BakedGear(), params=ROBOT_B, t_f=0.3).sim
    assert sim_a is not sim_b
    _same(simulate("circle", _BakedGear(), "leader", params=ROBOT_B, t_f=0.3), b_alone)


def test_builtin_controllers_share_one_loop_across_robots():
    clear_cache()
    for name in CONTROLLER_NAMES:
        sim_a = prepare("circle", _controller(name), t_f=0.3).sim
        sim_b = prepare("circle", _controller(name), params=ROBOT_B, t_f=0.3).sim
        assert sim_a is sim_b, name


def test_controller_function_with_and_without_symbolic_parameters_agree():
    """``io.p = None`` (numbers bound, C export) and symbolic ``p`` give the same law."""
    model = cd.numeric_model(ROBOT_B)
    rng = np.random.default_rng(3)
    for name in CONTROLLER_NAMES:
        ctrl = _controller(name)
        f_num = ctrl.function(model)
        io = cd.control.ControllerIO.symbols(2)
        p = ca.SX.sym("p", model.p.size)
        io = cd.control.ControllerIO(**{**vars(io), "p": p})
        g = ca.SX.sym("g", len(ctrl.gain_names))
        mem = ca.SX.sym("m", ctrl.n_memory)
        u, _ = ctrl.law(model, io, g, mem)
        f_sym = ca.Function(
            "f", [io.q, io.dq, io.w_s, io.q_d, io.dq_d, io.X_d, io.dX_d, io.t, g, mem, p], [u]
        )
        for _ in range(20):
            args = [
                rng.normal(size=2),
                rng.normal(size=2),
                rng.normal(size=1),
                rng.normal(size=2),
                rng.normal(size=2),
                rng.normal(size=2) * 0.1,
                rng.normal(size=2) * 0.1,
                rng.uniform(0, 10),
                ctrl.gains,
                np.zeros(ctrl.n_memory),
            ]
            a = np.array(f_num(*args)[0]).ravel()
            b = np.array(f_sym(*args, model.p)).ravel()
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12, err_msg=name)


def test_different_structures_built_from_threads_equal_sequential_runs():
    """CasADi graph construction is serialised (cobot_design._threads.CASADI_LOCK).

    Threads building loops of different structures at once corrupted CasADi's state
    (a crashed tuning run, a dead notebook kernel); each run here must equal the same
    run built alone.
    """
    cases = [
        ("circle", "velocity-ratio", "time"),
        ("ellipse", "cartesian", "path"),
        ("circle", "classical", "path"),
        ("ellipse", "velocity-ratio-no-omega", "time"),
        ("circle", "cartesian-dls", "time"),
        ("ellipse", "proportional-ratio", "path"),
    ]

    def run(case):
        path, name, ref = case
        return simulate(path, _controller(name), "leader", t_f=0.3, reference=ref)

    clear_cache()
    alone = [run(c) for c in cases]
    for _ in range(2):
        clear_cache()
        with ThreadPoolExecutor(max_workers=len(cases)) as ex:
            together = list(ex.map(run, cases))
        for a, b in zip(alone, together, strict=True):
            _same(a, b)


def test_the_model_cache_is_bounded():
    import importlib

    cache = importlib.import_module("cobot_design.simulation._run_cache")  # the module

    for k in range(cache.MODELS_SIZE + 5):
        cache.numeric_model_of(cd.CobotParams(m1=1.0 + 0.01 * k))
    assert len(cache.MODELS) == cache.MODELS_SIZE
