"""The vision panel: sliders for image noise and analog artifacts, the rendered image and what the detector finds.

Each change renders the camera image of the default track at the chosen pose
with :class:`vs_lib.sensing.renderer.RenderParams` built from the sliders (through
``dataclasses.replace`` of the clean preset), runs the detector and redraws
:func:`vs_lib.plots.detection.draw_detection` with the exact silhouette for
comparison. Output goes to a ``widgets.Output`` (:mod:`vs_lib.widgets.base`);
an invalid value shows its message in the panel.
"""

from __future__ import annotations

import dataclasses
import html
import math

import ipywidgets as ipw
import numpy as np
from matplotlib.figure import Figure

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.plots.detection import draw_detection
from vs_lib.sensing.detector import DetectorParams, detect
from vs_lib.sensing.renderer import RenderParams, render
from vs_lib.sensing.silhouette import observe_pipeline
from vs_lib.sim import scenarios
from vs_lib.widgets.base import PanelDisplay, png_output, show_error
from vs_lib.world.pipeline import Pipeline

#: Slider key -> (RenderParams field or pose name, min, max, step, label).
SLIDERS = {
    "noise_std": ("noise_std", 0.0, 0.4, 0.01, "Gaussian noise (std)"),
    "salt_pepper_prob": ("salt_pepper_prob", 0.0, 0.2, 0.005, "salt and pepper"),
    "row_loss_prob": ("row_loss_prob", 0.0, 0.8, 0.02, "lost rows"),
    "bar_amplitude": ("bar_amplitude", 0.0, 0.6, 0.02, "rolling bar amplitude"),
    "motion_blur_px": ("motion_blur_px", 0, 40, 1, "motion blur (px)"),
    "s": ("s", 1.0, 60.0, 0.5, "position along the track (m)"),
    "lateral": ("lateral", -1.5, 1.5, 0.05, "lateral offset (m)"),
    "yaw": ("yaw", -60.0, 60.0, 1.0, "yaw offset (deg)"),
}
_POSE = ("s", "lateral", "yaw")


class VisionPanel(PanelDisplay):
    """Render, detect and draw; see the module docstring.

    Attributes
    ----------
    sliders : dict of str -> widget
    output : ipywidgets.Output
    message : ipywidgets.HTML
    image : ndarray or None
    detection : vs_lib.sensing.detector.Detection or None
    error : str or None
    """

    def __init__(self, camera: Camera | None = None, pipeline: Pipeline | None = None, seed: int = 0,
                 run: bool = True):
        self.camera = camera or Camera.paper_sim()
        self.pipeline = pipeline or Pipeline.paper_sim_track()
        self.rows = FeatureRows.for_camera(self.camera)
        self.height = scenarios.height_for_width(self.camera, self.pipeline.D, 300.0)
        self.seed = int(seed)
        self.image = self.detection = self.error = None
        base = RenderParams.clean()
        style, layout = {"description_width": "12em"}, ipw.Layout(width="30em")
        self.sliders = {}
        for key, (field, lo, hi, step, label) in SLIDERS.items():
            value = {"s": 10.0, "lateral": 0.0, "yaw": 0.0}[key] if key in _POSE else getattr(base, field)
            cls = ipw.IntSlider if isinstance(step, int) else ipw.FloatSlider
            self.sliders[key] = cls(value=value, min=lo, max=hi, step=step, description=label,
                                    continuous_update=False, style=style, layout=layout)
            self.sliders[key].observe(lambda _c: self.update(), names="value")
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        boxes = list(self.sliders.values())
        self.widget = ipw.VBox([ipw.HBox([ipw.VBox(boxes[:5]), ipw.VBox(boxes[5:])]), self.message, self.output])
        if run:
            self.update()

    def render_params(self) -> RenderParams:
        """The clean preset with the slider values (raises ValueError if invalid)."""
        changes = {SLIDERS[k][0]: w.value for k, w in self.sliders.items() if k not in _POSE}
        return dataclasses.replace(RenderParams.clean(), **changes)

    def pose(self):
        """Body position (3,) and attitude (3, 3) of the slider pose over the track."""
        s = min(max(float(self.sliders["s"].value), 0.0), self.pipeline.length)
        p, R = self.pipeline.pose_above(s, self.height, lateral=float(self.sliders["lateral"].value),
                                        yaw_offset=math.radians(float(self.sliders["yaw"].value)))
        return s, p, R

    def update(self):
        """Render, detect and redraw; returns the detection (None if the settings are invalid)."""
        try:
            params = self.render_params()
        except ValueError as exc:
            self.image = self.detection = None
            self.error = str(exc)
            show_error(self.message, self.output, "Cannot render", self.error)
            return None
        s, p, R = self.pose()
        rng = np.random.default_rng(self.seed)
        self.image = render(self.camera, p, R, self.pipeline, s, params, rng)
        self.detection = detect(self.image, self.camera, self.rows, self.pipeline.D, DetectorParams(), rng)
        a, b = self.pipeline.pieces()
        true_view = observe_pipeline(self.camera, p, R, a, b, self.pipeline.D, self.rows)
        self.error = None
        fig = Figure(figsize=(9.0, 5.6), layout="constrained")
        draw_detection(self.image, self.detection, self.camera, self.rows, true_view=true_view, ax=fig.subplots(),
                       title=f"s = {s:.1f} m, lateral {self.sliders['lateral'].value:+.2f} m, "
                             f"yaw {self.sliders['yaw'].value:+.0f} deg")
        d = self.detection
        self.message.value = html.escape(f"reliable: {d.reliable}" + (f" ({d.reason})" if d.reason else "")
                                         + f"; inliers {int(d.n_inliers[0])}, {int(d.n_inliers[1])}")
        self.output.outputs = (png_output(fig, f"detection: reliable={d.reliable}"),)
        return d


def vision_panel(**kwargs) -> VisionPanel:
    """The vision panel (runs once on creation); display it as a cell's last expression."""
    return VisionPanel(**kwargs)
