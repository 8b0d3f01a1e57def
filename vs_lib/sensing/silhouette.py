"""What the onboard camera sees of a pipe: edges, midline, width and the feature chi.

This first piece is exact (no noise, no frame rate, one infinite straight
pipe). The pipe is a cylinder of diameter ``D`` m whose axis passes through
``p0`` along ``axis``; seen from the camera centre it is bounded by two
occluding contour generators (:func:`vs_lib.model.geometry.cylinder_contour_generators`),
each a straight 3D line that projects to a straight image line
(:meth:`vs_lib.model.camera.Camera.image_line`).

On the two feature rows of :class:`vs_lib.model.features.FeatureRows` (centre row
for ``eta1`` and ``rho``, front row for ``eta2`` and ``rho_f``) the module
reads the two edges, takes their mean as the midline point, their distance
as the apparent width, the depth from the width (Eq. 6) and the line feature
``chi = (theta, r)`` (Eq. 5) of the midline.

Pipes made of straight pieces (curves, slopes) are read the same way by
:func:`observe_pipeline`; :mod:`vs_lib.sensing.silhouette_batch` does it for
many poses at once (vectorised with NumPy; the simulator's per-tick ground truth).
:func:`silhouette_on_rows` is the readable reference of the silhouette;
:func:`observe_pipeline` reads it from its compiled twin
(:mod:`vs_lib.sensing.silhouette_compiled`, the same floats to the bit) where
a C compiler is available.

Conventions: world frame W with z up; ``R_WB = Rz(alpha) Ry(beta) Rx(phi)``;
camera frame C with OpenCV axes (x right, y down, z along the optical axis);
normalized image coordinates ``(x, y) = (X/Z, Y/Z)`` and pixels
``u = fu x + cu, v = fv y + cv`` (Eq. 4). An image line ``l`` (3,) is the set
``l . (x, y, 1) = 0`` in normalized coordinates.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib import validation as check
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, depth_from_width, line_feature
from vs_lib.model.geometry import cylinder_contour_generators, is_rotation
from vs_lib.sensing.silhouette_compiled import silhouette_on_rows_compiled

#: Smallest |l_x| / ||(l_x, l_y)|| of an edge line for which its crossing with an
#: image row is defined (an edge closer to horizontal than ~1e-9 rad has none).
MIN_EDGE_SLOPE = 1e-9


def _frozen(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` (the arrays of the frozen view classes)."""
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class PipeView:
    """The exact image of a straight pipe on the two feature rows.

    All image quantities are in normalized coordinates unless the unit says
    px. Row index 0 is the centre row (``eta1``, ``rho``), row index 1 the
    front row (``eta2``, ``rho_f``); side index 0 is the left edge (smaller
    ``x`` on the centre row), side index 1 the right edge. Arrays are
    read-only.

    Attributes
    ----------
    edges : ndarray (2, 3)
        Homogeneous image lines ``l`` of the left and right occluding contours,
        ``l . (x, y, 1) = 0`` (normalized), each scaled to ``||(l_x, l_y)|| = 1``.
    edge_x : ndarray (2, 2)
        ``edge_x[row, side]``: normalized ``x`` where each edge crosses each row.
    edge_depth : ndarray (2, 2)
        ``edge_depth[row, side]``: camera depth ``Z`` (m) of the 3D contour point
        seen at ``edge_x``; negative if that point is behind the camera.
    eta1, eta2 : ndarray (2,)
        Midline points ``(x, y)`` on the centre and front rows: the mean of the
        two edges on that row.
    rho, rho_f : float
        Apparent width on the centre and front rows, px:
        ``fu |x_right - x_left|``. It is measured along the row, so a pipe
        whose image is tilted (``theta != pi/2``) looks wider by about
        ``1 / sin(theta)`` than across its edges, and Eq. (6) gives a depth
        smaller by that factor.
    z : ndarray (2,)
        Depths of ``eta1`` and ``eta2`` from the width, ``fu D / rho`` and
        ``fu D / rho_f`` (Eq. 6), m.
    chi : ndarray (2,)
        Line feature ``(theta, r)`` of the midline through ``eta1``, ``eta2``
        (Eq. 5): ``theta`` in (0, pi) rad, ``r`` normalized;
        the line is ``x sin(theta) + y cos(theta) = r``.
    visible : bool
        True when all four edge points lie inside the image and in front of
        the camera (``edge_depth > 0``).
    """

    edges: np.ndarray
    edge_x: np.ndarray
    edge_depth: np.ndarray
    eta1: np.ndarray
    eta2: np.ndarray
    rho: float
    rho_f: float
    z: np.ndarray
    chi: np.ndarray
    visible: bool


