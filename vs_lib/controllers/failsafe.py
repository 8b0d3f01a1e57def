"""The failsafe supervisor all four controllers share: wait, track, hold, give up; latched, logged, counted.

A small state machine in the spirit of PX4's commander. Every controller of
the paper's comparison (IBVS, IBVS-MPC, ESKF-VMPC, ESKF-PRE-VMPC) owns one
:class:`Failsafe`, tells it each tick what the camera delivered and what its
estimator and solver report, and sends the controller's own command only in
``"track"``. In every other mode the command is :func:`hold_command`: the
autopilot's velocity hold (zero velocity and yaw rate) on the measured state,
which brakes and holds position; never an open-loop thrust.

Modes and transitions (each logged as a :class:`Transition` with its reason):

* ``"wait"`` (the start): hold until a run of ``FailsafeParams.resume_frames``
  usable frames has arrived with a healthy estimate, then ``"track"`` (for
  the ESKF controllers the frames after the first have passed the gates of
  the filter the first started: a view that agrees with itself). No such frame within
  ``FailsafeParams.wait_timeout_s``: ``"abort"``.
* ``"track"``: fly the controller's command. Enter ``"hold"`` when no usable
  frame has arrived for longer than the controller's blind-flight limit
  (``max_blind_s``), when the estimator reports a problem, or after
  ``max_solver_failures`` failed solves in a row (the controller's own limit).
* ``"hold"`` is latched: it stays until its exit condition holds, a run of
  ``FailsafeParams.resume_frames`` usable frames since the hold began with a
  healthy estimate and, for a hold that the solver caused, a successful solve
  (controllers keep solving in the hold without applying the result). A hold
  longer than ``FailsafeParams.give_up_s``: ``"abort"``.
* ``"abort"`` is final: the vehicle holds and the runner ends the run with the
  named reason (``"failsafe: <reason>"``, :data:`vs_lib.sim.log.FAILSAFE`).

A *usable* frame is a reliable detection the controller accepted (for the
ESKF controllers: one that passed the innovation gate). Unreliable or
rejected frames break a run of usable frames; ticks without a frame do not.

Choices where the paper is silent (the paper's controllers have no
failsafe): three frames to resume (0.2 s at 15 Hz, enough for a re-started
filter to have gated two frames against its first), 10 s of waiting or
holding before giving up (a hovering inspection vehicle has the battery for
it, and a 5 s camera outage ends in tracking, not in a failure), and five
failed solves in a row (the shifted previous plan covers them, 50 ms at
100 Hz).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from vs_lib import validation as check
from vs_lib.vehicle.commands import VelocityCommand

WAIT, TRACK, HOLD, ABORT = "wait", "track", "hold", "abort"

#: The modes, in the order of their codes in the ``failsafe_mode`` diagnostic (0 wait ... 3 abort).
MODES = (WAIT, TRACK, HOLD, ABORT)

#: Why a hold began (the ``cause`` of a :class:`Transition` into ``"hold"``; counted per cause).
BLIND, ESTIMATE, SOLVER = "blind", "estimate", "solver"
CAUSES = (BLIND, ESTIMATE, SOLVER)


@dataclasses.dataclass(frozen=True)
class FailsafeParams:
    """Limits of the failsafe supervisor (the module docstring gives the reasons for the defaults).

    Attributes
    ----------
    resume_frames : int
        Usable frames in a row that start tracking, and (counted since the hold
        began) that end a hold (>= 1), frames.
    wait_timeout_s : float
        Longest wait for a first usable frame before giving up, s (> 0).
    give_up_s : float
        Longest hold before giving up, s (> 0).
    """

    resume_frames: int = 3
    wait_timeout_s: float = 10.0
    give_up_s: float = 10.0

    def __post_init__(self):
        C = "FailsafeParams"
        check.integer(C, "resume_frames", self.resume_frames, low=1)
        for name in ("wait_timeout_s", "give_up_s"):
            check.positive(C, name, getattr(self, name), unit="s", types=(int, float))


class Transition(NamedTuple):
    """One change of mode.

    Attributes
    ----------
    t : float
        Time, s.
    source, target : str
        Modes (:data:`MODES`).
    cause : str
        For a hold: :data:`CAUSES`; otherwise ``""``.
    reason : str
        What happened, in words.
    """

    t: float
    source: str
    target: str
    cause: str
    reason: str


def hold_command() -> VelocityCommand:
    """The hold: the autopilot's velocity hold, zero velocity and yaw rate (on the measured state)."""
    return VelocityCommand(v=np.zeros(3), yaw_rate=0.0)


