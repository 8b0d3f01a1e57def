"""Fixtures shared by the vision tests: the default track and the simulation camera."""

from __future__ import annotations

import pytest

from vs_lib.model.camera import Camera
from vs_lib.world.pipeline import Pipeline


@pytest.fixture(scope="module")
def track():
    return Pipeline.paper_sim_track()


@pytest.fixture(scope="module")
def cam():
    return Camera.paper_sim()
