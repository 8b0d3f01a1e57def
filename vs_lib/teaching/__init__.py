"""Exercises with feedback for the notebooks.
"""

from vs_lib.teaching.exercises import (NOT_ATTEMPTED, PASSED, FAILED, INSTRUCTOR_ENV, Feedback, Exercise, Wrong, REGISTRY, register, get, instructor_mode, answer, check, report, summary, session_feedback, IBVS_GAIN_SPEC, PHI_WIND_SPEC, TERRAIN_SPEC, instructor_check)
