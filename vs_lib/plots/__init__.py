"""Figures: one module per topic, each drawing into matplotlib Axes; nothing here runs a simulation.

:mod:`~vs_lib.plots.style` holds the one palette (a colour per quantity:
``theta``, ``r``, truth, estimate, detection, ...) and ``new_axes``; every
topic module draws with it. Topic modules: :mod:`~vs_lib.plots.camera_view`
(the camera's view of the pipe), :mod:`~vs_lib.plots.mission` (features,
timing and wind of a mission),
:mod:`~vs_lib.plots.world` (the track in 2D and 3D),
:mod:`~vs_lib.plots.control` (IBVS and IBVS-MPC commands),
:mod:`~vs_lib.plots.estimation` (the ESKF's estimates),
:mod:`~vs_lib.plots.prediction` (midlines and prediction errors),
:mod:`~vs_lib.plots.vmpc` (horizons, inputs, solve times),
:mod:`~vs_lib.plots.detection` (the detector on an image) and
:mod:`~vs_lib.plots.animation` (a flight as an animation).
"""

from __future__ import annotations

from vs_lib.plots import (animation, camera_view, control, detection, estimation, mission, prediction, style,
                          vmpc, world)
from vs_lib.plots.camera_view import draw_camera_view, draw_pipeline_view
from vs_lib.plots.mission import plot_features, plot_timing, plot_wind

__all__ = ["animation", "camera_view", "control", "detection", "estimation", "mission", "prediction", "style",
           "vmpc", "world", "draw_camera_view", "draw_pipeline_view", "plot_features", "plot_timing", "plot_wind"]
