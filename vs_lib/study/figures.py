"""Figures of the comparative study (matplotlib only, no pyplot state).

* :func:`plot_rmse_bars`: RMSE of theta and r per method and case as bars with
  the spread over seeds, failed cells marked (the paper's Fig. 6);
* :func:`plot_feature_series`: theta(t) and r(t) of every method in one case
  (the paper's Fig. 7), failures marked where the run stopped;
* :func:`plot_paths`: the flown paths over the pipeline in 3D;
* :func:`plot_solve_time_hist`: the MPC solve times of every MPC method;
* :func:`save_study_figures`: all of them for a study, as PNG files.

Inputs are :mod:`vs_lib.study.sweeps` records, :class:`~vs_lib.study.sweeps.Trace`
objects and solve-time arrays, so a figure can be redrawn from saved results.
"""

from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.figure import Figure

from vs_lib.plots import style
from vs_lib.plots.mission import plot_features
from vs_lib.plots.world import plot_track_3d
from vs_lib.study.paper import REAL_CASES, SIM_CASES
from vs_lib.study.records import aggregate, atomic_write


def method_color(label: str, i: int = 0) -> str:
    """Colour of a method label (:mod:`vs_lib.plots.style`): fixed for a paper's method, whatever its ESKF tuning.

    The label itself, then its base with the aggressive tag, then the method
    without its tuning are looked up among :data:`vs_lib.plots.style.METHOD_KEYS`; a
    label with none of them gets :func:`vs_lib.plots.style.fallback_color` ``(i)``.
    """
    base, _, tags = label.partition(" [")
    for key in (label, base + (" [aggressive]" if "aggressive" in tags else ""), base.split("(")[0]):
        if key in style.METHOD_KEYS:
            return style.color(key)
    return style.fallback_color(i)


