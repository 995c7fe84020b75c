"""The node-wise search's innermost loop, compiled: the first level of a geometric scan at which
a node's boundary condition holds on the sampled curve, then a bisection below it.

Along a ray through the unit point u_k of the level-1 curve the worst-case rate is the
polynomial a_k s^4 + b_k s^2 + c_k s in the radius s (`bounds.node.ray_coefficients`), so a
trial level r holds when every point's rate at s = sqrt(r) is below -strict r.  This module
evaluates that test for a whole scan and bisection in one call.  It is a search (floats; the
proof is `bounds.check`), written to give the numpy expressions' results bit for bit: the same
IEEE operations in the same order (no fast-math, so no fused multiply-add), and a NaN rate
fails the test as numpy's max would make it fail.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _holds(a: np.ndarray, b: np.ndarray, c: np.ndarray, step: int, radius: float, bound: float) -> bool:
    """Every `step`-th point's rate (a r^2 + b) r^2 + c r at r = radius is below bound."""
    r2 = radius * radius
    for k in range(0, a.size, step):
        if not (a[k] * r2 + b[k]) * r2 + c[k] * radius < bound:
            return False
    return True


@numba.njit(cache=True)
def smallest_holding(a: np.ndarray, b: np.ndarray, c: np.ndarray, levels: np.ndarray, coarse: int, screen: int,
                     strict: float, halvings: int) -> float:
    """The smallest level found, or NaN when no level of the scan holds.

    The scan tests each of `levels` on every `coarse`-th point (first on every screen-th of
    those: a level that fails there fails), and takes the first that holds; the bisection then
    halves the log-interval to the level below it `halvings` times on every point, keeping the
    end that holds."""
    first = -1
    for k in range(levels.size):
        bound = -strict * levels[k]
        radius = math.sqrt(levels[k])
        if _holds(a, b, c, coarse * screen, radius, bound) and _holds(a, b, c, coarse, radius, bound):
            first = k
            break
    if first < 0:
        return math.nan
    if first == 0:
        return levels[0]
    bad, good = levels[first - 1], levels[first]
    for _ in range(halvings):
        mid = math.sqrt(bad * good)
        if _holds(a, b, c, 1, math.sqrt(mid), -strict * mid):
            good = mid
        else:
            bad = mid
    return good
