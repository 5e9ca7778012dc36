r"""Put a controller on the robot: C99 code for the controller and its velocity estimator.

:func:`export_controller_c` writes, into one folder, through
:func:`~cobot_design.codegen.export_c` (CasADi code generation; ``#include <math.h>``
only; no heap: every array is the caller's):

- ``NAME.c``, ``NAME.h`` with, for ``NAME`` = the controller's name (``-`` -> ``_``):

  ``NAME_controller``
      the control law of :meth:`~cobot_design.control.Controller.function`,
      ``(q, dq, w_s, q_d, dq_d, X_d, dX_d, t[, gains], memory) -> (w_s_cmd,
      memory_next)``; the gains compiled in as constants (default) or a runtime input;
  ``NAME_estimator``
      the velocity estimator of the sensing model
      (:func:`~cobot_design.deploy.velocity_estimator_function`): backward difference
      and the discretised low-pass filter, ``(q_meas, state) -> (dq_hat, state_next)``;
  ``NAME_estimator_init``
      its initial state, ``(q_meas, dq0) -> state``;

- ``main.c``: the board's loop over a few recorded samples (encoder counts and
  reference): read encoders -> estimator -> controller -> clip -> motor command,
  printing ``dq_hat`` and ``w_s_cmd`` per sample (``%.17g``);
- ``Makefile`` and ``README.md`` (the arguments with units and order, work-array sizes,
  the loop, the compiled-in constants).

The loop each sample ``k`` (period ``T_s``), as the simulation runs it
(:mod:`cobot_design.simulation.loop`)::

    q        = resolution * counts            (+ calibration offset), rad
    dq_hat   = NAME_estimator(q, est)          est <- state_next
    w_s_cmd  = NAME_controller(q, dq_hat, w_s, q_d, dq_d, X_d, dX_d, t, [gains,] mem)
    w_s      = clip(w_s_cmd, -w_max, w_max)    mem <- memory_next
    send w_s to the motor, hold it until k + 1

where ``w_s`` passed in is the command held since the previous sample (both paper
controllers are incremental, docs/design-notes.md 4.1) and the reference
``q_d, dq_d, X_d, dX_d`` comes from the board's own path (the paper's Eqs. 11, 12 and
inverse kinematics).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Eqs. (2)-(5) (classical controller) and (4)-(10) (velocity-ratio controller).
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np

from .._io import atomic_write_text
from .._validate import identifier
from .._version import __version__
from .._versions import casadi_version
from ..codegen.c_export import CFunctionInfo, export_c
from ..codegen.c_text import makefile, parameter_note, render
from ..control.base import CONTROLLER_INPUTS, Controller
from ..control.registry import CONTROLLERS, get_controller
from ..model.numeric import NumericModel, numeric_model
from ..params import CobotParams
from ..simulation.sensors import Sensors
from ..simulation.settings import PRESETS
from .estimator import velocity_estimator_function, velocity_estimator_init

__all__ = [
    "ControllerCExport",
    "DEFAULT_T_S",
    "DEFAULT_MOTOR_SPEED_LIMIT",
    "default_sensors",
    "export_controller_c",
]

#: Sample period of the "prototype" run-settings preset, s (1 kHz controller).
DEFAULT_T_S = PRESETS["prototype"].timing.T_s
#: Motor speed limit of the "prototype" preset, rad/s (``main.c`` clips to it).
DEFAULT_MOTOR_SPEED_LIMIT = PRESETS["prototype"].motor.speed_limit

#: Units of the gains of the registered controllers, by gain name.
_GAIN_UNITS = {
    "K11": "1/s",
    "K12": "1/s",
    "K21": "-",
    "K22": "-",
    "G_V1": "-",
    "G_V2": "-",
    "G_R1": "1/m",
    "G_R2": "1/m",
    "k_R": "1/m",
    "k_p": "1/rad",
    "offset": "rad/s",
    "amplitude": "rad/s",
    "frequency": "Hz",
}

_N_EXAMPLE = 20
#: Where the files came from when no command line gives them (:func:`_cli_flags`).
_API_NOTE = "export_controller_c(...) of the Python API (the CLI cannot give these options)"


def default_sensors() -> Sensors:
    """The sensing of the "prototype" preset: 16384 counts/rev, 30 Hz first-order filter.

    Returns
    -------
    Sensors
        Encoders with finite-difference velocities through the filter
        (:data:`cobot_design.simulation.settings.PRESETS`).
    """
    return PRESETS["prototype"].sensing.sensors()


@dataclass(frozen=True)
class ControllerCExport:
    """What :func:`export_controller_c` wrote, and the Functions it generated from.

    Attributes
    ----------
    out_dir : pathlib.Path
        The folder.
    name : str
        Base name: ``NAME.c``, ``NAME.h``, functions ``NAME_controller``,
        ``NAME_estimator``, ``NAME_estimator_init``.
    source, header : pathlib.Path
        The generated C file and header.
    files : tuple of pathlib.Path
        Every file written.
    functions : tuple of CFunctionInfo
        Signatures and work-array sizes, controller first.
    casadi_functions : dict of str to casadi.Function
        The exported Functions by C name (exactly what the C code computes).
    controller : str
        Name of the controller (``Controller.name``).
    gain_names : tuple of str
        Names of the gains, in the order of the ``gains`` input.
    gains : numpy.ndarray
        The compiled-in gains, or (with ``gains_as_input``) the values ``main.c``
        passes.
    gains_as_input : bool
        Whether the gains are a runtime input of ``NAME_controller``.
    T_s : float
        Sample period the estimator is discretised at, s.
    sensors : dict
        The sensing model (``Sensors.describe()``), empty without estimator.
    example : dict of str to numpy.ndarray
        The samples ``main.c`` runs: ``counts`` (or ``q_meas``), ``q_d``, ``dq_d``,
        ``X_d``, ``dX_d``, ``t``, ``dq0`` (estimator initialisation), ``w_max``.
    """

    out_dir: Path
    name: str
    source: Path
    header: Path
    files: tuple[Path, ...]
    functions: tuple[CFunctionInfo, ...]
    casadi_functions: dict[str, ca.Function]
    controller: str
    gain_names: tuple[str, ...]
    gains: np.ndarray
    gains_as_input: bool
    T_s: float
    sensors: dict[str, Any]
    example: dict[str, np.ndarray]


def _bind_gains(f: ca.Function, gains: np.ndarray, name: str) -> ca.Function:
    """``f`` with its ``gains`` input replaced by constants (the other inputs kept)."""
    k = f.index_in("gains")
    ins = f.sx_in()
    args = list(ins)
    args[k] = ca.SX(ca.DM(gains.reshape(-1, 1)))
    outs = f.call(args)
    keep = [i for i in range(f.n_in()) if i != k]
    return ca.Function(
        name,
        [ins[i] for i in keep],
        outs,
        [f.name_in(i) for i in keep],
        f.name_out(),
    )


def _gain_text(controller: Controller, gains: np.ndarray, sep: str) -> str:
    pairs = zip(controller.gain_names, gains, strict=True)
    return ", ".join(f"{k}{sep}{float(v)!r}" for k, v in pairs)


def _filter_text(sensors: Sensors) -> str:
    f = sensors.filter
    if f is None:
        return "none: raw difference"
    if isinstance(f, float):
        return f"first order, cut-off {f!r} Hz"
    return f"continuous transfer function {str(f).strip()!r}"


def _cli_flags(
    name: str,
    model: NumericModel,
    controller: Controller,
    gains: np.ndarray,
    gains_as_input: bool,
    T_s: float,
    sensors: Sensors | None,
) -> str:
    """The ``cobot-design export-c`` command that writes the same files (if one does)."""
    api = _API_NOTE
    if controller.name not in CONTROLLERS or not isinstance(model.params, CobotParams):
        return api
    if model.params != CobotParams():
        return api
    cmd = f"cobot-design export-c --controller {controller.name}"
    if name != controller.name.replace("-", "_"):
        cmd += f" --name {name}"
    if gains_as_input:
        cmd += " --gains-as-input"
    elif not np.array_equal(gains, get_controller(controller.name).gains):
        cmd += " --gains " + " ".join(repr(float(g)) for g in gains)
    if sensors is None:
        cmd += " --no-estimator"
    elif not isinstance(sensors.filter, (float, type(None))) or sensors.counts_per_rev is None:
        return api
    else:
        proto = default_sensors()  # the command line's defaults
        if sensors.counts_per_rev != proto.counts_per_rev:
            cmd += f" --counts-per-rev {sensors.counts_per_rev}"
        if sensors.filter != proto.filter:
            cmd += f" --cutoff-hz {sensors.filter or 0}"
    if float(T_s) != DEFAULT_T_S:
        cmd += f" --sample-period {float(T_s)!r}"
    return cmd


def _signal_docs(
    model: NumericModel, controller: Controller, has_estimator: bool = True
) -> list[tuple[str, str, str]]:
    """(name, length, meaning with units) of each controller input and output."""
    n, g = model.n_links, model.n_gears
    qs = ", ".join(f"q{i}" for i in range(1, n + 1))
    return [
        ("q", str(n), f"measured joint angles ({qs}), rad; q2 relative to link 1"),
        (
            "dq",
            str(n),
            "estimated joint velocities, rad/s (NAME_estimator's dq_hat)"
            if has_estimator
            else "joint velocities measured on the board, rad/s",
        ),
        ("w_s", str(g), "motor (sun gear) speed command held since the last sample, rad/s"),
        ("q_d", str(n), "desired joint angles (inverse kinematics of X_d), rad"),
        ("dq_d", str(n), "desired joint velocities, rad/s"),
        ("X_d", "2", "desired end-effector position (x, y), m"),
        ("dX_d", "2", "desired end-effector velocity, m/s"),
        ("t", "1", "time since the start of the task, s"),
        (
            "gains",
            str(len(controller.gain_names)),
            ", ".join(f"{k} [{_GAIN_UNITS.get(k, 'see docs')}]" for k in controller.gain_names)
            or "(none)",
        ),
        (
            "memory",
            str(controller.n_memory),
            "controller state from the last sample's memory_next (zeros at start)",
        ),
        ("w_s_cmd", str(g), "OUT: new motor speed command, rad/s (clip, send, hold)"),
        ("memory_next", str(controller.n_memory), "OUT: controller state for the next sample"),
    ]


def _header_doc(
    name: str,
    model: NumericModel,
    controller: Controller,
    gains: np.ndarray,
    gains_as_input: bool,
    T_s: float,
    sensors: Sensors | None,
    flag: str,
) -> str:
    ins = [s for s in CONTROLLER_INPUTS if s != "gains" or gains_as_input]
    lines = [
        f"Controller {controller.name!r} ({type(controller).__name__}); SI units, angles in rad.",
        *textwrap.wrap(parameter_note(model.params, True), 84),
        *textwrap.wrap(f"These files were written by (regenerate with): {flag}", 84),
        "",
        f"{name}_controller: arg[i] in this order:",
        f"  {', '.join(ins)}  ->  w_s_cmd, memory_next",
    ]
    for sig, length, text in _signal_docs(model, controller, sensors is not None):
        if sig == "gains" and not gains_as_input:
            continue
        lines.append(f"  {sig:<11} [{length}] {text.replace('NAME', name)}")
    gtxt = _gain_text(controller, gains, "=")
    if not gains_as_input:
        lines.append(f"  gains compiled in: {gtxt or '(none)'}")
    if sensors is not None:
        n, nf = model.n_links, sensors.n_filter_states
        lines += [
            "",
            f"{name}_estimator: (q_meas[{n}], state[{n * (1 + nf)}]) -> (dq_hat[{n}], "
            f"state_next[{n * (1 + nf)}])",
            f"  backward difference over T_s = {float(T_s)!r} s, then the low-pass filter",
            f"  ({_filter_text(sensors)}) discretised at T_s;",
            f"  state = [q_prev ({n}); filter states ({n} x {nf})]; copy state_next to",
            "  state after each call.",
            f"{name}_estimator_init: (q_meas[{n}], dq0[{n}]) -> state: first reading,",
            "  dq0 = 0 at rest.",
            "",
            "Each sample: q = resolution * counts; estimator; controller (w_s = command held",
            "since the last sample); clip w_s_cmd to the motor limit; send; hold.",
        ]
    return "\n".join(lines)


def _example(
    model: NumericModel, sensors: Sensors | None, T_s: float, n_samples: int = _N_EXAMPLE
) -> dict[str, np.ndarray]:
    """Samples for ``main.c``: the arm moving at constant joint speed from Table 2's pose.

    The true angles ``q(t) = q0 + v t`` (``q0`` of the paper's circle, Table 2,
    ``v = (0.3, -0.5)`` rad/s) are read by the encoders; the reference runs 0.01 rad
    ahead on joint 1 and behind on joint 2, ``X_d``, ``dX_d`` by forward kinematics.
    """
    n = model.n_links
    q0 = np.resize(np.array([-1.2675, -4.5396]), n)
    v = np.resize(np.array([0.3, -0.5]), n)
    t = T_s * np.arange(n_samples)
    q_true = q0 + np.outer(t, v)
    offset = np.resize(np.array([0.01, -0.01]), n)
    q_d = q_true + offset
    dq_d = np.tile(v, (n_samples, 1))
    X_d = np.array([model.forward_kinematics(qk) for qk in q_d])
    dX_d = np.array([model.jacobian(qk) @ v for qk in q_d])
    ex: dict[str, np.ndarray] = {"t": t, "q_d": q_d, "dq_d": dq_d, "X_d": X_d, "dX_d": dX_d}
    if sensors is not None and sensors.counts_per_rev is not None:
        ex["counts"] = np.floor(q_true / sensors.resolution + 0.5).astype(np.int64)
        ex["resolution"] = np.array(sensors.resolution)
    else:
        ex["q_meas"] = q_true
    ex["dq_true"] = np.tile(v, (n_samples, 1))
    ex["dq0"] = v.copy()
    ex["w_max"] = np.array(DEFAULT_MOTOR_SPEED_LIMIT)
    return ex


def _c_table(ctype: str, cname: str, rows: np.ndarray, comment: str) -> str:
    rows = np.atleast_2d(rows)
    fmt = (lambda x: f"{int(x)}LL") if ctype == "long long" else (lambda x: repr(float(x)))
    body = ",\n".join("  {" + ", ".join(fmt(x) for x in r) + "}" for r in rows)
    decl = f"static const {ctype} {cname}[N_SAMPLES][{rows.shape[1]}]"
    return f"/* {comment} */\n{decl} = {{\n{body}\n}};\n"


def _main_c(
    name: str,
    model: NumericModel,
    controller: Controller,
    infos: dict[str, CFunctionInfo],
    ex: dict[str, np.ndarray],
    gains: np.ndarray,
    gains_as_input: bool,
    has_estimator: bool,
) -> str:
    """The example ``main.c``: the board's loop over the recorded samples, in stages."""
    ctl = f"{name}_controller"
    est, ini = f"{name}_estimator", f"{name}_estimator_init"
    read = (
        "q[i] = ENCODER_RESOLUTION * (casadi_real)counts[k][i];"
        if "counts" in ex
        else "q[i] = q_meas_table[k][i];"
    )
    L = _main_prologue(name, model, controller, ex)
    L += _main_tables(ex, gains, gains_as_input, has_estimator)
    L += ["", "int main(void) {"]
    L += _main_declarations(ctl, est, ini, infos, has_estimator)
    L += _main_start(model, ex, read, ini, has_estimator)
    L += _main_loop(read, ctl, est, gains_as_input, has_estimator)
    return "\n".join(L)


