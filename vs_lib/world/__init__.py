"""The world the vehicle flies in: the pipeline track resting on its terrain, and the wind models.
"""

from vs_lib.world.dryden import (FT, DRYDEN_REF_HEIGHT, DRYDEN_MIN_ALTITUDE, DRYDEN_MAX_ALTITUDE, MIN_AIRSPEED, DrydenWindParams, DrydenWind)
from vs_lib.world.pipeline import (MAX_SLOPE_DEG, MAX_TURN_DEG, MAX_DS, BELOW_PIPE_TOP, BELOW_GROUND, NEAREST_WINDOW, Segment, Pipeline)
from vs_lib.world.wind import (WindModel, NoWindParams, NoWind, ConstantWindParams, ConstantWind, GaussianGustParams, GaussianGust, FanJetParams, FanJet)
