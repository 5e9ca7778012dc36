"""The benchmarks' plain-Python closed loop: the paper cobot in ``math`` floats.

One copy for ``bench_simulation.py`` (the plain-Python baseline of ``simulate``) and
``bench_peers.py`` (the same loop handed to python-control, scipy and Drake): the 2-link
robot of Table 1 with the gear constraint (Eq. (1), index-reduced as in
``derivations/paper_cobot.md``), the first-order motor, the leader on the circle of
Eq. (11) and the toy ``proportional-ratio`` law, as the toolbox's loop runs them.
"""

from __future__ import annotations

import math

import numpy as np

import cobot_design as cd
from cobot_design.control.registry import get_controller
from cobot_design.paths.curves import from_experiment
from cobot_design.paths.reference import joint_path
from cobot_design.simulation import get_human

PATH, CONTROLLER, HUMAN = "circle", "proportional-ratio", "leader"
T_S, T_F, W_MAX, TAU_M = 1e-3, 30.0, 100.0, 0.01


def paper_loop(t_f: float = T_F, T_s: float = T_S, substeps: int = 1) -> dict:
    """The closed loop's pieces in ``math`` floats: ``rhs(x, t, u)``, ``law(x, k)``, ``X(x)``.

    ``x = (q1, q2, dq1, dq2, w_s)``. The plant (``derivations/paper_cobot.md``):
    ``M ddq - A^T lam = J^T F - C dq - B dq``, ``A ddq = S dw_s``, so
    ``lam = (S dw_s - A M^-1 r) / (A M^-1 A^T)`` and ``ddq = M^-1 (r + A^T lam)``; the
    motor ``dw_s = (u - w_s) / 0.01``; the human ``F = K (P(t) - X) + D (dP(t) - V)``
    towards ``P(t) = (0.38 + 0.08 cos a, -0.20 - 0.08 sin a)``, ``a = 2 pi t / 30 - pi``
    (Eq. (11)); the law ``u = S^-1 A (dq + k_p (sqrt(dq.dq + eps^2) - eps) (q_d - q))``
    clipped to 100 rad/s, ``q_d`` the time-indexed joint reference at the sample (made
    here, before any timing). ``step(x, k)`` holds the command over ``substeps`` RK4
    steps of the sample ``T_s``; ``n`` samples cover ``[0, t_f]``.
    """
    model = cd.numeric_model()
    p = model.params
    L1, L2, d1, d2, m1, m2 = p.L1, p.L2, p.d1, p.d2, p.m1, p.m2
    I1, I2, b1, b2, rr, rs = p.I1, p.I2, p.b1, p.b2, p.r_r, p.r_s
    a1, a2 = rr + rs, -rr  # A = [r_r + r_s, -r_r], S = [r_s]
    curve = from_experiment(PATH)
    ctrl = get_controller(CONTROLLER)
    k_p, eps = float(ctrl.gains[0]), ctrl.epsilon
    human = get_human(HUMAN)
    K, D = human.stiffness, human.damping
    n = int(round(t_f / T_s)) + 1
    q_d = joint_path(curve, model.params).time_indexed(np.arange(n) * T_s)["q_d"].tolist()
    om = 2 * math.pi / curve.t_f  # the circle's period, 30 s

    def rhs(x, t, u):
        q1, q2, dq1, dq2, w = x
        dw = (u - w) / TAU_M
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        s2, c2 = math.sin(q2), math.cos(q2)
        X, Y = L1 * c1 + L2 * c12, L1 * s1 + L2 * s12
        j11, j12, j21, j22 = -L1 * s1 - L2 * s12, -L2 * s12, L1 * c1 + L2 * c12, L2 * c12
        Vx, Vy = j11 * dq1 + j12 * dq2, j21 * dq1 + j22 * dq2
        a = om * t - math.pi
        Px, Py = 0.38 + 0.08 * math.cos(a), -0.20 - 0.08 * math.sin(a)
        dPx, dPy = -0.08 * om * math.sin(a), -0.08 * om * math.cos(a)
        Fx, Fy = K * (Px - X) + D * (dPx - Vx), K * (Py - Y) + D * (dPy - Vy)
        h = L1 * d2 * m2 * s2
        M11 = I1 + I2 + L1 * L1 * m2 + 2 * L1 * d2 * m2 * c2 + d1 * d1 * m1 + d2 * d2 * m2
        M12 = I2 + L1 * d2 * m2 * c2 + d2 * d2 * m2
        M22 = I2 + d2 * d2 * m2
        r1 = j11 * Fx + j21 * Fy + h * dq2 * (2 * dq1 + dq2) - b1 * dq1
        r2 = j12 * Fx + j22 * Fy - h * dq1 * dq1 - b2 * dq2
        det = M11 * M22 - M12 * M12
        i11, i12, i22 = M22 / det, -M12 / det, M11 / det
        y1, y2 = i11 * r1 + i12 * r2, i12 * r1 + i22 * r2  # M^-1 r
        z1, z2 = i11 * a1 + i12 * a2, i12 * a1 + i22 * a2  # M^-1 A^T
        lam = (rs * dw - (a1 * y1 + a2 * y2)) / (a1 * z1 + a2 * z2)
        return (dq1, dq2, y1 + z1 * lam, y2 + z2 * lam, dw)

    def law_at(x, qd1, qd2):
        q1, q2, dq1, dq2, _ = x
        speed = math.sqrt(dq1 * dq1 + dq2 * dq2 + eps * eps) - eps
        v1, v2 = dq1 + k_p * speed * (qd1 - q1), dq2 + k_p * speed * (qd2 - q2)
        return min(max((a1 * v1 + a2 * v2) / rs, -W_MAX), W_MAX)

    def law(x, k):
        return law_at(x, *q_d[k])

    def law_continuous(x, t):  # the reference interpolated between its samples
        s = min(t / T_s, n - 1.000001)
        k = int(s)
        f = s - k
        (a, b), (c, d) = q_d[k], q_d[k + 1]
        return law_at(x, a + f * (c - a), b + f * (d - b))

    def step(x, k):
        """One sample: the law at ``t_k``, its command held over ``substeps`` RK4 steps."""
        t, u, h = k * T_s, law(x, k), T_s / substeps
        for i in range(substeps):
            ti = t + i * h
            k1 = rhs(x, ti, u)
            k2 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k1, strict=True)], ti + h / 2, u)
            k3 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k2, strict=True)], ti + h / 2, u)
            k4 = rhs([xi + h * ki for xi, ki in zip(x, k3, strict=True)], ti + h, u)
            x = [
                xi + h / 6 * (e1 + 2 * e2 + 2 * e3 + e4)
                for xi, e1, e2, e3, e4 in zip(x, k1, k2, k3, k4, strict=True)
            ]
        return x

    def position(x):
        c1, c12 = math.cos(x[0]), math.cos(x[0] + x[1])
        s1, s12 = math.sin(x[0]), math.sin(x[0] + x[1])
        return (L1 * c1 + L2 * c12, L1 * s1 + L2 * s12)

    x0 = [float(v) for v in curve.q0] + [0.0, 0.0, 0.0]
    return {
        "rhs": rhs,
        "law": law,
        "law_continuous": law_continuous,
        "step": step,
        "X": position,
        "x0": x0,
        "n": n,
    }
