"""The tracks (and their cameras) on which the exact-view tests compare silhouettes: bends, slopes, a tight bend."""

from __future__ import annotations

from vs_lib.model.camera import Camera
from vs_lib.world.pipeline import Pipeline, Segment


def slope_track() -> Pipeline:
    """A short track with steep slopes and a descending bend."""
    segs = [Segment(length=6.0), Segment(length=6.0, slope_deg=20.0),
            Segment(length=6.0, turn_deg=-60.0, slope_deg=-10.0), Segment(length=4.0)]
    return Pipeline.from_segments(segs, D=1.5, name="slopes")


#: (track builder, camera builder): bends and slopes (the paper track, the steep one) and a tight bend.
TRACKS = {
    "paper_sim": (Pipeline.paper_sim_track, Camera.paper_sim),
    "slopes": (slope_track, Camera.paper_sim),
    "cf_bend": (Pipeline.cf_bend, Camera.crazyflie),
}
