"""The shared checks of vs_lib/validation.py: what they accept, what they refuse, and what they say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vs_lib import validation as check

BAD_REALS = [math.nan, math.inf, -math.inf, "1.5", b"1", None, [1.0], np.array([1.0]), object(), 10**400]


# ------------------------------------------------------------------ interval
@pytest.mark.parametrize("kw, text", [
    (dict(), "(-inf, inf)"),
    (dict(low=0.0), "[0, inf)"),
    (dict(low=0.0, low_open=True), "(0, inf)"),
    (dict(low=0.0, high=1.0), "[0, 1]"),
    (dict(low=0.0, high=1.0, high_open=True), "[0, 1)"),
    (dict(high=2.5), "(-inf, 2.5]"),
    (dict(low=-math.inf, high=math.inf, low_open=True, high_open=True), "(-inf, inf)"),
])
def test_interval_prints_closed_and_open_ends(kw, text):
    assert check.interval(**kw) == text


def test_qualified_name_drops_an_empty_owner():
    assert check.qualified("QuadrotorParams", "mass") == "QuadrotorParams.mass"
    assert check.qualified("", "ts") == "ts"


# ------------------------------------------------------------------ real
@pytest.mark.parametrize("value", [0.0, 1.0, 0.5, 1, True, np.float32(0.25), np.int64(1), np.array(0.75)])
def test_real_accepts_numbers_in_a_closed_range_including_the_bounds(value):
    v = check.real("Owner", "x", value, low=0.0, high=1.0)
    assert type(v) is float and v == float(value)


@pytest.mark.parametrize("value, kw", [
    (0.0, dict(low=0.0, low_open=True)),
    (1.0, dict(high=1.0, high_open=True)),
    (-1e-12, dict(low=0.0)),
    (1.0 + 1e-12, dict(high=1.0)),
])
def test_real_rejects_open_bounds_and_values_outside(value, kw):
    with pytest.raises(ValueError, match=r"^Owner\.x must be a finite number in "):
        check.real("Owner", "x", value, **kw)


@pytest.mark.parametrize("value", BAD_REALS)
def test_real_rejects_nan_inf_text_and_non_numbers(value):
    with pytest.raises(ValueError, match=r"Owner\.x must be a finite number in \(-inf, inf\), got "):
        check.real("Owner", "x", value)


def test_real_message_names_owner_parameter_range_unit_and_value():
    with pytest.raises(ValueError) as err:
        check.real("QuadrotorParams", "mass", -1.5, low=0.0, low_open=True, unit="kg")
    assert str(err.value) == "QuadrotorParams.mass must be a finite number in (0, inf) kg, got -1.5"
    with pytest.raises(ValueError) as err:
        check.real("Pipeline", "ds", 2.0, low=0.0, low_open=True, high=1.0, unit="m", what="a finite sample spacing")
    assert str(err.value) == "Pipeline.ds must be a finite sample spacing in (0, 1] m, got 2.0"


def test_real_types_narrows_what_counts_as_a_number():
    assert check.real("O", "x", np.float32(2.0), types=check.REAL_NUMBER_TYPES) == 2.0
    assert check.real("O", "x", True, types=(int, float)) == 1.0
    for value in (np.array(2.0), np.float32(2.0)):
        with pytest.raises(ValueError, match=r"O\.x must be a finite number in \(-inf, inf\), got "):
            check.real("O", "x", value, types=(int, float))


def test_positive_nonnegative_and_probability_ranges():
    assert check.positive("O", "x", 1e-300) == 1e-300
    assert check.nonnegative("O", "x", 0) == 0.0
    assert check.probability("O", "p", 0) == 0.0 and check.probability("O", "p", 1) == 1.0
    with pytest.raises(ValueError, match=r"^O\.x must be a finite number in \(0, inf\) s, got 0\.0$"):
        check.positive("O", "x", 0.0, unit="s")
    with pytest.raises(ValueError, match=r"^O\.x must be a finite number in \[0, inf\) m, got -0\.1$"):
        check.nonnegative("O", "x", -0.1, unit="m")
    with pytest.raises(ValueError, match=r"^O\.x must be a finite number in \[0, inf\), got inf$"):
        check.nonnegative("O", "x", math.inf)
    for p in (-0.01, 1.01, math.nan):
        with pytest.raises(ValueError, match=rf"^O\.p must be a probability in \[0, 1\], got {p!r}$"):
            check.probability("O", "p", p)


# ------------------------------------------------------------------ integer
def test_integer_accepts_python_and_numpy_integers_within_closed_bounds():
    assert check.integer("O", "n", 0, low=0, high=3) == 0
    assert check.integer("O", "n", np.int32(3), low=0, high=3) == 3
    assert type(check.integer("O", "n", np.int64(2))) is int


@pytest.mark.parametrize("value", [-1, 4, 2.0, True, np.bool_(True), "2", None, math.nan])
def test_integer_rejects_out_of_range_floats_bools_and_text(value):
    with pytest.raises(ValueError, match=r"^O\.n must be an integer in \[0, 3\] px, got "):
        check.integer("O", "n", value, low=0, high=3, unit="px")


def test_integer_without_an_upper_bound_says_so():
    with pytest.raises(ValueError, match=r"^O\.seed must be an integer in \[0, inf\), got -1$"):
        check.integer("O", "seed", -1, low=0)


# ------------------------------------------------------------------ vector
@pytest.mark.parametrize("value", [(1, 2, 3), [1.0, 2.0, 3.0], np.array([1.0, 2.0, 3.0])])
def test_vector_returns_a_tuple_of_floats(value):
    v = check.vector("O", "v", value)
    assert v == (1.0, 2.0, 3.0) and all(type(x) is float for x in v)


def test_vector_checks_every_element_against_the_range_and_names_it():
    assert check.vector("O", "k", (0.0, 0.5, 0.999), low=0.0, high=1.0, high_open=True) == (0.0, 0.5, 0.999)
    with pytest.raises(ValueError, match=r"^O\.k\[1\] must be a finite number in \[0, 1\) 1/s, got 1\.0$"):
        check.vector("O", "k", (0.0, 1.0, 0.5), low=0.0, high=1.0, high_open=True, unit="1/s")
    with pytest.raises(ValueError, match=r"^O\.k\[2\] must be a finite number in \(-inf, inf\), got nan$"):
        check.vector("O", "k", (0.0, 1.0, math.nan))


@pytest.mark.parametrize("value", [(1.0, 2.0), (1.0, 2.0, 3.0, 4.0), 3.0, None, np.zeros((3, 1)), "abc"])
def test_vector_rejects_wrong_lengths_and_shapes(value):
    with pytest.raises(ValueError, match=r"^O\.v"):
        check.vector("O", "v", value, unit="m/s")


def test_vector_length_message_states_the_length_and_unit():
    with pytest.raises(ValueError, match=r"^O\.v must be a sequence of 4 numbers in m/s, got \(1\.0, 2\.0\)$"):
        check.vector("O", "v", (1.0, 2.0), n=4, unit="m/s")


# ------------------------------------------------------------------ arrays
def test_finite_array_returns_a_float_array_of_the_shape():
    a = check.finite_array("", "R", np.eye(3, dtype=int), (3, 3), what="a rotation matrix")
    assert a.dtype == float and a.shape == (3, 3) and np.array_equal(a, np.eye(3))
    b = np.zeros(3)
    assert check.finite_array("", "p", b, (3,)) is b                      # no copy of a float array


def test_finite_array_rejects_wrong_shapes_non_finite_entries_and_garbage():
    with pytest.raises(ValueError, match=r"^p_WB must be a body position in m of shape \(3,\), got shape \(2,\)$"):
        check.finite_array("", "p_WB", [0.0, 0.0], (3,), what="a body position in m")
    with pytest.raises(ValueError, match=r"^O\.p must be an array of shape \(3,\) with finite entries, "
                                         r"got \[0\.0, nan, 0\.0\]$"):
        check.finite_array("O", "p", [0.0, math.nan, 0.0], (3,))
    with pytest.raises(ValueError, match=r"^O\.p must be an array of shape \(3,\), got "):
        check.finite_array("O", "p", ["a", "b", "c"], (3,))
    with pytest.raises(ValueError, match=r"with finite entries, got \[inf, 0\.0\]"):
        check.finite_array("O", "p", [math.inf, 0.0], (2,))


def test_diagonal_accepts_zero_unless_definite():
    d = check.diagonal("O", "phi", (0.0, 1.0), 2)
    assert d.dtype == float and np.array_equal(d, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"^O\.phi must be finite and > 0 \(a positive definite diagonal\), "
                                         r"got \[0\.0, 1\.0\]$"):
        check.diagonal("O", "phi", (0.0, 1.0), 2, definite=True)


@pytest.mark.parametrize("value", [(-0.1, 1.0), (math.nan, 1.0), (math.inf, 1.0)])
def test_diagonal_rejects_negative_and_non_finite_entries(value):
    with pytest.raises(ValueError, match=r"^O\.q must be finite and >= 0 \(a positive semi-definite diagonal\), got "):
        check.diagonal("O", "q", value, 2)


def test_diagonal_names_the_count_on_a_wrong_shape():
    with pytest.raises(ValueError, match=r"^O\.psi must be 3 diagonal weights, got shape \(2,\)$"):
        check.diagonal("O", "psi", (1.0, 1.0), 3, what="diagonal weights")
    with pytest.raises(ValueError, match=r"^O\.R0 must be 5 diagonal entries, got shape \(5, 5\)$"):
        check.diagonal("O", "R0", np.eye(5), 5)


def test_psd_matrix_accepts_semidefinite_and_definite_matrices():
    M = np.diag([1.0, 0.0, 2.0])
    assert np.array_equal(check.psd_matrix("", "S", M, 3), M)
    assert np.array_equal(check.psd_matrix("", "S", np.eye(3), 3, definite=True), np.eye(3))


def test_psd_matrix_rejects_shape_non_finite_asymmetry_and_negative_eigenvalues():
    with pytest.raises(ValueError, match=r"^S must be a symmetric matrix of shape \(3, 3\), got shape \(2, 2\)$"):
        check.psd_matrix("", "S", np.eye(2), 3)
    with pytest.raises(ValueError, match=r"^S must be a symmetric matrix of shape \(2, 2\) with finite entries"):
        check.psd_matrix("", "S", [[1.0, math.nan], [math.nan, 1.0]], 2)
    with pytest.raises(ValueError, match=r"^S_k must be symmetric, got \[\[1\.0, 1\.0\], \[0\.0, 1\.0\]\]$"):
        check.psd_matrix("", "S_k", np.triu(np.ones((2, 2))), 2)
    with pytest.raises(ValueError, match=r"^S must be positive semi-definite, smallest eigenvalue in \[0, inf\), "
                                         r"got -1$"):
        check.psd_matrix("", "S", np.diag([1.0, -1.0]), 2)
    with pytest.raises(ValueError, match=r"^P must be positive definite, smallest eigenvalue in \(0, inf\), got 0$"):
        check.psd_matrix("", "P", np.diag([1.0, 0.0]), 2, definite=True)


# ------------------------------------------------------------------ generator
def test_generator_passes_a_generator_and_refuses_seeds_with_a_type_error():
    rng = np.random.default_rng(0)
    assert check.generator("Wind.reset", "rng", rng) is rng
    for bad in (42, None, np.random.RandomState(0)):
        with pytest.raises(TypeError, match=r"^Wind\.reset\.rng must be a numpy\.random\.Generator "
                                            r"\(e\.g\. numpy\.random\.default_rng\(seed\)\), got "):
            check.generator("Wind.reset", "rng", bad)
