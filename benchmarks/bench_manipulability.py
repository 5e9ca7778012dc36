"""A 400 x 400 workspace map of all manipulability measures, against numpy baselines.

Run: ``python benchmarks/bench_manipulability.py [--n 400] [--quick]``. A script, not a
test: timings depend on the machine. Measured in one run, on the paper's robot (Table 1),
elbow +1, the default extent (square of half-width 1.05 (L1 + L2)):

- ``workspace_map``: :func:`cobot_design.analysis.workspace_map`, all measures (w,
  sigma_min/sigma_max, sigma_min, w_d, sigma_max, ellipse angle): vectorised inverse
  kinematics and the measures' instructions replayed by numpy; cold (first call in the
  process: derivation, Function build) and warm (best of 15, interleaved with ``numpy
  closed``).
- ``numpy loop``: the same grid point by point in Python: closed-form inverse
  kinematics, textbook J and M of the 2-link arm as numpy arrays, ``np.linalg.svd`` of
  J, ``det`` and ``inv`` of M. ``--quick`` times a 20,000-point subset and scales it.
- ``numpy batched``: the same with stacked (n, 2, 2) arrays (``np.linalg.svd`` and
  ``inv`` broadcast over points): a stronger baseline than the loop, shown for honesty.
- ``numpy closed``: the closed forms ``workspace_map`` evaluates (no SVD, no inverse),
  vectorised in numpy, with the same inverse kinematics: the fastest honest baseline,
  best of 15.
- ``Function.map``: the measures alone through ``Function.map(n)`` built per call and
  numpy <-> ``DM`` conversions, the evaluation ``workspace_map`` used before issue 13.

Targets: the map in under 1 s (issue 6); warm ``workspace_map`` within 1.5x of
``numpy closed`` (issue 13). Ratios are of times measured in this run.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from cobot_design import CobotParams
from cobot_design.analysis import OUTPUTS, workspace_map

P = CobotParams()


def _grid(n: int) -> np.ndarray:
    r = 1.05 * (P.L1 + P.L2)
    x = np.linspace(-r, r, n)
    return np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)


def _jm(q1: float, q2: float) -> tuple[np.ndarray, np.ndarray]:
    """Textbook J and M of the 2-link arm (inertias about the centres of mass)."""
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    J = np.array([[-P.L1 * s1 - P.L2 * s12, -P.L2 * s12], [P.L1 * c1 + P.L2 * c12, P.L2 * c12]])
    c2 = np.cos(q2)
    m11 = P.I1 + P.I2 + P.m1 * P.d1**2 + P.m2 * (P.L1**2 + P.d2**2 + 2 * P.L1 * P.d2 * c2)
    m12 = P.I2 + P.m2 * (P.d2**2 + P.L1 * P.d2 * c2)
    m22 = P.I2 + P.m2 * P.d2**2
    return J, np.array([[m11, m12], [m12, m22]])


def numpy_loop(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-point Python loop; returns (values (n, 4) with NaN unreachable, seconds)."""
    out = np.full((len(points), 4), np.nan)
    t0 = time.perf_counter()
    for k, (x, y) in enumerate(points):
        c2 = (x * x + y * y - P.L1**2 - P.L2**2) / (2 * P.L1 * P.L2)
        if abs(c2) > 1.0 + 1e-12:
            continue
        q2 = np.arccos(min(max(c2, -1.0), 1.0))
        q1 = np.arctan2(y, x) - np.arctan2(P.L2 * np.sin(q2), P.L1 + P.L2 * np.cos(q2))
        J, M = _jm(q1, q2)
        s = np.linalg.svd(J, compute_uv=False)
        K = J @ np.linalg.inv(M)
        wd = np.sqrt(max(np.linalg.det(K @ K.T), 0.0))
        out[k] = (s[0] * s[1], s[1] / s[0], s[1], wd)
    return out, time.perf_counter() - t0


