"""The interval check of a contraction cover: mu_weight(J(z, c)) <= -k on every cell, proven.

On a cell the features f = (z1 z2, z1^2, z2^2) lie in the convex hull of a few points (the 32
of `norms.taylor_corners` or the 8 of `norms.box_corners`, whichever is tighter), and J is
affine in f, so mu <= -k at balls that contain those points proves it on the cell (matrix
measures are convex).  Two arithmetics decide: `fast_cells` evaluates every cell of the cover
at once in outward-rounded numpy intervals (`verified.rounded`), and what it cannot prove is
re-decided cell by cell in arb (`arb_cell`), the referee.  Both carry the coefficients' radii
(`AffineJacobian.radius`), so the check is for the exact Jacobian."""

from __future__ import annotations

from typing import Any

import numpy as np

from hkbproof.contraction.norms import _REM, _SIGNS, AffineJacobian, Norm, choose_taylor
from hkbproof.verified.intervals import Cells, arb, pos_definite_2x2
from hkbproof.verified.rounded import Rounded, certainly_above, of_arb, quietly, square


def _arb_taylor(lo: np.ndarray, hi: np.ndarray) -> list[list[arb]]:
    """The 32 points of `taylor_corners` for one cell [lo, hi], as arb balls (so that their
    convex hull provably contains f(z) for every z of the cell)."""
    m = [(arb(float(a)) + arb(float(b))) / 2 for a, b in zip(lo, hi, strict=True)]
    h = [(arb(float(b)) - arb(float(a))) / 2 for a, b in zip(lo, hi, strict=True)]
    out = []
    for s1, s2 in _SIGNS:
        d1, d2 = h[0] * float(s1), h[1] * float(s2)
        lin = [m[0] * m[1] + m[1] * d1 + m[0] * d2, m[0] * m[0] + 2 * m[0] * d1, m[1] * m[1] + 2 * m[1] * d2]
        for r1, r2, r3 in _REM:
            rem = [h[0] * h[1] * (2 * float(r1) - 1), h[0] * h[0] * float(r2), h[1] * h[1] * float(r3)]
            out.append([a + b for a, b in zip(lin, rem, strict=True)])
    return out


def _arb_box(lo: np.ndarray, hi: np.ndarray) -> list[list[arb]]:
    """The 8 corners of one cell's box of feature ranges, as arb balls that contain the exact
    ends of the ranges of z1 z2, z1^2, z2^2 on the cell."""
    a1, a2, b1, b2 = (arb(float(v)) for v in (lo[0], lo[1], hi[0], hi[1]))
    prods = [a1 * a2, a1 * b2, b1 * a2, b1 * b2]
    p_lo, p_hi = prods[0], prods[0]
    for q in prods[1:]:
        p_lo, p_hi = p_lo.min(q), p_hi.max(q)
    sq = []
    for a, b, left, right in ((a1, b1, lo[0], hi[0]), (a2, b2, lo[1], hi[1])):
        sq.append((arb(0) if left <= 0 <= right else (a * a).min(b * b), (a * a).max(b * b)))
    return [[(p_lo, p_hi)[i], sq[0][j], sq[1][k]] for i, j, k in np.ndindex(2, 2, 2)]


def _jacobian_arb(aj: AffineJacobian, c: float, f: list[arb]) -> list[list[arb]]:
    """J(z, c) at the feature balls f, each coefficient the ball of its float and its radius."""
    r = aj.radius

    def ball(v: float, rad: float) -> arb:
        return arb(float(v), float(rad)) if rad else arb(float(v))

    return [[ball(aj.A0[i, j], r[0, i, j]) + arb(float(c)) * ball(aj.Ac[i, j], r[1, i, j])
             + sum((f[k] * ball(aj.A[k, i, j], r[2 + k, i, j]) for k in range(3)), arb(0)) for j in range(2)]
            for i in range(2)]


