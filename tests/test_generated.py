"""Generated model functions: Jacobians against finite differences, NumPy against CasADi,
and the committed module against a fresh regeneration."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from vs_lib.derivation import codegen
from vs_lib.model import _generated as gen
from vs_lib.model.backends import CASADI
from vs_lib.model.camera import Camera

N_POINTS = 128
RTOL = 1e-6
H = 1e-6  # central-difference step; truncation error ~ H^2 * f''' << RTOL


def _close(actual, expected, rtol=RTOL, atol=1e-8):
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=atol)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(scope="module")
def cam():
    return Camera.paper_sim()


def _random_states(rng, n):
    """Vectorized random states (8, n), inputs (4, n), disturbances (5, n) in the flight envelope."""
    x = np.vstack([
        rng.uniform(0.6, 2.5, n),            # theta
        rng.uniform(-0.5, 0.5, n),           # r
        rng.uniform(-2, 2, (3, n)),          # v_W
        rng.uniform(-0.5, 0.5, (2, n)),      # roll, pitch
        rng.uniform(-np.pi, np.pi, n),       # yaw
    ])
    u = np.vstack([rng.uniform(-1, 1, (3, n)), rng.uniform(5, 25, n)])
    d = rng.normal(0, 0.3, (5, n))
    return x, u, d


def _f_args(cam):
    return dict(m=1.5, g=9.81, y1=0.0, y2=-0.42, z1=2.3, z2=2.9, R_BC=cam.R_BC, t_BC=cam.t_BC)


def test_line_feature_jacobian_matches_finite_differences(rng):
    n = N_POINTS
    eta = np.vstack([rng.uniform(-0.8, 0.8, n), rng.uniform(-0.1, 0.5, n),
                     rng.uniform(-0.8, 0.8, n), rng.uniform(-0.6, -0.2, n)])
    J = gen.line_feature_jacobian(*eta)                     # (2, 4, n)
    fd = np.empty_like(J)
    for j in range(4):
        ep, em = eta.copy(), eta.copy()
        ep[j] += H
        em[j] -= H
        fd[:, j] = (gen.line_feature(*ep) - gen.line_feature(*em)) / (2 * H)
    _close(J, fd)


def test_unified_dynamics_jacobians_match_finite_differences(rng, cam):
    x, u, d = _random_states(rng, N_POINTS)
    kw = _f_args(cam)
    Ax = gen.unified_dynamics_jac_x(x, u, d, **kw)          # (8, 8, n)
    Bu = gen.unified_dynamics_jac_u(x, u, d, **kw)          # (8, 4, n)
    for j in range(8):
        xp, xm = x.copy(), x.copy()
        xp[j] += H
        xm[j] -= H
        fd = (gen.unified_dynamics(xp, u, d, **kw) - gen.unified_dynamics(xm, u, d, **kw)) / (2 * H)
        _close(Ax[:, j], fd, atol=1e-7)
    for j in range(4):
        up, um = u.copy(), u.copy()
        up[j] += H
        um[j] -= H
        fd = (gen.unified_dynamics(x, up, d, **kw) - gen.unified_dynamics(x, um, d, **kw)) / (2 * H)
        _close(Bu[:, j], fd, atol=1e-7)


def test_disturbance_enters_the_first_five_channels_only(rng, cam):
    x, u, d = _random_states(rng, 16)
    kw = _f_args(cam)
    delta = gen.unified_dynamics(x, u, d, **kw) - gen.unified_dynamics(x, u, 0 * d, **kw)
    _close(delta[:5], d, atol=1e-12)
    _close(delta[5:], 0 * delta[5:], atol=1e-12)


def test_euler_rate_matrix_integrates_the_body_rates(rng):
    """psi + M omega dt is the attitude R exp([omega]x dt) to first order."""
    from vs_lib.model.geometry import euler_from_rotation, rotation_exp, rotation_wb
    for _ in range(N_POINTS):
        psi = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3)])
        w = rng.normal(size=3)
        M = gen.euler_rate_matrix(*psi)
        R = rotation_wb(psi)
        fd = (euler_from_rotation(R @ rotation_exp(H * w)) - euler_from_rotation(R @ rotation_exp(-H * w))) / (2 * H)
        _close(M @ w, fd)


def test_numpy_and_casadi_evaluations_agree(rng, cam):
    ca = pytest.importorskip("casadi")
    X, U, D = ca.SX.sym("x", 8), ca.SX.sym("u", 4), ca.SX.sym("d", 5)
    kw = _f_args(cam)
    F = ca.Function("f", [X, U, D], [gen.unified_dynamics(X, U, D, **kw, xp=CASADI),
                                     gen.unified_dynamics_jac_x(X, U, D, **kw, xp=CASADI)])
    x, u, d = _random_states(rng, 32)
    for k in range(x.shape[1]):
        f_ca, A_ca = F(x[:, k], u[:, k], d[:, k])
        np.testing.assert_allclose(np.array(f_ca).ravel(), gen.unified_dynamics(x[:, k], u[:, k], d[:, k], **kw),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(A_ca), gen.unified_dynamics_jac_x(x[:, k], u[:, k], d[:, k], **kw),
                                   rtol=1e-12, atol=1e-12)


def test_vectorized_and_scalar_evaluations_agree(rng, cam):
    x, u, d = _random_states(rng, 8)
    kw = _f_args(cam)
    vec = gen.unified_dynamics(x, u, d, **kw)
    for k in range(8):
        np.testing.assert_allclose(vec[:, k], gen.unified_dynamics(x[:, k], u[:, k], d[:, k], **kw),
                                   rtol=0, atol=1e-13)


# --------------------------------------------------------------- regeneration
# One process runs the generator's command line (`python -m vs_lib.derivation.codegen`, through runpy, the
# same entry point) three times: write, --check on that text, --check on a modified copy. The SymPy
# derivation (symbolic.model_expressions, cached) is built once there; each run still prints the module
# afresh (cse and printing), so each --check compares against a real regeneration. Three separate
# processes would derive the same expressions three times (about 40 s of CPU for nothing).
_CLI_DRIVER = r"""
import contextlib, io, json, pathlib, runpy, sys

