"""Behaviour of the pipeline track (vs_lib.world.pipeline) and its world plots (vs_lib.plots.world)."""

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from vs_lib.plots import world
from vs_lib.world import centreline
from vs_lib.world.pipeline import BELOW_GROUND, BELOW_PIPE_TOP, Pipeline, Segment

MIXED = [Segment(length=5.0), Segment(length=4.0, turn_deg=40.0, slope_deg=5.0),
         Segment(length=6.0, slope_deg=-10.0), Segment(length=3.0, turn_deg=-70.0),
         Segment(length=2.5, turn_deg=20.0, slope_deg=12.0)]


@pytest.fixture(scope="module")
def paper():
    return Pipeline.paper_sim_track()


@pytest.fixture(scope="module")
def mixed():
    return Pipeline.from_segments(MIXED, D=1.0, start=(1.0, -2.0, 0.5), heading_deg=30.0, ds=0.05)


def horizontal_normal(t):
    n = np.array([-t[1], t[0], 0.0])
    return n / np.linalg.norm(n)


def max_curvature(pipe):
    """Largest curvature of the axis, 1/m, from the sampled tangents."""
    dt = np.linalg.norm(np.diff(pipe.tangents, axis=0), axis=1) / pipe.sample_spacing
    return float(dt.max())


# --------------------------------------------------------------- geometry
def test_length_is_sum_of_segment_lengths(mixed):
    assert mixed.length == pytest.approx(sum(seg.length for seg in MIXED), abs=1e-12)
    assert mixed.s[0] == 0.0 and mixed.s[-1] == pytest.approx(mixed.length, abs=1e-12)
    assert np.allclose(mixed.joints, np.concatenate([[0], np.cumsum([seg.length for seg in MIXED])]))
    assert mixed.sample_spacing <= mixed.ds
    # Arc length of the sampled polyline equals the parameter s (to the chord sag).
    chords = np.linalg.norm(np.diff(mixed.points, axis=0), axis=1)
    assert chords.sum() == pytest.approx(mixed.length, rel=2e-5)        # chord = arc (1 - h^2 kappa^2 / 24)


def test_start_point_and_heading(mixed):
    assert np.allclose(mixed.points[0], [1.0, -2.0, 0.5 + 0.5])        # D/2 above the start terrain point
    assert mixed.heading_at(0.0) == pytest.approx(math.radians(30.0))
    up = Pipeline.straight(10.0, D=0.4, heading_deg=90.0)
    assert np.allclose(up.point_at(10.0), [0.0, 10.0, 0.2], atol=1e-12)


def test_headings_accumulate_turns(mixed):
    expected = math.radians(30.0) + np.radians(np.concatenate([[0], np.cumsum([seg.turn_deg for seg in MIXED])]))
    assert np.allclose([mixed.heading_at(s) for s in mixed.joints], expected, atol=1e-12)
    # The heading is the direction of the tangent's horizontal part, and of the chords.
    t = mixed.tangents
    psi = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
    assert np.allclose(psi, mixed.heading_at(mixed.s), atol=1e-12)
    d = np.diff(mixed.points, axis=0)
    chord_psi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    mid = 0.5 * (mixed.s[1:] + mixed.s[:-1])
    assert np.allclose(chord_psi, mixed.heading_at(mid), atol=1e-6)
    # Constant curvature: the heading is linear inside each segment.
    for k, seg in enumerate(MIXED):
        s = np.linspace(mixed.joints[k], mixed.joints[k + 1], 7)
        rate = np.diff(mixed.heading_at(s)) / np.diff(s)
        assert np.allclose(rate, math.radians(seg.turn_deg) / seg.length, atol=1e-9)


def test_slope_height_change_sharp_corners():
    segs = [Segment(length=3.0, slope_deg=10.0), Segment(length=2.0, slope_deg=-20.0, turn_deg=45.0),
            Segment(length=4.0), Segment(length=1.5, slope_deg=30.0)]
    pipe = Pipeline.from_segments(segs, D=0.5, slope_blend=0.0, ds=0.02)
    z = pipe.point_at(pipe.joints)[:, 2]
    expected = [seg.length * math.sin(math.radians(seg.slope_deg)) for seg in segs]
    assert np.allclose(np.diff(z), expected, atol=1e-12)
    for k, seg in enumerate(segs):
        s_mid = 0.5 * (pipe.joints[k] + pipe.joints[k + 1])
        assert pipe.slope_at(s_mid) == pytest.approx(math.radians(seg.slope_deg), abs=1e-12)


