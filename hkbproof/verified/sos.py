"""Sum-of-squares certificates: found in floats by cvxpy + Clarabel, checked exactly.

A certificate is a polynomial identity

    target(x) = sum_k y_k b_k(x) g_free(x) + sum_j w_j e_j(x) + sum_m z_m(x)^T G_m z_m(x) g_m(x),

with free coefficients y_k and w_j, Gram matrices G_m and fixed polynomials g_m (1 for a plain sum
of squares, B^2 - v_j^2 for a constraint that holds on the set) and e_j (a family the target may
draw on, e.g. the parts of a Lyapunov function whose weights are to be chosen).  If every G_m is
positive definite then, wherever g_free = 0 and every g_m >= 0, target(x) - sum_j w_j e_j(x) >=
sum over the blocks with g_m = 1 of lambda_min(G_m) |z_m(x)|^2 > 0 (each such basis contains the
monomial 1).

The solver's numbers are never trusted.  `check` takes the float y and G as the exact
rationals they are, computes the residual polynomial target - (right-hand side) exactly
(Fractions), places each residual coefficient on one Gram entry of a plain block whose basis
product gives that monomial, and proves each G_m plus its placed residual positive definite
(`verified.intervals.prove_positive_definite`, with the residual as the entry error).  A tampered
certificate (a changed multiplier, target or level) leaves a residual that no positive
definite margin absorbs, or a monomial that no block can hold, and is rejected.

Polynomials are dicts {exponent tuple: Fraction}; `from_sympy` converts exact sympy Polys.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sps

from hkbproof.errors import solver_warnings
from hkbproof.verified.intervals import prove_positive_definite

Monomial = tuple[int, ...]
Poly = dict[Monomial, Fraction]


def from_sympy(poly: Any) -> Poly:
    """An exact Poly from a sympy Poly over QQ (or ZZ)."""
    return {m: Fraction(int(c.p), int(c.q)) for m, c in poly.as_dict().items()}


def monomial(n: int, *indices: int) -> Monomial:
    """The exponent tuple of prod_k x_{indices[k]} in n variables."""
    z = [0] * n
    for k in indices:
        z[k] += 1
    return tuple(z)


def _add(a: Monomial, b: Monomial) -> Monomial:
    return tuple(i + j for i, j in zip(a, b, strict=True))


def times(p: Poly, q: Poly) -> Poly:
    out: Poly = {}
    for ma, ca in p.items():
        for mb, cb in q.items():
            m = _add(ma, mb)
            out[m] = out.get(m, Fraction(0)) + ca * cb
    return out


def plus(*polys: Poly, scale: Sequence[Fraction | int] | None = None) -> Poly:
    out: Poly = {}
    for k, p in enumerate(polys):
        s = Fraction(1) if scale is None else Fraction(scale[k])
        for m, c in p.items():
            out[m] = out.get(m, Fraction(0)) + s * c
    return out


def constant(n: int, value: Fraction | int) -> Poly:
    return {monomial(n): Fraction(value)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Block:
    """z^T G z * weight: `basis` the monomials z, `weight` the polynomial g (1 for a plain sum of squares)."""

    basis: tuple[Monomial, ...]
    weight: Poly

    @property
    def plain(self) -> bool:
        return len(self.weight) == 1 and all(e == 0 for e in next(iter(self.weight))) and \
            next(iter(self.weight.values())) == 1


@dataclasses.dataclass(frozen=True, kw_only=True)
class SosProblem:
    """target = sum_k y_k free_basis[k] * free_weight + sum_j w_j extra[j] + sum_m blocks[m]
    (y and w free, every G_m PD)."""

    target: Poly
    free_basis: tuple[Monomial, ...]
    free_weight: Poly
    blocks: tuple[Block, ...]
    extra: tuple[Poly, ...] = ()

    def free_polynomials(self) -> list[Poly]:
        """The polynomial each free coefficient multiplies, y first, then w."""
        return [times({b: Fraction(1)}, self.free_weight) for b in self.free_basis] + list(self.extra)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SosSolution:
    """The solver's proposal (floats): free coefficients (y, then w), Gram matrices, the smallest
    eigenvalue margin t it reached (every G_m >= t I) and its status."""

    free: np.ndarray
    grams: tuple[np.ndarray, ...]
    margin: float
    status: str
    seconds: float


def _gram_map(basis: Sequence[Monomial], weight: Poly, row: dict[Monomial, int]) -> tuple[list[int], list[int],
                                                                                            list[float]]:
    """The linear map vec(G) (column-major) -> coefficients of z^T G z * weight."""
    n = len(basis)
    rows, cols, vals = [], [], []
    for a in range(n):
        for b in range(n):
            m = _add(basis[a], basis[b])
            for mw, cw in weight.items():
                rows.append(row.setdefault(_add(m, mw), len(row)))
                cols.append(a + b * n)
                vals.append(float(cw))
    return rows, cols, vals


def solve(problem: SosProblem, cost: Sequence[float] | None = None, floor: float = 1e-4,
          restrict: Callable[[cp.Variable], list[Any]] | None = None) -> SosSolution:
    """Maximise the margin t (every G_m >= t I, t <= 1) subject to the identity, by Clarabel;
    with `cost`, minimise cost . (y, w) with every G_m >= floor I instead; `restrict` adds
    constraints on (y, w).  The result is a proposal only: `check` decides."""
    row: dict[Monomial, int] = {}
    parts: list[tuple[tuple[list[int], list[int], list[float]], Any]] = []
    frees = problem.free_polynomials()
    y = cp.Variable(len(frees))
    fr, fc, fv = [], [], []
    for k, poly in enumerate(frees):
        for m, c in poly.items():
            fr.append(row.setdefault(m, len(row)))
            fc.append(k)
            fv.append(float(c))
    parts.append(((fr, fc, fv), y))
    t = cp.Variable()
    grams = []
    cons = [t <= 1, *(restrict(y) if restrict is not None else [])]
    for blk in problem.blocks:
        g = cp.Variable((len(blk.basis),) * 2, symmetric=True)
        grams.append(g)
        parts.append((_gram_map(blk.basis, blk.weight, row), cp.vec(g, order="F")))
        cons.append(g >> t * np.eye(len(blk.basis)))
    for m in problem.target:
        row.setdefault(m, len(row))
    rhs = np.zeros(len(row))
    for m, c in problem.target.items():
        rhs[row[m]] = float(c)
    expr = sum(sps.csr_array((v, (r, c)), shape=(len(row), var.shape[0])) @ var for (r, c, v), var in parts)
    if cost is not None:
        cons.append(t == floor)
    objective = cp.Maximize(t) if cost is None else cp.Minimize(np.asarray(cost, dtype=float) @ y)
    prob = cp.Problem(objective, [*cons, expr == rhs])
    with solver_warnings("cvxpy/Clarabel, the sum-of-squares program"):  # the status carries it, `check` decides
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            pass  # the status stays unsolved: no proposal
    ok = prob.status in ("optimal", "optimal_inaccurate") and t.value is not None
    return SosSolution(free=np.asarray(y.value if ok else np.zeros(y.shape), dtype=float),
                       grams=tuple(np.asarray(g.value if ok else np.zeros(g.shape), dtype=float) for g in grams),
                       margin=float(t.value) if ok and t.value is not None else -math.inf, status=str(prob.status),
                       seconds=float(getattr(prob.solver_stats, "solve_time", None) or 0.0))


def _right_hand_side(problem: SosProblem, sol: SosSolution) -> Poly:
    """sum_k y_k b_k g_free + sum_j w_j e_j + sum_m z_m^T G_m z_m g_m, exactly (the floats as rationals)."""
    out: Poly = {}
    for poly, yk in zip(problem.free_polynomials(), sol.free, strict=True):
        out = plus(out, poly, scale=(1, Fraction(float(yk))))
    for blk, g in zip(problem.blocks, sol.grams, strict=True):
        quad: Poly = {}
        n = len(blk.basis)
        for i in range(n):
            for j in range(n):
                m = _add(blk.basis[i], blk.basis[j])
                quad[m] = quad.get(m, Fraction(0)) + Fraction(float(g[i, j]))
        out = plus(out, times(quad, blk.weight))
    return out


def _round_up(x: Fraction) -> float:
    f = float(abs(x))
    return f if Fraction(f) >= abs(x) else math.nextafter(f, math.inf)


def check(problem: SosProblem, sol: SosSolution) -> tuple[bool, str]:
    """Is the identity, with every Gram matrix positive definite, proven?  Exact rational
    residual, placed on the plain blocks' entries as an entry error, then the arb-verified
    Cholesky of `verified.intervals.prove_positive_definite` on every block."""
    if len(sol.grams) != len(problem.blocks) or len(sol.free) != len(problem.free_basis) + len(problem.extra):
        return False, "the certificate's shapes do not match the problem"
    if not all(np.all(np.isfinite(g)) for g in sol.grams) or not np.all(np.isfinite(sol.free)):
        return False, "the certificate has non-finite entries"
    if not any(blk.plain and any(not any(m) for m in blk.basis) for blk in problem.blocks):
        return False, "no sum-of-squares block holds the monomial 1, so positivity would not be strict"
    residual = plus(problem.target, _right_hand_side(problem, sol), scale=(1, -1))
    errors = [np.zeros(g.shape) for g in sol.grams]
    slots: dict[Monomial, tuple[int, int, int]] = {}
    for k, blk in enumerate(problem.blocks):
        if blk.plain:
            for a in range(len(blk.basis)):
                for b in range(a, len(blk.basis)):
                    slots.setdefault(_add(blk.basis[a], blk.basis[b]), (k, a, b))
    worst = 0.0
    for m, c in residual.items():
        if c == 0:
            continue
        if m not in slots:
            return False, f"the residual has the monomial {m}, which no sum-of-squares block can hold"
        k, a, b = slots[m]
        e = _round_up(c if a == b else c / 2)
        errors[k][a, b] += e
        if a != b:
            errors[k][b, a] += e
        worst = max(worst, float(abs(c)))
    for k, (blk, g) in enumerate(zip(problem.blocks, sol.grams, strict=True)):
        # the rounding of the summed errors is covered by one more ulp per entry
        err = np.nextafter(errors[k], np.inf) if errors[k].any() else 0.0
        if not prove_positive_definite(g, entry_error=err):
            kind = "sum of squares" if blk.plain else "multiplier"
            return False, f"block {k} ({kind}, {len(blk.basis)} x {len(blk.basis)}) is not proven positive definite"
    return True, (f"identity exact up to a residual of at most {worst:.1e} per coefficient, absorbed; "
                  f"{len(problem.blocks)} Gram matrices proven positive definite")
