"""The exact silhouette and detection of :mod:`vs_lib.sensing.silhouette` for many poses at once.

:func:`observe_pipeline_batch` returns, for ``N`` body poses, the quantities
that :func:`vs_lib.sensing.silhouette.observe_pipeline` gives pose by pose
(edges, midline points, widths, depths, ``chi`` and the status), vectorised
with NumPy over the poses, the pipe's pieces and the feature rows. Each pose
may see its own index range of the pieces (the simulator passes the stretch
of pipe that can be in view from each tick). :func:`silhouette_on_rows_batch`
is the same for :func:`vs_lib.sensing.silhouette.silhouette_on_rows`.

The computation is the scalar functions' step by step (same expressions, same
order of the ties), so the edges, widths and depths come out equal to the
last bit in practice; ``chi`` goes through ``np.arctan`` where the scalar path
uses ``math.atan`` and may differ by an ulp. ``tests/test_sim_ground_truth.py``
holds the two paths equal (statuses exactly, floats to 1e-12). A change to
the scalar functions must be made here too (and in the compiled twin of
:func:`~vs_lib.sensing.silhouette.silhouette_on_rows`, :mod:`vs_lib.sensing.silhouette_compiled`,
which ``tests/test_silhouette_compiled.py`` holds to it bit for bit).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib.model import _generated as gen
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.sensing.silhouette import FULL, NONE, PARTIAL, PipelineView, _frozen

#: Poses per vectorised block of :func:`silhouette_on_rows_batch`: bounds its temporaries
#: (about 40 arrays of ``block x pieces x rows`` floats, ~15 MB for 40 pieces and 2 rows).
BATCH_BLOCK_POSES = 512

#: The values of a view's ``status``, from best to worst.
STATUSES = (FULL, PARTIAL, NONE)


@dataclasses.dataclass(frozen=True, eq=False)
class PipelineViews:
    """The exact views of ``N`` poses (:func:`observe_pipeline_batch`): the fields of a view, stacked.

    Index 0 of every array is the pose; the other indices are those of
    :class:`~vs_lib.sensing.silhouette.PipelineView` (row 0 the centre row, 1 the front row; side 0 the
    left edge, 1 the right one). Arrays are read-only.

    Attributes
    ----------
    edge_x : ndarray (N, 2, 2)
        ``edge_x[k, row, side]``: normalized ``x`` of the edges, NaN where an
        edge does not cross the row inside the image.
    eta1, eta2 : ndarray (N, 2)
        Midline points (normalized); NaN unless ``status[k] == "full"``.
    rho, rho_f : ndarray (N,)
        Apparent widths on the rows, px; NaN unless full.
    z : ndarray (N, 2)
        Depths of ``eta1``, ``eta2`` from the widths (Eq. 6), m; NaN unless full.
    chi : ndarray (N, 2)
        ``(theta, r)`` of the midline (Eq. 5), rad and normalized; NaN unless full.
    status : ndarray (N,) of str
        ``"full"``, ``"partial"`` or ``"none"`` (:data:`STATUSES`), as
        :attr:`~vs_lib.sensing.silhouette.PipelineView.status`.
    """

    edge_x: np.ndarray
    eta1: np.ndarray
    eta2: np.ndarray
    rho: np.ndarray
    rho_f: np.ndarray
    z: np.ndarray
    chi: np.ndarray
    status: np.ndarray

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def visible(self) -> np.ndarray:
        """True (N,) where the view gives a full detection."""
        return self.status == FULL

    def view(self, k: int) -> PipelineView:
        """The view of pose ``k`` as a :class:`~vs_lib.sensing.silhouette.PipelineView`."""
        return PipelineView(edge_x=_frozen(self.edge_x[k]), eta1=_frozen(self.eta1[k]), eta2=_frozen(self.eta2[k]),
                            rho=float(self.rho[k]), rho_f=float(self.rho_f[k]), z=_frozen(self.z[k]),
                            chi=_frozen(self.chi[k]), status=str(self.status[k]))


def _piece_ranges(n_poses: int, n_pieces: int, piece_lo, piece_hi):
    """Validated per-pose piece ranges ``[lo, hi)`` (int arrays (N,)); all pieces when both are None."""
    if piece_lo is None and piece_hi is None:
        return np.zeros(n_poses, dtype=np.intp), np.full(n_poses, n_pieces, dtype=np.intp)
    if piece_lo is None or piece_hi is None:
        raise ValueError("piece_lo and piece_hi must be given together (or both None: all pieces)")
    lo = np.asarray(piece_lo)
    hi = np.asarray(piece_hi)
    for name, arr in (("piece_lo", lo), ("piece_hi", hi)):
        if arr.shape != (n_poses,) or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"{name} must be an integer array of shape ({n_poses},), got {arr.dtype} "
                             f"of shape {arr.shape}")
    if n_poses and not (np.all(lo >= 0) and np.all(hi <= n_pieces) and np.all(lo < hi)):
        raise ValueError(f"piece ranges must satisfy 0 <= piece_lo < piece_hi <= {n_pieces} (the number "
                         "of pieces) for every pose")
    return lo.astype(np.intp), hi.astype(np.intp)


def _row_crossing_batch(A: np.ndarray, B: np.ndarray, ys_col: np.ndarray):
    """Where the segments ``A -> B`` (camera frame, (n, W, 3)) meet each row ``y`` of ``ys_col`` (Y, 1, 1).

    Returns the segment parameter ``t`` and ``P_x``, ``P_z`` at ``t``, each (Y, n, W): the
    expressions of ``row_crossing`` inside :func:`~vs_lib.sensing.silhouette.silhouette_on_rows`,
    with the row axis first (long inner loops over poses and slots).
    """
    dA = B - A
    A_x, A_y, A_z = A[..., 0], A[..., 1], A[..., 2]
    dA_x, dA_y, dA_z = dA[..., 0], dA[..., 1], dA[..., 2]
    num = -(A_y - ys_col * A_z)
    den = dA_y - ys_col * dA_z
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    return t, A_x + t * dA_x, A_z + t * dA_z


def _silhouette_block(camera: Camera, p_WB, R_WB, a_all, b_all, unit_all, length_all, radius: float,
                      ys: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """:func:`silhouette_on_rows_batch` for one block of ``n`` poses; returns ``x``, ``depth`` (n, 2, Y).

    Each pose's pieces ``lo[k] .. hi[k] - 1`` sit in the slots ``0 .. hi[k] - lo[k] - 1`` of a
    window ``W = max(hi - lo)`` slots wide; the slots beyond are padding (they repeat the last
    piece and are masked out of every test). Step by step this is :func:`~vs_lib.sensing.silhouette.silhouette_on_rows`
    with a pose axis (same expressions, same order of the ties); the per-row arrays are laid
    out ``[row, pose, slot]``.
    """
    n, n_rows = p_WB.shape[0], ys.size
    ys_col = ys[:, None, None]                                          # (Y, 1, 1)
    n_slots = int(np.max(hi - lo))
    slot = np.arange(n_slots)
    piece = lo[:, None] + slot[None, :]                                  # (n, W)
    real = piece < hi[:, None]                                          # slot holds one of the pose's pieces
    piece = np.where(real, piece, hi[:, None] - 1)
    a, b = np.take(a_all, piece, axis=0), np.take(b_all, piece, axis=0)                # (n, W, 3)
    d, length = np.take(unit_all, piece, axis=0), np.take(length_all, piece)          # (n, W, 3), (n, W)

    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)                       # (n, 3), (n, 3, 3)
    p_WC_s = p_WC[:, None, :]                                           # broadcast over the slots
    w = p_WC_s - a
    w_perp = w - np.sum(w * d, axis=-1)[..., None] * d
    dist = np.linalg.norm(w_perp, axis=-1)                              # (n, W)
    outside = dist > radius * (1 + 1e-9)
    dist = np.where(outside, dist, np.inf)
    e1 = w_perp / dist[..., None]
    e2 = np.cross(d, e1)
    along = radius**2 / dist
    across = radius * np.sqrt(np.clip(1.0 - (radius / dist) ** 2, 0.0, 1.0))

    # 1. Per row and pose, the piece whose axis crosses the row nearest to the camera.
    t, _, Pz = _row_crossing_batch((a - p_WC_s) @ R_WC, (b - p_WC_s) @ R_WC, ys_col)    # (Y, n, W)
    ok = (t >= 0) & (t <= 1) & (Pz > 1e-6) & (outside & real) & np.isfinite(t)
    Pz_ok = np.where(ok, Pz, np.inf)
    best = np.argmin(Pz_ok, axis=-1)                                    # (Y, n)
    hit = np.isfinite(np.take_along_axis(Pz_ok, best[..., None], axis=-1)[..., 0])

    # The window of pieces near the axis piece: from the median piece length of each pose's pieces
    # (np.median's value: the middle one, or the mean of the two middle ones).
    n_real = hi - lo
    lengths_sorted = np.sort(np.where(real, length, np.inf), axis=1)
    pose = np.arange(n)
    seg_len = 0.5 * (lengths_sorted[pose, (n_real - 1) // 2] + lengths_sorted[pose, n_real // 2])
    window = np.ceil(2.5 * radius / np.maximum(seg_len, 1e-9)).astype(np.intp) + 1     # (n,)
    local = (np.abs(slot - best[..., None]) <= window[:, None]) & real               # (Y, n, W)

    # 2. The edges: the ends of the union of the intervals the local pieces' generators cover.
    # Candidates [row, pose, side, slot]: flattened side-major like the scalar function's (2 P, Y).
    x_cross = np.full((n_rows, n, 2, n_slots), np.nan)
    z_cross = np.full((n_rows, n, 2, n_slots), np.nan)
    for side, sign in enumerate((1.0, -1.0)):
        off = along[..., None] * e1 + sign * across[..., None] * e2
        A = (a + off - p_WC_s) @ R_WC
        B = (b + off - p_WC_s) @ R_WC
        t, Px, Pz = _row_crossing_batch(A, B, ys_col)
        valid = (Pz > 1e-6) & outside & np.isfinite(t) & local
        ok = valid & (t >= 0) & (t <= 1)
        x_cross[:, :, side] = np.where(ok, Px / np.where(ok, Pz, 1.0), np.nan)
        z_cross[:, :, side] = np.where(ok, Pz, np.nan)
        gap = hit & ~ok.any(axis=-1)                                    # (Y, n)
        if gap.any():
            # the generator that needs the shortest extension to reach the row
            ext = np.where(valid, np.maximum(-t, t - 1.0) * length, np.inf)
            shortest = np.argmin(ext, axis=-1)                          # (Y, n)
            reachable = np.isfinite(np.take_along_axis(ext, shortest[..., None], axis=-1)[..., 0])
            g_row, g_pose = np.nonzero(gap & reachable)
            g_slot = shortest[g_row, g_pose]
            x_cross[g_row, g_pose, side, g_slot] = Px[g_row, g_pose, g_slot] / Pz[g_row, g_pose, g_slot]
            z_cross[g_row, g_pose, side, g_slot] = Pz[g_row, g_pose, g_slot]
    flat_x = x_cross.reshape(n_rows, n, 2 * n_slots)
    flat_z = z_cross.reshape(n_rows, n, 2 * n_slots)
    finite = np.isfinite(flat_x)
    found = finite.any(axis=-1) & hit                                   # (Y, n)
    i_min = np.argmin(np.where(finite, flat_x, np.inf), axis=-1)[..., None]
    i_max = np.argmax(np.where(finite, flat_x, -np.inf), axis=-1)[..., None]
    x_lo = np.where(found, np.take_along_axis(flat_x, i_min, axis=-1)[..., 0], np.nan)
    x_hi = np.where(found, np.take_along_axis(flat_x, i_max, axis=-1)[..., 0], np.nan)
    z_lo = np.where(found, np.take_along_axis(flat_z, i_min, axis=-1)[..., 0], np.nan)
    z_hi = np.where(found, np.take_along_axis(flat_z, i_max, axis=-1)[..., 0], np.nan)
    swap = x_lo > x_hi
    xs = np.stack([np.where(swap, x_hi, x_lo), np.where(swap, x_lo, x_hi)])          # (side, Y, n)
    zs = np.stack([np.where(swap, z_hi, z_lo), np.where(swap, z_lo, z_hi)])
    return xs.transpose(2, 0, 1), zs.transpose(2, 0, 1)


def silhouette_on_rows_batch(camera: Camera, p_WB, R_WB, a, b, radius: float, ys, piece_lo=None, piece_hi=None):
    """:func:`~vs_lib.sensing.silhouette.silhouette_on_rows` for ``N`` poses at once, each with its own range of pieces.

    The same computation as calling :func:`~vs_lib.sensing.silhouette.silhouette_on_rows` with
    ``a[piece_lo[k]:piece_hi[k]]``, ``b[piece_lo[k]:piece_hi[k]]`` for every
    pose ``k`` (same expressions, same tie-breaking), vectorised with NumPy
    over the poses, pieces and rows in blocks of :data:`BATCH_BLOCK_POSES`
    poses. Every branch of the scalar function (camera inside a piece's
    radius, rows without an axis crossing, generator gaps at bends) is
    vectorised; none falls back to it. Results agree with it to rounding
    (the matrix products may round differently, ~1e-16).

    Parameters
    ----------
    camera : Camera
    p_WB : array_like (N, 3)
        Body positions in W, m.
    R_WB : array_like (N, 3, 3)
        Body attitudes (body-to-world rotations).
    a, b : ndarray (P, 3)
        Start and end points of all the axis pieces in W, m (e.g. ``Pipeline.pieces()``).
    radius : float
        Pipe radius, m.
    ys : array_like (Y,)
        Rows, normalized ``y``.
    piece_lo, piece_hi : array_like (N,) of int, optional
        Pose ``k`` sees the pieces ``piece_lo[k] <= i < piece_hi[k]``
        (``0 <= piece_lo < piece_hi <= P``); both None: every pose sees all pieces.

    Returns
    -------
    x : ndarray (N, 2, Y)
        ``x[k, side, row]``: normalized ``x`` of the two edges (NaN where none), ``x[k, 0] <= x[k, 1]``.
    depth : ndarray (N, 2, Y)
        Camera depth of the edge points, m (NaN where none).
    """
    ys = np.atleast_1d(np.asarray(ys, dtype=float))
    p_WB = np.asarray(p_WB, dtype=float)
    R_WB = np.asarray(R_WB, dtype=float)
    if p_WB.ndim != 2 or p_WB.shape[1] != 3:
        raise ValueError(f"p_WB must be body positions of shape (N, 3) in m, got shape {p_WB.shape}")
    n_poses = p_WB.shape[0]
    if R_WB.shape != (n_poses, 3, 3):
        raise ValueError(f"R_WB must be rotations of shape ({n_poses}, 3, 3), got shape {R_WB.shape}")
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape or a.shape[0] == 0:
        raise ValueError(f"a and b must be piece ends of one shape (P, 3), P >= 1, got {a.shape} and {b.shape}")
    lo, hi = _piece_ranges(n_poses, a.shape[0], piece_lo, piece_hi)
    d = b - a
    length = np.linalg.norm(d, axis=1)                                  # (P,), m
    unit = d / length[:, None]                                          # (P, 3)
    xs = np.full((n_poses, 2, ys.size), np.nan)
    zs = np.full((n_poses, 2, ys.size), np.nan)
    for start in range(0, n_poses, BATCH_BLOCK_POSES):
        block = slice(start, min(start + BATCH_BLOCK_POSES, n_poses))
        xs[block], zs[block] = _silhouette_block(camera, p_WB[block], R_WB[block], a, b, unit, length, radius,
                                                 ys, lo[block], hi[block])
    return xs, zs


def observe_pipeline_batch(camera: Camera, p_WB, R_WB, a, b, D: float, rows: FeatureRows,
                           piece_lo=None, piece_hi=None) -> PipelineViews:
    """:func:`~vs_lib.sensing.silhouette.observe_pipeline` for ``N`` poses at once, each with its own range of pieces.

    The same quantities as ``observe_pipeline(camera, p_WB[k], R_WB[k], a[lo:hi], b[lo:hi], D, rows)``
    with ``lo, hi = piece_lo[k], piece_hi[k]`` for every pose ``k``: the edges
    from :func:`silhouette_on_rows_batch`, clipped to the image, and ``eta1``,
    ``eta2``, ``rho``, ``rho_f``, the depths (Eq. 6) and ``chi`` (Eq. 5) where
    both edges of both rows are inside the image. Vectorised over the poses;
    the status codes are the scalar function's, the floats agree with it to
    rounding (~1e-16: the matrix products and ``arctan`` on arrays may round
    differently from their scalar counterparts).

    Parameters
    ----------
    camera : Camera
    p_WB : array_like (N, 3)
        Body positions, m.
    R_WB : array_like (N, 3, 3)
        Body attitudes.
    a, b : ndarray (P, 3)
        All the axis pieces (e.g. ``Pipeline.pieces()``), m.
    D : float
        Pipe diameter, m (> 0).
    rows : FeatureRows
    piece_lo, piece_hi : array_like (N,) of int, optional
        Pose ``k`` sees the pieces ``piece_lo[k] <= i < piece_hi[k]``; both None: all pieces.

    Returns
    -------
    PipelineViews
    """
    if not (math.isfinite(D) and D > 0):
        raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
    ys = rows.normalized(camera)
    y_center, y_front = ys
    x, _ = silhouette_on_rows_batch(camera, p_WB, R_WB, a, b, 0.5 * D, ys, piece_lo, piece_hi)
    n_poses = x.shape[0]
    left, right = 0, 1                                                  # side index of x[k, side, row]
    center, front = 0, 1                                                # row index
    u = camera.fu * x + camera.cu
    inside = np.isfinite(u) & (u >= 0) & (u <= camera.width)            # (N, side, row)
    all_inside = inside.all(axis=(1, 2))
    crosses = np.isfinite(x).any(axis=1)                                # (N, row): some edge is on the row
    partial = crosses.all(axis=1) & inside.any(axis=1).all(axis=1)
    rho_all = camera.fu * (x[:, right, center] - x[:, left, center])
    rho_f_all = camera.fu * (x[:, right, front] - x[:, left, front])
    with np.errstate(invalid="ignore"):
        full = all_inside & (rho_all > 0) & (rho_f_all > 0)
    status = np.where(full, FULL, np.where(all_inside | ~partial, NONE, PARTIAL))

    nan = np.full(n_poses, np.nan)
    eta1 = np.stack([np.where(full, 0.5 * (x[:, left, center] + x[:, right, center]), np.nan),
                     np.where(full, y_center, np.nan)], axis=1)
    eta2 = np.stack([np.where(full, 0.5 * (x[:, left, front] + x[:, right, front]), np.nan),
                     np.where(full, y_front, np.nan)], axis=1)
    rho = np.where(full, rho_all, nan)
    rho_f = np.where(full, rho_f_all, nan)
    z = np.full((n_poses, 2), np.nan)
    chi = np.full((n_poses, 2), np.nan)
    if full.any():
        z[full, center] = camera.fu * D / rho[full]
        z[full, front] = camera.fu * D / rho_f[full]
        # Eq. (5) on arrays: the generated expression that line_feature evaluates on floats
        chi[full] = np.asarray(gen.line_feature(eta1[full, 0], y_center, eta2[full, 0], y_front)).T
    return PipelineViews(edge_x=_frozen(np.where(inside, x, np.nan).transpose(0, 2, 1)), eta1=_frozen(eta1),
                         eta2=_frozen(eta2), rho=_frozen(rho), rho_f=_frozen(rho_f), z=_frozen(z), chi=_frozen(chi),
                         status=_frozen(status, dtype=str))
