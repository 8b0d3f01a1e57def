"""The baseline-controller panel for the notebooks (ipywidgets 8; nothing in the core imports this module).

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
from vs_lib.controllers.ibvs import IBVSController, IBVSParams
from vs_lib.controllers.ibvs_mpc import IBVSMPCController, IBVSMPCParams
from vs_lib.plots.control import plot_commands
from vs_lib.plots.mission import plot_features
from vs_lib.sim import scenarios
from vs_lib.widgets.base import (
    PanelDisplay,
    float_slider,
    mission_rows,
    show_error,
    table_output,
)
from vs_lib.widgets.base import png_output as _png_output

#: Controllers of the dropdown.
CONTROLLERS = ("ibvs", "ibvs-mpc")
#: Sideways start offset of every run, m: a visible initial error to correct.
START_LATERAL = 0.3
#: Which sliders each controller uses (the others are disabled).
_USES = {"ibvs": ("lambda_theta", "lambda_r"), "ibvs-mpc": ("phi_theta", "phi_r", "psi_omega_xy")}


def _html_table(rows) -> dict:
    return table_output(rows, key_width=28)


class BaselinePanel(PanelDisplay):
    """A controller dropdown, its gains or weights, a wind toggle; each change flies a mission and redraws.

    A run is ``sim.run(scenarios.paper_sim(wind=..., t_max=t_max,
    start_lateral=0.3), controller, seed=0)`` with ``controller`` either
    ``IBVSController(IBVSParams(gain=(lambda_theta, lambda_r)))`` or
    ``IBVSMPCController(IBVSMPCParams(phi=(phi_theta, phi_r), psi_nu=...))``,
    where ``psi_nu`` is the default with its roll- and pitch-rate entries
    replaced by the slider value. The vehicle starts 0.3 m to the left of the
    pipe, so every run begins by correcting an error. The figure shows the
    true and delivered features (:func:`vs_lib.plots.mission.plot_features`) and the
    commands (:func:`vs_lib.plots.control.plot_commands`); a table gives the
    metrics.

    Widget keys and what they set:

    * ``"controller"``: dropdown, ``"ibvs"`` or ``"ibvs-mpc"``; the sliders of
      the other controller are disabled.
    * ``"lambda_theta"``, ``"lambda_r"``: the IBVS decay rates, 1/s (must be
      > 0: a value <= 0 shows the error).
    * ``"phi_theta"``, ``"phi_r"``: the MPC's feature weights (Table III;
      >= 0). Conservative ``(0.3, 0.3)`` at start; aggressive is ``(0.2, 1.0)``.
    * ``"psi_omega_xy"``: the MPC's weight on the roll and pitch rates in
      ``psi_nu``, (rad/s)^-2 (> 0; default 2.5, 25 times the velocity weights).
    * ``"wind"``: toggle, the paper's wind (3 m/s along +y_W, variance 0.04 (m/s)^2).

    Attributes
    ----------
    t_max : float
        Simulated time of a run, s.
    pipeline : vs_lib.world.pipeline.Pipeline or None
        The track (None: the default eight-segment track).
    sliders : dict of str -> ipywidgets widget
        The keys above; ``continuous_update=False``, so a drag runs once on release.
    output : ipywidgets.Output
        Holds the figure (PNG) and the metrics table, or the error message.
    message : ipywidgets.HTML
        Status line: the RMSEs of the last run, or the error.
    scenario : Scenario or None
        The scenario of the last run (None if it could not be built).
    controller : IBVSController or IBVSMPCController or None
        The controller of the last run (None if its parameters were invalid).
    result : vs_lib.sim.log.Result or None
        The last successful run; None after a failed one.
    error : str or None
        The message of the last failed run; None when it ran.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, t_max: float = 20.0, pipeline=None, run: bool = True):
        if not (isinstance(t_max, (int, float)) and math.isfinite(t_max) and t_max > 0):
            raise ValueError(f"t_max must be a simulated time > 0 s, got {t_max!r}")
        self.t_max = float(t_max)
        self.pipeline = pipeline
        self.scenario = None
        self.controller = None
        self.result = None
        self.error: str | None = None
        d_ibvs, d_mpc = IBVSParams(), IBVSMPCParams()
        style = {"description_width": "14em"}
        layout = ipw.Layout(width="32em")

        fslider = functools.partial(float_slider, label_em=14, width_em=32)

        self.sliders = {
            "controller": ipw.Dropdown(options=list(CONTROLLERS), value="ibvs", description="controller",
                                       style=style, layout=layout),
            "lambda_theta": fslider(d_ibvs.gain[0], -1.0, 3.0, 0.05, "IBVS λ_θ (1/s)"),
            "lambda_r": fslider(d_ibvs.gain[1], -1.0, 3.0, 0.05, "IBVS λ_r (1/s)"),
            "phi_theta": fslider(d_mpc.phi[0], -0.5, 3.0, 0.05, "MPC φ_θ"),
            "phi_r": fslider(d_mpc.phi[1], -0.5, 3.0, 0.05, "MPC φ_r"),
            "psi_omega_xy": fslider(d_mpc.psi_nu[3], 0.0, 10.0, 0.05, "MPC ψ on ω_x, ω_y"),
            "wind": ipw.ToggleButton(value=False, description="paper's wind (3 m/s, +y_W)", icon="flag",
                                     tooltip="mean 3 m/s along +y_W, variance 0.04 (m/s)^2"),
        }
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())), self.message, self.output])
        self._enable()
        if run:
            self.update()

    # ---------------------------------------------------------------- inputs
    def _enable(self) -> None:
        used = _USES[self.sliders["controller"].value]
        for key in ("lambda_theta", "lambda_r", "phi_theta", "phi_r", "psi_omega_xy"):
            self.sliders[key].disabled = key not in used

    def build_controller(self):
        """The selected controller with the slider values (raises ValueError if a value is invalid)."""
        s = {k: w.value for k, w in self.sliders.items()}
        if s["controller"] == "ibvs":
            return IBVSController(IBVSParams(gain=(float(s["lambda_theta"]), float(s["lambda_r"]))))
        psi = list(IBVSMPCParams().psi_nu)
        psi[3] = psi[4] = float(s["psi_omega_xy"])
        return IBVSMPCController(IBVSMPCParams(phi=(float(s["phi_theta"]), float(s["phi_r"])), psi_nu=tuple(psi)))

    def build_scenario(self):
        """``scenarios.paper_sim`` with the wind toggle, ``t_max`` and the 0.3 m start offset."""
        return scenarios.paper_sim(wind=bool(self.sliders["wind"].value), t_max=self.t_max,
                                   start_lateral=START_LATERAL, pipeline=self.pipeline)

    def _on_change(self, _change):
        self._enable()
        self.update()

    def _fail(self, message: str) -> None:
        self.result = None
        self.error = message
        show_error(self.message, self.output, "Cannot run", message)

    def update(self):
        """Fly one mission with the widget values and redraw :attr:`output`.

        An invalid setting (``IBVSParams`` or ``IBVSMPCParams`` raises
        ValueError, e.g. a gain <= 0) shows its message in the panel instead
        of raising.

        Returns
        -------
        vs_lib.sim.log.Result or None
            The new :attr:`result` (None if the setting is invalid).
        """
        try:
            self.controller = None
            self.scenario = None
            self.controller = self.build_controller()
            self.scenario = self.build_scenario()
            res = sim.run(self.scenario, self.controller, seed=0)
        except ValueError as exc:
            self._fail(str(exc))
            return None
        self.result, self.error = res, None
        self._draw(self.scenario, res)
        m = res.metrics
        self.message.value = (f"{html.escape(res.controller)}: RMSE theta {m['rmse_theta']:.4f} rad, "
                              f"r {m['rmse_r']:.4f} ({m['sim_time_s']:.1f} s simulated in "
                              f"{m['wall_time_s']:.2f} s)")
        return res

    def _settings(self) -> str:
        s = {k: w.value for k, w in self.sliders.items()}
        if s["controller"] == "ibvs":
            return f"λ = ({s['lambda_theta']:.2f}, {s['lambda_r']:.2f}) 1/s"
        return f"φ = ({s['phi_theta']:.2f}, {s['phi_r']:.2f}), ψ(ω_x, ω_y) = {s['psi_omega_xy']:.2f}"

    def _draw(self, sc, res) -> None:
        log, m = res.log, res.metrics
        fig = Figure(figsize=(13.0, 6.5), layout="constrained")
        gs = fig.add_gridspec(6, 2)     # features left (2 x 3 rows), commands right (3 x 2 rows)
        a_th = fig.add_subplot(gs[0:3, 0])
        a_r = fig.add_subplot(gs[3:6, 0], sharex=a_th)
        a_v = fig.add_subplot(gs[0:2, 1], sharex=a_th)
        a_w = fig.add_subplot(gs[2:4, 1], sharex=a_th)
        a_c = fig.add_subplot(gs[4:6, 1], sharex=a_th)
        plot_features(log, ax=[a_th, a_r])
        plot_commands(log, ax=[a_v, a_w, a_c])
        a_th.set_title(f"{res.controller} on {sc.name}, {self._settings()}", fontsize=10)
        for a in (a_v, a_w):
            a.set_xlabel("")
        a_th.set_xlabel("")
        rows = [
            ("controller", f"{res.controller}: {self._settings()}"),
            ("scenario", f"{sc.name}, start {START_LATERAL:g} m left of the pipe, seed {res.seed}"),
            *mission_rows(m, self.t_max),
        ]
        if math.isfinite(m["mpc_solve_ms_median"]):
            rows.append(("MPC solve time", f"median {m['mpc_solve_ms_median']:.2f} ms, "
                                           f"p95 {m['mpc_solve_ms_p95']:.2f} ms"))
            rows.append(("solver failures", f"{m.get('ctrl_solver_failures', 0)} of {m.get('ctrl_solves', 0)}"))
        rows.append(("simulated / wall time", f"{m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s"))
        self.output.outputs = (_png_output(fig, f"{res.controller}: {rows[2][1]}, RMSE theta {m['rmse_theta']:.4f} rad, "
                                                f"r {m['rmse_r']:.4f}"), _html_table(rows))

    # --------------------------------------------------------------- display

def baseline_panel(t_max: float = 20.0, pipeline=None) -> BaselinePanel:
    """Panel for the two baselines: IBVS gains or IBVS-MPC weights, and the wind.

    Parameters
    ----------
    t_max : float
        Simulated time of a run, s (> 0); about 0.06 s (IBVS) to 0.08 s
        (IBVS-MPC) of wall time per simulated second, so the default
        redraws in one to two seconds.
    pipeline : vs_lib.world.pipeline.Pipeline, optional
        The track; default the paper's eight-segment track.

    Returns
    -------
    BaselinePanel
        Runs once with the initial values (IBVS, no wind); display it (last
        expression of a cell) to show the widgets, the figure and the metrics.
    """
    return BaselinePanel(t_max=t_max, pipeline=pipeline)
