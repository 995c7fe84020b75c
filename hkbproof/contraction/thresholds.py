"""The least verified contraction strength of one norm on one box (fsc): `certify_threshold`.

It finds the least c0 at which one weight makes mu(J(z, c0)) <= 0 at the corners of a cover
of the box (`contraction.norms`: inf: the optimal r directly; 2-norms: bisection on c, the LMI
feasibility being monotone in c by the shift s), checks it in interval arithmetic (arb) at
c0 (1 + CHECK_STEP) on every cell (`contraction.cells.verify_cells`), and refines the cells that fail or
bind.  By the shift every c > c0 then contracts with rate s (c - c0).  Only a c that passed
the interval check is ever reported.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof import progress
from hkbproof.contraction.cells import verify_cells
from hkbproof.contraction.norms import (
    CHECK_STEP,
    AffineJacobian,
    Norm,
    _hull,
    corner_features,
    features,
    least_c,
    measure_on_points,
)
from hkbproof.model.network import Box
from hkbproof.verified.intervals import Cells, half_box_cells


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Threshold:
    """The verified threshold of one norm on one box: every c > c_min contracts with rate
    shift (c - c_min) in the weight `weight` (the shift argument); `c_min` is None when the
    interval check never passed (then `c_candidate` is only the solver's proposal)."""

    norm: Norm
    c_min: float | None
    weight: Any
    c_candidate: float | None
    cells: int
    rounds: int
    cover: Cells | None
    solver_statuses: tuple[str, ...] = ()  # answers other than optimal, counted as infeasible ("status x n")

    @property
    def verified(self) -> bool:
        return self.c_min is not None


def _counted(statuses: list[str]) -> tuple[str, ...]:
    return tuple(f"{s} ×{statuses.count(s)}" for s in dict.fromkeys(statuses))


def sample_points(cells: Cells) -> np.ndarray:
    """Features at the 4 corners and the centre of each cell, (n_cells, 5, 3): attained values."""
    m = 0.5 * (cells.lo + cells.hi)
    pts = [m] + [np.where(np.array(c, dtype=bool), cells.hi, cells.lo) for c in np.ndindex(2, 2)]
    z = np.stack(pts, 1)
    return features(z[..., 0], z[..., 1])


def certify_threshold(norm: Norm, aj: AffineJacobian, box: Box, *, n0: int = 16, rounds: int = 20,
                      max_cells: int = 4000) -> Threshold:
    """The least verified c for `norm` (see the module docstring).  Each round solves on the
    corners of the cover and splits the cells whose relaxation is looser than what the cells
    actually attain (their worst corner measure above the largest measure at attained points);
    the final cover is checked in arb at c (1 + CHECK_STEP), failing cells split and re-solved."""
    s = aj.shift
    if s is None:
        raise ValueError("certify_threshold: the coupling must shift every eigenvalue alike (fsc)")
    cells = half_box_cells(box, n0)
    log: list[str] = []
    c_star: float | None = None
    w: Any = None
    for r in range(rounds):
        corners = corner_features(cells, aj)
        progress.step(f"contraction: the {norm} threshold, refining the cover", r + 1, rounds,
                      detail=f"{len(cells)} cells")
        c_star, w = least_c(norm, aj.at(0.0, _hull(np.concatenate(corners))), aj.Ac, rtol=1e-3, rejected=log,
                            guess=c_star)
        if c_star is None:
            return Threshold(norm=norm, c_min=None, weight=None, c_candidate=None, cells=len(cells), rounds=0,
                             cover=None, solver_statuses=_counted(log))
        relaxed = _relaxed(norm, w, aj, c_star, corners)  # (n, R)
        attained = _components(norm, w, aj.at(c_star, sample_points(cells))).max(axis=1)  # (n, R)
        scale = np.abs(relaxed.max(axis=0)) + s * c_star + 1e-12
        # a cell is suspect when, in some component, its relaxation is near the top (or above
        # what any cell attains) and looser than what the cell itself attains: such cells hold the
        # bound above the truth now or once the binding ones are cut
        near = (relaxed > attained.max(axis=0) + 1e-3 * scale) | (relaxed >= relaxed.max(axis=0) - 0.2 * scale)
        loose = relaxed - attained > 1e-3 * scale
        score = np.where(near & loose, relaxed - attained, -np.inf).max(axis=1)
        n_suspect = int(np.isfinite(score).sum())
        room = min((max_cells - len(cells)) // 3, max(n_suspect // 3, min(n_suspect, 8)))
        if n_suspect == 0 or room <= 0:
            break
        order = np.argsort(-score)[:room]
        pick = np.zeros(len(cells), dtype=bool)
        pick[order[np.isfinite(score[order])]] = True
        cells = _split(cells, pick)
    assert c_star is not None
    c_star, w = least_c(norm, aj.at(0.0, _hull(np.concatenate(corner_features(cells, aj)))), aj.Ac, rejected=log,
                        guess=c_star)
    if c_star is None:
        return Threshold(norm=norm, c_min=None, weight=None, c_candidate=None, cells=len(cells), rounds=0,
                         cover=None, solver_statuses=_counted(log))
    candidate = c_star
    for attempt in range(4):
        c_chk = c_star * (1 + CHECK_STEP) + 1e-9
        ok = verify_cells(norm, w, aj, cells, c_chk, 0.0)
        if ok.all():
            return Threshold(norm=norm, c_min=c_chk, weight=w, c_candidate=candidate, cells=len(cells),
                             rounds=attempt + 1, cover=cells, solver_statuses=_counted(log))
        cells = _split(cells, ~ok)
        c_star, w = least_c(norm, aj.at(0.0, _hull(np.concatenate(corner_features(cells, aj)))), aj.Ac, rejected=log,
                            guess=c_star)
        if c_star is None:
            break
    return Threshold(norm=norm, c_min=None, weight=None, c_candidate=candidate, cells=len(cells), rounds=4,
                     cover=None, solver_statuses=_counted(log))


def _relaxed(norm: Norm, weight: Any, aj: AffineJacobian, c: float, corners: list[np.ndarray]) -> np.ndarray:
    """Per cell, the max over its corner set of each `_components` (n, R); the cells with the same
    number of corners (8 or 32) in one evaluation."""
    sizes = np.array([len(f) for f in corners])
    out: np.ndarray | None = None
    for size in np.unique(sizes):
        idx = np.flatnonzero(sizes == size)
        vals = _components(norm, weight, aj.at(c, np.stack([corners[k] for k in idx]))).max(axis=1)
        if out is None:
            out = np.empty((len(corners), vals.shape[-1]))
        out[idx] = vals
    assert out is not None
    return out


def _components(norm: Norm, weight: Any, J: np.ndarray) -> np.ndarray:
    """What the measure is the max of, (..., R): the two rows of the inf-measure (one may not
    depend on z at all), the measure itself for the 2-norms."""
    if norm == "inf-diag":
        r = float(weight)
        return np.stack([J[..., 0, 0] + np.abs(J[..., 0, 1]) * r, J[..., 1, 1] + np.abs(J[..., 1, 0]) / r], -1)
    return measure_on_points(norm, weight, J)[..., None]


def _split(cells: Cells, which: np.ndarray) -> Cells:
    """The cover with the selected cells cut in four."""
    parts = cells.select(which).split()
    keep = cells.select(~which)
    return Cells(lo=np.concatenate([keep.lo, parts.lo]), hi=np.concatenate([keep.hi, parts.hi]))
