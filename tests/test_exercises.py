"""Every exercise: its reference passes, two or more plausible wrong answers fail with a message that says
where (and, where it can, which mistake), and placeholders are "not attempted"."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from vs_lib import model
from vs_lib.estimation.eskf import C_BAR
from vs_lib.model import state as S
from vs_lib.teaching import exercises as ex
from vs_lib.teaching import nb02_model, nb04_ibvs, nb05_eskf, nb07_vmpc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _lf(eta1, eta2):
    from vs_lib.model.features import line_feature
    return line_feature(eta1, eta2)


# (exercise, wrong answer, fragments the feedback must contain)
WRONG = [
    ("line-feature", lambda a, b: np.array([math.degrees(_lf(a, b)[0]), _lf(a, b)[1]]),
     ["entry 1", "theta in degrees"]),
    ("line-feature", lambda a, b: _lf(a, b) * [1.0, -1.0], ["entry 2", "r with the wrong sign"]),
    ("depth-from-width", lambda rho, D, fu: D / rho, ["got", "expected", "focal length left out"]),
    ("depth-from-width", lambda rho, D, fu: fu * 1000 * D / rho, ["millimetres"]),
    ("chi-jacobian", lambda eta: nb02_model._jac_ref(eta).T, ["shape (4, 2)", "transpose"]),
    ("chi-jacobian", lambda eta: -nb02_model._jac_ref(eta), ["row 1, column 1", "opposite sign"]),
    ("twist-map", lambda psi, cam: model.twist_map_T_paper(psi, cam), ["row 1, column 4", "printed in the paper"]),
    ("twist-map", lambda psi, cam: model.twist_map_T(psi, cam).T, ["row", "column"]),
    ("camera-twist", lambda psi, nu, cam: model.twist_map_T(psi, cam) @ nu, ["entry", "T nu instead of T^-1 nu"]),
    ("camera-twist", lambda psi, nu, cam: ex.REGISTRY["camera-twist"].reference()(psi, nu, cam) * 2, ["entry 1"]),
    ("ibvs-law", lambda J, e, g, W, n: -np.linalg.pinv(J) @ (g @ e) + (np.eye(6) - np.linalg.pinv(J) @ J) @ n,
     ["entry", "unweighted pseudo-inverse"]),
    ("ibvs-law", lambda J, e, g, W, n: nb04_ibvs._ibvs_ref(J, -e, g, W, n), ["+ instead of -"]),
    ("ibvs-law", lambda J, e, g, W, n: nb04_ibvs._ibvs_ref(J, e, g, W, 0 * n), ["null-space"]),
    ("ibvs-gain", (0.1, 0.1), ["settled", "too low"]),
    ("ibvs-gain", (2.0, 2.0), ["too high"]),
    ("ibvs-gain", (-1.0, 1.0), ["IBVSParams refused it", "gain"]),
    ("kalman-gain", lambda A, P, R, a: nb05_eskf._gain_ref(A, P, R, 0.0), ["row", "R instead of R / (1 + alpha)"]),
    ("kalman-gain", lambda A, P, R, a: -nb05_eskf._gain_ref(A, P, R, a), ["+A instead of -A"]),
    ("kalman-gain", lambda A, P, R, a: nb05_eskf._gain_ref(A, P, R, a).T, ["shape (5, 10)", "transpose"]),
    ("covariance-update",
     lambda A, P, R, a: nb05_eskf._cov_ref(A, P, R, 0.0) if a > 0 else 2 * nb05_eskf._cov_ref(A, P, R, a),
     ["row 1, column 1"]),
    ("covariance-update", lambda A, P, R, a: (1 + a) * (A + nb05_eskf._gain_ref(A, P, R, a) @ C_BAR) @ P
     @ (A + nb05_eskf._gain_ref(A, P, R, a) @ C_BAR).T, ["K R K^T term left out"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + t * (J @ np.r_[n[3:], n[:3]]), ["nu ordered [omega; v]"]),
    ("prediction-step", lambda c, J, n, t: np.asarray(c) + J @ n, ["step T_s left out"]),
    ("measurement-noise", lambda f, R0, R1: np.diag(R1 if f else R0), ["R0 and R1 swapped"]),
    ("measurement-noise", lambda f, R0, R1: np.asarray(R0 if f else R1), ["shape (5,)"]),
    ("vmpc-stage-cost", lambda x, u, p, phi, psi, pc, m: nb07_vmpc._stage_ref(np.r_[x[:S.ALPHA], 0.0, x[S.ALPHA + 1:]],
                                                                            u, p, phi, psi, pc, m),
     ["the value", "heading alpha ignored"]),
    ("vmpc-stage-cost", lambda x, u, p, phi, psi, pc, m: 0.5 * nb07_vmpc._stage_ref(x, u, p, phi, psi, pc, m),
     ["got"]),
    ("tune-phi-wind", (0.05, 0.05), ["RMSE of r", "spec"]),
    ("tune-phi-wind", (0.2, -1.0), ["VMPCParams refused it", "phi"]),
    ("terrain-law", lambda r, rf, rd, v, k1, k2, cv: -k1 * (1 / rd - 1 / r) + k2 * (rf - r) / cv * v,
     ["first term's sign flipped"]),
    ("terrain-law", lambda r, rf, rd, v, k1, k2, cv: k1 * (1 / rd - 1 / r) + k2 * (rf - r) / cv,
     ["speed v_hd left out"]),
    ("terrain-gains", (0.0, 0.0), ["strayed", "spec 3 %"]),
    ("terrain-gains", (400.0, 0.0), ["strayed"]),
]


def test_there_are_enough_exercises_on_every_topic():
    topics = {}
    for e in ex.REGISTRY.values():
        topics.setdefault(e.topic, []).append(e.key)
    assert len(ex.REGISTRY) >= 12
    assert set(topics) >= {"line feature", "twist map", "IBVS", "ESKF", "feature prediction", "VMPC", "terrain law"}
    assert all(len(v) >= 2 for v in topics.values()), topics
    notebooks = {e.notebook for e in ex.REGISTRY.values()}
    for nb in notebooks:
        assert os.path.exists(os.path.join(ROOT, "notebooks", nb + ".ipynb")), nb


@pytest.mark.parametrize("key", list(ex.REGISTRY))
def test_reference_solution_passes(key):
    fb = ex.check(key, ex.get(key).reference())
    assert fb.passed, fb


@pytest.mark.parametrize("key,wrong,fragments", WRONG, ids=[f"{w[0]}-{i}" for i, w in enumerate(WRONG)])
def test_wrong_answers_are_rejected_with_a_located_message(key, wrong, fragments):
    fb = ex.check(key, wrong)
    assert fb.status == ex.FAILED, fb
    for frag in fragments:
        assert frag in fb.message, (frag, fb.message)
    assert "Hint:" in fb.message


def test_every_exercise_has_two_wrong_answers_tested():
    counts = {}
    for key, _, _ in WRONG:
        counts[key] = counts.get(key, 0) + 1
    assert all(counts.get(k, 0) >= 2 for k in ex.REGISTRY), counts


def test_placeholders_are_not_attempted_and_crashes_are_failures():
    def todo(*args):
        raise NotImplementedError("your code here")
    for key, e in ex.REGISTRY.items():
        if callable(e.reference()):           # a function to write: the placeholder raises NotImplementedError
            assert ex.check(key, todo).status == ex.NOT_ATTEMPTED
        else:                                 # a value to choose: a function is simply wrong
            assert ex.check(key, todo).status == ex.FAILED
        assert ex.check(key, ...).status == ex.NOT_ATTEMPTED
    fb = ex.check("depth-from-width", lambda rho, D, fu: undefined_name)  # noqa: F821
    assert fb.status == ex.FAILED and "NameError" in fb.message
    with pytest.raises(ValueError, match="unknown exercise"):
        ex.check("nope", 1)


def test_instructor_mode_hands_out_the_reference(monkeypatch):
    student = object()
    monkeypatch.delenv(ex.INSTRUCTOR_ENV, raising=False)
    assert ex.answer("terrain-gains", student) is student
    monkeypatch.setenv(ex.INSTRUCTOR_ENV, "1")
    assert ex.answer("terrain-gains", student) == (400.0, 1.5)


def _exercise_cells(nb_path):
    with open(nb_path) as fh:
        nb = json.load(fh)
    return [c for c in nb["cells"] if "exercise" in c.get("metadata", {}).get("tags", [])]


def test_student_notebooks_hold_placeholders_for_every_exercise():
    """The committed notebooks are the student version: each exercise cell reports its exercise, and the
    answer is a placeholder (checked by running the cells in a fresh interpreter: all 'not attempted')."""
    found = {}
    code = []
    for key, e in ex.REGISTRY.items():
        cells = _exercise_cells(os.path.join(ROOT, "notebooks", e.notebook + ".ipynb"))
        src = ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
        hits = [s for s in src if f'"{key}"' in s]
        assert hits, f"no exercise cell for {key} in {e.notebook}"
        found[key] = hits
        code.extend(hits)
    prog = "\n\n".join(code) + "\nfrom vs_lib.teaching import exercises as _ex\n" \
        "import json\nprint('RESULT', json.dumps({f.exercise: f.status for f in _ex.session_feedback()}))\n"
    for mode, expected in (("0", ex.NOT_ATTEMPTED), ("1", ex.PASSED)):
        env = dict(os.environ, **{ex.INSTRUCTOR_ENV: mode, "MPLBACKEND": "Agg"})
        out = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, env=env, timeout=600,
                             cwd=os.path.join(ROOT, "notebooks"))
        assert out.returncode == 0, out.stderr[-2000:]
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1]
        statuses = json.loads(line[len("RESULT "):])
        assert set(statuses) == set(ex.REGISTRY)
        assert all(v == expected for v in statuses.values()), (mode, statuses)