def _main_prologue(
    name: str, model: NumericModel, controller: Controller, ex: dict[str, np.ndarray]
) -> list[str]:
    """The comment, the include and the sizes."""
    return [
        f"/* Example: the board's loop for {name}.h over N_SAMPLES recorded samples.",
        f" * Generated by cobot_design {__version__} (cobot_design.export_controller_c).",
        " * Build and run: make run. Prints, per sample: k, dq_hat, w_s_cmd (%.17g).",
        " * The samples: the arm moving at constant joint speed from the paper's Table 2",
        " * pose, read by the encoders; the reference slightly off it. */",
        "#include <stdio.h>",
        f'#include "{name}.h"',
        "",
        "#define AT_LEAST_1(n) ((n) > 0 ? (n) : 1) /* zero-length arrays are not C99 */",
        f"#define N_SAMPLES {len(ex['t'])}",
        f"#define N_JOINTS {model.n_links}",
        f"#define N_GEARS {model.n_gears}",
        f"#define N_MEMORY {controller.n_memory}",
        f"#define W_MAX {float(ex['w_max'])!r} /* motor speed limit, rad/s */",
        "",
    ]


def _main_tables(
    ex: dict[str, np.ndarray], gains: np.ndarray, gains_as_input: bool, has_estimator: bool
) -> list[str]:
    """The recorded samples (encoder counts or angles, references, time) and constants."""
    L = []
    if "counts" in ex:
        res = float(ex["resolution"])
        L.append(f"static const casadi_real ENCODER_RESOLUTION = {res!r}; /* rad/count */")
        L.append(_c_table("long long", "counts", ex["counts"], "encoder counts per sample"))
    else:
        L.append(_c_table("casadi_real", "q_meas_table", ex["q_meas"], "measured angles, rad"))
    if not has_estimator:
        L.append(_c_table("casadi_real", "dq_table", ex["dq_true"], "measured velocities, rad/s"))
    for key, what in (("q_d", "rad"), ("dq_d", "rad/s"), ("X_d", "m"), ("dX_d", "m/s")):
        L.append(_c_table("casadi_real", f"{key}_table", ex[key], f"reference {key}, {what}"))
    L.append(_c_table("casadi_real", "t_table", ex["t"].reshape(-1, 1), "time, s"))
    if gains_as_input:
        vals = ", ".join(repr(float(x)) for x in gains) or "0"
        L.append(f"static const casadi_real gains[AT_LEAST_1({len(gains)})] = {{{vals}}};")
    if has_estimator:
        dq0 = ", ".join(repr(float(x)) for x in ex["dq0"])
        L.append(f"static const casadi_real dq0[N_JOINTS] = {{{dq0}}};")
    return L


