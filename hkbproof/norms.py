"""Rigorous contraction checks of a 2x2 virtual-system Jacobian over a box of states.

The Jacobian of the virtual system (eq. jacVS for fsc) is affine in the coupling strength c
and in the features f = (z1 z2, z1^2, z2^2):  J(z, c) = A0 + c Ac + sum_k f_k(z) A_k.
Over the box |z1| <= z1_max, |z2| <= z2_max one constant weight or metric must serve at
every attainable Jacobian (definition eq. ContrDef).  Matrix measures are convex in J, so the
supremum over the attainable set equals the maximum over the vertices of its convex hull;
we take the hull of a fine sample and then re-check every certificate independently:

* on a fine grid of the box (numpy, exact measure at each point), and
* soundly, by interval arithmetic on an adaptive subdivision of the box.

Norms: 'inf-diag' |D x|_inf (mu = max(J11 + |J12| r, J22 + |J21| / r), r = d1/d2),
'2-diag' and '2-full' |x|_P = sqrt(x^T P x) (mu_P(J) <= -k iff P J + J^T P <= -2 k P).
The LMIs are solved by cvxpy with Clarabel named explicitly; a status other than 'optimal'
counts as 'not certified'.  2x2 PSD constraints are written as second-order cones.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
from scipy.spatial import ConvexHull, QhullError

Norm = Literal["inf-diag", "2-diag", "2-full"]
NORMS: tuple[Norm, ...] = ("inf-diag", "2-diag", "2-full")
LMI_TOL = 1e-7  # solver margins below this are treated as zero (Clarabel's accuracy ~1e-8)
RATE_FRACTION = 0.9  # rate claimed = this fraction of the solver's rate: the margin re-checked


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class AffineJacobian:
    """J(z, c) = A0 + c Ac + z1 z2 A[0] + z1^2 A[1] + z2^2 A[2] (all 2x2, numeric)."""

    A0: np.ndarray
    Ac: np.ndarray
    A: np.ndarray  # (3, 2, 2)

    def at(self, c: float, feats: np.ndarray) -> np.ndarray:
        """Jacobians at feature points feats (..., 3) -> (..., 2, 2)."""
        return self.A0 + c * self.Ac + np.tensordot(feats, self.A, axes=(-1, 0))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Box:
    z1_max: float
    z2_max: float

    def __post_init__(self) -> None:
        for name in ("z1_max", "z2_max"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite non-negative bound, got {v}")


def features(z1: np.ndarray, z2: np.ndarray) -> np.ndarray:
    return np.stack([z1 * z2, z1**2, z2**2], axis=-1)


def grid_features(box: Box, n: int = 201) -> np.ndarray:
    """Features on an n x n grid of the box; z -> -z leaves them unchanged, so half the box
    (z2 >= 0) is enough."""
    g1 = np.linspace(-box.z1_max, box.z1_max, n)
    g2 = np.linspace(0.0, box.z2_max, n)
    a, b = np.meshgrid(g1, g2, indexing="ij")
    return features(a.ravel(), b.ravel())


def hull_vertices(aj: AffineJacobian, box: Box, n: int = 201) -> np.ndarray:
    """Feature points whose Jacobians are the vertices of the convex hull of the sampled
    attainable Jacobians (c shifts all of them equally, so the hull does not depend on c)."""
    f = grid_features(box, n)
    flat = aj.at(0.0, f).reshape(len(f), 4)
    varying = np.flatnonzero(np.ptp(flat, axis=0) > 1e-14 * (1 + np.abs(flat).max()))
    if varying.size == 0:
        return f[:1]
    pts = flat[:, varying]
    if varying.size == 1:
        return f[[int(np.argmin(pts)), int(np.argmax(pts))]]
    try:
        return f[ConvexHull(pts).vertices]
    except QhullError:  # degenerate (e.g. a zero bound): the sample itself is a valid set
        return f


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

class _LMI:
    """max t s.t. tr P = 1, P >= 0, -(P J_v + J_v^T P) - 2 k P >= t I at every vertex v, with
    c and k as cvxpy parameters (compiled once).  t > 0 iff contracting with rate > k."""

    def __init__(self, aj: AffineJacobian, verts: np.ndarray, diagonal: bool) -> None:
        import cvxpy as cp  # heavy: only when an LMI is built, so the symbolic report stays fast

        j0 = aj.at(0.0, verts)
        self.c = cp.Parameter(nonneg=True)
        self.k = cp.Parameter()
        p11, p22 = cp.Variable(), cp.Variable()
        p12 = cp.Constant(0.0) if diagonal else cp.Variable()
        t = cp.Variable()
        ac = aj.Ac

        def e(i: int, j: int, p: Any) -> Any:  # p * J_ij at all vertices, c as a parameter
            return p * j0[:, i, j] + self.c * (p * ac[i, j])

        q11 = -2 * (e(0, 0, p11) + e(1, 0, p12)) - 2 * self.k * p11 - t
        q22 = -2 * (e(0, 1, p12) + e(1, 1, p22)) - 2 * self.k * p22 - t
        q12 = -(e(0, 1, p11) + e(1, 1, p12) + e(0, 0, p12) + e(1, 0, p22)) - 2 * self.k * p12
        cons = [p11 + p22 == 1,
                cp.SOC(p11 + p22, cp.hstack([2 * p12, p11 - p22])),
                cp.SOC(q11 + q22, cp.vstack([2 * q12, q11 - q22]), axis=0)]
        self.problem = cp.Problem(cp.Maximize(t), cons)
        self.vars = (p11, p12, p22, t)

    def margin(self, c: float, k: float) -> tuple[float | None, np.ndarray | None]:
        """(t*, P) or (None, None) when the solver fails or is not 'optimal'."""
        import cvxpy as cp

        self.c.value, self.k.value = float(c), float(k)
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None, None
        if self.problem.status != cp.OPTIMAL:
            return None, None
        p11, p12, p22, t = (float(np.asarray(v.value)) for v in self.vars)
        return t, np.array([[p11, p12], [p12, p22]])


def lmi_rate(lmi: _LMI, mats: np.ndarray, c: float, tol: float = 1e-5) -> tuple[float, np.ndarray | None]:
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


# ---- the three norms behind one interface -------------------------------------------------

@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Problem:
    """The vertices of the attainable set of one box, ready for any norm."""

    aj: AffineJacobian
    box: Box
    verts: np.ndarray
    lmis: dict[str, _LMI]

    @classmethod
    def build(cls, aj: AffineJacobian, box: Box, n: int = 201) -> Problem:
        verts = hull_vertices(aj, box, n)
        return cls(aj=aj, box=box, verts=verts,
                   lmis={"2-diag": _LMI(aj, verts, True), "2-full": _LMI(aj, verts, False)})

    def rate(self, norm: Norm, c: float) -> tuple[float, Any]:
        """(best rate k, weight): weight is r = d1/d2 for inf-diag, else P (or None)."""
        mats = self.aj.at(c, self.verts)
        if norm == "inf-diag":
            return inf_rate(mats)
        return lmi_rate(self.lmis[norm], mats, c)

    def contracting(self, norm: Norm, c: float) -> bool:
        if norm == "inf-diag":
            return self.rate(norm, c)[0] > 1e-9
        t, _ = self.lmis[norm].margin(c, 0.0)
        return t is not None and t > LMI_TOL


def bisect_threshold(pred: Any, c_hi: float = 1.0, c_max: float = 1e6, rtol: float = 1e-5) -> float | None:
    """Smallest c >= 0 with pred(c) (pred monotone: true above a threshold), or None if even
    c_max fails.  Returns the upper end of the final bracket (where pred holds)."""
    if pred(0.0):
        return 0.0
    while not pred(c_hi):
        c_hi *= 2
        if c_hi > c_max:
            return None
    lo = 0.0
    while c_hi - lo > rtol * max(c_hi, 1e-9):
        mid = 0.5 * (lo + c_hi)
        lo, c_hi = (lo, mid) if pred(mid) else (mid, c_hi)
    return c_hi


def interval_matrix_majorant(aj: AffineJacobian, box: Box, c: float) -> np.ndarray:
    """Entrywise bounds over the box (an interval matrix: each entry bounded separately),
    folded into the Metzler majorant [[sup J11, sup|J12|], [sup|J21|, sup J22]]."""
    lo, hi = _entry_bounds(aj, c, *_feature_intervals(np.array([[-box.z1_max, box.z1_max]]),
                                                       np.array([[-box.z2_max, box.z2_max]])))
    absmax = np.maximum(np.abs(lo), np.abs(hi))
    return np.array([[[hi[0, 0, 0], absmax[0, 0, 1]], [absmax[0, 1, 0], hi[0, 1, 1]]]])


# ---- independent re-checks ---------------------------------------------------------------

def measure_on_points(norm: Norm, weight: Any, J: np.ndarray) -> np.ndarray:
    """The exact matrix measure at each Jacobian (the re-check, independent of the solver)."""
    if norm == "inf-diag":
        return inf_measure(J, float(weight))
    L = np.linalg.cholesky(weight)
    Li = np.linalg.inv(L)
    # mu_P(J) = lambda_max of the symmetric part of L^T J L^-T  (P = L L^T)
    M = L.T @ J @ Li.T
    return np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))[..., -1]


def _imul(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    prods = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    return prods.min(axis=0), prods.max(axis=0)


def _isq(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sq_lo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(lo**2, hi**2))
    return sq_lo, np.maximum(lo**2, hi**2)


def _feature_intervals(i1: np.ndarray, i2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact ranges of z1 z2, z1^2, z2^2 on each cell [i1] x [i2] -> (lo, hi) of shape (n, 3)."""
    p = _imul(i1[:, 0], i1[:, 1], i2[:, 0], i2[:, 1])
    q, w = _isq(i1[:, 0], i1[:, 1]), _isq(i2[:, 0], i2[:, 1])
    return np.stack([p[0], q[0], w[0]], 1), np.stack([p[1], q[1], w[1]], 1)


