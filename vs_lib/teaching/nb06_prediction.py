"""The exercises of notebook 06 (notebooks/06_feature_prediction.ipynb): predicting the feature between frames.

``prediction-step`` writes one step of the feature prediction (Eq. 16),
checked against :meth:`vs_lib.estimation.eskf.FeaturePredictor.predict`;
``measurement-noise`` the switched measurement-noise covariance (Eq. 17),
checked against the ``R_k`` that one step of :class:`vs_lib.estimation.eskf.ESKF`
uses; ``detection-failure`` is a conceptual choice on the detection failures of
the paper's Fig. 10 (its key is the instructor's, see
vs_lib/teaching/exercises.py for how a choice is recorded and graded).
Importing this module registers them with :mod:`vs_lib.teaching.exercises`.
"""

from __future__ import annotations

import math

import numpy as np

from vs_lib.estimation.eskf import ESKF, ESKFParams, FeaturePredictor
from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows, points_from_chi
from vs_lib.teaching.exercises import Exercise, Wrong, _compare, _rng, register


def _library_predict(chi_p, J, nu, ts):
    """One tick of the library's predictor from ``chi_p`` with the frozen ``J`` (its state set directly)."""
    pred = FeaturePredictor(Camera.paper_sim())
    pred.chi_p, pred.J = np.array(chi_p, dtype=float), np.array(J, dtype=float)
    return pred.predict(ts, nu)


def _check_prediction(fn):
    rng = _rng("prediction-step")
    samples = [(rng.normal(size=2) * [0.1, 0.1] + [math.pi / 2, 0], rng.normal(size=(2, 6)), rng.normal(size=6),
                float(rng.uniform(0.005, 0.02))) for _ in range(5)]
    mistakes = [("nu ordered [omega; v]", lambda c, J, n, t: _library_predict(c, J, np.r_[n[3:], n[:3]], t)),
                ("the step T_s left out", lambda c, J, n, t: _library_predict(c, J, n, 1.0))]
    return _compare(fn, _library_predict, samples, ("chi_p", "J", "nu", "ts"), mistakes=mistakes)


register(Exercise(
    "prediction-step", "06_feature_prediction", "feature prediction",
    "Write predict(chi_p, J, nu, ts) -> chi_p_next (2,): one tick of the feature prediction between frames "
    "(Eq. 16, second line), with the image Jacobian J (2, 6) frozen at the last reliable frame and "
    "nu = [v_W; omega_B] from the state measurement.",
    "Euler integration of the image kinematics chi_dot = J nu (Eq. 8) over one tick of ts seconds, from chi_p.",
    _check_prediction, points=1,
    forbidden=("vs_lib.estimation.eskf.FeaturePredictor.predict",)))


def _filter_R_k(fresh, R0, R1):
    """The ``R_k`` (5, 5) that one step of the library's ESKF uses with this ``fresh`` flag (Eq. 17).

    The filter has no function that returns ``R_k`` alone: it picks it inside its update and keeps it with the
    step's prior for the NIS (``_nis_of``), which is read here after one step from a level hover.
    """
    cam = Camera.paper_sim()
    y1, y2 = FeatureRows.for_camera(cam).normalized(cam)
    f = ESKF(ESKFParams(R0=tuple(map(float, R0)), R1=tuple(map(float, R1))), cam, 1.5, (y1, y2))
    chi = np.array([math.pi / 2, 0.0])
    f.reset(chi, np.zeros(3))
    eta = np.concatenate(points_from_chi(chi, y1, y2))
    f.step(0.01, np.r_[chi, np.zeros(3)], np.array([0.0, 0.0, 0.0, 1.5 * 9.81]), np.zeros(3), eta=eta,
           z=np.array([2.0, 2.0]), fresh=bool(fresh))
    return np.array(f._nis_of[1])


def _check_rk(fn):
    rng = _rng("measurement-noise")
    samples = []
    for i in range(6):
        R0 = rng.uniform(0.001, 0.01, 5)
        samples.append((bool(i % 2), R0, R0 + rng.uniform(0.01, 0.1, 5)))
    mistakes = [("R0 and R1 swapped", lambda f, a, b: _filter_R_k(not f, a, b)),
                ("a vector instead of the diagonal matrix", lambda f, a, b: np.diag(_filter_R_k(f, a, b)))]
    return _compare(fn, _filter_R_k, samples, ("fresh", "R0", "R1"), mistakes=mistakes)


