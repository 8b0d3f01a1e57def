"""Synthetic grey images of the pipe seen by the downward camera (numpy only).

Every pixel centre ``(u, v)`` (integer coordinates) casts the camera ray
``(x, y, 1)`` with ``x = (u - cu)/fu``, ``y = (v - cv)/fv`` (camera frame C,
OpenCV axes, Eq. 4); its parameter along that ray is the camera depth ``Z``.
The ray meets

* the pipe: a union of finite cylinders of diameter ``D`` around the straight
  axis pieces of :meth:`vs_lib.world.pipeline.Pipeline.pieces` near the station
  ``s_hint``. Runs of collinear pieces (the straights) are merged into one
  piece; neighbouring pieces are cut by the plane that bisects the angle
  between their axes (a mitre joint), so the union has neither gaps nor
  overlaps at the bends. The pipe is shaded with Lambert's law under one
  distant light plus an ambient term, so it looks round;
* the ground: the horizontal plane at
  :meth:`~vs_lib.world.pipeline.Pipeline.ground_height` under the body, textured
  with a tileable procedural grey pattern looked up by the world ``(x, y)``
  of the hit (nearest texel).

The nearest hit wins; rays that hit neither (above the horizon) see a uniform
sky. The clean image is then degraded, in this order: motion blur (a box
filter along the image rows or columns), rolling bars (a horizontal
brightness band that moves down the image with time), Gaussian noise,
salt-and-pepper impulses and lost rows (an analog link drops a line and the
receiver repeats the previous one or shows black). All random draws come
from the ``numpy.random.Generator`` passed in.

Speed: everything is vectorized over pixels in float32. The camera's pixel
grid and the textures are cached; each cylinder piece is intersected only
inside the image box its bounding box projects to, with dot products
``r . w = x w_x + y w_y + w_z`` formed by broadcasting one image row and one
image column. See ``benchmarks/render_speed.py``.

Simplifications: the ground is one horizontal plane per frame (on a slope the
pipe ahead floats a little above it and the pipe behind sinks a little into
it); no shadows, no lens distortion, no anti-aliasing (one sample per pixel
centre); pieces whose infinite cylinder contains the camera centre are not
drawn (only possible far along a slope, outside the view).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from scipy.ndimage import uniform_filter1d

from vs_lib import validation as check
from vs_lib.model.camera import Camera
from vs_lib.world.pipeline import Pipeline

#: Side of the square texture array, texels (a power of two, so wrapping is a bit mask).
TEXTURE_SIZE = 2048
#: Texels per ``texture_scale``: the texel size is ``texture_scale / TEXELS_PER_SCALE`` m.
TEXELS_PER_SCALE = 16
#: Weight of the coarse octave (4x the texture scale) in the ground texture.
COARSE_OCTAVE_WEIGHT = 0.6
#: Grey level of rays that hit neither the pipe nor the ground.
SKY_LEVEL = 0.9
#: Arc-length window of pieces around ``s_hint``, in pipe diameters: behind, ahead
#: (-3 m, +5 m at ``D = 1.5`` m). It is widened to ``1 m + 1.5 h`` either way for a
#: camera ``h`` m above the ground (the footprint of an 86 deg camera, with a margin
#: for tilt; as in :func:`vs_lib.sim.runner.run`).
WINDOW_BACK_D, WINDOW_AHEAD_D = 2.0, 10.0 / 3.0
WINDOW_BASE_M, WINDOW_PER_HEIGHT = 1.0, 1.5
#: Largest angle between consecutive pieces that are merged into one, rad.
MERGE_ANGLE = 1e-5
#: Nearest camera depth of a piece's bounding box for which its image box is used, m;
#: a piece reaching closer is intersected over the whole image.
NEAR_DEPTH = 1e-3
#: Motion-blur directions.
HORIZONTAL, VERTICAL = "horizontal", "vertical"
#: What replaces a lost row.
LOST_PREVIOUS, LOST_BLACK = "previous", "black"
#: Largest motion-blur length, px.
MAX_BLUR_PX = 64
#: Tolerance on the norm of ``light_dir``.
UNIT_TOL = 1e-6


def _unit(v) -> tuple:
    v = np.asarray(v, dtype=float)
    return tuple(float(c) for c in v / np.linalg.norm(v))


@dataclasses.dataclass(frozen=True)
class RenderParams:
    """Appearance of the scene and degradations of the image.

    Grey levels are on a 0 (black) .. 1 (white) scale.

    Attributes
    ----------
    texture_seed : int
        Seed of the procedural ground texture (>= 0); the same seed gives the
        same ground.
    texture_scale : float
        Size of the finest blobs of the ground texture, m, in [0.01, 10]
        (a coarser octave at 4x this size is added).
    texture_contrast : float
        Relative brightness variation of the ground texture, in [0, 1]: the
        ground's albedo is ``ground_albedo (1 + texture_contrast tau)`` with
        ``tau`` in [-1, 1].
    ground_albedo : float
        Mean reflectance of the ground, in [0, 1].
    pipe_albedo : float
        Reflectance of the pipe's surface, in [0, 1].
    ambient : float
        Share of the light that comes from everywhere (no shading), in [0, 1];
        the remaining ``1 - ambient`` comes from ``light_dir``.
    light_dir : tuple of 3 float
        Unit vector (norm within 1e-6 of 1) in the world frame W pointing
        towards the distant light; its z component must be > 0 (light from
        above). The pipe's Lambertian shade is
        ``pipe_albedo (ambient + (1 - ambient) max(0, n . light_dir))`` with
        ``n`` the surface normal; the ground's uses ``n = e_z``.
    motion_blur_px : int
        Length of the box filter of the motion blur, px, in [0, 64]
        (0 or 1 = off).
    motion_blur_dir : str
        Direction of the blur: ``"horizontal"`` (along the rows) or
        ``"vertical"`` (along the columns).
    noise_std : float
        Standard deviation of the additive Gaussian noise, grey levels,
        in [0, 1].
    salt_pepper_prob : float
        Probability that a pixel is replaced by white or black (equally
        likely), in [0, 1].
    row_loss_prob : float
        Probability that an image row is lost, in [0, 1].
    row_loss_fill : str
        What replaces a lost row: ``"previous"`` (the last received row,
        black if there is none) or ``"black"``.
    bar_amplitude : float
        Amplitude of the rolling bars, in [0, 1): the grey level is multiplied
        by ``1 + bar_amplitude sin(2 pi (v - bar_speed_px_s t) / bar_period_px)``.
    bar_period_px : float
        Vertical period of the rolling bars, px (> 0).
    bar_speed_px_s : float
        Speed at which the bars roll down the image, px/s (any finite value;
        negative rolls up).
    """

    texture_seed: int = 0
    texture_scale: float = 0.3
    texture_contrast: float = 0.3
    ground_albedo: float = 0.25
    pipe_albedo: float = 0.85
    ambient: float = 0.45
    light_dir: tuple = _unit((0.3, -0.2, 0.93))
    motion_blur_px: int = 0
    motion_blur_dir: str = HORIZONTAL
    noise_std: float = 0.0
    salt_pepper_prob: float = 0.0
    row_loss_prob: float = 0.0
    row_loss_fill: str = LOST_PREVIOUS
    bar_amplitude: float = 0.0
    bar_period_px: float = 160.0
    bar_speed_px_s: float = 60.0

    def __post_init__(self):
        name = type(self).__name__
        object.__setattr__(self, "texture_seed", check.integer(name, "texture_seed", self.texture_seed, low=0))

        def real(field, lo, hi, lo_open=False, hi_open=False, unit=""):
            object.__setattr__(self, field, check.real(name, field, getattr(self, field), low=lo, high=hi,
                                                       low_open=lo_open, high_open=hi_open, unit=unit))

        real("texture_scale", 0.01, 10.0, unit="m")
        for field in ("texture_contrast", "ground_albedo", "pipe_albedo", "ambient", "noise_std",
                      "salt_pepper_prob", "row_loss_prob"):
            real(field, 0.0, 1.0)
        real("bar_amplitude", 0.0, 1.0, hi_open=True)
        real("bar_period_px", 0.0, math.inf, lo_open=True, hi_open=True, unit="px")
        real("bar_speed_px_s", -math.inf, math.inf, lo_open=True, hi_open=True, unit="px/s")
        object.__setattr__(self, "motion_blur_px", check.integer(name, "motion_blur_px", self.motion_blur_px,
                                                                low=0, high=MAX_BLUR_PX, unit="px"))
        if self.motion_blur_dir not in (HORIZONTAL, VERTICAL):
            raise ValueError(f"{name}.motion_blur_dir must be {HORIZONTAL!r} or {VERTICAL!r}, "
                             f"got {self.motion_blur_dir!r}")
        if self.row_loss_fill not in (LOST_PREVIOUS, LOST_BLACK):
            raise ValueError(f"{name}.row_loss_fill must be {LOST_PREVIOUS!r} or {LOST_BLACK!r}, "
                             f"got {self.row_loss_fill!r}")
        try:
            light = np.array(self.light_dir, dtype=float)
        except (TypeError, ValueError):
            light = np.full(1, np.nan)
        if light.shape != (3,) or not np.all(np.isfinite(light)) or abs(np.linalg.norm(light) - 1.0) > UNIT_TOL \
                or light[2] <= 0:
            raise ValueError(f"{name}.light_dir must be a unit 3-vector (norm 1 within {UNIT_TOL:g}) with "
                             f"z > 0 (light from above), got {self.light_dir!r}")
        object.__setattr__(self, "light_dir", tuple(float(c) for c in light))

    @classmethod
    def clean(cls, texture_seed: int = 0) -> "RenderParams":
        """Noise-free image: textured ground, shaded pipe, no degradation."""
        return cls(texture_seed=texture_seed)

    @classmethod
    def analog(cls, texture_seed: int = 0) -> "RenderParams":
        """The degraded analog video link of a micro FPV camera.

        Lower contrast and some motion blur, visible sensor noise (std 0.04),
        sparse impulses (0.1 % of the pixels), 2 % of the rows lost and
        repeated, and rolling bars of 12 % amplitude.
        """
        return cls(texture_seed=texture_seed, texture_contrast=0.3, ground_albedo=0.3, pipe_albedo=0.8,
                   ambient=0.5, motion_blur_px=3, motion_blur_dir=HORIZONTAL, noise_std=0.04,
                   salt_pepper_prob=0.001, row_loss_prob=0.02, row_loss_fill=LOST_PREVIOUS,
                   bar_amplitude=0.12, bar_period_px=180.0, bar_speed_px_s=90.0)


# --------------------------------------------------------------------- caches
@functools.lru_cache(maxsize=8)
def _pixel_grid(camera: Camera):
    """Normalized ``x`` (W,), ``y`` (H,) of the pixel centres and ``|r|^2 = 1 + x^2 + y^2`` (H, W), float32."""
    x = ((np.arange(camera.width) - camera.cu) / camera.fu).astype(np.float32)
    y = ((np.arange(camera.height) - camera.cv) / camera.fv).astype(np.float32)
    r2 = (1.0 + x[None, :] ** 2 + y[:, None] ** 2).astype(np.float32)
    for a in (x, y, r2):
        a.setflags(write=False)
    return x, y, r2


@functools.lru_cache(maxsize=2)
def _texture_pattern(seed: int) -> np.ndarray:
    """Tileable pattern ``tau`` (TEXTURE_SIZE, TEXTURE_SIZE) in [-1, 1], float32.

    White noise low-pass filtered in the Fourier domain (so it wraps
    seamlessly): Gaussian blobs of ``TEXELS_PER_SCALE`` texels plus a coarser
    octave four times larger.
    """
    rng = np.random.default_rng(seed)
    n = TEXTURE_SIZE
    white = np.fft.rfft2(rng.standard_normal((n, n)))
    k = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.rfftfreq(n)[None, :] ** 2   # (cycles/texel)^2
    pattern = np.zeros((n, n))
    for weight, sigma in ((1.0, TEXELS_PER_SCALE / 2.0), (COARSE_OCTAVE_WEIGHT, 2.0 * TEXELS_PER_SCALE)):
        octave = np.fft.irfft2(white * np.exp(-2.0 * (math.pi * sigma) ** 2 * k), s=(n, n))
        pattern += weight * octave / octave.std()
    pattern /= np.abs(pattern).max()
    out = pattern.astype(np.float32)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=4)
def _ground_texture(seed: int, albedo: float, contrast: float, shade: float) -> np.ndarray:
    """Shaded ground grey level per texel, flattened (TEXTURE_SIZE**2,), float32.

    ``albedo (1 + contrast tau) shade`` with ``tau`` the pattern of ``seed`` and
    ``shade`` the Lambertian factor of a horizontal surface.
    """
    tex = albedo * shade * (1.0 + contrast * _texture_pattern(seed))
    out = np.clip(tex, 0.0, 1.0).astype(np.float32).ravel()
    out.setflags(write=False)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class _Pieces:
    """Merged axis pieces of a pipeline with their mitre planes (world frame)."""

    a: np.ndarray        # (P, 3) start points, m
    d: np.ndarray        # (P, 3) unit directions
    length: np.ndarray   # (P,) lengths, m
    s0: np.ndarray       # (P,) arc length at the start, m
    m0: np.ndarray       # (P, 3) unit normal of the start plane (m0 . d > 0)
    m1: np.ndarray       # (P, 3) unit normal of the end plane (m1 . d > 0)


@functools.lru_cache(maxsize=4)
def _pipe_pieces(pipeline: Pipeline, max_piece_length: float | None) -> _Pieces:
    """The pipeline's axis pieces with collinear runs merged and mitre planes at the joints (cached)."""
    a, b = pipeline.pieces() if max_piece_length is None else pipeline.pieces(max_piece_length)
    seg = b - a
    lengths = np.linalg.norm(seg, axis=1)
    dirs = seg / lengths[:, None]
    s_start = np.concatenate([[0.0], np.cumsum(lengths)])
    # Merge runs of collinear pieces (the straights).
    starts = [0]
    for i in range(1, len(a)):
        if float(dirs[starts[-1]] @ dirs[i]) < math.cos(MERGE_ANGLE):
            starts.append(i)
    ends = starts[1:] + [len(a)]
    A = a[starts]
    B = b[[e - 1 for e in ends]]
    seg = B - A
    length = np.linalg.norm(seg, axis=1)
    d = seg / length[:, None]
    # Mitre planes: bisectors between neighbouring pieces; plain caps at the ends.
    bis = d[:-1] + d[1:]
    bis /= np.linalg.norm(bis, axis=1)[:, None]
    m0 = np.vstack([d[:1], bis])
    m1 = np.vstack([bis, d[-1:]])
    return _Pieces(a=A, d=d, length=length, s0=s_start[starts], m0=m0, m1=m1)