def test_slope_height_change_blended(mixed):
    """With rounded slope changes, heights at segment midpoints and the ends are the sharp-corner ones."""
    g = np.sin(np.radians([seg.slope_deg for seg in MIXED]))
    L = np.array([seg.length for seg in MIXED])
    z_joint_sharp = 1.0 + np.concatenate([[0], np.cumsum(L * g)])
    mids = 0.5 * (mixed.joints[:-1] + mixed.joints[1:])
    z_mid_sharp = z_joint_sharp[:-1] + 0.5 * L * g
    assert np.allclose(mixed.point_at(mids)[:, 2], z_mid_sharp, atol=1e-12)
    assert mixed.point_at(mixed.length)[2] == pytest.approx(z_joint_sharp[-1], abs=1e-12)
    # The slope is the segment's own away from the joints, and continuous.
    assert np.allclose(mixed.slope_at(mids), np.radians([seg.slope_deg for seg in MIXED]), atol=1e-12)
    slope = mixed.slope_at(mixed.s)
    assert np.max(np.abs(np.diff(slope))) < math.radians(1.0)


def test_tangents_unit_continuous_and_derivative_of_points(mixed, paper):
    for pipe in (mixed, paper):
        t = pipe.tangents
        assert np.allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
        h = pipe.sample_spacing
        turn = np.arccos(np.clip(np.sum(t[1:] * t[:-1], axis=1), -1, 1))
        # Largest turn between samples: constant curvature of the tightest segment times h (+ slope ramps).
        kmax = max(abs(math.radians(seg.turn_deg)) / seg.length for seg in pipe.segments)
        assert turn.max() < 1.5 * kmax * h + 0.1 * h
        # The chord direction is the mean tangent to second order (error ~ h^2 kappa^2 / 12).
        chord = np.diff(pipe.points, axis=0) / h
        assert np.abs(chord - 0.5 * (t[1:] + t[:-1])).max() < (h * max_curvature(pipe)) ** 2 / 6 + 1e-9
        # tangent_at is the derivative of point_at.
        s = np.linspace(0.01, pipe.length - 0.01, 57)
        fd = (pipe.point_at(s + 1e-5) - pipe.point_at(s - 1e-5)) / 2e-5
        assert np.allclose(fd, pipe.tangent_at(s), atol=1e-6)


def test_point_at_vectorised_matches_scalar_and_clips(mixed):
    s = np.linspace(-1.0, mixed.length + 1.0, 41)
    vec = mixed.point_at(s)
    assert vec.shape == (41, 3)
    assert np.allclose(vec, [mixed.point_at(x) for x in s])
    assert np.allclose(vec[0], mixed.points[0]) and np.allclose(vec[-1], mixed.points[-1])
    assert np.allclose(mixed.point_at(mixed.s), mixed.points, atol=1e-12)
    assert np.allclose([centreline.point1(mixed._axis, x) for x in mixed.s[::7]], mixed.points[::7], atol=1e-12)
    assert mixed.points.flags.writeable is False and mixed.tangents.flags.writeable is False


# ---------------------------------------------------------------- nearest
def test_nearest_of_offset_points(mixed):
    """A point offset along a normal by less than the curvature radius projects back to its s."""
    rng = np.random.default_rng(7)
    kmax = max_curvature(mixed)
    for _ in range(200):
        s0 = rng.uniform(0.2, mixed.length - 0.2)
        t = mixed.tangent_at(s0)
        n = horizontal_normal(t)
        b = np.cross(t, n)
        ang = rng.uniform(0, 2 * np.pi)
        d = rng.uniform(0.0, min(2.0, 0.5 / kmax))
        p = mixed.point_at(s0) + d * (math.cos(ang) * n + math.sin(ang) * b)
        s, q, tq, dist = mixed.nearest(p)
        assert s == pytest.approx(s0, abs=1e-6)
        assert dist == pytest.approx(d, abs=1e-5)
        assert np.allclose(q, mixed.point_at(s)) and np.allclose(tq, mixed.tangent_at(s))
        assert abs(np.dot(p - q, tq)) < 1e-4 * max(d, 1.0)         # the offset is normal to the axis


