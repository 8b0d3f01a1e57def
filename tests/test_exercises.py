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
from vs_lib.teaching import instructor
from vs_lib.teaching import nb05_eskf

from exercise_cases_b import WRONG_B, WRONG_CHOICES_B  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _lf(eta1, eta2):           # wrong answers are built on the reference, not on the library (which is forbidden)
    return instructor.reference("line-feature")(eta1, eta2)


def _gain(A, P, R, alpha):
    return instructor.reference("kalman-gain")(A, P, R, alpha)


def _cov(A, P, R, alpha):
    return instructor.reference("covariance-update")(A, P, R, alpha)


def _stage(x, u, p, phi, psi, psi_c, m):
    return instructor.reference("vmpc-stage-cost")(x, u, p, phi, psi, psi_c, m)


# (exercise, wrong answer, fragments the feedback must contain)
WRONG = [
    ("line-feature", lambda a, b: np.array([math.degrees(_lf(a, b)[0]), _lf(a, b)[1]]),
     ["entry 1", "theta in degrees"]),
    ("line-feature", lambda a, b: _lf(a, b) * [1.0, -1.0], ["entry 2", "r with the wrong sign"]),
    ("depth-from-width", lambda rho, D, fu: D / rho, ["got", "expected", "focal length left out"]),
    ("depth-from-width", lambda rho, D, fu: fu * 1000 * D / rho, ["millimetres"]),
    ("ibvs-law", lambda J, e, g, W, n: instructor.reference("ibvs-law")(J, e, g, np.eye(6), n),
     ["entry", "unweighted pseudo-inverse"]),
    ("ibvs-law", lambda J, e, g, W, n: instructor.reference("ibvs-law")(J, -e, g, W, n), ["+ instead of -"]),
    ("ibvs-law", lambda J, e, g, W, n: instructor.reference("ibvs-law")(J, e, g, W, 0 * n), ["null-space"]),
    ("ibvs-gain", (0.1, 0.1), ["settled", "too low"]),
    ("ibvs-gain", (2.0, 2.0), ["too high"]),
    ("ibvs-gain", (-1.0, 1.0), ["IBVSParams refused it", "gain"]),
    ("first-roll", "b", ["you chose b)", "the simulated flight gives a)", "omega_x = +", "towards the pipe",
                         "r = +"]),
    ("first-roll", "c", ["you chose c)", "the simulated flight gives a)", "tilting its thrust", "lateral velocity"]),
    ("first-roll", "positive", ["give one of the letters"]),
    ("kalman-gain", lambda A, P, R, a: _gain(A, P, R, 0.0), ["row", "R instead of R / (1 + alpha)"]),
    ("kalman-gain", lambda A, P, R, a: _gain(-np.eye(10), P, R, a), ["row", "without -A"]),
    ("kalman-gain", lambda A, P, R, a: -_gain(A, P, R, a), ["+A instead of -A"]),
    ("kalman-gain", lambda A, P, R, a: _gain(A, P, R, a).T, ["shape (5, 10)", "transpose"]),
    ("covariance-update", lambda A, P, R, a: _cov(A, P, R, 0.0) if a > 0 else 2 * _cov(A, P, R, a),
     ["row 1, column 1"]),
    ("covariance-update", lambda A, P, R, a: (1 + a) * (A + _gain(A, P, R, a) @ C_BAR) @ P
     @ (A + _gain(A, P, R, a) @ C_BAR).T, ["K R K^T term left out"]),
    ("covariance-update", lambda A, P, R, a: (A + _gain(A, P, R, a) @ C_BAR) @ P @ (A + _gain(A, P, R, a) @ C_BAR).T
     + _gain(A, P, R, a) @ R @ _gain(A, P, R, a).T, ["factor (1 + alpha) left out"]),
    ("vmpc-stage-cost", lambda x, u, p, phi, psi, pc, m: _stage(np.r_[x[:S.ALPHA], 0.0, x[S.ALPHA + 1:]],
                                                              u, p, phi, psi, pc, m),
     ["the value", "heading alpha ignored"]),
    ("vmpc-stage-cost", lambda x, u, p, phi, psi, pc, m: _stage(np.r_[x[:S.THETA], x[S.THETA] + math.pi / 2,
                                                                    x[S.THETA + 1:]], u, p, phi, psi, pc, m),
     ["theta without the pi/2 offset"]),
    ("vmpc-stage-cost", lambda x, u, p, phi, psi, pc, m: 0.5 * _stage(x, u, p, phi, psi, pc, m),
     ["got"]),
    ("tune-phi-wind", (0.05, 0.05), ["RMSE of r", "spec"]),
    ("tune-phi-wind", (0.2, -1.0), ["VMPCParams refused it", "phi"]),
    ("terrain-law", lambda r, rf, rd, v, k1, k2, cv: instructor.reference("terrain-law")(r, rf, rd, v, -k1, k2, cv),
     ["first term's sign flipped"]),
    ("terrain-law", lambda r, rf, rd, v, k1, k2, cv: instructor.reference("terrain-law")(r, rf, rd, 1.0, k1, k2, cv),
     ["speed v_hd left out"]),
    ("terrain-gains", (0.0, 0.0), ["strayed", "spec 3 %"]),
    ("terrain-gains", (400.0, 0.0), ["strayed"]),

]
WRONG += WRONG_B                 # notebooks 02, 03, 06 and 09: tests/exercise_cases_b.py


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


