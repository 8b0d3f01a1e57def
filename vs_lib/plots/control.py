"""Figures of the controllers: commands, MPC solve times and the flown path (matplotlib only).

Nothing in the core imports this module. The functions read a
:class:`vs_lib.sim.log.Log`:

* :func:`plot_commands`: what the controller asked for (a world velocity
  ``cmd_v`` and a yaw rate ``cmd_yaw_rate`` on the velocity interface) and what
  the plant's rate loop got from the autopilot (the collective thrust
  ``cmd_c`` and the body rates ``cmd_omega``);
* :func:`plot_solve_times`: the histogram of the MPC's wall time per solve
  (``diagnostics["solve_ms"]``, NaN on ticks without a solve);
* :func:`plot_path_over_pipe`: the flown path over the pipe in 3D
  (:func:`vs_lib.plots.world.plot_track_3d`).

Every function draws into the given Axes or into a new
:class:`matplotlib.figure.Figure` (no pyplot state) and returns the Axes.
"""

from __future__ import annotations

import numpy as np

from vs_lib.plots import style
from vs_lib.plots.world import plot_track_3d

#: Palette keys (:mod:`vs_lib.plots.style`) of the three world / body axes.
AXIS_KEYS = ("x", "y", "z")

#: Spacing of the drop lines of :func:`plot_path_over_pipe`, m of flown distance.
DROP_STEP = 2.0


def plot_commands(log, ax=None):
    """The commands of a mission: the velocity interface and what the plant got.

    Three panels over time:

    1. the commanded world velocity ``cmd_v`` (``x_W``, ``y_W``, ``z_W``, m/s,
       solid) with the flown velocity ``v`` (thin, same colours);
    2. the commanded yaw rate ``cmd_yaw_rate`` (rad/s, black) and the body
       rates ``cmd_omega`` (rad/s) that the autopilot sent to the plant's rate
       loop;
    3. the collective thrust ``cmd_c`` (N) sent to the plant (before the
       plant's unknown thrust map).

    A controller on the thrust-and-rates interface (CTBR) has no velocity
    command (``cmd_v`` is NaN): the first panel says so, the others still show
    what the plant got.

    Parameters
    ----------
    log : vs_lib.sim.log.Log
    ax : sequence of 3 Axes, optional
        The three panels, in the order above. By default a new Figure with
        three stacked Axes sharing the time axis.

    Returns
    -------
    ndarray of 3 Axes
    """
    if ax is None:
        ax = style.new_axes((8.0, 6.5), nrows=3, sharex=True)
    if np.ndim(ax) != 1 or len(ax) != 3:
        raise ValueError("ax must be a sequence of 3 Axes (velocity, rates, thrust)")
    a_v, a_w, a_c = ax
    t = log.t
    names = ("x_W", "y_W", "z_W")
    has_v = bool(np.isfinite(log.cmd_v).any())
    for i, (name, color) in enumerate(zip(names, map(style.color, AXIS_KEYS))):
        if has_v:
            a_v.plot(t, log.cmd_v[:, i], color=color, linewidth=1.3, label=f"{name} command")
        a_v.plot(t, log.v[:, i], color=color, linewidth=0.7, alpha=0.7, linestyle="--")
    a_v.plot([], [], color=style.color("neutral"), linewidth=0.7, linestyle="--", label="flown")
    if not has_v:
        a_v.text(0.5, 0.5, "no velocity command (thrust-and-rates controller)", transform=a_v.transAxes,
                 ha="center", va="center", fontsize=9, color=style.color("muted_text"))
    a_v.set_ylabel("velocity (m/s)")
    a_v.set_title("world velocity: command (solid) and flown (dashed)", fontsize=10)
    if np.isfinite(log.cmd_yaw_rate).any():
        a_w.plot(t, log.cmd_yaw_rate, color=style.color("yaw_rate"), linewidth=1.4,
                 label="yaw-rate command")
    for i, (name, color) in enumerate(zip(("x", "y", "z"), map(style.color, AXIS_KEYS))):
        a_w.plot(t, log.cmd_omega[:, i], color=color, linewidth=0.9, alpha=0.8,
                 label=rf"$\omega_{name}$ to plant")
    a_w.set_ylabel("rate (rad/s)")
    a_w.set_title("yaw-rate command and the body rates sent to the plant", fontsize=10)
    a_c.plot(t, log.cmd_c, color=style.color("thrust"), linewidth=1.0, label="collective thrust $c$ to plant")
    a_c.set_ylabel("thrust (N)")
    a_c.set_title("collective thrust sent to the plant (before its thrust map)", fontsize=10)
    a_c.set_xlabel("t (s)")
    for a in (a_v, a_w):
        a.axhline(0.0, color=style.color("zero_line"), linewidth=0.6)
    for a in ax:
        a.grid(True, linewidth=0.3)
        a.legend(loc="best", fontsize=7, ncol=4)
    return np.asarray(ax)