def plot_rmse_bars(records, cases=None, methods=None, fig=None) -> Figure:
    """Bars of the mean RMSE of theta and r (two panels) per case and method, whiskers = std over seeds.

    A cell where no seed completed shows a cross at the axis and "failed"; a
    cell where some seeds failed is labelled ``k/n`` above its bar.

    Parameters
    ----------
    records : list of dict
        :mod:`vs_lib.study.sweeps` records.
    cases, methods : list of str, optional
        Which, and in which order (default: order of appearance).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    agg = aggregate(records)
    if not agg:
        raise ValueError("records is empty: nothing to plot")
    cases = list(cases) if cases is not None else list(dict.fromkeys(c for c, _ in agg))
    methods = list(methods) if methods is not None else list(dict.fromkeys(m for _, m in agg))
    fig = fig or Figure(figsize=(max(6.0, 1.6 * len(cases) * max(1, len(methods)) / 3), 5.6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    width = 0.8 / max(1, len(methods))
    x0 = np.arange(len(cases))
    for ax, (name, mean_attr, std_attr) in zip(axes, (("θ - π/2 (rad)", "theta_mean", "theta_std"),
                                                    ("r", "r_mean", "r_std"))):
        top = 0.0
        for m in methods:
            for c in cases:
                s = agg.get((c, m))
                if s is not None and math.isfinite(getattr(s, mean_attr)):
                    top = max(top, getattr(s, mean_attr) + getattr(s, std_attr))
        top = top or 1.0
        for j, m in enumerate(methods):
            xs = x0 - 0.4 + width * (j + 0.5)
            col = method_color(m, j)
            first = True
            for k, c in enumerate(cases):
                s = agg.get((c, m))
                if s is None:
                    continue
                mean, std = getattr(s, mean_attr), getattr(s, std_attr)
                lab = m if first else None
                first = False
                if math.isfinite(mean):
                    ax.bar(xs[k], mean, width * 0.92, yerr=std, color=col, edgecolor="black", linewidth=0.4,
                           capsize=2, label=lab, error_kw={"linewidth": 0.8})
                    if s.n_success < s.n:
                        ax.text(xs[k], mean + std + 0.02 * top, f"{s.n_success}/{s.n}", ha="center",
                                va="bottom", fontsize=6)
                else:
                    ax.plot(xs[k], 0.0, marker="x", color=col, markersize=8, mew=2, linestyle="none", label=lab)
                    ax.text(xs[k], 0.04 * top, "failed", rotation=90, ha="center", va="bottom", fontsize=7,
                            color=col)
        ax.set_ylabel(f"RMSE of {name}")
        ax.set_ylim(0, 1.15 * top)
        ax.grid(True, axis="y", linewidth=0.3)
    axes[1].set_xticks(x0, cases)
    # the legend below the axes, so that it never covers a bar
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=min(4, len(methods)), loc="outside lower center")
    axes[0].set_title("Feature RMSE per method and case (bars: mean over completed seeds, whiskers: std)",
                      fontsize=10)
    return fig


def plot_feature_series(traces: dict, case: str = "", fig=None) -> Figure:
    """theta(t) - pi/2 and r(t) of several runs (the paper's Fig. 7), a cross where a run failed.

    Parameters
    ----------
    traces : dict of str -> vs_lib.study.sweeps.Trace
        One trace per method label.
    case : str
        Title.
    fig : matplotlib.figure.Figure, optional
    """
    if not traces:
        raise ValueError("traces is empty: nothing to plot")
    fig = fig or Figure(figsize=(8.0, 5.0), layout="constrained")
    a_th, a_r = fig.subplots(2, 1, sharex=True)
    for j, (m, tr) in enumerate(traces.items()):
        col = method_color(m, j)
        a_th.plot(tr.t, tr.chi[:, 0] - math.pi / 2, color=col, linewidth=0.9, label=m)
        a_r.plot(tr.t, tr.chi[:, 1], color=col, linewidth=0.9, label=m)
        if tr.failure_t is not None:
            for a, y in ((a_th, tr.chi[:, 0] - math.pi / 2), (a_r, tr.chi[:, 1])):
                fin = np.isfinite(y)
                yl = float(y[fin][-1]) if np.any(fin) else 0.0
                a.plot(tr.failure_t, yl, marker="X", color=col, markersize=9, markeredgecolor="black",
                       linestyle="none")
    for a, name in ((a_th, "θ - π/2 (rad)"), (a_r, "r")):
        a.axhline(0.0, color=style.color("zero_line"), linewidth=0.6)
        a.set_ylabel(name)
        a.grid(True, linewidth=0.3)
    a_r.set_xlabel("t (s)")
    a_th.legend(fontsize=7, ncol=3, loc="best")
    a_th.set_title(f"True image features along the run (seed 0){': ' + case if case else ''}; "
                   "X = the run failed there", fontsize=10)
    return fig


def plot_paths(pipeline, traces: dict, case: str = "", fig=None) -> Figure:
    """The flown paths (seed 0) over the pipeline in 3D (:func:`vs_lib.plots.world.plot_track_3d`)."""

    if not traces:
        raise ValueError("traces is empty: nothing to plot")
    fig = fig or Figure(figsize=(8.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    plot_track_3d(pipeline, ax=ax)
    for j, (m, tr) in enumerate(traces.items()):
        col = method_color(m, j)
        ax.plot(tr.p[:, 0], tr.p[:, 1], tr.p[:, 2], color=col, linewidth=1.1, label=m)
        if tr.failure_t is not None:
            ax.scatter(*tr.p[-1], marker="X", color=col, s=60, edgecolor="black")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"Flown paths (seed 0){': ' + case if case else ''}; X = failure", fontsize=10)
    return fig


def plot_solve_time_hist(solve_ms: dict, fig=None, bins: int = 60) -> Figure:
    """Histograms of the MPC wall time per solve, one per method (all cases and seeds pooled).

    Parameters
    ----------
    solve_ms : dict of str -> ndarray
        Solve times in ms per method label; methods without solves are skipped.
    """
    bins = int(bins)
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    data = {m: np.asarray(v, float)[np.isfinite(v)] for m, v in solve_ms.items()}
    data = {m: v for m, v in data.items() if v.size}
    fig = fig or Figure(figsize=(7.5, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.set_xlabel("wall time per MPC solve (ms)")
    ax.set_ylabel("share of solves")
    if not data:
        ax.text(0.5, 0.5, "No MPC solves in these runs", transform=ax.transAxes, ha="center", va="center")
        return fig
    allv = np.concatenate(list(data.values()))
    hi = float(np.percentile(allv, 99.5))
    edges = np.linspace(0.0, max(hi, 1e-3), bins + 1)
    for j, (m, v) in enumerate(data.items()):
        col = method_color(m, j)
        ax.hist(np.minimum(v, edges[-1]), bins=edges, weights=np.full(v.size, 1.0 / v.size), histtype="step",
                linewidth=1.4, color=col,
                label=f"{m}: median {np.median(v):.2f} ms, p95 {np.percentile(v, 95):.2f} ms ({v.size} solves)")
    ax.legend(fontsize=7)
    ax.grid(True, linewidth=0.3)
    ax.set_title("MPC solve times (last bin holds everything beyond the 99.5th percentile)", fontsize=10)
    return fig


def _slug(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s).strip("_").lower()


def save_study_figures(out_dir, specs, outputs, dpi: int = 110) -> list[str]:
    """Draw every study figure into ``out_dir/figures`` and return the paths relative to ``out_dir``.

    Each PNG is written to a temporary file and renamed into place, never half-written.
    """
    fig_dir = os.path.join(out_dir, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    records = [o.record for o in outputs]
    written = []

    def save(fig, name):
        rel = os.path.join("figures", name)
        with atomic_write(os.path.join(out_dir, rel), binary=True) as fh:   # never a half-written PNG
            fig.savefig(fh, format="png", dpi=dpi)
        written.append(rel)

    cases = list(dict.fromkeys(sp.case for sp in specs))

    sim = [c for c in cases if c in SIM_CASES]
    real = [c for c in cases if c in REAL_CASES]
    for group, name in ((sim, "rmse_sim.png"), (real, "rmse_small_vehicle.png")):
        recs = [r for r in records if r["case"] in group]
        if recs:
            save(plot_rmse_bars(recs, cases=group), name)
    for case in cases:
        tr = {sp.method.label: o.trace for sp, o in zip(specs, outputs) if sp.case == case and o.trace is not None}
        if not tr:
            continue
        save(plot_feature_series(tr, case), f"features_{_slug(case)}.png")
        pipe = next(sp.scenario.pipeline for sp in specs if sp.case == case)
        save(plot_paths(pipe, tr, case), f"paths_{_slug(case)}.png")
    ms = {}
    for sp, o in zip(specs, outputs):
        if o.solve_ms.size:
            ms.setdefault(sp.method.label, []).append(o.solve_ms)
    save(plot_solve_time_hist({m: np.concatenate(v) for m, v in ms.items()}), "solve_times.png")
    return written


def plot_mission_events(result, fig=None) -> Figure:
    """One mission with its events: features (true, delivered, estimated), lost and false frames, blind flight, failure.

    Three panels: ``theta - pi/2`` and ``r`` (:func:`vs_lib.plots.mission.plot_features`:
    the truth, the delivered measurements, and lost / outlier frames along the
    bottom) with the controller's estimate ``chi_hat`` (diagnostics) on top; and
    the height above the pipe axis and the lateral offset. Ticks where the
    controller flew the safe hover (no fresh frame for too long) are shaded, and
    a failure is marked with a cross and its reason.

    Parameters
    ----------
    result : vs_lib.sim.log.Result
    fig : matplotlib.figure.Figure, optional
    """

    log, m = result.log, result.metrics
    if log.t.size == 0:
        raise ValueError("the result's log is empty")
    fig = fig or Figure(figsize=(8.5, 7.0), layout="constrained")
    a_th, a_r, a_h = fig.subplots(3, 1, sharex=True)
    plot_features(log, ax=np.array([a_th, a_r]))
    a_r.set_xlabel("")
    dg = log.diagnostics
    for a, key, off in ((a_th, "chi_hat_theta", math.pi / 2), (a_r, "chi_hat_r", 0.0)):
        if key in dg:
            a.plot(log.t, dg[key] - off, color=style.color("estimate"), linewidth=0.9, label="estimate (controller)")
            a.legend(loc="upper right", fontsize=7, ncol=4)
    a_h.plot(log.t, log.height, color=style.color("height"), label="height above axis (m)")
    a_h.plot(log.t, log.lateral, color=style.color("lateral"), label="lateral offset (m)")
    a_h.set_ylabel("m")
    a_h.set_xlabel("t (s)")
    a_h.grid(True, linewidth=0.3)
    # safe-hover ticks: the controller reported no plan (solve_ms NaN) and the command was a velocity hold
    hold = np.isfinite(log.cmd_v).all(axis=1) if log.cmd_v.ndim == 2 else np.zeros(log.t.size, bool)
    if np.any(hold):
        for a in (a_th, a_r, a_h):
            a.fill_between(log.t, 0, 1, where=hold, transform=a.get_xaxis_transform(), color=style.color("safe_hover"),
                           alpha=0.25, linewidth=0)
        a_h.plot([], [], color=style.color("safe_hover"), alpha=0.5, linewidth=6, label="safe hover (velocity hold)")
    if not m["success"]:
        for a in (a_th, a_r, a_h):
            a.axvline(log.t[-1], color=style.color("failure"), linestyle="--", linewidth=1.0)
        a_h.plot(log.t[-1], log.height[-1], marker="X", color=style.color("failure"), markersize=10, linestyle="none",
                 label=f"failure: {m['failure_reason']}")
    a_h.legend(loc="best", fontsize=7, ncol=2)
    a_th.set_title(f"{result.controller} on {result.scenario}, seed {result.seed}: "
                   + ("completed" if m["success"] else f"failed at {log.t[-1]:.1f} s ({m['failure_reason']})"),
                   fontsize=10)
    return fig


def plot_wind_along_track(scenario, height: float | None = None, ax=None):
    """The mean wind across the pipe at flight height along the inspected track (e.g. the fan of SP-W).

    Parameters
    ----------
    scenario : vs_lib.sim.scenarios.Scenario
    height : float, optional
        Height above the pipe axis, m (default ``scenario.start_height``).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    h = scenario.start_height if height is None else float(height)
    pipe = scenario.pipeline
    s = np.linspace(scenario.start_s, pipe.length - scenario.end_margin, 200)
    p = pipe.point_at(s) + np.array([0.0, 0.0, h])
    w = scenario.wind.build()
    mean = getattr(w, "mean_velocity", None)
    if mean is None:
        w.reset(np.random.default_rng(0))
        vel = np.array([w.velocity(0.0, q) for q in p])
    else:
        vel = np.array([mean(q) for q in p])
    if ax is None:
        ax = style.new_axes((7.0, 3.0))
    ax.plot(s, np.linalg.norm(vel, axis=1), color=style.color("wind_speed"), label="|mean wind| (m/s)")
    ax.plot(s, vel[:, 1], color=style.color("y"), linestyle="--", label="y_W component (m/s)")
    ax.set_xlabel("arc length along the pipe (m)")
    ax.set_ylabel("m/s")
    ax.grid(True, linewidth=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Mean wind at {h:.2f} m above the axis: {scenario.name}", fontsize=10)
    return ax
