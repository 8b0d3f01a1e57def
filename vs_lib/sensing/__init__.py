"""What the vehicle senses: the state and camera sensors, the exact pipe silhouette, the image renderer and the line detector.

The renderer (:mod:`vs_lib.sensing.renderer`) and the detector (:mod:`vs_lib.sensing.detector`) need
SciPy and serve only the image mode: import them from their modules; they are not loaded here.
"""

from __future__ import annotations

from vs_lib.sensing.sensors import (StateSensorParams, StateMeasurement, StateSensor, CameraSensorParams,
    ImageMeasurement, CameraSensor, MeasurementNoise, NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI,
    NOISE_PLACEMENTS, EVENT_OK, EVENT_OUTLIER, EVENT_PARTIAL, EVENT_LOST, EVENT_NOT_VISIBLE, EVENT_NAMES)
from vs_lib.sensing.silhouette import (PipeView, PipelineView, observe_cylinder, observe_pipeline,
    silhouette_on_rows, FULL, PARTIAL, NONE)

__all__ = ["StateSensorParams", "StateMeasurement", "StateSensor", "CameraSensorParams", "ImageMeasurement",
    "CameraSensor", "MeasurementNoise", "NOISE_ON_STATE", "NOISE_ON_STATE_AND_CHI", "NOISE_PLACEMENTS",
    "EVENT_OK", "EVENT_OUTLIER", "EVENT_PARTIAL", "EVENT_LOST", "EVENT_NOT_VISIBLE", "EVENT_NAMES",
    "PipeView", "PipelineView", "observe_cylinder", "observe_pipeline", "silhouette_on_rows", "FULL",
    "PARTIAL", "NONE"]
