r"""The on-board controller step (:mod:`cobot_design.deploy.onboard`) as C99 for the board.

:func:`export_onboard_c` writes ``NAME.c`` and ``NAME.h`` (through
:func:`~cobot_design.codegen.export_c`: CasADi's code generator, ``#include <math.h>``
only, no heap) holding

- the CasADi functions ``NAME_step_core`` and ``NAME_step_init_core`` (the constants
  as their last input ``k``);
- the constants: one ``static const casadi_real NAME_constants[NAME_N_CONSTANTS]``
  array (robot, gains, ``T_s``, encoder resolution, filter, speed limit, the path's
  cells and the joint path's tables), passed by pointer, never copied;
- the entry points, with their work arrays as ``static`` arrays (so not re-entrant:
  one controller per program)::

      int NAME_step(const casadi_real q_meas[N], casadi_real t,
                    casadi_real state[NAME_STATE_SIZE], casadi_real w_s_cmd[G]);
      int NAME_step_counts(const long long counts[N], casadi_real t,
                           casadi_real state[NAME_STATE_SIZE], casadi_real w_s_cmd[G]);
      int NAME_step_signals(..., casadi_real signals[NAME_N_SIGNALS]);
      int NAME_step_init(const casadi_real q_meas[N], const casadi_real dq0[N],
                         casadi_real state[NAME_STATE_SIZE]);
      int NAME_step_with(const casadi_real* k, ...);  /* NAME_step_signals' arguments */
      int NAME_step_init_with(const casadi_real* k, ...);


  ``NAME_step`` updates ``state`` in place and writes the speed command (rad/s, clipped
  to the motor's limit) to send and hold until the next sample; ``NAME_step_counts``
  reads encoder counts (``q = resolution * counts``, the simulator's quantisation);
  ``NAME_step_signals`` also writes the controller's signals (velocity estimate,
  reference, unclipped command). With ideal velocity sensing each step takes
  ``dq_meas[N]`` (rad/s) after the angles. All return 0 on success.
  ``NAME_step_with`` and ``NAME_step_init_with`` take the constants table as their first
  argument: a copy of ``NAME_default_constants()`` with other gains at
  ``NAME_GAINS_OFFSET .. + NAME_N_GAINS - 1`` (in ``Controller.gain_names`` order)
  tunes the controller at run time (e.g. an FMU's tunable parameters).

The header's comment names the robot, the controller and gains, the path, the
reference mode and the command that regenerates the files. With encoder sensing,
``main.c`` is the board's loop over 20 encoder readings of a simulated run of the same
settings (``NAME_step_init`` from the first, then ``NAME_step_counts`` each sample,
printing ``k`` and ``w_s_cmd`` with ``%.17g``), built by the ``Makefile`` (``make
run``); ``tests/deploy/test_onboard_c.py`` checks it prints the commands the CasADi step
gives.
"""

from __future__ import annotations

import os
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from .._io import atomic_write_text
from .._validate import identifier
from ..codegen.c_export import CFunctionInfo, export_c
from ..codegen.c_text import makefile, parameter_note
from .onboard import OnboardStep

__all__ = ["OnboardCExport", "export_onboard_c"]

_API_NOTE = "export_onboard_c(...) of the Python API"


@dataclass(frozen=True)
class OnboardCExport:
    """What :func:`export_onboard_c` wrote.

    Attributes
    ----------
    out_dir : pathlib.Path
        The folder.
    name : str
        Base name (``NAME.c``, ``NAME.h``, ``NAME_step``, ...).
    source, header : pathlib.Path
        The C file and its header.
    files : tuple of pathlib.Path
        Every file written (with ``main.c`` and ``Makefile`` when there is an example).
    functions : tuple of CFunctionInfo
        The CasADi-generated core functions (work-array sizes).
    state_size, n_constants, n_signals : int
        Lengths of the state, the constants table and the signals.
    real_type : str
        ``casadi_real``.
    example : dict or None
        The samples of ``main.c``: ``counts`` (n, N) and the commands ``w_s_cmd`` (n, G)
        the step gave in CasADi.
    """

    out_dir: Path
    name: str
    source: Path
    header: Path
    files: tuple[Path, ...]
    functions: tuple[CFunctionInfo, ...]
    state_size: int
    n_constants: int
    n_signals: int
    real_type: str
    example: dict[str, np.ndarray] | None = None


