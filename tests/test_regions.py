"""`verified.regions.sup_on_ellipse`: a rigorous upper bound of the terms of g_i over a proven
ellipse cut by a box, never below the sampled supremum (adversarial shapes included), tight
where the supremum is known in closed form, and below the box's own bound where the box's
corner is outside the ellipse."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flint import arb

from hkbproof.verified.regions import sup_on_ellipse


def _f(k: list[float], x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    return k[0] * np.abs(x1) + k[1] * np.abs(x2) + k[2] * x1**2 * np.abs(x2) + k[3] * np.abs(x2) ** 3


def _sampled_sup(k: list[float], q: tuple[float, float, float], level: float, p: float, v: float) -> float:
    """The largest value on the boundary of E ∩ B (E's curve inside B, B's edges inside E), where
    the supremum of a function growing along rays lies."""
    q11, q12, q22 = q
    l_chol = np.linalg.cholesky(np.linalg.inv(np.array([[q11, q12], [q12, q22]])))
    th = np.linspace(0.0, 2 * np.pi, 400_001)
    pts = math.sqrt(level) * (l_chol @ np.stack([np.cos(th), np.sin(th)]))
    inside = (np.abs(pts[0]) <= p) & (np.abs(pts[1]) <= v)
    vals = [_f(k, pts[0][inside], pts[1][inside])]
    t = np.linspace(-1.0, 1.0, 200_001)
    for x1, x2 in ((p * t, np.full_like(t, v)), (np.full_like(t, p), v * t)):
        ok = q11 * x1**2 + 2 * q12 * x1 * x2 + q22 * x2**2 <= level
        vals.append(_f(k, x1[ok], x2[ok]))
    return float(max(a.max() for a in vals if a.size))


@pytest.mark.parametrize("seed", range(12))
def test_the_bound_is_never_below_the_sampled_supremum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q11 = float(np.exp(rng.uniform(-4, 4)))
    rho = float(rng.choice([rng.uniform(-0.999, 0.999), 0.9999, -0.9999]))  # nearly degenerate shapes too
    q = (q11, rho * math.sqrt(q11), 1.0)
    level = float(np.exp(rng.uniform(-6, 6)))
    det = q[0] * q[2] - q[1] ** 2
    p_e, v_e = math.sqrt(level * q[2] / det), math.sqrt(level * q[0] / det)
    cut = rng.uniform(0.3, 1.2, 2) if seed % 2 else np.ones(2)  # odd seeds: a box that cuts the ellipse
    p, v = float(p_e * cut[0]), float(v_e * cut[1])
    k = [float(x) for x in rng.uniform(0.0, 3.0, 4) * (rng.random(4) < 0.8)]
    found = sup_on_ellipse(tuple(arb(x) for x in k), q, level, p, v)
    sampled = _sampled_sup(k, q, level, p, v)
    box = k[0] * p + k[1] * v + k[2] * p * p * v + k[3] * v**3
    assert found is not None and found >= sampled
    assert found <= 1.01 * sampled and found <= 1.01 * box  # tight: measured within 0.35 %


def test_the_closed_form_of_the_cubic_term_and_the_box_corner_outside() -> None:
    # max of x1^2 |x2| on x1^2/a^2 + x2^2/b^2 <= 1 is 2 a^2 b / (3 sqrt 3), at x1^2 = 2 a^2 / 3
    a, b = 3.0, 0.5
    found = sup_on_ellipse((arb(0), arb(0), arb(1), arb(0)), (1 / a**2, 0.0, 1 / b**2), 1.0, a, b)
    exact = 2 * a * a * b / (3 * math.sqrt(3))
    assert found is not None and exact <= found <= exact * 1.001
    assert found < 0.39 * a * a * b  # the box's corner gives a^2 b
    # a linear term reaches the box's bound (x2 = b on the ellipse) and no further than the rounding allows
    lin = sup_on_ellipse((arb(0), arb(2), arb(0), arb(0)), (1 / a**2, 0.0, 1 / b**2), 1.0, a, b)
    assert lin is not None and 2 * b <= lin <= 2 * b * (1 + 1e-12)


def test_negative_coefficients_are_refused() -> None:
    with pytest.raises(ValueError, match=">= 0"):
        sup_on_ellipse((arb(-1), arb(0), arb(0), arb(0)), (1.0, 0.0, 1.0), 1.0, 1.0, 1.0)
