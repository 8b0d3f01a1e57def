"""Interactive panels for the notebooks: the output helpers of :mod:`~vs_lib.widgets.base`, then one module per panel.

Panels: :func:`camera_panel` (the camera and the line feature),
:func:`simulator_panel` (a short mission), :mod:`~vs_lib.widgets.control`
(IBVS and IBVS-MPC), :mod:`~vs_lib.widgets.estimation` (the ESKF),
:mod:`~vs_lib.widgets.vmpc` (the VMPC), :mod:`~vs_lib.widgets.vision` (the
renderer and the detector) and :mod:`~vs_lib.widgets.studio` (the design
studio: the whole loop, and an A/B comparison).
"""

from __future__ import annotations

from vs_lib.widgets import base, camera, control, estimation, simulator, studio, vision, vmpc
from vs_lib.widgets.camera import camera_panel
from vs_lib.widgets.control import baseline_panel
from vs_lib.widgets.estimation import eskf_panel
from vs_lib.widgets.simulator import simulator_panel
from vs_lib.widgets.studio import compare_panel, mission_panel
from vs_lib.widgets.vision import vision_panel
from vs_lib.widgets.vmpc import vmpc_panel

__all__ = ["base", "camera", "control", "estimation", "simulator", "studio", "vision", "vmpc", "camera_panel",
           "baseline_panel", "eskf_panel", "simulator_panel", "compare_panel", "mission_panel", "vision_panel",
           "vmpc_panel"]
