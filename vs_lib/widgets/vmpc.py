"""The VMPC tuning panel for the notebooks (ipywidgets 8; nothing in the core imports this module).

Like the panels of :mod:`vs_lib.widgets.camera` it renders a matplotlib figure to
PNG and puts it into a ``widgets.Output`` by setting its ``outputs``
directly (:mod:`vs_lib.widgets.base`), so it works the same in a Jupyter kernel and headless (tests), and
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
from vs_lib.controllers.ocp import OcpOptions
from vs_lib.controllers.vmpc import VMPCController
from vs_lib.controllers.vmpc_problem import VMPCParams
from vs_lib.model.unified import GRAVITY
from vs_lib.plots.mission import plot_features
from vs_lib.plots.vmpc import plot_inputs, plot_solve_times_over_t
from vs_lib.sim import scenarios
from vs_lib.widgets.base import (
    PanelDisplay,
    float_slider,
    mission_rows,
    png_output,
    show_error,
    table_output,
)
from vs_lib.world.pipeline import Pipeline

#: Sideways start offset of every run, m: a visible initial error in ``r`` to correct.
START_LATERAL = 0.3
#: Length of the straight pipe of the panel, m.
PANEL_PIPE_LENGTH = 15.0


class VmpcPanel(PanelDisplay):
    """Sliders for the VMPC's weights and horizon, a wind and a prediction toggle; each change flies and redraws.

    A run is ``sim.run(scenarios.paper_sim(wind=..., t_max=t_max,
    pipeline=Pipeline.straight(15.0, 1.5), start_lateral=0.3),
    VMPCController(prediction, VMPCParams(phi=(phi_theta, phi_r, 0.01, 1.0),
    psi=psi_scale * (0.05, 0.05, 0.01), ocp=OcpOptions(N=N, tp=tp))), seed=0)``:
    a straight pipe with a 0.3 m sideways start offset, so that ``r`` starts
    away from 0 and the weights show in how it is brought back. The figure
    shows the features, the body-rate and thrust commands with the input
    bounds, and the wall time of every solve; a table gives the metrics.

    Widget keys and what they set (the rest of :class:`vs_lib.controllers.vmpc_problem.VMPCParams`
    keeps its defaults, Table II):

    * ``"phi_theta"``, ``"phi_r"``: the weights of ``theta - pi/2`` and ``r``
      in ``Phi`` (Table III: aggressive 0.2, 1.0; conservative 0.3, 0.3).
    * ``"psi_scale"``: one factor on the three body-rate weights ``Psi``
      (Table II(a): ``diag(0.05, 0.05, 0.01)``).
    * ``"N"``: horizon, steps; ``"tp"``: prediction step, s.
    * ``"wind"``: the paper's wind case (mean 3 m/s along +y_W, variance 0.04 (m/s)^2).
    * ``"prediction"``: on: ESKF-PRE-VMPC (a solve every 10 ms tick); off:
      ESKF-VMPC (a solve only on a fresh reliable frame, 15 Hz).

    Negative weights, ``N = 0`` or ``tp = 0`` are refused by the parameter
    classes; the panel then shows their message.

    Attributes
    ----------
    t_max : float
        Simulated time of a run, s.
    sliders : dict of str -> ipywidgets widget
        The keys above; ``continuous_update=False``, so a drag runs once on release.
    output : ipywidgets.Output
        Holds the figure (PNG) and the metrics table, or the error message.
    message : ipywidgets.HTML
        Status line: the RMSEs and solve times of the last run, or the error.
    params : VMPCParams or None
        The VMPC parameters of the last run (None if they could not be built).
    scenario : Scenario or None
    result : vs_lib.sim.log.Result or None
        The last successful run; None after a failed one.
    error : str or None
        The message of the last failed run; None when it ran.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, t_max: float = 10.0, run: bool = True):
        if not (isinstance(t_max, (int, float)) and math.isfinite(t_max) and t_max > 0):
            raise ValueError(f"t_max must be a simulated time > 0 s, got {t_max!r}")
        self.t_max = float(t_max)
        self.params = None
        self.scenario = None
        self.result = None
        self.error: str | None = None
        d = VMPCParams()
        style = {"description_width": "13em"}
        layout = ipw.Layout(width="31em")

        fslider = functools.partial(float_slider, label_em=13, width_em=31)

        self.sliders = {
            "phi_theta": fslider(d.phi[0], -0.5, 3.0, 0.05, "φ_θ (weight of θ - π/2)"),
            "phi_r": fslider(d.phi[1], -0.5, 3.0, 0.05, "φ_r (weight of r)"),
            "psi_scale": fslider(1.0, -1.0, 10.0, 0.1, "Ψ scale (× 0.05, 0.05, 0.01)"),
            "N": ipw.IntSlider(value=d.ocp.N, min=0, max=40, step=1, description="N (steps)",
                               continuous_update=False, style=style, layout=layout),
            "tp": fslider(d.ocp.tp, 0.0, 0.3, 0.01, "tp (s)"),
            "wind": ipw.ToggleButton(value=False, description="paper's wind (3 m/s, +y_W)", icon="flag",
                                     tooltip="mean 3 m/s along +y_W, variance 0.04 (m/s)^2"),
            "prediction": ipw.ToggleButton(value=True, description="feature prediction (ESKF-PRE)",
                                           icon="forward",
                                           tooltip="on: eskf-pre-vmpc, a solve every tick; "
                                                   "off: eskf-vmpc, a solve on each fresh frame"),
        }
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())), self.message, self.output])
        if run:
            self.update()

    # ---------------------------------------------------------------- inputs
    def build_params(self) -> VMPCParams:
        """The VMPC parameters of the slider values (raises ValueError if invalid)."""
        s = {k: w.value for k, w in self.sliders.items()}
        psi = tuple(float(s["psi_scale"]) * v for v in VMPCParams().psi)
        return VMPCParams(phi=(float(s["phi_theta"]), float(s["phi_r"]), 0.01, 1.0), psi=psi,
                          ocp=OcpOptions(N=int(s["N"]), tp=float(s["tp"])))

    def build_scenario(self):
        """The panel's straight pipe with the wind toggle, ``t_max`` and the 0.3 m start offset."""
        return scenarios.paper_sim(wind=bool(self.sliders["wind"].value), t_max=self.t_max,
                                   pipeline=Pipeline.straight(PANEL_PIPE_LENGTH, 1.5),
                                   start_lateral=START_LATERAL)

    def _on_change(self, _change):
        self.update()

    def _fail(self, message: str) -> None:
        self.result = None
        self.error = message
        show_error(self.message, self.output, "Cannot run", message)

    def update(self):
        """Fly one mission with the widget values and redraw :attr:`output`.

        An invalid setting (``VMPCParams`` or ``OcpOptions`` raises
        ValueError, e.g. a negative weight, ``N = 0`` or ``tp = 0``) shows its
        message in the panel instead of raising.

        Returns
        -------
        vs_lib.sim.log.Result or None
            The new :attr:`result` (None if the setting is invalid).
        """
        try:
            self.params = None
            self.scenario = None
            self.params = self.build_params()
            self.scenario = self.build_scenario()
            ctrl = VMPCController(prediction=bool(self.sliders["prediction"].value), params=self.params)
            res = sim.run(self.scenario, ctrl, seed=0)
        except ValueError as exc:
            self._fail(str(exc))
            return None
        self.result, self.error = res, None
        self._draw(self.scenario, res, ctrl)
        m = res.metrics
        self.message.value = (f"{html.escape(res.controller)}: RMSE theta {m['rmse_theta']:.4f} rad, "
                              f"r {m['rmse_r']:.4f}; solve median {m['mpc_solve_ms_median']:.2f} ms "
                              f"({m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.2f} s)")
        return res

    def _settings(self) -> str:
        pr = self.params
        return (f"φ_θ = {pr.phi[0]:g}, φ_r = {pr.phi[1]:g}, Ψ = {tuple(round(v, 4) for v in pr.psi)}, "
                f"N = {pr.ocp.N}, tp = {pr.ocp.tp:g} s")

    def _draw(self, sc, res, ctrl) -> None:
        log, m = res.log, res.metrics
        fig = Figure(figsize=(13.0, 7.0), layout="constrained")
        gs = fig.add_gridspec(3, 2)
        a_th = fig.add_subplot(gs[0, 0])
        a_r = fig.add_subplot(gs[1, 0], sharex=a_th)
        a_ms = fig.add_subplot(gs[2, 0], sharex=a_th)
        a_w = fig.add_subplot(gs[0:2, 1], sharex=a_th)
        a_c = fig.add_subplot(gs[2, 1], sharex=a_th)
        plot_features(log, ax=[a_th, a_r])
        plot_inputs(log, ax=[a_w, a_c], bounds=ctrl.ocp, hover_thrust=sc.vehicle.mass * GRAVITY)
        plot_solve_times_over_t(log, ax=a_ms, budget_ms=1e3 / sc.state_sensor.rate_hz)
        a_th.set_title(f"{res.controller} on {sc.name}: {self._settings()}", fontsize=9)
        for a in (a_th, a_r, a_w):
            a.set_xlabel("")
        rows = [
            ("controller", f"{res.controller}: {self._settings()}"),
            ("scenario", f"{sc.name}, start {START_LATERAL:g} m left of the pipe, seed {res.seed}"),
            *mission_rows(m, self.t_max),
            ("MPC solve time", f"median {m['mpc_solve_ms_median']:.2f} ms, p95 {m['mpc_solve_ms_p95']:.2f} ms"),
            ("solves, failures, hover fallbacks",
             f"{m.get('ctrl_solves', 0)}, {m.get('ctrl_solver_failures', 0)}, {m.get('ctrl_hover_fallbacks', 0)}"),
            ("simulated / wall time", f"{m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s"),
        ]
        self.output.outputs = (png_output(fig, f"{res.controller}: {rows[2][1]}, RMSE theta {m['rmse_theta']:.4f} rad, "
                                                f"r {m['rmse_r']:.4f}"), table_output(rows, key_width=34))

    # --------------------------------------------------------------- display

def vmpc_panel(t_max: float = 10.0) -> VmpcPanel:
    """Panel for the VMPC: ``Phi`` (``phi_theta``, ``phi_r``), a scale on ``Psi``, ``N``, ``tp``, wind, prediction.

    Parameters
    ----------
    t_max : float
        Simulated time of a run, s (> 0). ESKF-PRE-VMPC runs about 3x faster
        than real time (a solve every tick), ESKF-VMPC about 10x, so the
        default redraws in 1-4 s.

    Returns
    -------
    VmpcPanel
        Runs once with the initial values (aggressive weights, ESKF-PRE-VMPC,
        no wind); display it (last expression of a cell) to show the widgets,
        the figure and the metrics.
    """
    return VmpcPanel(t_max=t_max)