def _main_declarations(
    ctl: str, est: str, ini: str, infos: dict[str, CFunctionInfo], has_estimator: bool
) -> list[str]:
    """The work arrays of each function and the loop's variables."""
    L = []
    for fn in [ctl] + ([est, ini] if has_estimator else []):
        L += [
            f"  static const casadi_real* arg_{fn}[AT_LEAST_1({fn}_SZ_ARG)];",
            f"  static casadi_real* res_{fn}[AT_LEAST_1({fn}_SZ_RES)];",
            f"  static casadi_int iw_{fn}[AT_LEAST_1({fn}_SZ_IW)];",
            f"  static casadi_real w_{fn}[AT_LEAST_1({fn}_SZ_W)];",
        ]
    L += [
        "  casadi_real q[N_JOINTS], dq[N_JOINTS];",
        "  casadi_real w_s[N_GEARS] = {0}, w_s_cmd[N_GEARS];",
        "  casadi_real memory[AT_LEAST_1(N_MEMORY)] = {0}, memory_next[AT_LEAST_1(N_MEMORY)];",
    ]
    if has_estimator:
        ns = infos[est].inputs[1][1]
        L += [
            f"  casadi_real est_state[{ns}], est_next[{ns}];",
        ]
    return [*L, "  int k, i;", ""]


