r"""The stages of one sample of the loop, composed into the step and its two halves.

The step is built in the stages of :mod:`.loop`'s notes (sense, track the path,
reference, control, hold, integrate), each a method that reads and extends ``v``, the
symbols of the sample built so far; the board's and the world's halves
(:attr:`~.loop.Simulator.controller_function`, :attr:`~.loop.Simulator.plant_function`,
:attr:`~.loop.Simulator.measure_function`) run subsets of the same stages, so their
composition is the step bit for bit. :class:`StepStages` is a base of
:class:`~.loop.Simulator`: it holds no state of its own.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

from ..control.base import Controller, ControllerIO
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ..paths.spline_table import SplineTable
from ._loop_layout import Layout, ReferenceMode, carried_blocks, split_point, stack
from .human import HumanInputs, HumanModel
from .motor import Motor
from .sensors import Sensors


def uniform_grid(jp: JointPath) -> bool:
    """Whether the joint path's table grid is equidistant (cell computed, not searched)."""
    ds = np.diff(np.asarray(jp.s_grid, dtype=float))
    return bool(ds.size > 0 and np.allclose(ds, ds.mean(), rtol=1e-9, atol=0.0))


class StepStages:
    """The stage builders of :class:`~.loop.Simulator` (a base class: no state)."""

    # the structure and the layouts, set by Simulator
    model: NumericModel
    controller: Controller
    curve: Curve
    motor: Motor
    sensors: Sensors
    reference: ReferenceMode
    joint_path: JointPath | None
    substeps: int
    human_law: type[HumanModel]
    z: Layout
    c: Layout
    seq: Layout
    y: Layout
    xp: Layout
    xc: Layout
    yp: Layout
    yc: Layout
    _path_data: ca.SX | None
    _scalars: tuple

    def _build_curve_point(self) -> ca.Function:
        """``(s, c) -> (P, dP/ds, d2P/ds2)(s)``, the step's own curve evaluation."""
        s, cs = ca.SX.sym("s"), ca.SX.sym("c", self.c.size)
        point = ca.vertcat(*self._curve_eval(s, self.c.split(cs).get("path")))
        return ca.Function("cobot_curve_point", [s, cs], [point], ["s", "c"], ["point"])

    def _curve_eval(self, s: ca.SX, data: ca.SX | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(P, dP/ds, d2P/ds2)(s)``; a spline table reads its cells from ``data``.

        ``data`` defaults to the step's own symbols of the table (set by ``_build_step``).
        """
        table = self.curve.table
        if table is not None:
            data = self._path_data if data is None else data
            if data is None:
                raise RuntimeError("the path table's symbols are made by _build_step first")
            return SplineTable.evaluate(s, data, table.capacity, table.closed)
        f = self.curve.functions
        return f["P"](s), f["dP"](s), f["ddP"](s)

    def _curve_scalars(self, c: dict[str, ca.SX]) -> tuple[Any, Any, Any]:
        """``(s0, s1, t_f)``: numbers compiled in, or runtime inputs for a spline table."""
        if self.curve.table is not None:
            v = c["curve"]
            return v[0], v[1], v[2]
        return self.curve.s0, self.curve.s1, self.curve.t_f

    def _newton(
        self, s: ca.SX, X: ca.SX, at_s: tuple[ca.SX, ca.SX, ca.SX], iterations: int = 1
    ) -> ca.SX:
        """``iterations`` Newton steps from ``s``, the curve point at ``s`` given (carried)."""
        s0, s1, _ = self._scalars
        span = s1 - s0
        for i in range(iterations):
            P, dP, ddP = at_s if i == 0 else self._curve_eval(s)
            d = X - P
            g1 = -ca.dot(d, dP)
            n2 = ca.dot(dP, dP)
            g2 = ca.fmax(n2 - ca.dot(d, ddP), 0.5 * n2)
            newton = g1 / ca.fmax(g2, 1e-300)
            # dP = 0 (an ease-in end, a cusp) with X ahead: s is a stationary point the
            # Newton step cannot leave (g1 = g2 = 0); step to the nearest point of the
            # second-order model P + ddP h^2 / 2, h = sqrt(2 d.ddP / |ddP|^2), forward
            # (backward from an open path's end): derivations/nearest_point_zero_speed.md,
            # Eq. (1). Its inputs are 1 unless it is taken, so an ordinary step's
            # derivatives keep no 0 * inf of it (a NaN); taken, sqrt(. + 1e-300) keeps
            # them finite at d = 0 (as the path error's)
            undefined = g2 <= 0
            a = ca.if_else(undefined, ca.fmax(ca.dot(d, ddP), 0.0), 1.0)
            b = ca.if_else(undefined, ca.fmax(ca.dot(ddP, ddP), 1e-300), 1.0)
            h = ca.sqrt(2.0 * a / b + 1e-300)
            if not self.curve.closed:
                h = ca.if_else(s >= s1, -h, h)
            step = ca.if_else(undefined, -h, newton)
            step = ca.fmin(ca.fmax(step, -0.05 * span), 0.05 * span)
            s = s - step
            if not self.curve.closed:
                s = ca.fmin(ca.fmax(s, s0), s1)
        return s

    def _path_reference(self, s: ca.SX, c: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """``q_d(s)`` and ``dq_d/ds`` by linear interpolation of the joint path's tables.

        The tables are runtime inputs (constants ``jp_grid``, ``jp_table``, ``jp_lap``),
        so one loop serves every path of the same table size.
        """
        jp = self.joint_path
        assert jp is not None
        s0, s1, _ = self._scalars
        if self.curve.closed:
            period = s1 - s0
            loops = ca.floor((s - s0) / period)
            u = s - loops * period
        else:
            loops = 0.0
            u = ca.fmin(ca.fmax(s, s0), s1)
        n = jp.q_grid.shape[1]
        # one table for q_d and dq_d (one lookup); on an equidistant grid (joint_path's)
        # the cell is computed, not searched (a bisection of 4000 points cost ~0.1 us)
        mode = "exact" if uniform_grid(jp) else "binary"
        table = ca.interpolant(
            "q_dq_d_table", "linear", [jp.s_grid.size], 2 * n, {"lookup_mode": [mode]}
        )
        qdq = table(u, c["jp_grid"], c["jp_table"])
        return qdq[:n] + loops * c["jp_lap"], qdq[n:]

    # The step is built in the stages of the module docstring, each a method that reads
    # and extends ``v``, the symbols of the sample built so far (one namespace, so each
    # stage names what it uses). Stage order is graph order: the SX graph, and so the
    # generated C, are those of the single function this replaced.
    def _build_step(self) -> ca.Function:
        zs, cs, ss = (
            ca.SX.sym("z", self.z.size),
            ca.SX.sym("c", self.c.size),
            ca.SX.sym("seq", self.seq.size),
        )
        v = self._symbols(zs, cs, ss)
        for stage in (
            self._sense,
            self._estimate,
            self._reference,
            self._control,
            self._hold,
            self._integrate,
        ):
            stage(v)
        z_next, y = self._log(v)
        outs = [ca.densify(z_next), ca.densify(y)]  # the C loop indexes every entry
        if hasattr(ca, "cse"):
            outs = ca.cse(outs)
        return ca.Function("cobot_step", [zs, cs, ss], outs, ["z", "c", "seq"], ["z_next", "y"])

    def _symbols(self, zs: ca.SX, cs: ca.SX, ss: ca.SX) -> SimpleNamespace:
        """The step's inputs by name and the robot's matrices and Functions."""
        m = self.model
        n, g = m.n_links, m.n_gears
        fns = m.functions
        z, c, sq = self.z.split(zs), self.c.split(cs), self.seq.split(ss)
        p = c["p"]
        self._path_data = c.get("path")
        self._scalars = self._curve_scalars(c)
        A, S = fns["gear_matrix"](p)
        return SimpleNamespace(
            n=n,
            g=g,
            fns=fns,
            z=z,
            c=c,
            sq=sq,
            p=p,
            T_s=c["T_s"],
            t=sq["t"],
            A=ca.reshape(A, g, n),
            S=ca.reshape(S, g, g),
            B=fns["friction_matrix"](p),
            fk=fns["forward_kinematics"],
            jac=fns["jacobian"],
            dyn=fns["constrained_dynamics"],
            q=z["q"],
            dq=z["dq"],
        )

    def _sense(self, v: SimpleNamespace) -> None:
        """1. Quantised angles (the encoders) and filtered velocities (:mod:`.sensors`)."""
        v.q_meas = self._quantise(v.q, v.c["resolution"])
        self._estimate_velocity(v)

    def _quantise(self, q: ca.SX, resolution: ca.SX) -> ca.SX:
        """The encoders' angles; ``q`` itself for ideal angles, no quantiser compiled in.

        The quantiser passes ``q`` at a resolution ``<= 0`` (``0 + q``: the same number,
        a zero's sign aside), so a loop for ideal angles need not run it (two divisions
        and two ``floor`` calls per sample): whether the angles are quantised is
        structure (:func:`~.loop.get_simulator`'s key), the resolution an input.
        """
        if self.sensors.counts_per_rev is None:
            return q
        return self.sensors.quantise(q, resolution)

    def _estimate_velocity(self, v: SimpleNamespace) -> None:
        """1b. The velocity estimate from ``v.q_meas``: the controller's half of sensing."""
        nf, c = self.sensors.n_filter_states, v.c
        Ad = ca.reshape(c["Ad"], nf, nf)
        Bd = ca.reshape(c["Bd"], nf, 1)
        Cd = ca.reshape(c["Cd"], 1, nf)
        v.dq_meas, v.xf_next = self.sensors.estimate(
            v.q_meas, v.dq, v.z["q_prev"], v.z["xf"], v.T_s, Ad, Bd, Cd
        )

    def _estimate(self, v: SimpleNamespace) -> None:
        """2. Progress ``s_h`` of the true end effector (Newton), path error, tangent."""
        v.X = v.fk(v.q, v.p)
        v.s_h = self._newton(v.z["s_h"], v.X, split_point(v.z["P_h"]))
        P_h, dP_h, ddP_h = self._curve_eval(v.s_h)
        v.P_h_next = ca.vertcat(P_h, dP_h, ddP_h)
        # |X - P_h| as sqrt(|.|^2 + 1e-300): the same value (to 1e-150 m), and a zero
        # derivative, not 0/0, where the arm is exactly on the path (the first samples):
        # derivations/smooth_run_cost.md, section 5
        v.path_error = ca.sqrt(ca.sumsqr(v.X - P_h) + 1e-300)
        v.tangent = dP_h / ca.fmax(ca.norm_2(dP_h), 1e-300)
        v.ends = (None, None)  # distance to an open path's end and start (HumanInputs)
        if not self.curve.closed:  # derivations/human_end_of_path.md, Eq. (2)
            s0, s1, _ = self._scalars
            speed, along = ca.norm_2(dP_h), ca.dot(v.X - P_h, v.tangent)
            v.ends = ((s1 - v.s_h) * speed - along, (v.s_h - s0) * speed + along)

    def _reference(self, v: SimpleNamespace) -> None:
        """3. Time-indexed reference (inputs) or path-indexed along ``s_r`` (Newton)."""
        if self.reference == "time":
            sq = v.sq
            v.q_d, v.dq_d, v.X_d, v.dX_d = sq["q_d"], sq["dq_d"], sq["X_d"], sq["dX_d"]
            v.s_r = v.z["s_r"]
            v.joint_tangent = None
            return
        X_m = v.fk(v.q_meas, v.p)
        v.s_r = self._newton(v.z["s_r"], X_m, split_point(v.z["P_r"]))
        P_r, dP_r, ddP_r = self._curve_eval(v.s_r)
        v.P_r_next = ca.vertcat(P_r, dP_r, ddP_r)
        V_m = v.jac(v.q_meas, v.p) @ v.dq_meas
        # the forward part of the measured motion: a task runs from the path's start to
        # its end (derivations/velocity_ratio_startup.md, Eq. S13)
        sdot = ca.fmax(ca.dot(dP_r, V_m) / ca.fmax(ca.dot(dP_r, dP_r), 1e-300), 0.0)
        q_tab, dq_tab = self._path_reference(v.s_r, v.c)
        v.X_d, v.dX_d, v.q_d, v.dq_d = P_r, dP_r * sdot, q_tab, dq_tab * sdot
        # the forward direction, also where sdot = 0 (Eq. S14); at an open path's end
        # (s_r clamped to s1) there is none: nothing lies ahead, and a human who pulls
        # the arm back to the end is not sent on past it (derivations/
        # velocity_ratio_startup.md, section 7)
        v.joint_tangent = dq_tab
        if not self.curve.closed:
            v.joint_tangent = ca.if_else(v.s_r < self._scalars[1], dq_tab, 0.0 * dq_tab)

    def _control(self, v: SimpleNamespace) -> None:
        """4. The controller's law: the command ``w_s_cmd`` and its next memory."""
        io = ControllerIO(
            q=v.q_meas,
            dq=v.dq_meas,
            w_s=v.z["u"],
            q_d=v.q_d,
            dq_d=v.dq_d,
            X_d=v.X_d,
            dX_d=v.dX_d,
            t=v.t,
            p=v.p,
            tangent=v.joint_tangent,
        )
        v.w_cmd, v.mem_next = self.controller.law_outputs(self.model, io, v.c["gains"], v.z["mem"])

    def _hold(self, v: SimpleNamespace) -> None:
        """The command clipped to the motor's speed limit, held over the sample."""
        w_max = v.c["w_max"]
        v.u = ca.fmin(ca.fmax(v.w_cmd, -w_max), w_max)
        v.sat_speed = ca.mmax(ca.fabs(v.w_cmd)) > w_max

    def _aimed_point(self, v: SimpleNamespace) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The human's aimed point ``X_h``, its velocity and acceleration at ``t_k``.

        ``X_h(t_k + tau) = P(sigma(t_k + tau))`` is expanded to second order in ``tau``
        within the sample (error <= tau^3/6 max|d^3 X_h/dt^3|, about 1e-13 m for the
        paper's paths at T_s = 1 ms), which saves the curve's trigonometry at every RK4
        stage.
        """
        c_s0, c_s1, c_t_f = self._scalars
        rate = (c_s1 - c_s0) / c_t_f
        sig_rate = self.human_law.unpack(v.c["human"])["pace"] * rate
        sig = c_s0 + sig_rate * v.t
        moving = 1.0
        if not self.curve.closed:
            moving = ca.if_else(sig < c_s1, 1.0, 0.0)
            sig = ca.fmin(sig, c_s1)
        P_k, dP_k, ddP_k = self._curve_eval(sig)
        return P_k, dP_k * (sig_rate * moving), ddP_k * (sig_rate * moving) ** 2

    def _integrate(self, v: SimpleNamespace) -> None:
        """5. Plant, motor and energies over the sample: ``substeps`` RK4 steps."""
        n, g, nm, p = v.n, v.g, self.motor.n_states, v.p
        law, hp = self.human_law, self.human_law.unpack(v.c["human"])
        a_max, noise = v.c["a_max"], v.sq["noise"]
        Xh0, Vh0, Ah0 = self._aimed_point(v)

        def human_force(tau: ca.SX | float, Xe: ca.SX, Ve: ca.SX) -> ca.SX:
            X_h = Xh0 + tau * Vh0 + 0.5 * tau**2 * Ah0
            dX_h = Vh0 + tau * Ah0
            return law.force(hp, HumanInputs(X_h, dX_h, Xe, Ve, v.tangent, noise, *v.ends))

        def rhs(x: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, dict[str, ca.SX]]:
            qq, dqq = x[0:n], x[n : 2 * n]
            xm = x[2 * n : 2 * n + g * nm]
            w_k, dw_k, dxm, lim = [], [], [], []
            for k in range(g):
                xk = xm[k * nm : (k + 1) * nm]
                dxk, dwk, lk = self.motor.derivative(xk, v.u[k], a_max)
                w_k.append(self.motor.speed(xk))
                dw_k.append(dwk)
                dxm.append(dxk)
                lim.append(lk)
            w_s, dws = ca.vertcat(*w_k), ca.vertcat(*dw_k)
            Xe = v.fk(qq, p)
            Ve = v.jac(qq, p) @ dqq
            F = human_force(tau, Xe, Ve)
            ddq, lam = v.dyn(qq, dqq, w_s, dws, F, p)
            dE = ca.vertcat(ca.dot(F, Ve), ca.dot(lam, v.S @ w_s), ca.dot(dqq, v.B @ dqq))
            extra = {"F": F, "lam": lam, "w_s": w_s, "lim": ca.vertcat(*lim), "X": Xe}
            return ca.vertcat(dqq, ddq, *dxm, dE), extra

        x = ca.vertcat(v.q, v.dq, v.z["xm"], v.z["E"])
        h = v.T_s / self.substeps
        tau: ca.SX | float = 0.0
        first: dict[str, ca.SX] = {}
        for _ in range(self.substeps):
            k1, ex = rhs(x, tau)
            if not first:
                first = ex
            k2, _ = rhs(x + h / 2 * k1, tau + h / 2)
            k3, _ = rhs(x + h / 2 * k2, tau + h / 2)
            k4, _ = rhs(x + h * k3, tau + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            tau = tau + h
        v.x_next, v.first = x, first

    def _next_blocks(self, v: SimpleNamespace) -> dict[str, ca.SX]:
        """The next state's blocks (layout ``z``) that the stages run so far have made."""
        n, g, nm = v.n, v.g, self.motor.n_states
        out: dict[str, ca.SX] = {}
        if hasattr(v, "x_next"):  # the plant's half
            x = v.x_next
            out["q"], out["dq"] = x[0:n], x[n : 2 * n]
            out["xm"], out["E"] = x[2 * n : 2 * n + g * nm], x[2 * n + g * nm :]
            out["s_h"], out["P_h"] = v.s_h, v.P_h_next
        if hasattr(v, "mem_next"):  # the controller's half
            out["u"], out["q_prev"], out["xf"] = v.u, v.q_meas, v.xf_next
            out["mem"], out["s_r"] = v.mem_next, v.s_r
            if "P_r" in carried_blocks(self.reference):
                out["P_r"] = v.P_r_next
        return out

    def _values(self, v: SimpleNamespace) -> dict[str, ca.SX]:
        """The logged signals (layout ``y``) that the stages run so far have made."""
        fns = v.fns
        out: dict[str, ca.SX] = {}
        if hasattr(v, "x_next"):  # the plant's half
            w_s0 = v.first["w_s"]
            if "jacobian_det" in fns:
                det_J = fns["jacobian_det"](v.q, v.p)
            else:
                det_J = ca.sqrt(fns["manipulability_sq"](v.q, v.p))
            out.update(
                q=v.q,
                dq=v.dq,
                w_s=w_s0,
                X=v.X,
                F=v.first["F"],
                lam=v.first["lam"],
                residual=v.A @ v.dq - v.S @ w_s0,
                det_J=det_J,
                path_error=v.path_error,
                s_h=v.s_h,
                sat_accel=ca.mmax(v.first["lim"]),
                E=v.z["E"],
            )
        if hasattr(v, "mem_next"):  # the controller's half
            out.update(
                q_meas=v.q_meas,
                dq_meas=v.dq_meas,
                w_s_cmd=v.w_cmd,
                u=v.u,
                sat_speed=v.sat_speed,
                X_d=v.X_d,
                dX_d=v.dX_d,
                q_d=v.q_d,
                dq_d=v.dq_d,
                s_r=v.s_r,
            )
        return out

    def _log(self, v: SimpleNamespace) -> tuple[ca.SX, ca.SX]:
        """The next state and the logged signals of the sample (layouts ``z``, ``y``)."""
        z_next = stack(self.z, self._next_blocks(v))
        y = stack(self.y, self._values(v))
        assert z_next.numel() == self.z.size and y.numel() == self.y.size
        return z_next, y

    def _full_state(self, given: dict[str, ca.SX]) -> ca.SX:
        """A state symbol of layout ``z`` from the blocks ``given`` (zeros elsewhere)."""
        blocks = self.z.slices.items()
        return ca.vertcat(*[given.get(k, ca.SX.zeros(sl.stop - sl.start)) for k, sl in blocks])

    def _build_controller(self) -> ca.Function:
        n = self.model.n_links
        qm, dq = ca.SX.sym("q_meas", n), ca.SX.sym("dq", n)
        xc = ca.SX.sym("xc", self.xc.size)
        cs, ss = ca.SX.sym("c", self.c.size), ca.SX.sym("seq", self.seq.size)
        v = self._symbols(self._full_state({**self.xc.split(xc), "dq": dq}), cs, ss)
        v.q_meas = qm
        for stage in (self._estimate_velocity, self._reference, self._control, self._hold):
            stage(v)
        outs = [
            ca.densify(v.u),
            ca.densify(stack(self.xc, self._next_blocks(v))),
            ca.densify(stack(self.yc, self._values(v))),
        ]
        return ca.Function(
            "cobot_controller",
            [qm, dq, xc, cs, ss],
            outs,
            ["q_meas", "dq", "xc", "c", "seq"],
            ["u", "xc_next", "yc"],
        )

    def _build_plant(self) -> ca.Function:
        xp, u = ca.SX.sym("xp", self.xp.size), ca.SX.sym("u", self.model.n_gears)
        cs, ss = ca.SX.sym("c", self.c.size), ca.SX.sym("seq", self.seq.size)
        v = self._symbols(self._full_state(self.xp.split(xp)), cs, ss)
        v.u = u
        for stage in (self._estimate, self._integrate):
            stage(v)
        outs = [
            ca.densify(stack(self.xp, self._next_blocks(v))),
            ca.densify(stack(self.yp, self._values(v))),
        ]
        return ca.Function(
            "cobot_plant", [xp, u, cs, ss], outs, ["xp", "u", "c", "seq"], ["xp_next", "yp"]
        )

    def _build_measure(self) -> ca.Function:
        xp, cs = ca.SX.sym("xp", self.xp.size), ca.SX.sym("c", self.c.size)
        blocks, c = self.xp.split(xp), self.c.split(cs)
        q, dq = blocks["q"], blocks["dq"]
        q_meas = self._quantise(q, c["resolution"])
        X = self.model.functions["forward_kinematics"](q, c["p"])
        return ca.Function(
            "cobot_measure",
            [xp, cs],
            [ca.densify(q_meas), q, dq, X],
            ["xp", "c"],
            ["q_meas", "q", "dq", "X"],
        )
