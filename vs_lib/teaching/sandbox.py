"""Run a function in a forked child process with a time limit and a memory limit.

:func:`run` is the machinery under :func:`vs_lib.teaching.exercises.check`:
a student's answer is checked in a child process, so an endless loop, a
``sys.exit``, an ``os._exit``, a crash, a memory hog or a monkeypatch of the
library ends with the child and never with the notebook.

* The child is started with the ``"fork"`` start method of
  :mod:`multiprocessing`: it inherits the student's function as it is (a
  function defined in a notebook cell is not picklable by reference, so
  ``"spawn"`` would need cloudpickle and would re-import the library in every
  child). Only the result travels back, pickled through a
  :func:`multiprocessing.Pipe`; it must be picklable (the exercises send a
  :class:`~vs_lib.teaching.exercises.Feedback`, three strings).
* The time limit is wall-clock time from the fork to the result; when it
  passes, the child is killed (SIGKILL) and :func:`run` reports ``"timeout"``.
* The memory limit is set in the child with ``resource.setrlimit(RLIMIT_AS)``
  where the OS offers it (Linux): the child may map ``memory_limit`` bytes
  more than the address space it inherits from its parent (a notebook kernel
  already maps libraries, thread stacks and BLAS buffers, which must not eat
  into the answer's share). An allocation beyond it raises ``MemoryError`` in
  the child. Where ``RLIMIT_AS`` is missing or refused the limit is skipped.
* The child ignores SIGINT, so a Ctrl-C in the notebook (which a terminal or
  Jupyter sends to the whole process group) interrupts only the parent, which
  then kills the child and re-raises ``KeyboardInterrupt``. A
  ``KeyboardInterrupt`` raised by the function itself is an ordinary error of
  the child.
* Where there is no fork (Windows) :func:`available` is False and the caller
  must run the function in-process (see :func:`vs_lib.teaching.exercises.check`).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
import warnings
from collections.abc import Callable
from typing import Any

try:
    import resource
except ImportError:  # no resource module (Windows): no memory limit
    resource = None

#: Outcomes of :func:`run`.
OK, RAISED, TIMEOUT, DIED = "ok", "raised", "timeout", "died"

#: Seconds the parent waits for a child that has sent its result to exit before killing it.
_EXIT_GRACE_S = 5.0


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What became of a sandboxed call.

    Attributes
    ----------
    status : str
        :data:`OK` (``value`` is the function's result), :data:`RAISED` (the
        function raised: ``error`` is ``"Name: message"`` and ``exception``
        the exception's class name), :data:`TIMEOUT` (killed at the time
        limit) or :data:`DIED` (the child ended without a result: ``error``
        names its exit code or signal).
    value : object
        The function's return value (only with :data:`OK`).
    error : str
        What went wrong, in words ("" with :data:`OK`).
    exception : str
        The class name of the exception raised in the child (with :data:`RAISED`).
    memory_limit : int or None
        The address-space limit set in the child, bytes, or None where none was set.
    """

    status: str
    value: Any = None
    error: str = ""
    exception: str = ""
    memory_limit: int | None = None


def available() -> bool:
    """True where the ``"fork"`` start method exists (Linux, macOS): :func:`run` can sandbox."""
    return "fork" in multiprocessing.get_all_start_methods()


def format_bytes(n: float) -> str:
    """``n`` bytes in GiB or MiB, for messages (``4 GiB``, ``512 MiB``)."""
    gib = n / 2 ** 30
    return f"{gib:.3g} GiB" if gib >= 1 else f"{n / 2 ** 20:.3g} MiB"


def _inherited_address_space() -> int:
    """The size of this process's address space in bytes (Linux /proc), or 0 where it cannot be read."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[0])
        return pages * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return 0


def address_space_limited() -> bool:
    """True when this process runs under a soft ``RLIMIT_AS`` (as a child of :func:`run` with a memory limit)."""
    if resource is None or not hasattr(resource, "RLIMIT_AS"):
        return False
    try:
        return resource.getrlimit(resource.RLIMIT_AS)[0] != resource.RLIM_INFINITY
    except (ValueError, OSError):
        return False


def _limit_address_space(extra: int | None) -> int | None:
    """Cap this process's address space at what it maps now plus ``extra`` bytes; the limit set, or None."""
    if extra is None or resource is None or not hasattr(resource, "RLIMIT_AS"):
        return None
    try:
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = _inherited_address_space() + int(extra)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        if soft != resource.RLIM_INFINITY and soft < limit:
            return soft          # already tighter than ours: keep it
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        return limit
    except (ValueError, OSError):  # refused or not enforced here: run without a memory limit
        return None


