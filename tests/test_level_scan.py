"""The compiled level scan of the node-wise search (`bounds.level_scan`) against the numpy
expressions it replaces: the same level, bit for bit, on random rate polynomials (scans where
nothing holds, where the first level holds, bisections, and NaN rates)."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.bounds.level_scan import smallest_holding
from hkbproof.bounds.node import COARSE, HALVINGS, LEVEL_STEP, SCREEN, STRICT

CASES = 60


def ray_rates(coef: tuple[np.ndarray, np.ndarray, np.ndarray], radius: np.ndarray) -> np.ndarray:
    """The rates (a r^2 + b) r^2 + c r at the radii (...,): (..., points), as numpy evaluated them."""
    a, b, c = coef
    r = np.asarray(radius, dtype=float)[..., None]
    r2 = r * r
    return (a * r2 + b) * r2 + c * r


def _reference(a: np.ndarray, b: np.ndarray, c: np.ndarray, levels: np.ndarray) -> float | None:
    """The scan as numpy writes it: every level on every COARSE-th point, the first that holds,
    then HALVINGS bisection steps on every point."""
    ok = np.flatnonzero(ray_rates((a[::COARSE], b[::COARSE], c[::COARSE]), np.sqrt(levels)).max(axis=1)
                        < -STRICT * levels)
    if ok.size == 0:
        return None
    k = int(ok[0])
    if k == 0:
        return float(levels[0])
    bad, good = levels[k - 1], levels[k]
    for _ in range(HALVINGS):
        mid = np.sqrt(bad * good)
        if ray_rates((a, b, c), np.sqrt(mid)).max() < -STRICT * mid:
            good = mid
        else:
            bad = mid
    return float(good)


def _case(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = 2048
    a = -rng.uniform(0.5, 2.0, n)  # dissipative at large radius
    b = rng.normal(0.0, 3.0, n)
    c = rng.uniform(0.0, 4.0, n) * rng.choice([0.0, 1.0, 10.0])
    if seed % 7 == 3:
        c[rng.integers(n)] = np.nan  # a NaN rate holds nowhere
    if seed % 11 == 5:
        a[rng.integers(n)] = 0.1  # one point's rate grows without end: no level holds
    levels = 10.0 ** rng.uniform(-8, 2) * LEVEL_STEP ** np.arange(int(rng.integers(1, 150)))
    return a, b, c, levels


@pytest.mark.parametrize("seed", range(CASES))
def test_the_compiled_scan_gives_the_numpy_level_bit_for_bit(seed: int) -> None:
    a, b, c, levels = _case(seed)
    want = _reference(a, b, c, levels)
    got = smallest_holding(a, b, c, levels, COARSE, SCREEN, STRICT, HALVINGS)
    assert (want is None and np.isnan(got)) or got == want


def test_the_cases_reach_every_branch() -> None:
    """Among the cases above: scans where nothing holds, where the first level holds, and bisections."""
    kinds = set()
    for seed in range(CASES):
        a, b, c, levels = _case(seed)
        want = _reference(a, b, c, levels)
        kinds.add("none" if want is None else "first" if want == levels[0] else "bisection")
    assert kinds == {"none", "first", "bisection"}
