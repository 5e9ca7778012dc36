"""The layouts of the loop's vectors: state, constants, per-sample inputs, logs.

Every vector the step reads or writes is flat; a :class:`Layout` names its blocks.
:func:`step_layouts` computes them from a structure's fields alone, so the size of a
run (its memory) is known before its loop is built; the state and the logs split into
the plant's (the world's) and the controller's (the board's) blocks
(:meth:`~.loop.Simulator.split_state`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np

from ..control.base import Controller
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ..paths.spline_table import SplineTable
from .human import HumanModel
from .motor import Motor
from .sensors import Sensors

#: How the reference is indexed: by time (the paper's) or along the path (module notes of
#: :mod:`.loop`, step 3).
ReferenceMode = Literal["time", "path"]

#: Coordinates of a point of the path (planar).
CURVE_DIM = 2


def split_point(v: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(P, dP/ds, d2P/ds2)`` from a carried curve point's state block."""
    return v[0:CURVE_DIM], v[CURVE_DIM : 2 * CURVE_DIM], v[2 * CURVE_DIM : 3 * CURVE_DIM]


def carried_blocks(reference: ReferenceMode) -> dict[str, str]:
    """The carried curve points' state blocks by progress (:attr:`Simulator.carried`)."""
    return {"P_h": "s_h", "P_r": "s_r"} if reference == "path" else {"P_h": "s_h"}


class Layout:
    """Named slices of a flat vector (the step's state, constants and logs)."""

    def __init__(self) -> None:
        self.slices: dict[str, slice] = {}
        self.size = 0

    def add(self, name: str, n: int) -> None:
        """Append a block ``name`` of length ``n``.

        Parameters
        ----------
        name : str
            Block name (a later :meth:`add` of the same name replaces the slice).
        n : int
            Number of entries.
        """
        self.slices[name] = slice(self.size, self.size + n)
        self.size += n

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def split(self, v: ca.SX) -> dict[str, ca.SX]:
        """Split a symbol into named blocks.

        Parameters
        ----------
        v : casadi.SX
            Column symbol of length :attr:`size`.

        Returns
        -------
        dict of str to casadi.SX
            ``v[slice]`` per block, in the order added.
        """
        return {k: v[s] for k, s in self.slices.items()}

    def pack(self, **blocks: Any) -> np.ndarray:
        """Assemble a numeric vector from named blocks.

        Parameters
        ----------
        **blocks : array_like
            Values per block name, flattened into the block's slice (their sizes must
            match).

        Returns
        -------
        numpy.ndarray, shape (size,)
            The vector; missing blocks are zero.
        """
        out = np.zeros(self.size)
        for k, v in blocks.items():
            out[self.slices[k]] = np.asarray(v, dtype=float).ravel()
        return out


#: Blocks of the step's state that belong to the simulated world (robot, motor, human's
#: progress, energies) and to the controller on the board (held command, estimator,
#: law memory, reference progress): :meth:`Simulator.split_state`.
PLANT_BLOCKS = ("q", "dq", "xm", "s_h", "E", "P_h")


CONTROLLER_BLOCKS = ("u", "q_prev", "xf", "mem", "s_r", "P_r")


PLANT_SIGNALS = tuple("q dq w_s X F lam residual det_J path_error s_h sat_accel E".split())


CONTROLLER_SIGNALS = tuple("q_meas dq_meas w_s_cmd u sat_speed X_d dX_d q_d dq_d s_r".split())


def stack(layout: Layout, blocks: dict[str, ca.SX]) -> ca.SX:
    """The vector of ``layout`` from its blocks by name, in the layout's order."""
    return ca.vertcat(*[blocks[name] for name in layout.slices])


def sub_layout(full: Layout, names: tuple[str, ...]) -> Layout:
    """The blocks ``names`` of ``full`` that it has, in ``full``'s order."""
    out = Layout()
    for name, sl in full.slices.items():
        if name in names:
            out.add(name, sl.stop - sl.start)
    return out


@dataclass(frozen=True)
class StepLayouts:
    """The layouts of one structure's loop (:class:`~.loop.Simulator`'s attributes)."""

    z: Layout
    c: Layout
    seq: Layout
    y: Layout
    xp: Layout
    xc: Layout
    yp: Layout
    yc: Layout


