"""The design studio: the whole loop tuned from sliders, and an A/B comparison (ipywidgets 8).

A :class:`StudioConfig` is one frozen configuration of a mission: the method,
the scenario, the VMPC's and the ESKF's parameters, the seed. Every control of
the panels is bound to one field path of it (:data:`CONTROLS`, e.g.
``"vmpc.phi[1]"`` or ``"scenario.camera_sensor.rate_hz"``) and a change is
applied with :func:`replace_path`, i.e. ``dataclasses.replace`` down the path,
so the parameter classes validate every value where it enters. A setting they
refuse (a camera faster than the state rate, a negative weight, ``N = 0``)
shows its message inside the panel.

* :class:`MissionPanel`: controls, a progress bar while the short closed loop
  runs, and a figure with the 3D path over the pipe, ``chi(t)`` against its
  reference, the camera image at a chosen time (true, detected and estimated
  midlines; moving that slider redraws without flying again), the commands and
  the solve times, plus a table of the metrics.
* :class:`ComparePanel`: two configurations side by side (A and B, each with
  its own controls), their features and paths in one figure and a table of
  RMSEs, success and solve times.

Output goes to ``widgets.Output`` objects by setting their ``outputs``
(:mod:`vs_lib.widgets.base`), so the panels behave the same in JupyterLab and
headless in tests; nothing is printed into the void.
"""

from __future__ import annotations

import dataclasses
import html
import math
import re

import ipywidgets as ipw
import numpy as np
from matplotlib.figure import Figure

from vs_lib import sim
from vs_lib.controllers.registry import VMPC_NAMES, ControllerSpec, make_controller
from vs_lib.controllers.vmpc_problem import VMPCParams, input_bounds
from vs_lib.estimation.eskf import ESKFParams
from vs_lib.model.unified import GRAVITY
from vs_lib.plots.control import plot_path_over_pipe
from vs_lib.plots.prediction import draw_midlines
from vs_lib.plots.vmpc import plot_inputs, plot_solve_times_over_t
from vs_lib.plots.world import plot_track_top
from vs_lib.sensing.sensors import NOISE_PLACEMENTS
from vs_lib.sim import scenarios
from vs_lib.widgets.base import (
    PanelDisplay,
    mission_rows,
    png_output,
    show_error,
    table_output,
)
from vs_lib.world.pipeline import Pipeline
from vs_lib.world.wind import GaussianGust, NoWindParams

#: Methods the studio can fly (names of vs_lib.controllers).
METHODS = ("eskf-pre-vmpc", "eskf-vmpc", "ibvs-mpc", "ibvs")


def default_scenario() -> "scenarios.Scenario":
    """The studio's mission: the paper's simulation set-up on the first two track segments
    (level, then 8 deg uphill), starting 0.3 m beside the pipe, 12 s."""
    return scenarios.paper_sim(pipeline=Pipeline.paper_sim_track(2), start_lateral=0.3, t_max=12.0,
                               name="studio: paper-sim, 2 segments")


@dataclasses.dataclass(frozen=True)
class StudioConfig:
    """One configuration of the whole loop.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    scenario : vs_lib.sim.scenarios.Scenario
    vmpc : VMPCParams
        Used by the two VMPC methods.
    eskf : ESKFParams
        Used by the two VMPC methods' estimator.
    seed : int
        Seed of the run (>= 0).
    """

    method: str = "eskf-pre-vmpc"
    scenario: object = dataclasses.field(default_factory=default_scenario)
    vmpc: VMPCParams = VMPCParams()
    eskf: ESKFParams = ESKFParams()
    seed: int = 0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"StudioConfig.method must be one of {METHODS}, got {self.method!r}")
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise ValueError(f"StudioConfig.seed must be an integer >= 0, got {self.seed!r}")

    def controller_spec(self) -> ControllerSpec:
        """The :class:`~vs_lib.controllers.ControllerSpec` of :attr:`method` with these parameters."""
        if self.method in VMPC_NAMES:
            return ControllerSpec(self.method, vmpc=self.vmpc, eskf=self.eskf)
        return ControllerSpec(self.method)

    def run(self, progress=None):
        """Fly the mission (:func:`vs_lib.sim.runner.run`)."""
        return sim.run(self.scenario, make_controller(self.controller_spec()), seed=int(self.seed), progress=progress)


