"""Suprema over a proven ellipse, not its box: where a proof bounds a node's state by an ellipse
E = {x : x^T Q x <= level} and a box B = [-p, p] x [-v, v] (B may cut E: a velocity strip), a
bound on the node's g_i over E and B is smaller than over B alone (the corner (p, v) where every
term peaks at once is not in E).

`sup_on_ellipse` bounds f(x) = k1 |x1| + k2 |x2| + k3 x1^2 |x2| + k4 |x2|^3 (k >= 0, the form of
every term of `quad.splits`' g_i) from above over E intersected with B, rigorously:

* f(-x) = f(x), E = -E and B = -B, so the half x2 >= 0 is enough; the half box is cut into a
  grid of cells sharing their float edges (their union is the half box exactly);
* a cell is dropped only when x^T Q x > level on all of it (outward-rounded interval arithmetic,
  `verified.rounded`), so the kept cells cover the half of E inside B;
* the bound is the largest upper end of f over the kept cells (the same arithmetic, the k as arb
  balls rounded outward).

The cells overestimate by about one cell's growth of f (GRID: under 1 % here); the box's bound
is the fallback of the caller (`min` of the two is still a bound)."""

from __future__ import annotations

import numpy as np
from flint import arb

from hkbproof.verified.rounded import Rounded, certainly_above, certainly_below, quietly, square

GRID = (64, 32)  # the first cells across x1 in [-p, p] and x2 in [0, v]
SPLIT = 4  # each surviving cell is cut into SPLIT x SPLIT at every refinement
ROUNDS = 6  # refinements
MAX_CELLS = 100_000  # no refinement beyond this many cells (the bound so far is kept: it is a bound)


def _cells(e1: np.ndarray, e2: np.ndarray) -> tuple[np.ndarray, ...]:
    """(lo1, hi1, lo2, hi2) of the grid on the float edges e1 x e2, flattened."""
    lo1, lo2 = np.meshgrid(e1[:-1], e2[:-1], indexing="ij")
    hi1, hi2 = np.meshgrid(e1[1:], e2[1:], indexing="ij")
    return lo1.ravel(), hi1.ravel(), lo2.ravel(), hi2.ravel()


def _split(cells: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Each cell cut into SPLIT x SPLIT on edges that the neighbouring sub-cells share (the first
    and last edge are the cell's own, so the sub-cells' union is the cell)."""
    t = np.linspace(0.0, 1.0, SPLIT + 1)
    lo1, hi1, lo2, hi2 = cells
    e1 = lo1[:, None] + (hi1 - lo1)[:, None] * t[None]
    e2 = lo2[:, None] + (hi2 - lo2)[:, None] * t[None]
    e1[:, 0], e1[:, -1], e2[:, 0], e2[:, -1] = lo1, hi1, lo2, hi2
    a1 = np.repeat(e1[:, :-1], SPLIT, axis=1).ravel(), np.repeat(e1[:, 1:], SPLIT, axis=1).ravel()
    a2 = np.tile(e2[:, :-1], (1, SPLIT)).ravel(), np.tile(e2[:, 1:], (1, SPLIT)).ravel()
    return a1[0], a1[1], a2[0], a2[1]


def sup_on_ellipse(coef: tuple[arb, arb, arb, arb], q: tuple[float, float, float], level: float,
                   p: float, v: float) -> float | None:
    """An upper bound of sup over {x^T Q x <= level} within [-p, p] x [-v, v] of k1 |x1| + k2 |x2|
    + k3 x1^2 |x2| + k4 |x2|^3 (coef = (k1, k2, k3, k4), each >= 0; module docstring), or None
    when no cell is left or the arithmetic overflows (the caller keeps the box's bound).

    Refined where the maximum can be: after each pass the cells whose upper end lies below a
    lower end of f at a point of the region (a cell's midpoint, inside the ellipse for certain)
    are dropped, and the rest cut finer.  The cell that holds a maximiser is never dropped, so
    the answer, the largest upper end over the last cells, stays a bound."""
    if not (p > 0 and v > 0 and level > 0):
        return None
    if not all(bool(k >= 0) for k in coef):
        raise ValueError("sup_on_ellipse: the coefficients must be >= 0")
    k1, k2, k3, k4 = (Rounded.of(k) for k in coef)
    q11, q12x2, q22 = Rounded.of(float(q[0])), Rounded.of(2.0 * float(q[1])), Rounded.of(float(q[2]))
    cells = _cells(np.linspace(-p, p, GRID[0] + 1), np.linspace(0.0, v, GRID[1] + 1))
    best = -np.inf
    for rnd in range(ROUNDS + 1):
        x1, x2 = Rounded.between(cells[0], cells[1]), Rounded.between(cells[2], cells[3])
        with quietly():
            keep = ~certainly_above(q11 * square(x1) + q12x2 * x1 * x2 + q22 * square(x2), float(level))
            f = k1 * abs(x1) + k2 * x2 + k3 * square(x1) * x2 + k4 * square(x2) * x2
        hi = f.hi[keep]
        if hi.size == 0 or not np.all(np.isfinite(hi)):
            return None
        best = float(hi.max())
        cells = tuple(c[keep] for c in cells)
        if rnd == ROUNDS:
            break
        # a lower end of f at the cells' midpoints that lie in the ellipse for certain: a value f takes
        # on the region, so a cell whose upper end is below it cannot hold the supremum
        mid = Rounded.of(x1.midpoint()[keep]), Rounded.of(x2.midpoint()[keep])  # points of the cells, so of B
        with quietly():
            inside = certainly_below(q11 * square(mid[0]) + q12x2 * mid[0] * mid[1] + q22 * square(mid[1]),
                                     float(level))
            at = (k1 * abs(mid[0]) + k2 * mid[1] + k3 * square(mid[0]) * mid[1] + k4 * square(mid[1]) * mid[1]).lo
        floor = float(at[inside].max()) if inside.any() else -np.inf
        alive = hi >= floor
        if int(alive.sum()) * SPLIT**2 > MAX_CELLS:
            break
        cells = _split(tuple(c[alive] for c in cells))
    return best
