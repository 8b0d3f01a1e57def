"""Controllers the simulator tests fly that are not part of the library."""

from __future__ import annotations

import dataclasses

import numpy as np

from vs_lib.controllers.ground_truth import GroundTruthController


class Sideways:
    """Flies the ground-truth controller's command plus 1.5 m/s to the left: the pipe leaves the image."""

    name = "sideways"

    def reset(self, scenario):
        self._truth = GroundTruthController()
        self._truth.reset(scenario)

    def update(self, t, meas, image):
        cmd = self._truth.update(t, meas, image)
        return dataclasses.replace(cmd, v=cmd.v + np.array([0.0, 1.5, 0.0]))
