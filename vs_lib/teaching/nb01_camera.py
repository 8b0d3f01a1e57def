"""The exercises of notebook 01 (notebooks/01_camera_and_line_feature.ipynb): the line feature and the depth.

``line-feature`` writes the line feature (theta, r) through two midline
points; ``depth-from-width`` the depth of a midline point from the pipe's
apparent width. Both are checked against :mod:`vs_lib.model.features` on
seeded random inputs. Importing this module registers them with
:mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib.model.features import depth_from_width, line_feature
from vs_lib.teaching.exercises import Exercise, _compare, _rng, register


def _eta_samples(rng, n=6):
    out = []
    for _ in range(n):
        y1, y2 = 0.0, -0.45
        x1, x2 = rng.uniform(-0.4, 0.4, 2)
        out.append((np.array([x1, y1]), np.array([x2, y2])))
    return out


def _check_line_feature(fn):
    samples = _eta_samples(_rng("line-feature"))
    mistakes = [("theta in degrees", lambda a, b: np.array([math.degrees(line_feature(a, b)[0]),
                                                            line_feature(a, b)[1]])),
                ("theta without the pi/2 offset", lambda a, b: line_feature(a, b) - np.array([math.pi / 2, 0])),
                ("r with the wrong sign", lambda a, b: line_feature(a, b) * np.array([1.0, -1.0]))]
    return _compare(fn, line_feature, samples, ("eta1", "eta2"), mistakes=mistakes)


register(Exercise(
    "line-feature", "01_camera_and_line_feature", "line feature",
    "Write line_feature(eta1, eta2) -> (theta, r): the line feature of Eq. (5) of the line through two midline "
    "points eta1 = (x1, y1), eta2 = (x2, y2) (normalized coordinates, on different rows), on the branch of "
    "Section 3 (theta in (0, pi)).",
    "theta = pi/2 + atan((x2 - x1)/(y2 - y1)), in radians, equals pi/2 for an upright line; r = x sin(theta) + "
    "y cos(theta) at either point is the signed distance of the line from the image centre.",
    _check_line_feature, points=2, forbidden=("vs_lib.model.features.line_feature",)))


def _depth_ref(rho, D, fu):
    """The library's depth, looked up by name when the check runs (tests/test_exercise_sandbox.py patches it)."""
    return depth_from_width(rho, D, fu)


def _check_depth(fn):
    rng = _rng("depth-from-width")
    samples = [(float(rng.uniform(100, 600)), float(rng.uniform(0.1, 2.0)), float(rng.uniform(300, 900)))
               for _ in range(6)]
    mistakes = [("D / rho (the focal length left out: rho is in pixels)", lambda r, D, f: depth_from_width(r, D, 1.0)),
                ("rho / (fu D) (inverted)", lambda r, D, f: 1.0 / depth_from_width(r, D, f)),
                ("D in millimetres", lambda r, D, f: 1000.0 * depth_from_width(r, D, f))]
    return _compare(fn, _depth_ref, samples, ("rho", "D", "fu"), mistakes=mistakes)


register(Exercise(
    "depth-from-width", "01_camera_and_line_feature", "line feature",
    "Write depth(rho, D, fu) -> z: the depth (m) of a midline point from the pipe's apparent width rho (px), "
    "its diameter D (m) and the focal length fu (px) (Eq. 6).",
    "similar triangles: a width D at depth z appears fu D / z pixels wide.",
    _check_depth, points=1, forbidden=("vs_lib.model.features.depth_from_width",)))
