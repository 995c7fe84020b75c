"""The interval primitives that are not exercised through a whole check elsewhere."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from hkbproof.verified.intervals import SUM_BALL_TERMS, weighted_square_sum


@pytest.mark.parametrize("n", [7, SUM_BALL_TERMS + 1, 40_000])
def test_weighted_square_sum_bounds_the_exact_sum_from_above(n: int) -> None:
    """Against exact rational arithmetic, on both paths (arb up to SUM_BALL_TERMS terms,
    floats with a proven margin beyond), with zeros, subnormals and values that would
    underflow when squared; the bound is tight to a few units in the last place."""
    rng = np.random.default_rng(n)
    w = rng.integers(1, 40, n).astype(float)
    v = rng.uniform(0.0, 60.0, n) * rng.choice([1.0, -1.0], n)
    v[:4] = [0.0, 5e-324, 1e-200, -1e-160]
    exact = sum(Fraction(a) * Fraction(b) ** 2 for a, b in zip(w, v, strict=True))
    top = Fraction(float(weighted_square_sum(w, v).upper()))
    assert top >= exact
    assert float((top - exact) / exact) < 1e-13


def test_weighted_square_sum_of_a_non_finite_value_bounds_nothing() -> None:
    v = np.ones(SUM_BALL_TERMS + 5)
    v[3] = np.nan
    assert not bool(weighted_square_sum(np.ones(v.size), v) < 1e300)
    with pytest.raises(ValueError, match="weights"):
        weighted_square_sum(-np.ones(3), np.ones(3))


def test_positive_definiteness_is_not_claimed_where_the_factorisation_could_underflow():
    """The backward-error theorem assumes no underflow: entries whose products fall below the
    normal range (1e-160 x 1e-160) are refused, not proven (the audit's open row)."""
    from hkbproof.verified.intervals import prove_positive_definite

    assert prove_positive_definite(np.eye(3))
    assert not prove_positive_definite(1e-160 * np.eye(3))
    assert not prove_positive_definite(np.array([[1.0, 1e-200], [1e-200, 1.0]]))
