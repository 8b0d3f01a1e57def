"""Wrong answers for the exercises of notebooks 02, 03, 06 and 09, with the fragments their feedback must contain.

tests/test_exercises.py adds them to its own list: every exercise needs two or more. The wrong answers are built on
the references (``instructor.reference``) or on library functions the exercise does not forbid.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib import model
from vs_lib.model.features import line_feature
from vs_lib.teaching import instructor


def _ref(key):
    return instructor.reference(key)


def _theta_held(eta):          # the r row differentiated as if theta were a constant
    th = line_feature(eta[:2], eta[2:])[0]
    return np.vstack([_ref("chi-jacobian")(eta)[0], [math.sin(th), math.cos(th), 0.0, 0.0]])


def _li(y1, y2, z1, z2):
    return _ref("line-interaction")(y1, y2, z1, z2)


def _li_entry(y1, y2, z1, z2, i, j, factor):
    M = _li(y1, y2, z1, z2).copy()
    M[i, j] = factor * M[i, j]
    return M


def _li_with_x1(y1, y2, z1, z2):       # the general point left in: x1 not substituted
    import sympy as sp
    M = _li(y1, y2, z1, z2).copy()
    M[1, 4] = M[1, 4] + sp.Symbol("x1", real=True) ** 2
    return M


# (exercise, wrong answer, fragments the feedback must contain)
WRONG_B = [
    ("chi-jacobian", lambda eta: _ref("chi-jacobian")(eta).T, ["shape (4, 2)", "transpose"]),
    ("chi-jacobian", lambda eta: -_ref("chi-jacobian")(eta), ["row 1, column 1", "opposite sign"]),
    ("chi-jacobian", _theta_held, ["row 2", "theta held fixed"]),
    ("twist-map", lambda psi, cam: model.twist_map_T_paper(psi, cam), ["row 1, column 4", "printed in the paper"]),
    ("twist-map", lambda psi, cam: _ref("twist-map")(psi, cam).T, ["row", "column", "the transpose"]),
    ("camera-twist", lambda psi, nu, cam: model.twist_map_T(psi, cam) @ nu, ["entry", "T nu instead of T^-1 nu"]),
    ("camera-twist", lambda psi, nu, cam: _ref("camera-twist")(psi, nu, cam) * 2, ["entry 1"]),
    ("camera-twist", lambda psi, nu, cam: np.r_[cam.R_BC.T @ model.rotation_wb(psi).T @ nu[:3], cam.R_BC.T @ nu[3:]],
     ["entry", "lever arm t_BC left out"]),
    ("line-interaction", lambda y1, y2, z1, z2: _li(y1, y2, z2, z1), ["depths z1 and z2 swapped"]),
    ("line-interaction", lambda y1, y2, z1, z2: _li_entry(y1, y2, z1, z2, 1, 0, -1), ["row 2, column 1",
                                                                                      "wrong sign"]),
    ("line-interaction", lambda y1, y2, z1, z2: _li_entry(y1, y2, z1, z2, 0, 0, 2), ["row 1, column 1",
                                                                                     "constant factor 2"]),
    ("line-interaction", _li_with_x1, ["symbols x1", "x1 = x2 = 0"]),
    ("line-interaction", lambda y1, y2, z1, z2: _li(y1, y2, z1, z2).T, ["shape (6, 2)", "transpose"]),
    ("line-interaction", lambda y1, y2, z1, z2: "J", ["SymPy Matrix"]),
    ("wind-push", ("-y", "+"), ["flight says (+y, +)", "blown", "drag acts on the air-relative velocity"]),
    ("wind-push", ("+y", "0"), ["flight says (+y, +)", "r averages +", "camera rolls with it"]),
    ("wind-push", "+y", ["pair of strings"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + t * (J @ np.r_[n[3:], n[:3]]), ["nu ordered [omega; v]"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + J @ n, ["step T_s left out"]),
    ("measurement-noise", lambda f, R0, R1: np.diag(R1 if f else R0), ["R0 and R1 swapped"]),
    ("measurement-noise", lambda f, R0, R1: np.asarray(R0 if f else R1), ["shape (5,)"]),
    ("detection-failure", "e", ["one letter among"]),
    ("detection-failure", 3, ["one letter among", "got 3"]),
    ("horizon-decrease", "a", ["you predicted (a)", "the run says (b)", "by at least the stage cost on 0 %"]),
    ("horizon-decrease", "c", ["you predicted (c)", "J* fell on 100 %", "long horizon"]),
    ("terminal-tune", (0.0, 2.0), ["Eq. (27) fails on", "Raise kappa"]),
    ("terminal-tune", (0.2, 2.0), ["bound", "held on 90 %", "Raise kappa"]),
    ("terminal-tune", (5.0, 2.0), ["costs too much", "Lower kappa"]),
    ("terminal-tune", (0.2, 3.0), ["Shorten N"]),
    ("terminal-tune", (0.9, 2.5), ["whole number"]),
]

#: Wrong letters of the choices, graded against the instructor's key (``exercises.grade(key, answer, solution)``):
#: (exercise, answer, fragments the autograder's feedback must contain).
WRONG_CHOICES_B = [
    ("detection-failure", "a", ["you chose (a)", "The key is (c)", "counts as no frame", "R1"]),
    ("detection-failure", "b", ["you chose (b)", "innovation gate refuses"]),
    ("detection-failure", "d", ["you chose (d)", "starts every plan from the filter's estimate"]),
]
