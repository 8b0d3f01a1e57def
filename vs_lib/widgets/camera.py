"""Interactive panels for the notebooks (ipywidgets 8; nothing in the core imports this module).

The panels render matplotlib figures to PNG and put them into a
``widgets.Output`` by setting its ``outputs`` directly, so they work the same
inside a Jupyter kernel and headless (tests), and leave no pyplot figures open.
"""

from __future__ import annotations

import functools
import html
import math

import ipywidgets as ipw
import numpy as np
from matplotlib.figure import Figure

from vs_lib.model.camera import Camera
from vs_lib.model.features import FeatureRows
from vs_lib.model.geometry import rotation_wb
from vs_lib.plots.camera_view import draw_camera_view
from vs_lib.sensing.silhouette import PipeView, observe_cylinder
from vs_lib.widgets.base import PanelDisplay, float_slider, show_error
from vs_lib.widgets.base import png_output as _png_output

#: Pipe diameter of the paper's simulation, m (Table II, S).
DEFAULT_D = 1.5


#: Body height above the pipe axis, m: with ``Camera.paper_sim()`` and
#: ``D = 1.5 m`` the apparent width is then about the desired
#: ``rho_d = 300 px`` of Table II.
DEFAULT_HEIGHT = 2.4


class CameraPanel(PanelDisplay):
    """Sliders that place the vehicle over a straight pipe and show the camera view.

    The pipe lies on the ground (world ``z = 0``) along the world x axis: its
    axis is the line ``y = 0, z = D/2``. The sliders set the body pose: lateral
    offset ``y`` (m, world frame, + to the left of the pipe seen from behind),
    height of the body origin above the pipe axis (m), and the Euler angles
    roll, pitch, yaw (deg, ZYX as in :func:`vs_lib.model.geometry.rotation_wb`).

    Attributes
    ----------
    camera : Camera
    D : float
        Pipe diameter, m.
    rows : FeatureRows
        Rows of ``eta1`` and ``eta2``.
    sliders : dict of str -> ipywidgets.FloatSlider
        Keys ``"lateral"``, ``"height"``, ``"yaw"``, ``"roll"``, ``"pitch"``;
        ``continuous_update=False``, so a drag redraws once on release.
    output : ipywidgets.Output
        Holds the rendered view (PNG) or the error message.
    message : ipywidgets.HTML
        Status line: empty when the pipe is fully in view, otherwise why not.
    view : PipeView or None
        The view of the last :meth:`update`; None if it failed.
    error : str or None
        The message of the last failed or partial view; None when all is well.
    widget : ipywidgets.VBox
        The panel to display (displaying the panel object shows it too).
    """

    def __init__(self, camera: Camera | None = None, D: float = DEFAULT_D, height: float = DEFAULT_HEIGHT):
        self.camera = Camera.paper_sim() if camera is None else camera
        if not isinstance(self.camera, Camera):
            raise ValueError(f"camera must be a vs_lib.model.camera.Camera or None, got {type(camera).__name__}")
        if not (isinstance(D, (int, float)) and math.isfinite(D) and D > 0):
            raise ValueError(f"D (pipe diameter) must be a finite number > 0 m, got {D!r}")
        if not (isinstance(height, (int, float)) and 0.1 <= height <= 20.0):
            raise ValueError(f"height must be a body height above the pipe axis in [0.1, 20] m, got {height!r}")
        self.D = float(D)
        self.rows = FeatureRows.for_camera(self.camera)
        self.view: PipeView | None = None
        self.error: str | None = None

        slider = functools.partial(float_slider, label_em=9, width_em=26)

        self.sliders = {
            "lateral": slider(0.0, -3.0, 3.0, 0.05, "lateral offset (m)"),
            "height": slider(float(height), 0.1, max(8.0, float(height)), 0.05, "height above axis (m)"),
            "yaw": slider(0.0, -80.0, 80.0, 1.0, "yaw (deg)"),
            "roll": slider(0.0, -30.0, 30.0, 1.0, "roll (deg)"),
            "pitch": slider(0.0, -30.0, 30.0, 1.0, "pitch (deg)"),
        }
        self.output = ipw.Output()
        self.message = ipw.HTML(value="")
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = ipw.VBox([ipw.VBox(list(self.sliders.values())), self.message, self.output])
        self.update()

    # ------------------------------------------------------------------ pose
    def pose(self):
        """Body position ``p_WB`` (3,) m and attitude ``R_WB`` (3, 3) of the slider values."""
        s = {k: w.value for k, w in self.sliders.items()}
        p_WB = np.array([0.0, s["lateral"], 0.5 * self.D + s["height"]])
        psi = np.radians([s["roll"], s["pitch"], s["yaw"]])
        return p_WB, rotation_wb(psi)

    def _on_change(self, _change):
        self.update()

    def _fail(self, message: str) -> None:
        self.view = None
        self.error = message
        show_error(self.message, self.output, "No view", message)

    def update(self) -> PipeView | None:
        """Recompute the view from the sliders and redraw it into :attr:`output`.

        A setting with no view (camera inside the pipe, pipe seen across the
        image) shows its reason in the panel instead of raising.

        Returns
        -------
        PipeView or None
            The new :attr:`view` (None if the setting has no view).
        """
        p_WB, R_WB = self.pose()
        try:
            view = observe_cylinder(self.camera, p_WB, R_WB, p0=[0.0, 0.0, 0.5 * self.D],
                                    axis=[1.0, 0.0, 0.0], D=self.D, rows=self.rows)
        except ValueError as exc:
            self._fail(str(exc))
            return None
        self.view = view
        if view.visible:
            self.error = None
            self.message.value = ""
        else:
            self.error = ("pipe not fully in view: an edge leaves the image or lies behind the camera "
                          "on a feature row (chi is still computed from the lines)")
            self.message.value = f'<span style="color:#b35900"><b>Warning:</b> {html.escape(self.error)}</span>'
        cam = self.camera
        fig = Figure(figsize=(6.4, 6.4 * cam.height / cam.width + 1.0), layout="constrained")
        ax = fig.add_subplot()
        s = {k: w.value for k, w in self.sliders.items()}
        draw_camera_view(view, cam, ax=ax,
                         title=(f"offset {s['lateral']:+.2f} m, height {s['height']:.2f} m, "
                                f"yaw {s['yaw']:+.0f}, roll {s['roll']:+.0f}, pitch {s['pitch']:+.0f} deg"))
        self.output.outputs = (_png_output(fig, f"camera view: chi = {np.round(view.chi, 4).tolist()}"),)
        return view


def camera_panel(camera: Camera | None = None, D: float = DEFAULT_D, height: float = DEFAULT_HEIGHT) -> CameraPanel:
    """Slider panel over a straight pipe along world x on the ground, showing the camera view.

    Parameters
    ----------
    camera : Camera, optional
        Default ``Camera.paper_sim()``.
    D : float
        Pipe diameter, m (> 0); default 1.5 m (Table II, simulation).
    height : float
        Initial height of the body origin above the pipe axis, m, in [0.1, 20];
        the default 2.4 m gives about ``rho_d = 300 px`` with the paper's camera.

    Returns
    -------
    CameraPanel
        Display it (last expression of a cell) to show the sliders and the view.
    """
    return CameraPanel(camera=camera, D=D, height=height)