def step_layouts(
    model: NumericModel,
    controller: Controller,
    curve: Curve,
    motor: Motor,
    sensors: Sensors,
    reference: ReferenceMode,
    joint_path: JointPath | None,
    human_law: type[HumanModel],
) -> StepLayouts:
    """The layouts of the loop of a structure, from its fields alone (nothing is built)."""
    n, g = model.n_links, model.n_gears
    z = _state_layout(model, controller, motor, sensors, reference)
    c = _constants_layout(model, controller, curve, sensors, reference, joint_path, human_law)
    s = Layout()
    s.add("t", 1)
    s.add("noise", 2)
    if reference == "time":
        for name, k in (("q_d", n), ("dq_d", n), ("X_d", 2), ("dX_d", 2)):
            s.add(name, k)
    y = _log_layout(n, g, reference)
    yc = Layout()
    sizes = {"w_s_cmd": g, "u": g, "sat_speed": 1, "X_d": 2, "dX_d": 2, "s_r": 1}
    for name in CONTROLLER_SIGNALS:  # a time-indexed reference's rows too
        yc.add(name, sizes.get(name, n))
    return StepLayouts(
        z,
        c,
        s,
        y,
        sub_layout(z, PLANT_BLOCKS),
        sub_layout(z, CONTROLLER_BLOCKS),
        sub_layout(y, PLANT_SIGNALS),
        yc,
    )


def _state_layout(
    model: NumericModel,
    controller: Controller,
    motor: Motor,
    sensors: Sensors,
    reference: ReferenceMode,
) -> Layout:
    """The step's state ``z``: robot, motor, held command, estimator, memory, progresses."""
    n, g = model.n_links, model.n_gears
    nm, nf = motor.n_states, sensors.n_filter_states
    z = Layout()
    for name, k in (
        ("q", n),
        ("dq", n),
        ("xm", g * nm),
        ("u", g),
        ("q_prev", n),
        ("xf", n * nf),
        ("mem", controller.n_memory),
        ("s_r", 1),
        ("s_h", 1),
        ("E", 3),
    ):
        z.add(name, k)
    # the curve point (P, dP/ds, d2P/ds2) at the progress: computed at the end of
    # one sample and read by the next sample's Newton step (module notes, step 2)
    for name in carried_blocks(reference):
        z.add(name, 3 * CURVE_DIM)
    return z


def _constants_layout(
    model: NumericModel,
    controller: Controller,
    curve: Curve,
    sensors: Sensors,
    reference: ReferenceMode,
    joint_path: JointPath | None,
    human_law: type[HumanModel],
) -> Layout:
    """The step's constants ``c``: parameters, gains, human, sensing, limits, path tables."""
    n, nf = model.n_links, sensors.n_filter_states
    c = Layout()
    for name, k in (
        ("p", model.p.size),
        ("gains", len(controller.gain_names)),
        ("human", human_law.n_params()),
        ("T_s", 1),
        ("resolution", 1),
        ("Ad", nf * nf),
        ("Bd", nf),
        ("Cd", nf),
        ("w_max", 1),
        ("a_max", 1),
    ):
        c.add(name, k)
    table = curve.table
    if table is not None:  # a spline's cells and (s0, s1, t_f): runtime inputs
        c.add("path", SplineTable.data_size(table.capacity))
        c.add("curve", 3)
    if reference == "path":  # the joint path's tables: runtime inputs
        assert joint_path is not None
        d = joint_path.s_grid.size
        c.add("jp_grid", d)
        c.add("jp_table", d * 2 * n)
        c.add("jp_lap", n)
    return c


def _log_layout(n: int, g: int, reference: ReferenceMode) -> Layout:
    """The logged signals ``y`` of a sample (a path-indexed reference's too)."""
    y = Layout()
    for name, k in (
        ("q", n),
        ("dq", n),
        ("q_meas", n),
        ("dq_meas", n),
        ("w_s", g),
        ("w_s_cmd", g),
        ("u", g),
        ("X", 2),
        ("F", 2),
        ("lam", g),
        ("residual", g),
        ("det_J", 1),
        ("path_error", 1),
        ("s_h", 1),
        ("sat_speed", 1),
        ("sat_accel", 1),
        ("E", 3),
    ):
        y.add(name, k)
    if reference == "path":  # a time-indexed reference is an input: not logged
        for name, k in (("X_d", 2), ("dX_d", 2), ("q_d", n), ("dq_d", n), ("s_r", 1)):
            y.add(name, k)
    return y
