r"""Lagrangian derivation of a planar differential-gear cobot, in SymPy.

Everything here is symbolic: parameters stay symbols (``L1``, ``r_s``...) so the
expressions can be read, printed in LaTeX and trusted, and are turned into numbers only
by the ``codegen`` layer. Units are SI, angles in radians.

Kinematics. Link i has absolute angle :math:`\phi_i = q_1 + \dots + q_i` (q_i for
i > 1 is relative to link i - 1, as the paper's Table 2 confirms), joint-to-joint
length :math:`L_i`, centre of mass at :math:`d_i` along it, mass :math:`m_i`, inertia
:math:`I_i` about the centre of mass, viscous friction :math:`b_i` at its joint.

Dynamics (Eq. 1 of [1]_, generalised to N links and N - 1 gears). In the horizontal
plane the Lagrangian is the kinetic energy alone, and with the gear constraint
adjoined through multipliers :math:`\lambda`:

.. math::

    M(q)\ddot q + C(q, \dot q)\dot q + B\dot q = A^T \lambda + J^T F,
    \qquad A \dot q = S \omega_s,

where gear k couples joints k and k + 1 with the row
:math:`[\dots, r_r + r_s, -r_r, \dots]` and :math:`S = \mathrm{diag}(r_s)`
(Eq. 1 of [1]_: :math:`(r_r + r_s)\dot\theta_1 - r_r\dot\theta_2 - r_s\omega_s = 0`).
The step-by-step derivation is in ``derivations/`` (regenerate with
``cobot-design derive``).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import combinations

import sympy as sp

from .._validate import unknown_keys
from ..params import ChainParams, CobotParams

__all__ = ["SymbolicModel", "derive", "MAX_DERIVE_LINKS"]

#: Largest number of links :func:`derive` accepts. Symbolic derivation time grows about
#: 2.3 times per link (N = 6 took 9 s on the reference machine, so N = 8 takes about a
#: minute, N = 12 would take hours); beyond 8 links derive numerically instead.
MAX_DERIVE_LINKS = 8


@dataclass(frozen=True)
class SymbolicModel:
    """The symbolic model of a planar N-link cobot with differential gears.

    Attributes
    ----------
    name : str
        Label of the robot (``"paper_cobot"`` for the paper's robot).
    n_links : int
        Number of links and joints, N.
    q, dq, ddq : sympy.Matrix
        Joint angles (rad), velocities (rad/s), accelerations (rad/s^2), N x 1.
    w_s : sympy.Matrix
        Sun-gear (motor) speeds, rad/s, (N - 1) x 1.
    F : sympy.Matrix
        Human force on the end effector, N, 2 x 1 (``Fx, Fy``).
    lam : sympy.Matrix
        Gear constraint multipliers, (N - 1) x 1.
    params : dict of str to sympy.Symbol
        Parameter symbols keyed by the field names of :class:`~cobot_design.CobotParams`
        (N = 2) or by :meth:`~cobot_design.ChainParams.symbol_values` names.
    phi : list of sympy.Expr
        Absolute link angles.
    joints : list of sympy.Matrix
        Positions of the distal end of each link, 2 x 1 each (the last is X).
    coms : list of sympy.Matrix
        Positions of the centres of mass.
    kinetic_energy, lagrangian : sympy.Expr
        T and L = T (no potential energy in the horizontal plane).
    M, C, B : sympy.Matrix
        Mass matrix, Coriolis matrix (Christoffel symbols), viscous friction, N x N.
    X : sympy.Matrix
        End-effector position, m, 2 x 1.
    J : sympy.Matrix
        End-effector Jacobian dX/dq, 2 x N.
    det_J : sympy.Expr or None
        det J (N = 2 only, simplifies to ``L1*L2*sin(q2)``).
    manipulability_sq : sympy.Expr
        det(J J^T), the squared Yoshikawa manipulability.
    A, S : sympy.Matrix
        Gear constraint in Pfaffian form ``A dq = S w_s`` ((N-1) x N and (N-1) x (N-1)).
    gear_residual : sympy.Matrix
        ``A dq - S w_s`` (zero on the constraint).
    eom : sympy.Matrix
        Residual ``M ddq + C dq + B dq - A^T lam - J^T F`` of the equations of motion.
    singular_configurations : list of dict
        Joint values where J loses rank, e.g. ``[{q2: 0}, {q2: pi}]`` for N = 2.
    derivation_time : float
        Wall time of the derivation, s.
    """

    name: str
    n_links: int
    q: sp.Matrix
    dq: sp.Matrix
    ddq: sp.Matrix
    w_s: sp.Matrix
    F: sp.Matrix
    lam: sp.Matrix
    params: dict[str, sp.Symbol]
    phi: list[sp.Expr]
    joints: list[sp.Matrix]
    coms: list[sp.Matrix]
    kinetic_energy: sp.Expr
    lagrangian: sp.Expr
    M: sp.Matrix
    C: sp.Matrix
    B: sp.Matrix
    X: sp.Matrix
    J: sp.Matrix
    det_J: sp.Expr | None
    manipulability_sq: sp.Expr
    A: sp.Matrix
    S: sp.Matrix
    gear_residual: sp.Matrix
    eom: sp.Matrix
    singular_configurations: list[dict[sp.Symbol, sp.Expr]]
    derivation_time: float = field(default=0.0, compare=False)

    def subs_params(self, values: dict[str, float]) -> dict[sp.Symbol, float]:
        """Turn a ``{name: value}`` mapping into a SymPy substitution dict.

        Parameters
        ----------
        values : dict of str to float
            Parameter values by symbol name (see :attr:`params`).

        Returns
        -------
        dict of sympy.Symbol to float
            Ready for ``expr.subs``.

        Raises
        ------
        ValueError
            For a name that is not a parameter of the model, naming it and its value.
        """
        unknown = unknown_keys(values, self.params)
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r} = {values[unknown[0]]!r}")
        return {self.params[k]: v for k, v in values.items()}


def derive(chain: CobotParams | ChainParams | int | None = None) -> SymbolicModel:
    """Derive the symbolic model of a planar differential-gear cobot.

    Parameters
    ----------
    chain : CobotParams, ChainParams, int or None
        The robot. ``None`` (default) is the paper's 2-link robot; an ``int`` N gives a
        generic N-link chain. Only the number of links matters: parameters stay symbols.

    Returns
    -------
    SymbolicModel

    Raises
    ------
    ValueError
        If N is not a positive integer or exceeds :data:`MAX_DERIVE_LINKS`.

    Notes
    -----
    The derivation is cached per N; the paper's robot takes well under a second.

    Examples
    --------
    >>> m = derive()
    >>> m.det_J
    L1*L2*sin(q2)
    """
    if chain is None:
        n, name = 2, "paper_cobot"
    elif isinstance(chain, CobotParams):
        n, name = 2, "paper_cobot"
    elif isinstance(chain, ChainParams):
        n, name = chain.n_links, chain.name
    elif isinstance(chain, int) and not isinstance(chain, bool):
        n, name = chain, f"chain{chain}"
    else:
        raise ValueError(f"chain must be CobotParams, ChainParams, int or None, got {chain!r}")
    if n < 1:
        raise ValueError(f"chain must have at least one link, got N = {n}")
    if n > MAX_DERIVE_LINKS:
        raise ValueError(
            f"N = {n} links exceeds the limit of {MAX_DERIVE_LINKS} for symbolic derivation "
            f"(its time grows about 2.3x per link: N = 6 takes about 9 s, N = "
            f"{MAX_DERIVE_LINKS} about {9 * 2.3 ** (MAX_DERIVE_LINKS - 6):.0f} s)"
        )
    model = _derive(n)
    if name != model.name:
        object.__setattr__(model, "name", name)  # cached core shared; name is a label
    return model


@lru_cache(maxsize=16)
def _derive_cached(n: int) -> SymbolicModel:
    return _derive_uncached(n)


def _derive(n: int) -> SymbolicModel:
    base = _derive_cached(n)
    # a shallow copy so each caller's label is its own
    return SymbolicModel(**{f: getattr(base, f) for f in base.__dataclass_fields__})


def _param_symbols(n: int) -> dict[str, sp.Symbol]:
    pos = {"positive": True}
    out: dict[str, sp.Symbol] = {}
    for i in range(1, n + 1):
        out[f"L{i}"] = sp.Symbol(f"L{i}", **pos)
        out[f"d{i}"] = sp.Symbol(f"d{i}", **pos)
        out[f"m{i}"] = sp.Symbol(f"m{i}", **pos)
        out[f"I{i}"] = sp.Symbol(f"I{i}", nonnegative=True)
        out[f"b{i}"] = sp.Symbol(f"b{i}", nonnegative=True)
    for k in range(1, n):
        suffix = "" if n == 2 else str(k)
        out[f"r_r{suffix}"] = sp.Symbol(f"r_r{suffix}", **pos)
        out[f"r_s{suffix}"] = sp.Symbol(f"r_s{suffix}", **pos)
    return out


def _derive_uncached(n: int) -> SymbolicModel:
    """The derivation in stages: symbols, kinematics, energy, M and C, J, gears, Eq. 1."""
    t0 = time.perf_counter()
    p = _param_symbols(n)
    q, dq, ddq, w_s, lam, F = _state_symbols(n)
    L = [p[f"L{i}"] for i in range(1, n + 1)]
    d = [p[f"d{i}"] for i in range(1, n + 1)]
    phi, dphi, joints, coms = _kinematics(q, dq, L, d)
    X = joints[-1]
    T = _kinetic_energy(p, L, d, phi, dphi)
    lagrangian = T  # horizontal plane: no potential energy (Eq. 1 has no gravity term)
    M = _mass_matrix(T, dq, p)
    C = _coriolis_matrix(M, q, dq)
    B = sp.diag(*[p[f"b{i}"] for i in range(1, n + 1)])
    J, minors, det_J, manip_sq = _jacobian_measures(X, q, L, phi)
    A, S, gear_residual = _gear_constraint(p, dq, w_s, n)

    eom = M * ddq + C * dq + B * dq - J.T * F
    if n > 1:
        eom = eom - A.T * lam

    singular = _singular_configurations(minors, q, det_J, n)
    elapsed = time.perf_counter() - t0
    return SymbolicModel(
        name="paper_cobot" if n == 2 else f"chain{n}",
        n_links=n,
        q=q,
        dq=dq,
        ddq=ddq,
        w_s=w_s,
        F=F,
        lam=lam,
        params=p,
        phi=phi,
        joints=joints,
        coms=coms,
        kinetic_energy=T,
        lagrangian=lagrangian,
        M=M,
        C=C,
        B=B,
        X=X,
        J=J,
        det_J=det_J,
        manipulability_sq=manip_sq,
        A=A,
        S=S,
        gear_residual=gear_residual,
        eom=eom,
        singular_configurations=singular,
        derivation_time=elapsed,
    )


def _state_symbols(
    n: int,
) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """``q, dq, ddq`` (N), ``w_s, lambda`` (N - 1, unnumbered for N = 2) and ``F``."""
    q = sp.Matrix(sp.symbols(f"q1:{n + 1}", real=True))
    dq = sp.Matrix(sp.symbols(f"dq1:{n + 1}", real=True))
    ddq = sp.Matrix(sp.symbols(f"ddq1:{n + 1}", real=True))
    w_s = (
        sp.Matrix(sp.symbols(f"w_s1:{n}", real=True))
        if n > 2
        else sp.Matrix([sp.Symbol("w_s", real=True)] * (n - 1))
    )
    lam = (
        sp.Matrix(sp.symbols(f"lambda1:{n}", real=True))
        if n > 2
        else sp.Matrix([sp.Symbol("lambda", real=True)] * (n - 1))
    )
    F = sp.Matrix(sp.symbols("F_x F_y", real=True))
    return q, dq, ddq, w_s, lam, F


def _kinematics(
    q: sp.Matrix, dq: sp.Matrix, L: list[sp.Symbol], d: list[sp.Symbol]
) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Matrix], list[sp.Matrix]]:
    """Absolute angles and rates, joint and centre-of-mass positions.

    derivations/ section "Kinematics"; the last joint is the end effector ``X``.
    """
    n = len(L)
    phi = [sum(q[: i + 1], sp.S.Zero) for i in range(n)]
    dphi = [sum(dq[: i + 1], sp.S.Zero) for i in range(n)]
    joints, coms = [], []
    prev = sp.zeros(2, 1)
    for i in range(n):
        u = sp.Matrix([sp.cos(phi[i]), sp.sin(phi[i])])
        coms.append(prev + d[i] * u)
        prev = prev + L[i] * u
        joints.append(prev)
    return phi, dphi, joints, coms


def _kinetic_energy(
    p: dict[str, sp.Symbol],
    L: list[sp.Symbol],
    d: list[sp.Symbol],
    phi: list[sp.Expr],
    dphi: list[sp.Expr],
) -> sp.Expr:
    """Kinetic energy, expanded (derivations/ section "Kinetic energy").

    The velocity of the centre of mass of link i is sum_a l_a dphi_a e_perp(phi_a)
    (l_a = L_a for a < i, d_i for a = i), and e_perp(x) . e_perp(y) = cos(x - y), so
    |v_ci|^2 is written without expanding products of sines and cosines.
    """
    n = len(L)
    m = [p[f"m{i}"] for i in range(1, n + 1)]
    inertia = [p[f"I{i}"] for i in range(1, n + 1)]
    T = sp.S.Zero
    for i in range(n):
        lengths = [L[a] for a in range(i)] + [d[i]]
        v_sq = sp.S.Zero
        for a in range(i + 1):
            for c in range(i + 1):
                v_sq += lengths[a] * lengths[c] * dphi[a] * dphi[c] * sp.cos(phi[a] - phi[c])
        T += sp.Rational(1, 2) * m[i] * v_sq + sp.Rational(1, 2) * inertia[i] * dphi[i] ** 2
    return sp.expand(T)


def _mass_matrix(T: sp.Expr, dq: sp.Matrix, p: dict[str, sp.Symbol]) -> sp.Matrix:
    """Mass matrix of Eq. 1: T = 1/2 dq^T M dq."""
    M = sp.hessian(T, list(dq)).applyfunc(lambda e: sp.collect(sp.expand(e), list(p.values())))
    return M.applyfunc(sp.factor_terms)


def _coriolis_matrix(M: sp.Matrix, q: sp.Matrix, dq: sp.Matrix) -> sp.Matrix:
    """Coriolis matrix of Eq. 1 from Christoffel symbols of the first kind.

    C_kj = sum_i c_ijk dq_i, c_ijk = 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k), which
    makes dM/dt - 2C skew-symmetric.
    """
    n = M.shape[0]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            c_kj = sp.S.Zero
            for i in range(n):
                c_kj += (
                    sp.Rational(1, 2)
                    * (M[k, j].diff(q[i]) + M[k, i].diff(q[j]) - M[i, j].diff(q[k]))
                    * dq[i]
                )
            C[k, j] = sp.factor_terms(sp.expand(c_kj))
    return C


def _jacobian_measures(
    X: sp.Matrix, q: sp.Matrix, L: list[sp.Symbol], phi: list[sp.Expr]
) -> tuple[sp.Matrix, dict[tuple[int, int], sp.Expr], sp.Expr | None, sp.Expr]:
    """End-effector Jacobian, its 2x2 minors, ``det J`` (N = 2) and ``det(J J^T)``.

    Column j of J is sum_{a >= j} L_a e_perp(phi_a) and det[e_perp(x), e_perp(y)] =
    sin(y - x), so the minor of columns (j, k) is sum_{a >= j, c >= k} L_a L_c
    sin(phi_c - phi_a) (derivations/ "Jacobian").
    """
    n = len(L)
    J = X.jacobian(q)
    minors = {
        (j, k): sp.expand(
            sum(
                (L[a] * L[c] * sp.sin(phi[c] - phi[a]) for a in range(j, n) for c in range(k, n)),
                sp.S.Zero,
            )
        )
        for j, k in combinations(range(n), 2)
    }
    if n == 2:
        # Computed from J itself (not the identity above) so the test of
        # det J = L1 L2 sin(q2) checks the derivation.
        det_J = sp.simplify(sp.trigsimp(sp.expand_trig(J.det())))
        return J, minors, det_J, det_J**2
    # Cauchy-Binet: det(J J^T) = sum over column pairs of the squared minors.
    return J, minors, None, sum((mnr**2 for mnr in minors.values()), sp.S.Zero)


def _gear_constraint(
    p: dict[str, sp.Symbol], dq: sp.Matrix, w_s: sp.Matrix, n: int
) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Gear constraint of Eq. 1, ``A dq = S w_s``, one row per neighbouring pair."""
    A = sp.zeros(n - 1, n)
    s_diag = []
    for k in range(n - 1):
        suffix = "" if n == 2 else str(k + 1)
        r_r, r_s = p[f"r_r{suffix}"], p[f"r_s{suffix}"]
        A[k, k] = r_r + r_s
        A[k, k + 1] = -r_r
        s_diag.append(r_s)
    S = sp.diag(*s_diag) if s_diag else sp.zeros(0, 0)
    gear_residual = A * dq - S * w_s if n > 1 else sp.zeros(0, 1)
    return A, S, gear_residual


