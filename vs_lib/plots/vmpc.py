"""Figures of the VMPC (Eq. 18-24): the predicted horizon, the inputs, the height profile, the solve times.

matplotlib only; nothing in the core imports this module. The functions read
a :class:`vs_lib.sim.log.Log` and, for the horizon, the solution of one
solve of the VMPC's OCP (:func:`vs_lib.controllers.vmpc.build_vmpc_ocp`):

* :func:`plot_horizon`: the predicted ``x_o = [theta; r; v_h; v_z]`` of one
  solve over its ``N tp`` horizon (Eq. 19, 22) against what the vehicle then
  did;
* :func:`plot_inputs`: the body rates and the thrust sent to the plant, with
  the input bounds of the OCP (in :mod:`vs_lib.plots.vmpc_inputs`, re-exported);
* :func:`plot_height_profile`: the height above the pipe axis along the arc
  length, with the apparent widths ``rho``, ``rho_f`` and ``rho_d`` on a twin
  axis (what Eq. 24 regulates);
* :func:`plot_solve_times_over_t`: the wall time of each solve over the
  mission against the tick period (in :mod:`vs_lib.plots.vmpc_inputs`, re-exported).

:class:`HorizonRecorder` wraps a :class:`vs_lib.controllers.vmpc.VMPCController` in a
closed-loop run and keeps a copy of the predicted horizon (:class:`Horizon`)
of the first successful solve at or after each requested time, so that
:func:`plot_horizon` can draw it against the same run's log.

Every plotting function draws into the given Axes or into a new
:class:`matplotlib.figure.Figure` (no pyplot state) and returns the Axes.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vs_lib.model import state as S
from vs_lib.plots import style
from vs_lib.plots.vmpc_inputs import (  # noqa: F401 - re-exported: the inputs and solve-time figures
    INPUT_KEYS,
    InputsPlot,
    SolveTimesPlot,
    axes_sequence,
    has_solve_times,
    plot_inputs,
    plot_solve_times_over_t,
)

#: Palette keys (:mod:`vs_lib.plots.style`) of the optimization output ``x_o = [theta, r, v_h, v_z]``.
OUTPUT_KEYS = ("theta", "r", "v_h", "v_z")


# ---------------------------------------------------------------------------
# The horizon of one solve
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Horizon:
    """The solution of one solve of the VMPC's OCP.

    Attributes
    ----------
    t : float
        Time of the solve, s (the time of ``X[0]``).
    X : ndarray (N+1, 8)
        Predicted states ``[theta, r, vx, vy, vz, phi, beta, alpha]`` at
        ``t + k tp`` (rad, -, m/s, rad).
    U : ndarray (N, 4)
        Planned inputs ``[wx, wy, wz, c]`` (rad/s, N), each held over ``tp``.
    tp : float
        Prediction step, s.
    p : ndarray (9,) or None
        The OCP's parameters ``[d_hat (5); z1; z2; v_hd; v_zd]`` of that solve
        (None if unknown): ``v_hd`` and ``v_zd`` are the references of
        ``v_h`` and ``v_z`` (Eq. 23).
    """

    t: float
    X: np.ndarray
    U: np.ndarray
    tp: float
    p: np.ndarray | None = None

    @property
    def times(self) -> np.ndarray:
        """Times of the predicted states, ``t + k tp`` (N+1,), s."""
        return self.t + self.tp * np.arange(self.X.shape[0])

    @property
    def x_o(self) -> np.ndarray:
        """The optimization output ``[theta, r, v_h, v_z]`` (N+1, 4) of the prediction (Eq. 18-19)."""
        return _x_o(self.X[:, S.THETA], self.X[:, S.R], self.X[:, S.V], self.X[:, S.ALPHA])

    @classmethod
    def of(cls, ocp, t: float = 0.0, p=None) -> "Horizon":
        """The stored solution of a :class:`vs_lib.controllers.ocp.LeastSquaresOcp` after a solve at time ``t`` s."""
        try:
            X, U = ocp.trajectory()
        except (TypeError, RuntimeError):      # no stored solution
            raise ValueError("the OCP holds no solution yet: call ocp.solve(x0, p) first") from None
        return cls(t=float(t), X=np.array(X, float), U=np.array(U, float), tp=float(ocp.options.tp),
                   p=None if p is None else np.array(p, float))


def _x_o(theta, r, v, alpha):
    v = np.asarray(v, float)
    v_h = np.cos(alpha) * v[:, 0] + np.sin(alpha) * v[:, 1]         # Eq. (18)
    return np.column_stack([theta, r, v_h, v[:, 2]])


def log_x_o(log) -> np.ndarray:
    """What the vehicle did, as ``x_o = [theta, r, v_h, v_z]`` (K, 4): true features, true velocity, true yaw."""
    return _x_o(log.chi_true[:, 0], log.chi_true[:, 1], log.v, log.psi[:, 2])


def horizon_error(horizon: Horizon, log) -> dict:
    """Prediction minus what then happened, at the predicted instants inside the log.

    The log is interpolated linearly at ``horizon.times`` (instants past the
    end of the log, or where the true feature is NaN, are left out).

    Returns
    -------
    dict
        ``"t"`` (M,) s after the solve, ``"error"`` (M, 4) of
        ``[theta (rad), r (-), v_h (m/s), v_z (m/s)]`` and ``"rms"`` (4,).
    """
    truth = log_x_o(log)
    tk = horizon.times
    inside = (tk >= log.t[0]) & (tk <= log.t[-1])
    tk = tk[inside]
    pred = horizon.x_o[inside]
    true = np.column_stack([np.interp(tk, log.t, truth[:, j]) for j in range(4)])
    ok = np.isfinite(true).all(axis=1)
    err = pred[ok] - true[ok]
    rms = np.sqrt(np.mean(err**2, axis=0)) if len(err) else np.full(4, math.nan)
    return {"t": tk[ok] - horizon.t, "error": err, "rms": rms}


def plot_horizon(horizon, log=None, t_solve=None, ax=None, lookback=None):
    """The predicted horizon of one solve against what then happened.

    Four panels over time: ``theta - pi/2`` (rad), ``r`` (-), the speed along
    the heading ``v_h`` (m/s, Eq. 18) and the vertical speed ``v_z`` (m/s):
    the optimization output ``x_o`` of Eq. (19). The prediction (black dots,
    one per ``tp``) starts at the solve's initial state, which is the
    estimate (``chi_hat`` of the ESKF), not the truth. With a log, the true
    ``chi`` and velocity (a line in the quantity's colour) are drawn from
    ``lookback`` s before the solve to the end of the horizon, with the
    estimate ``chi_hat`` (sky blue, dotted) where the log has it. The
    references of Eq. (23) are dashed yellow: ``chi_d = (pi/2, 0)``, and ``v_hd``, ``v_zd`` when the
    horizon carries its parameters ``p``.

    Parameters
    ----------
    horizon : Horizon or vs_lib.controllers.ocp.LeastSquaresOcp
        The solve to draw; an OCP is read through its ``trajectory()`` (its
        last solve) and ``options.tp``.
    log : vs_lib.sim.log.Log, optional
        The run the solve belongs to.
    t_solve : float, optional
        Time of the solve in the log's clock, s; default ``horizon.t`` (a
        :class:`Horizon`) or 0 (an OCP).
    ax : sequence of 4 Axes, optional
        Default: a new Figure with four stacked Axes sharing the time axis.
    lookback : float, optional
        Seconds of the log drawn before the solve; default a quarter of the horizon.

    Returns
    -------
    ndarray of 4 Axes
    """
    if not isinstance(horizon, Horizon):
        if not (callable(getattr(horizon, "trajectory", None)) and hasattr(horizon, "options")):
            raise ValueError(f"horizon must be a Horizon or a LeastSquaresOcp, got {type(horizon).__name__}")
        horizon = Horizon.of(horizon, t=0.0 if t_solve is None else t_solve)
    t0 = horizon.t if t_solve is None else float(t_solve)
    if not math.isfinite(t0):
        raise ValueError(f"t_solve must be a finite time in s, got {t_solve}")
    horizon = dataclasses.replace(horizon, t=t0)
    span = horizon.tp * (horizon.X.shape[0] - 1)
    lookback = 0.25 * span if lookback is None else float(lookback)
    if lookback < 0:
        raise ValueError(f"lookback must be >= 0 s, got {lookback}")
    if ax is None:
        ax = style.new_axes((8.0, 7.5), nrows=4, sharex=True)
    axs = axes_sequence(ax, 4, "theta, r, v_h, v_z")
    pred = horizon.x_o
    pred[:, 0] -= math.pi / 2
    tk = horizon.times
    names = (r"$\theta - \pi/2$", r"$r$", r"$v_h$", r"$v_z$")
    units = ("rad", "-", "m/s", "m/s")
    colors = [style.color(k) for k in OUTPUT_KEYS]
    refs = [0.0, 0.0, None, None]
    if horizon.p is not None and len(horizon.p) >= 9:
        refs[2], refs[3] = float(horizon.p[7]), float(horizon.p[8])
    if log is not None:
        sel = (log.t >= t0 - lookback - 1e-9) & (log.t <= t0 + span + 1e-9)
        truth = log_x_o(log)[sel]
        truth[:, 0] -= math.pi / 2
        dg = getattr(log, "diagnostics", None) or {}
        est = [dg.get("chi_hat_theta"), dg.get("chi_hat_r")]
        for j in range(4):
            axs[j].plot(log.t[sel], truth[:, j], color=colors[j], linewidth=1.5, label=f"{names[j]} flown (true)")
        for j in range(2):
            if est[j] is not None and np.isfinite(est[j][sel]).any():
                e = np.asarray(est[j], float)[sel] - (math.pi / 2 if j == 0 else 0.0)
                axs[j].plot(log.t[sel], e, ":", color=style.color("estimate"), linewidth=1.3,
                            label="estimate (ESKF)")
    for j in range(4):
        a = axs[j]
        a.plot(tk, pred[:, j], "o-", color=style.color("prediction"), markersize=2.5, linewidth=0.9,
               label="predicted at the solve")
        if refs[j] is not None:
            a.axhline(refs[j], color=style.color("reference"), linestyle="--", linewidth=0.9, label="reference")
        a.axvline(t0, color=style.color("neutral"), linewidth=0.6)
        a.set_ylabel(f"{names[j]} ({units[j]})")
        a.grid(True, linewidth=0.3)
        a.legend(loc="best", fontsize=7, ncol=2)
    axs[0].set_title(f"horizon of the solve at t = {t0:.2f} s: N = {horizon.X.shape[0] - 1}, "
                     f"tp = {horizon.tp:g} s", fontsize=10)
    axs[-1].set_xlabel("t (s)")
    return np.asarray(axs)


class HorizonRecorder:
    """A VMPC controller that keeps its predicted horizon at given times (for :func:`plot_horizon`).

    It flies exactly as the wrapped controller (every call is passed on) and,
    at the first successful solve at or after each time in ``times``,
    stores a :class:`Horizon` with that solve's parameters ``p``.

    Parameters
    ----------
    controller : vs_lib.controllers.vmpc.VMPCController
        Anything with ``reset``, ``update`` and an ``ocp`` (rebuilt by
        ``reset``) that records its solves (``n_solves``, ``last_solve``, as
        :class:`vs_lib.controllers.LeastSquaresOcp` does), ``trajectory()`` and ``options.tp``.
    times : sequence of float
        Times of the wanted solves, s.

    Attributes
    ----------
    horizons : list of Horizon
        One per time reached (fewer if the run ended earlier), in order.
    name : str
        The wrapped controller's name (the run is labelled with it).
    """

    def __init__(self, controller, times):
        for attr in ("reset", "update"):
            if not callable(getattr(controller, attr, None)):
                raise ValueError(f"controller must have reset() and update(); {type(controller).__name__} "
                                 f"has no {attr}()")
        ts = np.sort(np.asarray(times, dtype=float).ravel())
        if ts.size == 0 or not np.all(np.isfinite(ts)):
            raise ValueError(f"times must be one or more finite times in s, got {times!r}")
        self.controller = controller
        self.times = ts
        self.name = getattr(controller, "name", type(controller).__name__)
        self.horizons: list[Horizon] = []
        self._next = 0

    def reset(self, scenario) -> None:
        self.controller.reset(scenario)
        self.horizons = []
        self._next = 0

    def update(self, t, meas, image):
        ocp = self.controller.ocp
        n_before = ocp.n_solves
        cmd = self.controller.update(t, meas, image)
        solved = ocp.n_solves > n_before          # the OCP records every solve (LeastSquaresOcp.last_solve)
        if solved and self._next < len(self.times) and t >= self.times[self._next] - 1e-9:
            ok = self.controller.diagnostics().get("solve_ok", 1.0) if hasattr(self.controller, "diagnostics") \
                else 1.0
            if ok == 1.0:
                self.horizons.append(Horizon.of(ocp, t=t, p=ocp.last_solve.p))
                while self._next < len(self.times) and self.times[self._next] <= t + 1e-9:
                    self._next += 1
        return cmd

    def diagnostics(self) -> dict:
        return self.controller.diagnostics() if hasattr(self.controller, "diagnostics") else {}

    def events(self) -> dict:
        return self.controller.events() if hasattr(self.controller, "events") else {}

    @property
    def failsafe(self):
        """The wrapped controller's failsafe (its aborts end the run, its transitions are logged), or None."""
        return getattr(self.controller, "failsafe", None)


