"""`verified.intervals.maximise` and `uncovered` for many problems over one domain at once: the
cells of all problems are one array, each tagged with its problem (`owner`), so that a bound
evaluated in outward-rounded numpy (`verified.rounded`) takes one pass per depth for all of
them instead of one per problem.  Every decision is the single version's, made per problem:
the same cells are split, pruned and counted against the same limits, so each problem's result
is the one `maximise` or `uncovered` would return for it alone (the bounds are elementwise)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hkbproof import progress
from hkbproof.verified.intervals import Cells, CoverResult, MaxResult

Bound = Callable[[Cells, np.ndarray], np.ndarray]  # (cells, owner) -> one value per cell


def _tile(cells: Cells, k: int) -> tuple[Cells, np.ndarray]:
    """k copies of the domain's cells, problem by problem, and their owners."""
    n = len(cells)
    return Cells(lo=np.tile(cells.lo, (k, 1)), hi=np.tile(cells.hi, (k, 1))), np.repeat(np.arange(k), n)


def _next(cells: Cells, owner: np.ndarray, done: list[object | None]) -> tuple[Cells, np.ndarray] | None:
    """The cells of the problems not done yet, split (`Cells.split`: children corner by corner,
    the owners along); None when every problem is done."""
    going = np.array([r is None for r in done])
    if not going.any():
        return None
    mask = going[owner]
    return cells.select(mask).split(), np.tile(owner[mask], 2 ** cells.lo.shape[1])


def maximise_many(domain: Cells, k: int, upper_of: Bound, centre_value: Bound, *, tol: np.ndarray,
                  max_depth: int = 12, max_cells: int = 100_000) -> list[MaxResult]:
    """`maximise` of k problems over the same domain (tol per problem)."""
    cells, owner = _tile(domain, k)
    best, pruned = np.full(k, -np.inf), np.full(k, -np.inf)
    used = np.zeros(k, dtype=int)
    out: list[MaxResult | None] = [None] * k
    children = 2 ** domain.lo.shape[1]
    for depth in range(max_depth + 1):
        progress.step("interval bounds of maxima: depth", depth, max_depth, detail=f"{len(cells)} cells, {k} maxima")
        used += np.bincount(owner, minlength=k)
        ups = np.asarray(upper_of(cells, owner), dtype=float)
        np.maximum.at(best, owner, np.asarray(centre_value(cells, owner), dtype=float))
        keep = ups > best[owner] + tol[owner]
        np.maximum.at(pruned, owner[~keep], ups[~keep])
        cells, owner, ups = cells.select(keep), owner[keep], ups[keep]
        left = np.bincount(owner, minlength=k)
        top = np.full(k, -np.inf)
        np.maximum.at(top, owner, ups)
        stop = (used + children * left > max_cells) | (depth == max_depth)
        for j in range(k):
            if out[j] is not None:
                continue
            if left[j] == 0:
                out[j] = MaxResult(upper=float(pruned[j]), lower=float(best[j]), cells=int(used[j]), converged=True)
            elif stop[j]:
                out[j] = MaxResult(upper=float(max(pruned[j], top[j])), lower=float(best[j]), cells=int(used[j]),
                                   converged=False)
        if (step := _next(cells, owner, list(out))) is None:
            break
        cells, owner = step
    return [r for r in out if r is not None]


def cover_many(domain: Cells, k: int, check: Bound, *, max_depth: int = 10,
               max_cells: int = 200_000) -> list[CoverResult]:
    """`cover` of k properties over the same domain: `check(cells, owner)` True only where the
    owner's property is proven on the whole cell."""
    cells, owner = _tile(domain, k)
    used = np.zeros(k, dtype=int)
    out: list[CoverResult | None] = [None] * k
    children = 2 ** domain.lo.shape[1]
    for depth in range(max_depth + 1):
        progress.step("interval covers: depth", depth, max_depth, detail=f"{len(cells)} cells, {k} properties")
        used += np.bincount(owner, minlength=k)
        ok = np.asarray(check(cells, owner), dtype=bool)
        cells, owner = cells.select(~ok), owner[~ok]
        left = np.bincount(owner, minlength=k)
        stop = (used + children * left > max_cells) | (depth == max_depth)
        for j in range(k):
            if out[j] is not None:
                continue
            if left[j] == 0:
                out[j] = CoverResult(ok=True, cells=int(used[j]), depth=depth)
            elif stop[j]:
                first = int(np.flatnonzero(owner == j)[0])
                out[j] = CoverResult(ok=False, cells=int(used[j]), depth=depth,
                                     failed=(tuple(cells.lo[first].tolist()), tuple(cells.hi[first].tolist())))
        if (step := _next(cells, owner, list(out))) is None:
            break
        cells, owner = step
    return [r for r in out if r is not None]
