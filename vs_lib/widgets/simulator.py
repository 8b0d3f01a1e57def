"""The simulator panel: fly a short mission with a few sliders."""

from __future__ import annotations

import dataclasses
import math

import ipywidgets as ipw
import numpy as np
from matplotlib.figure import Figure

from vs_lib import sim, world
from vs_lib.plots.mission import plot_features
from vs_lib.plots.world import plot_track_top
from vs_lib.sim import scenarios
from vs_lib.widgets.base import PanelDisplay, float_slider, show_error, table_output
from vs_lib.widgets.base import png_output as _png_output

# ---------------------------------------------------------------------------
# Simulator panel: fly the ground-truth controller under wind and imperfect sensing
# ---------------------------------------------------------------------------
#: Variance of the wind's fluctuation along y_W, (m/s)^2: the paper's wind case (Sec. V-B).
PANEL_WIND_VARIANCE = 0.04


#: Correlation time of the wind's fluctuation, s (as :meth:`vs_lib.world.wind.GaussianGust.paper`).
PANEL_WIND_CORRELATION_S = 2.0


def _html_table(rows) -> dict:
    return table_output(rows, key_width=34)


class SimulatorPanel(PanelDisplay):
    """Sliders for the wind and the camera's imperfections, a Run button, and what the mission did.

    Each run flies the ground-truth controller (``"truth"``, which steers on
    the true position and never looks at the camera) for ``t_max`` s of a copy
    of the base scenario with the slider values, then draws the true and the
    delivered features (:func:`vs_lib.plots.mission.plot_features`), the top view
    with the flown path (:func:`vs_lib.plots.world.plot_track_top`) and the
    metrics. Because this controller ignores the camera, the sliders of the
    camera change only what is *measured*, not the flight: it shows what a
    vision-based controller would have to work with.

    Slider keys and what they set:

    * ``"wind"``: mean wind speed along +y_W, m/s; a
      :class:`vs_lib.world.wind.GaussianGustParams` with the paper's fluctuation
      (variance 0.04 (m/s)^2 along y_W, correlation time 2 s); 0 = still air
      (:class:`vs_lib.world.wind.NoWindParams`). Replaces the base scenario's wind.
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
    base : vs_lib.sim.scenarios.Scenario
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
    result : vs_lib.sim.log.Result or None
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
            raise ValueError(f"base must be a vs_lib.sim.scenarios.Scenario or None, got {type(base).__name__}")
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
            wind = world.GaussianGustParams(mean=(0.0, float(s["wind"]), 0.0),
                                                  variance=(0.0, PANEL_WIND_VARIANCE, 0.0),
                                                  correlation_time=PANEL_WIND_CORRELATION_S)
        else:
            wind = world.NoWindParams()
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
        vs_lib.sim.log.Result or None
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
                res = sim.run(sc, "truth", seed=int(self.sliders["seed"].value))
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
        elif m["failure_reason"] == sim.TIMEOUT:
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


def simulator_panel(base=None, t_max: float = 20.0) -> SimulatorPanel:
    """Slider panel: wind, camera rate, noise, dropouts and outliers; runs the ground-truth controller.

    Parameters
    ----------
    base : vs_lib.sim.scenarios.Scenario, optional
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