def cli(*args):
    sys.argv = ["python -m vs_lib.derivation.codegen", *args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            runpy.run_module("vs_lib.derivation.codegen", run_name="__main__", alter_sys=True)
            code = None
        except SystemExit as exc:
            code = exc.code
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}

fresh, bad = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
runs = {"write": cli("--out", str(fresh)), "check_same": cli("--check", "--out", str(fresh))}
bad.write_text(fresh.read_text().replace("xp.cos(", "xp.sin(", 1))
runs["check_modified"] = cli("--check", "--out", str(bad))
print(json.dumps(runs))
"""


def test_regeneration_is_byte_identical(tmp_path):
    """A fresh generation (other hash seed, other process) equals the committed module."""
    out, bad = tmp_path / "_generated.py", tmp_path / "_generated_modified.py"
    env = dict(os.environ, PYTHONHASHSEED="4242")
    proc = subprocess.run([sys.executable, "-c", _CLI_DRIVER, str(out), str(bad)], check=True, env=env,
                          capture_output=True, text=True)
    runs = json.loads(proc.stdout)
    assert runs["write"]["code"] == 0, runs["write"]
    assert out.read_bytes() == codegen.TARGET.read_bytes(), (
        "vs_lib/model/_generated.py is stale: run `python -m vs_lib.derivation.codegen`")
    # --check on the same text passes; on a modified text it fails with a diff.
    ok = runs["check_same"]
    assert ok["code"] == 0, ok["stdout"] + ok["stderr"]
    bad_run = runs["check_modified"]
    assert bad_run["code"] == 1
    assert "--- " in bad_run["stdout"] and "+++ " in bad_run["stdout"] and "stale" in bad_run["stderr"]


def test_generated_module_has_header_and_no_timestamp():
    text = codegen.TARGET.read_text()
    assert text.startswith("# Generated by `python -m vs_lib.derivation.codegen`")
    assert "do not edit" in text.splitlines()[0]
    import re
    assert not re.search(r"20\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", text)


def test_every_generated_function_is_documented():
    for name in gen.__all__:
        f = getattr(gen, name)
        assert f.__doc__ and "Returns" in f.__doc__, name


def test_notebooks_are_committed_without_outputs():
    import json
    root = pathlib.Path(__file__).resolve().parents[1] / "notebooks"
    notebooks = sorted(root.glob("*.ipynb"))
    assert notebooks, "no notebooks found"
    dirty = []
    for nb_path in notebooks:
        nb = json.loads(nb_path.read_text())
        for cell in nb["cells"]:
            if cell["cell_type"] == "code" and (cell.get("outputs") or cell.get("execution_count")):
                dirty.append(nb_path.name)
                break
    assert not dirty, f"notebooks committed with outputs (clear them): {dirty}"