def test_nearest_matches_brute_force(paper):
    rng = np.random.default_rng(11)
    fine_s = np.linspace(0.0, paper.length, 64001)                  # 1 mm
    fine = paper.point_at(fine_s)
    lo, hi = paper.points.min(axis=0) - 3.0, paper.points.max(axis=0) + 3.0
    for _ in range(60):
        p = rng.uniform(lo, hi)
        dist_all = np.linalg.norm(fine - p, axis=1)
        k = int(np.argmin(dist_all))
        s, q, _, dist = paper.nearest(p)
        assert dist == pytest.approx(dist_all[k], abs=2e-5)
        # s is unique unless two branches are equally near.
        second = np.min(dist_all[np.abs(fine_s - fine_s[k]) > 1.0]) if paper.length > 2 else np.inf
        if second > dist_all[k] + 0.05:
            assert s == pytest.approx(fine_s[k], abs=1e-3)


def test_nearest_with_hint(paper):
    rng = np.random.default_rng(3)
    for _ in range(100):
        s0 = rng.uniform(0, paper.length)
        p = paper.point_at(s0) + rng.normal(0, 1.0, 3) + np.array([0, 0, 2.3])
        full = paper.nearest(p)
        hinted = paper.nearest(p, s_hint=s0 + rng.uniform(-0.5, 0.5))
        assert hinted[0] == pytest.approx(full[0], abs=1e-9)
        assert hinted[3] == pytest.approx(full[3], abs=1e-9)
    # A hint far from the answer: the window's edge is the minimum, so it searches all.
    p = paper.point_at(5.0) + np.array([0, 0, 2.0])
    assert paper.nearest(p, s_hint=50.0)[0] == pytest.approx(5.0, abs=1e-3)
    # Beyond the ends the answer clamps to them.
    before = paper.points[0] - 3.0 * paper.tangents[0]
    s, q, _, dist = paper.nearest(before)
    assert s == 0.0 and dist == pytest.approx(3.0, abs=1e-9)


def test_nearest_with_a_hint_finds_the_global_answer(paper):
    """The simulator's fast path (a search near the previous arc length) agrees with the global search.

    Its speed is measured by ``benchmarks/nearest_speed.py``, not asserted here (no wall-clock tests).
    """
    rng = np.random.default_rng(0)
    s_true = np.linspace(1.0, 63.0, 400)
    pts = paper.point_at(s_true) + rng.normal(0, 0.5, (400, 3)) + np.array([0, 0, 2.3])
    hint = None
    for p in pts:
        s_glob, q_glob, _, d_glob = paper.nearest(p)
        s_hint, q_hint, _, d_hint = paper.nearest(p, s_hint=hint)
        assert d_hint == pytest.approx(d_glob, abs=1e-9)
        np.testing.assert_allclose(q_hint, q_glob, atol=1e-9)
        hint = s_hint


# ------------------------------------------------------------------ pieces
@pytest.mark.parametrize("max_length", [0.05, 0.25, 1.0])
def test_pieces_cover_centreline(mixed, max_length):
    a, b = mixed.pieces(max_length)
    assert a.shape == b.shape and a.shape[1] == 3
    assert np.allclose(a[0], mixed.points[0]) and np.allclose(b[-1], mixed.points[-1])
    assert np.array_equal(a[1:], b[:-1])                             # contiguous
    lengths = np.linalg.norm(b - a, axis=1)
    assert lengths.max() <= max_length + 1e-9
    assert lengths.sum() == pytest.approx(mixed.length, rel=(max_length * max_curvature(mixed)) ** 2 / 24 + 1e-6)
    # Every axis point lies within the chord sag l^2 kappa / 8 of its piece.
    tol = max_length**2 * max_curvature(mixed) / 8 + 1e-6
    s = np.linspace(0, mixed.length, 4001)
    P = mixed.point_at(s)
    e = b - a
    u = np.clip(np.einsum("pij,ij->pi", P[:, None, :] - a[None], e) / np.sum(e * e, axis=1), 0, 1)
    d = np.linalg.norm(P[:, None, :] - (a[None] + u[..., None] * e[None]), axis=2).min(axis=1)
    assert d.max() <= tol


