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
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla
from flint import arb

from hkbproof import progress

if TYPE_CHECKING:
    from hkbproof.model.network import Box

__all__ = ["Cells", "Interval", "MaxResult", "arb", "ball", "cholesky_2x2", "cover", "ellipse_point", "is_negative",
           "is_pos_definite", "is_positive", "maximise", "neg_definite_2x2", "nonneg_sqrt", "pos_definite_2x2",
           "split_at_zero", "sqr", "two_pi_upper", "uncovered", "upper", "weighted_square_sum"]


SUM_BALL_TERMS = 3000  # `weighted_square_sum` sums this many terms in arb, more in floats


def ball(lo: float, hi: float) -> arb:
    """A ball that contains the closed interval [lo, hi] (floats, lo <= hi)."""
    return arb(float(lo)).union(arb(float(hi)))


def upper(x: arb) -> float:
    """A float >= every point of x (rounded up: the one conversion back to floats)."""
    top = x.upper()
    u = float(top)
    return u if bool(arb(u) >= top) else float(np.nextafter(u, np.inf))


def weighted_square_sum(weights: np.ndarray, values: np.ndarray) -> arb:
    """An arb whose upper end bounds sum_i w_i v_i^2 from above, for float weights w >= 0
    and values v: for upper bounds only (+inf if a value is not finite, so that no check
    passes on it).

    Up to SUM_BALL_TERMS terms, summed in arb (a ball that contains the sum).  Beyond, in
    floats with a proven margin (a sum of 10^5 arb products costs 0.1 s, and QUAD's
    bisection asks for it a thousand times):
    w and v are first raised to at least 2^-300, which can only increase the sum and keeps
    every product a normal float; then each term fl(fl(w v) v) >= w v^2 (1 - u)^2
    (u = 2^-53), math.fsum rounds the exact sum of the terms correctly (a factor >= 1 - u),
    so S <= fsum / (1 - u)^3 < fsum (1 + 2^-49) (1 - u), the right side being what one more
    rounding of fsum * (1 + 2^-49) can give at the least.  That float is returned, exactly."""
    w = np.asarray(weights, dtype=float)
    v = np.abs(np.asarray(values, dtype=float))
    if not (np.all(np.isfinite(w)) and np.all(w >= 0)):
        raise ValueError("weighted_square_sum: weights must be finite and non-negative")
    if not np.all(np.isfinite(v)):
        return arb("inf")
    if w.size <= SUM_BALL_TERMS:
        return sum((arb(float(a)) * arb(float(b)) ** 2 for a, b in zip(w, v, strict=True)), arb(0))
    floor = 2.0**-300
    w, v = np.maximum(w, floor), np.maximum(v, floor)
    bound = math.fsum((w * v * v).tolist()) * (1 + 2.0**-49)
    return arb(bound) if math.isfinite(bound) else arb("inf")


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


def half_box_cells(box: Box, n: int) -> Cells:
    """The half box [-x1_max, x1_max] x [0, x2_max] of `box` cut into n x n cells (the symmetry
    J(-z) = J(z) of the virtual system's Jacobian makes the other half redundant)."""
    return Cells.grid([-box.x1_max, 0.0], [box.x1_max, box.x2_max], n)


def cover(cells: Cells, check: Callable[[Cells], np.ndarray], *, max_depth: int = 10,
          max_cells: int = 200_000) -> CoverResult:
    """Branch and bound: `check(cells)` returns, per cell, True only when the property is
    proven on the whole cell (rigorously: arb, or exact); cells that fail are split and
    checked again, down to `max_depth` levels or until `max_cells` would be exceeded."""
    return uncovered(cells, check, max_depth=max_depth, max_cells=max_cells)[0]


UNIT_ROUNDOFF = 2.0**-53


TINY = 1e-150  # nonzero entries below this are refused: their products could underflow (< 2.2e-308)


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
    # the three roundings of forming err (non-negative terms, each at most u of the result) are
    # covered by (1 + 8u) and the rounding of that product
    err = err * (1 + 8 * UNIT_ROUNDOFF)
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
    # the theorem assumes no underflow: every product the factorisation forms (of two entries of
    # a or r, each at least TINY) stays a normal float
    if any(np.any((m != 0) & (np.abs(m) < TINY)) for m in (shifted, r)):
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


