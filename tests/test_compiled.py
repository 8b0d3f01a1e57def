"""Optional C compilation of the QP data: same numbers as CasADi's virtual machine, a cache, a clean fallback."""

from __future__ import annotations

import multiprocessing

import casadi as ca
import numpy as np
import pytest

from vs_lib.model import compile_cache
from vs_lib.controllers.ocp import LeastSquaresOcp, OcpOptions


def _small_function():
    x = ca.SX.sym("x", 3)
    y = ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(-x[2] ** 2), x[0] * x[1] * x[2])
    return ca.Function("small_test_fun", [x], [y, ca.jacobian(y, x)])


def _toy_ocp(compile_qp: bool):
    """A pendulum-like OCP, small enough to compile in a second or two."""
    def f(x, u, p, c):
        return ca.vertcat(x[1], -p[0] * ca.sin(x[0]) + u[0])

    def stage(x, u, p, c):
        return ca.vertcat(x[0] - p[1], c[0] * x[1], c[1] * u[0])

    def terminal(x, p, c):
        return ca.vertcat(3.0 * (x[0] - p[1]), x[1])

    return LeastSquaresOcp(f, stage, terminal, nx=2, nu=1, n_p=2, u_lb=[-2.0], u_ub=[2.0],
                           options=OcpOptions(N=10, tp=0.1, compile_qp=compile_qp), constants=[0.1, 0.05])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("VS_WORKBOOK_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_without_a_compiler_the_virtual_machine_is_used_with_a_warning(cache, monkeypatch):
    monkeypatch.setattr(compile_cache, "find_compiler", lambda: None)
    fun = _small_function()
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        out, how = compile_cache.compiled(fun)
    assert out is fun and how.startswith("fallback: ")
    with pytest.warns(RuntimeWarning):
        ocp = _toy_ocp(compile_qp=True)
    assert ocp.qp_data_backend.startswith("fallback")
    u, st = ocp.solve([0.3, 0.0], [9.81, 0.0])
    assert st.success and np.isfinite(u).all()


def test_a_failing_compile_falls_back(cache, monkeypatch):
    monkeypatch.setattr(compile_cache, "find_compiler", lambda: "/bin/false")
    with pytest.warns(RuntimeWarning, match="CalledProcessError"):
        out, how = compile_cache.compiled(_small_function())
    assert how.startswith("fallback")


@pytest.mark.skipif(compile_cache.find_compiler() is None, reason="no C compiler on this machine")
def test_compiled_function_matches_and_is_cached(cache):
    fun = _small_function()
    ext, how = compile_cache.compiled(fun)
    assert how == "compiled" and ext is not fun
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=3)
        for a, b in zip(fun(x), ext(x)):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-13, atol=1e-14)
    _, how2 = compile_cache.compiled(fun)
    assert how2 == "cached"
    assert len(list(cache.glob("*.so"))) == 1


def _compile_in_child(conn):
    _, how = compile_cache.compiled(_small_function())
    conn.send(how)


@pytest.mark.skipif(compile_cache.find_compiler() is None or not hasattr(compile_cache, "fcntl")
                    or compile_cache.fcntl is None, reason="no C compiler or no fcntl here")
def test_processes_that_need_a_new_library_at_once_compile_it_once(cache):
    ctx = multiprocessing.get_context("fork")
    pipes = [ctx.Pipe(duplex=False) for _ in range(3)]
    procs = [ctx.Process(target=_compile_in_child, args=(send,)) for _, send in pipes]
    for p in procs:
        p.start()
    hows = sorted(recv.recv() for recv, _ in pipes)
    for p in procs:
        p.join(60)
    assert hows == ["cached", "cached", "compiled"], hows
    assert len(list(cache.glob("*.so"))) == 1


@pytest.mark.skipif(compile_cache.find_compiler() is None, reason="no C compiler on this machine")
def test_compiled_ocp_gives_the_same_solution(cache):
    vm, cc = _toy_ocp(False), _toy_ocp(True)
    assert vm.qp_data_backend == "casadi-vm" and cc.qp_data_backend == "compiled"
    x, p = np.array([0.4, -0.2]), np.array([9.81, 0.1])
    for _ in range(5):                     # a few warm-started real-time iterations
        u_vm, s_vm = vm.solve(x, p)
        u_cc, s_cc = cc.solve(x, p)
        assert s_vm.success and s_cc.success
        np.testing.assert_allclose(u_cc, u_vm, atol=1e-10)


def test_compile_option_is_validated():
    with pytest.raises(ValueError, match="compile_qp must be None, True or False"):
        OcpOptions(compile_qp="yes")
    with pytest.raises(ValueError, match="hpipm_mode must be one of"):
        OcpOptions(hpipm_mode="fast")


_C_SOURCE = "double twice(double x) { return 2.0 * x; }\n"


@pytest.mark.skipif(compile_cache.find_compiler() is None, reason="no C compiler on this machine")
def test_hand_written_c_source_is_built_once_and_cached(cache):
    import ctypes  # lazy: only this test loads a library by hand

    path, how = compile_cache.compiled_source("twice_test", _C_SOURCE)
    assert how == "compiled" and path.startswith(str(cache))
    lib = ctypes.CDLL(path)
    lib.twice.argtypes, lib.twice.restype = [ctypes.c_double], ctypes.c_double
    assert lib.twice(1.25) == 2.5
    assert compile_cache.compiled_source("twice_test", _C_SOURCE) == (path, "cached")
    other, _ = compile_cache.compiled_source("twice_test", _C_SOURCE, flags=("-O1",))
    assert other != path                      # the flags are part of the key


def test_hand_written_c_source_without_a_compiler_says_why(cache, monkeypatch):
    monkeypatch.setattr(compile_cache, "find_compiler", lambda: None)
    path, how = compile_cache.compiled_source("twice_test", _C_SOURCE)
    assert path is None and how.startswith("fallback: ") and "no C compiler" in how
    monkeypatch.setattr(compile_cache, "find_compiler", lambda: "/bin/false")
    path, how = compile_cache.compiled_source("twice_test", _C_SOURCE)
    assert path is None and "CalledProcessError" in how