def plot_solve_times(log, ax=None, bins=40):
    """Histogram of the MPC's wall time per solve, with the median and the 95th percentile marked.

    Reads ``log.diagnostics["solve_ms"]`` (ms; NaN on ticks without a solve).
    With no finite entry (a controller without an optimizer, or no reliable
    frame) the Axes carry a message instead of a histogram.

    Parameters
    ----------
    log : vs_lib.sim.log.Log
    ax : matplotlib.axes.Axes, optional
        Default: a new Figure.
    bins : int
        Number of histogram bins (>= 1).

    Returns
    -------
    matplotlib.axes.Axes
    """
    bins = int(bins)
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    if ax is None:
        ax = style.new_axes((6.0, 3.2))
    dg = getattr(log, "diagnostics", None) or {}
    ms = np.asarray(dg.get("solve_ms", np.zeros(0)), dtype=float)
    ms = ms[np.isfinite(ms)]
    ax.set_xlabel("wall time per solve (ms)")
    ax.set_ylabel("solves")
    if ms.size == 0:
        why = ("no solve_ms in the diagnostics (a controller without an optimizer)" if "solve_ms" not in dg
               else "no solves logged (solve_ms is NaN on every tick)")
        ax.text(0.5, 0.5, f"No MPC solve times:\n{why}", transform=ax.transAxes, ha="center", va="center",
                fontsize=9, color=style.color("warning_text"))
        ax.set_title("MPC solve times")
        return ax
    med, p95 = float(np.median(ms)), float(np.percentile(ms, 95))
    ax.hist(ms, bins=bins, color=style.color("solve_hist"), edgecolor="white", linewidth=0.5,
            label=f"{ms.size} solves")
    ax.axvline(med, color=style.color("solve"), linewidth=1.5, label=f"median {med:.2f} ms")
    ax.axvline(p95, color=style.color("p95"), linewidth=1.5, linestyle="--", label=f"95th percentile {p95:.2f} ms")
    ax.set_title(f"MPC solve times: median {med:.2f} ms, p95 {p95:.2f} ms, max {ms.max():.2f} ms")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return ax


def plot_path_over_pipe(pipeline, log, ax=None):
    """The flown path over the pipe in 3D, with its start and end marked.

    :func:`vs_lib.plots.world.plot_track_3d` draws the tube on its terrain
    strip and the path ``log.p``; thin grey drop lines every
    :data:`DROP_STEP` m of flown distance join the path to the top of the
    pipe under it (horizontally nearest axis point), so the projection shows
    where over the pipe the vehicle flew; a green dot marks the start, a
    black cross the end (where the mission stopped: done, failed or out of
    time).

    Parameters
    ----------
    pipeline : vs_lib.world.pipeline.Pipeline
    log : vs_lib.sim.log.Log
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D, optional
        A 3D Axes; by default a new Figure (no pyplot state) with one.

    Returns
    -------
    mpl_toolkits.mplot3d.axes3d.Axes3D
    """

    path = np.asarray(log.p, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
        raise ValueError(f"log.p must hold positions of shape (K >= 1, 3), got {path.shape}")
    if ax is None:
        ax = style.new_axes((7.5, 5.5), projection="3d")
    elif getattr(ax, "name", "") != "3d":
        raise ValueError("ax must be a 3D Axes (projection='3d')")
    plot_track_3d(pipeline, ax=ax, path=path)
    # Drop lines from the path to the top of the pipe under it, every DROP_STEP m of flown
    # distance: in a 3D projection they show where over the pipe the vehicle is.
    along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    picks = np.searchsorted(along, np.arange(0.0, along[-1] + 1e-9, DROP_STEP))
    for k in np.unique(np.minimum(picks, len(path) - 1)):
        top = pipeline.nearest_xy(path[k])[1][2] + 0.5 * pipeline.D
        ax.plot([path[k, 0]] * 2, [path[k, 1]] * 2, [path[k, 2], top], color=style.color("drop_line"),
                linewidth=0.6)
    ax.plot([], [], color=style.color("drop_line"), linewidth=0.6,
            label=f"drop to the pipe top (every {DROP_STEP:g} m)")
    ax.plot(path[:1, 0], path[:1, 1], path[:1, 2], "o", color=style.color("start"), markersize=5, label="start")
    ax.plot(path[-1:, 0], path[-1:, 1], path[-1:, 2], "x", color=style.color("end"), markersize=7, label="end")
    ax.legend(loc="upper left", fontsize=8)
    return ax
