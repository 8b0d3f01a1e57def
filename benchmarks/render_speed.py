"""Speed of the synthetic camera (vs_lib.sensing.renderer) and of the detector (vs_lib.sensing.detector).

Renders frames at poses along the paper's default track (camera
``Camera.paper_sim()``, 848x480 px, level attitude along the pipe, at the
height where the pipe looks 300 px wide) with the clean and the analog
presets, and runs ``detect`` on them. Prints, per stage, the median and the
95th percentile of the time per frame and the frame rates they mean (the
"p95" rate is the rate of the slow frames: 1 / p95 time). The first call,
which builds the caches (ground texture, pixel grid, merged pieces), is
timed apart.

    python benchmarks/render_speed.py [--frames 50]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing.detector import DetectorParams, detect
from vs_lib.sensing.renderer import RenderParams, render
from vs_lib.sim.scenarios import height_for_width
from vs_lib.world.pipeline import Pipeline

#: Desired apparent width of the pipe that sets the flying height, px (Table II).
RHO_D = 300.0
#: Margin kept from both ends of the track, m.
END_MARGIN = 2.0


def _report(label: str, times: list) -> None:
    t = np.asarray(times)
    med, p95 = float(np.median(t)), float(np.percentile(t, 95))
    print(f"{label:28s} median {1e3 * med:6.2f} ms ({1 / med:6.1f} frames/s)   "
          f"p95 {1e3 * p95:6.2f} ms ({1 / p95:6.1f} frames/s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=50, help="frames per preset")
    ap.add_argument("--seed", type=int, default=0)
    ns = ap.parse_args()
    cam = Camera.paper_sim()
    pipe = Pipeline.paper_sim_track()
    rows = FeatureRows.for_camera(cam)
    h = height_for_width(cam, pipe.D, RHO_D)
    stations = np.linspace(END_MARGIN, pipe.length - END_MARGIN, ns.frames)
    poses = [(float(s), pipe.point_at(s) + np.array([0.0, 0.0, h]), rotation_wb((0.0, 0.0, pipe.heading_at(s))))
             for s in stations]
    det_params = DetectorParams()
    print(f"camera {cam.width}x{cam.height} px, track {pipe.name} ({pipe.length:g} m), height above the axis "
          f"{h:.3f} m, {ns.frames} frames per preset")
    for name, params in (("clean", RenderParams.clean()), ("analog", RenderParams.analog())):
        rng = np.random.default_rng(ns.seed)
        t0 = time.perf_counter()
        render(cam, poses[0][1], poses[0][2], pipe, poses[0][0], params, rng)
        print(f"first render ({name}, builds caches): {1e3 * (time.perf_counter() - t0):.0f} ms")
        t_render, t_detect, n_full = [], [], 0
        for k, (s, p, R) in enumerate(poses):
            t0 = time.perf_counter()
            img = render(cam, p, R, pipe, s, params, rng, t=k / 15.0)
            t1 = time.perf_counter()
            det = detect(img, cam, rows, pipe.D, det_params)
            t2 = time.perf_counter()
            t_render.append(t1 - t0)
            t_detect.append(t2 - t1)
            n_full += det.reliable and det.view.status == "full"
        _report(f"render ({name})", t_render)
        _report(f"detect (on {name} images)", t_detect)
        print(f"  reliable full detections: {n_full}/{len(poses)}")


if __name__ == "__main__":
    main()
