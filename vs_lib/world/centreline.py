"""The numerics of a pipe's centreline: profiles, exact integration, Hermite sampling, nearest points.

:class:`vs_lib.world.pipeline.Pipeline` describes the geometry (see its
module docstring) and calls the functions here:

* :func:`sample_axis` builds the :class:`SampledAxis`: the heading ``psi(s)``
  (piecewise linear through the joints) and the gradient ``g(s) = sin(slope)``
  (piecewise constant with linear ramps of ``slope_blend`` m at the joints),
  the axis ``p(s) = p(0) + int_0^s t`` integrated exactly (5-point
  Gauss-Legendre between all break points of ``psi`` and ``g``, where the
  tangent ``t(s) = (c cos psi, c sin psi, g)``, ``c = sqrt(1 - g^2)``, is
  analytic), sampled uniformly in ``s``.
* :func:`hermite_points` and :func:`point1` interpolate between the samples
  with cubic Hermite polynomials through the sampled points and exact tangents.
* :func:`closest` finds the closest point of the axis to a point, in 3D or in
  the ground plane: the closest sample, the two chords that meet there, and
  Newton steps on the smooth centreline (:func:`refine`).
* :func:`check_track` refuses a track whose pipe folds in a bend (radius of
  curvature below ``D/2``, :func:`bend_radii`) or comes back within ``D`` of
  itself in plan view (:func:`plan_points`, :func:`plan_overlap`).

The functions whose names end in ``1`` take one arc length as a Python float
and compute in pure Python: the simulator queries single points at the physics
rate, where NumPy's per-call overhead would dominate.

Conventions: world frame W with z up; arc length ``s`` in m; headings in rad
from +x_W, counter-clockwise seen from above.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np

#: Nodes and weights of the 5-point Gauss-Legendre rule on [-1, 1].
GL_NODES, GL_WEIGHTS = np.polynomial.legendre.leggauss(5)


def _readonly(a, dtype=float) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


def interp1(x: float, xs: list, vs: list) -> float:
    """``np.interp`` for one float on knot lists (held constant outside, right-continuous at repeats)."""
    i = bisect.bisect_right(xs, x) - 1
    if i < 0:
        return vs[0]
    if i >= len(xs) - 1:
        return vs[-1]
    x0, x1 = xs[i], xs[i + 1]
    return vs[i] + (vs[i + 1] - vs[i]) * (x - x0) / (x1 - x0)


def interp1_rate(x: float, xs: list, vs: list):
    """Value and slope of the piecewise-linear interpolant at ``x`` (slope 0 outside the knots)."""
    i = bisect.bisect_right(xs, x) - 1
    if i < 0:
        return vs[0], 0.0
    if i >= len(xs) - 1:
        return vs[-1], 0.0
    x0, x1 = xs[i], xs[i + 1]
    rate = (vs[i + 1] - vs[i]) / (x1 - x0)
    return vs[i] + rate * (x - x0), rate


@dataclasses.dataclass(frozen=True, eq=False)
class SampledAxis:
    """A centreline's profiles and samples, as arrays (read-only) and as Python lists.

    Attributes
    ----------
    length : float
        Total arc length, m.
    spacing : float
        Sample spacing ``h``, m (uniform).
    n_samples : int
        Number of samples ``K`` (>= 2).
    s : ndarray (K,)
        Arc length of the samples, m, from 0 to ``length``.
    points : ndarray (K, 3)
        Axis points at ``s``, m in W.
    tangents : ndarray (K, 3)
        Unit tangents at ``s`` (dimensionless).
    psi_s, psi_v : ndarray (n_segments + 1,)
        Knots of the heading: arc length of the joints, m, and the heading
        there, rad (linear in between).
    g_s, g_v : ndarray (G,)
        Knots of the gradient ``g = sin(slope)``: arc length, m, and ``g``,
        dimensionless (linear in between).
    xy : ndarray (K, 2)
        Ground projections of ``points``, m.
    n2, n2xy : ndarray (K,)
        Squared norms of ``points`` and of ``xy``, m^2 (for the closest-sample search).
    point_list, tangent_list : list of list of float
        ``points`` and ``tangents`` as Python floats (K x 3), m and dimensionless.
    psi_s_list, psi_v_list, g_s_list, g_v_list : list of float
        The knots as Python floats (m, rad, m, dimensionless).
    """

    length: float
    spacing: float
    n_samples: int
    s: np.ndarray
    points: np.ndarray
    tangents: np.ndarray
    psi_s: np.ndarray
    psi_v: np.ndarray
    g_s: np.ndarray
    g_v: np.ndarray
    xy: np.ndarray
    n2: np.ndarray
    n2xy: np.ndarray
    point_list: list
    tangent_list: list
    psi_s_list: list
    psi_v_list: list
    g_s_list: list
    g_v_list: list


def profile_tangents(s, psi_s, psi_v, g_s, g_v) -> np.ndarray:
    """Unit tangents ``(c cos psi, c sin psi, g)`` (..., 3) at arc length(s) ``s`` (m) of the knot profiles."""
    s = np.asarray(s, dtype=float)
    psi = np.interp(s, psi_s, psi_v)
    g = np.interp(s, g_s, g_v)
    c = np.sqrt(1.0 - g * g)
    return np.stack([c * np.cos(psi), c * np.sin(psi), g], axis=-1)


def sample_axis(lengths: np.ndarray, joints: np.ndarray, turns_deg: list, slopes_deg: list, heading_deg: float,
                slope_blend: float, origin: np.ndarray, ds: float) -> SampledAxis:
    """Integrate and sample the centreline of a chain of segments.

    Parameters
    ----------
    lengths : ndarray (n,)
        Segment lengths, m (> 0).
    joints : ndarray (n + 1,)
        Arc length of the segment boundaries, m: ``[0, cumsum(lengths)]``.
    turns_deg, slopes_deg : list of n float
        Heading change over each segment and its slope, deg.
    heading_deg : float
        Heading at ``s = 0``, deg from +x_W, CCW seen from above.
    slope_blend : float
        Length of the ramp of ``g`` centred on each joint, m (>= 0); each half
        is capped at half the adjacent segments' lengths.
    origin : ndarray (3,)
        Axis point at ``s = 0``, m in W.
    ds : float
        Largest sample spacing, m (> 0); the spacing used is
        ``length / ceil(length / ds)``.

    Returns
    -------
    SampledAxis
    """
    length = float(joints[-1])
    # Heading psi(s): piecewise linear through the joints (rad).
    turns = np.radians(turns_deg)
    psi_knots = math.radians(heading_deg) + np.concatenate([[0.0], np.cumsum(turns)])
    # Gradient g(s) = sin(slope): constant per segment, linear ramps at the joints.
    g = np.sin(np.radians(slopes_deg))
    g_s, g_v = [0.0], [g[0]]
    for j in range(1, len(slopes_deg)):
        half = min(0.5 * slope_blend, 0.5 * lengths[j - 1], 0.5 * lengths[j])
        g_s += [joints[j] - half, joints[j] + half]
        g_v += [g[j - 1], g[j]]
    g_s.append(length)
    g_v.append(g[-1])
    psi_s, psi_v = _readonly(joints), _readonly(psi_knots)
    g_s_arr, g_v_arr = _readonly(np.array(g_s)), _readonly(np.array(g_v))

    # Samples: uniform in s; positions integrated exactly between all break points.
    n = max(1, math.ceil(length / ds - 1e-9))
    s = np.linspace(0.0, length, n + 1)
    fine = np.unique(np.concatenate([s, joints, g_s_arr]))
    fine = fine[(fine >= 0.0) & (fine <= length)]
    a, b = fine[:-1], fine[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    nodes = mid[:, None] + half[:, None] * GL_NODES[None, :]            # (M, 5)
    t_nodes = profile_tangents(nodes.ravel(), psi_s, psi_v, g_s_arr, g_v_arr).reshape(nodes.shape + (3,))
    steps = np.einsum("m,mkj,k->mj", half, t_nodes, GL_WEIGHTS)        # (M, 3)
    cum = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])           # at fine nodes
    idx = np.searchsorted(fine, s)
    points = origin + cum[idx]
    tangents = profile_tangents(s, psi_s, psi_v, g_s_arr, g_v_arr)

    xy = np.ascontiguousarray(points[:, :2])
    return SampledAxis(
        length=length, spacing=float(s[1] - s[0]), n_samples=len(s),
        s=_readonly(s), points=_readonly(points), tangents=_readonly(tangents),
        psi_s=psi_s, psi_v=psi_v, g_s=g_s_arr, g_v=g_v_arr,
        xy=_readonly(xy), n2=_readonly(np.einsum("ij,ij->i", points, points)),
        n2xy=_readonly(np.einsum("ij,ij->i", xy, xy)),
        point_list=points.tolist(), tangent_list=tangents.tolist(),
        psi_s_list=joints.tolist(), psi_v_list=psi_knots.tolist(),
        g_s_list=[float(v) for v in g_s], g_v_list=[float(v) for v in g_v])


# ------------------------------------------------------------------ vectorised queries
def gradient(axis: SampledAxis, s) -> np.ndarray:
    """Gradient ``g = sin(slope)`` at arc length(s) ``s`` (m), dimensionless."""
    return np.interp(s, axis.g_s, axis.g_v)


def heading(axis: SampledAxis, s) -> np.ndarray:
    """Heading ``psi`` at arc length(s) ``s`` (m), rad (continuous, not wrapped)."""
    return np.interp(s, axis.psi_s, axis.psi_v)


def tangents(axis: SampledAxis, s) -> np.ndarray:
    """Unit tangent(s) (..., 3) at arc length(s) ``s`` (m)."""
    return profile_tangents(s, axis.psi_s, axis.psi_v, axis.g_s, axis.g_v)


def hermite_points(axis: SampledAxis, s: np.ndarray) -> np.ndarray:
    """Axis point(s) (..., 3), m in W, at arc length(s) ``s`` in ``[0, length]`` m: cubic Hermite between samples."""
    h = axis.spacing
    k = np.minimum((s / h).astype(int), axis.n_samples - 2)
    u = ((s - axis.s[k]) / h)[..., None]
    u2, u3 = u * u, u * u * u
    P, T = axis.points, axis.tangents
    return ((2 * u3 - 3 * u2 + 1) * P[k] + (u3 - 2 * u2 + u) * h * T[k]
            + (-2 * u3 + 3 * u2) * P[k + 1] + (u3 - u2) * h * T[k + 1])


# ------------------------------------------------------------------ scalar fast paths
def point1(axis: SampledAxis, s: float) -> list:
    """Axis point ``[x, y, z]`` (m in W) at one arc length ``s`` in ``[0, length]`` m (cubic Hermite)."""
    h, K = axis.spacing, axis.n_samples
    k = min(int(s / h), K - 2)
    u = (s - k * h) / h
    u2 = u * u
    u3 = u2 * u
    c0, c1, c2, c3 = 2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h, -2 * u3 + 3 * u2, (u3 - u2) * h
    pl, tl = axis.point_list, axis.tangent_list
    a, ta, b, tb = pl[k], tl[k], pl[k + 1], tl[k + 1]
    return [c0 * a[0] + c1 * ta[0] + c2 * b[0] + c3 * tb[0], c0 * a[1] + c1 * ta[1] + c2 * b[1] + c3 * tb[1],
            c0 * a[2] + c1 * ta[2] + c2 * b[2] + c3 * tb[2]]                  # written out: no comprehension


def gradient1(axis: SampledAxis, s: float) -> float:
    """Gradient ``g = sin(slope)`` at one arc length ``s`` (m), dimensionless."""
    return interp1(s, axis.g_s_list, axis.g_v_list)


def tangent1(axis: SampledAxis, s: float) -> list:
    """Unit tangent ``[tx, ty, tz]`` at one arc length ``s`` (m)."""
    psi = interp1(s, axis.psi_s_list, axis.psi_v_list)
    g = gradient1(axis, s)
    c = math.sqrt(1.0 - g * g)
    return [c * math.cos(psi), c * math.sin(psi), g]


def tangent_rate1(axis: SampledAxis, s: float):
    """Unit tangent ``t`` and its derivative ``dt/ds`` (curvature vector, 1/m) at one arc length ``s`` (m)."""
    psi, dpsi = interp1_rate(s, axis.psi_s_list, axis.psi_v_list)
    g, dg = interp1_rate(s, axis.g_s_list, axis.g_v_list)
    c = math.sqrt(1.0 - g * g)
    dc = -g * dg / c
    cp, sp = math.cos(psi), math.sin(psi)
    return [c * cp, c * sp, g], [dc * cp - c * sp * dpsi, dc * sp + c * cp * dpsi, dg]


# ------------------------------------------------------------------ nearest point
#: Newton steps of :func:`refine`: at most 3, the last one below 1e-6 m (what is left is ~kappa step^2), none
#: where ``d/ds ((p(s) - q) . t(s)) = 1 - d kappa`` is below 0.1 (near a centre of curvature), within 2 samples.
NEWTON_STEPS, NEWTON_TOLERANCE, NEWTON_MIN_SLOPE, NEWTON_REACH = 3, 1e-6, 0.1, 2


def refine(axis: SampledAxis, q: list, dims: int, s: float) -> float:
    """Newton steps on ``(p(s) - q) . t(s) = 0`` (in 3D or the ground plane) from the polyline's ``s``.

    The polyline's answer is off by up to ``d h kappa / 2`` for a point at
    distance ``d`` (its kinks); two or three steps make it exact. The
    steps stay within two samples of the start, and are skipped near a
    centre of curvature (``d kappa`` near 1), where the answer is not unique.
    Sums written out over the components (2D: a zero ``z`` term), in a loop's order.

    Parameters
    ----------
    axis : SampledAxis
    q : list of float
        The point, m in W (its first ``dims`` components are used).
    dims : int
        3 (closest in 3D) or 2 (closest in the ground plane).
    s : float
        Starting arc length, m.

    Returns
    -------
    float
        Arc length, m, in ``[0, length]``.
    """
    h, L = axis.spacing, axis.length
    s_low, s_high = s - NEWTON_REACH * h, s + NEWTON_REACH * h
    for _ in range(NEWTON_STEPS):
        c = point1(axis, s)
        t, dt = tangent_rate1(axis, s)
        rx, ry, rz = c[0] - q[0], c[1] - q[1], (c[2] - q[2] if dims == 3 else 0.0)
        f = rx * t[0] + ry * t[1] + rz * t[2]
        fp = (t[0] * t[0] + rx * dt[0]) + (t[1] * t[1] + ry * dt[1])
        if dims == 3:
            fp += t[2] * t[2] + rz * dt[2]
        if fp < NEWTON_MIN_SLOPE:
            break
        step = -f / fp
        s = min(max(s + step, s_low, 0.0), s_high, L)
        if abs(step) < NEWTON_TOLERANCE:          # quadratic convergence
            break
    return s


def closest(axis: SampledAxis, p: np.ndarray, dims: int, s_hint, half_window: float):
    """Closest point of the centreline (in 3D or in the ground plane) to ``p``.

    The closest sample is found with one matrix-vector product
    (``|P_k - q|^2 = |P_k|^2 - 2 P_k . q + |q|^2``), then the two chords
    that meet there are projected on (plain floats, in 2D with a zero ``z``),
    and Newton steps on the smooth centreline finish the job (:func:`refine`).

    Parameters
    ----------
    axis : SampledAxis
    p : ndarray (2,) or (3,)
        The point, m in W (its first ``dims`` components are used).
    dims : int
        3 (closest in 3D) or 2 (closest in the ground plane).
    s_hint : float or None
        Arc length near the answer, m: only the samples within
        ``half_window`` of it are searched, and all of them when the closest
        one is on the window's edge. None: search all samples.
    half_window : float
        Half-width of the searched window around ``s_hint``, m (> 0).

    Returns
    -------
    s : float
        Arc length of the closest point, m, in ``[0, length]``.
    beyond : float
        How far (m) the projection of ``p`` falls before the start (< 0) or
        after the end (> 0) of the axis, 0 in between.
    """
    P, n2 = (axis.points, axis.n2) if dims == 3 else (axis.xy, axis.n2xy)
    q = p[:dims]
    K, h = axis.n_samples, axis.spacing
    lo, hi = 0, K
    if s_hint is not None:
        w = int(half_window / h) + 2
        k0 = int(min(max(float(s_hint), 0.0), axis.length) / h)
        lo, hi = max(0, k0 - w), min(K, k0 + w + 1)
    # |P_k - q|^2 - |q|^2, m^2 (ndarray.dot and .argmin: the BLAS product of @ and np.argmin, less overhead)
    j = int((n2[lo:hi] - 2.0 * P[lo:hi].dot(q)).argmin())
    if s_hint is not None and ((j == 0 and lo > 0) or (j == hi - lo - 1 and hi < K)):
        return closest(axis, p, dims, None, half_window)     # minimum on the window's edge: search all
    k = lo + j
    ql = q.tolist()
    pl = axis.point_list
    best_d2, best_s, best_beyond = math.inf, 0.0, 0.0
    for c in (k - 1, k):                          # the two chords that meet at sample k
        if c < 0 or c > K - 2:
            continue
        a, b = pl[c], pl[c + 1]
        ex, ey, ez = b[0] - a[0], b[1] - a[1], (b[2] - a[2] if dims == 3 else 0.0)     # chord, m
        rx, ry, rz = ql[0] - a[0], ql[1] - a[1], (ql[2] - a[2] if dims == 3 else 0.0)  # start to point, m
        ee = ex * ex + ey * ey + ez * ez
        u_raw = (rx * ex + ry * ey + rz * ez) / ee
        u = min(max(u_raw, 0.0), 1.0)
        d2 = (rx - u * ex) ** 2 + (ry - u * ey) ** 2 + (rz - u * ez) ** 2
        if d2 < best_d2:
            beyond = 0.0
            if c == 0 and u_raw < 0:
                beyond = u_raw * math.sqrt(ee)
            elif c == K - 2 and u_raw > 1:
                beyond = (u_raw - 1.0) * math.sqrt(ee)
            best_d2, best_s, best_beyond = d2, (c + u) * h, beyond
    s = min(best_s, axis.length)
    if best_beyond == 0.0:
        s = refine(axis, ql, dims, s)
    return s, best_beyond


# ------------------------------------------------------------------ geometry checks
#: Plan-view points per pipe diameter used by :func:`plan_overlap` (spacing ``D / 8``).
OVERLAP_POINTS_PER_D = 8
#: Points per block of the block-pair pruning in :func:`plan_overlap`.
_BLOCK = 16


def bend_radii(axis: SampledAxis):
    """Smallest radius of curvature of the axis on each piece between the break points of its profiles.

    On a piece ``[a, b]`` between consecutive knots of the heading and of the
    gradient, ``psi' = p`` and ``g' = q`` are constant (1/m) and ``g`` is linear.
    The curvature of the axis in 3D is
    ``kappa^2 = (1 - g^2) p^2 + q^2 / (1 - g^2)`` and that of its ground
    projection (per metre of horizontal arc) ``kappa_h = |p| / sqrt(1 - g^2)``;
    the radius returned is ``1 / max(kappa, kappa_h)`` at the worst point of
    the piece. Both are largest where ``1 - g^2`` is smallest or largest
    (``kappa^2`` is convex in ``1 - g^2``), so evaluating ``g`` at the two ends
    and at 0 (if the piece crosses 0) is exact. A step of slope with no ramp
    (``slope_blend = 0``) is a corner, not a bend, and has no piece of its own
    (nor has a piece shorter than 1 nm).

    Parameters
    ----------
    axis : SampledAxis

    Returns
    -------
    a, b : ndarray (M,)
        Arc length of the ends of the pieces, m.
    radius : ndarray (M,)
        Smallest radius of curvature on each piece, m (``inf`` on a straight).
    ramp : ndarray (M,) of bool
        Whether the piece lies in a ramp of the gradient (a rounded change of slope).
    """
    knots = np.unique(np.concatenate([axis.psi_s, axis.g_s]))
    keep = np.diff(knots) > 1e-9                               # drop rounding slivers (a ramp end on a joint)
    a, b = knots[:-1][keep], knots[1:][keep]
    w = b - a
    x = np.concatenate([a + 0.25 * w, a + 0.75 * w])           # inside each piece: no doubled knot
    psi, g = np.interp(x, axis.psi_s, axis.psi_v), np.interp(x, axis.g_s, axis.g_v)
    M = len(a)
    p = (psi[M:] - psi[:M]) / (0.5 * w)
    q = (g[M:] - g[:M]) / (0.5 * w)
    g0, g1 = g[:M] - 0.25 * q * w, g[M:] + 0.25 * q * w
    u = 1.0 - np.stack([g0, g1, np.where(g0 * g1 < 0, 0.0, g0)]) ** 2   # (3, M): 1 - g^2 at the extremes
    p2 = p * p
    k2 = np.maximum(u * p2 + q * q / u, p2 / u).max(axis=0)           # max(kappa, kappa_h)^2
    with np.errstate(divide="ignore"):
        radius = 1.0 / np.sqrt(k2)
    return a, b, radius, np.abs(q) > 1e-12


def plan_points(axis: SampledAxis, spacing: float):
    """Ground projections of the axis at most ``spacing`` m of arc apart, and their arc lengths.

    Every ``m``-th sample (and the last one) when the samples are close enough
    (``m`` the largest stride with ``m h <= spacing``); otherwise points
    interpolated every ``length / ceil(length / spacing)`` m (cubic Hermite).

    Parameters
    ----------
    axis : SampledAxis
    spacing : float
        Largest spacing in arc length, m (> 0).

    Returns
    -------
    s : ndarray (n,)
        Arc length of the points, m, from 0 to ``length``.
    x, y : ndarray (n,)
        Their ground coordinates, m in W.
    sigma : ndarray (n,)
        Horizontal arc length from the start, m (summed chords).
    """
    K, h = axis.n_samples, axis.spacing
    if h <= spacing * (1.0 + 1e-9):
        idx = np.arange(0, K, max(1, int(spacing / h + 1e-9)))
        if idx[-1] != K - 1:
            idx = np.append(idx, K - 1)
        s, x, y = axis.s[idx], axis.xy[idx, 0], axis.xy[idx, 1]
    else:
        s = np.linspace(0.0, axis.length, math.ceil(axis.length / spacing - 1e-9) + 1)
        x, y = hermite_points(axis, s)[:, :2].T
    sigma = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return s, x, y, sigma


def plan_overlap(x: np.ndarray, y: np.ndarray, sigma: np.ndarray, clearance: float, gap: float):
    """Closest pair of plan-view points that are far apart along the axis but closer than ``clearance``.

    A pair ``(i, j)`` counts when ``|sigma_j - sigma_i| > gap`` and its
    distance is below ``clearance``. The points are cut into blocks of 16
    consecutive ones; only pairs of blocks whose bounding boxes are closer than
    ``clearance`` and whose arc-length spans reach more than ``gap`` apart are
    compared point by point, so on a track that does not come back near
    itself the cost grows about linearly with the number of points.

    Parameters
    ----------
    x, y : ndarray (n,)
        Points along the axis, in order, m.
    sigma : ndarray (n,)
        Their arc length (non-decreasing), m.
    clearance : float
        Distance below which two points overlap, m (> 0).
    gap : float
        Arc-length separation up to which two points are neighbours, m (>= 0).

    Returns
    -------
    tuple (i, j, distance) or None
        Indices ``i < j`` of the closest overlapping pair and their distance
        (m), or None when there is none.
    """
    n, B = len(x), _BLOCK
    nb = -(-n // B)
    idx = np.minimum(np.arange(nb * B), n - 1).reshape(nb, B)         # the last block padded with the end
    X, Y, S = x[idx], y[idx], sigma[idx]                                # (nb, B)
    xlo, xhi, ylo, yhi = X.min(axis=1), X.max(axis=1), Y.min(axis=1), Y.max(axis=1)
    gx = np.maximum(0.0, np.maximum(xlo[None, :] - xhi[:, None], xlo[:, None] - xhi[None, :]))   # (nb, nb)
    gy = np.maximum(0.0, np.maximum(ylo[None, :] - yhi[:, None], ylo[:, None] - yhi[None, :]))
    # Block pairs (I, J) close in plan and reaching more than gap apart along the axis (so J >= I).
    I, J = np.nonzero((gx * gx + gy * gy < clearance * clearance) & (S[None, :, -1] - S[:, None, 0] > gap))
    if len(I) == 0:
        return None
    dx = X[I][:, :, None] - X[J][:, None, :]                            # (c, B, B)
    dy = Y[I][:, :, None] - Y[J][:, None, :]
    d2 = dx * dx + dy * dy
    d2[(S[J][:, None, :] - S[I][:, :, None]) <= gap] = np.inf           # neighbours, or j before i
    k = int(np.argmin(d2))
    if not d2.flat[k] < clearance * clearance:
        return None
    c, bi, bj = np.unravel_index(k, d2.shape)
    return int(idx[I[c], bi]), int(idx[J[c], bj]), math.sqrt(float(d2.flat[k]))


def check_track(axis: SampledAxis, D: float, turns_deg, slopes_deg, slope_blend: float,
                owner: str = "Pipeline") -> None:
    """Refuse a track whose pipe (diameter ``D``, resting on the terrain) folds in a bend or overlaps itself.

    * Bends: the radius of curvature of the axis, in 3D and in plan view
      (:func:`bend_radii`), must be at least ``D/2`` everywhere, in the
      segments and in the ramps that round a change of slope; below it the
      inner side of the tube (or of its footprint) folds on itself. A sharp
      change of slope (``slope_blend = 0``) is a corner and is allowed.
    * Self-overlap: two points of the axis more than ``pi D / 2`` apart in
      horizontal arc length must be at least ``D`` apart in plan view
      (:func:`plan_overlap` on points every ``D / 8`` or less from
      :func:`plan_points`): otherwise the pipe's footprints overlap, i.e. the
      pipe runs into or over itself, which a pipe lying on a single-valued
      terrain cannot. With every radius ``>= D/2``, any two points ``pi D / 2``
      apart along the axis are at least ``D`` apart (Schur's comparison
      theorem; equality on a half circle of radius ``D/2``), so only a track
      that turns back towards itself is refused. At the pipe's two ends this
      treats the pipe as having rounded ends (a ball of diameter ``D``), up to
      ``D/2`` stricter than flat end caps. Points ``D / 8`` apart find the
      closest approach to within about ``D / 250``.

    Parameters
    ----------
    axis : SampledAxis
        The sampled centreline (:func:`sample_axis`).
    D : float
        Pipe diameter, m (> 0).
    turns_deg, slopes_deg : sequence of float (n_segments,)
        The segments' heading changes and slopes, deg (for the messages).
    slope_blend : float
        The ramp length of the slope changes, m (for the messages).
    owner : str
        Who refuses the track, for the messages.

    Raises
    ------
    ValueError
        Naming the segment(s), the bend radius or the distance found, and the minimum.
    """
    joints, r_min = axis.psi_s, 0.5 * D
    lengths = np.diff(joints)
    segment = lambda s: int(np.clip(np.searchsorted(joints, s, side="right") - 1, 0, len(lengths) - 1))
    a, b, radius, ramp = bend_radii(axis)
    bad = radius < r_min * (1.0 - 1e-9)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[np.argmin(radius[bad])])
        mid = 0.5 * (a[i] + b[i])
        k = segment(mid)
        turn, slope, length = float(turns_deg[k]), float(slopes_deg[k]), float(lengths[k])
        c = math.cos(math.radians(slope))
        fold = f"with a radius of {radius[i]:.3g} m, below the minimum D/2 = {r_min:g} m (the pipe's surface folds)"
        if ramp[i] and (turn == 0 or c * length / math.radians(abs(turn)) >= r_min):
            j = min(max(int(np.argmin(np.abs(joints - mid))), 1), len(lengths) - 1)
            half = min(0.5 * slope_blend, 0.5 * lengths[j - 1], 0.5 * lengths[j])
            raise ValueError(
                f"{owner}: the change of slope from segments[{j - 1}] (slope_deg={slopes_deg[j - 1]:g}) to "
                f"segments[{j}] (slope_deg={slopes_deg[j]:g}) bends {fold}; it is rounded over {2 * half:.3g} m "
                f"(slope_blend={slope_blend:g} m, each half at most half of the adjacent segments' lengths): "
                f"round it over a longer ramp, or set slope_blend=0 for a sharp corner")
        raise ValueError(
            f"{owner}.segments[{k}] (length={length:g} m, turn_deg={turn:g}, slope_deg={slope:g}) bends {fold}: "
            f"at this length and slope |turn_deg| must be in [0, {math.degrees(c * length / r_min):.4g}], or "
            f"for this turn length >= {r_min * math.radians(abs(turn)) / c:.4g} m")

    gap = 0.5 * math.pi * D
    s, x, y, sigma = plan_points(axis, D / OVERLAP_POINTS_PER_D)
    hit = plan_overlap(x, y, sigma, D * (1.0 - 1e-9), gap)
    if hit is not None:
        i, j, dist = hit
        raise ValueError(
            f"{owner}: the track comes back over itself: the axis at s = {s[i]:.3f} m (segments[{segment(s[i])}]) "
            f"and at s = {s[j]:.3f} m (segments[{segment(s[j])}]) are {dist:.3f} m apart in plan view, closer "
            f"than the pipe diameter D = {D:g} m; parts of the axis more than pi D / 2 = {gap:.3g} m apart in "
            f"horizontal arc length must stay >= D apart horizontally (the pipe rests on the terrain: its "
            f"footprints may not overlap)")
