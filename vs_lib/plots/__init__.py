"""Figures: one style (a palette keyed by quantity and one ``new_axes``), then one module per topic. Every function returns or draws into matplotlib Axes; nothing here runs a simulation.
"""

from vs_lib.plots.animation import (frame_ticks, flight_animation, animation_html)
from vs_lib.plots.camera_view import (COLORS, draw_camera_view, draw_pipeline_view)
from vs_lib.plots.control import (AXIS_COLORS, CTRL_COLORS, DROP_STEP, plot_commands, plot_solve_times, plot_path_over_pipe)
from vs_lib.plots.detection import (VISION_COLORS, draw_detection)
from vs_lib.plots.estimation import (EST_COLORS, D_COLORS, D_LABELS, estimate_rmse, plot_covariance_band, plot_estimate, plot_disturbance)
from vs_lib.plots.mission import (SIM_COLORS, MIN_FEATURE_SPAN, EVENT_COLORS, plot_features, plot_timing, plot_wind)
from vs_lib.plots.prediction import (EVENT_STYLE, LABELS, midline_pixels, draw_midlines, prediction_error, prediction_rmse, plot_prediction_error)
from vs_lib.plots.vmpc import (VMPC_COLORS, INPUT_COLORS, Horizon, log_x_o, horizon_error, plot_horizon, HorizonRecorder, plot_inputs, plot_solve_times_over_t, plot_height_profile)
from vs_lib.plots.world import (TUBE_STEP, path_arc_length, plot_track_top, plot_profile, plot_track_3d)