# ------------------------------------------------------------------ rendering
def _check_pose(p_WB, R_WB):
    p = check.finite_array("", "p_WB", p_WB, (3,), what="a body position in m")
    R = np.asarray(R_WB, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) \
            or np.linalg.det(R) < 0:
        raise ValueError("R_WB must be a rotation matrix (3, 3) (orthonormal within 1e-6, det +1)")
    return p, R


def _window(pieces: _Pieces, s_hint: float, D: float, height: float):
    """Indices ``(lo, hi)`` of the merged pieces that overlap the window around ``s_hint``, and its ends, m."""
    reach = WINDOW_BASE_M + WINDOW_PER_HEIGHT * max(height, 0.0)
    s_lo = s_hint - max(WINDOW_BACK_D * D, reach)
    s_hi = s_hint + max(WINDOW_AHEAD_D * D, reach)
    s_end = pieces.s0 + pieces.length
    lo = int(np.searchsorted(s_end, s_lo, side="right"))
    hi = int(np.searchsorted(pieces.s0, s_hi, side="left"))
    return lo, hi, s_lo, s_hi


def _image_boxes(corners_C: np.ndarray, camera: Camera) -> np.ndarray:
    """Pixel boxes ``(u0, u1, v0, v1)`` (P, 4), half-open, holding the projections of camera-frame points.

    ``corners_C`` (P, K, 3) are K points of each of P pieces. A piece entirely
    behind the camera gets an empty box; one that reaches closer than
    ``NEAR_DEPTH`` gets the whole image.
    """
    Z = corners_C[..., 2]
    near = np.any(Z <= NEAR_DEPTH, axis=1)
    behind = np.all(Z <= NEAR_DEPTH, axis=1)
    Zs = np.where(Z > NEAR_DEPTH, Z, 1.0)
    u = camera.fu * corners_C[..., 0] / Zs + camera.cu
    v = camera.fv * corners_C[..., 1] / Zs + camera.cv
    big = 1e6   # clamp far outside the image before converting to int
    boxes = np.stack([np.floor(np.clip(u.min(axis=1), -big, big)) - 1,
                      np.ceil(np.clip(u.max(axis=1), -big, big)) + 2,
                      np.floor(np.clip(v.min(axis=1), -big, big)) - 1,
                      np.ceil(np.clip(v.max(axis=1), -big, big)) + 2], axis=1)
    boxes[near] = (0, camera.width, 0, camera.height)
    boxes[behind] = 0
    boxes[:, 0:2] = np.clip(boxes[:, 0:2], 0, camera.width)
    boxes[:, 2:4] = np.clip(boxes[:, 2:4], 0, camera.height)
    return boxes.astype(int)