def _affine_bounds(const: np.ndarray, coef: np.ndarray, flo: np.ndarray,
                   fhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval of const + sum_k f_k coef[k] with f_k in [flo, fhi]; const, coef[k] any shape."""
    shape = (flo.shape[0], *const.shape)
    lo, hi = np.broadcast_to(const, shape).copy(), np.broadcast_to(const, shape).copy()
    for k in range(coef.shape[0]):
        a = coef[k][None]
        fl = flo[:, k].reshape(-1, *([1] * const.ndim))
        fh = fhi[:, k].reshape(-1, *([1] * const.ndim))
        lo += np.minimum(a * fl, a * fh)
        hi += np.maximum(a * fl, a * fh)
    return lo, hi


def _entry_bounds(aj: AffineJacobian, c: float, flo: np.ndarray, fhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _affine_bounds(aj.A0 + c * aj.Ac, aj.A, flo, fhi)


def _cells_ok(norm: Norm, weight: Any, aj: AffineJacobian, c: float, k: float,
              i1: np.ndarray, i2: np.ndarray) -> np.ndarray:
    """Sound per-cell test of mu(J) <= -k on every cell."""
    flo, fhi = _feature_intervals(i1, i2)
    if norm == "inf-diag":
        lo, hi = _entry_bounds(aj, c, flo, fhi)
        r = float(weight)
        amax = np.maximum(np.abs(lo), np.abs(hi))
        return (hi[:, 0, 0] + amax[:, 0, 1] * r <= -k) & (hi[:, 1, 1] + amax[:, 1, 0] / r <= -k)
    P = np.asarray(weight)
    # Q(z) = -(P J + J^T P) - 2 k P is affine in the features: bound each entry directly
    def q_of(m: np.ndarray) -> np.ndarray:
        return -(P @ m + m.T @ P)
    q0 = q_of(aj.A0 + c * aj.Ac) - 2 * k * P
    qk = np.stack([q_of(aj.A[j]) for j in range(3)])
    lo, hi = _affine_bounds(q0, qk, flo, fhi)
    off = np.maximum(np.abs(lo[:, 0, 1]), np.abs(hi[:, 0, 1]))
    return (lo[:, 0, 0] > 0) & (lo[:, 1, 1] > 0) & (lo[:, 0, 0] * lo[:, 1, 1] - off**2 > 0)


def interval_check(norm: Norm, weight: Any, aj: AffineJacobian, box: Box, c: float, k: float,
                   n0: int = 32, max_depth: int = 12, max_cells: int = 400_000) -> tuple[bool, int]:
    """Sound check that mu(J(z, c)) <= -k on the whole box (half box z2 >= 0 suffices by
    symmetry): cells that fail are split in four, up to max_depth levels.  (ok, cells used)."""
    e1 = np.linspace(-box.z1_max, box.z1_max, n0 + 1)
    e2 = np.linspace(0.0, box.z2_max, n0 + 1)
    a, b = np.meshgrid(np.arange(n0), np.arange(n0), indexing="ij")
    i1 = np.stack([e1[a.ravel()], e1[a.ravel() + 1]], 1)
    i2 = np.stack([e2[b.ravel()], e2[b.ravel() + 1]], 1)
    used = 0
    for _ in range(max_depth + 1):
        used += len(i1)
        ok = _cells_ok(norm, weight, aj, c, k, i1, i2)
        i1, i2 = i1[~ok], i2[~ok]
        if len(i1) == 0:
            return True, used
        if 4 * len(i1) > max_cells:
            return False, used
        m1, m2 = i1.mean(1), i2.mean(1)
        halves1 = [np.stack([i1[:, 0], m1], 1), np.stack([m1, i1[:, 1]], 1)]
        halves2 = [np.stack([i2[:, 0], m2], 1), np.stack([m2, i2[:, 1]], 1)]
        i1 = np.concatenate([h for h in halves1 for _ in (0, 1)])
        i2 = np.concatenate([h for _ in (0, 1) for h in halves2])
    return False, used
