"""Interactive panels for the notebooks (ipywidgets 8; nothing in the core imports this module).

The panels render matplotlib figures to PNG and put them into a
``widgets.Output`` by setting its ``outputs`` directly, so they work the same
inside a Jupyter kernel and headless (tests), and leave no pyplot figures open.
"""

from __future__ import annotations

import dataclasses
import functools
import html
import math

import ipywidgets as ipw
import numpy as np
from matplotlib.figure import Figure

from vs_lib import scenarios, simulate
from vs_lib import wind as wind_models
from vs_lib.camera import Camera
from vs_lib.features import FeatureRows
from vs_lib.geometry import rotation_wb
from vs_lib.plots import draw_camera_view, plot_features
from vs_lib.plots_world import plot_track_top
from vs_lib.vision import PipeView, observe_cylinder
from vs_lib.panel_output import PanelDisplay, float_slider, show_error, png_output as _png_output, table_output

#: Pipe diameter of the paper's simulation, m (Table II, S).
DEFAULT_D = 1.5
#: Body height above the pipe axis, m: with ``Camera.paper_sim()`` and
#: ``D = 1.5 m`` the apparent width is then about the desired
#: ``rho_d = 300 px`` of Table II.
DEFAULT_HEIGHT = 2.4


class CameraPanel(PanelDisplay):
    """Sliders that place the vehicle over a straight pipe and show the camera view.

    The pipe lies on the ground (world ``z = 0``) along the world x axis: its
    axis is the line ``y = 0, z = D/2``. The sliders set the body pose: lateral
    offset ``y`` (m, world frame, + to the left of the pipe seen from behind),
    height of the body origin above the pipe axis (m), and the Euler angles
    roll, pitch, yaw (deg, ZYX as in :func:`vs_lib.geometry.rotation_wb`).

    Attributes
    ----------
    camera : Camera
    D : float
        Pipe diameter, m.
    rows : FeatureRows
        Rows of ``eta1`` and ``eta2``.
    sliders : dict of str -> ipywidgets.FloatSlider
        Keys ``"lateral"``, ``"height"``, ``"yaw"``, ``"roll"``, ``"pitch"``;
        ``continuous_update=False``, so a drag redraws once on release.
    output : ipywidgets.Output
        Holds the rendered view (PNG) or the error message.
    message : ipywidgets.HTML
        Status line: empty when the pipe is fully in view, otherwise why not.
    view : PipeView or None
        The view of the last :meth:`update`; None if it failed.
    error : str or None
        The message of the last failed or partial view; None when all is well.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, camera: Camera | None = None, D: float = DEFAULT_D, height: float = DEFAULT_HEIGHT):
        self.camera = Camera.paper_sim() if camera is None else camera
        if not isinstance(self.camera, Camera):
            raise ValueError(f"camera must be a vs_lib.camera.Camera or None, got {type(camera).__name__}")
        if not (isinstance(D, (int, float)) and math.isfinite(D) and D > 0):
            raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
        if not (isinstance(height, (int, float)) and 0.1 <= height <= 20.0):
            raise ValueError(f"height must be a body height above the pipe axis in [0.1, 20] m, got {height!r}")
        self.D = float(D)
        self.rows = FeatureRows.for_camera(self.camera)
        self.view: PipeView | None = None
        self.error: str | None = None

        slider = functools.partial(float_slider, label_em=9, width_em=26)

        self.sliders = {
            "lateral": slider(0.0, -3.0, 3.0, 0.05, "lateral offset (m)"),
            "height": slider(float(height), 0.1, max(8.0, float(height)), 0.05, "height above axis (m)"),
            "yaw": slider(0.0, -80.0, 80.0, 1.0, "yaw (deg)"),
            "roll": slider(0.0, -30.0, 30.0, 1.0, "roll (deg)"),
            "pitch": slider(0.0, -30.0, 30.0, 1.0, "pitch (deg)"),
        }
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())), self.message, self.output])
        self.update()

    # ------------------------------------------------------------------ pose
    def pose(self):
        """Body position ``p_WB`` (3,) m and attitude ``R_WB`` (3, 3) of the slider values."""
        s = {k: w.value for k, w in self.sliders.items()}
        p_WB = np.array([0.0, s["lateral"], 0.5 * self.D + s["height"]])
        psi = np.radians([s["roll"], s["pitch"], s["yaw"]])
        return p_WB, rotation_wb(psi)

    def _on_change(self, _change):
        self.update()

    def _fail(self, message: str) -> None:
        self.view = None
        self.error = message
        show_error(self.message, self.output, "No view", message)

    def update(self) -> PipeView | None:
        """Recompute the view from the sliders and redraw it into :attr:`output`.

        A setting with no view (camera inside the pipe, pipe seen across the
        image) shows its reason in the panel instead of raising.

        Returns
        -------
        PipeView or None
            The new :attr:`view` (None if the setting has no view).
        """
        p_WB, R_WB = self.pose()
        try:
            view = observe_cylinder(self.camera, p_WB, R_WB, p0=[0.0, 0.0, 0.5 * self.D],
                                    axis=[1.0, 0.0, 0.0], D=self.D, rows=self.rows)
        except ValueError as exc:
            self._fail(str(exc))
            return None
        self.view = view
        if view.visible:
            self.error = None
            self.message.value = ""
        else:
            self.error = ("pipe not fully in view: an edge leaves the image or lies behind the camera "
                          "on a feature row (chi is still computed from the lines)")
            self.message.value = f'<span style="color:#b35900"><b>Warning:</b> {html.escape(self.error)}</span>'
        cam = self.camera
        fig = Figure(figsize=(6.4, 6.4 * cam.height / cam.width + 1.0), layout="constrained")
        ax = fig.add_subplot()
        s = {k: w.value for k, w in self.sliders.items()}
        draw_camera_view(view, cam, ax=ax,
                         title=(f"offset {s['lateral']:+.2f} m, height {s['height']:.2f} m, "
                                f"yaw {s['yaw']:+.0f}, roll {s['roll']:+.0f}, pitch {s['pitch']:+.0f} deg"))
        self.output.outputs = (_png_output(fig, f"camera view: chi = {np.round(view.chi, 4).tolist()}"),)
        return view

    # --------------------------------------------------------------- display

def camera_panel(camera: Camera | None = None, D: float = DEFAULT_D, height: float = DEFAULT_HEIGHT) -> CameraPanel:
    """Slider panel over a straight pipe along world x on the ground, showing the camera view.

    Parameters
    ----------
    camera : Camera, optional
        Default ``Camera.paper_sim()``.
    D : float
        Pipe diameter, m (> 0); default 1.5 m (Table II, simulation).
    height : float
        Initial height of the body origin above the pipe axis, m, in [0.1, 20];
        the default 2.4 m gives about ``rho_d = 300 px`` with the paper's camera.

    Returns
    -------
    CameraPanel
        Display it (last expression of a cell) to show the sliders and the view.
    """
    return CameraPanel(camera=camera, D=D, height=height)


# ---------------------------------------------------------------------------
# Simulator panel: fly the ground-truth controller under wind and imperfect sensing
# ---------------------------------------------------------------------------
#: Variance of the wind's fluctuation along y_W, (m/s)^2: the paper's wind case (Sec. V-B).
PANEL_WIND_VARIANCE = 0.04
#: Correlation time of the wind's fluctuation, s (as :meth:`vs_lib.wind.GaussianGust.paper`).
PANEL_WIND_CORRELATION_S = 2.0


def _html_table(rows) -> dict:
    return table_output(rows, key_width=34)


class SimulatorPanel(PanelDisplay):
    """Sliders for the wind and the camera's imperfections, a Run button, and what the mission did.

    Each run flies the ground-truth controller (``"truth"``, which steers on
    the true position and never looks at the camera) for ``t_max`` s of a copy
    of the base scenario with the slider values, then draws the true and the
    delivered features (:func:`vs_lib.plots.plot_features`), the top view
    with the flown path (:func:`vs_lib.plots_world.plot_track_top`) and the
    metrics. Because this controller ignores the camera, the sliders of the
    camera change only what is *measured*, not the flight: it shows what a
    vision-based controller would have to work with.

    Slider keys and what they set:

    * ``"wind"``: mean wind speed along +y_W, m/s; a
      :class:`vs_lib.wind.GaussianGustParams` with the paper's fluctuation
      (variance 0.04 (m/s)^2 along y_W, correlation time 2 s); 0 = still air
      (:class:`vs_lib.wind.NoWindParams`). Replaces the base scenario's wind.
    * ``"camera_rate"``: frame rate, Hz (``camera_sensor.rate_hz``); it may
      not exceed the state and controller rate (100 Hz): the panel then
      shows the scenario's error message.
    * ``"sigma2"``: variance of the noise on ``chi`` (``sigma2_chi``; the
      paper's ``sigma^2``, 0.001 and 0.01).
    * ``"dropout"``: probability that a frame is lost (``p_dropout``).
    * ``"outlier"``: probability that a frame carries a false edge (``p_outlier``).
    * ``"seed"``: seed of the run's random draws.

    Attributes
    ----------
    base : vs_lib.scenarios.Scenario
        The scenario the sliders modify (its ``t_max`` is replaced).
    t_max : float
        Simulated time of a run, s.
    sliders : dict of str -> ipywidgets widget
        The keys above; ``continuous_update=False``. Moving a slider does not
        run: press :attr:`button` (or call :meth:`update`).
    button : ipywidgets.Button
        Runs the simulation; shows "running..." while it runs.
    output : ipywidgets.Output
        Holds the figure (PNG) and the metrics table, or the error message.
    message : ipywidgets.HTML
        Status line: running, done (with the wall time) or the error.
    scenario : Scenario or None
        The scenario of the last run (None if it could not be built).
    result : vs_lib.simulate.Result or None
        The last successful run; None after a failed one.
    error : str or None
        The message of the last failed run; None when it ran.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, base=None, t_max: float = 20.0, run: bool = True):
        if base is None:
            base = scenarios.paper_sim()
        if not isinstance(base, scenarios.Scenario):
            raise ValueError(f"base must be a vs_lib.scenarios.Scenario or None, got {type(base).__name__}")
        if not (isinstance(t_max, (int, float)) and math.isfinite(t_max) and t_max > 0):
            raise ValueError(f"t_max must be a simulated time > 0 s, got {t_max!r}")
        self.base = base
        self.t_max = float(t_max)
        self.scenario = None
        self.result = None
        self.error: str | None = None
        cs = base.camera_sensor
        mean = getattr(base.wind, "mean", getattr(base.wind, "velocity", (0.0, 0.0, 0.0)))
        wind0 = float(np.clip(mean[1], 0.0, 8.0))

        fslider = float_slider

        self.sliders = {
            "wind": fslider(wind0, 0.0, 8.0, 0.25, "wind along +y_W (m/s)"),
            "camera_rate": fslider(float(cs.rate_hz), 1.0, 150.0, 1.0, "camera rate (Hz)", ".0f"),
            "sigma2": fslider(float(cs.sigma2_chi), 0.0, 0.02, 0.0005, "chi noise variance σ²", ".4f"),
            "dropout": fslider(float(cs.p_dropout), 0.0, 0.9, 0.05, "dropout probability"),
            "outlier": fslider(float(cs.p_outlier), 0.0, 0.5, 0.05, "outlier probability"),
            "seed": ipw.IntSlider(value=0, min=0, max=99, description="seed", continuous_update=False,
                                  style={"description_width": "12em"}, layout=ipw.Layout(width="30em")),
        }
        self.button = ipw.Button(description="Run", button_style="primary", icon="play",
                                 tooltip=f"simulate {self.t_max:g} s with these settings")
        self.button.on_click(lambda _b: self.update())
        self.message = ipw.HTML(value="")
        self.output = ipw.Output()
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())),
                                ipw.HBox([self.button, self.message]), self.output])
        if run:
            self.update()

    # -------------------------------------------------------------- scenario
    def build_scenario(self):
        """The base scenario with the slider values and ``t_max`` (raises ValueError if invalid)."""
        s = {k: w.value for k, w in self.sliders.items()}
        if s["wind"] > 0:
            wind = wind_models.GaussianGustParams(mean=(0.0, float(s["wind"]), 0.0),
                                                  variance=(0.0, PANEL_WIND_VARIANCE, 0.0),
                                                  correlation_time=PANEL_WIND_CORRELATION_S)
        else:
            wind = wind_models.NoWindParams()
        camera_sensor = dataclasses.replace(self.base.camera_sensor, rate_hz=float(s["camera_rate"]),
                                            sigma2_chi=float(s["sigma2"]), p_dropout=float(s["dropout"]),
                                            p_outlier=float(s["outlier"]))
        return self.base.replace(camera_sensor=camera_sensor, wind=wind, t_max=self.t_max)

    def _fail(self, message: str) -> None:
        self.result = None
        self.error = message
        show_error(self.message, self.output, "Cannot run", message)

    def update(self):
        """Run the simulation with the slider values and redraw :attr:`output`.

        An invalid setting (e.g. a camera rate above the 100 Hz state rate)
        shows its ``ValueError`` message in the panel instead of raising.

        Returns
        -------
        vs_lib.simulate.Result or None
            The new :attr:`result` (None if the setting is invalid).
        """
        self.button.disabled = True
        self.button.description = "running..."
        self.message.value = f"<i>running {self.t_max:g} s of simulated flight...</i>"
        try:
            try:
                self.scenario = None
                sc = self.build_scenario()
                self.scenario = sc
                res = simulate.run(sc, "truth", seed=int(self.sliders["seed"].value))
            except ValueError as exc:
                self._fail(str(exc))
                return None
            self.result = res
            self.error = None
            self._draw(sc, res)
            m = res.metrics
            self.message.value = (f"done: {m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.2f} s "
                                  f"({m['realtime_factor']:.0f}x real time)")
            return res
        finally:
            self.button.disabled = False
            self.button.description = "Run"

    def _draw(self, sc, res) -> None:
        log, m = res.log, res.metrics
        fig = Figure(figsize=(12.0, 5.0), layout="constrained")
        gs = fig.add_gridspec(2, 2, width_ratios=(1.35, 1.0))
        a_th = fig.add_subplot(gs[0, 0])
        a_r = fig.add_subplot(gs[1, 0], sharex=a_th)
        a_top = fig.add_subplot(gs[:, 1])
        plot_features(log, ax=[a_th, a_r])
        plot_track_top(sc.pipeline, ax=a_top, path=log.p)
        # A short run covers a small part of the track: zoom onto it (4 m around the path).
        lo, hi = log.p[:, :2].min(axis=0) - 4.0, log.p[:, :2].max(axis=0) + 4.0
        if np.max(hi - lo) < 0.5 * sc.pipeline.length:
            a_top.set_xlim(lo[0], hi[0])
            a_top.set_ylim(lo[1], hi[1])
            a_top.set_title(f"{sc.pipeline.name or 'pipeline'}: top view near the flown path", fontsize=10)
        arrived = log.img_arrived & np.isfinite(log.img_chi).all(axis=1)
        err = log.img_chi[arrived] - log.chi_true[arrived]
        err = err[np.isfinite(err).all(axis=1)]
        rms = np.sqrt(np.mean(err**2, axis=0)) if err.size else np.full(2, math.nan)
        if m["success"]:
            ended = "inspection complete"
        elif m["failure_reason"] == simulate.TIMEOUT:
            ended = f"time limit (a short run of {self.t_max:g} s)"
        else:
            ended = f"FAILED: {m['failure_reason']}"
        rows = [
            ("scenario", f"{sc.name}, seed {res.seed}"),
            ("ended", ended),
            ("inspected length", f"{m['inspected_length_m']:.2f} m"),
            ("frames captured", f"{m['frames']}"),
            ("  delivered (with a detection)", f"{int(arrived.sum())}"),
            ("  lost", f"{m['frames_lost']}"),
            ("  outliers (false edge)", f"{m['frames_outlier']}"),
            ("  partial views", f"{m['frames_partial']}"),
            ("measured - true chi, RMS", f"theta {rms[0]:.4f} rad, r {rms[1]:.4f}"),
            ("true chi RMSE (flight)", f"theta {m['rmse_theta']:.4f} rad, r {m['rmse_r']:.4f}"),
            ("max |r| (flight)", f"{m['max_abs_r']:.4f}"),
            ("simulated / wall time", f"{m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s"),
        ]
        self.output.outputs = (_png_output(fig, f"simulator run: {ended}"), _html_table(rows))

    # --------------------------------------------------------------- display

def simulator_panel(base=None, t_max: float = 20.0) -> SimulatorPanel:
    """Slider panel: wind, camera rate, noise, dropouts and outliers; runs the ground-truth controller.

    Parameters
    ----------
    base : vs_lib.scenarios.Scenario, optional
        Scenario to modify; default ``scenarios.paper_sim()`` (Table II, S).
    t_max : float
        Simulated time of a run, s (> 0); short runs keep the panel responsive
        (about 0.05 s of wall time per simulated second).

    Returns
    -------
    SimulatorPanel
        Runs once with the initial values; display it (last expression of a
        cell) to show the sliders, the Run button and the results.
    """
    return SimulatorPanel(base=base, t_max=t_max)
