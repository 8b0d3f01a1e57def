"""What a controller sends to the vehicle: the two command interfaces of the simulator."""

from __future__ import annotations

import dataclasses

import numpy as np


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
        return bool(np.isfinite(self.c) and np.all(np.isfinite(self.omega)))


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
        return bool(np.all(np.isfinite(self.v)) and np.isfinite(self.yaw_rate))
