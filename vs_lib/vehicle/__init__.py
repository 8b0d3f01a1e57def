"""The vehicle: parameters and presets, the motor mixer, the rigid-body plant with its rate loop, the PX4-like velocity autopilot, the command types and the :class:`Plant` protocol the runner flies.
"""

from vs_lib.vehicle.autopilot import (VelocityAutopilotParams, VelocityAutopilot)
from vs_lib.vehicle.commands import (CtbrCommand, VelocityCommand)
from vs_lib.vehicle.mixer import (mix, allocation_matrix)
from vs_lib.vehicle.params import (ROTOR_LAYOUT, ROTOR_YAW_SIGN, QuadrotorParams)
from vs_lib.vehicle.plant import (Quadrotor)