def _corner_ok(norm: Norm, weight: Any, J: list[list[arb]], k: float) -> bool:
    """mu_weight(J) <= -k, decided in arb."""
    kk = arb(float(k))
    if norm == "inf-diag":
        r = arb(float(weight))
        return bool(J[0][0] + abs(J[0][1]) * r <= -kk and J[1][1] + abs(J[1][0]) / r <= -kk)
    P = [[arb(float(weight[i, j])) for j in range(2)] for i in range(2)]
    # Q = -(P J + J^T P) - 2 k P must be positive semidefinite (here: definite, or the k = 0 edge)
    q = [[-(sum((P[i][m] * J[m][j] + J[m][i] * P[m][j] for m in range(2)), arb(0))) - 2 * kk * P[i][j]
          for j in range(2)] for i in range(2)]
    if k > 0:
        return pos_definite_2x2(q[0][0], q[0][1], q[1][1])
    return bool(q[0][0] >= 0 and q[1][1] >= 0 and q[0][0] * q[1][1] - q[0][1] * q[1][0] >= 0)


def arb_cell(norm: Norm, weight: Any, aj: AffineJacobian, lo: np.ndarray, hi: np.ndarray, c: float, k: float,
             taylor: bool) -> bool:
    """One cell decided in arb (the referee)."""
    points = _arb_taylor(lo, hi) if taylor else _arb_box(lo, hi)
    return all(_corner_ok(norm, weight, _jacobian_arb(aj, c, f), k) for f in points)


def _taylor_points(lo: np.ndarray, hi: np.ndarray) -> list[Rounded]:
    """`_arb_taylor` for every cell at once: three (n, 32) interval arrays."""
    a = [Rounded.of(lo[:, d, None]) for d in (0, 1)]
    b = [Rounded.of(hi[:, d, None]) for d in (0, 1)]
    m = [(a[d] + b[d]) * 0.5 for d in (0, 1)]
    h = [(b[d] - a[d]) * 0.5 for d in (0, 1)]
    s1, s2 = np.repeat(_SIGNS[:, 0], 8), np.repeat(_SIGNS[:, 1], 8)  # corner (sign, remainder) -> 32 columns
    r1, r2, r3 = (np.tile(_REM[:, j], 4) for j in range(3))
    d1, d2 = h[0] * Rounded.of(s1), h[1] * Rounded.of(s2)
    lin = [m[0] * m[1] + m[1] * d1 + m[0] * d2, square(m[0]) + 2 * m[0] * d1, square(m[1]) + 2 * m[1] * d2]
    rem = [h[0] * h[1] * Rounded.of(2 * r1 - 1), square(h[0]) * Rounded.of(r2), square(h[1]) * Rounded.of(r3)]
    return [x + y for x, y in zip(lin, rem, strict=True)]


