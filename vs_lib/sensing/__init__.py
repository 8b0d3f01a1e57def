"""What the vehicle senses: the state and camera sensors, the exact pipe silhouette, the image renderer and the line detector.
"""

from vs_lib.sensing.detector import (LEFT, RIGHT, CENTER, FRONT, NO_PIPE, FEW_INLIERS, NOT_PARALLEL, BAD_WIDTH, MIN_SAMPLE_SEPARATION, STRIP_PX, STRIP_GAP_PX, MAX_BAND_HALF_ROWS, DetectorParams, Detection, detect)
from vs_lib.sensing.renderer import (TEXTURE_SIZE, TEXELS_PER_SCALE, COARSE_OCTAVE_WEIGHT, SKY_LEVEL, WINDOW_BACK_D, WINDOW_AHEAD_D, WINDOW_BASE_M, WINDOW_PER_HEIGHT, MERGE_ANGLE, NEAR_DEPTH, HORIZONTAL, VERTICAL, LOST_PREVIOUS, LOST_BLACK, MAX_BLUR_PX, UNIT_TOL, RenderParams, render)
from vs_lib.sensing.sensors import (StateSensorParams, StateMeasurement, NOISE_ON_STATE, NOISE_ON_STATE_AND_CHI, NOISE_PLACEMENTS, MeasurementNoise, StateSensor, CameraSensorParams, EVENT_OK, EVENT_OUTLIER, EVENT_PARTIAL, EVENT_LOST, EVENT_NOT_VISIBLE, EVENT_NAMES, ImageMeasurement, CameraSensor)
from vs_lib.sensing.silhouette import (MIN_EDGE_SLOPE, PipeView, observe_cylinder, FULL, PARTIAL, NONE, PipelineView, silhouette_on_rows, observe_pipeline)
