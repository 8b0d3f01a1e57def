"""Speed of the design studio's redraw: a new figure each time (before) against updating the one shown.

Flies the studio's mission (notebook 12's default: ESKF-PRE-VMPC, two track
segments, 12 s) for two settings of ``phi_r`` and, with matplotlib's Agg
backend, times in one run (medians over the repeats, old and new taking turns):

* the redraw for a new result: before, ``mission_figure`` built a new Figure
  and ``png_output`` saved it as PNG (what ``MissionPanel.redraw`` did); now
  the panel's ``LiveFigure`` draws the result into the figure it shows (same
  artists, laid out again) and renders it as PNG;
* the redraw for a move of the camera-time slider: before, a new figure at the
  new time; now ``LiveFigure.move``, which redraws only the camera picture and
  the time cursors over a copy of the rest;
* a whole tuning run: a ``phi_r`` slider change on a ``MissionPanel`` (the
  flight and the redraw through the panel's own code), against the same flight
  followed by the old redraw.

    python benchmarks/studio_speed.py [--repeats 7] [--tuning-repeats 3] [--t-max 12]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import matplotlib

matplotlib.use("Agg")

from vs_lib.widgets import studio as ws  # after the backend is chosen
from vs_lib.widgets.base import LiveFigure, png_output

#: The two settings of phi_r the tuning runs alternate between (the studio's default first).
PHI_R = (1.0, 0.3)
#: Camera times the slider moves visit, s.
T_VIEWS = (2.0, 4.5, 7.0, 9.5)


def _timed(fn, *args) -> float:
    """Wall time of ``fn(*args)``, s."""
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def _new_redraw(live, config, result) -> None:
    """The panel's redraw now: the result drawn into the figure shown, rendered as PNG."""
    live.draw(config, result, None)
    live.png_output("mission figure")


def _new_move(live, t_view) -> None:
    """The panel's redraw for a new camera time: the overlay moved and drawn over the rest."""
    live.move("show_time", t_view)
    live.png_output("mission figure")


def _slide(panel, value) -> None:
    """What a release of the phi_r slider at ``value`` does (fly, then redraw)."""
    panel.controls["phi_r"].value = value


def _old_tuning_run(config) -> None:
    """A flight and the redraw as MissionPanel did it before."""
    _old_redraw(config, config.run(), None)


def _old_redraw(config, result, t_view) -> dict:
    """What MissionPanel.redraw did before: a new figure, saved as PNG."""
    return png_output(ws.mission_figure(config, result, t_view), "mission figure")


class _TimedPanel(ws.MissionPanel):
    """A MissionPanel that records how long its redraw after each flight takes (``redraw_s``)."""

    def finished(self) -> None:
        super().finished()
        self._flown = time.perf_counter()

    def redraw(self) -> None:
        super().redraw()
        self.redraw_s = time.perf_counter() - self._flown


def _line(label: str, old: list, new: list) -> None:
    mo, mn = statistics.median(old), statistics.median(new)
    print(f"{label:34s} old {mo:7.3f} s   new {mn:7.3f} s   old/new {mo / mn:5.1f}x   "
          f"(min old {min(old):.3f}, new {min(new):.3f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="repeats of each redraw")
    ap.add_argument("--tuning-repeats", type=int, default=3, help="repeats of each whole tuning run")
    ap.add_argument("--t-max", type=float, default=12.0, help="simulated seconds per flight")
    ns = ap.parse_args()
    base = ws.replace_path(ws.StudioConfig(), "scenario.t_max", ns.t_max)
    configs = [ws.apply_control(base, "phi_r", v) for v in PHI_R]
    t0 = time.perf_counter()
    results = [c.run() for c in configs]
    flights = [r.metrics["wall_time_s"] for r in results]
    print(f"{configs[0].method} on {configs[0].scenario.name}, {ns.t_max:g} s; flights "
          f"{', '.join(f'{w:.2f}' for w in flights)} s ({time.perf_counter() - t0:.1f} s with set-up); "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")

    live = LiveFigure(ws.MissionFigure)
    first = _timed(_new_redraw, live, configs[0], results[0])
    print(f"first draw (builds the figure):    {first:.3f} s")
    old, new = [], []
    for i in range(ns.repeats):
        k = (i + 1) % 2                        # a different result each time
        old.append(_timed(_old_redraw, configs[k], results[k], None))
        new.append(_timed(_new_redraw, live, configs[k], results[k]))
    _line("redraw, new result", old, new)
    old, new = [], []
    shown = (live.view.config, live.view.result)
    layouts = live.n_layouts
    t_move = _timed(_new_move, live, T_VIEWS[-1])
    print(f"first move from the end of the run: {t_move:.3f} s ("
          + ("laid out again: the camera legend changed, e.g. the last row has no estimate)"
             if live.n_layouts > layouts else "only the overlay redrawn)"))
    for i in range(ns.repeats):
        t_view = T_VIEWS[i % len(T_VIEWS)]
        old.append(_timed(_old_redraw, *shown, t_view))
        new.append(_timed(_new_move, live, t_view))
    _line("redraw, camera-time slider", old, new)
    print(f"  (figure built {live.n_builds}x, updated {live.n_updates}x, moved {live.n_moves}x)")

    panel = _TimedPanel(base)
    old, new, redraws = [], [], []
    for i in range(ns.tuning_repeats):
        k = (i + 1) % 2
        old.append(_timed(_old_tuning_run, configs[k]))
        new.append(_timed(_slide, panel, PHI_R[k]))
        redraws.append(panel.redraw_s)
        assert panel.error is None and panel.config.vmpc.phi[1] == PHI_R[k]
    _line(f"tuning run ({ns.t_max:g} s flight + redraw)", old, new)
    print(f"  of which the panel's redraw (after the flight): median {statistics.median(redraws):.3f} s; "
          f"figure built {panel.live.n_builds}x, updated {panel.live.n_updates}x")


if __name__ == "__main__":
    main()
