"""What a controller sends to the vehicle: the two command interfaces of the simulator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def _finite(values) -> bool:
    """``np.all(np.isfinite(values))``: by ``math.isfinite`` on a Python number or on the floats of a float64
    array (a command's few entries: a tenth of the cost), by numpy for anything else."""
    if isinstance(values, float):
        return math.isfinite(values)
    if type(values) is np.ndarray and values.dtype == np.float64:
        return all(map(math.isfinite, values.ravel().tolist()))
    return bool(np.all(np.isfinite(values)))


@dataclasses.dataclass(frozen=True, eq=False)
class CtbrCommand:
    """Collective thrust and body rates, flown by the plant's rate loop.

    Attributes
    ----------
    c : float
        Collective thrust command, N (the plant applies its unknown thrust map).
    omega : ndarray (3,)
        Body-rate command ``(wx, wy, wz)``, rad/s.
    """

    c: float
    omega: np.ndarray

    def is_finite(self) -> bool:
        return _finite(self.c) and _finite(self.omega)


@dataclasses.dataclass(frozen=True, eq=False)
class VelocityCommand:
    """World-frame velocity and yaw rate, flown through the PX4-like velocity autopilot.

    Attributes
    ----------
    v : ndarray (3,)
        Velocity set-point in W, m/s.
    yaw_rate : float
        Yaw-rate set-point, rad/s.
    """

    v: np.ndarray
    yaw_rate: float

    def is_finite(self) -> bool:
        return _finite(self.v) and _finite(self.yaw_rate)
