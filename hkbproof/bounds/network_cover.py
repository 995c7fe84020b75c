"""Claim 4 of `bounds.network_check`: every mean m of the network set (S m^T P m <= R) has a
multiplier, with eta or -eta, for which

    sum_i targets[k][i] + 2 lambda2 S m^T M m -/+ S eta . m - lam R < 0,

proven on a cover of the means' bounding box (boxes certainly outside S m^T P m <= R dropped).
On a box that straddles the boundary the larger tau (R - S m^T P m) + (the bound) < 0 is
proven for some tau >= 0 of a fixed list: it is >= the bound on the means and small outside
them.  The sign: phi_i is even (f_i is odd, |.| is even), so h_i(-x; -eta) = h_i(x; eta) on the
symmetric region, and a target for eta is one for -eta.

Each box is decided for all its candidate multipliers at once in outward-rounded numpy
(`verified.rounded`); arb re-decides only the boxes that the fast path misses by no more than
its rounding (the same formula, so nothing else can turn out differently).  Also here: the
bounding cells of a quadratic region and the quadratic form in either arithmetic, which the
node covers of claim 3 share."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hkbproof.bounds.sets import NetworkCertificate
from hkbproof.model.network import Network
from hkbproof.verified.intervals import Cells, CoverResult, arb, ball, sqr, uncovered, upper
from hkbproof.verified.rounded import Rounded, certainly_above, of_arb, quietly, square

Q3 = tuple[arb, arb, arb]
GRID = 16  # first boxes per axis of a node's region and of the means
NEAR = 1e-9  # relative miss of a fast bound within which arb re-decides the box (rounding is ~1e-15)
CANDIDATES = 4  # multipliers tried per box, the most promising (by a float estimate at its centre) first


def quad(q: tuple[Any, ...], x1: Any, x2: Any, sq: Callable[[Any], Any] = sqr) -> Any:
    """x^T Q x for Q = (q11, q12, q22), in arb balls or `Rounded` (sq: their square)."""
    return q[0] * sq(x1) + 2 * q[1] * x1 * x2 + q[2] * sq(x2)


def bounding_cells(q: tuple[float, float, float], level: arb) -> Cells:
    """The bounding box of {x^T Q x <= level} (half-widths rounded up, from arb; the level a ball
    that contains the exact quotient, R / N_i), in GRID^2 boxes."""
    q11, q12, q22 = (arb(v) for v in q)
    det = q11 * q22 - q12 * q12
    p, v = upper((level * q22 / det).sqrt()), upper((level * q11 / det).sqrt())
    return Cells.grid([-p, -v], [p, v], GRID)


Decide = Callable[[Cells], tuple[np.ndarray, np.ndarray, np.ndarray]]


def mean_deciders(network: Network, cert: NetworkCertificate, p: Q3, m: Q3) -> tuple[Decide, Decide]:
    """(fast, exact) for boxes of means: each returns per box (proven, the multiplier that proved
    it or -1, the best upper end found); fast in outward-rounded numpy for all boxes at once,
    exact box by box in arb (its third entry is 0 where it did not prove the box)."""
    s = arb(int(network.neighbour_counts.sum()))
    level, lam2 = arb(cert.set.level), arb(cert.lambda2)
    share = level / s
    sums = np.array([float(sum(row)) for row in cert.targets])
    mults = np.array(cert.multipliers)
    arb_sums = [sum((arb(t) for t in row), arb(0)) for row in cert.targets]
    arb_mults = [tuple(arb(v) for v in mu) for mu in cert.multipliers]
    mf = np.array([[float(m[0].mid()), float(m[1].mid())], [float(m[1].mid()), float(m[2].mid())]])
    sf, lf, rf = float(s.mid()), cert.lambda2, cert.set.level
    tau0 = 2 * lf * float(np.linalg.eigvals(np.linalg.solve(cert.set.node_set.Q, mf)).real.max())
    tau_floats = [0.0] + [f * tau0 for f in (1.0, 3.0, 10.0)]
    taus = [arb(t) for t in tau_floats]  # the same exact floats in both arithmetics
    # the constants as outward-rounded intervals (S, R and lambda2 are exact floats)
    rp, rm = tuple(Rounded.of(v) for v in p), tuple(Rounded.of(v) for v in m)
    r_share, r_lam2, r_s, r_level = of_arb(share), Rounded.of(lf), Rounded.of(sf), Rounded.of(rf)
    bounds = [of_arb(v) for v in arb_sums]
    sums_lo, sums_hi = np.array([b.lo for b in bounds], dtype=float), np.array([b.hi for b in bounds], dtype=float)

    def ranked(cells: Cells) -> tuple[np.ndarray, np.ndarray]:
        """Per box, the candidate multipliers in order (n, CANDIDATES) and the sign of eta . centre (n, K)."""
        centre = 0.5 * (cells.lo + cells.hi)
        lin = sf * centre @ mults[:, :2].T
        est = (sums[None, :] + (2 * lf * sf * np.einsum("ni,ij,nj->n", centre, mf, centre))[:, None]
               - np.abs(lin) - mults[None, :, 2] * rf)
        return np.argsort(est, axis=1)[:, :CANDIDATES], np.where(lin > 0, 1.0, -1.0)

    def fast(cells: Cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(proven, the multiplier that proved it or -1, the best upper end found) per box."""
        n = len(cells)
        order, signs = ranked(cells)
        proven, by, best = np.zeros(n, dtype=bool), np.full(n, -1), np.full(n, np.inf)
        with quietly():
            m1 = Rounded.between(cells.lo[:, 0], cells.hi[:, 0])
            m2 = Rounded.between(cells.lo[:, 1], cells.hi[:, 1])
            qp = quad(rp, m1, m2, square)
            proven |= certainly_above(qp, r_share)  # no mean here
            common = 2 * r_lam2 * r_s * quad(rm, m1, m2, square)
            slack = r_level - r_s * qp  # >= 0 on the means
            rows = np.arange(n)
            for j in range(order.shape[1]):
                k = order[:, j]
                sign = signs[rows, k]
                linear = r_s * (Rounded.of(mults[k, 0]) * m1 + Rounded.of(mults[k, 1]) * m2)
                value = (Rounded(sums_lo[k], sums_hi[k]) + common - Rounded.of(sign) * linear
                         - Rounded.of(mults[k, 2]) * r_level)
                for tau in tau_floats:
                    hi = (value + tau * slack).hi
                    fresh = ~proven & (hi < 0)
                    by[fresh], proven = k[fresh], proven | fresh
                    best = np.minimum(best, np.where(np.isfinite(hi), hi, -np.inf))
        return proven, by, best

    def exact(cells: Cells) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The arb referee, box by box."""
        order, signs = ranked(cells)
        proven, by = np.zeros(len(cells), dtype=bool), np.full(len(cells), -1)
        for c in range(len(cells)):
            m1, m2 = ball(cells.lo[c, 0], cells.hi[c, 0]), ball(cells.lo[c, 1], cells.hi[c, 1])
            if quad(p, m1, m2) > share:
                proven[c] = True
                continue
            common = 2 * lam2 * s * quad(m, m1, m2)
            slack = level - s * quad(p, m1, m2)
            for k in order[c]:
                e1, e2, lam = arb_mults[k]
                value = arb_sums[k] + common - signs[c, k] * s * (e1 * m1 + e2 * m2) - lam * level
                if any(value + tau * slack < 0 for tau in taus):
                    proven[c], by[c] = True, int(k)
                    break
        return proven, by, np.where(proven, -np.inf, 0.0)

    return fast, exact


def mean_cover(network: Network, cert: NetworkCertificate, p: Q3, m: Q3, *,
               max_depth: int = 7, used: set[int] | None = None) -> tuple[CoverResult, Cells]:
    """Claim 4; also returns the boxes of means left unproven (where the search adds a multiplier),
    and adds to `used` the multipliers that proved some box (the others may be dropped: each box
    then still has its multiplier among its most promising)."""
    fast, exact = mean_deciders(network, cert, p, m)
    level = float(cert.set.level)

    def check(cells: Cells) -> np.ndarray:
        proven, by, best = fast(cells)
        near = ~proven & (best <= NEAR * level)  # missed by rounding at most (best = -inf: a NaN or overflow)
        if near.any():
            redo = np.flatnonzero(near)
            again, who, _ = exact(cells.select(near))
            proven[redo], by[redo] = again, who
        if used is not None:
            used.update(int(k) for k in np.unique(by[by >= 0]))
        return proven

    share = arb(cert.set.level) / arb(int(network.neighbour_counts.sum()))
    return uncovered(bounding_cells(cert.set.node_set.shape, share), check, max_depth=max_depth, max_cells=400_000)