_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


def get_path(obj, path: str):
    """The value at a field path like ``"vmpc.ocp.N"`` or ``"vmpc.phi[1]"``."""
    for part in path.split("."):
        m = _PART.match(part)
        if m is None:
            raise ValueError(f"bad field path {path!r} at {part!r}")
        obj = getattr(obj, m.group(1))
        if m.group(2) is not None:
            obj = obj[int(m.group(2))]
    return obj


def replace_path(obj, path: str, value):
    """A copy of the frozen dataclass ``obj`` with the field at ``path`` set, via ``dataclasses.replace``.

    Each level is replaced in turn, so every dataclass on the way validates
    again; ``name[i]`` sets one element of a tuple field.

    Examples
    --------
    ``replace_path(cfg, "scenario.camera_sensor.rate_hz", 10.0)``,
    ``replace_path(cfg, "vmpc.phi[1]", 0.3)``.
    """
    head, _, rest = path.partition(".")
    m = _PART.match(head)
    if m is None or not dataclasses.is_dataclass(obj):
        raise ValueError(f"bad field path {path!r}: {head!r} of a {type(obj).__name__}")
    name, index = m.group(1), m.group(2)
    if name not in {f.name for f in dataclasses.fields(obj)}:
        raise ValueError(f"{type(obj).__name__} has no field {name!r} (path {path!r})")
    current = getattr(obj, name)
    if rest:
        if index is not None:
            raise ValueError(f"an element of {name!r} cannot have fields (path {path!r})")
        new = replace_path(current, rest, value)
    elif index is not None:
        items = list(current)
        items[int(index)] = value
        new = tuple(items)
    else:
        new = value
    return dataclasses.replace(obj, **{name: new})


def _wind(on: bool):
    return GaussianGust.paper().params if on else NoWindParams()


#: The controls: key -> (label, kind, options, field path or setter). ``kind`` is "float" (min, max, step),
#: "int" (min, max), "choice" (values) or "toggle". Ranges reach past the valid values on purpose:
#: an invalid one shows the parameter class's message in the panel.
CONTROLS = {
    "method": ("method", "choice", METHODS, "method"),
    "wind": ("paper's wind (3 m/s, +y_W)", "toggle", None,
             lambda cfg, v: replace_path(cfg, "scenario.wind", _wind(bool(v)))),
    "sigma2": ("added noise σ²", "choice", (0.0, 0.001, 0.01), "scenario.added_noise.sigma2"),
    "noise_on": ("noise added to", "choice", NOISE_PLACEMENTS, "scenario.added_noise.placement"),
    "camera_hz": ("camera rate (Hz)", "float", (1.0, 150.0, 1.0), "scenario.camera_sensor.rate_hz"),
    "p_dropout": ("frame dropout", "float", (0.0, 0.9, 0.05), "scenario.camera_sensor.p_dropout"),
    "phi_theta": ("φ_θ (VMPC)", "float", (-0.5, 3.0, 0.05), "vmpc.phi[0]"),
    "phi_r": ("φ_r (VMPC)", "float", (-0.5, 3.0, 0.05), "vmpc.phi[1]"),
    "N": ("N (VMPC steps)", "int", (0, 40), "vmpc.ocp.N"),
    "tp": ("t_p (VMPC, s)", "float", (0.0, 0.3, 0.01), "vmpc.ocp.tp"),
    "R1_chi": ("ESKF R1 on χ", "float", (0.0, 1.0, 0.01),
               lambda cfg, v: replace_path(replace_path(cfg, "eskf.R1[0]", float(v)), "eskf.R1[1]", float(v))),
    "t_max": ("simulated time (s)", "float", (1.0, 60.0, 1.0), "scenario.t_max"),
    "seed": ("seed", "int", (0, 99), "seed"),
}

#: The controls of each side of :class:`ComparePanel` (a compact subset).
COMPARE_KEYS = ("method", "wind", "sigma2", "noise_on", "camera_hz", "phi_r", "R1_chi")