def _draw_pipe(img, zbuf, camera, p_WC, R_WC, pipeline, s_hint, params, height, max_piece_length):
    """Ray-cast the pipe pieces near ``s_hint`` into ``img`` where they are nearer than ``zbuf``."""
    pieces = _pipe_pieces(pipeline, max_piece_length)
    lo, hi, s_lo, s_hi = _window(pieces, s_hint, pipeline.D, height)
    if hi <= lo:
        return
    sl = slice(lo, hi)
    R = 0.5 * pipeline.D
    # Trim the pieces to the window (plain caps where a piece is cut).
    t0 = np.maximum(0.0, s_lo - pieces.s0[sl])
    t1 = np.minimum(pieces.length[sl], s_hi - pieces.s0[sl])
    d_W = pieces.d[sl]
    m0_W = np.where((t0 == 0.0)[:, None], pieces.m0[sl], d_W)
    m1_W = np.where((t1 == pieces.length[sl])[:, None], pieces.m1[sl], d_W)
    # Camera-frame geometry: row vectors times R_WC maps W -> C.
    A = (pieces.a[sl] + t0[:, None] * d_W - p_WC) @ R_WC
    B = (pieces.a[sl] + t1[:, None] * d_W - p_WC) @ R_WC
    d, m0, m1 = d_W @ R_WC, m0_W @ R_WC, m1_W @ R_WC
    Ad = np.einsum("ij,ij->i", A, d)
    c = np.einsum("ij,ij->i", A, A) - Ad**2 - R * R   # squared distance of the camera from the axis - R^2
    # Image boxes of the pieces' bounding boxes, lengthened by the mitre overhang.
    helper = np.where((np.abs(d[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(d, e1)
    over0 = R * np.tan(np.arccos(np.clip(np.einsum("ij,ij->i", m0, d), -1.0, 1.0))) + 1e-6
    over1 = R * np.tan(np.arccos(np.clip(np.einsum("ij,ij->i", m1, d), -1.0, 1.0))) + 1e-6
    ends = np.stack([A - over0[:, None] * d, B + over1[:, None] * d], axis=1)            # (P, 2, 3)
    signs = np.array([(-1, -1), (-1, 1), (1, -1), (1, 1)], dtype=float)                # (4, 2)
    offs = R * (signs[:, 0, None, None] * e1[None] + signs[:, 1, None, None] * e2[None])  # (4, P, 3)
    corners = (ends[:, :, None, :] + offs.transpose(1, 0, 2)[:, None, :, :]).reshape(len(A), 8, 3)
    boxes = _image_boxes(corners, camera)
    drawn = np.flatnonzero((c > 0.0) & (t1 > t0) & (boxes[:, 1] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 2]))
    if drawn.size == 0:
        return
    x, y, r2 = _pixel_grid(camera)
    L_C = np.array(params.light_dir) @ R_WC
    albedo, amb = params.pipe_albedo, params.ambient
    for i in drawn:
        u0, u1, v0, v1 = boxes[i]
        X = x[None, u0:u1]
        Y = y[v0:v1, None]

        def ray_dot(w):
            """``r . w`` over the box for the rays ``r = (x, y, 1)``."""
            return X * float(w[0]) + (Y * float(w[1]) + float(w[2]))

        Ai, di, ci, Adi = A[i], d[i], float(c[i]), float(Ad[i])
        rd = ray_dot(di)
        a2 = r2[v0:v1, u0:u1] - rd * rd
        b = Adi * rd - ray_dot(Ai)
        disc = b * b - a2 * ci
        hit = disc > 0.0
        if not hit.any():
            continue
        sq = np.sqrt(np.maximum(disc, 0.0))
        np.maximum(a2, 1e-12, out=a2)
        t = (-b - sq) / a2
        zsub = zbuf[v0:v1, u0:u1]
        hit &= (t > 0.0) & (t < zsub)
        hit &= t * ray_dot(m0[i]) >= float(Ai @ m0[i])
        hit &= t * ray_dot(m1[i]) <= float(B[i] @ m1[i])
        if not hit.any():
            continue
        axial = t * rd - Adi
        ndotl = (t * ray_dot(L_C) - float(Ai @ L_C) - axial * float(di @ L_C)) * (1.0 / R)
        shade = albedo * (amb + (1.0 - amb) * np.clip(ndotl, 0.0, 1.0))
        np.copyto(img[v0:v1, u0:u1], shade, where=hit)
        np.copyto(zsub, t, where=hit)


def _draw_ground(camera, p_WC, R_WC, ground_z, params):
    """Grey level and camera depth (H, W) of the textured ground plane ``z = ground_z`` (sky where missed)."""
    x, y, _ = _pixel_grid(camera)
    X, Y = x[None, :], y[:, None]

    def ray_dot(w):
        return X * float(w[0]) + (Y * float(w[1]) + float(w[2]))

    up_C = R_WC[2]                                # world e_z in C (row 2 of R_WC = R_WC^T e_z)
    rn = ray_dot(up_C)                            # (H, W): r . e_z
    dz = float(ground_z - p_WC[2])                # < 0 for a camera above the ground
    with np.errstate(divide="ignore", invalid="ignore"):
        t = dz / rn
    seen = (t > 0.0) & np.isfinite(t)
    t = np.where(seen, t, np.float32(np.inf))
    inv_texel = TEXELS_PER_SCALE / params.texture_scale
    offset = float(TEXTURE_SIZE * 4096)           # keeps the index positive before truncation
    tt = np.where(seen, t, np.float32(0.0)) * np.float32(inv_texel)
    ix = (tt * ray_dot(R_WC[0]) + (float(p_WC[0]) * inv_texel + offset)).astype(np.int32)
    iy = (tt * ray_dot(R_WC[1]) + (float(p_WC[1]) * inv_texel + offset)).astype(np.int32)
    mask = TEXTURE_SIZE - 1
    ix &= mask
    iy &= mask
    iy *= TEXTURE_SIZE
    iy += ix
    shade = params.ambient + (1.0 - params.ambient) * params.light_dir[2]
    texture = _ground_texture(params.texture_seed, params.ground_albedo, params.texture_contrast, shade)
    img = texture[iy]
    if not seen.all():
        img[~seen] = SKY_LEVEL
    return img, t


def _degrade(img, params: RenderParams, rng: np.random.Generator, t: float) -> np.ndarray:
    """Apply blur, rolling bars, noise, impulses and lost rows (in place where possible)."""
    H, W = img.shape
    if params.motion_blur_px > 1:
        axis = 1 if params.motion_blur_dir == HORIZONTAL else 0
        img = uniform_filter1d(img, params.motion_blur_px, axis=axis, mode="nearest")
    if params.bar_amplitude > 0.0:
        v = np.arange(H, dtype=np.float64)
        gain = 1.0 + params.bar_amplitude * np.sin(2.0 * math.pi * (v - params.bar_speed_px_s * t)
                                                   / params.bar_period_px)
        img *= gain.astype(np.float32)[:, None]
    if params.noise_std > 0.0:
        img += rng.standard_normal((H, W), dtype=np.float32) * np.float32(params.noise_std)
    if params.salt_pepper_prob > 0.0:
        u = rng.random((H, W), dtype=np.float32)
        p = np.float32(params.salt_pepper_prob)
        img[u < p] = 0.0
        img[u < 0.5 * p] = 1.0
    np.clip(img, 0.0, 1.0, out=img)
    if params.row_loss_prob > 0.0:
        lost = rng.random(H) < params.row_loss_prob
        if lost.any():
            if params.row_loss_fill == LOST_BLACK:
                img[lost] = 0.0
            else:
                src = np.maximum.accumulate(np.where(lost, -1, np.arange(H)))
                black = src < 0
                img = img[np.maximum(src, 0)]
                img[black] = 0.0
    return img


def render(camera: Camera, p_WB, R_WB, pipeline: Pipeline, s_hint: float, params: RenderParams,
           rng: np.random.Generator | None = None, t: float = 0.0, *,
           max_piece_length: float | None = None) -> np.ndarray:
    """Grey image of the pipe and the ground seen by the onboard camera.

    Parameters
    ----------
    camera : Camera
        Intrinsics and mounting (``R_BC``, ``t_BC``).
    p_WB : array_like (3,)
        Body position in W, m.
    R_WB : array_like (3, 3)
        Body attitude (body-to-world rotation).
    pipeline : Pipeline
        The pipe (its pieces near ``s_hint`` are drawn) and the terrain.
    s_hint : float
        Arc length of the pipe station under the vehicle, m (e.g. from
        :meth:`~vs_lib.world.pipeline.Pipeline.nearest`); selects the pieces and the
        ground height.
    params : RenderParams
        Appearance and degradations.
    rng : numpy.random.Generator, optional
        Source of all random draws (noise, impulses, lost rows); required when
        ``params`` asks for any of them.
    t : float
        Time of the frame, s (moves the rolling bars).
    max_piece_length : float, optional
        Length of the straight axis pieces, m (> 0), passed to
        :meth:`~vs_lib.world.pipeline.Pipeline.pieces`; default that method's
        default, the pieces the simulator's exact views use. A tight bend
        seen from close by (``Pipeline.cf_bend`` with the small camera) shows
        the kinks between 0.25 m pieces; pass e.g. 0.02 m there (and compute
        the exact view with the same pieces).

    Returns
    -------
    ndarray (camera.height, camera.width), float32
        Grey levels in [0, 1]; row ``v`` from the image top, column ``u`` from
        the left, sampled at the pixel centres ``(u, v)``.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a vs_lib.model.camera.Camera, got {type(camera).__name__}")
    if not isinstance(pipeline, Pipeline):
        raise ValueError(f"pipeline must be a vs_lib.world.pipeline.Pipeline, got {type(pipeline).__name__}")
    if not isinstance(params, RenderParams):
        raise ValueError(f"params must be a RenderParams, got {type(params).__name__}")
    s_hint = float(s_hint)
    if not (math.isfinite(s_hint) and 0.0 <= s_hint <= pipeline.length):
        raise ValueError(f"s_hint must be an arc length in [0, {pipeline.length:g}] m, got {s_hint}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"t must be a finite time in s, got {t}")
    if max_piece_length is not None:
        max_piece_length = float(max_piece_length)
        if not (math.isfinite(max_piece_length) and max_piece_length > 0):
            raise ValueError(f"max_piece_length must be None or a length > 0 m, got {max_piece_length}")
    random = params.noise_std > 0 or params.salt_pepper_prob > 0 or params.row_loss_prob > 0
    if random and not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator when params has noise, impulses or lost rows, "
                         f"got {type(rng).__name__}")
    p_WB, R_WB = _check_pose(p_WB, R_WB)
    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)
    ground_z = float(pipeline.ground_height(p_WB[:2], s_hint))
    img, zbuf = _draw_ground(camera, p_WC, R_WC, ground_z, params)
    _draw_pipe(img, zbuf, camera, p_WC, R_WC, pipeline, s_hint, params, float(p_WC[2] - ground_z),
               max_piece_length)
    return _degrade(img, params, rng, t)