def _row_crossing(l: np.ndarray, y: float) -> float:
    """``x`` where the image line ``l`` crosses the row ``y`` (normalized)."""
    return float(-(l[1] * y + l[2]) / l[0])


def _depth_on_row(Q: np.ndarray, Dir: np.ndarray, y: float) -> float:
    """Camera depth of the point of the 3D line ``Q + s Dir`` (camera frame) seen on row ``y``.

    The point satisfies ``P_y = y P_z``; solving for ``s`` gives the point, and
    its ``Z`` is the depth (negative behind the camera). When the row holds
    the line's vanishing point (``Dir_y = y Dir_z``) the point is at infinity.
    """
    den = Dir[1] - y * Dir[2]
    if den == 0.0:
        return math.inf
    s = -(Q[1] - y * Q[2]) / den
    return float(Q[2] + s * Dir[2])


def observe_cylinder(camera: Camera, p_WB, R_WB, p0, axis, D: float,
                     rows: FeatureRows | None = None) -> PipeView:
    """Exact view of an infinite straight pipe from the onboard camera.

    The camera centre ``p_WC = p_WB + R_WB t_BC`` is the viewpoint of the two
    occluding contours; their image lines come from
    :meth:`~vs_lib.model.camera.Camera.image_line` (pinhole, Eq. 4). Each line is cut
    with the centre and front rows; the midline points ``eta1``, ``eta2`` are
    the row means, the widths ``rho``, ``rho_f`` the row distances times
    ``fu``, the depths ``z`` follow from Eq. (6) and ``chi`` from Eq. (5).

    Parameters
    ----------
    camera : Camera
        Intrinsics and the body mounting ``R_BC``, ``t_BC``.
    p_WB : array_like (3,)
        Body origin in W, m.
    R_WB : array_like (3, 3)
        Body attitude (body-to-world rotation), e.g. ``geometry.rotation_wb(psi)``.
    p0 : array_like (3,)
        A point of the pipe axis in W, m.
    axis : array_like (3,)
        Direction of the pipe axis in W (any non-zero length; its sign does
        not matter).
    D : float
        Pipe diameter, m (> 0).
    rows : FeatureRows, optional
        Image rows (px) of ``eta1`` and ``eta2``; default
        ``FeatureRows.for_camera(camera)``.

    Returns
    -------
    PipeView

    Raises
    ------
    ValueError
        On a bad argument (``D`` not a finite number > 0 m, wrong shapes,
        ``R_WB`` not a rotation, zero ``axis``); if the camera centre is inside
        the pipe or on its surface; if an edge runs along the image rows (the
        pipe seen exactly across the image), where it crosses no row.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a vs_lib.model.camera.Camera, got {type(camera).__name__}")
    if not (isinstance(D, (int, float, np.integer, np.floating)) and not isinstance(D, bool)
            and math.isfinite(D) and D > 0):
        raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
    p_WB = check.finite_array("", "p_WB", p_WB, (3,), what="a body position in m")
    R_WB = check.finite_array("", "R_WB", R_WB, (3, 3), what="a rotation matrix")
    if not is_rotation(R_WB):
        raise ValueError("R_WB must be a proper rotation (R^T R = I, det R = +1) within 1e-9, "
                         f"got {R_WB.tolist()}")
    p0 = check.finite_array("", "p0", p0, (3,), what="a point of the pipe axis in m")
    axis = check.finite_array("", "axis", axis, (3,), what="a direction")
    if np.linalg.norm(axis) < 1e-12:
        raise ValueError(f"axis must be a non-zero direction (norm > 1e-12), got {axis.tolist()}")
    if rows is None:
        rows = FeatureRows.for_camera(camera)
    elif not isinstance(rows, FeatureRows):
        raise ValueError(f"rows must be a vs_lib.model.features.FeatureRows, got {type(rows).__name__}")

    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)
    try:
        q_a, q_b, a = cylinder_contour_generators(p0, axis, 0.5 * float(D), p_WC)
    except ValueError as exc:
        raise ValueError(f"camera centre {np.round(p_WC, 4).tolist()} m is inside the pipe of "
                         f"diameter D = {D} m: {exc}") from exc

    ys = rows.normalized(camera)  # (y_center, y_front), normalized
    D_C = a @ R_WC  # axis direction in C
    lines, xs, depths = [], [], []
    for q in (q_a, q_b):
        l = camera.image_line(q, a, p_WB, R_WB)
        n = float(np.hypot(l[0], l[1]))
        if n == 0.0 or abs(l[0]) < MIN_EDGE_SLOPE * n:
            raise ValueError("a pipe edge runs along the image rows (pipe seen across the image, "
                             "|yaw| near 90 deg): it crosses neither feature row, so eta1, eta2 and "
                             "chi are undefined")
        l = l / n
        Q_C = camera.world_to_camera(q, p_WB, R_WB)
        lines.append(l)
        xs.append([_row_crossing(l, y) for y in ys])
        depths.append([_depth_on_row(Q_C, D_C, y) for y in ys])

    # Order the sides by x on the centre row: index 0 = left, 1 = right.
    order = (0, 1) if xs[0][0] <= xs[1][0] else (1, 0)
    edges = np.array([lines[i] for i in order])
    edge_x = np.array([[xs[i][k] for i in order] for k in range(2)])        # [row, side]
    edge_depth = np.array([[depths[i][k] for i in order] for k in range(2)])

    eta1 = np.array([edge_x[0].mean(), ys[0]])
    eta2 = np.array([edge_x[1].mean(), ys[1]])
    rho = float(camera.fu * abs(edge_x[0, 1] - edge_x[0, 0]))
    rho_f = float(camera.fu * abs(edge_x[1, 1] - edge_x[1, 0]))
    z = np.array([depth_from_width(rho, float(D), camera.fu),
                  depth_from_width(rho_f, float(D), camera.fu)])
    chi = line_feature(eta1, eta2)

    u, v = camera.pixel_from_normalized(edge_x, np.array([[ys[0]] * 2, [ys[1]] * 2]))
    visible = bool(np.all(camera.in_image(u, v)) and np.all(edge_depth > 0))

    return PipeView(edges=_frozen(edges), edge_x=_frozen(edge_x), edge_depth=_frozen(edge_depth),
                    eta1=_frozen(eta1), eta2=_frozen(eta2), rho=rho, rho_f=rho_f,
                    z=_frozen(z), chi=_frozen(chi), visible=visible)


# ---------------------------------------------------------------------------
# Pipelines made of straight pieces (curves, slopes): the exact silhouette
# ---------------------------------------------------------------------------
#: Detection status of a view, from best to worst.
FULL, PARTIAL, NONE = "full", "partial", "none"


@dataclasses.dataclass(frozen=True, eq=False)
class PipelineView:
    """The exact image of a piecewise-straight pipe, read on the feature rows.

    Row index 0 is the centre row (``eta1``, ``rho``), 1 the front row
    (``eta2``, ``rho_f``); side 0 is the left edge, 1 the right one.

    Attributes
    ----------
    edge_x : ndarray (2, 2)
        ``edge_x[row, side]``: normalized ``x`` of the pipe's edges on the rows,
        NaN where an edge does not cross the row inside the image.
    eta1, eta2 : ndarray (2,)
        Midline points (normalized); NaN unless ``status == "full"``.
    rho, rho_f : float
        Apparent widths on the rows, px; NaN unless ``status == "full"``.
    z : ndarray (2,)
        Depths of ``eta1``, ``eta2`` from the widths (Eq. 6), m.
    chi : ndarray (2,)
        ``(theta, r)`` of the midline (Eq. 5); NaN unless ``status == "full"``.
    status : str
        ``"full"``: both edges on both rows inside the image; ``"partial"``:
        the pipe crosses a row but an edge leaves the image; ``"none"``: the pipe
        does not cross both rows in front of the camera.
    """

    edge_x: np.ndarray
    eta1: np.ndarray
    eta2: np.ndarray
    rho: float
    rho_f: float
    z: np.ndarray
    chi: np.ndarray
    status: str

    @property
    def visible(self) -> bool:
        """True when the view gives a full detection."""
        return self.status == FULL


#: Column orders of the cross product ``a x b = a[1 2 0] * b[2 0 1] - a[2 0 1] * b[1 2 0]`` (as np.cross forms it).
_CYCLE_1, _CYCLE_2 = [1, 2, 0], [2, 0, 1]


def _median(values: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-D array: the middle value, or the mean of the two middle ones (NaN if any is).

    The same float as ``np.median`` (which sums the two and halves), from one sort of a Python list.
    """
    srt = sorted(values.tolist())
    n = len(srt)
    if any(math.isnan(v) for v in srt):
        return math.nan
    return srt[n // 2] if n % 2 else (srt[n // 2 - 1] + srt[n // 2]) / 2


def silhouette_on_rows(camera: Camera, p_WB, R_WB, a, b, radius: float, ys):
    """Edges of a piecewise-straight cylinder where they cross image rows.

    Each straight piece ``a[i] -> b[i]`` of the axis is a finite cylinder; seen
    from the camera centre its silhouette is bounded by two segments of its
    occluding contour generators (:func:`vs_lib.model.geometry.cylinder_contour_generators`,
    here vectorized). A row ``y`` (normalized) meets a 3D segment
    ``P(t) = A + t (B - A)`` (camera frame) where ``P_y = y P_z``. On each row
    the pipe is present where some piece's axis crosses it (the crossing
    nearest to the camera picks the part of the pipe that is seen), and its
    edges are the ends of the union of the intervals that the pieces near that
    one cover on the row.

    Parameters
    ----------
    camera : Camera
    p_WB : array_like (3,)
        Body position in W, m.
    R_WB : array_like (3, 3)
        Body attitude.
    a, b : ndarray (P, 3)
        Start and end points of the axis pieces in W, m.
    radius : float
        Pipe radius, m.
    ys : array_like (Y,)
        Rows, normalized ``y``.

    Returns
    -------
    x : ndarray (2, Y)
        Normalized ``x`` of the two edges on each row (NaN where none), sorted
        so that ``x[0] <= x[1]``.
    depth : ndarray (2, Y)
        Camera depth of the edge points, m (NaN where none).
    """
    ys = np.atleast_1d(np.asarray(ys, dtype=float))
    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    # The norms and the cross product written out as np.linalg.norm and np.cross compute them (the same
    # floats, less overhead); the camera-frame corners of all the pieces' lines go through one batched
    # product, which gives each (P, 3) block exactly what its own product gives.
    d = b - a
    length = np.sqrt((d * d).sum(axis=1))
    d = d / length[:, None]
    w = p_WC - a
    w_perp = w - (w * d).sum(axis=1)[:, None] * d
    dist = np.sqrt((w_perp * w_perp).sum(axis=1))
    outside = dist > radius * (1 + 1e-9)
    dist = np.where(outside, dist, np.inf)
    e1 = w_perp / dist[:, None]
    e2 = d[:, _CYCLE_1] * e1[:, _CYCLE_2] - d[:, _CYCLE_2] * e1[:, _CYCLE_1]    # np.cross(d, e1)
    along = radius**2 / dist
    across = radius * np.sqrt(np.clip(1.0 - (radius / dist) ** 2, 0.0, 1.0))
    xs = np.full((2, ys.size), np.nan)
    zs = np.full((2, ys.size), np.nan)
    cols = np.arange(ys.size)

    def row_crossing(ends):
        """Parameter t, and P_x, P_z at t, where the segments A->B (camera frame) meet each row.

        ``ends`` (..., 2, P, 3): the segments' ends ``A = ends[..., 0, :, :]``, ``B = ends[..., 1, :, :]``;
        the results are (..., P, Y).
        """
        A = ends[..., 0, :, :]
        dA = ends[..., 1, :, :] - A
        num = -(A[..., 1, None] - ys * A[..., 2, None])          # (..., P, Y)
        den = dA[..., 1, None] - ys * dA[..., 2, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        return t, A[..., 0, None] + t * dA[..., 0, None], A[..., 2, None] + t * dA[..., 2, None]

    # 1. Per row, the piece whose *axis* crosses it nearest to the camera.
    ends = np.stack((a, b))                                            # (2, P, 3)
    t, _, Pz = row_crossing((ends - p_WC) @ R_WC)
    ok = (t >= 0) & (t <= 1) & (Pz > 1e-6) & outside[:, None] & np.isfinite(t)
    Pz_ok = np.where(ok, Pz, np.inf)
    best = np.argmin(Pz_ok, axis=0)                                    # (Y,)
    hit = np.isfinite(Pz_ok[best, cols])
    if not hit.any():
        return xs, zs
    # 2. The edges on that row. Each piece near the axis piece covers an
    #    interval of the row between the crossings of its two contour-generator
    #    segments; the pipe's edges are the ends of the union of these
    #    intervals. Where a row falls into one of the small gaps that
    #    neighbouring generators leave at a bend, the generator that needs the
    #    shortest extension to reach the row fills in.
    seg_len = _median(length)
    window = int(math.ceil(2.5 * radius / max(seg_len, 1e-9))) + 1
    idx = np.arange(a.shape[0])[:, None]
    local = np.abs(idx - best[None, :]) <= window                      # (P, Y)
    along_e1, across_e2 = along[:, None] * e1, across[:, None] * e2
    off = np.stack((along_e1 + across_e2, along_e1 - across_e2))        # (side, P, 3): sign +1, -1
    t, Px, Pz = row_crossing((ends + off[:, None] - p_WC) @ R_WC)       # (side, P, Y)
    valid = (Pz > 1e-6) & outside[:, None] & np.isfinite(t) & local
    ok = valid & (t >= 0) & (t <= 1)
    x_cross = np.where(ok, Px / np.where(ok, Pz, 1.0), np.nan)
    z_cross = np.where(ok, Pz, np.nan)
    gap = hit & ~ok.any(axis=1)                                        # (side, Y)
    for side in np.flatnonzero(gap.any(axis=1)).tolist():
        # the generator that needs the shortest extension to reach the row
        ext = np.where(valid[side], np.maximum(-t[side], t[side] - 1.0) * length[:, None], np.inf)[:, gap[side]]
        pc = np.argmin(ext, axis=0)
        g_cols = np.flatnonzero(gap[side])
        good = np.isfinite(ext[pc, np.arange(g_cols.size)])
        pc, g_cols = pc[good], g_cols[good]
        x_cross[side, pc, g_cols] = Px[side, pc, g_cols] / Pz[side, pc, g_cols]
        z_cross[side, pc, g_cols] = Pz[side, pc, g_cols]
    # Per row hit, the leftmost and the rightmost crossing (the first of equal ones, as argmin and argmax
    # pick), on floats: a row's few dozen crossings cost less in a loop than in numpy's calls.
    x_rows = x_cross.reshape(-1, ys.size).T.tolist()          # [row][side * P + piece]
    z_rows = z_cross.reshape(-1, ys.size).T.tolist()
    xs, zs = xs.tolist(), zs.tolist()
    isfinite = math.isfinite
    for row, row_hit in enumerate(hit.tolist()):
        if not row_hit:
            continue
        xr = x_rows[row]
        lo = hi = -1
        for i, x in enumerate(xr):
            if isfinite(x):
                if lo < 0 or x < xr[lo]:
                    lo = i
                if hi < 0 or x > xr[hi]:
                    hi = i
        if lo >= 0:                                # else none crosses: the row keeps NaN
            xs[0][row], zs[0][row] = xr[lo], z_rows[row][lo]
            xs[1][row], zs[1][row] = xr[hi], z_rows[row][hi]
    return np.array(xs), np.array(zs)             # xs[0] <= xs[1]: the smallest and the largest


def observe_pipeline(camera: Camera, p_WB, R_WB, a, b, D: float, rows: FeatureRows) -> PipelineView:
    """Exact detection of a piecewise-straight pipe on the two feature rows.

    Reads the edges on the centre and front rows (:func:`silhouette_on_rows`, computed by its
    compiled twin :func:`vs_lib.sensing.silhouette_compiled.silhouette_on_rows_compiled` where
    that is available: the same floats), clips them to the image, and forms ``eta1``, ``eta2``, ``rho``, ``rho_f``,
    the depths (Eq. 6) and ``chi`` (Eq. 5) when both edges of both rows are
    inside the image.

    Parameters
    ----------
    camera : Camera
    p_WB : array_like (3,)
        Body position, m.
    R_WB : array_like (3, 3)
        Body attitude.
    a, b : ndarray (P, 3)
        Axis pieces (e.g. ``Pipeline.pieces()``), m.
    D : float
        Pipe diameter, m (> 0).
    rows : FeatureRows

    Returns
    -------
    PipelineView

    See Also
    --------
    vs_lib.sensing.silhouette_batch.observe_pipeline_batch : the same views for many poses at once
        (vectorised; the two are kept step for step alike, and ``tests/test_sim_ground_truth.py``
        holds them equal).
    """
    if not (math.isfinite(D) and D > 0):
        raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
    ys = rows.normalized(camera)
    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)
    fast = silhouette_on_rows_compiled(p_WC, R_WC, a, b, 0.5 * D, ys)   # None: off, or inputs it does not take
    x = fast[0] if fast is not None else silhouette_on_rows(camera, p_WB, R_WB, a, b, 0.5 * D, ys)[0]
    fu, cu, width = camera.fu, camera.cu, camera.width
    (x_l0, x_l1), (x_r0, x_r1) = xf = x.tolist()                   # [side][row], as floats
    nan2 = np.full(2, np.nan)
    if not all(math.isfinite(u) and 0 <= u <= width for side in xf for u in (fu * side[0] + cu, fu * side[1] + cu)):
        u = fu * x + cu
        inside = np.isfinite(u) & (u >= 0) & (u <= width)
        crosses = np.isfinite(x).any(axis=0)       # per row: some edge of the pipe is on it
        status = PARTIAL if (crosses.all() and inside.any(axis=0).all()) else NONE
        return PipelineView(edge_x=_frozen(np.where(inside, x, np.nan).T), eta1=_frozen(nan2),
                            eta2=_frozen(nan2), rho=math.nan, rho_f=math.nan, z=_frozen(nan2),
                            chi=_frozen(nan2), status=status)
    rho = fu * (x_r0 - x_l0)
    rho_f = fu * (x_r1 - x_l1)
    if rho <= 0 or rho_f <= 0:
        return PipelineView(edge_x=_frozen(x.T), eta1=_frozen(nan2), eta2=_frozen(nan2), rho=math.nan,
                            rho_f=math.nan, z=_frozen(nan2), chi=_frozen(nan2), status=NONE)
    eta1 = _frozen((0.5 * (x_l0 + x_r0), ys[0]))
    eta2 = _frozen((0.5 * (x_l1 + x_r1), ys[1]))
    return PipelineView(edge_x=_frozen(x.T), eta1=eta1, eta2=eta2, rho=rho, rho_f=rho_f,
                        z=_frozen((fu * D / rho, fu * D / rho_f)), chi=_frozen(line_feature(eta1, eta2)), status=FULL)
