"""The compiled silhouette (vs_lib.sensing.silhouette_compiled) gives the NumPy reference's floats to the bit.

:func:`vs_lib.sensing.silhouette.observe_pipeline` reads the edges with
:func:`~vs_lib.sensing.silhouette_compiled.silhouette_on_rows_compiled` where a C
compiler is available; :func:`~vs_lib.sensing.silhouette.silhouette_on_rows` is the
reference. These tests compare the two on random poses around three tracks
(bends, slopes, a tight bend; partial and empty views, the camera inside the
pipe, rows in the gaps at bends), on a mission's poses and on special poses:
the same bits where finite, NaN at the same places, the same statuses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from view_tracks import TRACKS

from vs_lib import sim
from vs_lib.model.camera import Camera
from vs_lib.model.compile_cache import find_compiler
from vs_lib.model.features import FeatureRows
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing import silhouette_compiled
from vs_lib.sensing.silhouette import (
    FULL,
    NONE,
    PARTIAL,
    observe_pipeline,
    silhouette_on_rows,
)
from vs_lib.sim import scenarios
from vs_lib.sim.runner import piece_starts, pieces_in_view, view_half_width
from vs_lib.world.pipeline import Pipeline, Segment

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler on this machine")

#: Random poses per track.
N_POSES = 1500


def _random_poses(pipe: Pipeline, rng: np.random.Generator, n: int):
    """Arc lengths, positions and attitudes: heights 0-5 D (inside and below the pipe's top too),
    lateral offsets of about 1.5 D, yaws of up to about +-90 deg (the pipe edge-on across the image),
    tilts of about 25 deg, and some poses upside down."""
    s = rng.uniform(-2.0, pipe.length + 2.0, n)
    height = rng.uniform(0.0, 5.0, n) * pipe.D
    lateral = rng.normal(0.0, 1.5, n) * pipe.D
    yaw = rng.normal(0.0, 0.8, n)
    roll = rng.normal(0.0, 0.45, n) + np.where(rng.uniform(size=n) < 0.05, math.pi, 0.0)
    pitch = rng.normal(0.0, 0.45, n)
    poses = [pipe.pose_above(min(max(s[k], 0.0), pipe.length), height[k], lateral[k], yaw[k], roll[k], pitch[k])
             for k in range(n)]
    return s, np.array([p for p, _ in poses]), np.array([R for _, R in poses])


def _assert_same_floats(got, expected, what):
    """Equal bits where finite, NaN at the same places."""
    got, expected = np.asarray(got, dtype=float), np.asarray(expected, dtype=float)
    assert got.shape == expected.shape, what
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected), err_msg=what)
    fin = ~np.isnan(expected)
    np.testing.assert_array_equal(got[fin].view(np.int64), expected[fin].view(np.int64), err_msg=what)


def _compare_pose(camera, p_WB, R_WB, a, b, radius, ys):
    p_WC, R_WC = camera.pose_in_world(p_WB, R_WB)
    fast = silhouette_compiled.silhouette_on_rows_compiled(p_WC, R_WC, a, b, radius, ys)
    assert fast is not None
    ref = silhouette_on_rows(camera, p_WB, R_WB, a, b, radius, ys)
    _assert_same_floats(fast[0], ref[0], "x")
    _assert_same_floats(fast[1], ref[1], "depth")
    return ref[0]


def test_the_compiled_path_is_on_and_reproduces_numpys_products():
    lib, modes = silhouette_compiled.load()
    assert lib is not None, modes
    assert len(modes) == 2 and all(m in silhouette_compiled.PRODUCT_MODES.values() for m in modes)


@pytest.mark.parametrize("track", sorted(TRACKS))
def test_compiled_silhouette_equals_the_reference_on_random_poses(track):
    build_pipe, build_camera = TRACKS[track]
    pipe, camera = build_pipe(), build_camera()
    rows = FeatureRows.for_camera(camera)
    ys = rows.normalized(camera)
    a, b = pipe.pieces()
    rng = np.random.default_rng(20261217)
    s, p_WB, R_WB = _random_poses(pipe, rng, N_POSES)
    lo, hi = pieces_in_view(piece_starts(a, b), s, 1.0 + 3.0 * pipe.D)
    n_rows_hit = n_partial_rows = 0
    for k in range(N_POSES):
        x = _compare_pose(camera, p_WB[k], R_WB[k], a[lo[k]:hi[k]], b[lo[k]:hi[k]], 0.5 * pipe.D, ys)
        n_rows_hit += int(np.isfinite(x).all(axis=0).sum())
        n_partial_rows += int((np.isfinite(x).sum(axis=0) == 1).sum())
        if k % 10 == 0:   # and over all the pieces, as the plots call it, on one more row
            _compare_pose(camera, p_WB[k], R_WB[k], a, b, 0.5 * pipe.D, (*ys, rng.uniform(-0.5, 0.5)))
    assert n_rows_hit > N_POSES // 2 and n_rows_hit < 2 * N_POSES   # rows with the pipe, and rows without


def test_compiled_silhouette_in_the_gaps_at_bends():
    """Poses right above the bends of a coarse pipe, rows swept across the bend: the gap branch's rows."""
    segs = [Segment(length=5.0), Segment(length=4.0, turn_deg=80.0), Segment(length=4.0, turn_deg=-80.0),
            Segment(length=5.0, slope_deg=25.0)]
    pipe = Pipeline.from_segments(segs, D=1.0, ds=0.5, name="bends")   # coarse pieces: wide gaps at the bends
    camera = Camera.paper_sim()
    a, b = pipe.pieces()
    rng = np.random.default_rng(5)
    for _ in range(400):
        s = rng.uniform(4.0, 14.0)
        p_WB, R_WB = pipe.pose_above(s, rng.uniform(0.8, 3.0), rng.normal(0.0, 0.3), rng.normal(0.0, 0.5),
                                     rng.normal(0.0, 0.2), rng.normal(0.0, 0.2))
        _compare_pose(camera, p_WB, R_WB, a, b, 0.5 * pipe.D, np.linspace(-0.6, 0.6, 13))


@pytest.mark.parametrize("n_pieces", [1, 2])
def test_compiled_silhouette_with_one_or_two_pieces_in_view(n_pieces):
    """One piece: NumPy's products are gemv's (one row), which may sum unlike gemm's; two: gemm's."""
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    ys = FeatureRows.for_camera(camera).normalized(camera)
    a, b = pipe.pieces()
    starts = piece_starts(a, b)
    rng = np.random.default_rng(17 + n_pieces)
    n_hit = 0
    for _ in range(300):
        s = rng.uniform(2.0, 60.0)
        i = int(np.searchsorted(starts, s)) - 1
        p_WB, R_WB = pipe.pose_above(s, rng.uniform(0.5, 3.0), rng.normal(0.0, 0.3), rng.normal(0.0, 0.4),
                                     rng.normal(0.0, 0.1), rng.normal(0.0, 0.1))
        x = _compare_pose(camera, p_WB, R_WB, a[i:i + n_pieces], b[i:i + n_pieces], 0.5 * pipe.D,
                          (*ys, *rng.uniform(-0.3, 0.3, 3)))
        n_hit += int(np.isfinite(x).any())
    assert n_hit > 30          # the piece crosses some of the rows: the products mattered


def test_compiled_silhouette_on_a_missions_poses():
    sc = scenarios.paper_sim(t_max=4)
    res = sim.run(sc, "ibvs", seed=3)
    log, pipe = res.log, sc.pipeline
    a, b = pipe.pieces()
    lo, hi = pieces_in_view(piece_starts(a, b), log.s, view_half_width(sc))
    ys = sc.rows.normalized(sc.camera)
    rng = np.random.default_rng(11)
    for k in range(log.t.size):
        R = rotation_wb(log.psi[k])
        _compare_pose(sc.camera, log.p[k], R, a[lo[k]:hi[k]], b[lo[k]:hi[k]], 0.5 * pipe.D, ys)
        # and perturbed: position by ~0.3 m, attitude by ~0.1 rad
        R_pert = rotation_wb(log.psi[k] + rng.normal(0.0, 0.1, 3))
        _compare_pose(sc.camera, log.p[k] + rng.normal(0.0, 0.3, 3), R_pert, a[lo[k]:hi[k]], b[lo[k]:hi[k]],
                      0.5 * pipe.D, ys)


def test_observe_pipeline_with_and_without_the_compiled_path(monkeypatch):
    """Every field and the status of observe_pipeline are the reference path's, for all three statuses."""
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    rows = FeatureRows.for_camera(camera)
    a, b = pipe.pieces()
    s, p_WB, R_WB = _random_poses(pipe, np.random.default_rng(3), 300)
    lo, hi = pieces_in_view(piece_starts(a, b), s, 1.0 + 3.0 * pipe.D)
    special = [pipe.pose_above(10.0, 0.0), pipe.pose_above(10.0, 0.3 * pipe.D, lateral=0.8 * pipe.D),
               pipe.pose_above(10.0, 2.4, lateral=30.0), pipe.pose_above(20.0, 2.4, yaw_offset=math.pi / 2),
               pipe.pose_above(30.0, 2.4, roll=math.pi), pipe.pose_above(40.0, 2.4)]
    poses = [(p_WB[k], R_WB[k], lo[k], hi[k]) for k in range(len(s))]
    poses += [(p, R, 0, a.shape[0]) for p, R in special]
    fast = [observe_pipeline(camera, p, R, a[i:j], b[i:j], pipe.D, rows) for p, R, i, j in poses]
    monkeypatch.setitem(silhouette_compiled._STATE, "lib", None)
    monkeypatch.setitem(silhouette_compiled._STATE, "how", "off in this test")
    assert silhouette_compiled.silhouette_on_rows_compiled(*camera.pose_in_world(*special[-1]), a, b, 0.5, (0.0,)) \
        is None
    with np.errstate(invalid="ignore"):   # the reference's inf * 0 on pieces it then masks out (camera inside)
        ref = [observe_pipeline(camera, p, R, a[i:j], b[i:j], pipe.D, rows) for p, R, i, j in poses]
    for v_fast, v_ref in zip(fast, ref):
        assert v_fast.status == v_ref.status
        for name in ("edge_x", "eta1", "eta2", "z", "chi", "rho", "rho_f"):
            _assert_same_floats(getattr(v_fast, name), getattr(v_ref, name), name)
    assert {v.status for v in ref} == {FULL, PARTIAL, NONE}
    assert ref[-1].status == FULL and ref[-4].status == NONE


def test_inputs_the_compiled_code_does_not_take_go_to_the_reference():
    pipe, camera = Pipeline.paper_sim_track(), Camera.paper_sim()
    a, b = pipe.pieces()
    p_WC, R_WC = camera.pose_in_world(*pipe.pose_above(10.0, 2.4))
    a_nan = a.copy()
    a_nan[3, 0] = np.nan
    a_zero = a.copy()
    a_zero[3] = b[3]
    for args in ((a_nan, b), (a_zero, b), (a[:0], b[:0]), (a[:, :2], b[:, :2])):
        assert silhouette_compiled.silhouette_on_rows_compiled(p_WC, R_WC, *args, 0.5, (0.0, 0.1)) is None
    assert silhouette_compiled.silhouette_on_rows_compiled(p_WC * np.nan, R_WC, a, b, 0.5, (0.0,)) is None
    assert silhouette_compiled.silhouette_on_rows_compiled(p_WC, R_WC, a, b, 0.5, (0.0,)) is not None
