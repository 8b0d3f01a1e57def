"""The world the vehicle flies in: the pipeline track resting on its terrain, and the wind models.
"""

from __future__ import annotations

from vs_lib.world.pipeline import Segment, Pipeline, BELOW_PIPE_TOP, BELOW_GROUND
from vs_lib.world.wind import (WindModel, NoWindParams, NoWind, ConstantWindParams, ConstantWind,
    GaussianGustParams, GaussianGust, FanJetParams, FanJet)
from vs_lib.world.dryden import DrydenWindParams, DrydenWind

__all__ = ["Segment", "Pipeline", "BELOW_PIPE_TOP", "BELOW_GROUND", "WindModel", "NoWindParams", "NoWind",
    "ConstantWindParams", "ConstantWind", "GaussianGustParams", "GaussianGust", "FanJetParams", "FanJet",
    "DrydenWindParams", "DrydenWind"]
