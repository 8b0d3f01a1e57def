"""Optional C compilation of CasADi functions, cached on disk, with a clean fallback.

:func:`compiled` turns a CasADi ``Function`` into a shared library built by the
system's C compiler (``CC``, else ``cc``/``gcc``) and loads it with
``casadi.external``. The library is cached under :func:`cache_dir`, keyed by a
hash of the generated C source, the flags and the CasADi version, so a given
function is compiled once per machine (processes that need it at the same time wait on a
lock file beside the library instead of compiling it side by side). Nothing requires a compiler: when none is found, the compile
fails, or the library does not load, the original (virtual-machine) function
is returned with the reason, and a warning says so.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings

import casadi as ca

try:
    import fcntl
except ImportError:   # not on Windows: parallel processes may then compile the same library twice
    fcntl = None

#: Default optimization flags. -O2: the real-time iteration's function (one stage
#: function mapped over the horizon, about 6 s to compile here) runs about 1.6 times
#: faster than at -O1. No CPU-specific flags (``-march=native`` gives about 35 % more
#: but would tie the cached library to this CPU).
DEFAULT_FLAGS = ("-O2",)


def cache_dir() -> str:
    """Where compiled functions are kept: ``$VS_WORKBOOK_CACHE`` or ``~/.cache/vs_workbook``."""
    return os.environ.get("VS_WORKBOOK_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "vs_workbook")


def find_compiler() -> str | None:
    """The C compiler to use (``$CC``, ``cc`` or ``gcc`` on the PATH), or None."""
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


_WARNED_NO_COMPILER = []


def warn_no_compiler_once() -> None:
    """Warn once per process that the MPCs' real-time iterations run on CasADi's virtual machine (no C compiler)."""
    if not _WARNED_NO_COMPILER:
        _WARNED_NO_COMPILER.append(True)
        warnings.warn("vs_lib.model.compile_cache: no C compiler on the PATH (set CC): the MPCs' real-time "
                      "iterations run on CasADi's virtual machine, about 6 times slower", RuntimeWarning, stacklevel=3)


def _source(fun: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(fun)
    return cg.dump()


def library_path(fun: ca.Function, flags=DEFAULT_FLAGS) -> str:
    """The cache path of ``fun``'s shared library (whether or not it exists yet)."""
    key = hashlib.sha256("\n".join([_source(fun), " ".join(flags), ca.__version__]).encode()).hexdigest()[:20]
    return os.path.join(cache_dir(), f"{fun.name()}_{key}.so")


@contextlib.contextmanager
def _build_lock(path: str):
    """Hold an exclusive lock on ``path + ".lock"`` (``fcntl.flock``; no lock where there is no fcntl).

    Processes that need the same library at the same time (the test workers, a study's jobs on a
    new machine) would otherwise each compile it; with the lock the others wait, then load it.
    """
    if fcntl is None:
        yield
        return
    with open(path + ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _build(name: str, source: str, cc: str, flags, path: str, timeout_s: float) -> None:
    """Compile the C ``source`` (file ``name.c``) into the shared library ``path``, written atomically."""
    with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
        c_file = os.path.join(tmp, f"{name}.c")
        with open(c_file, "w") as fh:
            fh.write(source)
        so_tmp = os.path.join(tmp, "lib.so")
        subprocess.run([cc, *flags, "-shared", "-fPIC", c_file, "-o", so_tmp, "-lm"], check=True,
                       capture_output=True, timeout=timeout_s)
        os.replace(so_tmp, path)              # atomic: a reader never sees half a file


def _cached_library(name: str, make_source, flags, path: str, timeout_s: float) -> str:
    """``"cached"`` if the library ``path`` exists, else build it from ``make_source()`` (under the lock): ``"compiled"``."""
    if os.path.exists(path):
        return "cached"
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler on the PATH (set CC)")
    os.makedirs(cache_dir(), exist_ok=True)
    with _build_lock(path):               # a second process waits for the first's library
        if os.path.exists(path):
            return "cached"
        _build(name, make_source(), cc, flags, path, timeout_s)
    return "compiled"


def compiled_source(name: str, source: str, flags=DEFAULT_FLAGS, timeout_s: float = 600.0) -> tuple[str | None, str]:
    """The path of a shared library built from hand-written C ``source``, and how, or None and why not.

    The same cache, lock and compiler as :func:`compiled`, for C code that is not a CasADi
    function (loaded by the caller, e.g. with ``ctypes``); keyed by a hash of the source and
    the flags. No warning here: the caller has its fallback and says so if it wants.

    Parameters
    ----------
    name : str
        File name stem of the source and the library.
    source : str
        The C translation unit.
    flags : sequence of str
        Compiler flags besides ``-shared -fPIC``.
    timeout_s : float
        Give up on a compile that takes longer, s (> 0).

    Returns
    -------
    (str or None, str)
        The library's path and ``"compiled"`` / ``"cached"``, or None and ``"fallback: <reason>"``.
    """
    try:
        key = hashlib.sha256("\n".join([source, " ".join(flags)]).encode()).hexdigest()[:20]
        path = os.path.join(cache_dir(), f"{name}_{key}.so")
        return path, _cached_library(name, lambda: source, tuple(flags), path, timeout_s)
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        return None, f"fallback: {type(exc).__name__}: {exc}"


def compiled(fun: ca.Function, flags=DEFAULT_FLAGS, timeout_s: float = 600.0) -> tuple[ca.Function, str]:
    """A compiled copy of ``fun`` and ``"compiled"`` / ``"cached"``, or ``fun`` and why not.

    Parameters
    ----------
    fun : casadi.Function
        Any CasADi function with numeric inputs and outputs (SX or MX).
    flags : sequence of str
        Compiler flags besides ``-shared -fPIC``.
    timeout_s : float
        Give up on a compile that takes longer, s (> 0).

    Returns
    -------
    (casadi.Function, str)
        The function to call and what happened (``"compiled"``, ``"cached"``,
        or ``"fallback: <reason>"``).
    """
    try:
        path = library_path(fun, tuple(flags))
        how = _cached_library(fun.name(), lambda: _source(fun), tuple(flags), path, timeout_s)
        ext = ca.external(fun.name(), path)
        if ext.n_in() != fun.n_in() or ext.n_out() != fun.n_out():
            raise RuntimeError("the loaded library does not match the function")
        return ext, how
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        reason = f"{type(exc).__name__}: {exc}" + (f" ({detail.decode(errors='replace')[:200]})" if detail else "")
        warnings.warn(f"vs_lib.model.compile_cache: using CasADi's virtual machine for {fun.name()}: {reason}", RuntimeWarning,
                      stacklevel=2)
        return fun, f"fallback: {reason}"