def test_pieces_validation(mixed):
    with pytest.raises(ValueError, match="max_length"):
        mixed.pieces(0.0)


# --------------------------------------------------------- terrain, collision
def test_nearest_xy_is_the_point_underneath(paper):
    rng = np.random.default_rng(9)
    for s0 in rng.uniform(0, paper.length, 40):
        q = paper.point_at(s0)
        side = rng.uniform(-1.0, 1.0)
        p = q + side * horizontal_normal(paper.tangent_at(s0)) + np.array([0, 0, rng.uniform(0, 4)])
        s, a, dh = paper.nearest_xy(p)
        assert s == pytest.approx(s0, abs=1e-9)
        assert np.allclose(a, q) and dh == pytest.approx(abs(side), abs=1e-9)
        assert paper.nearest_xy(p[:2], s_hint=s0)[0] == pytest.approx(s0, abs=1e-9)


def test_ground_under_pipe_is_axis_minus_half_diameter(paper, mixed):
    rng = np.random.default_rng(5)
    for pipe in (paper, mixed):
        for s in rng.uniform(0, pipe.length, 50):
            q = pipe.point_at(s)
            assert pipe.ground_height(q[:2]) == pytest.approx(q[2] - pipe.D / 2, abs=1e-6)
            # Flat across the pipe: a horizontal offset along the normal keeps the height.
            side = q + 0.9 * pipe.D * horizontal_normal(pipe.tangent_at(s))
            assert pipe.ground_height(side) == pytest.approx(q[2] - pipe.D / 2, abs=1e-6)
    # Flat beyond the ends; vectorised form agrees.
    end = paper.points[-1] + 5.0 * np.append(paper.tangents[-1, :2], 0.0)
    assert paper.ground_height(end) == pytest.approx(paper.points[-1, 2] - 0.75, abs=1e-9)
    xy = paper.points[::100, :2]
    assert np.allclose(paper.ground_height(xy), paper.points[::100, 2] - 0.75, atol=1e-6)


def test_collision_reasons(paper):
    s = 20.0                                                          # on the level crest, curving
    q, t = paper.point_at(s), paper.tangent_at(s)
    n = horizontal_normal(t)
    R = paper.D / 2
    up = np.array([0.0, 0.0, 1.0])
    assert paper.collision(q + 2.3 * up) is None                      # inspection height
    assert paper.collision(q) == BELOW_PIPE_TOP                       # on the axis
    assert paper.collision(q + 0.9 * R * up) == BELOW_PIPE_TOP        # just under the top
    assert paper.collision(q + 1.1 * R * up) is None
    assert paper.collision(q + 1.1 * R * up, clearance=0.2) == BELOW_PIPE_TOP
    assert paper.collision(q - 0.9 * R * up + 0.5 * R * n) == BELOW_PIPE_TOP   # under the pipe's side
    # Beside the pipe: the surface drops off, then the ground.
    assert paper.collision(q + 0.8 * R * n + 0.7 * R * up) is None    # above the curved surface there
    assert paper.collision(q + 0.8 * R * n + 0.5 * R * up) == BELOW_PIPE_TOP
    assert paper.collision(q + 1.5 * R * n - 0.5 * R * up) is None    # beside it, above the ground
    assert paper.collision(q + 1.5 * R * n - 1.1 * R * up) == BELOW_GROUND
    assert paper.collision(q + 1.5 * R * n - 0.9 * R * up, clearance=0.2) == BELOW_GROUND
    # Past the end of the pipe only the ground counts.
    end = paper.points[-1] + 1.2 * paper.tangents[-1]
    assert paper.collision(end) is None
    assert paper.collision(end - np.array([0, 0, 0.8])) == BELOW_GROUND
    assert paper.collision(q + 2.3 * up, s_hint=s) is None
    with pytest.raises(ValueError, match="clearance"):
        paper.collision(q, clearance=-0.1)


