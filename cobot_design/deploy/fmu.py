r"""The cobot and its controller as FMI co-simulation FMUs (Simulink, OpenModelica, ...).

Two FMUs (FMI 2.0, or 3.0), sampled at the run's ``T_s``, so that the pair is the
simulator's loop cut at the zero-order hold:

- the **plant** (:func:`export_plant_fmu`): robot, gear, motor, human and encoders,
  the simulator's own halves of a sample (:attr:`Simulator.plant_function` and
  :attr:`Simulator.measure_function` of :mod:`cobot_design.simulation.loop`). Input
  ``w_s_cmd`` (rad/s; ``w_s_cmd_1..w_s_cmd_G`` for G > 1 gears), held over each
  sample; outputs ``q_meas_1..q_meas_N`` (encoder angles, rad), ``q_1..q_N`` (true
  angles, rad), ``dq_1..dq_N`` (true velocities, rad/s) and ``X``, ``Y`` (end effector,
  m) at the communication point. Everything else (robot, human, path, sensing, motor,
  ``T_s``) is compiled in, with the defaults of :func:`~cobot_design.simulate`;
- the **controller** (:func:`export_controller_fmu`): the on-board step of
  :mod:`cobot_design.deploy.onboard` (reference generation, time- or path-indexed,
  velocity estimator, law and speed limit; its ``core`` with the constants in the
  instance, so the gains can be tuned). Inputs ``q_meas_1..q_meas_N`` (rad; with ideal
  velocity sensing also ``dq_1..dq_N``, rad/s), output ``w_s_cmd`` (rad/s, the clipped
  command held over the sample), one tunable parameter per gain, named as the gains
  (``K11``, ...). Its output depends directly on its inputs (declared in the model
  structure): the command at ``t_k`` is computed from the inputs set at ``t_k``.

Co-simulation at the sample period ``h = T_s``, at each communication point ``t_k``:
set the controller's inputs from the plant's outputs, step the controller over
``[t_k, t_k + h]`` (it computes the command from the sample at ``t_k``), set the
plant's input from the controller's output, step the plant (it integrates under that
command to ``t_{k+1}``). This is the order of the simulator's step (module notes of
:mod:`cobot_design.simulation.loop`), so the pair reproduces
:func:`~cobot_design.simulate` for the same path, controller, human and settings. (So
does reading the controller's command before stepping it, as a master that follows the
declared feedthrough does.)

Both FMUs stop, by default, at the run's duration ``t_f``, which on a generated path
depends on the human (the time the human needs, with 25 % slack): give
:func:`export_controller_fmu` the plant's ``human`` (or an explicit ``t_f``) and the two
stop times agree.

A noisy human's force noise is the run's seeded sequence
(:meth:`~cobot_design.simulation.human.Human.noise`), tabulated in the plant FMU for the
run's duration ``t_f``: steps past it fail with a message (noise-free humans run for any
time).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._threads import builds_graphs
from .._validate import identifier as check_identifier
from ..codegen.c_text import render
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve
from ..simulation.human import Human, get_human
from ..simulation.run import PreparedRun, prepare, resolve_settings
from ..simulation.settings import RunSettings
from .fmu_build import build_fmu
from .fmu_model import FmiVersion, FmuModel, FmuVariable
from .onboard import onboard_step_for

__all__ = ["FmuExport", "export_plant_fmu", "export_controller_fmu", "PLANT_FMU_NAME"]

#: Default ``modelIdentifier`` of the plant FMU.
PLANT_FMU_NAME = "cobot_plant"


@dataclass(frozen=True)
class FmuExport:
    """What :func:`export_plant_fmu` or :func:`export_controller_fmu` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The ``.fmu`` file.
    identifier : str
        Its ``modelIdentifier``.
    inputs, outputs, parameters : tuple of str
        Variable names by causality.
    T_s : float
        Sample period, s (the default experiment's step).
    stop_time : float
        The default experiment's stop time, s (the run's ``t_f``).
    settings : dict
        The run settings compiled in (as recorded in a simulation result).
    """

    path: Path
    identifier: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[str, ...]
    T_s: float
    stop_time: float
    settings: dict[str, Any]


def _names(stem: str, n: int) -> list[str]:
    return [f"{stem}_{i + 1}" for i in range(n)]


def _command_names(n_gears: int) -> list[str]:
    return ["w_s_cmd"] if n_gears == 1 else _names("w_s_cmd", n_gears)


def _result(prep: PreparedRun, model: FmuModel, path: Path) -> FmuExport:
    by = {
        c: tuple(v.name for v in model.variables if v.causality == c)
        for c in ("input", "output", "parameter")
    }
    return FmuExport(
        path=path,
        identifier=model.identifier,
        inputs=by["input"],
        outputs=by["output"],
        parameters=by["parameter"],
        T_s=prep.T_s,
        stop_time=model.stop_time,
        settings=dict(prep.settings),
    )


def _prepare(
    path: str | os.PathLike[str] | Curve,
    controller: str | Controller,
    params: CobotParams | ChainParams | None,
    settings: RunSettings | str | None,
    overrides: dict[str, Any],
    q0: Any,
    dq0: Any,
    human: str | Human | None = None,
) -> PreparedRun:
    """The run structure as :func:`~cobot_design.simulate` prepares it (its human included)."""
    for key in ("backend", "progress", "log_every"):
        overrides.pop(key, None)
    run = resolve_settings(settings, human=human, **overrides)
    return prepare(
        path,
        controller,
        settings=run,
        params=params,
        q0=q0,
        dq0=dq0,
        motor=overrides.get("motor"),
        sensors=overrides.get("sensors"),
    )


def export_plant_fmu(
    out_dir: str | os.PathLike[str],
    path: str | os.PathLike[str] | Curve = "circle",
    human: str | Human | None = None,
    *,
    params: CobotParams | ChainParams | None = None,
    settings: RunSettings | str | None = None,
    q0: Any = None,
    dq0: Any = None,
    name: str = PLANT_FMU_NAME,
    fmi_version: FmiVersion = "2.0",
    **overrides: Any,
) -> FmuExport:
    """Write the plant FMU (robot, gear, motor, human, encoders) ``out_dir/NAME.fmu``.

    Parameters
    ----------
    out_dir : path-like
        Folder of the FMU (created if needed).
    path, human, params, settings, q0, dq0
        As in :func:`~cobot_design.simulate` (default: the circle, the ``"leader"``, the
        paper's robot, the ``"prototype"`` settings (the encoders), the run's own start).
    name : str
        ``modelIdentifier`` (a C identifier), the FMU's file name.
    fmi_version : {"2.0", "3.0"}
        FMI 2.0 or FMI 3.0 co-simulation (:func:`~.fmu_build.build_fmu`).
    **overrides
        Single settings, as in :func:`~cobot_design.simulate` (``t_f``, ``T_s``,
        ``sensors``, ``motor``, ``substeps``, ...).

    Returns
    -------
    FmuExport

    Raises
    ------
    ValueError
        Bad input, naming it.
    RuntimeError
        No C compiler, or the build failed.
    """
    check_identifier("name", name)
    prep = _prepare(
        path, RECOMMENDED_CONTROLLER, params, settings, dict(overrides), q0, dq0, human
    )
    sim, m = prep.sim, prep.model
    human_obj = get_human(prep.run_settings.human)
    z0, c, _ = prep.initial_vectors(human=human_obj)
    xp0, _ = sim.split_state(z0)
    n, g = m.n_links, m.n_gears
    fn_plant = _renamed(sim.plant_function, f"{name}_plant")
    fn_measure = _renamed(sim.measure_function, f"{name}_measure")
    q_meas0, q0v, dq0v, X0 = (np.asarray(v).ravel() for v in fn_measure(xp0, c))
    cmd = _command_names(g)
    variables = [
        FmuVariable(
            k, "input", "discrete", "sun-gear speed command, held over the sample", "rad/s", 0.0
        )
        for k in cmd
    ]
    variables += [
        FmuVariable(k, "output", "discrete", f"encoder angle of joint {i + 1}", "rad", q_meas0[i])
        for i, k in enumerate(_names("q_meas", n))
    ]
    variables += [
        FmuVariable(k, "output", "continuous", f"joint angle {i + 1}", "rad", q0v[i])
        for i, k in enumerate(_names("q", n))
    ]
    variables += [
        FmuVariable(k, "output", "continuous", f"joint velocity {i + 1}", "rad/s", dq0v[i])
        for i, k in enumerate(_names("dq", n))
    ]
    variables += [
        FmuVariable("X", "output", "continuous", "end effector x", "m", X0[0]),
        FmuVariable("Y", "output", "continuous", "end effector y", "m", X0[1]),
    ]
    vr = {v.name: i for i, v in enumerate(variables)}
    constants: dict[str, np.ndarray] = {"C": np.asarray(c, float), "X0": xp0}
    noisy = human_obj.noise_std > 0
    k_max, why = -1, ""
    if noisy:
        constants["NOISE"] = human_obj.noise(prep.n_samples).ravel()
        k_max = prep.n_samples
        why = (
            f"human {human_obj.name!r} has force noise, tabulated for the run's "
            f"t_f = {prep.settings['t_f']:g} s"
        )
    code = render(
        __package__,
        "fmu_plant.c",
        n=n,
        g=g,
        measure=fn_measure.name(),
        plant=fn_plant.name(),
        vr_q_meas=vr["q_meas_1"],
        vr_q=vr["q_1"],
        vr_dq=vr["dq_1"],
        vr_X=vr["X"],
        vr_u=vr[cmd[0]],
        seq_n=sim.seq.size,
        seq_t=sim.seq["t"].start,
        seq_noise=sim.seq["noise"].start,
        noisy=int(noisy),
    )
    model = FmuModel(
        identifier=name,
        description=(
            f"cobot plant: {m.n_links}-link robot, gear, motor, human {human_obj.name!r}, "
            f"encoders, path {prep.curve.name!r}; sampled at T_s = {prep.T_s:g} s"
        ),
        variables=tuple(variables),
        functions=(fn_plant, fn_measure),
        n_state=xp0.size,
        constants=constants,
        code=code,
        T_s=prep.T_s,
        stop_time=prep.settings["t_f"],
        k_max=k_max,
        k_max_why=why,
    )
    return _result(prep, model, build_fmu(model, out_dir, fmi_version))


def export_controller_fmu(
    out_dir: str | os.PathLike[str],
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    *,
    gains: dict[str, float] | Any = None,
    path: str | os.PathLike[str] | Curve = "circle",
    human: str | Human | None = None,
    params: CobotParams | ChainParams | None = None,
    settings: RunSettings | str | None = None,
    q0: Any = None,
    dq0: Any = None,
    name: str | None = None,
    fmi_version: FmiVersion = "2.0",
    **overrides: Any,
) -> FmuExport:
    """Write the controller FMU (estimator, reference, law, limit) ``out_dir/NAME.fmu``.

    Parameters
    ----------
    out_dir : path-like
        Folder of the FMU (created if needed).
    controller : str or Controller
        A registered name or a controller.
    gains : dict or sequence, optional
        The gains' start values (the tunable parameters'; the controller's defaults).
    path, params, settings, q0, dq0
        As in :func:`~cobot_design.simulate`; the path is the reference's, and the
        initial state (estimator, reference progress, held command) is the run's.
    human : str or Human, optional
        The human of the run, as given to :func:`export_plant_fmu` (default: the
        settings', the ``"leader"``). The controller does not depend on it, but the
        run's default duration does (on a generated path, the time this human needs,
        :func:`~cobot_design.paths.generate.traversal_duration`): with the plant's
        human the two FMUs get the same stop time.
    name : str, optional
        ``modelIdentifier`` (default: the controller's name with ``-`` -> ``_``).
    fmi_version : {"2.0", "3.0"}
        FMI 2.0 or FMI 3.0 co-simulation (:func:`~.fmu_build.build_fmu`).
    **overrides
        Single settings, as in :func:`~cobot_design.simulate`.

    Returns
    -------
    FmuExport

    Raises
    ------
    ValueError
        Bad input, naming it.
    RuntimeError
        No C compiler, or the build failed.
    """
    # the human sets the default t_f only (the plant's stop time, as simulate's duration)
    prep = _prepare(path, controller, params, settings, dict(overrides), q0, dq0, human)
    ctrl = prep.controller
    name = ctrl.name.replace("-", "_") if name is None else name
    check_identifier("name", name)
    sim, m = prep.sim, prep.model
    step = onboard_step_for(prep, gains, name=name)
    z0, c, _ = prep.initial_vectors(gains=gains)
    xc0, k_vec = step.state0, np.asarray(step.constants, dtype=float)
    # the step's constants start with the simulator's (layout sim.c): the gains among them
    assert np.array_equal(k_vec[: c.size], c) and np.array_equal(xc0, sim.split_state(z0)[1])
    n, g = m.n_links, m.n_gears
    fn = _renamed(step.core, f"{name}_step_core")
    ideal = step.ideal_velocity
    u0, qm0 = z0[sim.z["u"]], z0[sim.z["q_prev"]]
    gain_vec = c[sim.c["gains"]]
    variables = [
        FmuVariable(k, "input", "discrete", f"encoder angle of joint {i + 1}", "rad", qm0[i])
        for i, k in enumerate(_names("q_meas", n))
    ]
    if ideal:
        variables += [
            FmuVariable(
                k,
                "input",
                "continuous",
                f"joint velocity {i + 1} (ideal velocity sensing)",
                "rad/s",
                z0[sim.z["dq"]][i],
            )
            for i, k in enumerate(_names("dq", n))
        ]
    cmd = _command_names(g)
    variables += [
        FmuVariable(
            k, "output", "discrete", "sun-gear speed command, held over the sample", "rad/s", u0[i]
        )
        for i, k in enumerate(cmd)
    ]
    variables += [
        FmuVariable(k, "parameter", "tunable", f"gain {k} of {ctrl.name}", None, gain_vec[i])
        for i, k in enumerate(ctrl.gain_names)
    ]
    vr = {v.name: i for i, v in enumerate(variables)}
    code = render(
        __package__,
        "fmu_controller.c",
        n=n,
        g=g,
        n_gains=len(ctrl.gain_names),
        gain_offset=sim.c["gains"].start,
        controller=fn.name(),
        vr_q_meas=vr["q_meas_1"],
        vr_dq=vr.get("dq_1", 0),
        vr_u=vr[cmd[0]],
        vr_gains=vr[ctrl.gain_names[0]] if ctrl.gain_names else 0,
        ideal_velocity=int(ideal),
    )
    model = FmuModel(
        identifier=name,
        description=(
            f"cobot controller {ctrl.name!r} ({prep.settings['reference']}-indexed "
            f"reference along {prep.curve.name!r}, {n} links); sampled at "
            f"T_s = {prep.T_s:g} s"
        ),
        variables=tuple(variables),
        functions=(fn,),
        n_state=xc0.size + k_vec.size,
        constants={"C": k_vec, "X0": xc0},
        code=code,
        T_s=prep.T_s,
        stop_time=prep.settings["t_f"],
        feedthrough=True,
    )
    return _result(prep, model, build_fmu(model, out_dir, fmi_version))


@builds_graphs
def _renamed(f: Any, name: str) -> Any:
    """``f`` (an SX Function) under another name, for unique symbols in the binary."""
    import casadi as ca

    ins = f.sx_in()
    return ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out())
