"""The :class:`Plant` protocol: what the closed-loop runner needs of a vehicle's physics.

The runner (:func:`vs_lib.sim.run`) knows a plant only through this surface,
so any implementation plugs in through its ``plant`` argument, a
:data:`PlantFactory`. The numpy quadrotor :class:`vs_lib.vehicle.Quadrotor`
is the default; :class:`vs_lib.vehicle.rotorpy_plant.RotorPyPlant` wraps
RotorPy's ``Multirotor`` behind the same surface.

Conventions: world frame W with z up, body frame B with z along the thrust,
``psi = (phi, beta, alpha)`` roll, pitch, yaw (ZYX), ``R = R_WB``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from vs_lib.vehicle.params import QuadrotorParams


@runtime_checkable
class Plant(Protocol):
    """A quadrotor's physics driven by collective thrust and body rates.

    Attributes
    ----------
    p : ndarray (3,)
        Position in W, m.
    v : ndarray (3,)
        Velocity in W, m/s.
    R : ndarray (3, 3)
        Attitude ``R_WB``.
    psi : ndarray (3,)
        Euler angles ``(phi, beta, alpha)`` (ZYX), rad.
    omega : ndarray (3,)
        Body rates in B, rad/s.
    """

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    psi: np.ndarray
    omega: np.ndarray

    def reset(self, p=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), psi=(0.0, 0.0, 0.0),
              omega=(0.0, 0.0, 0.0)) -> None:
        """Set the state (m, m/s, rad, rad/s); the rotors at hover."""

    def state_floats(self) -> tuple:
        """``(p, v, R, omega)`` as plain tuples (``R`` row-major, nested), for the autopilot."""

    def step(self, c_cmd: float, omega_cmd, wind_W=(0.0, 0.0, 0.0)) -> None:
        """Advance one physics step under the command (N, rad/s) and the wind in W (m/s)."""


#: Builds a fresh plant for a mission: ``factory(vehicle, physics_hz) -> Plant``
#: (``vehicle`` the scenario's :class:`~vs_lib.vehicle.QuadrotorParams`, ``physics_hz`` in Hz).
PlantFactory = Callable[[QuadrotorParams, float], Plant]
