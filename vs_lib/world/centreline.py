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

The checks that refuse a track whose pipe folds or overlaps itself are in
:mod:`vs_lib.world.track_checks`.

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


def readonly(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` as an array of ``dtype`` (the arrays of :class:`SampledAxis` and of a pipeline)."""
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
    z_cap_list : list of float (K,)
        Bound on the axis height near each sample, m: no point of the axis
        within :data:`SAMPLE_REACH` samples of sample ``k`` (the answers of
        :func:`closest_from_sample` from ``k``) is higher than ``z_cap_list[k]``
        (:func:`height_caps`).
    g_max : float
        Largest ``|g|`` of the gradient's knots (dimensionless): ``|g(s)| <= g_max`` everywhere.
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
    z_cap_list: list
    g_max: float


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
    psi_s, psi_v = readonly(joints), readonly(psi_knots)
    g_s_arr, g_v_arr = readonly(np.array(g_s)), readonly(np.array(g_v))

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
        s=readonly(s), points=readonly(points), tangents=readonly(tangents),
        psi_s=psi_s, psi_v=psi_v, g_s=g_s_arr, g_v=g_v_arr,
        xy=readonly(xy), n2=readonly(np.einsum("ij,ij->i", points, points)),
        n2xy=readonly(np.einsum("ij,ij->i", xy, xy)),
        point_list=points.tolist(), tangent_list=tangents.tolist(),
        psi_s_list=joints.tolist(), psi_v_list=psi_knots.tolist(),
        g_s_list=[float(v) for v in g_s], g_v_list=[float(v) for v in g_v],
        z_cap_list=height_caps(points[:, 2], float(s[1] - s[0])).tolist(), g_max=float(np.max(np.abs(g_v))))


def height_caps(z: np.ndarray, h: float) -> np.ndarray:
    """Bound on the axis height near each sample: the highest sample within ``SAMPLE_REACH + 2`` plus ``h``, m.

    :func:`point1` at an arc length within :data:`SAMPLE_REACH` samples of
    sample ``k`` interpolates between two samples within ``SAMPLE_REACH + 1``
    of it (one more for rounding in the sample index); the cubic Hermite
    curve between samples ``a`` and ``b`` with unit tangents rises at most
    ``(8/27) h`` above ``max(z_a, z_b)`` (its tangent weights
    ``(u^3 - 2u^2 + u) h`` and ``(u^3 - u^2) h`` are at most ``4 h / 27``
    in size), and ``h`` covers it with room for rounding.

    Parameters
    ----------
    z : ndarray (K,)
        Heights of the samples, m.
    h : float
        Sample spacing, m.

    Returns
    -------
    ndarray (K,)
        The bounds, m.
    """
    cap = np.array(z, dtype=float)
    for off in range(1, SAMPLE_REACH + 3):
        cap[:-off] = np.maximum(cap[:-off], z[off:])
        cap[off:] = np.maximum(cap[off:], z[:-off])
    return cap + h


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
#: Collision reasons of :func:`collision` (and :meth:`vs_lib.world.pipeline.Pipeline.collision`).
BELOW_PIPE_TOP = "below pipe top"
BELOW_GROUND = "below ground"

#: Newton steps of :func:`refine`: at most 3, the last one below 1e-6 m (what is left is ~kappa step^2), none
#: where ``d/ds ((p(s) - q) . t(s)) = 1 - d kappa`` is below 0.1 (near a centre of curvature), within 2 samples.
NEWTON_STEPS, NEWTON_TOLERANCE, NEWTON_MIN_SLOPE, NEWTON_REACH = 3, 1e-6, 0.1, 2
#: Samples between the closest sample ``k`` and the answer of :func:`closest_from_sample`, at most: the chords
#: meeting at ``k`` reach one sample either way, :func:`refine` :data:`NEWTON_REACH` more.
SAMPLE_REACH = 1 + NEWTON_REACH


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


def closest_sample(axis: SampledAxis, p: np.ndarray, dims: int, s_hint, half_window: float) -> int:
    """Index of the sample of the centreline closest to ``p`` (in 3D or in the ground plane).

    One matrix-vector product (``|P_k - q|^2 = |P_k|^2 - 2 P_k . q + |q|^2``)
    over the samples within ``half_window`` of ``s_hint``, or over all of them
    (without a hint, or when the closest one is on the window's edge); the
    first step of :func:`closest`.

    Parameters
    ----------
    axis : SampledAxis
    p : ndarray (2,) or (3,)
        The point, m in W (its first ``dims`` components are used).
    dims : int
        3 (closest in 3D) or 2 (closest in the ground plane).
    s_hint : float or None
        Arc length near the answer, m; None: search all samples.
    half_window : float
        Half-width of the searched window around ``s_hint``, m (> 0).

    Returns
    -------
    int
        The sample's index ``k``, ``0 <= k < K``.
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
        return closest_sample(axis, p, dims, None, half_window)     # minimum on the window's edge: search all
    return lo + j


def closest(axis: SampledAxis, p: np.ndarray, dims: int, s_hint, half_window: float):
    """Closest point of the centreline (in 3D or in the ground plane) to ``p``.

    The closest sample is found with one matrix-vector product
    (:func:`closest_sample`), then the two chords that meet there are
    projected on (plain floats, in 2D with a zero ``z``), and Newton steps on
    the smooth centreline finish the job (:func:`refine`); :func:`closest_from_sample`
    does the last two steps.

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
    return closest_from_sample(axis, p, dims, closest_sample(axis, p, dims, s_hint, half_window))


def closest_from_sample(axis: SampledAxis, p: np.ndarray, dims: int, k: int):
    """:func:`closest` from the closest sample ``k`` (:func:`closest_sample`): the chords, then :func:`refine`.

    The answer lies within :data:`SAMPLE_REACH` samples of ``k``: ``|s - k h| <= SAMPLE_REACH h``.

    Parameters
    ----------
    axis : SampledAxis
    p : ndarray (2,) or (3,)
        The point, m in W (its first ``dims`` components are used).
    dims : int
        3 or 2, as in :func:`closest`.
    k : int
        Index of the closest sample.

    Returns
    -------
    s, beyond : float
        As :func:`closest`.
    """
    K, h = axis.n_samples, axis.spacing
    ql = p[:dims].tolist()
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


def collision(axis: SampledAxis, p: np.ndarray, radius: float, clearance: float, s_hint,
              half_window: float) -> str | None:
    """The test of :meth:`vs_lib.world.pipeline.Pipeline.collision`: None, :data:`BELOW_PIPE_TOP` or :data:`BELOW_GROUND`.

    ``s`` is the horizontally closest point (:func:`closest_sample`, then :func:`closest_from_sample`)
    unless ``p`` is above the highest that the inflated pipe's top can be near the closest sample (the
    height bound :attr:`SampledAxis.z_cap_list` plus ``R / cos`` of the steepest slope), where
    neither test can hold.

    Parameters
    ----------
    axis : SampledAxis
    p : ndarray (3,)
        The point, m in W.
    radius : float
        Pipe radius ``D/2``, m.
    clearance : float
        Margin, m (>= 0), added to the radius and to the ground.
    s_hint : float or None
        Arc length near the point, m, as in :func:`closest`.
    half_window : float
        Half-width of the searched window, m, as in :func:`closest`.

    Returns
    -------
    str or None
        None when ``p`` is clear of both.
    """
    k = closest_sample(axis, p, 2, s_hint, half_window)
    x, y, z = p.tolist()
    R = radius + clearance
    if z > axis.z_cap_list[k] + R / math.sqrt(1.0 - axis.g_max * axis.g_max):
        return None
    s, beyond = closest_from_sample(axis, p, 2, k)
    axis_point = point1(axis, s)
    if beyond == 0.0:
        lateral = math.hypot(x - axis_point[0], y - axis_point[1])
        if lateral < R:
            g = gradient1(axis, s)
            if z < axis_point[2] + math.sqrt(R * R - lateral * lateral) / math.sqrt(1.0 - g * g):
                return BELOW_PIPE_TOP
    return BELOW_GROUND if z < axis_point[2] - radius + clearance else None
