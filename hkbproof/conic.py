"""Small semidefinite programs over 2 x 2 matrices, in Clarabel's standard form directly.

Every program of the toolkit's certificates (the contraction weights, the QUAD conditions) is
linear in a few scalars x with constraints "a 2 x 2 symmetric matrix affine in x is positive
semidefinite".  A 2 x 2 symmetric M is PSD iff m11 + m22 >= |(2 m12, m11 - m22)|, a
second-order cone of dimension 3, so the program is

    min c.x  s.t.  b - A x in {0}^e x R+^l x SOC(3)^m

which Clarabel takes as it is: no modelling layer (cvxpy cost 2-3 times the solve on these
tiny programs).  A solver's answer is never a proof: `solve` returns x only for the status
`Solved` (anything else, `AlmostSolved` included, is returned as its name), and every caller
re-checks what it keeps in closed form or interval arithmetic.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from hkbproof.errors import solver_warnings


def basis(diagonal: bool) -> np.ndarray:
    """The symmetric 2 x 2 matrices whose coefficients are a matrix variable's scalars: (p11,
    p12, p22), or (p11, p22) for a diagonal one.  M(x) = sum_i x_i basis[i]."""
    full = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]])
    return full[[0, 2]] if diagonal else full


def psd_rows(const: np.ndarray, coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with b - A x = (m11 + m22, 2 m12, m11 - m22) of each M_j(x) = const_j + sum_i
    x_i coef_j,i, stacked: const (m, 2, 2), coef (m, n, 2, 2) -> A (3 m, n), b (3 m).  The
    off-diagonal is the mean of the two entries (an affine expression need not be symmetric
    to the last bit)."""
    def cone(m: np.ndarray) -> np.ndarray:
        return np.stack([m[..., 0, 0] + m[..., 1, 1], m[..., 0, 1] + m[..., 1, 0], m[..., 0, 0] - m[..., 1, 1]], 1)

    b = cone(np.asarray(const, dtype=float)).reshape(-1)
    a = -cone(np.asarray(coef, dtype=float))  # (m, 3, n)
    return a.reshape(-1, a.shape[-1]), b


@functools.lru_cache(maxsize=64)
def _no_quadratic(n: int) -> object:
    """The zero n x n objective matrix (the programs are linear; Clarabel only reads it)."""
    from scipy import sparse

    return sparse.csc_matrix((n, n))


def _csc(a: np.ndarray) -> object:
    """The CSC matrix of the dense a: its nonzeros column by column, rows ascending (what
    scipy's conversion from a dense array gives, without its cost on thousands of tiny programs)."""
    from scipy import sparse

    cols, rows = np.nonzero(a.T)  # column-major: by column, then row
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=a.shape[1]))])
    return sparse.csc_matrix((a[rows, cols], rows, indptr), shape=a.shape)


@dataclasses.dataclass(frozen=True)
class Program:
    """min c.x s.t. eq_a x = eq_b, le_a x <= le_b, and the PSD rows (`psd_rows`)."""

    c: np.ndarray
    eq_a: np.ndarray
    eq_b: np.ndarray
    le_a: np.ndarray
    le_b: np.ndarray
    psd_a: np.ndarray
    psd_b: np.ndarray

    def solve(self, what: str) -> np.ndarray | str:
        """x, or the reason there is none: Clarabel's status when it is not `Solved`, or
        non-finite data (never passed to the solver).  `what` names the program in the
        notes its warnings become (`solver_warnings`)."""
        import clarabel

        a = np.concatenate([self.eq_a.reshape(-1, self.c.size), self.le_a.reshape(-1, self.c.size), self.psd_a])
        b = np.concatenate([self.eq_b, self.le_b, self.psd_b])
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(self.c))):
            return "non-finite data"
        cones = [clarabel.SecondOrderConeT(3)] * (self.psd_b.size // 3)
        if self.le_b.size:
            cones.insert(0, clarabel.NonnegativeConeT(self.le_b.size))
        if self.eq_b.size:
            cones.insert(0, clarabel.ZeroConeT(self.eq_b.size))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        n = self.c.size
        with solver_warnings(f"Clarabel, {what}"):  # the status below decides
            sol = clarabel.DefaultSolver(_no_quadratic(n), self.c, _csc(a), b, cones, settings).solve()
        if sol.status != clarabel.SolverStatus.Solved:
            return str(sol.status)
        x = np.array(sol.x, dtype=float)
        return x if np.all(np.isfinite(x)) else "non-finite solution"
