"""Contraction of the 2 x 2 virtual-system Jacobian over a box, proven on a cover by cells.

The Jacobian of the virtual system (eq. jacVS for fsc) is affine in the coupling strength c
and in the features f = (z1 z2, z1^2, z2^2):  J(z, c) = A0 + c Ac + sum_k f_k(z) A_k.
On a cell C = [a1, b1] x [a2, b2] of the box the features range over an exact box F(C)
(products and squares of intervals), so J on C lies in the convex hull of J at the 8
corners of F(C).  Matrix measures are convex in J: one weight whose measure is <= -k at those
corners, for every cell of a cover of the box, gives mu(J(z)) <= -k on the whole box
(definition eq. ContrDef).  f(-z) = f(z), so the half box z2 >= 0 is enough.

Norms: 'inf-diag' |D x|_inf (mu = max(J11 + |J12| r, J22 + |J21| / r), r = d1/d2),
'2-diag' and '2-full' |x|_P = sqrt(x^T P x) (mu_P(J) <= -k iff P J + J^T P <= -2 k P).

For fsc, Ac = -s I (s = N/(N - 1)), so with any fixed weight mu(J(c)) = mu(J(0)) - s c: a weight
verified at c0 (mu <= 0 at every corner) contracts for every c > c0 with rate s (c - c0).
This module holds the pieces: the features and their corners, the measures, the programs for
the weights (`least_c`); the interval check of a cover is `contraction.cells.verify_cells`;
`contraction.thresholds.certify_threshold` puts them together.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from hkbproof import conic, progress
from hkbproof.model.network import Box
from hkbproof.verified.intervals import Cells

Norm = Literal["inf-diag", "2-diag", "2-full"]
NORMS: tuple[Norm, ...] = ("inf-diag", "2-diag", "2-full")
LMI_TOL = 1e-7  # solver margins below this are treated as zero (Clarabel's accuracy ~1e-8)
RATE_FRACTION = 0.9  # rate claimed = this fraction of the solver's rate: the margin re-checked
CHECK_STEP = 0.01  # a threshold is checked at c (1 + CHECK_STEP): the margin for the solver's accuracy


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class AffineJacobian:
    """J(z, c) = A0 + c Ac + z1 z2 A[0] + z1^2 A[1] + z2^2 A[2] (all 2x2, numeric); `radius`
    (5, 2, 2) bounds how far each float entry of A0, Ac, A[0], A[1], A[2] is from the exact
    coefficient (`contraction.theorem1.affine_jacobian` computes them from exact rationals),
    so that the interval check (`contraction.cells.verify_cells`) is for the exact Jacobian."""

    A0: np.ndarray
    Ac: np.ndarray
    A: np.ndarray  # (3, 2, 2)
    radius: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((5, 2, 2)))

    def at(self, c: float, feats: np.ndarray) -> np.ndarray:
        """Jacobians at feature points feats (..., 3) -> (..., 2, 2)."""
        return self.A0 + c * self.Ac + np.tensordot(feats, self.A, axes=(-1, 0))

    @property
    def shift(self) -> float | None:
        """s when Ac = -s I (the coupling shifts every eigenvalue alike), else None."""
        s = -float(self.Ac[0, 0])
        return s if s > 0 and np.array_equal(self.Ac, -s * np.eye(2)) else None


def features(z1: np.ndarray, z2: np.ndarray) -> np.ndarray:
    return np.stack([z1 * z2, z1**2, z2**2], axis=-1)


def _ranges(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float (lo, hi) of (z1 z2, z1^2, z2^2) on each cell: for the solver (the check is in arb)."""
    prods = np.stack([lo[:, 0] * lo[:, 1], lo[:, 0] * hi[:, 1], hi[:, 0] * lo[:, 1], hi[:, 0] * hi[:, 1]])
    sq_lo = [np.where((lo[:, d] <= 0) & (hi[:, d] >= 0), 0.0, np.minimum(lo[:, d] ** 2, hi[:, d] ** 2))
             for d in (0, 1)]
    sq_hi = [np.maximum(lo[:, d] ** 2, hi[:, d] ** 2) for d in (0, 1)]
    return (np.stack([prods.min(0), sq_lo[0], sq_lo[1]], 1), np.stack([prods.max(0), sq_hi[0], sq_hi[1]], 1))


