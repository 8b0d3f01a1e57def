"""The log of one mission (arrays per tick and per frame) and its :class:`Result`, with the named failure reasons."""

from __future__ import annotations

import dataclasses

import numpy as np

from vs_lib.sensing.silhouette import FULL, NONE, PARTIAL
from vs_lib.sim.completion import OFF_PIPE

_STATUS_CODE = {FULL: 0, PARTIAL: 1, NONE: 2}


#: Failure reasons reported in ``metrics["failure_reason"]`` (and :data:`vs_lib.sim.completion.OFF_PIPE`:
#: more than ``scenario.max_off_pipe_s`` in total with ``|lateral| > D/2``).
CRASH, LOST, LEFT_PIPE, TIMEOUT, BAD_COMMAND = ("crash", "pipe lost", "left the pipe", "time out",
                                                "non-finite command")


#: A controller raised (in ``reset``, ``update`` or ``diagnostics``) or returned something that is not a
#: command: the run ends there with its log, as ``"controller error: <type>: <message>"``.
CONTROLLER_ERROR = "controller error"

#: The plant's state stopped being finite (or its arithmetic failed): the run ends there with its log.
NON_FINITE_STATE = "non-finite state"

#: The controller's failsafe gave up (:mod:`vs_lib.controllers.failsafe`): ``"failsafe: <reason>"``; the
#: vehicle was holding position when the run ended.
FAILSAFE = "failsafe"

FAILURE_REASONS = (CRASH, LOST, LEFT_PIPE, OFF_PIPE, TIMEOUT, BAD_COMMAND, CONTROLLER_ERROR, NON_FINITE_STATE,
                   FAILSAFE)


@dataclasses.dataclass
class Log:
    """Arrays of one mission, one row per tick (state-sensor rate).

    Attributes
    ----------
    t : ndarray (K,)
        Time, s.
    p, v, psi, omega : ndarray (K, 3)
        True position (m), velocity in W (m/s), Euler angles (rad), body rates (rad/s).
    chi_true : ndarray (K, 2)
        Ground-truth features ``(theta, r)`` from the exact silhouette (NaN when not fully visible).
    rho_true, rho_f_true : ndarray (K,)
        Ground-truth widths on the centre and front rows, px.
    view_status : ndarray (K,) int
        0 full, 1 partial, 2 none.
    s : ndarray (K,)
        Arc length of the nearest centreline point, m.
    lateral, height : ndarray (K,)
        Horizontal distance from the axis (m, signed: + left of the pipe's
        direction) and height above the axis, m.
    wind : ndarray (K, 3)
        Wind velocity at the vehicle, m/s.
    cmd_c, cmd_omega : ndarray (K,), (K, 3)
        Thrust (N) and body rates (rad/s) sent to the plant (after the autopilot).
    cmd_v, cmd_yaw_rate : ndarray (K, 3), (K,)
        Velocity command (NaN for CTBR controllers).
    img_arrived : ndarray (K,) bool
        A frame was delivered at this tick.
    img_chi : ndarray (K, 2)
        Its measured features (NaN otherwise).
    img_reliable : ndarray (K,) bool
    frames_t, frames_event : ndarray (F,)
        Capture times and ``EVENT_*`` of every camera frame.
    diagnostics : dict[str, ndarray (K,)]
        What the controller reported each tick.
    transitions : list of vs_lib.controllers.failsafe.Transition
        The controller's failsafe transitions (time, modes, cause, reason); empty without a failsafe.
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    psi: np.ndarray
    omega: np.ndarray
    chi_true: np.ndarray
    rho_true: np.ndarray
    rho_f_true: np.ndarray
    view_status: np.ndarray
    s: np.ndarray
    lateral: np.ndarray
    height: np.ndarray
    wind: np.ndarray
    cmd_c: np.ndarray
    cmd_omega: np.ndarray
    cmd_v: np.ndarray
    cmd_yaw_rate: np.ndarray
    img_arrived: np.ndarray
    img_chi: np.ndarray
    img_reliable: np.ndarray
    frames_t: np.ndarray
    frames_event: np.ndarray
    diagnostics: dict
    transitions: list = dataclasses.field(default_factory=list)

    @classmethod
    def allocate(cls, n: int) -> "Log":
        nan = lambda *shape: np.full((n,) + shape, np.nan)  # noqa: E731
        return cls(t=nan(), p=nan(3), v=nan(3), psi=nan(3), omega=nan(3), chi_true=nan(2), rho_true=nan(),
                   rho_f_true=nan(), view_status=np.full(n, 2, dtype=np.int8), s=nan(), lateral=nan(),
                   height=nan(), wind=nan(3), cmd_c=nan(), cmd_omega=nan(3), cmd_v=nan(3), cmd_yaw_rate=nan(),
                   img_arrived=np.zeros(n, bool), img_chi=nan(2), img_reliable=np.zeros(n, bool),
                   frames_t=np.zeros(0), frames_event=np.zeros(0, dtype=np.int8), diagnostics={})

    def detected_chi_at(self, k: int):
        """The measured chi (2,) of the newest frame delivered at or before tick ``k``, or None."""
        upto = self.img_arrived[:k + 1] & np.isfinite(self.img_chi[:k + 1]).all(axis=1)
        idx = np.flatnonzero(upto)
        return self.img_chi[idx[-1]].copy() if idx.size else None

    def estimated_chi_at(self, k: int):
        """The controller's estimate of chi (2,) at tick ``k`` (diagnostics ``chi_hat_*``), or None."""
        th, r = self.diagnostics.get("chi_hat_theta"), self.diagnostics.get("chi_hat_r")
        if th is None or r is None or not (np.isfinite(th[k]) and np.isfinite(r[k])):
            return None
        return np.array([th[k], r[k]])

    def truncate(self, k: int) -> "Log":
        """The first ``k`` ticks (arrays are copied)."""
        out = {}
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if f.name == "diagnostics":
                out[f.name] = {key: arr[:k].copy() for key, arr in val.items()}
            elif f.name.startswith("frames_") or f.name == "transitions":
                out[f.name] = val
            else:
                out[f.name] = val[:k].copy()
        return Log(**out)


@dataclasses.dataclass
class Result:
    """One mission: the scenario's name, the controller's name, the seed, the log and the metrics."""

    scenario: str
    controller: str
    seed: int
    log: Log
    metrics: dict