def _main_start(
    model: NumericModel, ex: dict[str, np.ndarray], read: str, ini: str, has_estimator: bool
) -> list[str]:
    """Start: the estimator from the first reading, the motor at the gear's speed."""
    L = []
    if has_estimator:
        first = read.replace("[k]", "[0]")
        L += [
            "  /* start: estimator state from the first reading, moving at dq0 */",
            f"  for (i = 0; i < N_JOINTS; ++i) {first}",
            f"  arg_{ini}[0] = q; arg_{ini}[1] = dq0; res_{ini}[0] = est_state;",
            f"  if ({ini}(arg_{ini}, res_{ini}, iw_{ini}, w_{ini}, 0)) return 1;",
            "  /* the motor already turns with the gear: w_s = alpha dq0 (Eq. 4) */",
        ]
    A, S = model.gear_matrix()
    w0 = np.linalg.solve(S, A @ ex["dq0"])
    return L + [f"  w_s[{j}] = {float(w0[j])!r};" for j in range(model.n_gears)]


def _main_loop(
    read: str, ctl: str, est: str, gains_as_input: bool, has_estimator: bool
) -> list[str]:
    """Each sample: 1. read, 2. estimate, 3. control, 4. clip, send and hold."""
    L = [
        "",
        "  for (k = 0; k < N_SAMPLES; ++k) {",
        "    /* 1. read the encoders */",
        f"    for (i = 0; i < N_JOINTS; ++i) {read}",
    ]
    if has_estimator:
        L += [
            "    /* 2. velocity estimate: backward difference + low-pass filter */",
            f"    arg_{est}[0] = q; arg_{est}[1] = est_state;",
            f"    res_{est}[0] = dq; res_{est}[1] = est_next;",
            f"    if ({est}(arg_{est}, res_{est}, iw_{est}, w_{est}, 0)) return 1;",
            "    for (i = 0; i < (int)(sizeof est_state / sizeof est_state[0]); ++i)"
            " est_state[i] = est_next[i];",
        ]
    else:
        L += [
            "    /* 2. velocities measured directly */",
            "    for (i = 0; i < N_JOINTS; ++i) dq[i] = dq_table[k][i];",
        ]
    ins = [
        "q",
        "dq",
        "w_s",
        "q_d_table[k]",
        "dq_d_table[k]",
        "X_d_table[k]",
        "dX_d_table[k]",
        "t_table[k]",
    ]
    ins += (["gains"] if gains_as_input else []) + ["memory"]
    L.append("    /* 3. control law */")
    L.append("    " + " ".join(f"arg_{ctl}[{i}] = {v};" for i, v in enumerate(ins)))
    L.append(f"    res_{ctl}[0] = w_s_cmd; res_{ctl}[1] = memory_next;")
    L.append(f"    if ({ctl}(arg_{ctl}, res_{ctl}, iw_{ctl}, w_{ctl}, 0)) return 1;")
    return L + [
        "    /* 4. clip to the motor limit, send, hold until the next sample */",
        "    for (i = 0; i < N_GEARS; ++i)",
        "      w_s[i] = w_s_cmd[i] > W_MAX ? W_MAX : (w_s_cmd[i] < -W_MAX ? -W_MAX : w_s_cmd[i]);",
        "    for (i = 0; i < N_MEMORY; ++i) memory[i] = memory_next[i];",
        '    printf("%d", k);',
        '    for (i = 0; i < N_JOINTS; ++i) printf(" %.17g", (double)dq[i]);',
        '    for (i = 0; i < N_GEARS; ++i) printf(" %.17g", (double)w_s_cmd[i]);',
        '    printf("\\n");',
        "  }",
        "  return 0;",
        "}",
        "",
    ]


