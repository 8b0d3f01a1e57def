"""The checks of a pipe's track: no bend tighter than the pipe's radius, no plan-view overlap with itself.

:func:`check_track` refuses a track whose pipe folds in a bend (radius of
curvature below ``D/2``, :func:`bend_radii`) or comes back within ``D`` of
itself in plan view (:func:`plan_points`, :func:`plan_overlap`). It runs on
the :class:`~vs_lib.world.centreline.SampledAxis` of a
:class:`~vs_lib.world.pipeline.Pipeline` when the pipeline is built.

Conventions: world frame W with z up; arc length ``s`` in m; headings in rad
from +x_W, counter-clockwise seen from above.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib.world.centreline import SampledAxis, hermite_points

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