class Failsafe:
    """The supervisor of the module docstring.

    Parameters
    ----------
    params : FailsafeParams
    max_blind_s : float
        The controller's blind-flight limit: longest tracking without a usable frame, s (> 0).
    max_solver_failures : int
        Failed solves in a row that start a hold (>= 1; the MPC controllers' ``max_failures``).
    """

    def __init__(self, params: FailsafeParams | None = None, max_blind_s: float = 0.5,
                 max_solver_failures: int = 5):
        self.params = params or FailsafeParams()
        if not isinstance(self.params, FailsafeParams):
            raise TypeError(f"Failsafe: params must be a FailsafeParams, got {type(self.params).__name__}")
        self.max_blind_s = check.positive("Failsafe", "max_blind_s", max_blind_s, unit="s", types=(int, float))
        self.max_solver_failures = check.integer("Failsafe", "max_solver_failures", max_solver_failures, low=1)
        self.reset()

    def reset(self) -> None:
        """Back to ``"wait"`` with empty counters (call at the start of every mission)."""
        self.mode = WAIT
        self.transitions: list[Transition] = []
        self.abort_reason: str | None = None
        self._t0 = None
        self._t_frame = -math.inf     # time of the last usable frame
        self._run = 0                 # usable frames in a row (since the hold began)
        self._t_hold = math.nan
        self._cause = ""
        self._hold_reason = ""
        self._solver_failures = 0
        self._solver_ok = False       # the last solve succeeded
        self.ticks = dict.fromkeys(MODES, 0)
        self.holds = dict.fromkeys(CAUSES, 0)
        self.hold_ticks = dict.fromkeys(CAUSES, 0)

    # ------------------------------------------------------------ transitions
    def _go(self, t: float, target: str, reason: str, cause: str = "") -> None:
        self.transitions.append(Transition(float(t), self.mode, target, cause, reason))
        if target == HOLD:
            self.holds[cause] += 1
            self._t_hold, self._cause, self._hold_reason = t, cause, reason
            self._run = 0
        elif target == ABORT:
            self.abort_reason = reason
        self.mode = target

    def frame(self, t: float, usable: bool | None) -> None:
        """Tell the supervisor what arrived at this tick: None nothing, True a usable frame, False a bad one."""
        if usable is None:
            return
        if usable:
            self._run += 1
            self._t_frame = t
        else:
            self._run = 0

    def solver(self, t: float, ok: bool) -> str:
        """Tell the supervisor how this tick's solve went; returns the mode (a hold may begin)."""
        self._solver_ok = bool(ok)
        self._solver_failures = 0 if ok else self._solver_failures + 1
        n = self.max_solver_failures
        if self.mode == TRACK and self._solver_failures >= n:
            self._go(t, HOLD, f"solver failed {n} times in a row", SOLVER)
        return self.mode

    def tick(self, t: float, estimate_problem: str | None = None) -> str:
        """Advance the state machine at time ``t`` (after :meth:`frame`); returns the mode for this tick.

        Parameters
        ----------
        t : float
            Time, s.
        estimate_problem : str or None
            What is wrong with the estimate (None: healthy, or no estimator).
        """
        pr = self.params
        if self._t0 is None:
            self._t0 = t
        healthy = estimate_problem is None
        if self.mode == WAIT:
            if self._run >= pr.resume_frames and healthy:
                self._go(t, TRACK, f"{self._run} usable frames in a row and a healthy estimate")
            elif t - self._t0 > pr.wait_timeout_s:
                self._go(t, ABORT, f"no usable frame within {pr.wait_timeout_s:g} s of the start")
        elif self.mode == TRACK:
            if not healthy:
                self._go(t, HOLD, f"estimate: {estimate_problem}", ESTIMATE)
            elif t - self._t_frame > self.max_blind_s:
                self._go(t, HOLD, f"no usable frame for {self.max_blind_s:g} s", BLIND)
        elif self.mode == HOLD:
            solver_ready = self._cause != SOLVER or self._solver_ok
            if self._run >= pr.resume_frames and healthy and solver_ready:
                self._go(t, TRACK, f"{self._run} usable frames in a row after a hold ({self._cause})")
            elif t - self._t_hold > pr.give_up_s:
                self._go(t, ABORT, f"held {pr.give_up_s:g} s without recovering ({self._hold_reason})")
        self.ticks[self.mode] += 1
        if self.mode == HOLD:
            self.hold_ticks[self._cause] += 1
        return self.mode

    # ------------------------------------------------------------ reporting
    @property
    def cause(self) -> str:
        """The cause of the current (or last) hold, ``""`` before any."""
        return self._cause

    @property
    def mode_code(self) -> float:
        """The mode as a number for the per-tick diagnostics (index in :data:`MODES`)."""
        return float(MODES.index(self.mode))

    def events(self) -> dict:
        """Counters for the run's metrics: holds and hold ticks per cause, resumes, aborts, transitions,
        and the solver and blind holds under the names the study's records read."""
        out = {f"failsafe_holds_{c}": self.holds[c] for c in CAUSES}
        out.update({f"failsafe_hold_ticks_{c}": self.hold_ticks[c] for c in CAUSES})
        out["failsafe_wait_ticks"] = self.ticks[WAIT]
        out["failsafe_resumes"] = sum(tr.source == HOLD and tr.target == TRACK for tr in self.transitions)
        out["failsafe_aborts"] = int(self.mode == ABORT)
        out["failsafe_transitions"] = len(self.transitions)
        # the names the study's records read (vs_lib.study.sweeps.RECORD_FIELDS): solver and blind holds
        out["hover_fallbacks"] = self.holds[SOLVER]
        out["blind_hover_episodes"] = self.holds[BLIND]
        out["blind_hover_ticks"] = self.hold_ticks[BLIND]
        return out