_SIGNS = np.array(list(np.ndindex(2, 2)), dtype=float) * 2 - 1  # (4, 2): the corners of [-1, 1]^2
_REM = np.array(list(np.ndindex(2, 2, 2)), dtype=float)  # (8, 3): the corners of the unit box


def box_corners(cells: Cells) -> np.ndarray:
    """The 8 corners of each cell's box of feature ranges, (n_cells, 8, 3): tight for cells
    near the axes, loose (O(h |z|)) far from them."""
    flo, fhi = _ranges(cells.lo, cells.hi)
    return np.where(_REM.astype(bool)[None], fhi[:, None, :], flo[:, None, :])


def taylor_corners(cells: Cells) -> np.ndarray:
    """Points whose convex hull contains the features f(z) = (z1 z2, z1^2, z2^2) of every z in
    each cell, (n_cells, 32, 3).  With z = m + d (m the centre, |d_k| <= h_k), f(z) =
    f(m) + Df(m) d + (d1 d2, d1^2, d2^2): a parallelogram (4 corners of d) plus a remainder in
    the box [-h1 h2, h1 h2] x [0, h1^2] x [0, h2^2] (8 corners); the Minkowski sum of the two
    is covered by the 32 sums of corners.  The slack is O(h^2), not O(h |z|) as for the box of
    feature ranges, but the first-order part can undershoot the squares near the axes."""
    m = 0.5 * (cells.lo + cells.hi)
    h = 0.5 * (cells.hi - cells.lo)
    d = _SIGNS[None] * h[:, None, :]  # (n, 4, 2)
    lin = np.stack([m[:, None, 0] * m[:, None, 1] + m[:, None, 1] * d[..., 0] + m[:, None, 0] * d[..., 1],
                    m[:, None, 0] ** 2 + 2 * m[:, None, 0] * d[..., 0],
                    m[:, None, 1] ** 2 + 2 * m[:, None, 1] * d[..., 1]], axis=-1)  # (n, 4, 3)
    rem_lo = np.stack([-h[:, 0] * h[:, 1], np.zeros(len(m)), np.zeros(len(m))], 1)
    rem_hi = np.stack([h[:, 0] * h[:, 1], h[:, 0] ** 2, h[:, 1] ** 2], 1)
    rem = rem_lo[:, None, :] + _REM[None] * (rem_hi - rem_lo)[:, None, :]  # (n, 8, 3)
    return (lin[:, :, None, :] + rem[:, None, :, :]).reshape(len(m), 32, 3)


def choose_taylor(cells: Cells, aj: AffineJacobian) -> np.ndarray:
    """Per cell, whether `taylor_corners` is tighter than `box_corners` (either contains the
    cell's features; tighter = the smaller extent of J, each feature weighted by |A_k|)."""
    weight = np.abs(aj.A).reshape(3, -1).max(axis=1)
    ext_t = (np.ptp(taylor_corners(cells), axis=1) * weight).sum(1)
    ext_b = (np.ptp(box_corners(cells), axis=1) * weight).sum(1)
    return ext_t < ext_b


def corner_features(cells: Cells, aj: AffineJacobian) -> list[np.ndarray]:
    """Per cell the corner set `choose_taylor` picks, as a list of (k, 3) arrays."""
    boxes, taylor, use = box_corners(cells), taylor_corners(cells), choose_taylor(cells, aj)
    return [taylor[k] if use[k] else boxes[k] for k in range(len(cells))]