def _initial(cfg: StudioConfig, key: str):
    if key == "wind":
        return type(cfg.scenario.wind).__name__ != "NoWindParams"
    if key == "R1_chi":
        return float(cfg.eskf.R1[0])
    return get_path(cfg, CONTROLS[key][3])


def apply_control(cfg: StudioConfig, key: str, value) -> StudioConfig:
    """``cfg`` with control ``key`` set to ``value`` (raises ValueError with the parameter's message)."""
    if key not in CONTROLS:
        raise ValueError(f"unknown control {key!r}; known: {', '.join(CONTROLS)}")
    target = CONTROLS[key][3]
    if key in ("N", "seed"):
        value = int(value)
    elif CONTROLS[key][1] == "float":
        value = float(value)
    return target(cfg, value) if callable(target) else replace_path(cfg, target, value)


def _make_widget(key: str, value, width: str = "28em"):
    label, kind, opts, _ = CONTROLS[key]
    style = {"description_width": "12em"}
    layout = ipw.Layout(width=width)
    if kind == "float":
        lo, hi, step = opts
        return ipw.FloatSlider(value=value, min=lo, max=hi, step=step, description=label, continuous_update=False,
                               style=style, layout=layout)
    if kind == "int":
        lo, hi = opts
        return ipw.IntSlider(value=value, min=lo, max=hi, description=label, continuous_update=False,
                             style=style, layout=layout)
    if kind == "choice":
        return ipw.Dropdown(options=list(opts), value=value, description=label, style=style, layout=layout)
    return ipw.ToggleButton(value=bool(value), description=label, icon="flag")


class _Side:
    """Controls bound to a StudioConfig, a progress bar, and the last run of that configuration."""

    def __init__(self, config: StudioConfig, keys, on_result, width="28em"):
        self.base = config
        self.keys = tuple(keys)
        self.controls = {k: _make_widget(k, _initial(config, k), width) for k in self.keys}
        self.progress = ipw.FloatProgress(value=0.0, min=0.0, max=1.0, description="idle",
                                          layout=ipw.Layout(width=width))
        self.config: StudioConfig | None = None
        self.result = None
        self.error: str | None = None
        self.n_runs = 0
        self._on_result = on_result
        for w in self.controls.values():
            w.observe(self._changed, names="value")

    def build(self) -> StudioConfig:
        cfg = self.base
        for k in self.keys:
            cfg = apply_control(cfg, k, self.controls[k].value)
        return cfg

    def _tick(self, t, t_max):
        self.progress.value = min(1.0, t / t_max) if t_max > 0 else 1.0

    def fly(self):
        self.progress.description, self.progress.bar_style, self.progress.value = "flying", "info", 0.0
        try:
            self.config = None
            self.config = self.build()
            res = self.config.run(progress=self._tick)
        except ValueError as exc:
            self.result, self.error = None, str(exc)
            self.progress.description, self.progress.bar_style = "invalid", "danger"
            return None
        self.result, self.error = res, None
        self.n_runs += 1
        self.progress.description, self.progress.bar_style, self.progress.value = "done", "success", 1.0
        return res

    def _changed(self, _change):
        self.fly()
        self._on_result(self)


