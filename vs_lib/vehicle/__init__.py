"""The vehicle: parameters and presets, the motor mixer, the rigid-body plant with its rate loop, the PX4-like velocity autopilot, the command types and the :class:`Plant` protocol the runner flies.
"""

from __future__ import annotations

from vs_lib.vehicle.params import QuadrotorParams, ROTOR_LAYOUT, ROTOR_YAW_SIGN
from vs_lib.vehicle.mixer import mix, allocation_matrix
from vs_lib.vehicle.plant import Quadrotor
from vs_lib.vehicle.protocol import Plant, PlantFactory
from vs_lib.vehicle.autopilot import VelocityAutopilotParams, VelocityAutopilot
from vs_lib.vehicle.commands import CtbrCommand, VelocityCommand

__all__ = ["QuadrotorParams", "ROTOR_LAYOUT", "ROTOR_YAW_SIGN", "mix", "allocation_matrix", "Quadrotor",
    "Plant", "PlantFactory", "VelocityAutopilotParams", "VelocityAutopilot", "CtbrCommand",
    "VelocityCommand"]
