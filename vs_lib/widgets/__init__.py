"""Interactive panels for the notebooks: a panel base with the output helpers, then one module per panel.
"""

from vs_lib.widgets.base import (png_output, text_output, table_output, mission_rows, show_error, float_slider, PanelDisplay)
from vs_lib.widgets.camera import (DEFAULT_D, DEFAULT_HEIGHT, CameraPanel, camera_panel)
from vs_lib.widgets.control import (CONTROLLERS, BaselinePanel, baseline_panel)
from vs_lib.widgets.estimation import (EskfPanel, eskf_panel)
from vs_lib.widgets.simulator import (PANEL_WIND_VARIANCE, PANEL_WIND_CORRELATION_S, SimulatorPanel, simulator_panel)
from vs_lib.widgets.studio import (METHODS, default_scenario, StudioConfig, get_path, replace_path, CONTROLS, COMPARE_KEYS, apply_control, mission_figure, MissionPanel, compare_figure, ComparePanel, mission_panel, compare_panel)
from vs_lib.widgets.vision import (SLIDERS, VisionPanel, vision_panel)
from vs_lib.widgets.vmpc import (PANEL_PIPE_LENGTH, VmpcPanel, vmpc_panel)
