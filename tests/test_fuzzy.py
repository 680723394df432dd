"""Fuzzy basis: a partition of unity everywhere (also far outside the universe), and eq. 25/26 values."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.errors import ParameterError
from controllers.fuzzy import FuzzyBasis

BASES = {"paper": FuzzyBasis.paper(), "corrected": FuzzyBasis.corrected(s_ref=0.1)}
# Any finite double, so "far outside" includes 1e300 m; plus the values near the universe.
anyfloat = st.floats(allow_nan=False, allow_infinity=False)
vectors = st.lists(anyfloat, min_size=1, max_size=6)


@pytest.mark.parametrize("mode", BASES)
@settings(max_examples=200, deadline=None)
@given(x=vectors, data=st.data())
def test_state_basis_is_partition_of_unity(mode, x, data):
    v = data.draw(st.lists(anyfloat, min_size=len(x), max_size=len(x)))
    xi = BASES[mode].xi(np.array(x), np.array(v))
    assert xi.shape == (len(x), 25)
    assert np.all(np.isfinite(xi)) and np.all(xi >= 0.0)
    # Sum of 25 terms each in [0, 1]: rounding of the division is a few ulp.
    np.testing.assert_allclose(xi.sum(axis=1), 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", BASES)
@settings(max_examples=200, deadline=None)
@given(s=vectors)
def test_s_basis_is_partition_of_unity(mode, s):
    phi = BASES[mode].phi(np.array(s))
    assert phi.shape == (len(s), 3)
    assert np.all(np.isfinite(phi)) and np.all(phi >= 0.0)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, rtol=0, atol=1e-12)


def _direct_eq16(x, v, centres, width):
    """eq. 16 written out literally (double loop over the 25 rules), for inputs inside the universe."""
    num = np.array(
        [
            math.exp(-(((x - ci) / width) ** 2)) * math.exp(-(((v - cj) / width) ** 2))
            for ci in centres
            for cj in centres
        ]
    )
    return num / num.sum()


@pytest.mark.parametrize("x, v", [(0.0, 0.0), (0.1, -0.3), (-0.5, 0.6), (0.2, 0.63)])
def test_paper_state_basis_matches_literal_eq16(x, v):
    b = FuzzyBasis.paper()
    ref = _direct_eq16(x, v, b.centres, b.width)
    # Same formula, evaluated via the log-domain normalisation: agreement to rounding.
    np.testing.assert_allclose(b.xi(np.array([x]), np.array([v]))[0], ref, rtol=1e-12, atol=1e-15)


def test_paper_s_sets_as_printed():
    """eq. 26 evaluated by hand: the paper's P-set 1/(1+exp(5(s-3))) is ~1 for s < 3 (afsmc.md 2.2)."""
    b = FuzzyBasis.paper()
    for s in (-5.0, 0.0, 5.0):
        mu = np.array(
            [1 / (1 + math.exp(5 * (s + 3))), math.exp(-s * s), 1 / (1 + math.exp(5 * (s - 3)))]
        )
        np.testing.assert_allclose(b.phi(np.array([s]))[0], mu / mu.sum(), rtol=1e-12, atol=1e-15)
    # The lopsidedness itself: at s = -5 both N and the "positive" set fire equally.
    np.testing.assert_allclose(b.phi(np.array([-5.0]))[0], [0.5, 0.0, 0.5], atol=1e-4)


def test_corrected_s_sets_are_odd_symmetric():
    """Increasing P-set: phi_P(s) = phi_N(-s), so theta_h = [-eta, 0, eta] gives an odd h(s)."""
    b = FuzzyBasis.corrected(s_ref=0.1)
    s = np.linspace(-2.0, 2.0, 401)
    phi, phi_m = b.phi(s), b.phi(-s)
    np.testing.assert_allclose(phi[:, 2], phi_m[:, 0], atol=1e-15)
    assert np.all(np.sign(phi[:, 2] - phi[:, 0]) == np.sign(s))


def test_corrected_inputs_saturate_outside_universe():
    """Clipped scaling: beyond x_range the basis equals the one at the edge (outer set saturates)."""
    b = FuzzyBasis.corrected(x_center=1.35, x_range=0.1, v_range=0.4)
    edge = b.xi(np.array([1.46]), np.array([0.41]))
    far = b.xi(np.array([9.0]), np.array([30.0]))
    np.testing.assert_array_equal(edge, far)


@pytest.mark.parametrize(
    "field, value",
    [("width", 0.0), ("x_scale", -1.0), ("s_scale", math.nan), ("v_scale", math.inf)],
)
def test_bad_basis_parameters_are_named(field, value):
    with pytest.raises(ParameterError, match=field):
        FuzzyBasis(**{field: value})
