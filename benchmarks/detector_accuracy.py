"""Accuracy of ``detect(render(...))`` against the exact view ``observe_pipeline``.

Poses along the paper's default track (camera ``Camera.paper_sim()``) at
random stations, with small random lateral offsets, height changes, yaw
offsets and roll/pitch (seeded ``numpy.random.default_rng``). For each image
quality (clean; Gaussian noise std 0.02, 0.05, 0.1; the analog preset; and two
harsher ones for reference) the table gives, over the frames where both the
exact view and the detection are "full":

* the median and p95 absolute error of the four edges on the feature rows, px;
* the median and p95 absolute error of theta (rad) and r (normalized);

and over all frames: the share flagged unreliable, the share whose status
differs from the exact one, and the number of "confident wrong" frames: a
reliable "full" detection whose chi is off by more than the tolerance
(``|d theta| > --theta-tol`` rad or ``|d r| > --r-tol``), or a reliable
"full" detection where the exact view is not "full".

    python benchmarks/detector_accuracy.py [--frames 200] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.model.geometry import rotation_wb
from vs_lib.sensing.detector import DetectorParams, detect
from vs_lib.sensing.renderer import LOST_BLACK, RenderParams, render
from vs_lib.sensing.silhouette import FULL, observe_pipeline
from vs_lib.sim.scenarios import height_for_width
from vs_lib.world.pipeline import Pipeline

#: Desired apparent width of the pipe that sets the nominal flying height, px.
RHO_D = 300.0
#: Margin kept from both ends of the track, m.
END_MARGIN = 2.0
#: Pose perturbations (uniform, +-): lateral offset m, relative height, yaw rad, roll and pitch rad.
LATERAL_M, HEIGHT_REL, YAW_RAD, TILT_RAD = 0.3, 0.1, 0.2, 0.05
#: Frame rate used to advance the time of the rolling bars, Hz.
FRAME_HZ = 15.0


def _levels():
    clean = RenderParams.clean()
    return [
        ("clean", clean),
        ("noise 0.02", RenderParams(noise_std=0.02)),
        ("noise 0.05", RenderParams(noise_std=0.05)),
        ("noise 0.10", RenderParams(noise_std=0.10)),
        ("analog", RenderParams.analog()),
        ("(noise 0.25)", RenderParams(noise_std=0.25)),
        ("(50% rows black + 0.1)", RenderParams(noise_std=0.1, row_loss_prob=0.5, row_loss_fill=LOST_BLACK)),
    ]


def _poses(pipe: Pipeline, h: float, n: int, rng: np.random.Generator):
    for _ in range(n):
        s = float(rng.uniform(END_MARGIN, pipe.length - END_MARGIN))
        psi = pipe.heading_at(s)
        lateral = np.array([-np.sin(psi), np.cos(psi), 0.0])
        p = pipe.point_at(s) + rng.uniform(-LATERAL_M, LATERAL_M) * lateral \
            + np.array([0.0, 0.0, h * (1.0 + rng.uniform(-HEIGHT_REL, HEIGHT_REL))])
        R = rotation_wb((rng.uniform(-TILT_RAD, TILT_RAD), rng.uniform(-TILT_RAD, TILT_RAD),
                         psi + rng.uniform(-YAW_RAD, YAW_RAD)))
        yield s, p, R


def _stat(a):
    a = np.asarray(a)
    if a.size == 0:
        return "     -        -   "
    return f"{np.median(a):8.4f} {np.percentile(a, 95):8.4f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per image quality")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--theta-tol", type=float, default=0.03, help="confident-wrong tolerance on theta, rad")
    ap.add_argument("--r-tol", type=float, default=0.03, help="confident-wrong tolerance on r (normalized)")
    ns = ap.parse_args()
    cam = Camera.paper_sim()
    pipe = Pipeline.paper_sim_track()
    rows = FeatureRows.for_camera(cam)
    a, b = pipe.pieces()
    h = height_for_width(cam, pipe.D, RHO_D)
    det_params = DetectorParams()
    print(f"{ns.frames} frames per level, camera {cam.width}x{cam.height}, track {pipe.name}; perturbations "
          f"lateral +-{LATERAL_M} m, height +-{100 * HEIGHT_REL:.0f} %, yaw +-{YAW_RAD} rad, roll/pitch +-{TILT_RAD} rad")
    print(f"confident wrong: reliable 'full' with |d theta| > {ns.theta_tol} rad or |d r| > {ns.r_tol}, "
          "or reliable 'full' where the exact view is not 'full'")
    print(f"{'level':24s} {'n_ok':>5s} | {'edge px med/p95':>17s} | {'theta rad med/p95':>17s} | "
          f"{'r med/p95':>17s} | {'unreliable':>10s} {'status!=':>8s} {'conf.wrong':>10s}")
    for label, params in _levels():
        rng_pose = np.random.default_rng(ns.seed)        # the same poses for every level
        rng_img = np.random.default_rng(ns.seed + 1)
        e_edge, e_theta, e_r = [], [], []
        n_unrel = n_status = n_wrong = 0
        for k, (s, p, R) in enumerate(_poses(pipe, h, ns.frames, rng_pose)):
            truth = observe_pipeline(cam, p, R, a, b, pipe.D, rows)
            img = render(cam, p, R, pipe, s, params, rng_img, t=k / FRAME_HZ)
            det = detect(img, cam, rows, pipe.D, det_params)
            view = det.view
            n_unrel += not det.reliable
            n_status += view.status != truth.status
            if det.reliable and view.status == FULL:
                if truth.status != FULL:
                    n_wrong += 1
                    continue
                d_chi = np.abs(view.chi - truth.chi)
                n_wrong += bool(d_chi[0] > ns.theta_tol or d_chi[1] > ns.r_tol)
                e_edge.extend((cam.fu * np.abs(view.edge_x - truth.edge_x)).ravel())
                e_theta.append(d_chi[0])
                e_r.append(d_chi[1])
        n = ns.frames
        print(f"{label:24s} {len(e_theta):5d} | {_stat(e_edge)} | {_stat(e_theta)} | {_stat(e_r)} | "
              f"{100 * n_unrel / n:9.1f}% {100 * n_status / n:7.1f}% {n_wrong:6d}/{n}")


if __name__ == "__main__":
    main()