def _layout_text(layout, what: str) -> list[str]:
    out, at = [], 0
    for name, sl in layout.slices.items():
        k = sl.stop - sl.start
        if k:
            out.append(f"  {what}[{at}..{at + k - 1}] {name}")
        at += k
    return out


def _doc(step: OnboardStep, command: str) -> str:
    prep = step.prepared
    ctl = prep.controller
    gains = ", ".join(
        f"{k}={float(v)!r}"
        for k, v in zip(ctl.gain_names, step.constants[prep.sim.c["gains"]], strict=True)
    )
    curve = prep.curve
    kind = "waypoint spline" if curve.table is not None else "closed-form curve"
    n, g, nx = step.n_links, step.n_gears, step.state_size
    dq = "dq_meas[N], " if step.ideal_velocity else ""
    lines = [
        f"On-board step of controller {ctl.name!r} ({type(ctl).__name__}); SI units, rad.",
        *textwrap.wrap(parameter_note(prep.model.params, True), 84),
        f"Gains compiled in: {gains or '(none)'}.",
        f"Path {curve.name!r} ({kind}, s in [{curve.s0!r}, {curve.s1!r}], "
        f"{'closed' if curve.closed else 'open'}, t_f = {curve.t_f!r} s); "
        f"{step.reference}-indexed reference.",
        f"Sample period T_s = {step.T_s!r} s; sensing {prep.sensors.describe()};",
        f"motor speed limit {prep.motor.speed_limit!r} rad/s.",
        *textwrap.wrap(
            f"These files were written by (regenerate with): {command}",
            84,
            break_on_hyphens=False,
            break_long_words=False,
        ),
        "",
        f"Each sample t_k = k T_s: NAME_step(q_meas[N], {dq}t, state, w_s_cmd[G]);",
        "send w_s_cmd (rad/s, clipped to the speed limit), hold it until t_k + T_s.",
        "Before the first sample: NAME_step_init(q_meas[N], dq0[N], state) (dq0 = 0 at",
        f"rest). N = {n} joints, G = {g} gears, state of {nx} entries:",
        *_layout_text(step.state, "state"),
        "signals of NAME_step_signals:",
        *_layout_text(step.signals, "signals"),
    ]
    return "\n".join(lines).replace("NAME", step.name)


def _number(x: float, suffix: str = "") -> str:
    """A C literal of ``x`` (``INFINITY``, ``NAN`` of ``<math.h>`` where not finite)."""
    if np.isnan(x):
        return "NAN"
    if np.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x)) + suffix


def _numbers(values: np.ndarray, suffix: str = "", per_line: int = 4) -> str:
    items = [_number(float(x), suffix) for x in values] or ["0"]
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return ",\n  ".join(rows)


