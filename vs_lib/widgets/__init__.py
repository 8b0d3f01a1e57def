"""Interactive panels for the notebooks: the base class of :mod:`~vs_lib.widgets.panel`, then one module per panel.

Every panel is a :class:`~vs_lib.widgets.panel.Panel`: a table of controls
bound to a frozen configuration, run on each change, errors shown in the
panel (output items: :mod:`~vs_lib.widgets.base`). Panels:
:func:`camera_panel` (the camera and the line feature),
:func:`simulator_panel` (a short mission), :mod:`~vs_lib.widgets.control`
(IBVS and IBVS-MPC), :mod:`~vs_lib.widgets.estimation` (the ESKF),
:mod:`~vs_lib.widgets.vmpc` (the VMPC), :mod:`~vs_lib.widgets.vision` (the
renderer and the detector) and :mod:`~vs_lib.widgets.studio` (the design
studio: the whole loop, and an A/B comparison).
"""

from __future__ import annotations

from vs_lib.widgets import base, camera, control, estimation, panel, simulator, studio, vision, vmpc
from vs_lib.widgets.camera import CameraPanel, camera_panel
from vs_lib.widgets.control import BaselinePanel, baseline_panel
from vs_lib.widgets.estimation import EskfPanel, eskf_panel
from vs_lib.widgets.panel import Control, Panel
from vs_lib.widgets.simulator import SimulatorPanel, simulator_panel
from vs_lib.widgets.studio import ComparePanel, MissionPanel, compare_panel, mission_panel
from vs_lib.widgets.vision import VisionPanel, vision_panel
from vs_lib.widgets.vmpc import VmpcPanel, vmpc_panel

__all__ = ["BaselinePanel", "CameraPanel", "ComparePanel", "Control", "EskfPanel", "MissionPanel", "Panel",
           "SimulatorPanel", "VisionPanel", "VmpcPanel", "base", "baseline_panel", "camera", "camera_panel",
           "compare_panel", "control", "eskf_panel", "estimation", "mission_panel", "panel", "simulator",
           "simulator_panel", "studio", "vision", "vision_panel", "vmpc", "vmpc_panel"]