def mission_figure(config: StudioConfig, result, t_view: float | None = None) -> Figure:
    """The studio's figure of one run: 3D path, chi(t) with its reference, the camera at ``t_view``,
    the commands and the solve times.

    Parameters
    ----------
    config : StudioConfig
    result : vs_lib.sim.log.Result
    t_view : float, optional
        Time of the camera picture, s (clipped to the run; default: its end).
    """

    sc, log, m = config.scenario, result.log, result.metrics
    t_view = float(log.t[-1]) if t_view is None else min(max(float(t_view), 0.0), float(log.t[-1]))
    k = int(np.argmin(np.abs(log.t - t_view)))
    fig = Figure(figsize=(14.0, 9.0), layout="constrained")
    gs = fig.add_gridspec(4, 3, width_ratios=(1.25, 1.0, 1.0))
    a3d = fig.add_subplot(gs[0:2, 0], projection="3d")
    a_cam = fig.add_subplot(gs[2:4, 0])
    a_th = fig.add_subplot(gs[0, 1])
    a_r = fig.add_subplot(gs[1, 1], sharex=a_th)
    a_ms = fig.add_subplot(gs[2:4, 1], sharex=a_th)
    a_w = fig.add_subplot(gs[0:2, 2], sharex=a_th)
    a_c = fig.add_subplot(gs[2:4, 2], sharex=a_th)
    plot_path_over_pipe(sc.pipeline, log, ax=a3d)
    a3d.set_title("path over the pipe", fontsize=9)
    for a, j, off, name in ((a_th, 0, math.pi / 2, "θ - π/2 (rad)"), (a_r, 1, 0.0, "r")):
        a.plot(log.t, log.chi_true[:, j] - off, color="#2ca02c", linewidth=1.2, label="true")
        est = log.diagnostics.get("chi_hat_theta" if j == 0 else "chi_hat_r")
        if est is not None:
            a.plot(log.t, est - off, color="#1f4e9c", linewidth=0.8, label="estimate")
        arrived = log.img_arrived & np.isfinite(log.img_chi).all(axis=1)
        a.plot(log.t[arrived], log.img_chi[arrived, j] - off, ".", color="#d62728", markersize=2.5,
               label="detected")
        a.axhline(0.0, color="black", linewidth=0.8, linestyle="--", label="reference")
        a.axvline(log.t[k], color="0.5", linewidth=0.8)
        a.set_ylabel(name)
        a.grid(True, linewidth=0.3)
    a_th.legend(fontsize=7, ncol=4, loc="upper right")
    a_th.set_title("line feature against its reference χ_d = (π/2, 0)", fontsize=9)
    chi_true = log.chi_true[k] if np.isfinite(log.chi_true[k]).all() else None
    draw_midlines(sc.camera, sc.rows, chi_true, chi_detected=log.detected_chi_at(k), chi_predicted=log.estimated_chi_at(k),
                  ax=a_cam, title=f"camera at t = {log.t[k]:.2f} s")
    ctrl_bounds = None
    if config.method in ("eskf-pre-vmpc", "eskf-vmpc"):
        ctrl_bounds = input_bounds(config.vmpc, sc)
    plot_inputs(log, ax=[a_w, a_c], bounds=ctrl_bounds, hover_thrust=sc.vehicle.mass * GRAVITY)
    plot_solve_times_over_t(log, ax=a_ms, budget_ms=1e3 / sc.state_sensor.rate_hz)
    for a in (a_th, a_r, a_w):
        a.set_xlabel("")
    end = mission_rows(m, sc.t_max)[0][1]
    fig.suptitle(f"{result.controller} on {sc.name}, seed {result.seed}: {end}", fontsize=11)
    return fig


def _summary_rows(cfg: StudioConfig, res) -> list[tuple[str, str]]:
    m = res.metrics
    sc = cfg.scenario
    rows = [("method", res.controller),
            ("camera", f"{sc.camera_sensor.rate_hz:g} Hz, dropout {sc.camera_sensor.p_dropout:g}"),
            ("added noise", sc.added_noise.describe()),
            ("wind", type(sc.wind).__name__.replace("Params", ""))]
    if cfg.method in ("eskf-pre-vmpc", "eskf-vmpc"):
        rows.append(("VMPC", f"φ_θ = {cfg.vmpc.phi[0]:g}, φ_r = {cfg.vmpc.phi[1]:g}, N = {cfg.vmpc.ocp.N}, "
                             f"t_p = {cfg.vmpc.ocp.tp:g} s; ESKF R1(χ) = {cfg.eskf.R1[0]:g}"))
    rows += mission_rows(m, sc.t_max)
    rows.append(("MPC solve time", f"median {m['mpc_solve_ms_median']:.2f} ms, p95 {m['mpc_solve_ms_p95']:.2f} ms"))
    rows.append(("simulated / wall time", f"{m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s"))
    return rows


