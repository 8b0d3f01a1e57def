"""The closed-loop simulation: scenarios (frozen data), the runner, its log, the metrics and the completion criterion.
"""

from vs_lib.sim.completion import (OFF_PIPE, OffPipeClock, OffPipeOutcome, off_pipe_outcome)
from vs_lib.sim.log import (CRASH, LOST, LEFT_PIPE, TIMEOUT, BAD_COMMAND, FAILURE_REASONS, Log, Result)
from vs_lib.sim.metrics import (compute_metrics)
from vs_lib.sim.runner import (initial_pose, run)
from vs_lib.sim.scenarios import (height_for_width, VISION_MODES, Scenario, PAPER_THRUST_MAP_GAIN, paper_sim, PAPER_REAL_CASES, degraded_analog_camera, paper_real)