register(Exercise(
    "measurement-noise", "06_feature_prediction", "feature prediction",
    "Write R_k(fresh, R0, R1) -> (5, 5): the measurement-noise covariance the ESKF uses at a tick (Eq. 17), for a "
    "tick whose chi was detected in a fresh reliable frame (fresh=True) or predicted by Eq. (16) (fresh=False); "
    "R0 and R1 are the two diagonals, given as vectors.",
    "a prediction is less trustworthy than a detection, and R1 >= R0; the filter adds R_k to a (5, 5) matrix, "
    "so return the diagonal matrix (np.diag).",
    _check_rk, points=1))


# ------------------------------------------------------------- detection-failure (choice)
#: The options of the choice ``detection-failure`` (also printed in the notebook).
FAILURE_OPTIONS = {
    "a": "the last reliable chi, held unchanged (a zero-order hold) until the detector delivers a reliable frame "
         "again: an old measurement is better than none",
    "b": "the detected chi of those frames all the same, weighted with R0 like any other frame: the ESKF "
         "averages their error out over the next ticks",
    "c": "the ESKF's estimate, measured on those ticks by chi_p: the last reliable chi pushed forward with J nu "
         "(Eq. 16), weighted with the larger R1 (Eq. 17)",
    "d": "the chi that the VMPC's last plan predicted for this tick, open loop on its own model, with the ESKF "
         "paused until a reliable frame comes back",
}

#: What ESKF-PRE does with a failed detection, as implemented (vs_lib.estimation.feature_estimator).
_FAILURE_MECHANISM = (
    "In ESKF-PRE a frame that the detector flags unreliable (an edge lost, Fig. 10 left) or whose chi the "
    "innovation gate refuses (a false edge far from the estimate, Fig. 10 right) counts as no frame. The "
    "predictor then carries chi_p forward from the last reliable frame with the frozen J and the fast "
    "measurements of v_W and omega_B (Eq. 16), the ESKF takes that as its chi measurement with the larger R1 "
    "(Eq. 17) and keeps estimating the disturbance, and the VMPC starts every plan from the filter's estimate. "
    "Nothing waits for the camera, nothing trusts the failed detection, and nothing is held still while the "
    "vehicle moves.")


def _choice_letter(answer) -> str:
    if not isinstance(answer, str) or answer.strip().strip("()").lower() not in FAILURE_OPTIONS:
        raise Wrong(f"answer with one letter among {', '.join(repr(k) for k in FAILURE_OPTIONS)} (a string); "
                    f"got {answer!r}.")
    return answer.strip().strip("()").lower()


def _check_failure_choice(answer):
    letter = _choice_letter(answer)
    return (f"recorded: ({letter}) {FAILURE_OPTIONS[letter]}. The autograder compares it with the instructor's "
            f"key.")


def _grade_failure_choice(answer, key):
    letter, right = _choice_letter(answer), _choice_letter(key)
    if letter == right:
        return f"({letter}) is right. {_FAILURE_MECHANISM}"
    raise Wrong(f"you chose ({letter}): {FAILURE_OPTIONS[letter]}. The key is ({right}): {FAILURE_OPTIONS[right]}. "
                f"{_FAILURE_MECHANISM}")


register(Exercise(
    "detection-failure", "06_feature_prediction", "feature prediction",
    "For some frames the detector loses one edge of the pipe (flagged unreliable) or, in severe noise, finds a "
    "false edge far from the estimate, as in the paper's Fig. 10. What does ESKF-PRE-VMPC use for chi on those "
    "ticks? Answer one letter: "
    + "; ".join(f"({k}) {v}" for k, v in FAILURE_OPTIONS.items()) + ".",
    "Section 2 (the three details below Eq. 16) and Section 5 (the innovation gate) say what an unreliable or "
    "refused frame becomes; Section 8 shows the result.",
    _check_failure_choice, points=1, kind="choice", grade=_grade_failure_choice))
