"""The compiled condensing of the bounded QP against the NumPy reference (vs_lib.controllers.condense_compiled)."""

import math

import numpy as np
import pytest

from vs_lib.controllers.condense_compiled import Condenser, load
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.qp_riccati import condense
from vs_lib.controllers.vmpc import build_vmpc_ocp
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model.compile_cache import find_compiler
from vs_lib.sim import scenarios

needs_compiler = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

#: A start 1.2 m beside the pipe, 0.6 rad off its heading, at rest: thrust and rate bounds bind.
HARD_START = np.array([math.pi / 2 + 0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
HARD_P = np.r_[np.zeros(5), 3.0, 3.0, 1.0, 0.0]


def random_blocks(rng, nx, nu, N, zero_fraction=0.4):
    """Blocks in the RTI function's layout: random, ``A`` with structural zeros, ``Q``, ``R`` symmetric."""
    def F(a):
        return np.asfortranarray(a)
    A = rng.normal(size=(nx, N * nx)) * (rng.random((nx, N * nx)) > zero_fraction)
    Q = np.hstack([(lambda M: M @ M.T)(rng.normal(size=(nx, nx))) for _ in range(N)])
    R = np.hstack([(lambda M: M @ M.T + np.eye(nu))(rng.normal(size=(nu, nu))) for _ in range(N)])
    QN = (lambda M: M @ M.T)(rng.normal(size=(nx, nx)))
    return {"A": F(A), "B": F(rng.normal(size=(nx, N * nu))), "c": F(rng.normal(size=(nx, N))),
            "Q": F(Q), "S": F(rng.normal(size=(nu, N * nx))), "R": F(R), "q": F(rng.normal(size=(nx, N))),
            "s": F(rng.normal(size=(nu, N))), "Q_N": F(QN), "q_N": F(rng.normal(size=(nx, 1)))}


def both(blocks, nx, nu, N, dx0):
    """``(reference, compiled)``, each ``(H, g, Gamma, xi)``, from the same blocks."""
    n = N * nu
    H_ref, g_ref = np.zeros((n, n), order="F"), np.zeros(n)
    Gamma_ref, xi_ref = condense(blocks, dx0, nx, nu, N, H_ref, g_ref)
    H, g = np.zeros((n, n), order="F"), np.zeros(n)
    cond = Condenser(blocks, nx, nu, N, H, g)
    assert cond.backend in ("compiled", "cached")
    Gamma, xi = cond.condense(dx0)
    return (H_ref, g_ref, Gamma_ref, xi_ref), (H, g, Gamma.copy(), xi.copy())


def assert_close(ref, got, rtol=1e-12):
    for name, a, b in zip(("H", "g", "Gamma", "xi"), ref, got):
        assert a.shape == b.shape, name
        scale = max(1.0, np.abs(a).max())
        assert np.abs(a - b).max() <= rtol * scale, (name, np.abs(a - b).max(), scale)


@needs_compiler
@pytest.mark.parametrize("nx, nu, N", [(8, 4, 20), (3, 1, 1), (2, 3, 2), (5, 2, 7)])
def test_random_blocks_match_the_reference(nx, nu, N):
    rng = np.random.default_rng(nx * 100 + nu * 10 + N)
    for _ in range(5):
        blocks = random_blocks(rng, nx, nu, N)
        ref, got = both(blocks, nx, nu, N, rng.normal(size=nx))
        assert_close(ref, got)
        assert np.array_equal(got[0], got[0].T)          # H exactly symmetric


@needs_compiler
def test_vmpc_hard_start_blocks_match_the_reference():
    ocp = build_vmpc_ocp(VMPCParams(), scenarios.paper_sim(t_max=5.0))
    x0 = HARD_START.copy()
    for _ in range(4):                 # the bounded QP at each of the first updates, as the solver met it
        _, stats = ocp.solve(x0, HARD_P)
        assert "bounded" in stats.status
        N, nx, nu = ocp.options.N, ocp.nx, ocp.nu
        dx0 = np.random.default_rng(0).normal(size=nx)
        ref, got = both(ocp._rti_out, nx, nu, N, dx0)
        assert_close(ref, got)
        x0 = ocp.trajectory()[0][1]


@needs_compiler
def test_bounded_steps_agree_with_the_numpy_path():
    """The same hard start with the compiled and the NumPy condensing: the same exact bounded QP each update."""
    sc = scenarios.paper_sim(t_max=5.0)
    plans = []
    for compiled_condense in (True, False):
        ocp = build_vmpc_ocp(VMPCParams(), sc)
        if not compiled_condense:
            ocp._condenser = Condenser(ocp._rti_out, ocp.nx, ocp.nu, ocp.options.N, ocp._box_qp.H,
                                       ocp._box_qp.g, compile_=False)
            assert ocp._condenser.backend == "numpy"
        x0, us = HARD_START.copy(), []
        for _ in range(8):
            u, stats = ocp.solve(x0, HARD_P)
            assert stats.success and "bounded" in stats.status
            us.append(u)
            x0 = ocp.trajectory()[0][1]
        plans.append(np.array(us))
    assert np.abs(plans[0] - plans[1]).max() <= 1e-8 * (1.0 + np.abs(plans[1]).max())


@pytest.mark.parametrize("compile_", [True, False])
@pytest.mark.parametrize("where", ["A", "q_N", "S", "c"])
def test_non_finite_blocks_give_none(compile_, where):
    if compile_ and find_compiler() is None:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(3)
    nx, nu, N = 4, 2, 5
    blocks = random_blocks(rng, nx, nu, N, zero_fraction=0.0)
    blocks[where][0, -1] = np.nan if where != "q_N" else np.inf
    n = N * nu
    cond = Condenser(blocks, nx, nu, N, np.zeros((n, n), order="F"), np.zeros(n), compile_=compile_)
    assert cond.condense(rng.normal(size=nx)) is None


def test_numpy_backend_is_the_reference():
    rng = np.random.default_rng(4)
    nx, nu, N = 6, 3, 4
    blocks = random_blocks(rng, nx, nu, N)
    dx0 = rng.normal(size=nx)
    n = N * nu
    H, g = np.zeros((n, n), order="F"), np.zeros(n)
    cond = Condenser(blocks, nx, nu, N, H, g, compile_=False)
    Gamma, xi = cond.condense(dx0)
    H_ref, g_ref = np.zeros((n, n), order="F"), np.zeros(n)
    Gamma_ref, xi_ref = condense(blocks, dx0, nx, nu, N, H_ref, g_ref)
    for a, b in ((H, H_ref), (g, g_ref), (Gamma, Gamma_ref), (xi, xi_ref)):
        assert np.array_equal(a, b)


@needs_compiler
def test_wrong_layout_is_refused_by_name():
    rng = np.random.default_rng(5)
    nx, nu, N = 3, 1, 2
    blocks = random_blocks(rng, nx, nu, N)
    blocks["B"] = np.ascontiguousarray(np.zeros((nx, N * nu + 1))[:, :N * nu])  # row-major, not column-major
    with pytest.raises(ValueError, match="array B must be float64 and column-major"):
        Condenser(blocks, nx, nu, N, np.zeros((N * nu, N * nu), order="F"), np.zeros(N * nu))


def test_the_library_loads_or_says_why():
    lib, how = load()
    if find_compiler() is None:
        assert lib is None and how.startswith("fallback")
    else:
        assert lib is not None and how in ("compiled", "cached")


def test_default_ocp_uses_the_compiled_condensing_where_it_builds():
    ocp = build_vmpc_ocp(VMPCParams(), scenarios.paper_sim(t_max=1.0))
    expected = ("compiled", "cached") if OcpOptions().compiles else ("numpy",)
    assert ocp._condenser.backend in expected


@needs_compiler
def test_a_process_that_first_had_no_compiler_builds_the_library_once_it_has_one(monkeypatch, tmp_path):
    """An empty cache and no compiler (e.g. another test hid it): the reference; later, with one, the library."""
    from vs_lib.controllers import condense_compiled
    from vs_lib.model import compile_cache
    monkeypatch.setenv("VS_WORKBOOK_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(condense_compiled, "_LIBRARY", {})
    real = compile_cache.find_compiler
    monkeypatch.setattr(compile_cache, "find_compiler", lambda: None)
    lib, how = load()
    assert lib is None and "no C compiler" in how
    n = 4
    assert Condenser(random_blocks(np.random.default_rng(6), 2, 2, 2), 2, 2, 2, np.zeros((n, n), order="F"),
                     np.zeros(n)).backend == how
    monkeypatch.setattr(compile_cache, "find_compiler", real)
    lib, how = load()
    assert lib is not None and how == "compiled"
