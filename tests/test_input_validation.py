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


def _eskf_args():
    import numpy as np

    from vs_lib.estimation.eskf import NX_BAR, NY
    rng = np.random.default_rng(0)
    M = rng.normal(size=(NX_BAR, NX_BAR))
    return dict(x_hat=np.zeros(NX_BAR), P=M @ M.T + np.eye(NX_BAR), y=np.zeros(NY), u=np.zeros(4),
                A=np.eye(NX_BAR), B=np.zeros((NX_BAR, 4)), c=np.zeros(NX_BAR), R=0.01 * np.eye(NY),
                Q1=1e-4 * np.eye(NX_BAR), Q2=1e-4 * np.eye(NX_BAR), alpha=0.1)


@pytest.mark.parametrize("name,bad,message", [
    ("y", [math.nan, 0, 0, 0, 0], r"eskf_step\.y must be an array of shape \(5,\) with finite entries"),
    ("u", [0, 0, math.inf, 0], r"eskf_step\.u must be an array of shape \(4,\) with finite entries"),
    ("A", "eye3", r"eskf_step\.A must be an array of shape \(10, 10\), got shape \(3, 3\)"),
    ("Q1", "nan", r"eskf_step\.Q1 must be a symmetric matrix of shape \(10, 10\) with finite entries"),
    ("alpha", -1.0, r"eskf_step\.alpha must be a finite number in \[0, inf\), got -1\.0"),
    ("alpha", math.nan, r"eskf_step\.alpha must be a finite number in \[0, inf\), got nan"),
    ("R", "negative", r"eskf_step\.R must be positive definite"),
    ("P", "asymmetric", r"eskf_step\.P must be symmetric"),
])
def test_eskf_step_refuses_bad_arguments_by_name(name, bad, message):
    import numpy as np

    from vs_lib.estimation.eskf import eskf_step
    args = _eskf_args()
    if isinstance(bad, str):
        bad = {"eye3": np.eye(3), "nan": np.full((10, 10), np.nan), "negative": -0.01 * np.eye(5),
               "asymmetric": args["P"] + np.triu(np.ones((10, 10)), 1)}[bad]
    args[name] = bad
    with pytest.raises(ValueError, match=message):
        eskf_step(**args)


def test_eskf_step_and_the_filter_give_the_same_step():
    """The stateful filter steps with the unchecked core; on valid input both are the same arithmetic."""
    import numpy as np

    from vs_lib.estimation.eskf import _eskf_step, eskf_step
    args = _eskf_args()
    for a, b in zip(eskf_step(**args), _eskf_step(**args)):
        np.testing.assert_array_equal(a, b)