def _readme(
    name: str,
    model: NumericModel,
    controller: Controller,
    infos: tuple[CFunctionInfo, ...],
    gains: np.ndarray,
    gains_as_input: bool,
    T_s: float,
    sensors: Sensors | None,
    real_type: str,
    int_type: str,
    flag: str,
) -> str:
    rows = "\n".join(
        f"| {i} | `{sig}` | {length} | {text.replace('NAME', name)} |"
        for i, (sig, length, text) in enumerate(
            s
            for s in _signal_docs(model, controller, sensors is not None)
            if (s[0] != "gains" or gains_as_input) and not s[2].startswith("OUT")
        )
    )
    outs = "\n".join(
        f"| {j} | `{sig}` | {length} | {text[5:]} |"
        for j, (sig, length, text) in enumerate(
            s for s in _signal_docs(model, controller) if s[2].startswith("OUT")
        )
    )
    sizes = "\n".join(
        f"| `{f.name}` | {f.sz_arg} | {f.sz_res} | {f.sz_iw} | {f.sz_w} |" for f in infos
    )
    gtxt = _gain_text(controller, gains, " = ")
    gains_line = (
        f"Gains are the runtime input `gains` (`main.c` passes {gtxt or 'none'})."
        if gains_as_input
        else f"Gains compiled in as constants: {gtxt or 'none'}."
    )
    if sensors is not None:
        Ad, Bd, Cd = sensors.discrete_filter(T_s)
        n, nf = model.n_links, sensors.n_filter_states
        est = render(
            __package__,
            "estimator.md",
            name=name,
            n=n,
            n_state=n * (1 + nf),
            nf=nf,
            T_s=repr(float(T_s)),
            filter=_filter_text(sensors),
            Ad=Ad.ravel().tolist(),
            Bd=Bd.ravel().tolist(),
            Cd=Cd.ravel().tolist(),
            counts_per_rev=sensors.counts_per_rev,
        )
    else:
        est = "\nNo estimator exported: pass measured velocities as `dq`.\n"
    return render(
        __package__,
        "README.md",
        name=name,
        controller=controller.name,
        version=__version__,
        casadi=casadi_version(),
        flag=flag,
        n_example=_N_EXAMPLE,
        real_type=real_type,
        int_type=int_type,
        gains_line=gains_line,
        rows=rows,
        outs=outs,
        estimator=est,
        sizes=sizes,
    )