def test_collision_on_slope_uses_the_slanted_section():
    pipe = Pipeline.from_segments([Segment(length=10.0, slope_deg=30.0)], D=1.0, slope_blend=0.0)
    q = pipe.point_at(5.0)
    top = 0.5 / math.cos(math.radians(30.0))                          # vertical section is an ellipse
    assert pipe.collision(q + [0, 0, top - 0.01]) == BELOW_PIPE_TOP
    assert pipe.collision(q + [0, 0, top + 0.01]) is None


# ----------------------------------------------------------------- presets
def test_paper_sim_track_geometry(paper):
    assert len(paper.segments) == 8
    assert all(seg.length == 8.0 for seg in paper.segments)
    assert paper.length == 64.0 and paper.D == 1.5
    kinds = {(seg.turn_deg != 0, np.sign(seg.slope_deg)) for seg in paper.segments}
    assert (False, 0) in kinds and (True, 0) in kinds                 # straight and curved, level
    assert any(seg.slope_deg > 0 for seg in paper.segments) and any(seg.slope_deg < 0 for seg in paper.segments)
    assert max(abs(seg.turn_deg) for seg in paper.segments) <= 45
    assert max(abs(seg.slope_deg) for seg in paper.segments) <= 10
    assert paper.inspected == (0.0, 64.0)
    # Ends at the start level; the ground never crosses its own projection (a simple curve).
    assert paper.points[-1, 2] == pytest.approx(paper.points[0, 2], abs=1e-9)


def test_small_vehicle_presets():
    straight = Pipeline.cf_straight()
    assert straight.D == 0.2
    assert straight.inspected_length == pytest.approx(2.5)
    assert straight.inspected[0] > 0 and straight.inspected[1] < straight.length     # margins
    assert np.ptp(straight.points[:, 1]) == 0 and np.ptp(straight.points[:, 2]) == 0
    bend = Pipeline.cf_bend()
    assert bend.D == 0.2
    assert bend.inspected_length == pytest.approx(4.0)
    total_turn = math.degrees(bend.heading_at(bend.length) - bend.heading_at(0.0))
    assert 90.0 <= total_turn <= 110.0
    a, b = bend.inspected
    assert math.degrees(bend.heading_at(b) - bend.heading_at(a)) == pytest.approx(total_turn)  # bend is inspected


# -------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs, field", [
    (dict(length=-1.0), "length"),
    (dict(length=0.0), "length"),
    (dict(length=float("nan")), "length"),
    (dict(length=1.0, slope_deg=45.0), "slope_deg"),
    (dict(length=1.0, slope_deg=-50.0), "slope_deg"),
    (dict(length=1.0, turn_deg=400.0), "turn_deg"),
])
def test_segment_validation_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Segment(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    (dict(D=0.0), "D"),
    (dict(ds=0.0), "ds"),
    (dict(ds=2.0), "ds"),
    (dict(start=(0, 0)), "start"),
    (dict(slope_blend=-1.0), "slope_blend"),
    (dict(inspected=(3.0, 1.0)), "inspected"),
    (dict(inspected=(0.0, 99.0)), "inspected"),
])
def test_pipeline_validation_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Pipeline.from_segments([Segment(length=5.0)], **kwargs)
    with pytest.raises(ValueError, match="segments"):
        Pipeline.from_segments([])


# ------------------------------------------------------------------- plots
def test_world_plots_return_axes(paper):
    path = paper.points[::10] + np.array([0.0, 0.2, 2.3])
    for fn in (world.plot_track_top, world.plot_profile):
        ax = fn(paper, path=path)
        assert isinstance(ax, matplotlib.axes.Axes) and len(ax.lines) > 0
        plt.close(ax.figure)
    ax = world.plot_track_3d(Pipeline.cf_bend(), path=path[:5] * 0.05)
    assert ax.name == "3d"
    plt.close(ax.figure)
    fig, axs = plt.subplots(1, 2)
    assert world.plot_track_top(Pipeline.cf_straight(), ax=axs[0]) is axs[0]
    assert world.plot_profile(paper, ax=axs[1]) is axs[1]
    plt.close(fig)
    s = world.path_arc_length(paper, paper.points[::50] + [0, 0, 2.0])   # straight above the axis
    assert np.allclose(s, paper.s[::50], atol=1e-9)
    with pytest.raises(ValueError, match="path"):
        world.plot_profile(paper, path=np.zeros((4, 2)))
    assert plt.get_fignums() == []                       # nothing left open, not even on an error