def _principal(values: list[sp.Expr]) -> list[sp.Expr]:
    """Keep solutions in [0, 2 pi), sorted, without duplicates."""
    out = sorted({sp.Mod(v, 2 * sp.pi) for v in values}, key=lambda v: float(v))
    return out


def _singular_configurations(
    minors: dict[tuple[int, int], sp.Expr], q: sp.Matrix, det_J: sp.Expr | None, n: int
) -> list[dict[sp.Symbol, sp.Expr]]:
    """Solve rank(J) < 2 symbolically.

    N = 2: ``solve(det J = 0, q2)``. N > 2: the minor of columns (k - 1, k) is solved
    for q_k from the last joint backwards with the later joints substituted; for
    generic link lengths (no sub-chain folding to zero length) this gives every
    singular configuration: all links collinear (derivations/ section "Singularities").
    """
    if n == 1:
        return []
    if n == 2:
        sols = sp.solve(det_J, q[1])
        return [{q[1]: v} for v in _principal(sols)]
    branches: list[dict[sp.Symbol, sp.Expr]] = [{}]
    for k in range(n - 1, 0, -1):
        new = []
        for br in branches:
            minor = sp.simplify(minors[(k - 1, k)].subs(br))
            sols = sp.solve(minor, q[k])
            for v in _principal(sols):
                new.append({**br, q[k]: v})
        branches = new
    return [dict(sorted(br.items(), key=lambda kv: str(kv[0]))) for br in branches]
