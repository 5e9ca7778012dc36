"""Independent numpy reference of the planar N-link arm (no SymPy, no CasADi).

Textbook kinematics: link i has absolute angle phi_i = q_1 + ... + q_i; column j of the
Jacobian is sum_{a >= j} L_a (-sin phi_a, cos phi_a); the mass matrix is
sum_i m_i Jv_i^T Jv_i + I_i Jw_i^T Jw_i with centre-of-mass Jacobians Jv_i and
Jw_i = [1, ..., 1 (i + 1 times), 0, ...] (inertias about the centre of mass).
"""

import numpy as np


def lengths(params):
    if hasattr(params, "links"):
        return (
            [lk.length for lk in params.links],
            [lk.com for lk in params.links],
            [lk.mass for lk in params.links],
            [lk.inertia for lk in params.links],
        )
    return (
        [params.L1, params.L2],
        [params.d1, params.d2],
        [params.m1, params.m2],
        [params.I1, params.I2],
    )


def jacobian(q, params):
    L, _, _, _ = lengths(params)
    phi = np.cumsum(q)
    n = len(q)
    J = np.zeros((2, n))
    for j in range(n):
        for a in range(j, n):
            J[:, j] += L[a] * np.array([-np.sin(phi[a]), np.cos(phi[a])])
    return J


def mass_matrix(q, params):
    L, d, m, inertia = lengths(params)
    phi = np.cumsum(q)
    n = len(q)
    M = np.zeros((n, n))
    for i in range(n):
        Jv = np.zeros((2, n))
        for j in range(i + 1):
            for a in range(j, i + 1):
                la = d[a] if a == i else L[a]
                Jv[:, j] += la * np.array([-np.sin(phi[a]), np.cos(phi[a])])
        Jw = np.zeros((1, n))
        Jw[0, : i + 1] = 1.0
        M += m[i] * Jv.T @ Jv + inertia[i] * Jw.T @ Jw
    return M


def measures(q, params):
    """The four measures and the ellipse from the SVD of J (numpy.linalg)."""
    J = jacobian(q, params)
    M = mass_matrix(q, params)
    U, s, _ = np.linalg.svd(J)
    K = J @ np.linalg.inv(M)
    return {
        "yoshikawa": float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0))),
        "invcondition": float(s[1] / s[0]),
        "minsingular": float(s[1]),
        "maxsingular": float(s[0]),
        "dynamic": float(np.sqrt(max(np.linalg.det(K @ K.T), 0.0))),
        "ellipse_direction": U[:, 0],
    }