# ---------------------------------------------------------------------------
# Height over the pipe (Eq. 24)
# ---------------------------------------------------------------------------
def plot_height_profile(log, pipeline, ax=None, rho_d=None, height_d=None, label=None, color=None):
    """Height above the pipe axis over the arc length, with the apparent widths on a twin axis.

    Left axis: ``log.height`` (m), the vertical offset of the body from the
    nearest axis point, against ``log.s``, with ``height_d`` dashed. Right
    (twin) axis: the true widths ``rho`` (centre row) and ``rho_f`` (front
    row, thin), px, with ``rho_d`` dashed. Eq. (24) regulates ``rho`` to
    ``rho_d`` with its first term and feeds ``rho_f - rho`` forward with its
    second. The segment joints are grey lines, labelled with the slope.

    Parameters
    ----------
    log : vs_lib.sim.log.Log
    pipeline : vs_lib.world.pipeline.Pipeline
        The flown pipe (for the joints and slopes).
    ax : Axes or pair of Axes, optional
        One Axes: the widths go on its twin; a pair ``(height, widths)``:
        drawn into both (to overlay several runs). Default: a new Figure.
    rho_d : float, optional
        Desired width, px.
    height_d : float, optional
        Height at which a level pipe looks ``rho_d`` wide, m
        (:func:`vs_lib.sim.scenarios.height_for_width`).
    label : str, optional
        Prefix of the legend entries (a run's name).
    color : str, optional
        Colour of the height line (default brown); the widths keep theirs
        unless ``color`` is given, then they use it too (lighter).

    Returns
    -------
    ndarray of 2 Axes
        ``(height axis, width axis)``.
    """
    s = np.asarray(log.s, float)
    if s.shape != np.shape(log.height) or s.shape != np.shape(log.rho_true):
        raise ValueError("log.s, log.height and log.rho_true must have the same length")
    if ax is None:
        ax = style.new_axes((9.0, 3.6))
    if np.ndim(ax) == 1:
        a_h, a_rho = axes_sequence(ax, 2, "height, widths")
    else:
        a_h = ax
        a_rho = a_h.twinx()
    pre = f"{label}: " if label else ""
    c_h = color or style.color("height")
    a_h.plot(s, log.height, color=c_h, linewidth=1.5, label=f"{pre}height above axis")
    a_rho.plot(s, log.rho_true, color=color or style.color("rho"), linewidth=1.0, alpha=0.8 if color else 1.0,
               linestyle="-." if color else "-", label=rf"{pre}$\rho$ (centre row)")
    a_rho.plot(s, log.rho_f_true, color=color or style.color("rho_f"), linewidth=0.6, alpha=0.6,
               linestyle=":" if color else "-", label=rf"{pre}$\rho_f$ (front row)")
    if height_d is not None:
        a_h.axhline(float(height_d), color=style.color("height"), linestyle="--", linewidth=0.9,
                    label=f"$h_d$ = {float(height_d):.2f} m")
    if rho_d is not None:
        a_rho.axhline(float(rho_d), color=style.color("rho"), linestyle="--", linewidth=0.9,
                      label=rf"$\rho_d$ = {float(rho_d):g} px")
    if not any(ln.get_gid() == "joint" for ln in a_h.get_lines()):   # joints and labels once per Axes
        joints = np.asarray(pipeline.joints, float)
        for sj in joints[1:-1]:
            a_h.axvline(sj, color=style.color("joint"), linewidth=0.8, gid="joint")
        for k, seg in enumerate(pipeline.segments):
            mid = 0.5 * (joints[k] + joints[k + 1])
            text = f"{seg.slope_deg:+g}°" if seg.slope_deg else "level"
            a_h.text(mid, 0.97, text, transform=a_h.get_xaxis_transform(), ha="center", va="top", fontsize=8,
                     color=style.color("muted_text"))
        a_h.set_xlim(0.0, pipeline.length)
        a_h.set_xlabel("arc length s (m)")
        a_h.set_ylabel("height above axis (m)", color=style.color("height"))
        a_rho.set_ylabel("apparent width (px)", color=style.color("rho"))
        a_h.grid(True, linewidth=0.3)
        a_h.set_title(f"{pipeline.name or 'pipeline'}: height over the pipe and apparent width", fontsize=10)
    h1, l1 = a_h.get_legend_handles_labels()
    h2, l2 = a_rho.get_legend_handles_labels()
    a_h.legend(h1 + h2, l1 + l2, loc="lower left", fontsize=7, ncol=3)
    return np.asarray([a_h, a_rho])