def _wrapper_c(step: OnboardStep, real_type: str) -> str:
    """The constants table and the entry points (module notes)."""
    N, core, ini = step.name, f"{step.name}_step_core", f"{step.name}_step_init_core"
    ideal = step.ideal_velocity
    suffix = "f" if real_type == "float" else ""
    L = [
        "",
        f"/* ---- {N}: the on-board step's constants and entry points ---- */",
        f'#include "{N}.h"',
        f"static const casadi_real {N}_constants[{N}_N_CONSTANTS] = {{",
        "  " + _numbers(step.constants, suffix),
        "};",
        "",
        "#define AT_LEAST_1(n) ((n) > 0 ? (n) : 1)",
        "#define MAX_OF(a, b) ((a) > (b) ? (a) : (b))",
        "/* work arrays, shared by the step and the initialisation */",
        f"static const casadi_real* {N}_arg[AT_LEAST_1(MAX_OF({core}_SZ_ARG, {ini}_SZ_ARG))];",
        f"static casadi_real* {N}_res[AT_LEAST_1(MAX_OF({core}_SZ_RES, {ini}_SZ_RES))];",
        f"static casadi_int {N}_iw[AT_LEAST_1(MAX_OF({core}_SZ_IW, {ini}_SZ_IW))];",
        f"static casadi_real {N}_w[AT_LEAST_1(MAX_OF({core}_SZ_W, {ini}_SZ_W))];",
        f"static casadi_real {N}_next[AT_LEAST_1({N}_STATE_SIZE)];",
        "",
    ]
    dq_param = "const casadi_real* dq_meas, " if ideal else ""
    dq_arg = "dq_meas, " if ideal else ""
    L += [
        f"const casadi_real* {N}_default_constants(void) {{ return {N}_constants; }}",
        "",
        f"int {N}_step_with(const casadi_real* k, const casadi_real* q_meas, {dq_param}"
        "casadi_real t, casadi_real* state, casadi_real* w_s_cmd, casadi_real* signals) {",
        "  int i, a = 0;",
        f"  {N}_arg[a++] = q_meas;",
    ]
    if ideal:
        L.append(f"  {N}_arg[a++] = dq_meas;")
    L += [
        f"  {N}_arg[a++] = &t;",
        f"  {N}_arg[a++] = state;",
        f"  {N}_arg[a] = k;",
        f"  {N}_res[0] = w_s_cmd; {N}_res[1] = {N}_next; {N}_res[2] = signals;",
        f"  if ({core}({N}_arg, {N}_res, {N}_iw, {N}_w, 0)) return 1;",
        f"  for (i = 0; i < {N}_STATE_SIZE; ++i) state[i] = {N}_next[i];",
        "  return 0;",
        "}",
        "",
        f"int {N}_step_signals(const casadi_real* q_meas, {dq_param}casadi_real t, "
        "casadi_real* state, casadi_real* w_s_cmd, casadi_real* signals) {",
        f"  return {N}_step_with({N}_constants, q_meas, {dq_arg}t, state, w_s_cmd, signals);",
        "}",
        "",
        f"int {N}_step(const casadi_real* q_meas, {dq_param}casadi_real t, casadi_real* state, "
        "casadi_real* w_s_cmd) {",
        f"  return {N}_step_signals(q_meas, {'dq_meas, ' if ideal else ''}t, state, w_s_cmd, 0);",
        "}",
        "",
        f"int {N}_step_counts(const long long* counts, {dq_param}casadi_real t, "
        "casadi_real* state, casadi_real* w_s_cmd) {",
        f"  casadi_real q[{step.n_links}];",
        "  int i;",
        f"  for (i = 0; i < {step.n_links}; ++i) q[i] = {N}_RESOLUTION * (casadi_real)counts[i];",
        f"  return {N}_step(q, {'dq_meas, ' if ideal else ''}t, state, w_s_cmd);",
        "}",
        "",
        f"int {N}_step_init_with(const casadi_real* k, const casadi_real* q_meas, "
        "const casadi_real* dq0, casadi_real* state) {",
        f"  {N}_arg[0] = q_meas; {N}_arg[1] = dq0; {N}_arg[2] = k;",
        f"  {N}_res[0] = state;",
        f"  return {ini}({N}_arg, {N}_res, {N}_iw, {N}_w, 0);",
        "}",
        "",
        f"int {N}_step_init(const casadi_real* q_meas, const casadi_real* dq0, "
        "casadi_real* state) {",
        f"  return {N}_step_init_with({N}_constants, q_meas, dq0, state);",
        "}",
        "",
    ]
    return "\n".join(L)


