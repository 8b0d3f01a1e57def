"""The ESKF tuning panel for the notebooks (ipywidgets 8; nothing in the core imports this module).

Like the panels of :mod:`vs_lib.widgets.camera` it renders a matplotlib figure to
PNG and puts it into a ``widgets.Output`` by setting its ``outputs``
directly, so it works the same in a Jupyter kernel and headless (tests), and
leaves no pyplot figures open; a setting that cannot run shows its message in
the panel instead of raising.
"""

from __future__ import annotations

import functools
import html
import math

import ipywidgets as ipw
from matplotlib.figure import Figure

from vs_lib import sim
from vs_lib.analysis.errors import estimate_rmse
from vs_lib.controllers.ground_truth import EstimatingTruthController
from vs_lib.estimation.eskf import ESKFParams
from vs_lib.estimation.feature_estimator import MODES
from vs_lib.plots.estimation import plot_disturbance, plot_estimate
from vs_lib.sensing.sensors import NOISE_ON_STATE, NOISE_PLACEMENTS
from vs_lib.sim import scenarios
from vs_lib.widgets.base import PanelDisplay, float_slider, show_error
from vs_lib.widgets.base import png_output as _png_output


class EskfPanel(PanelDisplay):
    """Sliders for the ESKF's tuning and the sensing; each change flies a mission and redraws the estimate.

    A run is ``sim.run(scenarios.paper_sim(sigma2=..., camera_rate_hz=...,
    t_max=t_max), EstimatingTruthController(mode, ESKFParams(...)), seed=0)``:
    the ground-truth controller flies (it steers on the true position, so
    every setting flies the same path for a given noise) while the estimator
    rides along. The figure shows ``theta`` and ``r`` (truth, frames, the
    estimate with its ``±2σ`` band from the filter's ``P``) and ``d_hat``;
    the status line gives the RMSE of ``chi_hat`` against the true ``chi``.

    Slider keys and what they set (scales multiply the defaults of
    :class:`vs_lib.estimation.eskf.ESKFParams`, Table II (a)):

    * ``"log10_q"``: ``log10`` of the factor on all five ``q_i``, the bounds
      on the squared change of the disturbance per step (0: the defaults).
    * ``"R0_scale"``: factor on ``R0``, the noise of a fresh frame (Eq. 17).
    * ``"R1_scale"``: factor on ``R1``, the noise of a predicted feature
      (Eq. 17). ``R1 >= R0`` is required entry by entry: a setting that
      breaks it shows the error.
    * ``"S_k_scale"``: factor on ``S_k``, the process-noise bound per step.
    * ``"camera_rate"``: frame rate, Hz (the state and filter rate is 100 Hz).
    * ``"sigma2"``: the paper's added measurement noise ``sigma^2``, placed
      as ``"noise_on"`` says (0: exact measurements).
    * ``"noise_on"``: a dropdown, ``"state"`` (the paper's placement: the
      measured velocity and Euler angles, nothing added on ``chi``) or
      ``"state+chi"`` (on every frame's ``chi`` too).
    * ``"mode"``: a dropdown, ``"eskf-pre"`` (the paper's ESKF-PRE),
      ``"eskf"`` (filter on frames only) or ``"hold"`` (no filter).

    Attributes
    ----------
    t_max : float
        Simulated time of a run, s.
    sliders : dict of str -> ipywidgets widget
        The keys above; ``continuous_update=False``, so a drag runs once on release.
    output : ipywidgets.Output
        Holds the figure (PNG) or the error message.
    message : ipywidgets.HTML
        Status line: the RMSEs of the last run, or the error.
    params : ESKFParams or None
        The tuning of the last run (None if it could not be built).
    result : vs_lib.sim.log.Result or None
        The last successful run; None after a failed one.
    rmse : vs_lib.analysis.EstimateRMSE or None
        :func:`vs_lib.analysis.estimate_rmse` of the last run.
    error : str or None
        The message of the last failed run; None when it ran.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, t_max: float = 15.0, run: bool = True):
        if not (isinstance(t_max, (int, float)) and math.isfinite(t_max) and t_max > 0):
            raise ValueError(f"t_max must be a simulated time > 0 s, got {t_max!r}")
        self.t_max = float(t_max)
        self.params = None
        self.result = None
        self.rmse = None
        self.error: str | None = None
        style = {"description_width": "12em"}
        layout = ipw.Layout(width="30em")

        fslider = functools.partial(float_slider, label_em=12, width_em=30)

        def logslider(description):
            return ipw.FloatLogSlider(value=1.0, base=10, min=-2, max=2, step=0.125, description=description,
                                      continuous_update=False, readout_format=".3g", style=style, layout=layout)

        self.sliders = {
            "log10_q": fslider(0.0, -3.0, 3.0, 0.25, "log10 q scale"),
            "R0_scale": logslider("R0 scale"),
            "R1_scale": logslider("R1 scale"),
            "S_k_scale": logslider("S_k scale"),
            "camera_rate": fslider(15.0, 1.0, 100.0, 1.0, "camera rate (Hz)", ".0f"),
            "sigma2": fslider(0.01, 0.0, 0.02, 0.0005, "noise variance σ²", ".4f"),
            "noise_on": ipw.Dropdown(options=list(NOISE_PLACEMENTS), value=NOISE_ON_STATE, description="noise on",
                                     style=style, layout=layout),
            "mode": ipw.Dropdown(options=list(MODES), value="eskf-pre", description="estimator",
                                 style=style, layout=layout),
        }
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())), self.message, self.output])
        if run:
            self.update()

    # ---------------------------------------------------------------- inputs
    def build_params(self) -> ESKFParams:
        """The ESKF tuning of the slider values (raises ValueError if invalid, e.g. ``R1 < R0``)."""
        s = {k: w.value for k, w in self.sliders.items()}
        d = ESKFParams()
        scale = lambda v, f: tuple(float(f) * float(x) for x in v)  # noqa: E731
        return ESKFParams(R0=scale(d.R0, s["R0_scale"]), R1=scale(d.R1, s["R1_scale"]),
                          S_k=scale(d.S_k, s["S_k_scale"]), q=scale(d.q, 10.0 ** s["log10_q"]),
                          P0=d.P0, variant=d.variant)

    def build_scenario(self):
        """``scenarios.paper_sim`` with the slider's noise and frame rate and ``t_max`` (raises ValueError)."""
        s2 = float(self.sliders["sigma2"].value)
        return scenarios.paper_sim(sigma2=s2 if s2 > 0 else None, noise_placement=self.sliders["noise_on"].value,
                                   camera_rate_hz=float(self.sliders["camera_rate"].value), t_max=self.t_max)

    def _on_change(self, _change):
        self.update()

    def _fail(self, message: str) -> None:
        self.result = None
        self.rmse = None
        self.error = message
        show_error(self.message, self.output, "Cannot run", message)

    def update(self):
        """Fly one mission with the slider values and redraw :attr:`output`.

        An invalid setting (``ESKFParams`` or the scenario raises ValueError)
        shows its message in the panel instead of raising.

        Returns
        -------
        vs_lib.sim.log.Result or None
            The new :attr:`result` (None if the setting is invalid).
        """
        mode = self.sliders["mode"].value
        try:
            self.params = None
            self.params = self.build_params()
            sc = self.build_scenario()
            res = sim.run(sc, EstimatingTruthController(mode, self.params), seed=0)
            rmse = estimate_rmse(res.log)
        except ValueError as exc:
            self._fail(str(exc))
            return None
        self.result, self.rmse, self.error = res, rmse, None
        self._draw(sc, res, mode)
        m = res.metrics
        self.message.value = (f"{html.escape(mode)}: RMSE of chi_hat against the true chi: "
                              f"theta {rmse.theta:.4f} rad, r {rmse.r:.4f} over {rmse.n} ticks "
                              f"({m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.2f} s)")
        return res

    def _draw(self, sc, res, mode) -> None:
        log = res.log
        fig = Figure(figsize=(10.0, 7.0), layout="constrained")
        a_th, a_r, a_d = fig.subplots(3, 1, sharex=True)
        plot_estimate(log, ax=a_th, channel="theta")
        plot_estimate(log, ax=a_r, channel="r")
        plot_disturbance(log, ax=a_d)
        a_th.set_xlabel("")
        a_r.set_xlabel("")
        band = "no filter, no band" if mode == "hold" else "estimate ±2σ from P"
        a_th.set_title(f"{mode} on {sc.name}, camera {sc.camera_sensor.rate_hz:g} Hz: {band}", fontsize=10)
        self.output.outputs = (_png_output(fig, f"{mode}: RMSE theta {self.rmse.theta:.4f} rad, "
                                                f"r {self.rmse.r:.4f}"),)

    # --------------------------------------------------------------- display

def eskf_panel(t_max: float = 15.0) -> EskfPanel:
    """Slider panel for the ESKF's tuning (q, R0, R1, S_k), the frame rate, the noise and the estimator.

    Parameters
    ----------
    t_max : float
        Simulated time of a run, s (> 0); about 0.07 s of wall time per
        simulated second, so the default redraws in about a second.

    Returns
    -------
    EskfPanel
        Runs once with the initial values; display it (last expression of a
        cell) to show the sliders and the estimate.
    """
    return EskfPanel(t_max=t_max)
