"""A 3D pipeline track: the pipe's centreline built from segments, resting on the terrain.

The track is a chain of :class:`Segment` s. Each segment has a length (arc length
of the pipe axis, m), a heading change ``turn_deg`` spread uniformly over its
length (constant curvature in heading per metre of arc; + = left, CCW seen from
above) and a slope ``slope_deg`` (+ = uphill: the axis climbs at that angle).

Centreline
----------
Along the arc length ``s`` the unit tangent is

    t(s) = (c(s) cos psi(s), c(s) sin psi(s), g(s)),   c = sqrt(1 - g^2),

with the heading ``psi(s)`` (rad, from +x_W, CCW seen from above) piecewise
linear in ``s`` (continuous: the tangent never jumps in heading) and the
gradient ``g(s) = sin(slope)`` piecewise constant per segment, except that a
step of slope between two segments is spread linearly over ``slope_blend`` m
centred on their joint (each half at most half of the adjacent segment). The
linear ramp of ``g`` is symmetric about the joint, so it climbs exactly as much
as the sharp step would: the height change between segment midpoints, and over
the whole track, is exactly ``sum L_i sin(slope_i)``. Right at a joint the
rounded axis differs from the sharp corner by ``h (g_next - g_prev) / 4``
(``h`` the half ramp, e.g. 3.5 cm for 1 m and 0 -> 8 deg); with
``slope_blend = 0`` the tangent jumps at slope changes and joint heights are
exact. The axis ``p(s) = p(0) + int_0^s t`` is integrated exactly (5-point
Gauss-Legendre between all break points, where ``t`` is analytic), sampled
every ``ds`` m or a little less, and interpolated between samples with cubic
Hermite polynomials through the sampled points and exact tangents (error of
order ``ds^4 kappa^3``, far below a micrometre here). These numerics, and the
nearest-point search, are in :mod:`vs_lib.world.centreline`.

Terrain
-------
The pipe rests on the terrain: its axis is ``D/2`` (vertically) above the
ground, and the terrain follows the pipe's profile. The terrain height under a
horizontal point ``(x, y)`` is

    h(x, y) = z_axis(s*) - D/2,   s* = argmin_s |(x, y) - xy_axis(s)|,

the profile height at the horizontally nearest centreline point: flat across
the pipe, continued flat beyond its two ends. Far from the pipe, on the inner
side of a bend beyond its radius, the nearest point can jump (the terrain has a
step there). A track that bends tighter than ``D/2`` (the pipe's surface would
fold) or whose pipe comes back within ``D`` of itself in plan view (its
footprints would overlap) is refused: :func:`vs_lib.world.track_checks.check_track`.
The vertical ``D/2`` is a simplification: on a slope ``sigma`` a cylinder lying
on the ground would sit ``D / (2 cos sigma)`` above it (0.7 cm more at 8 deg for
``D = 1.5`` m).

Conventions: world frame W with z up; headings from +x_W counter-clockwise seen
from above, deg in the API (``turn_deg``, ``heading_deg``), rad inside and in
the returns of :meth:`Pipeline.heading_at` and :meth:`Pipeline.slope_at`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from vs_lib import validation as check
from vs_lib.model.geometry import rotation_wb
from vs_lib.world import centreline, track_checks

#: Largest |slope_deg| of a segment, deg (exclusive): the axis must stay closer
#: to horizontal than vertical so that its heading is defined.
MAX_SLOPE_DEG = 45.0
#: Largest |turn_deg| of a single segment, deg (inclusive).
MAX_TURN_DEG = 360.0
#: Largest sample spacing ``ds`` of the centreline, m.
MAX_DS = 1.0

#: Collision reasons returned by :meth:`Pipeline.collision` (defined beside the test, in centreline).
BELOW_PIPE_TOP, BELOW_GROUND = centreline.BELOW_PIPE_TOP, centreline.BELOW_GROUND

#: Half-width (m) of the arc-length window searched around ``s_hint`` by
#: :meth:`Pipeline.nearest`, before adding the pipe diameter.
NEAREST_WINDOW = 2.0


@dataclasses.dataclass(frozen=True)
class Segment:
    """One stretch of the pipe: constant curvature in heading, constant slope.

    Attributes
    ----------
    length : float
        Arc length of the pipe axis over the segment, m (> 0).
    turn_deg : float
        Heading change over the segment, deg, |turn_deg| <= 360; + = left
        (counter-clockwise seen from above), spread uniformly over the arc
        length (constant heading rate ``turn_deg / length`` deg/m). The
        :class:`Pipeline` refuses a bend of radius below ``D/2`` or a loop.
    slope_deg : float
        Angle of the axis above the horizontal, deg, |slope_deg| < 45;
        + = uphill in the direction of travel (the axis climbs
        ``length sin(slope)`` m over the segment).
    """

    length: float
    turn_deg: float = 0.0
    slope_deg: float = 0.0

    def __post_init__(self):
        length = check.positive("Segment", "length", self.length, unit="m")
        turn = check.real("Segment", "turn_deg", self.turn_deg, low=-MAX_TURN_DEG, high=MAX_TURN_DEG, unit="deg")
        slope = check.real("Segment", "slope_deg", self.slope_deg, low=-MAX_SLOPE_DEG, high=MAX_SLOPE_DEG,
                           low_open=True, high_open=True, unit="deg")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "turn_deg", turn)
        object.__setattr__(self, "slope_deg", slope)


@dataclasses.dataclass(frozen=True, eq=False)
class Pipeline:
    """A pipe of diameter ``D`` lying on the terrain along a 3D centreline.

    Build it with :meth:`from_segments` or a preset (:meth:`paper_sim_track`,
    :meth:`straight`, :meth:`cf_straight`, :meth:`cf_bend`). The geometry and
    the terrain model are described in the module docstring. Arrays are
    read-only.

    Attributes
    ----------
    segments : tuple of Segment
        The segments, in order from ``s = 0``.
    D : float
        Pipe (outer) diameter, m (> 0).
    start : ndarray (3,)
        Terrain point under the start of the pipe axis, m in W; the axis starts
        at ``start + (0, 0, D/2)``.
    heading_deg : float
        Heading of the axis at ``s = 0``, deg from +x_W, CCW seen from above.
    ds : float
        Largest spacing of the centreline samples, m, in (0, 1]; the actual
        spacing is ``length / ceil(length / ds)`` (:attr:`sample_spacing`).
    slope_blend : float
        Arc length over which a change of slope between two segments is spread
        (linear ramp of ``sin(slope)``, centred on the joint), m (>= 0); each half
        is capped at half the adjacent segments' lengths. 0 = sharp corners.
    inspected : tuple of float
        Arc-length interval ``(s_begin, s_end)`` of the inspection task, m,
        ``0 <= s_begin < s_end <= length``; ``None`` = the whole pipe. The
        remainder is approach and exit margin.
    name : str
        Label for plots and reports.
    length : float
        Total arc length of the axis, m (the sum of the segment lengths).
    joints : ndarray (n_segments + 1,)
        Arc length of the segment boundaries, m, from 0 to ``length``.
    s : ndarray (K,)
        Arc length of the samples, m, uniform from 0 to ``length``.
    points : ndarray (K, 3)
        Axis points at ``s``, m in W.
    tangents : ndarray (K, 3)
        Unit tangents of the axis at ``s`` (direction of increasing ``s``).
    """

    segments: tuple
    D: float = 1.5
    start: np.ndarray = (0.0, 0.0, 0.0)
    heading_deg: float = 0.0
    ds: float = 0.05
    slope_blend: float = 2.0
    inspected: tuple | None = None
    name: str = ""
    length: float = dataclasses.field(init=False)
    joints: np.ndarray = dataclasses.field(init=False, repr=False)
    s: np.ndarray = dataclasses.field(init=False, repr=False)
    points: np.ndarray = dataclasses.field(init=False, repr=False)
    tangents: np.ndarray = dataclasses.field(init=False, repr=False)

    # ------------------------------------------------------------ construction
    def __post_init__(self):
        segs = self.segments
        if isinstance(segs, Segment):
            segs = (segs,)
        if not isinstance(segs, Sequence) or len(segs) == 0:
            raise ValueError(f"Pipeline.segments must be a non-empty sequence of Segment, got {segs!r}")
        for k, seg in enumerate(segs):
            if not isinstance(seg, Segment):
                raise ValueError(f"Pipeline.segments[{k}] must be a Segment, got {seg!r}")
        segs = tuple(segs)
        D = check.positive("Pipeline", "D", self.D, unit="m", what="a finite diameter")
        start = check.finite_array("Pipeline", "start", self.start, (3,), what="a terrain point in m")
        heading_deg = check.real("Pipeline", "heading_deg", self.heading_deg, unit="deg")
        ds = check.real("Pipeline", "ds", self.ds, low=0.0, low_open=True, high=MAX_DS, unit="m",
                        what="a finite sample spacing")
        blend = check.nonnegative("Pipeline", "slope_blend", self.slope_blend, unit="m")

        lengths = np.array([seg.length for seg in segs])
        joints = np.concatenate([[0.0], np.cumsum(lengths)])
        length = float(joints[-1])
        if self.inspected is None:
            inspected = (0.0, length)
        else:
            try:
                a, b = (float(v) for v in self.inspected)
            except (TypeError, ValueError):
                raise ValueError(f"Pipeline.inspected must be a pair (s_begin, s_end) in m, got {self.inspected!r}") from None
            if not (0.0 <= a < b <= length + 1e-9):
                raise ValueError(f"Pipeline.inspected must satisfy 0 <= s_begin < s_end <= length = {length:g} m, "
                                 f"got {self.inspected!r}")
            inspected = (a, min(b, length))

        for name, value in (("segments", segs), ("D", D), ("heading_deg", heading_deg), ("ds", ds), ("slope_blend", blend),
                            ("inspected", inspected), ("length", length), ("start", centreline.readonly(start)),
                            ("joints", centreline.readonly(joints)), ("name", str(self.name))):
            object.__setattr__(self, name, value)

        origin = start + np.array([0.0, 0.0, 0.5 * D])
        turns, slopes = [seg.turn_deg for seg in segs], [seg.slope_deg for seg in segs]
        axis = centreline.sample_axis(lengths, joints, turns, slopes, heading_deg, blend, origin, ds)
        track_checks.check_track(axis, D, turns, slopes, blend)     # bends >= D/2, no overlap in plan view
        object.__setattr__(self, "_axis", axis)
        object.__setattr__(self, "s", axis.s)
        object.__setattr__(self, "points", axis.points)
        object.__setattr__(self, "tangents", axis.tangents)
        object.__setattr__(self, "_last_nearest", [None])     # [(key, answer)] of the last nearest_floats

    def __reduce__(self):
        # Rebuild from the defining fields: small pickles, and the arrays stay read-only.
        return (Pipeline, (self.segments, self.D, tuple(self.start.tolist()), self.heading_deg, self.ds,
                           self.slope_blend, self.inspected, self.name))

    @classmethod
    def from_segments(cls, segments, D: float = 1.5, start=(0.0, 0.0, 0.0), heading_deg: float = 0.0,
                      ds: float = 0.05, *, slope_blend: float = 2.0, inspected=None, name: str = "") -> "Pipeline":
        """Build the centreline of a chain of segments (see the module docstring).

        Parameters
        ----------
        segments : sequence of Segment
            The segments, in order.
        D : float
            Pipe diameter, m.
        start : array_like (3,)
            Terrain point under the start of the axis, m in W (the axis starts
            ``D/2`` above it).
        heading_deg : float
            Initial heading, deg from +x_W, CCW seen from above.
        ds : float
            Largest sample spacing, m, in (0, 1].
        slope_blend : float
            Length of the ramp that rounds each change of slope, m (>= 0).
        inspected : (float, float), optional
            Arc-length interval of the inspection task, m; default the whole pipe.
        name : str
            Label.

        Returns
        -------
        Pipeline
        """
        return cls(segments=tuple(segments), D=D, start=start, heading_deg=heading_deg, ds=ds,
                   slope_blend=slope_blend, inspected=inspected, name=name)

    # ---------------------------------------------------------------- presets
    @classmethod
    def paper_sim_track(cls, n_segments: int = 8) -> "Pipeline":
        """The default simulation track, after the paper's Fig. 5 (Sec. V-B): 8 x 8 m, D = 1.5 m.

        ``n_segments`` (1-8) keeps only the first segments of the table below
        (the quick study flies the first three: level, uphill, left curve).

        The paper shows only a schematic ("eight segments with each 8 meters
        long", straight and curved, uphill and downhill). We choose:

        ====  =========  ==========  ===========================================
        seg   turn_deg   slope_deg   role
        ====  =========  ==========  ===========================================
        1       0          0         level straight: take-off and settling
        2       0         +8         straight uphill (climbs 1.11 m)
        3     +30          0         level left curve on the crest (R = 15.3 m)
        4       0         -8         straight downhill (back to the start level)
        5     -40          0         level right curve (R = 11.5 m)
        6       0         +6         straight uphill (climbs 0.84 m)
        7     +25         -6         curved downhill to the left (R = 18.3 m)
        8       0          0         level straight: exit
        ====  =========  ==========  ===========================================

        Start at the origin heading +x_W; the track ends at the start level,
        heading +15 deg. Changes of slope are rounded over 2 m (vertical
        radius >= 9.6 m, at the +6 -> -6 deg crest: 0.03 m/s^2 at 0.5 m/s). Why these are followable: the simulation camera (86 deg by
        56 deg, image top forward) at the desired ~2.3 m above the axis sees
        about +-1.2 m of pipe ahead and behind; over 1.2 m the tightest curve
        turns 6 deg, and at 0.5 m/s it needs a yaw rate of 2.5 deg/s. Slopes of
        6-8 deg need a climb rate of 0.07 m/s at 0.5 m/s. The whole track is
        inspected.
        """
        table = [(0.0, 0.0), (0.0, 8.0), (30.0, 0.0), (0.0, -8.0),
                 (-40.0, 0.0), (0.0, 6.0), (25.0, -6.0), (0.0, 0.0)]
        n_segments = check.integer("", "n_segments", n_segments, low=1, high=len(table))
        segs = [Segment(length=8.0, turn_deg=turn, slope_deg=slope) for turn, slope in table[:n_segments]]
        name = "paper_sim" if n_segments == len(table) else f"paper_sim[:{n_segments}]"
        return cls.from_segments(segs, D=1.5, ds=0.05, slope_blend=2.0, name=name)

    @classmethod
    def straight(cls, length: float = 64.0, D: float = 1.5, **kwargs) -> "Pipeline":
        """A level straight pipe of ``length`` m along the initial heading (default +x_W).

        ``kwargs`` go to :meth:`from_segments` (``start``, ``heading_deg``, ``ds``, ...).
        """
        kwargs.setdefault("name", f"straight {length:g} m")
        return cls.from_segments([Segment(length=length)], D=D, **kwargs)

    @classmethod
    def cf_straight(cls) -> "Pipeline":
        """Small-vehicle straight pipe (SP-NW, SP-W; paper Sec. V-C, Fig. 9 top).

        A 0.2 m PVC pipe (Table II) lying on the floor along +x_W, 3.5 m long:
        0.5 m approach, the inspected 2.5 m ("effective inspection length of
        approximately 2.5 m"), 0.5 m exit. ``inspected = (0.5, 3.0)`` m.
        Sampled every 1 cm.
        """
        return cls.from_segments([Segment(length=3.5)], D=0.2, ds=0.01, inspected=(0.5, 3.0),
                                 name="cf_straight")

    @classmethod
    def cf_bend(cls) -> "Pipeline":
        """Small-vehicle bent pipe (BP; paper Sec. V-C, Fig. 9 bottom): a 100 deg left bend.

        A 0.2 m pipe on the floor: 1.9 m straight along +x_W, a 100 deg bend to
        the left over 1.2 m of arc (radius 0.69 m), 1.9 m straight. The first and
        last 0.5 m are approach and exit, so the inspected length is
        1.4 + 1.2 + 1.4 = 4.0 m ("effective inspection length of approximately
        4 m", "a near 100 deg bend"). ``inspected = (0.5, 4.5)`` m. With the
        small camera (see :meth:`vs_lib.model.camera.Camera.crazyflie`) at ~0.27 m
        depth the vehicle sees about +-0.19 m of pipe along the image, over
        which the bend turns 16 deg; at 0.3 m/s the bend needs 25 deg/s of yaw.
        """
        segs = [Segment(length=1.9), Segment(length=1.2, turn_deg=100.0), Segment(length=1.9)]
        return cls.from_segments(segs, D=0.2, ds=0.01, inspected=(0.5, 4.5), name="cf_bend")

    def pose_above(self, s: float, height: float, lateral: float = 0.0, yaw_offset: float = 0.0,
                   roll: float = 0.0, pitch: float = 0.0):
        """A body pose ``height`` m above the axis at arc length ``s``, ``lateral`` m to the left of it,
        heading along the pipe plus ``yaw_offset`` rad, tilted by ``roll`` and ``pitch`` rad (ZYX):
        ``(p_WB (3,), R_WB (3, 3))``."""

        s = check.real("", "s", s, low=0.0, high=self.length, unit="m", what="an arc length")
        height, lateral, yaw_offset, roll, pitch = (check.real("", k, v) for k, v in zip(
            ("height", "lateral", "yaw_offset", "roll", "pitch"), (height, lateral, yaw_offset, roll, pitch)))
        heading = self.heading_at(s)
        left = np.array([-math.sin(heading), math.cos(heading), 0.0])
        p = self.point_at(s) + np.array([0.0, 0.0, float(height)]) + float(lateral) * left
        return p, rotation_wb((float(roll), float(pitch), heading + float(yaw_offset)))

    # ------------------------------------------------------------ properties
    @property
    def sample_spacing(self) -> float:
        """Actual spacing of the samples :attr:`s`, m (<= :attr:`ds`)."""
        return self._axis.spacing

    @property
    def inspected_length(self) -> float:
        """Length of the inspected interval, m."""
        return self.inspected[1] - self.inspected[0]

    # --------------------------------------------------------------- queries
    def _clip(self, s) -> np.ndarray:
        return np.clip(np.asarray(s, dtype=float), 0.0, self.length)

    def point_at(self, s) -> np.ndarray:
        """Axis point(s) at arc length ``s``.

        Parameters
        ----------
        s : float or array_like (N,)
            Arc length, m; clipped to ``[0, length]``.

        Returns
        -------
        ndarray (3,) or (N, 3)
            Axis points, m in W (cubic Hermite between the samples).
        """
        return centreline.hermite_points(self._axis, self._clip(s))

    def tangent_at(self, s) -> np.ndarray:
        """Unit tangent(s) of the axis at ``s`` (direction of increasing ``s``).

        Parameters
        ----------
        s : float or array_like (N,)
            Arc length, m; clipped to ``[0, length]``.

        Returns
        -------
        ndarray (3,) or (N, 3)
        """
        return centreline.tangents(self._axis, self._clip(s))

    def heading_at(self, s):
        """Heading of the axis at ``s``, rad from +x_W, CCW seen from above.

        Continuous (not wrapped): ``heading_at(length) - heading_at(0)`` is the
        sum of the segments' ``turn_deg`` in rad. ``s`` (m) is clipped to
        ``[0, length]``; float or ndarray like ``s``.
        """
        out = centreline.heading(self._axis, self._clip(s))
        return float(out) if np.ndim(out) == 0 else out

    def slope_at(self, s):
        """Slope of the axis at ``s``, rad above the horizontal (+ = uphill).

        ``s`` (m) is clipped to ``[0, length]``; float or ndarray like ``s``.
        """
        out = np.arcsin(centreline.gradient(self._axis, self._clip(s)))
        return float(out) if np.ndim(out) == 0 else out

    def _closest(self, p: np.ndarray, dims: int, s_hint):
        """:func:`vs_lib.world.centreline.closest` within +-(:data:`NEAREST_WINDOW` + D) of ``s_hint``."""
        return centreline.closest(self._axis, p, dims, s_hint, NEAREST_WINDOW + self.D)

    def nearest(self, p, s_hint: float | None = None):
        """Closest point of the pipe axis to a point ``p``.

        The samples are searched (all of them with one vectorised product, or
        only those within +-(2 m + D) of ``s_hint``), the closer of the two
        chords meeting at the closest sample gives a first ``s``, and Newton
        steps on the smooth centreline make it exact (the polyline alone would
        be off by up to ``d ds kappa / 2`` at distance ``d``). With ``s_hint``
        the search follows the local branch of the track and falls back to a
        global search when the closest sample is on the window's edge; pass
        the previous call's ``s``. The simulator calls it every tick:
        ``benchmarks/nearest_speed.py`` and ``benchmarks/plant_speed.py``
        measure it (with and without a hint, and with :meth:`collision`).

        Parameters
        ----------
        p : array_like (3,)
            Point, m in W.
        s_hint : float, optional
            Arc length near the expected answer, m.

        Returns
        -------
        s : float
            Arc length of the closest axis point, m, in [0, length].
        axis_point : ndarray (3,)
            The axis point at ``s``, m in W.
        tangent : ndarray (3,)
            Unit tangent at ``s``.
        distance : float
            ``|p - axis_point|``, m (the distance to the pipe surface is
            ``distance - D/2``).
        """
        s, c, tangent, dist = self.nearest_floats(p, s_hint)
        return s, np.array(c), np.array(tangent), dist

    def nearest_floats(self, p, s_hint: float | None = None):
        """:meth:`nearest` with the axis point and tangent as 3-tuples of floats (the simulator's, every tick).

        Asked again for the last point and hint (the simulator, then a controller that reads the true
        position), it returns the kept answer without a second search.
        """
        p = np.asarray(p, dtype=float)
        if p.shape != (3,):
            raise ValueError(f"p must be a point of shape (3,) in m, got shape {p.shape}")
        x, y, z = p.tolist()
        key, last = (x, y, z, s_hint), self._last_nearest[0]
        if last is not None and last[0] == key:
            return last[1]
        s, _ = self._closest(p, 3, s_hint)
        c = centreline.point1(self._axis, s)
        dist = math.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2)
        answer = (s, tuple(c), tuple(centreline.tangent1(self._axis, s)), dist)
        self._last_nearest[0] = (key, answer)
        return answer

    def nearest_xy(self, p, s_hint: float | None = None):
        """Axis point horizontally nearest to ``p``: the pipe's point under or beside it.

        The same search as :meth:`nearest`, on the ground projections; this is
        the station along the pipe that the terrain model (and a profile plot)
        uses for ``p``.

        Parameters
        ----------
        p : array_like (2,) or (3,)
            Point, m in W (a z component is ignored).
        s_hint : float, optional
            Arc length near the expected answer, m.

        Returns
        -------
        s : float
            Arc length, m, in [0, length].
        axis_point : ndarray (3,)
            The axis point at ``s``, m in W.
        horizontal_distance : float
            Horizontal distance from ``p`` to ``axis_point``, m.
        """
        p = np.asarray(p, dtype=float)
        if p.shape not in ((2,), (3,)):
            raise ValueError(f"p must have 2 or 3 components (m), got shape {p.shape}")
        s, _ = self._closest(p, 2, s_hint)
        c = centreline.point1(self._axis, s)
        return s, np.array(c), math.hypot(p[0] - c[0], p[1] - c[1])

    def ground_height(self, p_xy, s_hint: float | None = None):
        """Terrain height under horizontal point(s), m (see the module docstring).

        ``h(x, y) = z_axis(s*) - D/2`` with ``s*`` the horizontally nearest
        centreline point: flat across the pipe, flat beyond its ends.

        Parameters
        ----------
        p_xy : array_like (2,) or (3,), or (N, 2) or (N, 3)
            Horizontal position(s), m in W; a z component is ignored.
        s_hint : float, optional
            Arc length near the answer (single points only), as in :meth:`nearest`.

        Returns
        -------
        float or ndarray (N,)
        """
        p = np.asarray(p_xy, dtype=float)
        if p.ndim == 1:
            if p.shape[0] not in (2, 3):
                raise ValueError(f"p_xy must have 2 or 3 components (m), got shape {p.shape}")
            s, _ = self._closest(p, 2, s_hint)
            return centreline.point1(self._axis, s)[2] - 0.5 * self.D
        if p.ndim != 2 or p.shape[1] not in (2, 3):
            raise ValueError(f"p_xy must have shape (N, 2) or (N, 3) in m, got {p.shape}")
        return np.array([centreline.point1(self._axis, self._closest(q, 2, None)[0])[2] for q in p]) - 0.5 * self.D

    def collision(self, p, clearance: float = 0.0, s_hint: float | None = None) -> str | None:
        """Whether a point is inside or under the pipe, or under the ground.

        Parameters
        ----------
        p : array_like (3,)
            Point, m in W (e.g. the vehicle's centre).
        clearance : float
            Margin, m (>= 0): the pipe's radius and the ground are inflated by it
            (e.g. the vehicle's radius).
        s_hint : float, optional
            Arc length near the point, as in :meth:`nearest` (e.g. the ``s`` it returned for the same
            point: a windowed search instead of one over all samples).

        Returns
        -------
        str or None
            :data:`BELOW_PIPE_TOP` (``"below pipe top"``) if the point lies
            horizontally within ``R = D/2 + clearance`` of the axis (between
            the pipe's ends) and below the inflated pipe's upper surface at
            that lateral offset ``y``, ``z_axis + sqrt(R^2 - y^2) / cos(slope)``
            (so inside the pipe or under it); else :data:`BELOW_GROUND`
            (``"below ground"``) if it is less than ``clearance`` above the
            terrain; otherwise ``None``.
        """
        p = np.asarray(p, dtype=float)
        if p.shape != (3,):
            raise ValueError(f"p must be a point of shape (3,) in m, got shape {p.shape}")
        clearance = float(clearance)
        if not (clearance >= 0 and math.isfinite(clearance)):
            raise ValueError(f"clearance must be >= 0 m, got {clearance}")
        return centreline.collision(self._axis, p, 0.5 * self.D, clearance, s_hint, NEAREST_WINDOW + self.D)

    def pieces(self, max_length: float = 0.25):
        """Straight axis pieces approximating the centreline.

        Consecutive chords of the sampled polyline are merged into pieces of at
        most ``max_length`` (the last one may be shorter). A piece of length
        ``l`` on an axis of curvature ``kappa`` strays at most ``l^2 kappa / 8``
        from it (0.5 mm for 0.25 m on the tightest curve of the paper track,
        1.1 mm for 0.1 m on :meth:`cf_bend`). Used to compute the silhouette of
        a curved pipe piecewise.

        Parameters
        ----------
        max_length : float
            Largest piece length, m (> 0); at least one sample spacing is used.

        Returns
        -------
        a, b : ndarray (P, 3)
            Start and end points of the pieces, m in W; ``b[i] == a[i + 1]``.
        """
        max_length = float(max_length)
        if not (max_length > 0 and math.isfinite(max_length)):
            raise ValueError(f"max_length must be > 0 m, got {max_length}")
        K = self._axis.n_samples
        m = max(1, int(math.floor(max_length / self._axis.spacing + 1e-9)))
        idx = np.arange(0, K, m)
        if idx[-1] != K - 1:
            idx = np.append(idx, K - 1)
        return self.points[idx[:-1]].copy(), self.points[idx[1:]].copy()
