"""The closed-loop simulation: scenarios (frozen data), the runner, its log, the metrics and the completion criterion.
"""

from __future__ import annotations

from vs_lib.sim.scenarios import (Scenario, paper_sim, paper_real, PAPER_REAL_CASES,
    degraded_analog_camera, height_for_width, VISION_MODES)
from vs_lib.sim.runner import run, initial_pose
from vs_lib.sim.log import (Log, Result, FAILURE_REASONS, CRASH, LOST, LEFT_PIPE, TIMEOUT, BAD_COMMAND,
    CONTROLLER_ERROR, NON_FINITE_STATE, FAILSAFE)
from vs_lib.sim.metrics import compute_metrics
from vs_lib.sim.completion import OFF_PIPE, OffPipeClock, off_pipe_outcome

__all__ = ["Scenario", "paper_sim", "paper_real", "PAPER_REAL_CASES", "degraded_analog_camera",
    "height_for_width", "VISION_MODES", "run", "initial_pose", "Log", "Result", "FAILURE_REASONS", "CRASH",
    "LOST", "LEFT_PIPE", "TIMEOUT", "BAD_COMMAND", "CONTROLLER_ERROR", "NON_FINITE_STATE", "FAILSAFE", "compute_metrics", "OFF_PIPE", "OffPipeClock",
    "off_pipe_outcome"]