@pytest.mark.parametrize("key,wrong,fragments", WRONG_CHOICES_B, ids=[f"{w[0]}-{w[1]}" for w in WRONG_CHOICES_B])
def test_a_wrong_choice_is_recorded_by_the_public_check_and_failed_by_the_grade(key, wrong, fragments):
    assert ex.check(key, wrong).status == ex.RECORDED
    fb = ex.grade(key, wrong, instructor.reference(key))
    assert fb.status == ex.FAILED, fb
    for frag in fragments:
        assert frag in fb.message, (frag, fb.message)


def test_every_choice_has_two_wrong_choices_tested():
    for key, e in ex.REGISTRY.items():
        if e.kind == "choice":
            assert sum(w[0] == key for w in WRONG_CHOICES_B) >= 2, key


@pytest.mark.parametrize("key", list(ex.REGISTRY))
def test_reference_solution_passes(key):
    ref = instructor.reference(key)
    fb = ex.check(key, ref)
    if fb.status == ex.RECORDED:                 # a choice: the public check records it, the autograder grades it
        fb = ex.grade(key, ref, ref)
    assert fb.passed, fb
    if ex.get(key).kind in ("write", "derive"):  # random inputs: the autograder draws its own (hidden) ones
        assert ex.grade(key, ref, ref).passed    # (a flight or a choice is graded as it is checked)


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
        if callable(instructor.reference(key)):   # a function to write: the placeholder raises NotImplementedError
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
        # in instructor mode a choice's public check only records the reference (the autograder grades it)
        want = {k: ex.RECORDED if expected == ex.PASSED and ex.get(k).kind == "choice" else expected for k in statuses}
        assert statuses == want, (mode, {k: v for k, v in statuses.items() if v != want[k]})


def test_every_exercise_declares_points_a_kind_and_resolvable_forbidden_names():
    for key, e in ex.REGISTRY.items():
        assert e.points > 0 and e.kind in ex.KINDS, key
        ex.forbidden_code(e)                     # raises ValueError on a name that does not resolve
    with pytest.raises(ValueError, match="points must be"):
        ex.Exercise("x", "01_camera_and_line_feature", "t", "s", "h", lambda a: "", points=0)
    with pytest.raises(ValueError, match="kind must be one of"):
        ex.Exercise("x", "01_camera_and_line_feature", "t", "s", "h", lambda a: "", kind="essay")