def _wrapper_h(step: OnboardStep) -> str:
    N = step.name
    ideal = step.ideal_velocity
    dq_param = "const casadi_real* dq_meas, " if ideal else ""
    res = float(step.constants[step.prepared.sim.c["resolution"]][0])
    gains = step.prepared.sim.c["gains"]
    return "\n".join(
        [
            "",
            f"/* ---- {N}: the on-board step (see the comment at the top) ---- */",
            f"#define {N}_N_JOINTS {step.n_links}",
            f"#define {N}_N_GEARS {step.n_gears}",
            f"#define {N}_STATE_SIZE {step.state_size}",
            f"#define {N}_N_SIGNALS {step.signals.size}",
            f"#define {N}_N_CONSTANTS {max(step.constants.size, 1)}",
            f"#define {N}_T_S {step.T_s!r} /* sample period, s */",
            f"#define {N}_RESOLUTION {res!r} /* encoder angle per count, rad */",
            f"int {N}_step(const casadi_real* q_meas, {dq_param}casadi_real t, "
            "casadi_real* state, casadi_real* w_s_cmd);",
            f"int {N}_step_counts(const long long* counts, {dq_param}casadi_real t, "
            "casadi_real* state, casadi_real* w_s_cmd);",
            f"int {N}_step_signals(const casadi_real* q_meas, {dq_param}casadi_real t, "
            "casadi_real* state, casadi_real* w_s_cmd, casadi_real* signals);",
            f"int {N}_step_init(const casadi_real* q_meas, const casadi_real* dq0, "
            "casadi_real* state);",
            "/* the same with a constants table of the caller's (e.g. a copy with other",
            f"   gains at {N}_constants[{N}_GAINS_OFFSET .. + {N}_N_GAINS - 1]) */",
            f"#define {N}_GAINS_OFFSET {gains.start}",
            f"#define {N}_N_GAINS {gains.stop - gains.start}",
            f"const casadi_real* {N}_default_constants(void);",
            f"int {N}_step_with(const casadi_real* k, const casadi_real* q_meas, {dq_param}"
            "casadi_real t, casadi_real* state, casadi_real* w_s_cmd, casadi_real* signals);",
            f"int {N}_step_init_with(const casadi_real* k, const casadi_real* q_meas, "
            "const casadi_real* dq0, casadi_real* state);",
            "",
        ]
    )


_N_EXAMPLE = 20


def _example(step: OnboardStep, n: int = _N_EXAMPLE) -> dict[str, np.ndarray] | None:
    """``n`` samples of the step closed around the simulated plant (CasADi), for main.c.

    The encoder counts the board reads and the commands the step answers, the run
    starting as :func:`~cobot_design.simulation.simulate` starts it (the settings'
    human); ``None`` without encoders (resolution 0) or with ideal velocity sensing.
    """
    prep = step.prepared
    sim = prep.sim
    res = float(step.constants[sim.c["resolution"]][0])
    if res <= 0 or step.ideal_velocity:
        return None
    z0, c, seq = prep.initial_vectors()
    xp, _ = sim.split_state(z0)
    x = np.array(step.state0)
    counts, cmds = [], []
    for k in range(n):
        q_meas = np.array(sim.measure_function(xp, c)[0]).ravel()
        w, x_next = step.function(q_meas, seq[k, 0], x)
        counts.append(np.floor(q_meas / res + 0.5))
        cmds.append(np.array(w).ravel())
        x = np.array(x_next).ravel()
        xp, _ = sim.plant_function(xp, w, c, seq[k])
    return {"counts": np.array(counts, dtype=np.int64), "w_s_cmd": np.array(cmds)}


