"""Extending the toolbox through its public API only: a toy controller, human and path.

Nothing outside this file is edited: the controller is added with ``register_controller``,
the human model (a new force law) with ``register_human``, and both run through
``simulate``, ``tune`` (a tiny budget) and the controller's C export; the path is added
with ``register_path`` and runs by its name through ``simulate``, the command line and a
tuning configuration (docs/design-notes.md, "Where things live").
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

from cobot_design import simulate
from cobot_design.cli import main
from cobot_design.control import Controller
from cobot_design.control.registry import CONTROLLERS, register_controller
from cobot_design.deploy import export_controller_c
from cobot_design.model.numeric import numeric_model
from cobot_design.paths import PATHS, Curve, parametric_curve, register_path
from cobot_design.simulation.human import HUMANS, HumanModel, human_param, register_human
from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    tune,
)
from cobot_design.tuning.config import load_config
from tests.codegen._clib import CC, CFLAGS, needs_cc
from tests.paths._path_contract import check_curve, check_simulates, check_start_reachable


class GearFollower(Controller):
    """Toy law: the gear speed the joints already have, times a gain ``k`` (-)."""

    name = "toy-gear-follower"
    gain_names = ("k",)
    gains = np.array([0.9])
    n_memory = 0
    runtime_params = True

    def law(self, model, io, gains, memory):
        """``w_s = k S^-1 A dq`` (Eq. (4) of the paper, scaled)."""
        return gains[0] * ca.mtimes(self.gear_ratio(model, io), io.dq), memory


@dataclass(frozen=True)
class SpringHand(HumanModel):
    """Toy force law: a spring toward the aimed point and a constant sideways push."""

    law: ClassVar[str] = "toy-spring-hand"
    name: str = "toy-spring"
    stiffness: float = human_param(150.0, "nonnegative", "N/m")
    side: tuple[float, float] = human_param((0.0, 0.2), "real", "N")

    @classmethod
    def force(cls, p, inputs):
        """``F = K (X_h - X) + side + n``."""
        return p["stiffness"] * (inputs.X_h - inputs.X) + p["side"] + inputs.noise


def quarter_arc() -> Curve:
    """Toy path: a quarter turn of radius 0.06 m about (0.40, -0.10) m in 10 s (open)."""
    return parametric_curve(
        lambda s: ca.vertcat(0.40 + 0.06 * ca.cos(s), -0.10 + 0.06 * ca.sin(s)),
        0.0,
        np.pi / 2,
        t_f=10.0,
        name="toy-quarter-arc",
    )


@pytest.fixture
def toy_path():
    """Register the toy path (lazily: a factory) for one test; removed afterwards."""
    assert "toy-arc" not in PATHS
    register_path("toy-arc", quarter_arc)
    yield "toy-arc"
    del PATHS["toy-arc"]


@pytest.fixture
def toys(monkeypatch):
    """Register the toys for one test; the registries are restored afterwards."""
    monkeypatch.setitem(CONTROLLERS, GearFollower.name, None)  # restored (absent) after
    monkeypatch.setitem(HUMANS, "toy-spring", HUMANS.get("toy-spring"))
    register_controller(GearFollower.name, GearFollower)
    register_human(SpringHand(), overwrite=True)


def test_toys_simulate_with_their_own_law(toys):
    r = simulate("circle", GearFollower.name, "toy-spring", t_f=0.3)
    assert r.status in ("ok", "incomplete") and np.all(np.isfinite(r.q))
    # sample 0: the robot at rest on the path's start, the aimed point there too
    assert np.allclose(r.F[0], 150.0 * (r.X_d[0] - r.X[0]) + [0.0, 0.2], atol=1e-12)
    assert r.metadata["human"]["law"] == "toy-spring-hand"
    assert GearFollower.name in str(r.metadata["controller"])
    # the human's parameters are runtime constants: a stiffer one shares the loop
    stiff = simulate("circle", GearFollower.name, SpringHand(stiffness=300.0), t_f=0.3)
    assert np.allclose(stiff.F[0], 300.0 * (stiff.X_d[0] - stiff.X[0]) + [0, 0.2], atol=1e-12)


def test_toys_tune_on_a_tiny_budget(toys):
    train = ScenarioSet([Scenario("toy", "circle", human="toy-spring", t_f=0.3)])
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0)  # 0.3 s cannot finish the path
    problem = TuningProblem(
        GearFollower.name, gain_variables(["k"], [0.9], [(0.5, 1.5)]), train, requirements=req
    )
    res = tune(problem, "coordinate", budget=5, options={"n_grid": 3})
    assert res.nfev == 5 and 0.5 <= res.x[0] <= 1.5 and np.isfinite(res.fun)
    assert res.fun <= res.fun0  # the start is among the evaluated designs


@needs_cc
def test_toy_controller_exports_to_c_that_matches_casadi(toys, tmp_path):
    out = export_controller_c(GearFollower.name, tmp_path, gains=[1.1], sensors=None)
    build = subprocess.run(
        ["make", f"CC={CC}", f"CFLAGS={' '.join(CFLAGS)}", "example"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run(["./example"], cwd=tmp_path, capture_output=True, text=True, check=True)
    got = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])
    # main.c's loop: the measured angles and velocities of its table into the law
    ex, f = out.example, out.casadi_functions[f"{out.name}_controller"]
    want = []
    for k in range(len(ex["t"])):
        q, dq = ex["q_meas"][k], ex["dq_true"][k]
        args = [q, dq, np.zeros(1), ex["q_d"][k], ex["dq_d"][k], ex["X_d"][k], ex["dX_d"][k]]
        w, _ = f(*args, ex["t"][k], np.zeros(0))
        want.append(np.r_[k, dq, np.array(w).ravel()])
    want = np.array(want)
    assert got.shape == want.shape
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    # and it is the toy law with the gain compiled in: 1.1 S^-1 A dq
    A, S = numeric_model().gear_matrix()
    law = [1.1 * np.linalg.solve(S, A @ dq).item() for dq in ex["dq_true"]]
    assert np.allclose(got[:, 3], law, rtol=1e-12) and abs(got[0, 3]) > 0.1


def test_toy_path_keeps_the_path_contract_and_simulates_by_name(toy_path):
    curve = check_curve(toy_path)  # the contract every registered path keeps
    check_start_reachable(curve)
    check_simulates(toy_path)
    r = simulate(toy_path, t_f=0.5)  # the recommended controller, from the path's start
    assert np.allclose(r.X_d[0], [0.46, -0.10], atol=1e-12) and r.metadata["path"] == toy_path
    assert not curve.closed and curve.t_f == 10.0


def test_toy_path_runs_from_the_command_line(toy_path, tmp_path, capsys):
    assert main(["simulate", "--help"]) == 0
    assert "toy-arc" in capsys.readouterr().out  # --help lists the registered path
    out = tmp_path / "sim"
    rc = main(["simulate", "--path", toy_path, "--t-f", "0.5", "--no-plots", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    meta = json.loads((out / "result.json").read_text())["metadata"]
    assert meta["path"] == toy_path
    rc = main(["simulate", "--path", "toy-arcs", "--t-f", "0.5", "--out", str(tmp_path / "x")])
    assert rc == 2 and "circle, ellipse, toy-arc" in capsys.readouterr().err
    # the on-board C step holds the reference along the named path
    c_dir = tmp_path / "c"
    argv = ["export-c", "--controller", "hold-ratio", "--onboard", "--path", toy_path]
    assert main([*argv, "--no-example", "--out", str(c_dir)]) == 0
    assert "time-indexed reference along 'toy-arc'" in capsys.readouterr().out
    assert (c_dir / "hold_ratio.c").is_file()


def test_toy_path_in_a_tuning_configuration(toy_path, tmp_path, capsys):
    config = tmp_path / "tune.toml"  # beside the config: "toy-arc" is a name, not a file
    config.write_text(
        """
controller = "proportional-ratio"
method = "cma"
budget = 4
[variables.k_p]
lower = 1.0
upper = 4.0
start = 2.0
[train]
base = { path = "toy-arc", t_f = 0.3, human = "leader", seed = 1 }
[held_out]
base = { path = "toy-arc", t_f = 0.3, human = "noisy-leader", seed = 2 }
"""
    )
    cfg = load_config(config)
    assert [s.path for s in (*cfg.train, *cfg.held_out)] == [toy_path, toy_path]
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "gains.json").read_text())["controller"] == "proportional-ratio"