class MissionPanel(PanelDisplay):
    """Every stage of the loop on one panel: each control change flies a short mission and redraws.

    Controls (:data:`CONTROLS`): the method, the wind, the added noise, the
    camera rate and dropout, ``phi_theta``, ``phi_r``, ``N``, ``t_p``, the
    ESKF's ``R1`` on chi, the simulated time and the seed. The ``"t_view"``
    slider only moves the camera picture (no new flight).

    Attributes
    ----------
    controls : dict of str -> widget
    t_view : ipywidgets.FloatSlider
    progress : ipywidgets.FloatProgress
        Moves while a mission flies (about once per simulated second).
    output : ipywidgets.Output
        The figure and the metrics table, or the error message.
    message : ipywidgets.HTML
        One-line status.
    config : StudioConfig or None
        The configuration of the last run (None if the controls were invalid).
    result : vs_lib.sim.log.Result or None
    error : str or None
    n_runs : int
        Missions flown so far.
    widget : ipywidgets.VBox
    """

    def __init__(self, config: StudioConfig | None = None, run: bool = True):
        self._side = _Side(config or StudioConfig(), tuple(CONTROLS), self._redraw)
        self.controls = self._side.controls
        self.progress = self._side.progress
        self.t_view = ipw.FloatSlider(value=0.0, min=0.0, max=1.0, step=0.1, description="camera at t (s)",
                                      continuous_update=False, style={"description_width": "12em"},
                                      layout=ipw.Layout(width="28em"))
        self.t_view.observe(self._view_moved, names="value")
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        boxes = list(self.controls.values())
        half = (len(boxes) + 1) // 2
        self.widget = ipw.VBox([ipw.HBox([ipw.VBox(boxes[:half]), ipw.VBox(boxes[half:] + [self.t_view])]),
                                self.progress, self.message, self.output])
        self.n_draws = 0
        if run:
            self.update()

    # state of the side, exposed
    config = property(lambda self: self._side.config)
    result = property(lambda self: self._side.result)
    error = property(lambda self: self._side.error)
    n_runs = property(lambda self: self._side.n_runs)

    def update(self):
        """Fly with the current control values and redraw; returns the result (None if invalid)."""
        self._side.fly()
        self._redraw(self._side)
        return self.result

    def _view_moved(self, _change):
        if self.result is not None:
            self._draw()

    def _redraw(self, side):
        if side.error is not None:
            show_error(self.message, self.output, "Cannot run", side.error)
            return
        t_end = float(side.result.log.t[-1])
        self.t_view.unobserve(self._view_moved, names="value")
        self.t_view.max = max(t_end, 0.1)
        self.t_view.value = min(max(self.t_view.value, 0.0), t_end) if self.n_draws else t_end
        self.t_view.observe(self._view_moved, names="value")
        self._draw()
        m = side.result.metrics
        ended = mission_rows(m, side.config.scenario.t_max)[0][1]
        self.message.value = (f"{html.escape(side.result.controller)}: RMSE θ {m['rmse_theta']:.4f} rad, "
                              f"r {m['rmse_r']:.4f}; {html.escape(ended)}; "
                              f"{m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.2f} s")

    def _draw(self):
        side = self._side
        fig = mission_figure(side.config, side.result, self.t_view.value)
        self.n_draws += 1
        self.output.outputs = (png_output(fig, f"{side.result.controller}: mission figure"),
                               table_output(_summary_rows(side.config, side.result), key_width=24))


def compare_figure(config_a, result_a, config_b, result_b) -> Figure:
    """A and B in one figure: theta(t) and r(t) overlaid, and both paths seen from above."""

    fig = Figure(figsize=(13.0, 6.0), layout="constrained")
    gs = fig.add_gridspec(2, 2)
    a_th, a_r = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    a_top = fig.add_subplot(gs[:, 1])
    plot_track_top(config_a.scenario.pipeline, ax=a_top)
    for lab, cfg, res, col in (("A", config_a, result_a, "#d62728"), ("B", config_b, result_b, "#1f77b4")):
        log = res.log
        name = f"{lab}: {res.controller}"
        a_th.plot(log.t, log.chi_true[:, 0] - math.pi / 2, color=col, linewidth=1.0, label=name)
        a_r.plot(log.t, log.chi_true[:, 1], color=col, linewidth=1.0, label=name)
        a_top.plot(log.p[:, 0], log.p[:, 1], color=col, linewidth=1.2, label=name)
        if not res.metrics["success"]:
            a_top.plot(log.p[-1, 0], log.p[-1, 1], "X", color=col, markersize=9, markeredgecolor="black")
    for a, name in ((a_th, "θ - π/2 (rad)"), (a_r, "r")):
        a.axhline(0.0, color="black", linewidth=0.6)
        a.set_ylabel(name)
        a.grid(True, linewidth=0.3)
        a.legend(fontsize=8)
    a_r.set_xlabel("t (s)")
    a_top.legend(fontsize=8)
    a_top.set_title("paths from above (X: failure)", fontsize=9)
    a_th.set_title("true line feature of A and B", fontsize=9)
    return fig