def _main_c(step: OnboardStep, ex: dict[str, np.ndarray]) -> str:
    """The board's loop over the recorded encoder counts: init, then one step a sample."""
    N, n = step.name, step.n_links
    rows = ",\n".join("  {" + ", ".join(f"{int(v)}LL" for v in r) + "}" for r in ex["counts"])
    dq0 = ", ".join(repr(float(v)) for v in step.prepared.dq0)
    return "\n".join(
        [
            f"/* main.c: the board's loop around {N}_step over {len(ex['counts'])} recorded",
            " * encoder readings (a simulated run of the same settings); prints k and w_s_cmd.",
            " * Generated by cobot_design.deploy.export_onboard_c. */",
            "#include <stdio.h>",
            f'#include "{N}.h"',
            "",
            f"#define N_SAMPLES {len(ex['counts'])}",
            f"static const long long counts[N_SAMPLES][{n}] = {{",
            rows,
            "};",
            f"static const casadi_real dq0[{n}] = {{{dq0}}};",
            "",
            "int main(void) {",
            f"  casadi_real q0[{n}], state[{N}_STATE_SIZE], w_s_cmd[{N}_N_GEARS];",
            "  int k, i;",
            "  /* start: the state from the first reading */",
            f"  for (i = 0; i < {n}; ++i) q0[i] = {N}_RESOLUTION * (casadi_real)counts[0][i];",
            f"  if ({N}_step_init(q0, dq0, state)) return 1;",
            "  for (k = 0; k < N_SAMPLES; ++k) {",
            "    /* each sample: read the encoders, step, send w_s_cmd and hold it */",
            f"    if ({N}_step_counts(counts[k], (casadi_real)k * {N}_T_S, state, w_s_cmd)) "
            "return 1;",
            '    printf("%d", k);',
            f'    for (i = 0; i < {N}_N_GEARS; ++i) printf(" %.17g", (double)w_s_cmd[i]);',
            '    printf("\\n");',
            "  }",
            "  return 0;",
            "}",
            "",
        ]
    )


def export_onboard_c(
    step: OnboardStep,
    out_dir: str | os.PathLike[str] = "cobot_onboard_c",
    *,
    real_type: Literal["double", "float"] = "double",
    int_type: str = "long long int",
    command: str | None = None,
    example: bool = True,
) -> OnboardCExport:
    """Write the on-board step as C99: ``NAME.c`` and ``NAME.h`` (module notes).

    Parameters
    ----------
    step : OnboardStep
        From :func:`~cobot_design.deploy.onboard.onboard_step`.
    out_dir : path-like
        Output folder (created; files of the same names replaced).
    real_type : {"double", "float"}
        C type of ``casadi_real`` (float: about 1e-7 relative round-off).
    int_type : str
        C type of ``casadi_int``.
    command : str, optional
        The command line that wrote the files (named in the header).
    example : bool
        Also write ``main.c`` (the board's loop over 20 encoder readings of a simulated
        run, printing the commands; encoder sensing only) and a ``Makefile``.

    Returns
    -------
    OnboardCExport

    Raises
    ------
    ValueError
        A bad name or what :func:`~cobot_design.codegen.export_c` rejects.
    """
    identifier("name", step.name)
    out_dir = Path(out_dir)
    out = export_c(
        [step.core, step.init_core],
        out_dir,
        name=step.name,
        params=step.prepared.model.params,
        real_type=real_type,
        int_type=int_type,
        example=False,
        header_doc=_doc(step, command or _API_NOTE),
    )
    header = out.header.read_text()
    guard = header.rfind('#ifdef __cplusplus\n} /* extern "C" */')
    extra_h = _wrapper_h(step)
    header = header[:guard] + extra_h + "\n" + header[guard:] if guard >= 0 else header + extra_h
    atomic_write_text(out.header, header)
    source = out.source.read_text()
    atomic_write_text(out.source, source + _wrapper_c(step, real_type))
    files = [out.source, out.header]
    ex = _example(step) if example else None
    if ex is not None:
        files.append(atomic_write_text(out_dir / "main.c", _main_c(step, ex)))
        files.append(atomic_write_text(out_dir / "Makefile", makefile(step.name)))
    return OnboardCExport(
        out_dir=out_dir,
        name=step.name,
        source=out.source,
        header=out.header,
        files=tuple(files),
        functions=out.functions,
        state_size=step.state_size,
        n_constants=int(step.constants.size),
        n_signals=step.signals.size,
        real_type=real_type,
        example=ex,
    )