# --- additions for the trajectory bounds (bounds.py): squares, wide-interval products, level curves

def sqr(x: arb) -> arb:
    """A ball containing {t^2 : t in x}, tight also when x contains 0 (x * x would give
    [-r^2, r^2] there, since arb does not know the two factors are the same)."""
    lo = arb(0) if x.contains(0) else x.abs_lower()
    hi = x.abs_upper()
    return (lo * lo).union(hi * hi)


def nonneg_sqrt(x: arb) -> arb:
    """sqrt of a quantity known to be >= 0 whose enclosure x may reach below 0 (rounding):
    x is first intersected with [0, inf), which still contains the true value."""
    return x.nonnegative_part().sqrt()


@dataclasses.dataclass(frozen=True, eq=False)
class Interval:
    """An arb ball used as an interval in formulas written with +, -, * only (the couplings'
    `edge_response`): products of two wide intervals are formed from the end points (arb's
    midpoint-radius product overestimates them), and `x * x` is a square (never negative).
    Every result encloses the exact range, so the wrapper is as rigorous as arb itself."""

    v: arb

    @staticmethod
    def of(value: object) -> arb:
        return value.v if isinstance(value, Interval) else arb(value)  # type: ignore[arg-type]

    def __add__(self, other: object) -> Interval:
        return Interval(self.v + Interval.of(other))

    __radd__ = __add__

    def __sub__(self, other: object) -> Interval:
        return Interval(self.v - Interval.of(other))

    def __rsub__(self, other: object) -> Interval:
        return Interval(Interval.of(other) - self.v)

    def __neg__(self) -> Interval:
        return Interval(-self.v)

    def __mul__(self, other: object) -> Interval:
        if other is self:
            return Interval(sqr(self.v))
        if not isinstance(other, Interval):
            return Interval(self.v * arb(other))  # type: ignore[arg-type]
        a, b = (self.v.lower(), self.v.upper()), (other.v.lower(), other.v.upper())
        out = a[0] * b[0]
        for x in a:
            for y in b:
                out = out.union(x * y)
        return Interval(out)

    __rmul__ = __mul__


def cholesky_2x2(q11: float, q12: float, q22: float) -> tuple[arb, arb, arb]:
    """(l11, l21, l22) with [[q11, q12], [q12, q22]] = L L^T, L lower triangular, in arb
    from the float entries (which enter exactly).  Raises ValueError unless the matrix is
    positive definite for certain."""
    a11, a12, a22 = arb(q11), arb(q12), arb(q22)
    if not pos_definite_2x2(a11, a12, a22):
        raise ValueError(f"not positive definite: [[{q11}, {q12}], [{q12}, {q22}]]")
    l11 = a11.sqrt()
    l21 = a12 / l11
    return l11, l21, (a22 - l21 * l21).sqrt()


def ellipse_point(chol: tuple[arb, arb, arb], radius: arb, theta: arb) -> tuple[arb, arb]:
    """x = radius L^{-T} (cos theta, sin theta): for theta over [0, 2 pi] every point of the
    level curve x^T Q x = radius^2 (Q = L L^T) exactly once, for radius over [0, s] the
    whole filled ellipse; balls in, balls out (cos, sin, sqrt in arb)."""
    l11, l21, l22 = chol
    x2 = radius * theta.sin() / l22
    x1 = (radius * theta.cos() - l21 * x2) / l11
    return x1, x2


def is_pos_definite(m: np.ndarray | list[list[arb]]) -> bool:
    """True only if the symmetric matrix m (floats, read as exact, or arb balls: every matrix
    they contain) is positive definite, proven by an LDL^T factorisation in arb whose every
    pivot is certainly positive (O(n^3) ball operations)."""
    n = len(m)
    a = m if isinstance(m, list) else [[arb(float(m[i, j])) for j in range(n)] for i in range(n)]
    lower: list[list[arb]] = [[arb(0)] * n for _ in range(n)]
    piv: list[arb] = []
    for k in range(n):
        d = a[k][k] - sum((lower[k][j] * lower[k][j] * piv[j] for j in range(k)), arb(0))
        if not d > 0:
            return False
        piv.append(d)
        for i in range(k + 1, n):
            lower[i][k] = (a[i][k] - sum((lower[i][j] * lower[k][j] * piv[j] for j in range(k)), arb(0))) / d
    return True


