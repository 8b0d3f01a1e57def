"""When a mission counts as an inspection: the off-the-pipe criterion.

Reaching the end of the pipe is not enough. A vehicle that drifts beside the
pipe still "arrives", but while it flies more than half a diameter to one side
of the axis it is no longer above the pipe and the downward camera sees its
flank or the ground beside it, not the top that is being inspected. The paper
reports crashes and lost tracking but states no such rule; ours is:

* a tick is *off the pipe* when the horizontal distance from the axis exceeds
  the pipe's radius, ``|lateral| > D/2``;
* each off-pipe tick counts one tick length, ``dt``; the off-pipe time is the
  total over the run, not only the longest stretch (a vehicle that swings out
  and back again and again has not inspected the pipe either);
* the run fails with :data:`OFF_PIPE` ("off the pipe") at the first tick at
  which that total exceeds ``limit_s`` (1 s by default,
  :attr:`vs_lib.sim.scenarios.Scenario.max_off_pipe_s`).

The runner (:func:`vs_lib.sim.runner.run`) keeps an :class:`OffPipeClock` and
stops on it like on its other failures; :func:`off_pipe_outcome` applies the
same clock to a recorded lateral history (hand-made logs in the tests, or a
log of an older run).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vs_lib import validation as check

#: Failure reason of a run that spent too long beside the pipe.
OFF_PIPE = "off the pipe"

#: Slack on the comparison of accumulated tick time with the limit, s (float rounding of k * dt).
_TIME_EPS = 1e-9


class OffPipeClock:
    """Accumulates the time flown with ``|lateral| > half_width_m``, one tick at a time.

    Parameters
    ----------
    half_width_m : float
        Half the pipe's diameter, ``D/2``, m (> 0).
    limit_s : float
        Longest total off-pipe time that still counts as an inspection, s (> 0).
    dt_s : float
        Length of one tick, s (> 0).
    """

    def __init__(self, half_width_m: float, limit_s: float, dt_s: float):
        C, number = "OffPipeClock", check.REAL_NUMBER_TYPES
        self.half_width_m = check.positive(C, "half_width_m", half_width_m, unit="m", types=number)
        self.limit_s = check.positive(C, "limit_s", limit_s, unit="s", types=number)
        self.dt_s = check.positive(C, "dt_s", dt_s, unit="s", types=number)
        self.n_off = 0
        self.max_abs_lateral_m = 0.0

    @property
    def time_off_s(self) -> float:
        """Total time off the pipe so far, s."""
        return self.n_off * self.dt_s

    @property
    def exceeded(self) -> bool:
        """True once the off-pipe time is over the limit."""
        return self.time_off_s > self.limit_s + _TIME_EPS

    def tick(self, lateral_m: float) -> bool:
        """Count one tick at lateral offset ``lateral_m`` (m); True when the limit is now exceeded."""
        a = abs(float(lateral_m))
        if a > self.max_abs_lateral_m:
            self.max_abs_lateral_m = a
        if a > self.half_width_m:
            self.n_off += 1
        return self.exceeded


@dataclasses.dataclass(frozen=True)
class OffPipeOutcome:
    """The criterion applied to a lateral history.

    Attributes
    ----------
    failed : bool
        The off-pipe time exceeded the limit.
    fail_index : int or None
        First tick at which it did (None if it never did).
    time_off_pipe_s : float
        Off-pipe time up to and including ``fail_index`` (the whole history if it never failed), s.
    max_lateral_m : float
        Largest ``|lateral|`` over the same ticks, m.
    """

    failed: bool
    fail_index: int | None
    time_off_pipe_s: float
    max_lateral_m: float


def off_pipe_outcome(lateral_m, half_width_m: float, dt_s: float, limit_s: float = 1.0) -> OffPipeOutcome:
    """Run :class:`OffPipeClock` over a recorded lateral history.

    Parameters
    ----------
    lateral_m : array_like (K,)
        Signed horizontal offset from the pipe axis at each tick, m (finite).
    half_width_m : float
        ``D/2``, m.
    dt_s : float
        Tick length, s.
    limit_s : float
        Allowed total off-pipe time, s.

    Returns
    -------
    OffPipeOutcome
    """
    lat = np.asarray(lateral_m, dtype=float)
    if lat.ndim != 1 or not np.all(np.isfinite(lat)):
        raise ValueError(f"lateral_m must be a finite 1-D array of offsets in m, got shape {lat.shape}")
    clock = OffPipeClock(half_width_m, limit_s, dt_s)
    for k, x in enumerate(lat):
        if clock.tick(x):
            return OffPipeOutcome(True, k, clock.time_off_s, clock.max_abs_lateral_m)
    return OffPipeOutcome(False, None, clock.time_off_s, clock.max_abs_lateral_m)
