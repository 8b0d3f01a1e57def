"""Bad values are refused where they enter, with a message naming the parameter, the range and the value."""

from __future__ import annotations

import math

import pytest

from vs_lib import sim
from vs_lib.controllers import OcpOptions, VMPCParams
from vs_lib.sim import scenarios
from vs_lib.widgets.studio import StudioConfig


@pytest.mark.parametrize("seed", [1.7, -1, True, "3", None])
def test_run_takes_a_non_negative_integer_seed(seed):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, inf\), got " + repr(seed).replace(".", r"\.")):
        sim.run(scenarios.paper_sim(), "ibvs", seed=seed)


@pytest.mark.parametrize("w_max", [(math.nan, 1.5, 1.0), (1.5, math.inf, 1.0), (1.5, 1.5, 0.0), (1.5, 1.5)])
def test_vmpc_rate_bounds_must_be_finite_and_positive(w_max):
    with pytest.raises(ValueError, match=r"VMPCParams\.w_max"):
        VMPCParams(w_max=w_max)


@pytest.mark.parametrize("field,value", [("ipopt_tol", math.nan), ("ipopt_tol", 0.0), ("ipopt_tol", math.inf),
                                         ("ipopt_max_iter", 0), ("ipopt_max_iter", 2.5)])
def test_ipopt_options_must_be_finite_and_in_range(field, value):
    with pytest.raises(ValueError, match=rf"OcpOptions\.{field} must be .* got {value}"):
        OcpOptions(**{field: value})


@pytest.mark.parametrize("field", ["scenario", "vmpc", "eskf"])
def test_studio_config_checks_its_field_types(field):
    with pytest.raises(ValueError, match=rf"StudioConfig\.{field} must be a \w+, got str"):
        StudioConfig(**{field: "x"})


def test_valid_values_still_pass():
    assert VMPCParams(w_max=(2.0, 2.0, 1.0)).w_max == (2.0, 2.0, 1.0)
    assert OcpOptions(ipopt_tol=1e-6, ipopt_max_iter=50).ipopt_max_iter == 50
    assert StudioConfig().vmpc == VMPCParams()
