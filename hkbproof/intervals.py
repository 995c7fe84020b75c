"""Interval arithmetic for every rigorous re-check in hkbproof, on python-flint's arb balls.

A check is a proof only if every rounding error is accounted for.  We do not round by hand:
an `arb` is a ball [m +/- r] whose every operation (+, -, *, /, sqrt, cos, ...) returns a
ball guaranteed to contain the exact result (Arb, Johansson 2017), and a comparison such as
`x < 0` is True only if it holds for every point of the ball.  Floats enter exactly
(`arb(float)` has radius 0), so a check on float data is exact up to the balls' radii.

The pattern throughout: a fast float computation proposes (a solver's P, a bisection's c, a
grid), and an arb computation over a cover of the set by cells decides.  This module holds
the cover (`Cells`, refined by `cover`) and the few primitives the checks share.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg as sla
from flint import arb

__all__ = ["Cells", "arb", "ball", "cover", "is_negative", "is_positive", "neg_definite_2x2", "pos_definite_2x2",
           "upper"]


def ball(lo: float, hi: float) -> arb:
    """A ball that contains the closed interval [lo, hi] (floats, lo <= hi)."""
    return arb(float(lo)).union(arb(float(hi)))


def upper(x: arb) -> float:
    """A float >= every point of x (rounded up: the one conversion back to floats)."""
    top = x.upper()
    u = float(top)
    return u if bool(arb(u) >= top) else float(np.nextafter(u, np.inf))


def is_negative(x: arb) -> bool:
    """True only if every point of x is < 0."""
    return bool(x < 0)


def is_positive(x: arb) -> bool:
    """True only if every point of x is > 0."""
    return bool(x > 0)


def pos_definite_2x2(a11: arb, a12: arb, a22: arb) -> bool:
    """[[a11, a12], [a12, a22]] is positive definite for every point of the balls
    (Sylvester: a11 > 0 and a11 a22 - a12^2 > 0)."""
    return bool(a11 > 0 and a11 * a22 - a12 * a12 > 0)


def neg_definite_2x2(a11: arb, a12: arb, a22: arb) -> bool:
    """[[a11, a12], [a12, a22]] is negative definite for every point of the balls."""
    return pos_definite_2x2(-a11, -a12, -a22)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Cells:
    """Axis-aligned boxes [lo[k, d], hi[k, d]] in R^D (float corners, exact)."""

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def grid(cls, lo: Sequence[float], hi: Sequence[float], n: int | Sequence[int]) -> Cells:
        """The box [lo, hi] cut into n (per axis, or the same for all) equal cells."""
        lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        counts = np.broadcast_to(np.asarray(n, dtype=int), lo_a.shape)
        edges = [np.linspace(a, b, k + 1) for a, b, k in zip(lo_a, hi_a, counts, strict=True)]
        idx = np.meshgrid(*[np.arange(k) for k in counts], indexing="ij")
        flat = [i.ravel() for i in idx]
        return cls(lo=np.stack([e[i] for e, i in zip(edges, flat, strict=True)], 1),
                   hi=np.stack([e[i + 1] for e, i in zip(edges, flat, strict=True)], 1))

    def __len__(self) -> int:
        return int(self.lo.shape[0])

    def select(self, mask: np.ndarray) -> Cells:
        return Cells(lo=self.lo[mask], hi=self.hi[mask])

    def split(self) -> Cells:
        """Every cell cut in half along every axis (2^D children each)."""
        mid = 0.5 * (self.lo + self.hi)
        d = self.lo.shape[1]
        los, his = [], []
        for corner in np.ndindex(*(2,) * d):
            pick = np.array(corner, dtype=bool)
            los.append(np.where(pick, mid, self.lo))
            his.append(np.where(pick, self.hi, mid))
        return Cells(lo=np.concatenate(los), hi=np.concatenate(his))

    def balls(self, k: int) -> list[arb]:
        """Cell k as one ball per axis."""
        return [ball(a, b) for a, b in zip(self.lo[k], self.hi[k], strict=True)]

    def vertices(self, k: int) -> list[list[float]]:
        """The 2^D corners of cell k (exact floats)."""
        return [[self.hi[k, d] if c else self.lo[k, d] for d, c in enumerate(corner)]
                for corner in np.ndindex(*(2,) * self.lo.shape[1])]


@dataclasses.dataclass(frozen=True, kw_only=True)
class CoverResult:
    """`ok`: every cell of the final cover passed the rigorous check; `cells`: how many cells
    were checked in all; `failed`: a cell that could not be certified (lo, hi), if any."""

    ok: bool
    cells: int
    depth: int
    failed: tuple[tuple[float, ...], tuple[float, ...]] | None = None


def cover(cells: Cells, check: Callable[[Cells], np.ndarray], *, max_depth: int = 10,
          max_cells: int = 200_000) -> CoverResult:
    """Branch and bound: `check(cells)` returns, per cell, True only when the property is
    proven on the whole cell (rigorously: arb, or exact); cells that fail are split and
    checked again, down to `max_depth` levels or until `max_cells` would be exceeded."""
    used = 0
    for depth in range(max_depth + 1):
        used += len(cells)
        ok = np.asarray(check(cells), dtype=bool)
        cells = cells.select(~ok)
        if len(cells) == 0:
            return CoverResult(ok=True, cells=used, depth=depth)
        if used + (2 ** cells.lo.shape[1]) * len(cells) > max_cells or depth == max_depth:
            break
        cells = cells.split()
    worst = (tuple(cells.lo[0].tolist()), tuple(cells.hi[0].tolist()))
    return CoverResult(ok=False, cells=used, depth=depth, failed=worst)


UNIT_ROUNDOFF = 2.0**-53


def prove_positive_definite(a: np.ndarray, *, entry_error: np.ndarray | float = 0.0) -> bool:
    """True only if every symmetric matrix within `entry_error` (entrywise) of the float
    matrix `a` is positive definite (a need not be exactly symmetric: its rounding is covered).

    A float Cholesky decides, with its rounding accounted for by the classical backward-error
    theorem (Higham, Accuracy and Stability, Thm 10.3; used for verification by Rump, BIT 46,
    2006): if Cholesky runs to completion on the float matrix A - sigma I, the computed factor R
    satisfies R^T R = A - sigma I + dA + dS with |dA| <= gamma_{n+1} |R^T||R|, where dS (|dS_ii| <=
    u |a_ii - sigma|) is the rounding of the shift.  Then lambda_min(A + E) >= sigma - ||dA||_2 -
    ||dS||_2 - ||E||_2, and the norms are bounded by Frobenius norms evaluated in arb; we
    require the result to be positive."""
    a = np.asarray(a, dtype=float)
    n = a.shape[0]
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        return False
    # a symmetric X within entry_error of a is within entry_error + u |a| of the rounded
    # symmetric part, which is what the Cholesky sees
    err = np.broadcast_to(np.asarray(entry_error, dtype=float), a.shape) + np.abs(a - a.T) / 2
    a = 0.5 * (a + a.T)
    err = err + UNIT_ROUNDOFF * np.abs(a)
    gamma = arb((n + 1) * UNIT_ROUNDOFF) / (1 - arb((n + 1) * UNIT_ROUNDOFF))
    e_norm = _frobenius(err)
    lam_guess = float(sla.eigh(a, eigvals_only=True, subset_by_index=[0, 0])[0])
    if not lam_guess > 0:
        return False
    sigma = 0.5 * lam_guess
    shifted = a - sigma * np.eye(n)
    try:
        r = np.linalg.cholesky(shifted)
    except np.linalg.LinAlgError:
        return False
    if np.any((r != 0) & (np.abs(r) < 1e-280)):  # the theorem assumes no underflow
        return False
    slack = arb(sigma) - gamma * _frobenius(r) ** 2 - arb(UNIT_ROUNDOFF) * _frobenius(np.abs(np.diag(shifted))) \
        - e_norm
    return bool(slack > 0)


def _frobenius(m: np.ndarray) -> arb:
    """An upper bound (as an arb ball) of the Frobenius norm of the float array m.

    The float sum of squares s^ of k terms satisfies s <= s^ (1 + 2 gamma_{k+1}) (each square
    rounded once, the sum's error at most gamma_{k-1} times the sum of the rounded squares;
    Higham, Accuracy and Stability, eq. 4.3), valid while gamma_{k+1} < 1/2."""
    k = m.size
    g = arb((k + 1) * UNIT_ROUNDOFF) / (1 - arb((k + 1) * UNIT_ROUNDOFF))
    s_hat = float(np.sum(np.square(np.asarray(m, dtype=float))))
    return (arb(s_hat) * (1 + 2 * g)).sqrt()
