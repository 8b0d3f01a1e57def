"""Validation where a track or a field path enters: the pipeline's geometry (vs_lib.world.pipeline, checked by
vs_lib.world.centreline, vs_lib.world.track_checks) and the field paths of the widget panels (vs_lib.widgets.panel).

* Non-finite lengths, angles, slopes and diameters are refused naming the field and the value.
* A bend tighter than D/2 (3D or plan-view radius of the axis, also in a slope ramp) is refused naming the
  segment, the radius and the minimum; a track whose pipe comes back within D of itself in plan view (a loop, a
  spiral, a helix over itself, two runs side by side) is refused naming the segments and the distance.
* Every preset, scenario, teaching and test track still builds, and the check is fast.
* get_path / replace_paths name the whole path, the part that fails and what is allowed there.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re

import numpy as np
import pytest

from vs_lib.sim import scenarios
from vs_lib.widgets.panel import get_path, replace_path, replace_paths
from vs_lib.world import centreline, track_checks
from vs_lib.world.pipeline import Pipeline, Segment

NAN, INF = float("nan"), float("inf")


# ------------------------------------------------------------------ non-finite inputs
@pytest.mark.parametrize("field", ["length", "turn_deg", "slope_deg"])
@pytest.mark.parametrize("value", [NAN, INF, -INF])
def test_segment_refuses_non_finite_values(field, value):
    kwargs = {"length": 2.0, field: value}
    with pytest.raises(ValueError, match=rf"Segment\.{field} must be .* got {value!r}"):
        Segment(**kwargs)


@pytest.mark.parametrize("field", ["D", "heading_deg", "ds", "slope_blend"])
@pytest.mark.parametrize("value", [NAN, INF, -INF])
def test_pipeline_refuses_non_finite_scalars(field, value):
    with pytest.raises(ValueError, match=rf"Pipeline\.{field} must be .* got {value!r}"):
        Pipeline.from_segments([Segment(length=5.0)], **{field: value})


@pytest.mark.parametrize("start", [(0.0, NAN, 0.0), (INF, 0.0, 0.0)])
def test_pipeline_refuses_a_non_finite_start(start):
    with pytest.raises(ValueError, match=r"Pipeline\.start .* finite entries, got \[.*(nan|inf)"):
        Pipeline.from_segments([Segment(length=5.0)], start=start)


@pytest.mark.parametrize("inspected", [(NAN, 3.0), (0.5, INF), (0.5, NAN)])
def test_pipeline_refuses_a_non_finite_inspected_interval(inspected):
    with pytest.raises(ValueError, match=r"Pipeline\.inspected must .* got \(.*(nan|inf)"):
        Pipeline.from_segments([Segment(length=5.0)], inspected=inspected)


def test_presets_refuse_non_finite_and_wrong_arguments():
    with pytest.raises(ValueError, match="Segment.length must be .* got nan"):
        Pipeline.straight(NAN)
    with pytest.raises(ValueError, match="Pipeline.D must be .* got inf"):
        Pipeline.straight(10.0, D=INF)
    with pytest.raises(ValueError, match=r"n_segments must be an integer in \[1, 8\], got 2.0"):
        Pipeline.paper_sim_track(2.0)
    with pytest.raises(ValueError, match=r"n_segments must be an integer in \[1, 8\], got 9"):
        Pipeline.paper_sim_track(9)


@pytest.mark.parametrize("field", ["height", "lateral", "yaw_offset", "roll", "pitch"])
def test_pose_above_refuses_non_finite_offsets(field):
    pipe = Pipeline.straight(10.0)
    kwargs = {"height": 2.0, field: NAN}
    with pytest.raises(ValueError, match=rf"^{field} must be a finite number .* got nan"):
        pipe.pose_above(5.0, **kwargs)
    with pytest.raises(ValueError, match=r"s must be an arc length in \[0, 10\] m, got nan"):
        pipe.pose_above(NAN, 2.0)


# ------------------------------------------------------------------ bends
def test_a_bend_tighter_than_the_pipe_radius_is_refused():
    segs = [Segment(length=3.0), Segment(length=1.0, turn_deg=90.0), Segment(length=3.0)]
    with pytest.raises(ValueError) as err:
        Pipeline.from_segments(segs, D=1.5)
    msg = str(err.value)
    assert msg.startswith("Pipeline.segments[1] (length=1 m, turn_deg=90, slope_deg=0) bends")
    radius = 1.0 / math.radians(90.0)                                   # 0.637 m
    assert f"radius of {radius:.3g} m" in msg and "minimum D/2 = 0.75 m" in msg
    # the message says what would pass: |turn_deg| <= L / (D/2) rad, or L >= (D/2) turn
    assert f"[0, {math.degrees(1.0 / 0.75):.4g}]" in msg and f"length >= {0.75 * math.pi / 2:.4g} m" in msg
    Pipeline.from_segments([Segment(length=3.0), Segment(length=1.2, turn_deg=90.0), Segment(length=3.0)], D=1.5)
    Pipeline.from_segments(segs, D=1.2)                                 # the same bend is fine for a thinner pipe


def test_a_bend_of_exactly_half_the_diameter_is_allowed():
    # a U-turn of radius D/2: the inner surface just closes at the centre, the two runs touch
    Pipeline.from_segments([Segment(length=4.0), Segment(length=0.75 * math.pi, turn_deg=180.0),
                            Segment(length=4.0)], D=1.5)
    with pytest.raises(ValueError, match=r"segments\[1\] .* radius of 0.749 m"):
        Pipeline.from_segments([Segment(length=4.0), Segment(length=0.749 * math.pi, turn_deg=180.0),
                                Segment(length=4.0)], D=1.5)


def test_a_sloped_bend_is_judged_by_its_radius_in_plan_view():
    """On a slope the plan-view radius cos(slope) L / turn is the smaller one: 0.66 m at 30 deg vs 0.76 m level."""
    level = [Segment(length=1.2, turn_deg=90.0)]
    Pipeline.from_segments(level, D=1.5, slope_blend=0.0)
    with pytest.raises(ValueError, match=r"segments\[0\] .*slope_deg=30\) bends with a radius of 0.662 m"):
        Pipeline.from_segments([Segment(length=1.2, turn_deg=90.0, slope_deg=30.0)], D=1.5, slope_blend=0.0)


def test_a_too_short_slope_ramp_is_refused_and_a_sharp_corner_is_allowed():
    segs = [Segment(length=5.0), Segment(length=5.0, slope_deg=20.0)]
    with pytest.raises(ValueError) as err:
        Pipeline.from_segments(segs, D=1.5, slope_blend=0.1)
    msg = str(err.value)
    assert "change of slope from segments[0] (slope_deg=0) to segments[1] (slope_deg=20)" in msg
    assert "minimum D/2 = 0.75 m" in msg and "slope_blend=0.1 m" in msg
    r = float(re.search(r"radius of ([\d.]+) m", msg).group(1))
    assert r == pytest.approx(0.1 * math.cos(math.radians(20.0)) / math.sin(math.radians(20.0)), rel=0.02)
    Pipeline.from_segments(segs, D=1.5, slope_blend=0.0)                # a corner, not a bend
    Pipeline.from_segments(segs, D=1.5)                                 # the default 2 m ramp: radius 5.7 m


def test_bend_radii_match_the_sampled_curvature():
    segs = [Segment(length=5.0), Segment(length=4.0, turn_deg=40.0, slope_deg=5.0),
            Segment(length=6.0, slope_deg=-10.0), Segment(length=3.0, turn_deg=-70.0),
            Segment(length=2.5, turn_deg=20.0, slope_deg=12.0)]
    pipe = Pipeline.from_segments(segs, D=1.0, ds=0.005)
    a, b, radius, ramp = track_checks.bend_radii(pipe._axis)
    assert np.all(b > a) and a[0] == 0.0 and b[-1] == pytest.approx(pipe.length)
    t = pipe.tangents
    h = pipe.sample_spacing
    k3 = np.linalg.norm(np.diff(t, axis=0), axis=1) / h                 # 3D curvature
    psi = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
    horiz = np.hypot(*np.diff(pipe.points[:, :2], axis=0).T)
    kh = np.abs(np.diff(psi)) / horiz                                   # plan-view curvature
    assert radius.min() == pytest.approx(1.0 / max(k3.max(), kh.max()), rel=2e-3)
    assert ramp.any() and not ramp.all()
    assert np.isinf(radius[0])                                          # the first straight


# ------------------------------------------------------------------ self-overlap
def _overlap_message(segs, D=1.5, **kwargs):
    with pytest.raises(ValueError, match="comes back over itself") as err:
        Pipeline.from_segments(segs, D=D, **kwargs)
    msg = str(err.value)
    found = re.search(r"at s = ([\d.]+) m \(segments\[(\d+)\]\) and at s = ([\d.]+) m \(segments\[(\d+)\]\) "
                      r"are ([\d.e-]+) m apart in plan view, closer than the pipe diameter D = ([\d.]+) m", msg)
    assert found, msg
    s1, k1, s2, k2, dist, d = found.groups()
    assert float(s1) < float(s2) and float(dist) < float(d) == D
    return int(k1), int(k2), float(dist), msg


def test_a_square_loop_is_refused():
    corner = Segment(length=2.0, turn_deg=90.0)                          # radius 1.27 m: a fine bend
    segs = [Segment(length=10.0), corner] * 4 + [Segment(length=3.0)]
    k1, k2, dist, _ = _overlap_message(segs)
    assert k1 == 0 and k2 == 8 and dist < 0.1                           # the last run lies on the first


def test_a_spiral_of_bends_over_360_deg_is_refused():
    segs = [Segment(length=5.0, turn_deg=200.0), Segment(length=5.0, turn_deg=200.0)]   # radius 1.43 m
    k1, k2, _, _ = _overlap_message(segs)
    assert k1 == 0 and k2 == 1


def test_a_helix_passing_over_itself_is_refused_though_it_does_not_touch_in_3d():
    """One climbing turn: 10 m above its start, but its footprint closes on itself (unsupported terrain)."""
    segs = [Segment(length=30.0, turn_deg=360.0, slope_deg=20.0)]
    pipe_height = 30.0 * math.sin(math.radians(20.0))
    assert pipe_height > 10.0
    k1, k2, dist, _ = _overlap_message(segs)
    assert (k1, k2) == (0, 0) and dist < 0.05


@pytest.mark.parametrize("fraction, refused", [(0.9, True), (1.1, False)])
def test_two_runs_side_by_side_closer_than_D_are_refused(fraction, refused):
    """Out, back and out again (two left U-turns of radii 3 m and R2): the third run passes fraction * D beside
    the first."""
    D, R = 1.5, 3.0
    R2 = 0.5 * (2 * R - fraction * D)
    segs = [Segment(length=10.0), Segment(length=math.pi * R, turn_deg=180.0), Segment(length=5.0),
            Segment(length=math.pi * R2, turn_deg=180.0), Segment(length=3.0)]
    if not refused:
        pipe = Pipeline.from_segments(segs, D=D)
        assert pipe.point_at(pipe.length)[1] == pytest.approx(fraction * D)
        return
    k1, k2, dist, _ = _overlap_message(segs, D=D)
    assert (k1, k2) == (0, 4) and dist == pytest.approx(fraction * D, abs=D / 250)


def _axis(segs, D):
    """The sampled centreline of ``segs`` without the checks (as Pipeline samples it, ds = 5 cm)."""
    lengths = np.array([seg.length for seg in segs])
    joints = np.concatenate([[0.0], np.cumsum(lengths)])
    return centreline.sample_axis(lengths, joints, [seg.turn_deg for seg in segs], [seg.slope_deg for seg in segs],
                                  0.0, 2.0, np.array([0.0, 0.0, 0.5 * D]), 0.05)


def test_plan_overlap_agrees_with_all_pairs():
    rng = np.random.default_rng(1)
    cases = [(Pipeline.paper_sim_track()._axis, 1.5), (Pipeline.cf_bend()._axis, 0.2)]
    for _ in range(12):        # bends of radius >= 0.76 m, loops or not
        segs = [Segment(length=float(rng.uniform(2.0, 8.0)), turn_deg=float(rng.uniform(-150.0, 150.0)))
                for _ in range(6)]
        cases.append((_axis(segs, 1.5), 1.5))
    outcomes = set()
    for axis, D in cases:
        _, x, y, sigma = track_checks.plan_points(axis, D / 8)
        gap = 0.5 * math.pi * D
        d = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
        d[(sigma[None, :] - sigma[:, None]) <= gap] = np.inf
        hit = track_checks.plan_overlap(x, y, sigma, D, gap)
        outcomes.add(hit is None)
        if d.min() < D:
            assert hit is not None and hit[2] == pytest.approx(d.min()) and d[hit[0], hit[1]] == hit[2]
        else:
            assert hit is None
    assert outcomes == {True, False}                                   # both kinds of track were tried


# ------------------------------------------------------------------ every track builds
#: The tracks that tests, notebooks and widgets build themselves (the presets are added below).
_CUSTOM_TRACKS = {
    # tests/test_pipeline.py
    "mixed": {"segments": [Segment(length=5.0), Segment(length=4.0, turn_deg=40.0, slope_deg=5.0),
                           Segment(length=6.0, slope_deg=-10.0), Segment(length=3.0, turn_deg=-70.0),
                           Segment(length=2.5, turn_deg=20.0, slope_deg=12.0)],
              "D": 1.0, "start": (1.0, -2.0, 0.5), "heading_deg": 30.0},
    "sharp corners": {"segments": [Segment(length=3.0, slope_deg=10.0),
                                   Segment(length=2.0, slope_deg=-20.0, turn_deg=45.0), Segment(length=4.0),
                                   Segment(length=1.5, slope_deg=30.0)], "D": 0.5, "slope_blend": 0.0, "ds": 0.02},
    "steep": {"segments": [Segment(length=10.0, slope_deg=30.0)], "D": 1.0, "slope_blend": 0.0},
    "up": {"segments": [Segment(length=10.0)], "D": 0.4, "heading_deg": 90.0},
    # tests/test_simulate.py, tests/test_plots_sim.py, tests/test_plots_vmpc.py
    "simulate": {"segments": [Segment(length=6.0), Segment(length=6.0, turn_deg=20.0, slope_deg=5.0)], "D": 1.5},
    "plots_sim": {"segments": [Segment(length=6.0), Segment(length=8.0, turn_deg=40.0)], "D": 1.5},
    "plots_vmpc": {"segments": [Segment(length=3.0), Segment(length=4.0, slope_deg=8.0)], "D": 1.5},
    # notebooks/08_terrain_adaptive_velocity.ipynb, quick and full
    "nb08 quick": {"segments": [Segment(length=4.0), Segment(length=6.0, slope_deg=10.0),
                                Segment(length=6.0, slope_deg=-10.0), Segment(length=4.0)]},
    "nb08 full": {"segments": [Segment(length=6.0), Segment(length=10.0, slope_deg=10.0),
                               Segment(length=10.0, slope_deg=-10.0), Segment(length=6.0)]},
}


def _preset_tracks():
    tracks = {f"paper_sim_track({n})": Pipeline.paper_sim_track(n) for n in range(1, 9)}
    tracks |= {"straight()": Pipeline.straight(), "cf_straight": Pipeline.cf_straight(), "cf_bend": Pipeline.cf_bend()}
    # the straights of the widgets, the teaching modules and the tests (lengths 6-64 m, D = 1.5 m)
    tracks |= {f"straight({L:g})": Pipeline.straight(L, 1.5) for L in (6.0, 8.0, 10.0, 12.0, 15.0, 20.0)}
    return tracks


def test_every_preset_and_custom_track_builds():
    tracks = _preset_tracks()
    tracks |= {name: Pipeline.from_segments(**kw) for name, kw in _CUSTOM_TRACKS.items()}
    for name, pipe in tracks.items():
        assert pipe.length > 0, name
        assert pickle.loads(pickle.dumps(pipe)).length == pipe.length   # the rebuilt copy passes too


def test_every_scenario_builds():
    built = [scenarios.paper_sim(), scenarios.paper_sim(wind=True, sigma2=0.01)]
    built += [scenarios.paper_real(case) for case in scenarios.PAPER_REAL_CASES]
    # lazy: the widgets need ipywidgets, only this test imports them
    from vs_lib.widgets import studio, vmpc
    built.append(studio.default_scenario())
    built.append(scenarios.paper_sim(pipeline=Pipeline.straight(vmpc.PANEL_PIPE_LENGTH, 1.5)))
    for sc in built:
        assert sc.pipeline.length > sc.start_s


# ------------------------------------------------------------------ field paths of the panels
@dataclasses.dataclass(frozen=True)
class Gains:
    gain: tuple = (0.6, 0.6)
    rate: float = 10.0


@dataclasses.dataclass(frozen=True)
class Config:
    ibvs: Gains = Gains()
    t_max: float = 5.0
    empty: tuple = ()
    scenario: object = None


def test_good_paths_still_work():
    cfg = Config()
    assert get_path(cfg, "ibvs.gain[1]") == 0.6 and get_path(cfg, "t_max") == 5.0
    new = replace_paths(cfg, {"ibvs.gain[0]": 0.3, "ibvs.rate": 20.0, "t_max": 3.0})
    assert new.ibvs == Gains((0.3, 0.6), 20.0) and new.t_max == 3.0 and cfg.ibvs.gain == (0.6, 0.6)
    sc = replace_path(Config(scenario=scenarios.paper_sim(pipeline=Pipeline.straight(10.0))),
                      "scenario.camera_sensor.rate_hz", 10.0)
    assert get_path(sc, "scenario.camera_sensor.rate_hz") == 10.0


@pytest.mark.parametrize("fn", ["get", "replace"])
def test_an_index_out_of_range_names_path_part_and_range(fn):
    with pytest.raises(ValueError) as err:
        get_path(Config(), "ibvs.gain[5]") if fn == "get" else replace_path(Config(), "ibvs.gain[5]", 1.0)
    msg = str(err.value)
    assert msg.startswith("bad field path 'ibvs.gain[5]' at 'gain[5]': index 5 out of range 0..1 for 'gain' "
                          "(a tuple of 2"), msg
    with pytest.raises(ValueError, match=r"'empty\[0\]': index 0 out of range \(none: it is empty\)"):
        get_path(Config(), "empty[0]") if fn == "get" else replace_path(Config(), "empty[0]", 1.0)


@pytest.mark.parametrize("fn", ["get", "replace"])
def test_an_unknown_field_names_path_part_and_fields(fn):
    with pytest.raises(ValueError) as err:
        get_path(Config(), "ibvs.foo") if fn == "get" else replace_path(Config(), "ibvs.foo", 1.0)
    assert str(err.value) == "bad field path 'ibvs.foo' at 'foo': Gains has no field 'foo'; fields: gain, rate"


@pytest.mark.parametrize("fn", ["get", "replace"])
@pytest.mark.parametrize("path, message", [
    ("t_max.x", r"'t_max.x' at 'x': Config.t_max is of type float, which has no fields"),
    ("t_max[0]", r"'t_max\[0\]' at 't_max\[0\]': Config.t_max is of type float, not a tuple"),
    ("ibvs..gain", r"'ibvs..gain' at '': each part must be a field name"),
    ("ibvs.", r"'ibvs.' at '': each part must be a field name"),
    ("ibvs.gain[-1]", r"'ibvs.gain\[-1\]' at 'gain\[-1\]': each part must be a field name"),
    ("scenario.x", r"'scenario.x' at 'x': Config.scenario is of type NoneType, which has no fields"),
])
def test_other_bad_paths_name_path_and_part(fn, path, message):
    with pytest.raises(ValueError, match=r"^bad field path " + message):
        get_path(Config(), path) if fn == "get" else replace_path(Config(), path, 1.0)


def test_a_path_that_is_not_a_string_is_a_type_error():
    with pytest.raises(TypeError, match="a field path must be a str"):
        get_path(Config(), 3)
    with pytest.raises(TypeError, match="a field path must be a str"):
        replace_paths(Config(), {("ibvs", "rate"): 1.0})