def numpy_batched(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The same, vectorised over points with stacked arrays."""
    t0 = time.perf_counter()
    x, y = points[:, 0], points[:, 1]
    c2 = (x * x + y * y - P.L1**2 - P.L2**2) / (2 * P.L1 * P.L2)
    ok = np.abs(c2) <= 1.0 + 1e-12
    q2 = np.arccos(np.clip(c2[ok], -1.0, 1.0))
    q1 = np.arctan2(y[ok], x[ok]) - np.arctan2(P.L2 * np.sin(q2), P.L1 + P.L2 * np.cos(q2))
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    J = np.empty((q1.size, 2, 2))
    J[:, 0, 0], J[:, 0, 1] = -P.L1 * s1 - P.L2 * s12, -P.L2 * s12
    J[:, 1, 0], J[:, 1, 1] = P.L1 * c1 + P.L2 * c12, P.L2 * c12
    cq = np.cos(q2)
    M = np.empty_like(J)
    M[:, 0, 0] = P.I1 + P.I2 + P.m1 * P.d1**2 + P.m2 * (P.L1**2 + P.d2**2 + 2 * P.L1 * P.d2 * cq)
    M[:, 0, 1] = M[:, 1, 0] = P.I2 + P.m2 * (P.d2**2 + P.L1 * P.d2 * cq)
    M[:, 1, 1] = P.I2 + P.m2 * P.d2**2
    s = np.linalg.svd(J, compute_uv=False)
    K = J @ np.linalg.inv(M)
    wd = np.sqrt(np.maximum(np.linalg.det(K @ np.swapaxes(K, 1, 2)), 0.0))
    out = np.full((len(points), 4), np.nan)
    out[ok] = np.column_stack([s[:, 0] * s[:, 1], s[:, 1] / s[:, 0], s[:, 1], wd])
    return out, time.perf_counter() - t0


def numpy_closed_form(n: int) -> tuple[np.ndarray, float]:
    """The closed forms workspace_map evaluates, written directly in vectorised numpy.

    The same inverse kinematics (elbow +1) and the same formulas as
    ``cobot_design.analysis.manipulability`` (its module docstring): w = L1 L2 |sin q2|,
    G = J J^T, lambda_1 = (a + c)/2 + sqrt(((a - c)/2)^2 + b^2), sigma_min = w /
    sqrt(lambda_1), sigma_min / sigma_max = w / lambda_1, w_d = w / det M, the ellipse
    angle atan2(2 b, a - c) / 2. No SVD: this is the baseline issue 13 names. Timed from
    the resolution, as workspace_map is (the grid is built inside). Returns (values
    (n * n, 6) in OUTPUTS order, NaN unreachable; seconds).
    """
    t0 = time.perf_counter()
    points = _grid(n)
    x, y = points[:, 0], points[:, 1]
    c2 = (x * x + y * y - P.L1**2 - P.L2**2) / (2 * P.L1 * P.L2)
    ok = np.abs(c2) <= 1.0 + 1e-12
    q2 = np.arccos(np.clip(c2[ok], -1.0, 1.0))
    s2, cq = np.sin(q2), np.cos(q2)
    q1 = np.arctan2(y[ok], x[ok]) - np.arctan2(P.L2 * s2, P.L1 + P.L2 * cq)
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    j11, j12 = -P.L1 * s1 - P.L2 * s12, -P.L2 * s12
    j21, j22 = P.L1 * c1 + P.L2 * c12, P.L2 * c12
    a, b, c = j11 * j11 + j12 * j12, j11 * j21 + j12 * j22, j21 * j21 + j22 * j22
    lam = 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b)
    den = np.maximum(lam, 1e-12)
    w = np.abs(P.L1 * P.L2 * s2)
    m11 = P.I1 + P.I2 + P.m1 * P.d1**2 + P.m2 * (P.L1**2 + P.d2**2 + 2 * P.L1 * P.d2 * cq)
    m12 = P.I2 + P.m2 * (P.d2**2 + P.L1 * P.d2 * cq)
    m22 = P.I2 + P.m2 * P.d2**2
    out = np.full((len(points), 6), np.nan)
    out[ok, 0] = w
    out[ok, 1] = w / den
    out[ok, 2] = w / np.sqrt(den)
    out[ok, 3] = w / (m11 * m22 - m12 * m12)
    out[ok, 4] = np.sqrt(lam)
    out[ok, 5] = 0.5 * np.arctan2(2.0 * b, a - c)
    return out, time.perf_counter() - t0


def function_map(points: np.ndarray) -> float:
    """Seconds of the evaluation workspace_map used before issue 13, on the same points.

    ``Function.map(n)`` of the bound stacked Function built for the call, the joint
    angles converted to a ``DM`` and the result back with ``.full()``.
    """
    import casadi as ca

    from cobot_design.analysis._measures import measure_functions
    from cobot_design.paths.ik import inverse_kinematics

    q, ok = inverse_kinematics(points, P, 1)
    f_stacked = measure_functions(P, 1e-12)[3]  # the bound stacked Function of all measures
    t0 = time.perf_counter()
    f_stacked.map(int(ok.sum()))(ca.DM(np.ascontiguousarray(q[ok].T))).full()
    return time.perf_counter() - t0


def main() -> None:
    """Run the benchmark and print the timings and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400, help="grid points per axis")
    ap.add_argument("--quick", action="store_true", help="time the loop on a subset")
    args = ap.parse_args()
    n = args.n
    pts = _grid(n)
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"grid {n} x {n} = {n * n} points")

    t0 = time.perf_counter()
    wmap = workspace_map(resolution=n)
    cold = time.perf_counter() - t0
    # warm calls interleaved with the numpy closed-form baseline, best of 15 each, so
    # that the load of a shared machine falls on both alike; CPU time of this process
    # (time.process_time) beside the wall time, as other processes' load inflates the
    # latter by 1.5-4x on a busy 2-core machine
    warm, closed, inners, cpu_map, cpu_closed = [], [], [], [], []
    closed_vals = None
    for _ in range(15):
        c0, t0 = time.process_time(), time.perf_counter()
        wmap = workspace_map(resolution=n)
        warm.append(time.perf_counter() - t0)
        cpu_map.append(time.process_time() - c0)
        inners.append(wmap.compute_time)
        del wmap  # as the baseline's result: no more memory held than one map
        c0 = time.process_time()
        vals, t = numpy_closed_form(n)
        cpu_closed.append(time.process_time() - c0)
        closed.append(t)
        closed_vals = vals if closed_vals is None else closed_vals
        del vals
    wmap = workspace_map(resolution=n)
    best = min(warm)
    t_closed = min(closed)
    inner = min(inners)
    print(f"workspace_map   cold {cold:7.3f} s (derivation, Function build, evaluation)")
    print(
        f"workspace_map   warm {best:7.3f} s best of 15 (IK + measures {inner:.3f} s; "
        f"the rest is the singular loci and bookkeeping)"
    )
    print(
        f"  target < 1 s: {'met' if best < 1.0 else 'MISSED'} "
        f"({int(wmap.reachable.sum())} reachable points)"
    )

    if args.quick:
        sub = pts[:: max(1, len(pts) // 20000)]
        _, t_sub = numpy_loop(sub)
        t_loop = t_sub * len(pts) / len(sub)
        loop_vals = None
        print(f"numpy loop      {t_loop:7.3f} s (timed on {len(sub)} points, scaled)")
    else:
        loop_vals, t_loop = numpy_loop(pts)
        print(f"numpy loop      {t_loop:7.3f} s")
    batch_vals, t_batch = numpy_batched(pts)
    print(f"numpy batched   {t_batch:7.3f} s (SVD of stacked J, inv of stacked M)")
    print(f"numpy closed    {t_closed:7.3f} s best of 15 (the same closed forms, vectorised)")
    t_fmap = min(function_map(pts) for _ in range(3))
    print(
        f"Function.map    {t_fmap:7.3f} s best of 3 (measures only: the evaluation used "
        f"before issue 13, map built per call, numpy <-> DM)"
    )
    ratio = best / t_closed
    ratio_cpu = min(cpu_map) / min(cpu_closed)
    print(
        f"ratio workspace_map warm / numpy closed form: {ratio:7.2f} x wall, "
        f"{ratio_cpu:.2f} x CPU ({min(cpu_map) * 1e3:.1f} / {min(cpu_closed) * 1e3:.1f} ms "
        f"CPU, best of 15) (target <= 1.5: wall {'met' if ratio <= 1.5 else 'MISSED'}, "
        f"CPU {'met' if ratio_cpu <= 1.5 else 'MISSED'})"
    )
    print(f"ratio numpy loop / workspace_map warm:    {t_loop / best:7.1f} x")
    print(f"ratio numpy batched / workspace_map warm: {t_batch / best:7.2f} x")

    names = ("yoshikawa", "invcondition", "minsingular", "dynamic")
    ours = np.column_stack([wmap.values[k].ravel() for k in names])
    every = np.column_stack([wmap.values[k].ravel() for k in OUTPUTS])
    same_mask = np.array_equal(np.isnan(closed_vals), np.isnan(every))
    ok = ~np.isnan(every[:, 0])
    diff = np.max(np.abs(closed_vals[ok] - every[ok]) / np.max(np.abs(every[ok]), axis=0), axis=0)
    print(
        f"agreement with numpy closed form: same mask {same_mask}; max |diff| / max per "
        "output " + ", ".join(f"{k} {r:.1e}" for k, r in zip(OUTPUTS, diff, strict=True))
    )
    for label, ref in (("loop", loop_vals), ("batched", batch_vals)):
        if ref is None:
            continue
        same_mask = np.array_equal(np.isnan(ref[:, 0]), np.isnan(ours[:, 0]))
        ok = ~np.isnan(ours[:, 0])
        rel = np.max(np.abs(ref[ok] - ours[ok]) / np.max(np.abs(ours[ok]), axis=0), axis=0)
        print(
            f"agreement with numpy {label}: same mask {same_mask}; max |diff| / max per measure "
            + ", ".join(f"{k} {r:.1e}" for k, r in zip(names, rel, strict=True))
        )


if __name__ == "__main__":
    main()