def export_controller_c(
    controller: str | Controller,
    out_dir: str | os.PathLike[str] = "cobot_controller_c",
    *,
    model: NumericModel | None = None,
    gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
    gains_as_input: bool = False,
    sensors: Sensors | None | Literal["default"] = "default",
    T_s: float = DEFAULT_T_S,
    name: str | None = None,
    real_type: Literal["double", "float"] = "double",
    int_type: str = "long long int",
    avoid_stack: bool = False,
    example: bool = True,
    command: str | None = None,
) -> ControllerCExport:
    """Write C99 code of a controller and its velocity estimator for the robot's board.

    Parameters
    ----------
    controller : str or Controller
        A registered name (``"velocity-ratio"``, ``"classical"``, ... see
        :func:`~cobot_design.control.registry.get_controller`) or an instance.
    out_dir : path-like
        Output folder, created if needed; files of the same names are replaced.
    model : NumericModel, optional
        The robot (its parameters are compiled in); the paper's (Table 1) by default.
    gains : dict or array_like, optional
        Gains (by name or as a vector in ``controller.gain_names`` order); default the
        controller's (the paper's circle gains, Sect. 3.1.1, for both paper
        controllers). Compiled in as constants unless ``gains_as_input``, in which case
        they are only the values ``main.c`` passes.
    gains_as_input : bool
        Keep ``gains`` as a runtime input of ``NAME_controller`` (between ``t`` and
        ``memory``), for tuning on the robot.
    sensors : Sensors or None or "default"
        Sensing model whose velocity estimator is exported (``velocity="difference"``);
        ``"default"`` is the prototype preset (16384 counts/rev, 30 Hz); ``None``
        exports no estimator.
    T_s : float
        Sample period, s (estimator discretisation; the controllers themselves do not
        depend on it).
    name : str, optional
        Base name of the files and functions; default the controller's name with ``-``
        replaced by ``_``.
    real_type, int_type, avoid_stack, example
        As for :func:`~cobot_design.codegen.export_c`.
    command : str, optional
        The command line that wrote these files (``cobot-design export-c`` passes its
        own). The header and README name the ``cobot-design export-c`` options that
        give these files where they exist (the paper's robot), else ``command``, else
        a note that the Python API wrote them.

    Returns
    -------
    ControllerCExport

    Raises
    ------
    ValueError
        Unknown controller, bad gains, ideal-velocity sensors, or what
        :func:`~cobot_design.codegen.export_c` rejects.

    Notes
    -----
    The exported law is exactly :meth:`Controller.function` (the simulation evaluates
    the same expressions); the velocity-ratio controller's Eqs. (9)-(10) and the
    classical controller's Eqs. (2)-(3) are regularised there, so the C code is finite
    at singular poses (q2 = 0, pi) and at zero velocities.

    Examples
    --------
    >>> import tempfile
    >>> out = export_controller_c("velocity-ratio", tempfile.mkdtemp())
    >>> [f.name for f in out.functions]
    ['velocity_ratio_controller', 'velocity_ratio_estimator', 'velocity_ratio_estimator_init']
    >>> out.functions[0].inputs[0], out.functions[0].outputs[0]
    (('q', 2, 1), ('w_s_cmd', 1, 1))
    """
    model = numeric_model() if model is None else model
    if not isinstance(model, NumericModel):
        raise ValueError(f"model must be a NumericModel, got {model!r}")
    ctrl = get_controller(controller, n_links=model.n_links)  # gains laid out for N joints
    g_vec = ctrl.gain_vector(gains)
    if isinstance(sensors, str):
        if sensors != "default":
            raise ValueError(
                f"sensors must be a Sensors object, None or 'default', got {sensors!r}"
            )
        sensors = default_sensors()
    base = ctrl.name.replace("-", "_") if name is None else identifier("name", name)
    f_full = ctrl.function(model)
    cname = f"{base}_controller"
    if gains_as_input:
        f_ctl = ca.Function(
            cname, f_full.sx_in(), f_full.call(f_full.sx_in()), f_full.name_in(), f_full.name_out()
        )
    else:
        f_ctl = _bind_gains(f_full, g_vec, cname)
    fns = [f_ctl]
    if sensors is not None:
        fns.append(
            velocity_estimator_function(sensors, T_s, model.n_links, name=f"{base}_estimator")
        )
        fns.append(
            velocity_estimator_init(sensors, T_s, model.n_links, name=f"{base}_estimator_init")
        )
    flag = _cli_flags(base, model, ctrl, g_vec, gains_as_input, T_s, sensors)
    if command is not None and flag == _API_NOTE:  # e.g. a robot given by --params
        flag = command
    doc = _header_doc(base, model, ctrl, g_vec, gains_as_input, T_s, sensors, flag)
    out = export_c(
        fns,
        out_dir,
        name=base,
        real_type=real_type,
        int_type=int_type,
        avoid_stack=avoid_stack,
        example=False,
        header_doc=doc,
    )
    files = list(out.files)
    ex = _example(model, sensors, T_s)
    infos = {f.name: f for f in out.functions}
    if example:
        main = _main_c(base, model, ctrl, infos, ex, g_vec, gains_as_input, sensors is not None)
        readme = _readme(
            base,
            model,
            ctrl,
            out.functions,
            g_vec,
            gains_as_input,
            T_s,
            sensors,
            real_type,
            int_type,
            flag,
        )
        files.append(atomic_write_text(Path(out_dir) / "main.c", main))
        files.append(atomic_write_text(Path(out_dir) / "Makefile", makefile(base)))
        files.append(atomic_write_text(Path(out_dir) / "README.md", readme))
    return ControllerCExport(
        out_dir=Path(out_dir),
        name=base,
        source=out.source,
        header=out.header,
        files=tuple(files),
        functions=out.functions,
        casadi_functions={f.name(): f for f in fns},
        controller=ctrl.name,
        gain_names=tuple(ctrl.gain_names),
        gains=g_vec,
        gains_as_input=bool(gains_as_input),
        T_s=float(T_s),
        sensors={} if sensors is None else sensors.describe(),
        example=ex,
    )
