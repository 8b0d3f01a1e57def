"""Exercises with feedback for the notebooks: :mod:`~vs_lib.teaching.exercises` registers them and checks answers.

The exercises live in one module per notebook (``nb01_camera`` ...
``nb09_stability``); each registers its exercises with
:mod:`~vs_lib.teaching.exercises` when it is imported. Importing them here,
in the notebooks' order, means that ``from vs_lib.teaching import exercises``
(which runs this file first) always finds every exercise registered, in that
order.
"""

from __future__ import annotations

from vs_lib.teaching import (
    exercises,
    nb01_camera,
    nb02_model,
    nb03_simulator,
    nb04_ibvs,
    nb05_eskf,
    nb06_prediction,
    nb07_vmpc,
    nb08_terrain,
    nb09_stability,
)
from vs_lib.teaching.exercises import Feedback, check, get, report, summary

#: The modules that hold the notebooks' exercises, in the notebooks' order (importing them registers them).
EXERCISE_MODULES = (nb01_camera, nb02_model, nb03_simulator, nb04_ibvs, nb05_eskf, nb06_prediction, nb07_vmpc,
                    nb08_terrain, nb09_stability)

__all__ = ["exercises", "Feedback", "check", "get", "report", "summary"]