def _child(conn, fn: Callable[[], Any], memory_limit: int | None) -> None:
    """The child's body: no SIGINT, the memory limit, ``fn()``, and the outcome sent to the parent."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread (cannot happen after a fork; harmless if it does)
        pass
    limit = _limit_address_space(memory_limit)
    try:
        out = Outcome(OK, value=fn(), memory_limit=limit)
    except BaseException as exc:  # noqa: BLE001 - everything the function raises is the parent's news
        msg = str(exc)
        out = Outcome(RAISED, error=f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__,
                      exception=type(exc).__name__, memory_limit=limit)
    try:
        conn.send(out)
    except BaseException as exc:  # noqa: BLE001 - e.g. an unpicklable value: say so instead
        conn.send(Outcome(RAISED, error=f"the result could not be sent back ({type(exc).__name__}: {exc})",
                          exception=type(exc).__name__, memory_limit=limit))
    conn.close()


def _death(exitcode: int | None) -> str:
    """Words for a child's exit code (negative: the signal that killed it)."""
    if exitcode is None:
        return "it did not end"
    if exitcode >= 0:
        return f"it exited with exit code {exitcode}"
    try:
        name = signal.Signals(-exitcode).name
    except ValueError:
        name = f"signal {-exitcode}"
    why = {"SIGKILL": ": perhaps the system ran out of memory", "SIGSEGV": ", a segmentation fault",
           "SIGABRT": ", an abort (e.g. a failed allocation in compiled code)"}.get(name, "")
    return f"it was killed by signal {-exitcode} ({name}{why})"


def _stop(proc) -> None:
    if proc.is_alive():
        proc.kill()
    proc.join()


def run(fn: Callable[[], Any], time_limit: float, memory_limit: int | None = None) -> Outcome:
    """Call ``fn()`` in a forked child process within ``time_limit`` seconds and ``memory_limit`` more bytes.

    Parameters
    ----------
    fn : callable
        Called without arguments in the child; its return value must be picklable.
    time_limit : float
        Seconds of wall-clock time, from the fork to the result.
    memory_limit : int or None
        Bytes of address space the child may map beyond what it inherits
        (``RLIMIT_AS``, where the OS offers it); None for no limit.

    Returns
    -------
    Outcome
        Never raises for anything the child does; a ``KeyboardInterrupt`` in
        the parent (Ctrl-C) kills the child and is re-raised.

    Raises
    ------
    RuntimeError
        Where there is no fork (see :func:`available`).
    """
    if not available():
        raise RuntimeError("no 'fork' start method on this platform: the sandbox cannot run here")
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, fn, memory_limit), name="vs_lib-sandbox")
    with warnings.catch_warnings():   # Python >= 3.12 warns on fork in a threaded process; the child only runs fn
        warnings.filterwarnings("ignore", message=r".*use of fork\(\) may lead to deadlocks", category=DeprecationWarning)
        proc.start()
    send.close()                      # the child holds the only writing end: its death reads as EOF
    try:
        deadline = time.monotonic() + time_limit
        while True:
            left = deadline - time.monotonic()
            ready = multiprocessing.connection.wait([recv, proc.sentinel], timeout=max(left, 0.0))
            if recv in ready or recv.poll(0):
                try:
                    out = recv.recv()
                except (EOFError, OSError):  # the child died before it sent anything
                    proc.join(_EXIT_GRACE_S)
                    return Outcome(DIED, error=_death(proc.exitcode))
                proc.join(_EXIT_GRACE_S)
                return out if isinstance(out, Outcome) else Outcome(DIED, error="it sent back something else")
            if proc.sentinel in ready:
                proc.join(_EXIT_GRACE_S)
                return Outcome(DIED, error=_death(proc.exitcode))
            if left <= 0:
                return Outcome(TIMEOUT, error=f"it ran out of its time limit of {time_limit:g} s")
    finally:                           # also on Ctrl-C in the parent: never leave the child running
        _stop(proc)
        recv.close()
