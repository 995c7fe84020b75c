"""Theorem 1 [ctheorythm] evaluated with numbers: the interval of eq. (24) [coupStrenCT2], whether
the paper's conditions (CFS) hold at a coupling on a box, the virtual-system Jacobian as a
numeric affine map, and its spectral abscissa (a positive one means no norm contracts)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp

from hkbproof.contraction.norms import AffineJacobian, features
from hkbproof.contraction.rdb09 import RdB09Result
from hkbproof.contraction.virtual import (
    N_sym,
    VirtualSystem,
    alpha_avg,
    beta_avg,
    c,
    gamma_avg,
    omega_avg,
    z1,
    z1_max,
    z2,
    z2_max,
)
from hkbproof.model.network import Box


@dataclasses.dataclass(frozen=True, kw_only=True)
class TheoremCheck:
    """Eq. coupStrenCT2 (the RdB09 branch the paper keeps), symbolic and evaluated."""

    c_lower: sp.Expr | None
    c_upper: sp.Expr | None
    c_lower_value: float | None
    c_upper_value: float | None
    interval_empty: bool | None
    holds_at_c: bool | None  # the worst-case CFS hold at the chosen c
    pointwise_at_c: bool | None  # the CFS before the worst case, on a grid of the box

    def to_dict(self) -> dict[str, Any]:
        return {
            "c_lower": None if self.c_lower is None else str(self.c_lower),
            "c_upper": None if self.c_upper is None else str(self.c_upper),
            "c_lower_value": self.c_lower_value, "c_upper_value": self.c_upper_value,
            "interval_empty": self.interval_empty, "cfs_hold_at_c": self.holds_at_c,
            "cfs_hold_pointwise_at_c": self.pointwise_at_c,
        }


def numeric_subs(params: dict[str, float], N: int) -> dict[sp.Symbol, Any]:
    return {alpha_avg: params["alpha"], beta_avg: params["beta"], gamma_avg: params["gamma"],
            omega_avg: params["omega"], N_sym: N}


def evaluate_theorem(rd: RdB09Result, params: dict[str, float] | None, zmax: tuple[float, float] | None,
                     N: int | sp.Symbol, c_val: float | None) -> TheoremCheck:
    """Both ends of eq. coupStrenCT2 for the averaged parameters and bounds zmax = (z1_max,
    z2_max) (zero bounds allowed: the interval's floor), and whether c_val satisfies the CFS."""
    br = rd.paper_branch
    lower = None if br is None else br.c_lower
    upper = None if br is None else br.c_upper
    if params is None or zmax is None or br is None or not isinstance(N, int):
        return TheoremCheck(c_lower=lower, c_upper=upper, c_lower_value=None, c_upper_value=None,
                            interval_empty=None, holds_at_c=None, pointwise_at_c=None)
    subs = numeric_subs(params, N) | {z1_max: zmax[0], z2_max: zmax[1]}
    lo = float(lower.subs(subs)) if lower is not None else -np.inf
    hi = float(upper.subs(subs)) if upper is not None else np.inf
    holds = pointwise = None
    if c_val is not None:
        holds = bool(lo < c_val < hi)
        g1, g2 = np.meshgrid(np.linspace(-zmax[0], zmax[0], 161), np.linspace(-zmax[1], zmax[1], 161))
        ok = np.ones(g1.shape, dtype=bool)
        for rel in br.relations:
            f = sp.lambdify((z1, z2), rel.subs(subs | {c: c_val}), "numpy")
            ok &= np.broadcast_to(np.asarray(f(g1, g2), dtype=bool), g1.shape)
        pointwise = bool(ok.all())
    return TheoremCheck(c_lower=lower, c_upper=upper, c_lower_value=lo, c_upper_value=hi,
                        interval_empty=bool(lo >= hi), holds_at_c=holds, pointwise_at_c=pointwise)


def affine_jacobian(vs: VirtualSystem, params: dict[str, float]) -> AffineJacobian:
    """Numeric A0, Ac, A_k of J = A0 + c Ac + z1 z2 A_0 + z1^2 A_1 + z2^2 A_2 (fsc only).  The
    parameters enter as the exact rationals of their floats, so every coefficient is exact
    (e.g. -N/(N - 1) = -7/6, not fl(7/6)); each is stored as its nearest float with a radius
    that bounds the difference (`_rounded`)."""
    if vs.coupling != "fsc" or not isinstance(vs.N, int):
        raise ValueError("affine_jacobian: rigorous checks need fsc and an integer N")
    exact = {s: sp.Rational(v) if isinstance(v, float) else v for s, v in numeric_subs(params, vs.N).items()}
    jac = vs.jacobian.subs(exact)
    A0, Ac, A = np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((3, 2, 2))
    radius = np.zeros((5, 2, 2))
    monos = {(1, 1): 0, (2, 0): 1, (0, 2): 2}
    for i in range(2):
        for j in range(2):
            e = sp.expand(jac[i, j])
            Ac[i, j], radius[1, i, j] = _rounded(sp.diff(e, c))
            for (p, q), k in sp.Poly(e.subs(c, 0), z1, z2).terms():
                if (p, q) == (0, 0):
                    A0[i, j], radius[0, i, j] = _rounded(k)
                elif (p, q) in monos:
                    A[monos[(p, q)], i, j], radius[2 + monos[(p, q)], i, j] = _rounded(k)
                else:
                    raise ValueError(f"J({i + 1},{j + 1}) has the monomial z1^{p} z2^{q}: not affine in the features")
    return AffineJacobian(A0=A0, Ac=Ac, A=A, radius=radius)


def _rounded(k: Any) -> tuple[float, float]:
    """(the float nearest the exact coefficient k, a radius >= |k - that float|): exact for a
    rational k; for an irrational one (a square root) from 40 digits, doubled."""
    value = float(k)
    gap = sp.simplify(k - sp.Rational(value))
    if gap == 0:
        return value, 0.0
    size = abs(gap) if gap.is_Rational else 2 * abs(sp.N(gap, 40))
    return value, float(np.nextafter(float(size), np.inf))


def spectral_abscissa(aj: AffineJacobian, box: Box, c_val: float, n: int = 201) -> tuple[float, float, float]:
    """max Re lambda(J(z, c)) on a grid of the box and where: every matrix measure is at least
    the spectral abscissa, so a positive value means no norm at all contracts."""
    g1, g2 = np.meshgrid(np.linspace(-box.x1_max, box.x1_max, n), np.linspace(-box.x2_max, box.x2_max, n))
    z = np.stack([g1.ravel(), g2.ravel()], 1)
    ev = np.linalg.eigvals(aj.at(c_val, features(z[:, 0], z[:, 1]))).real.max(axis=1)
    k = int(np.argmax(ev))
    return float(ev[k]), float(z[k, 0]), float(z[k, 1])