def split_at_zero(x: arb) -> tuple[arb, ...]:
    """x as one ball per sign: (x,) if x does not contain 0, else the two halves
    [lower, 0] and [0, upper] (end points rounded outward), whose union contains x.  On a
    half, products such as b * d * d are monotone, so their interval ranges are exact."""
    if not x.contains(0) or x.is_zero():
        return (x,)
    lo = float(np.nextafter(float(x.lower()), -np.inf))
    hi = float(np.nextafter(float(x.upper()), np.inf))
    return ball(lo, 0.0), ball(0.0, hi)


def two_pi_upper() -> float:
    """A float >= 2 pi: theta over [0, two_pi_upper()] covers a full turn (float(2 pi) < 2 pi)."""
    return float(np.nextafter(2 * np.pi, np.inf))


def uncovered(cells: Cells, check: Callable[[Cells], np.ndarray], *, max_depth: int = 10,
              max_cells: int = 200_000) -> tuple[CoverResult, Cells]:
    """`cover`, also returning every cell left unproven at the end (empty when ok): where a
    certificate needs more (e.g. another multiplier), not only whether it does."""
    used = 0
    depth = 0
    for depth in range(max_depth + 1):
        progress.step("interval cover: depth", depth, max_depth, detail=f"{len(cells)} cells")
        used += len(cells)
        ok = np.asarray(check(cells), dtype=bool)
        cells = cells.select(~ok)
        if len(cells) == 0:
            return CoverResult(ok=True, cells=used, depth=depth), cells
        if used + (2 ** cells.lo.shape[1]) * len(cells) > max_cells or depth == max_depth:
            break
        cells = cells.split()
    worst = (tuple(cells.lo[0].tolist()), tuple(cells.hi[0].tolist()))
    return CoverResult(ok=False, cells=used, depth=depth, failed=worst), cells


@dataclasses.dataclass(frozen=True, kw_only=True)
class MaxResult:
    """`upper` >= the maximum over the whole domain (rigorous); `lower`: the best value seen
    at a cell centre (a float estimate, not a bound); `cells` checked; `converged` when
    upper - lower <= tol was reached within the limits."""

    upper: float
    lower: float
    cells: int
    converged: bool


def maximise(cells: Cells, upper_of: Callable[[Cells], np.ndarray], centre_value: Callable[[Cells], np.ndarray], *,
             tol: float, max_depth: int = 12, max_cells: int = 100_000) -> MaxResult:
    """Branch and bound for an upper bound of a maximum: `upper_of(cells)` returns, per cell,
    a float >= the function on the whole cell (rigorous: arb, rounded up); `centre_value`
    a float estimate at the cell's centre (only to prune).  Cells whose upper bound exceeds
    the best centre value by more than `tol` are split.  The result's `upper` is the largest
    upper bound over the final cells and all pruned ones: a rigorous bound whether or not it
    converged."""
    best, pruned_max, used = -np.inf, -np.inf, 0
    for depth in range(max_depth + 1):
        progress.step("interval bound of a maximum: depth", depth, max_depth, detail=f"{len(cells)} cells")
        used += len(cells)
        ups = np.asarray(upper_of(cells), dtype=float)
        best = max(best, float(np.max(centre_value(cells))))
        keep = ups > best + tol
        if (~keep).any():
            pruned_max = max(pruned_max, float(ups[~keep].max()))
        cells, ups = cells.select(keep), ups[keep]
        if len(cells) == 0:
            return MaxResult(upper=pruned_max, lower=best, cells=used, converged=True)
        if used + (2 ** cells.lo.shape[1]) * len(cells) > max_cells or depth == max_depth:
            break
        cells = cells.split()
    return MaxResult(upper=max(pruned_max, float(ups.max())), lower=best, cells=used, converged=False)
