"""Wrong answers for the exercises of notebooks 02, 03, 06 and 09, with the fragments their feedback must contain.

tests/test_exercises.py adds them to its own list: every exercise needs two or more.
"""

from __future__ import annotations

import numpy as np

from vs_lib import model
from vs_lib.teaching import instructor

# (exercise, wrong answer, fragments the feedback must contain)
WRONG_B = [
    ("chi-jacobian", lambda eta: instructor.reference("chi-jacobian")(eta).T, ["shape (4, 2)", "transpose"]),
    ("chi-jacobian", lambda eta: -instructor.reference("chi-jacobian")(eta), ["row 1, column 1", "opposite sign"]),
    ("twist-map", lambda psi, cam: model.twist_map_T_paper(psi, cam), ["row 1, column 4", "printed in the paper"]),
    ("twist-map", lambda psi, cam: instructor.reference("twist-map")(psi, cam).T, ["row", "column"]),
    ("camera-twist", lambda psi, nu, cam: model.twist_map_T(psi, cam) @ nu, ["entry", "T nu instead of T^-1 nu"]),
    ("camera-twist", lambda psi, nu, cam: instructor.reference("camera-twist")(psi, nu, cam) * 2, ["entry 1"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + t * (J @ np.r_[n[3:], n[:3]]), ["nu ordered [omega; v]"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + J @ n, ["step T_s left out"]),
    ("measurement-noise", lambda f, R0, R1: np.diag(R1 if f else R0), ["R0 and R1 swapped"]),
    ("measurement-noise", lambda f, R0, R1: np.asarray(R0 if f else R1), ["shape (5,)"]),
]