def _box_points(lo: np.ndarray, hi: np.ndarray) -> list[Rounded]:
    """`_arb_box` for every cell at once: three (n, 8) interval arrays, each point an interval
    that contains an exact end of a feature's range (rounding is monotone: the end of the
    rounded products' enclosures contains the exact end)."""
    a1, a2, b1, b2 = (Rounded.of(v[:, None]) for v in (lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    prods = [a1 * a2, a1 * b2, b1 * a2, b1 * b2]
    p_lo = Rounded(np.minimum.reduce([q.lo for q in prods]), np.minimum.reduce([q.hi for q in prods]))
    p_hi = Rounded(np.maximum.reduce([q.lo for q in prods]), np.maximum.reduce([q.hi for q in prods]))
    ends = [(p_lo, p_hi)]
    for a, b, left, right in ((a1, b1, lo[:, 0], hi[:, 0]), (a2, b2, lo[:, 1], hi[:, 1])):
        sa, sb = a * a, b * b  # squares of points: [fl -, fl +] around the exact square
        low = Rounded(np.minimum(sa.lo, sb.lo), np.minimum(sa.hi, sb.hi))
        zero = ((left <= 0) & (right >= 0))[:, None]
        ends.append((Rounded(np.where(zero, 0.0, low.lo), np.where(zero, 0.0, low.hi)),
                     Rounded(np.maximum(sa.lo, sb.lo), np.maximum(sa.hi, sb.hi))))
    pick = np.array(list(np.ndindex(2, 2, 2)))  # the 8 corners, in `_arb_box`'s order

    def column(f: int) -> Rounded:
        lo_, hi_ = ends[f]
        choose = pick[:, f].astype(bool)[None]
        return Rounded(np.where(choose, hi_.lo, lo_.lo), np.where(choose, hi_.hi, lo_.hi))

    return [column(f) for f in range(3)]


def _coefficient(v: float, rad: float) -> Rounded:
    """A Jacobian coefficient: its float and radius as an interval (outward)."""
    return Rounded.of(v) if not rad else of_arb(arb(float(v), float(rad)))


def fast_cells(norm: Norm, weight: Any, aj: AffineJacobian, cells: Cells, c: float, k: float,
               taylor: np.ndarray) -> np.ndarray:
    """Per cell: mu_weight(J(z, c)) <= -k proven at all its points in outward-rounded intervals
    (False: not proven here, not a counterexample)."""
    out = np.zeros(len(cells), dtype=bool)
    r = aj.radius
    with quietly():
        for use, points in ((True, _taylor_points), (False, _box_points)):
            idx = np.flatnonzero(taylor == use)
            if idx.size == 0:
                continue
            f = points(cells.lo[idx], cells.hi[idx])
            J = [[_coefficient(aj.A0[i, j], r[0, i, j]) + Rounded.of(c) * _coefficient(aj.Ac[i, j], r[1, i, j])
                  + f[0] * _coefficient(aj.A[0, i, j], r[2, i, j]) + f[1] * _coefficient(aj.A[1, i, j], r[3, i, j])
                  + f[2] * _coefficient(aj.A[2, i, j], r[4, i, j]) for j in range(2)] for i in range(2)]
            out[idx] = _fast_ok(norm, weight, J, k).all(axis=1)
    return out


def _fast_ok(norm: Norm, weight: Any, J: list[list[Rounded]], k: float) -> np.ndarray:
    """`_corner_ok` on interval arrays: per point, mu_weight(J) <= -k proven."""
    kk = Rounded.of(k)
    if norm == "inf-diag":
        r, inv_r = Rounded.of(float(weight)), of_arb(1 / arb(float(weight)))
        row1, row2 = J[0][0] + abs(J[0][1]) * r + kk, J[1][1] + abs(J[1][0]) * inv_r + kk
        return (row1.hi <= 0) & (row2.hi <= 0)
    P = [[Rounded.of(float(weight[i, j])) for j in range(2)] for i in range(2)]
    q = [[-(P[i][0] * J[0][j] + J[0][i] * P[0][j] + P[i][1] * J[1][j] + J[1][i] * P[1][j]) - 2 * kk * P[i][j]
          for j in range(2)] for i in range(2)]
    if k > 0:
        return certainly_above(q[0][0], 0.0) & certainly_above(q[0][0] * q[1][1] - square(q[0][1]), 0.0)
    return (q[0][0].lo >= 0) & (q[1][1].lo >= 0) & ((q[0][0] * q[1][1] - q[0][1] * q[1][0]).lo >= 0)


def verify_cells(norm: Norm, weight: Any, aj: AffineJacobian, cells: Cells, c: float, k: float) -> np.ndarray:
    """Per cell: True iff mu_weight(J(z, c)) <= -k is proven at every point of its feature
    corners: the whole cover in outward-rounded intervals first, then what that does not prove
    in arb, cell by cell."""
    if norm != "inf-diag" and not pos_definite_2x2(*(arb(float(weight[i, j])) for i, j in ((0, 0), (0, 1), (1, 1)))):
        return np.zeros(len(cells), dtype=bool)
    use = choose_taylor(cells, aj)
    ok = fast_cells(norm, weight, aj, cells, c, k, use)
    for n in np.flatnonzero(~ok):
        ok[n] = arb_cell(norm, weight, aj, cells.lo[n], cells.hi[n], c, k, bool(use[n]))
    return ok
