"""From a grey camera image to the pipe's line feature chi (numpy/scipy only).

Design
------
1. **Row bands.** The image is read only on horizontal bands of
   ``2 band_half_rows + 1`` rows: ``n_fit_bands`` bands spread evenly over the
   image height plus one band on each feature row of
   :class:`vs_lib.model.features.FeatureRows`. Black rows (lost by an analog link)
   are replaced by the nearest received row; each band is collapsed to one
   profile by the per-column median of its rows (which removes isolated
   impulses and a repeated row) and smoothed along the row with a Gaussian of
   ``blur_sigma_px``.
2. **Edge candidates.** Seen from above, the pipe crosses every row, and its
   two boundaries are the strongest edges of opposite sign across the row:
   dark-to-bright (``dI/du > 0``) on the left boundary and bright-to-dark on
   the right one for a pipe brighter than the ground (``pipe_brighter``). On
   each band the ``peaks_per_row`` strongest local maxima of ``+dI/du`` above
   ``grad_threshold`` are left-boundary candidates, those of ``-dI/du`` right
   ones, located to a fraction of a pixel by a parabola through the three
   gradient samples around the peak.
3. **Robust boundary fits.** Each boundary is a smooth curve
   ``u(v) = c0 + c1 w + c2 w^2`` in the image, ``w = (v - H/2) / (H/2)``: a
   straight pipe gives a straight line (``c2 = 0``), a bend a slightly curved
   one (``|c2|`` is the bulge from the chord over the image height, px, at most
   ``max_bend_px``). RANSAC draws triples of candidates (with probability
   proportional to their gradient) from different bands, scores each curve by
   its inliers within ``inlier_tol_px`` (MSAC soft count), and the best curve
   is refitted by least squares to its inliers (one per band, the nearest),
   ``refine_iterations`` times.
4. **Read-out.** On the two feature rows the fitted curves give the edges
   ``u_left``, ``u_right``; from them come the widths ``rho``, ``rho_f`` (px),
   the midline points ``eta1``, ``eta2`` (normalized), the depths (Eq. 6) and
   ``chi = (theta, r)`` (Eq. 5), in a :class:`vs_lib.sensing.silhouette.PipelineView`
   filled like :func:`vs_lib.sensing.silhouette.observe_pipeline` fills it.
5. **Reliability.** A detection is reliable only if each boundary has at
   least ``min_inliers`` supporting bands, ``min_inliers_near_row`` of them
   within ``near_row_px`` of each feature row (the read-out is interpolated,
   not extrapolated); the two boundaries make an angle of at most
   ``max_angle_deg`` between the feature rows; both widths lie in
   ``[min_width_px, max_width_px]`` and differ by a factor of at most
   ``max_width_ratio``. When only one boundary is found, the other one has
   (almost) no support (fewer than ``min_inliers // 2`` bands) and the found
   one's bright side runs out of the image within ``max_width_px``, the pipe is
   taken to be partly outside the image (status ``"partial"``, reliable, no
   chi) if the image also stays pipe-bright from that boundary to the border. Anything else is
   flagged ``reliable = False`` with the reason, the view gets status
   ``"none"`` and no feature: an unreliable detection never carries a chi.

Limitations: the pipe must appear brighter (or, with ``pipe_brighter=False``,
darker) than the ground next to both its edges; a pipe seen nearly across the
image (|yaw| near 90 deg) crosses few rows and is not found; one pipe only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.ndimage import gaussian_filter1d

from vs_lib import validation as check
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, depth_from_width, line_feature
from vs_lib.sensing.silhouette import FULL, NONE, PARTIAL, PipelineView, _frozen

#: Boundary indices (also the side index of ``PipelineView.edge_x``).
LEFT, RIGHT = 0, 1
#: Row indices of the feature rows (centre row: eta1, rho; front row: eta2, rho_f).
CENTER, FRONT = 0, 1
#: Reasons of an unreliable detection.
NO_PIPE = "no pipe"
FEW_INLIERS = "too few inliers"
NOT_PARALLEL = "boundaries not parallel"
BAD_WIDTH = "implausible width"
#: Smallest separation of the three RANSAC samples in w = (v - H/2)/(H/2).
MIN_SAMPLE_SEPARATION = 0.1
#: Width of the grey-level strips of the lone-boundary check and their gap from the boundary, px.
STRIP_PX, STRIP_GAP_PX = 10, 4
#: Largest band size (2 band_half_rows + 1) handled.
MAX_BAND_HALF_ROWS = 4


@dataclasses.dataclass(frozen=True)
class DetectorParams:
    """Settings of :func:`detect`.

    Attributes
    ----------
    blur_sigma_px : float
        Standard deviation of the Gaussian pre-blur along the rows, px, in
        [0, 10] (0 = none).
    band_half_rows : int
        Each band holds ``2 band_half_rows + 1`` rows, combined by their median;
        in [0, 4].
    n_fit_bands : int
        Bands spread evenly over the image height for the boundary fits, in
        [4, 400] (the two feature-row bands come on top).
    band_margin_px : int
        Distance of the outermost bands from the top and bottom borders, px,
        in [0, 100].
    grad_threshold : float
        Smallest |dI/du| of an edge candidate, grey levels per px, in (0, 1].
    peaks_per_row : int
        Edge candidates of each sign kept per band (the strongest), in [1, 20].
    ransac_iterations : int
        RANSAC hypotheses per boundary, in [1, 100000].
    inlier_tol_px : float
        Largest distance (along the row) of an inlier from the boundary curve,
        px, in (0, 50].
    max_bend_px : float
        Largest bulge ``|c2|`` of a boundary from its chord over the image
        height, px, in [0, 1000].
    refine_iterations : int
        Least-squares refits of the best curve to its inliers, in [0, 10].
    min_inliers : int
        Fewest supporting bands of a boundary, in [3, n_fit_bands + 2].
    min_inliers_near_row : int
        Fewest supporting bands of a boundary within ``near_row_px`` of each
        feature row, in [0, min_inliers].
    near_row_px : float
        Half-height of the row window of ``min_inliers_near_row``, px (> 0).
    max_angle_deg : float
        Largest angle between the two boundaries (their tangents halfway
        between the feature rows), deg, in (0, 90].
    min_width_px, max_width_px : float
        Plausible apparent width of the pipe on both feature rows, px,
        ``0 < min_width_px < max_width_px``.
    max_width_ratio : float
        Largest ratio between the widths on the two feature rows, >= 1.
    lost_row_level : float
        Rows whose mean grey level is below this are taken as lost (black)
        and replaced by the nearest received row, in [0, 1) (0 = off).
    pipe_brighter : bool
        True if the pipe looks brighter than the ground (the left boundary is
        a dark-to-bright edge); False for a darker pipe.
    seed : int
        Seed of the RANSAC generator used when :func:`detect` gets no ``rng``
        (>= 0).
    """

    blur_sigma_px: float = 1.2
    band_half_rows: int = 2
    n_fit_bands: int = 40
    band_margin_px: int = 3
    grad_threshold: float = 0.012
    peaks_per_row: int = 3
    ransac_iterations: int = 400
    inlier_tol_px: float = 2.0
    max_bend_px: float = 80.0
    refine_iterations: int = 3
    min_inliers: int = 15
    min_inliers_near_row: int = 3
    near_row_px: float = 40.0
    max_angle_deg: float = 25.0
    min_width_px: float = 20.0
    max_width_px: float = 2000.0
    max_width_ratio: float = 1.6
    lost_row_level: float = 0.02
    pipe_brighter: bool = True
    seed: int = 0

    def __post_init__(self):
        name = type(self).__name__

        def integer(field, lo, hi):
            object.__setattr__(self, field, check.integer(name, field, getattr(self, field), low=lo, high=hi))

        def real(field, lo, hi, lo_open=False, unit="", hi_open=False):
            object.__setattr__(self, field, check.real(name, field, getattr(self, field), low=lo, high=hi,
                                                       low_open=lo_open, high_open=hi_open, unit=unit))

        real("blur_sigma_px", 0.0, 10.0, unit="px")
        integer("band_half_rows", 0, MAX_BAND_HALF_ROWS)
        integer("n_fit_bands", 4, 400)
        integer("band_margin_px", 0, 100)
        real("grad_threshold", 0.0, 1.0, lo_open=True, unit="grey levels/px")
        integer("peaks_per_row", 1, 20)
        integer("ransac_iterations", 1, 100000)
        real("inlier_tol_px", 0.0, 50.0, lo_open=True, unit="px")
        real("max_bend_px", 0.0, 1000.0, unit="px")
        integer("refine_iterations", 0, 10)
        integer("min_inliers", 3, self.n_fit_bands + 2)
        integer("min_inliers_near_row", 0, self.min_inliers)
        real("near_row_px", 0.0, math.inf, lo_open=True, unit="px", hi_open=True)
        real("max_angle_deg", 0.0, 90.0, lo_open=True, unit="deg")
        real("min_width_px", 0.0, math.inf, lo_open=True, unit="px", hi_open=True)
        real("max_width_px", self.min_width_px, math.inf, lo_open=True,
             unit="px (above min_width_px)", hi_open=True)
        real("max_width_ratio", 1.0, math.inf, hi_open=True)
        real("lost_row_level", 0.0, 1.0, hi_open=True)
        if not isinstance(self.pipe_brighter, (bool, np.bool_)):
            raise ValueError(f"{name}.pipe_brighter must be True or False, got {self.pipe_brighter!r}")
        object.__setattr__(self, "pipe_brighter", bool(self.pipe_brighter))
        integer("seed", 0, 2**63 - 1)


@dataclasses.dataclass(frozen=True, eq=False)
class Detection:
    """Result of :func:`detect`. Arrays are read-only; side index 0 = left boundary, 1 = right.

    Attributes
    ----------
    view : PipelineView
        The feature, with the field meanings of
        :func:`vs_lib.sensing.silhouette.observe_pipeline`: ``edge_x[row, side]``
        normalized (NaN where not measured or outside the image), ``eta1``,
        ``eta2``, ``rho``, ``rho_f`` (px), ``z`` (m), ``chi`` and ``status``
        (:data:`~vs_lib.sensing.silhouette.FULL`, :data:`~vs_lib.sensing.silhouette.PARTIAL` or
        :data:`~vs_lib.sensing.silhouette.NONE`). Status ``"none"`` whenever
        ``reliable`` is False.
    reliable : bool
        True when the checks of the module docstring pass.
    reason : str
        ``""`` when reliable, else one of ``"no pipe"``, ``"too few inliers"``,
        ``"boundaries not parallel"``, ``"implausible width"``.
    edges_px : tuple of 2 ndarray (N_i, 2)
        Inlier edge points ``(u, v)`` of each boundary, px.
    lines_px : ndarray (2, 3)
        Homogeneous pixel line ``l . (u, v, 1) = 0`` of each boundary through its
        fitted points on the two feature rows, scaled to ``||(l_0, l_1)|| = 1``;
        NaN for a boundary that was not found.
    curves_px : ndarray (2, 3)
        Fitted boundary curves as polynomial coefficients in ``v`` (highest
        power first, for ``numpy.polyval``): ``u = k2 v^2 + k1 v + k0``; NaN
        when not found.
    n_inliers : ndarray (2,) of int
        Supporting bands of each boundary.
    """

    view: PipelineView
    reliable: bool
    reason: str
    edges_px: tuple
    lines_px: np.ndarray
    curves_px: np.ndarray
    n_inliers: np.ndarray


# ---------------------------------------------------------------- the bands
def _band_rows(height: int, feature_rows, params: DetectorParams) -> np.ndarray:
    """Centre rows (B,) of the bands, px, sorted and unique."""
    lo = params.band_margin_px + params.band_half_rows
    hi = height - 1 - lo
    spread = np.rint(np.linspace(lo, max(hi, lo), params.n_fit_bands)).astype(int)
    extra = np.clip(np.rint(feature_rows).astype(int), 0, height - 1)
    return np.unique(np.concatenate([spread, extra]))


def _median_rows(stack: np.ndarray) -> np.ndarray:
    """Median over axis 0 of a (K, B, W) stack; min/max networks for K = 1, 3, 5."""
    k = stack.shape[0]
    if k == 1:
        return stack[0]
    if k == 3:
        a, b, c = stack
        return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    if k == 5:
        a0, a1, a2, a3, a4 = stack
        m = np.maximum(np.minimum(a0, a1), np.minimum(a2, a3))
        M = np.minimum(np.maximum(a0, a1), np.maximum(a2, a3))
        return np.maximum(np.minimum(m, M), np.minimum(np.maximum(m, M), a4))
    return np.median(stack, axis=0)


def _profiles(image: np.ndarray, bands: np.ndarray, params: DetectorParams):
    """Smoothed band profiles (B, W), float32, or None when every row is lost.

    Rows whose mean grey level is below ``params.lost_row_level`` (black lost
    rows) are replaced by the nearest received row before the median.
    """
    h = params.band_half_rows
    H = image.shape[0]
    idx = np.clip(bands[None, :] + np.arange(-h, h + 1)[:, None], 0, H - 1)   # (K, B)
    if params.lost_row_level > 0.0:
        received = np.flatnonzero(image.mean(axis=1) >= params.lost_row_level)
        if received.size == 0:
            return None
        if received.size == 1:
            idx = np.full_like(idx, received[0])
        elif received.size < H:
            j = np.clip(np.searchsorted(received, idx), 1, received.size - 1)
            above, below = received[j - 1], received[j]
            idx = np.where(np.abs(idx - above) <= np.abs(below - idx), above, below)
    prof = _median_rows(image[idx])
    if not params.pipe_brighter:
        prof = 1.0 - prof
    if params.blur_sigma_px > 0:
        prof = gaussian_filter1d(prof, params.blur_sigma_px, axis=1, mode="nearest")
    return prof


def _candidates(grad: np.ndarray, bands: np.ndarray, params: DetectorParams):
    """Strongest local maxima of ``grad`` (B, W) per band: ``(u, v, band, strength)`` arrays (N,)."""
    g = grad
    peak = np.zeros_like(g, dtype=bool)
    peak[:, 1:-1] = (g[:, 1:-1] > params.grad_threshold) & (g[:, 1:-1] >= g[:, :-2]) & (g[:, 1:-1] > g[:, 2:])
    score = np.where(peak, g, 0.0)
    k = min(params.peaks_per_row, g.shape[1] - 1)
    top = np.argpartition(-score, k - 1, axis=1)[:, :k]                    # (B, k)
    rows = np.repeat(np.arange(g.shape[0]), k)
    cols = top.ravel()
    keep = score[rows, cols] > 0.0
    rows, cols = rows[keep], cols[keep]
    gm, g0, gp = g[rows, cols - 1], g[rows, cols], g[rows, cols + 1]
    curv = gm - 2.0 * g0 + gp
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(curv < 0.0, 0.5 * (gm - gp) / curv, 0.0)
    u = cols + np.clip(delta, -0.5, 0.5)
    return u.astype(float), bands[rows].astype(float), rows, g0.astype(float)


# ------------------------------------------------------------- curve fitting
def _design(w: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(w), w, w * w], axis=-1)


def _fit_boundary(u, w, band, strength, params: DetectorParams, rng: np.random.Generator):
    """RANSAC + least squares of ``u = c0 + c1 w + c2 w^2``; returns ``(coeffs (3,), inlier mask)`` or None."""
    n = u.size
    if n < 3:
        return None
    tol = params.inlier_tol_px
    p = strength / strength.sum()
    idx = rng.choice(n, size=(params.ransac_iterations, 3), p=p)
    wi = w[idx]
    ws = np.sort(wi, axis=1)
    ok = (np.diff(ws, axis=1) > MIN_SAMPLE_SEPARATION).all(axis=1)
    if not ok.any():
        return None
    idx, wi = idx[ok], wi[ok]
    M = _design(wi)                                                        # (K, 3, 3)
    coeffs = np.linalg.solve(M, u[idx][..., None])[..., 0]                  # (K, 3)
    coeffs = coeffs[np.abs(coeffs[:, 2]) <= params.max_bend_px]
    if coeffs.shape[0] == 0:
        return None
    res = np.abs(u[None, :] - coeffs @ _design(w).T)                       # (K, N)
    soft = np.clip(1.0 - (res / tol) ** 2, 0.0, None).sum(axis=1)
    c = coeffs[int(np.argmax(soft))]
    for _ in range(params.refine_iterations + 1):
        inl = _one_per_band(np.abs(u - _design(w) @ c), band, tol)
        if inl.sum() < 3 or np.ptp(w[inl]) < 2 * MIN_SAMPLE_SEPARATION:
            break
        c_new, *_ = np.linalg.lstsq(_design(w[inl]), u[inl], rcond=None)
        if abs(c_new[2]) > params.max_bend_px:
            break
        c = c_new
    inl = _one_per_band(np.abs(u - _design(w) @ c), band, tol)
    return c, inl


def _one_per_band(res: np.ndarray, band: np.ndarray, tol: float) -> np.ndarray:
    """Inliers (res < tol), keeping the nearest one per band."""
    inl = res < tol
    if not inl.any():
        return inl
    order = np.lexsort((res, band))
    first = np.ones(order.size, dtype=bool)
    first[1:] = band[order][1:] != band[order][:-1]
    best = np.zeros_like(inl)
    best[order[first]] = True
    return inl & best


# --------------------------------------------------------------- detection
def _check_inputs(image, camera, rows, D, params, rng):
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a vs_lib.model.camera.Camera, got {type(camera).__name__}")
    if not isinstance(rows, FeatureRows):
        raise ValueError(f"rows must be a vs_lib.model.features.FeatureRows, got {type(rows).__name__}")
    if not isinstance(params, DetectorParams):
        raise ValueError(f"params must be a DetectorParams, got {type(params).__name__}")
    if not (isinstance(D, (int, float, np.integer, np.floating)) and not isinstance(D, bool)
            and math.isfinite(D) and D > 0):
        raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}")
    img = np.asarray(image)
    if img.shape != (camera.height, camera.width):
        raise ValueError(f"image must have shape (camera.height, camera.width) = "
                         f"({camera.height}, {camera.width}), got {img.shape}")
    if not np.issubdtype(img.dtype, np.floating):
        raise ValueError(f"image must hold grey levels in [0, 1] as floats, got dtype {img.dtype}")
    if not (0.0 <= rows.front and rows.center <= camera.height - 1):
        raise ValueError(f"rows must lie inside the image, 0 <= front < center <= {camera.height - 1} px, "
                         f"got front = {rows.front}, center = {rows.center}")
    return img.astype(np.float32, copy=False)


def _no_feature(edge_x: np.ndarray, status: str) -> PipelineView:
    """A view without midline, widths, depths or chi (NaN), as ``observe_pipeline`` gives for non-full views."""
    nan2 = _frozen(np.full(2, np.nan))
    return PipelineView(edge_x=_frozen(edge_x), eta1=nan2, eta2=nan2, rho=math.nan, rho_f=math.nan, z=nan2,
                        chi=nan2, status=status)


def _full_view(x_feat: np.ndarray, widths: np.ndarray, v_feat: np.ndarray, camera: Camera, D: float):
    """The full view from the edges ``x_feat[row, side]`` (normalized) and the widths (px) on the rows."""
    y_feat = (v_feat - camera.cv) / camera.fv
    eta1 = np.array([x_feat[CENTER].mean(), y_feat[CENTER]])
    eta2 = np.array([x_feat[FRONT].mean(), y_feat[FRONT]])
    rho, rho_f = float(widths[CENTER]), float(widths[FRONT])
    z = np.array([depth_from_width(rho, float(D), camera.fu), depth_from_width(rho_f, float(D), camera.fu)])
    return PipelineView(edge_x=_frozen(x_feat), eta1=_frozen(eta1), eta2=_frozen(eta2), rho=rho, rho_f=rho_f,
                        z=_frozen(z), chi=_frozen(line_feature(eta1, eta2)), status=FULL)


def detect(image, camera: Camera, rows: FeatureRows, D: float, params: DetectorParams | None = None,
           rng: np.random.Generator | None = None) -> Detection:
    """Find the pipe's boundaries in a grey image and read the feature on the feature rows.

    Parameters
    ----------
    image : ndarray (camera.height, camera.width), float
        Grey levels in [0, 1] (e.g. :func:`vs_lib.sensing.renderer.render`).
    camera : Camera
        Intrinsics (for the normalized coordinates and Eq. 6).
    rows : FeatureRows
        Centre and front rows, px.
    D : float
        Pipe diameter, m (> 0), for the depths of Eq. (6).
    params : DetectorParams, optional
        Default ``DetectorParams()``.
    rng : numpy.random.Generator, optional
        RANSAC sampling; default a generator seeded with ``params.seed``.

    Returns
    -------
    Detection
    """
    if params is None:
        params = DetectorParams()
    img = _check_inputs(image, camera, rows, D, params, rng)
    if rng is None:
        rng = np.random.default_rng(params.seed)
    H, W = img.shape
    half = 0.5 * H
    v_feat = np.array([rows.center, rows.front])                          # [CENTER, FRONT], px
    w_feat = (v_feat - half) / half
    bands = _band_rows(H, v_feat, params)
    prof = _profiles(img, bands, params)
    empty = _frozen(np.zeros((0, 2)))
    nan23 = np.full((2, 3), np.nan)

    def result(view, reason="", edges=(empty, empty), lines=nan23, curves=nan23, n_inl=np.zeros(2, dtype=int)):
        return Detection(view=view, reliable=not reason, reason=reason, edges_px=tuple(edges),
                         lines_px=_frozen(lines), curves_px=_frozen(curves), n_inliers=_frozen(n_inl, dtype=int))

    if prof is None:
        return result(_no_feature(np.full((2, 2), np.nan), NONE), NO_PIPE)
    grad = np.zeros_like(prof)
    grad[:, 1:-1] = 0.5 * (prof[:, 2:] - prof[:, :-2])

    # 1. Fit each boundary; read it on the feature rows.
    fits, edges = [None, None], [empty, empty]
    curves, lines = nan23.copy(), nan23.copy()
    u_feat = np.full((2, 2), np.nan)                                      # [row, side], px
    n_inl = np.zeros(2, dtype=int)
    near_ok = np.zeros(2, dtype=bool)
    for side, sign in ((LEFT, 1.0), (RIGHT, -1.0)):
        u, v, band, strength = _candidates(sign * grad, bands, params)
        fit = _fit_boundary(u, (v - half) / half, band, strength, params, rng) if u.size else None
        if fit is None:
            continue
        c, inl = fit
        fits[side] = c
        edges[side] = _frozen(np.stack([u[inl], v[inl]], axis=1))
        n_inl[side] = int(inl.sum())
        near_ok[side] = min(int(np.sum(np.abs(v[inl] - vf) <= params.near_row_px)) for vf in v_feat) \
            >= params.min_inliers_near_row
        curves[side] = _poly_in_v(c, half)
        u_feat[:, side] = _design(w_feat) @ c
        l = np.cross([u_feat[CENTER, side], v_feat[CENTER], 1.0], [u_feat[FRONT, side], v_feat[FRONT], 1.0])
        lines[side] = l / math.hypot(l[0], l[1])
    fitted = dict(edges=edges, lines=lines, curves=curves, n_inl=n_inl)
    nothing = _no_feature(np.full((2, 2), np.nan), NONE)
    x_feat = (u_feat - camera.cu) / camera.fu
    inside = (u_feat >= 0.0) & (u_feat <= W)

    # 2. Which boundaries are found.
    found = (n_inl >= params.min_inliers) & near_ok
    if not found.any():
        return result(nothing, NO_PIPE if n_inl.max() < params.min_inliers else FEW_INLIERS, **fitted)
    if not found.all():
        # One boundary: the pipe may run out of the image on its bright side.
        side = int(np.flatnonzero(found)[0])
        room = (W - u_feat[:, side]) if side == LEFT else u_feat[:, side]   # px from the edge to the border
        if (n_inl[1 - side] < params.min_inliers // 2 and inside[:, side].all()
                and np.all(room < params.max_width_px) and _bright_to_border(prof, bands, fits[side], half, side)):
            edge_x = np.full((2, 2), np.nan)
            edge_x[:, side] = x_feat[:, side]
            return result(_no_feature(edge_x, PARTIAL), **fitted)
        return result(nothing, FEW_INLIERS, **fitted)

    # 3. Both boundaries: parallel enough, plausible widths.
    w_mid = float(np.mean(w_feat))
    slopes = [(fits[s][1] + 2.0 * fits[s][2] * w_mid) / half for s in (LEFT, RIGHT)]   # du/dv
    if abs(math.degrees(math.atan(slopes[LEFT]) - math.atan(slopes[RIGHT]))) > params.max_angle_deg:
        return result(nothing, NOT_PARALLEL, **fitted)
    widths = u_feat[:, RIGHT] - u_feat[:, LEFT]                            # [CENTER, FRONT], px
    if not (np.all(widths >= params.min_width_px) and np.all(widths <= params.max_width_px)
            and widths.max() <= params.max_width_ratio * widths.min()):
        return result(nothing, BAD_WIDTH, **fitted)
    if not inside.all():
        return result(_no_feature(np.where(inside, x_feat, np.nan), PARTIAL), **fitted)
    return result(_full_view(x_feat, widths, v_feat, camera, D), **fitted)


def _bright_to_border(prof: np.ndarray, bands: np.ndarray, c: np.ndarray, half: float, side: int) -> bool:
    """Whether the image stays pipe-bright from a lone boundary to the border on its bright side.

    On each band, compares the mean grey level of a strip of ``STRIP_PX``
    at the border (bright side) with strips just inside (bright) and just
    outside (dark) the boundary; true when, over the bands, the median border
    level is nearer the bright level than the dark one. A pipe whose second
    edge is inside the image but was missed fails: its border strip is ground.
    """
    W = prof.shape[1]
    u = np.rint(_design((bands - half) / half) @ c).astype(int)
    sign = 1 if side == LEFT else -1
    gap, n = STRIP_GAP_PX, STRIP_PX
    lev = []
    for k, uk in enumerate(u):
        bright = (uk + sign * gap, uk + sign * (gap + n))
        dark = (uk - sign * gap, uk - sign * (gap + n))
        border = (W - n, W) if side == LEFT else (0, n)
        spans = [tuple(sorted(sp)) for sp in (bright, dark)] + [border]
        if any(lo < 0 or hi > W for lo, hi in spans):
            continue
        lev.append([float(prof[k, lo:hi].mean()) for lo, hi in spans])
    if not lev:
        return False
    b, d, e = np.median(np.array(lev), axis=0)
    return bool(b > d and e - d > 0.5 * (b - d))


def _poly_in_v(c: np.ndarray, half: float) -> np.ndarray:
    """Coefficients ``(k2, k1, k0)`` in ``v`` of ``u = c0 + c1 w + c2 w^2`` with ``w = (v - half) / half``."""
    c0, c1, c2 = c
    k2 = c2 / half**2
    k1 = c1 / half - 2.0 * c2 / half
    k0 = c0 - c1 + c2
    return np.array([k2, k1, k0])