class ComparePanel(PanelDisplay):
    """Two configurations side by side: change either and only that one flies again.

    Attributes
    ----------
    a, b : the two sides, each with ``controls`` (keys :data:`COMPARE_KEYS`), ``progress``,
        ``config``, ``result``, ``error`` and ``n_runs``.
    output : ipywidgets.Output
        The comparison figure and table, or the error of the side that cannot run.
    message : ipywidgets.HTML
    widget : ipywidgets.VBox
    """

    def __init__(self, config_a: StudioConfig | None = None, config_b: StudioConfig | None = None,
                 run: bool = True):
        config_a = config_a or StudioConfig()
        config_b = config_b or StudioConfig(method="eskf-vmpc")
        self.a = _Side(config_a, COMPARE_KEYS, self._redraw, width="24em")
        self.b = _Side(config_b, COMPARE_KEYS, self._redraw, width="24em")
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        col = lambda s, t: ipw.VBox([ipw.HTML(f"<b>{t}</b>"), *s.controls.values(), s.progress])  # noqa: E731
        self.widget = ipw.VBox([ipw.HBox([col(self.a, "A"), col(self.b, "B")]), self.message, self.output])
        if run:
            self.update()

    def update(self):
        """Fly both and redraw."""
        self.a.fly()
        self.b.fly()
        self._redraw(None)

    def rows(self) -> list[tuple[str, str]]:
        """The comparison table: one row per metric, ``A | B``."""
        ma, mb = self.a.result.metrics, self.b.result.metrics

        def pair(fmt, key):
            return f"{fmt.format(ma[key])}  |  {fmt.format(mb[key])}"
        ea = mission_rows(ma, self.a.config.scenario.t_max)[0][1]
        eb = mission_rows(mb, self.b.config.scenario.t_max)[0][1]
        return [("", "A  |  B"),
                ("method", f"{self.a.result.controller}  |  {self.b.result.controller}"),
                ("ended", f"{ea}  |  {eb}"),
                ("RMSE θ (rad)", pair("{:.4f}", "rmse_theta")),
                ("RMSE r", pair("{:.4f}", "rmse_r")),
                ("max |r|", pair("{:.4f}", "max_abs_r")),
                ("MPC solve median (ms)", pair("{:.2f}", "mpc_solve_ms_median")),
                ("wall time (s)", pair("{:.2f}", "wall_time_s"))]

    def _redraw(self, _side):
        for lab, s in (("A", self.a), ("B", self.b)):
            if s.error is not None:
                show_error(self.message, self.output, f"Cannot run {lab}", s.error)
                return
            if s.result is None:
                return
        fig = compare_figure(self.a.config, self.a.result, self.b.config, self.b.result)
        self.output.outputs = (png_output(fig, "A/B comparison"), table_output(self.rows(), key_width=24))
        ma, mb = self.a.result.metrics, self.b.result.metrics
        self.message.value = (f"A: RMSE r {ma['rmse_r']:.4f}, {'ok' if ma['success'] else 'failed'} | "
                              f"B: RMSE r {mb['rmse_r']:.4f}, {'ok' if mb['success'] else 'failed'}")


def mission_panel(config: StudioConfig | None = None) -> MissionPanel:
    """The whole-mission panel (runs once on creation); display it as a cell's last expression."""
    return MissionPanel(config)


def compare_panel(config_a: StudioConfig | None = None, config_b: StudioConfig | None = None) -> ComparePanel:
    """The A/B panel (default: ESKF-PRE-VMPC against ESKF-VMPC on the studio mission)."""
    return ComparePanel(config_a, config_b)