def _ranges_corners(box: Box) -> np.ndarray:
    """The 8 corners of the box of feature ranges over the whole box (for the interval matrix)."""
    flo, fhi = _ranges(np.array([[-box.x1_max, 0.0]]), np.array([[box.x1_max, box.x2_max]]))
    return np.where(_REM.astype(bool), fhi, flo)


def _hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of feature points (all points when degenerate)."""
    pts = np.unique(points.reshape(-1, 3), axis=0)
    varying = np.flatnonzero(np.ptp(pts, axis=0) > 0)
    if len(pts) <= 4 or varying.size < 3:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:
        return pts


# ---- weighted infinity-norm ---------------------------------------------------------------

def inf_measure(J: np.ndarray, r: float) -> np.ndarray:
    """mu_inf of D J D^-1 with D = diag(r, 1): per matrix, shape (...,)."""
    row1 = J[..., 0, 0] + np.abs(J[..., 0, 1]) * r
    row2 = J[..., 1, 1] + np.abs(J[..., 1, 0]) / r
    return np.maximum(row1, row2)


def inf_rate(mats: np.ndarray) -> tuple[float, float]:
    """(k, r): k = -min_r max_mats mu_inf(D J D^-1), the best rate of one diagonal weight.
    max over mats of row 1 increases with r and of row 2 decreases, so the optimum is where
    they cross (bisection on log r)."""
    d1, o1 = mats[:, 0, 0], np.abs(mats[:, 0, 1])
    d2, o2 = mats[:, 1, 1], np.abs(mats[:, 1, 0])

    def gap(logr: float) -> float:
        r = float(np.exp(logr))
        return float((d1 + o1 * r).max() - (d2 + o2 / r).max())

    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) < 0 else (lo, mid)
    r = float(np.exp(0.5 * (lo + hi)))
    return -float(inf_measure(mats, r).max()), r


# ---- weighted 2-norms (LMIs) --------------------------------------------------------------

class LMI:
    """max t s.t. tr P = 1, P >= 0, -(P J_v + J_v^T P) - 2 k P >= t I at every matrix J_v(c) =
    J_v(0) + c Ac.  t > 0 iff contracting with rate > k.  In Clarabel's standard form directly
    (`conic`): the cone rows are linear in x = (p11, p12, p22, t), their coefficients affine in
    (c, k) and assembled in numpy for each solve."""

    def __init__(self, j0: np.ndarray, ac: np.ndarray, diagonal: bool) -> None:
        self.j0, self.ac, self.diagonal = np.asarray(j0, dtype=float), np.asarray(ac, dtype=float), diagonal
        self.rejected: list[str] = []  # statuses other than solved, each counted as infeasible

    def _program(self, c: float, k: float) -> conic.Program:
        """x = (p11, p12, p22, t), without p12 for a diagonal P: tr P = 1, P >= 0, then the
        constraint of each matrix."""
        j = self.j0 + c * self.ac
        e = conic.basis(self.diagonal)
        pj = e[None] @ j[:, None]  # (matrices, entries of P, 2, 2): E_i J
        coef = -(pj + np.swapaxes(pj, -1, -2)) - 2 * k * e[None]
        minus_t = np.broadcast_to(-np.eye(2), (len(j), 1, 2, 2))
        head = np.concatenate([e, np.zeros((1, 2, 2))])[None]  # P >= 0
        a, b = conic.psd_rows(np.zeros((len(j) + 1, 2, 2)), np.concatenate([head, np.concatenate([coef, minus_t], 1)]))
        n = len(e) + 1
        return conic.Program(c=np.r_[np.zeros(n - 1), -1.0], eq_a=np.r_[np.trace(e, axis1=1, axis2=2), 0.0],
                             eq_b=np.ones(1), le_a=np.zeros((0, n)), le_b=np.zeros(0), psd_a=a, psd_b=b)

    def margin(self, c: float, k: float) -> tuple[float | None, np.ndarray | None]:
        """(t*, P) or (None, None) when the solver does not report 'solved'."""
        x = self._program(float(c), float(k)).solve("the contraction weights")
        if isinstance(x, str):
            self.rejected.append(x)
            return None, None
        return float(x[-1]), np.einsum("i,ijk->jk", x[:-1], conic.basis(self.diagonal))


ACTIVE_ABOVE = 600  # more matrices than this: the LMI by constraint generation (`ActiveLMI`)
ACTIVE_START = 64  # ... its first working set (the worst at P = I / 2), and at most this many added per round


def lmi_margins(p: np.ndarray, mats: np.ndarray, k: float) -> np.ndarray:
    """lambda_min(-(P J + J^T P) - 2 k P) at each matrix J (..., 2, 2), in closed form."""
    q = -(p @ mats + np.swapaxes(p @ mats, -1, -2)) - 2 * k * p
    half_tr, half_gap = 0.5 * (q[..., 0, 0] + q[..., 1, 1]), 0.5 * (q[..., 0, 0] - q[..., 1, 1])
    return half_tr - np.hypot(half_gap, q[..., 0, 1])


class ActiveLMI:
    """`LMI` over many matrices by constraint generation: the program is solved over a working
    set, its P is checked on every matrix (closed-form eigenvalues), and the worst violators
    join the working set until P holds on all of them or the working set is infeasible.  The
    same decisions as `LMI` over all matrices: infeasible on a subset is infeasible on all, and
    a P is returned only with its margin on all (at most the subset's optimum).  The working
    set persists across calls (a bisection's solves share their binding matrices)."""

    def __init__(self, j0: np.ndarray, ac: np.ndarray, diagonal: bool) -> None:
        self.j0, self.ac, self.diagonal = j0, ac, diagonal
        self.active = np.zeros(len(j0), dtype=bool)
        self.rejected: list[str] = []
        self._lmi: LMI | None = None

    def _add(self, margins: np.ndarray) -> int:
        """The worst matrices outside the working set join it (at the start any, later only
        violators); how many joined."""
        order = np.argsort(np.where(self.active, np.inf, margins))[:ACTIVE_START]
        new = order[~self.active[order]]
        new = new[margins[new] <= LMI_TOL] if self.active.any() else new
        self.active[new] = True
        self._lmi = None if new.size else self._lmi
        return int(new.size)

    def margin(self, c: float, k: float) -> tuple[float | None, np.ndarray | None]:
        mats = self.j0 + c * self.ac
        if not self.active.any():
            self._add(lmi_margins(0.5 * np.eye(2), mats, k))
        while True:
            if self._lmi is None:
                self._lmi = LMI(self.j0[self.active], self.ac, self.diagonal)
                self._lmi.rejected = self.rejected
            t, p = self._lmi.margin(c, k)
            if t is None or p is None or t <= LMI_TOL:
                return t, p
            margins = lmi_margins(p, mats, k)
            if margins.min() > LMI_TOL or not self._add(margins):  # nothing left to add: the margin decides
                return min(t, float(margins.min())), p


def make_lmi(j0: np.ndarray, ac: np.ndarray, diagonal: bool) -> LMI | ActiveLMI:
    """The weight program over the matrices j0 + c ac: all at once, or by constraint generation
    when there are many (the sampled threshold's thousands of points)."""
    return (ActiveLMI if len(j0) > ACTIVE_ABOVE else LMI)(j0, ac, diagonal)


def lmi_rate(lmi: LMI | ActiveLMI, mats: np.ndarray, c: float, tol: float = 1e-5) -> tuple[float, np.ndarray | None]:
    """Largest k (bisection, quasi-convex) with a feasible P; k <= -max spectral abscissa."""
    k_hi = -float(np.max(np.linalg.eigvals(mats).real))
    t0, p0 = lmi.margin(c, 0.0)
    if k_hi <= 0 or t0 is None or t0 <= LMI_TOL:
        return (0.0 if t0 is not None and abs(t0) <= LMI_TOL else -np.inf), None
    lo, hi, best = 0.0, k_hi, p0
    while hi - lo > tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        t, p = lmi.margin(c, mid)
        if t is not None and t > LMI_TOL:
            lo, best = mid, p
        else:
            hi = mid
    return lo, best


def best_weight(norm: Norm, j0: np.ndarray, ac: np.ndarray, c: float) -> tuple[float, Any]:
    """(best rate k, weight) for the matrices j0 + c ac: r = d1/d2 for inf-diag, else P."""
    mats = j0 + c * ac
    if norm == "inf-diag":
        return inf_rate(mats)
    return lmi_rate(make_lmi(j0, ac, norm == "2-diag"), mats, c)


def least_c(norm: Norm, j0: np.ndarray, ac: np.ndarray, c_max: float = 1e6,
            rtol: float = 1e-6, rejected: list[str] | None = None,
            guess: float | None = None) -> tuple[float | None, Any]:
    """The least c >= 0 at which one weight makes every matrix j0 + c ac contract (rate > 0),
    by bisection (monotone when ac = -s I), with that weight; (None, None) if c_max fails.
    `guess` (e.g. the last round's answer) brackets the bisection near it, which saves the
    solves from 0 up.  Solver statuses other than optimal (counted as infeasible) are
    appended to `rejected`."""
    lmi = None if norm == "inf-diag" else make_lmi(j0, ac, norm == "2-diag")
    try:
        return _bisect_c(lmi, j0, ac, c_max, rtol, guess)
    finally:
        if lmi is not None and rejected is not None:
            rejected.extend(lmi.rejected)


BRACKET_STEPS = (0.98, 0.9, 0.5)  # from a guess that holds, the trial strengths below it (as fractions; else 0)


def _bisect_c(lmi: LMI | ActiveLMI | None, j0: np.ndarray, ac: np.ndarray, c_max: float, rtol: float,
              guess: float | None) -> tuple[float | None, Any]:
    """`least_c` with its LMI built (None: the inf-norm, measured directly)."""
    def ok(c: float) -> tuple[bool, Any]:
        if lmi is None:
            k, r = inf_rate(j0 + c * ac)
            return k > 1e-12, r
        t, p = lmi.margin(c, 0.0)
        return t is not None and t > LMI_TOL, p

    good, w = ok(0.0)
    if good:
        return 0.0, w
    hi = guess if guess is not None and guess > 0 else 1.0
    while not (res := ok(hi))[0]:
        hi *= 2
        if hi > c_max:
            return None, None
    lo, w = 0.0, res[1]
    if guess is not None and guess > 0:
        for f in BRACKET_STEPS:
            good, wm = ok(hi * f)
            if not good:
                lo = hi * f
                break
            hi, w = hi * f, wm
    progress.step("contraction: bisecting the least strength", detail=f"[{lo:.6g}, {hi:.6g}]")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        good, wm = ok(mid)
        lo, hi, w = (lo, mid, wm) if good else (mid, hi, w)
    return hi, w


def interval_matrix_majorant(aj: AffineJacobian, box: Box, c: float) -> np.ndarray:
    """Entrywise bounds over the box (an interval matrix: each entry bounded separately),
    folded into the Metzler majorant [[sup J11, sup|J12|], [sup|J21|, sup J22]]."""
    j = aj.at(c, _ranges_corners(box))
    absmax = np.abs(j).max(axis=0)
    return np.array([[[j[:, 0, 0].max(), absmax[0, 1]], [absmax[1, 0], j[:, 1, 1].max()]]])


def measure_on_points(norm: Norm, weight: Any, J: np.ndarray) -> np.ndarray:
    """The exact matrix measure at each Jacobian (floats, for sampling and figures)."""
    if norm == "inf-diag":
        return inf_measure(J, float(weight))
    L = np.linalg.cholesky(weight)
    M = L.T @ J @ np.linalg.inv(L).T
    return np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))[..., -1]