def test_an_answer_that_calls_the_librarys_own_implementation_is_rejected_saying_so():
    from vs_lib.estimation import eskf

    def gain_from_the_library(A, P, R, alpha):
        z = np.zeros(A.shape[0])
        return eskf.eskf_step(z, P, np.zeros(R.shape[0]), np.zeros(4), A, np.zeros((A.shape[0], 4)), z, R,
                              np.zeros_like(P), np.zeros_like(P), alpha)[2]
    for fb in (ex.check("kalman-gain", gain_from_the_library), ex.grade("kalman-gain", gain_from_the_library)):
        assert fb.status == ex.FAILED
        assert "calls vs_lib.estimation.eskf.eskf_step" in fb.message and "Write it yourself" in fb.message
    fb = ex.check("line-feature", lambda a, b: __import__("vs_lib.model.features").model.features.line_feature(a, b))
    assert fb.status == ex.FAILED and "vs_lib.model.features.line_feature" in fb.message
    # the same computation written out passes: it is the call that is refused, not the numbers
    assert ex.check("kalman-gain", instructor.reference("kalman-gain")).passed


def test_the_autograder_draws_other_inputs_than_the_public_check():
    public = ex._rng("kalman-gain").normal(size=3)
    with ex.hidden_inputs():
        hidden = ex._rng("kalman-gain").normal(size=3)
    assert not np.allclose(public, hidden)
    assert np.allclose(public, ex._rng("kalman-gain").normal(size=3))
    # an answer that only replays the public inputs' expected outputs passes the public check, not the grade
    samples = [args for args in nb05_eskf._eskf_samples(ex._rng("kalman-gain"))]
    table = {args[3]: instructor.reference("kalman-gain")(*args) for args in samples}
    replay = lambda A, P, R, alpha: table[alpha]  # noqa: E731
    assert ex.check("kalman-gain", replay).passed
    assert ex.grade("kalman-gain", replay).status == ex.FAILED


def test_instructor_mode_without_the_material_says_where_it_looked(monkeypatch, tmp_path):
    monkeypatch.setenv(instructor.INSTRUCTOR_DIR_ENV, str(tmp_path))
    monkeypatch.setenv(ex.INSTRUCTOR_ENV, "1")
    with pytest.raises(instructor.InstructorMaterialMissing, match=str(tmp_path)):
        ex.answer("terrain-gains", None)
    monkeypatch.delenv(ex.INSTRUCTOR_ENV)
    assert ex.answer("terrain-gains", (1.0, 2.0)) == (1.0, 2.0)


def _sources(folder):
    return {os.path.join(d, f): open(os.path.join(d, f)).read()
            for d, _, fs in os.walk(folder) for f in fs if f.endswith(".py")}


def _squeeze(text):
    return "".join(text.split())


def _solution_statements():
    """``(key, whole function, [its statements])`` of every reference that is a function, whitespace removed."""
    import ast
    import inspect
    import textwrap
    for key, ref in instructor.solutions().items():
        if callable(ref):
            fn = ast.parse(textwrap.dedent(inspect.getsource(ref))).body[0]
            yield key, _squeeze(ast.unparse(fn)), [_squeeze(ast.unparse(st)) for st in fn.body]


def test_the_installed_package_holds_no_reference_solution():
    """No reference solution (instructor/solutions) is in vs_lib's source as a whole function, and no reference's
    return statement is in the exercises' modules (vs_lib/teaching): their checks compare with the library and
    model the mistakes on it, they do not write the answer again."""
    everything = _squeeze("".join(_sources(os.path.join(ROOT, "vs_lib")).values()))
    teaching = _squeeze("".join(_sources(os.path.join(ROOT, "vs_lib", "teaching")).values()))
    found = []
    for key, whole, statements in _solution_statements():
        assert whole not in everything, key
        found += [(key, st) for st in statements if st.startswith("return") and st in teaching]
    assert not found, found
