"""Positions under a velocity coupling (HKB with a, b <= 0; PSC with c1 = 0): a network energy
whose coupling only dissipates, with a sum-of-squares certificate checked exactly.

There the node-wise small gain cannot close (no product of node sets is invariant:
`bounds.study.BoundsStudy.product_obstruction`) and the network function of `bounds.network` needs a
linear coupling.  The coupling's velocity part is u_i2 = -(1/N_i) sum_j a_ij kappa(d_ij) (v_i - v_j),
d_ij = p_i - p_j, kappa >= 0 (`Coupling.aligns_velocities`).  For a symmetric graph take

    V(x) = sum_i N_i W_i(p_i, v_i) + (lambda / 2) sum_ij a_ij K(p_i - p_j),   K(d) = int_0^d s kappa(s) ds,
    W_i = v^2 / 2 + lambda p v + omega_i^2 p^2 / 2 + lambda alpha_i p^4 / 4 - lambda gamma_i p^2 / 2.

Along the network's field, exactly,

    dV/dt = sum_i N_i h_i(p_i, v_i) - (1/2) sum_ij a_ij kappa(d_ij) (v_i - v_j)^2,
    h_i = -lambda omega_i^2 p^2 - (alpha_i p^2 + beta_i v^2 - gamma_i - lambda) v^2 - lambda beta_i p v^3:

the N_i cancel the coupling's 1/N_i, K's derivative cancels the coupling's work on lambda p v,
and what is left of the coupling dissipates.  sympy derives dV/dt from the field itself (the
identity above is not assumed), in exact rationals of the network's floats.

The claim proven is dV/dt < 0 on {V = R} within the velocity strip |v_i| <= B of
`bounds.strip`, by a certificate (`verified.sos`)

    -dV/dt = s(x) (V - R) + sum_j sigma_j(x) (B^2 - v_j^2) + sigma_0(x),

s = s_0 + p^T S p free, sigma_j = q_j + x^T Q_j x, sigma_0 a sum of squares over the monomials
{1, x_i x_j} and {x_i, p_i p_j p_k} (everything here is even in x, so the two parities
separate), every Gram matrix positive definite: the residual of the float proposal is
computed exactly and absorbed (`verified.sos.check`).  With the strip, the set {V <= R} and strip is
forward invariant (THEOREM_ENERGY), and each node's position is bounded on it by
N_k W_k <= R - sum_{j != k} N_j min W_j (K >= 0), a quartic in p_k solved in arb.

The level R is proposed by a float estimate (`bounds.energy_search`: the largest level where
a local search finds dV/dt >= 0 on {V = R} in the strip) and raised until the certificate is
proven.  The program's size grows as N^3 (the cubic monomials), so the method is offered up to
MAX_NODES nodes.  The largest position bounds are then tightened by a second, smaller SOS
program each (max p_k^2 on the set, `position_problem`), checked the same way.
"""

from __future__ import annotations

import dataclasses
import math
import types
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from hkbproof.bounds.energy_set import _q, symbols
from hkbproof.model.network import Network
from hkbproof.verified import sos
from hkbproof.verified.intervals import arb, upper

LAMBDA = Fraction(1, 20)  # the weight of the cross term p v; 0.1 needs a higher level on paper-6 (SOS margin)
RAISES = (1.15, 1.4, 1.8)  # levels tried, as multiples of the estimated critical level
MAX_NODES = 6  # the cubic block has N (N + 1) (N + 2) / 6 + 2 N monomials (68 at N = 6: a minute in Clarabel)



def applies(network: Network) -> str | None:
    """None when the method applies, else why not."""
    d1, d2 = sp.symbols("d1 d2")
    psi1, psi2 = network.coupling.edge_response(d1, d2)
    if network.N > MAX_NODES:
        return f"offered up to {MAX_NODES} nodes (the program grows as N^3), the network has {network.N}"
    if not network.coupling.aligns_velocities() or sp.simplify(psi1) != 0 or sp.diff(psi2, d2, 2) != 0:
        return "needs a coupling of the velocities alone, u_i2 = -(1/N_i) sum_j a_ij kappa(d) (v_i - v_j), kappa >= 0"
    if network.entrainment is not None and network.entrainment.amplitude > 0:
        return "does not take the entrainment (its input is not polynomial)"
    adj = np.asarray(network.adjacency.todense() if hasattr(network.adjacency, "todense") else network.adjacency)
    if not np.array_equal(adj, adj.T):
        return "needs a symmetric graph (the coupling's work cancels pairwise)"
    if not np.all(network.alpha > 0):
        return "needs alpha_i > 0 at every node"
    return None


def exact_edge_response(coupling: Any, d1: sp.Expr, d2: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """The coupling's edge response psi(d1, d2) as exact sympy expressions: its strengths the
    exact rationals of their floats before any product (c a and c b of HKB are exact, not the
    floats' products rounded)."""
    def exact(v: Any) -> Any:
        return _q(v) if isinstance(v, float) else tuple(exact(w) for w in v) if isinstance(v, tuple) else v

    fields = types.SimpleNamespace(**{f.name: exact(getattr(coupling, f.name)) for f in dataclasses.fields(coupling)})
    first, second = type(coupling).edge_response(fields, d1, d2)
    return sp.sympify(first), sp.sympify(second)


def _exact_edge_response(coupling: Any, d1: sp.Symbol) -> sp.Expr:
    """kappa(d1), the velocity part of the coupling's edge response at D2 = 1 (exact)."""
    return exact_edge_response(coupling, d1, sp.Integer(1))[1]


def energy(network: Network, lam: Fraction = LAMBDA) -> tuple[sp.Expr, sp.Expr]:
    """(V, dV/dt) as exact sympy expressions; dV/dt = grad V . f with f the network's field."""
    n = network.N
    p, v = symbols(n)
    lm = sp.Rational(lam)
    adj = np.asarray(network.adjacency.todense() if hasattr(network.adjacency, "todense") else network.adjacency)
    counts = network.neighbour_counts
    s, d1 = sp.symbols("s d1")
    kappa = sp.expand(_exact_edge_response(network.coupling, d1)).subs(d1, s)
    big_k = sp.integrate(s * kappa, (s, 0, d1))
    pars = [(_q(network.alpha[i]), _q(network.beta[i]), _q(network.gamma[i]), _q(network.omega[i])) for i in range(n)]
    V = sp.Integer(0)
    field = []
    for i, (al, be, ga, om) in enumerate(pars):
        ni = int(counts[i])
        V += ni * (v[i] ** 2 / 2 + lm * p[i] * v[i] + om**2 * p[i] ** 2 / 2 + lm * al * p[i] ** 4 / 4
                   - lm * ga * p[i] ** 2 / 2)
        u = -sum((_q(adj[i, j]) * kappa.subs(s, p[i] - p[j]) * (v[i] - v[j]) for j in range(n) if adj[i, j]),
                 sp.Integer(0)) / ni
        field.append(-(al * p[i] ** 2 + be * v[i] ** 2 - ga) * v[i] - om**2 * p[i] + u)
    V += lm / 2 * sum((_q(adj[i, j]) * big_k.subs(d1, p[i] - p[j]) for i in range(n) for j in range(n) if adj[i, j]),
                      sp.Integer(0))
    dV = sum((sp.diff(V, p[i]) * v[i] + sp.diff(V, v[i]) * field[i] for i in range(n)), sp.Integer(0))
    return sp.expand(V), sp.expand(dV)


def _exact(expr: sp.Expr, gens: tuple[sp.Symbol, ...], scale: tuple[Fraction, ...]) -> sos.Poly:
    poly = sos.from_sympy(sp.Poly(expr, *gens, domain="QQ"))
    return {m: c * math.prod((s**e for s, e in zip(scale, m, strict=True)), start=Fraction(1)) for m, c in poly.items()}


def _scaled(n: int, scale: tuple[float, float]) -> tuple[Fraction, ...]:
    return (Fraction(scale[0]),) * n + (Fraction(scale[1]),) * n


def _strip_blocks(n: int, strip: float, sc: tuple[Fraction, ...]) -> list[sos.Block]:
    """sigma_j (B^2 - v_j^2) with sigma_j = q_j + x^T Q_j x, in the scaled variables."""
    m = 2 * n
    linear = tuple(sos.monomial(m, i) for i in range(m))
    blocks = []
    for j in range(n):
        weight = {sos.monomial(m): (Fraction(strip) / sc[n + j]) ** 2, sos.monomial(m, n + j, n + j): Fraction(-1)}
        blocks += [sos.Block(basis=(sos.monomial(m),), weight=weight), sos.Block(basis=linear, weight=weight)]
    return blocks


def sos_problem(V: sp.Expr, dV: sp.Expr, n: int, level: float, strip: float,
                scale: tuple[float, float]) -> sos.SosProblem:
    """The identity of the module docstring in the scaled variables p = scale[0] y_p,
    v = scale[1] y_v (exact: the scales are powers of two)."""
    p, v = symbols(n)
    sc = _scaled(n, scale)
    m = 2 * n

    def mono(*k: int) -> sos.Monomial:
        return sos.monomial(m, *k)

    target = sos.plus(_exact(dV, (*p, *v), sc), scale=(-1,))
    free_weight = sos.plus(_exact(V, (*p, *v), sc), sos.constant(m, Fraction(level)), scale=(1, -1))
    free_basis = (mono(), *(mono(i, j) for i in range(n) for j in range(i, n)))
    even = (mono(), *(mono(i, j) for i in range(m) for j in range(i, m)))
    odd = (*(mono(i) for i in range(m)), *(mono(i, j, k) for i in range(n) for j in range(i, n) for k in range(j, n)))
    blocks = [sos.Block(basis=even, weight=sos.constant(m, 1)), sos.Block(basis=odd, weight=sos.constant(m, 1)),
              *_strip_blocks(n, strip, sc)]
    return sos.SosProblem(target=target, free_basis=free_basis, free_weight=free_weight, blocks=tuple(blocks))


def position_problem(V: sp.Expr, n: int, k: int, level: float, strip: float,
                     scale: tuple[float, float]) -> sos.SosProblem:
    """P^2 - y_k^2 = tau (R - V) + sum_j sigma_j (B^2 - v_j^2) + sigma_0, tau >= 0, with y = P^2
    the free coefficient (to be minimised): then |p_k| <= scale[0] P on {V <= R} and the strip."""
    p, v = symbols(n)
    sc = _scaled(n, scale)
    m = 2 * n
    one = sos.monomial(m)
    even = (one, *(sos.monomial(m, i, j) for i in range(m) for j in range(i, m)))
    below = sos.plus(sos.constant(m, Fraction(level)), _exact(V, (*p, *v), sc), scale=(1, -1))
    blocks = [sos.Block(basis=even, weight=sos.constant(m, 1)),
              sos.Block(basis=tuple(sos.monomial(m, i) for i in range(m)), weight=sos.constant(m, 1)),
              sos.Block(basis=(one,), weight=below), *_strip_blocks(n, strip, sc)]
    return sos.SosProblem(target={sos.monomial(m, k, k): Fraction(-1)}, free_basis=(one,),
                          free_weight=sos.constant(m, -1), blocks=tuple(blocks))


def sos_position_bound(V: sp.Expr, n: int, k: int, level: float, strip: float,
                       scale: tuple[float, float]) -> float | None:
    """A proven bound of |p_k| on {V <= level} and the strip by `position_problem` (the
    solver's P^2 raised by 1e-6 relative for slack, then checked exactly), or None."""
    prob = position_problem(V, n, k, level, strip, scale)
    sol = sos.solve(prob, cost=[1.0])
    if not math.isfinite(sol.margin) or not sol.free[0] > 0:
        return None
    sol = dataclasses.replace(sol, free=np.array([float(sol.free[0]) * (1 + 1e-6) + 1e-9]))
    if not sos.check(prob, sol)[0]:
        return None
    return upper(arb(float(sol.free[0])).sqrt() * arb(scale[0]))


def node_position_bounds(network: Network, level: float, lam: Fraction = LAMBDA) -> list[float]:
    """Per node, a proven bound of |p_k| on {V <= level}: V >= sum_i N_i g_i(p_i) with
    g_i = min over v of W_i = c_i p^2 / 2 + lam alpha_i p^4 / 4, c_i = omega_i^2 - lam gamma_i - lam^2,
    and K >= 0, so N_k g_k(p_k) <= level - sum_{j != k} N_j min g_j; solved in arb."""
    lm = arb(lam.numerator) / lam.denominator
    counts = network.neighbour_counts
    coef, quart, mins = [], [], []
    for i in range(network.N):
        c = arb(float(network.omega[i])) ** 2 - lm * arb(float(network.gamma[i])) - lm * lm
        q = lm * arb(float(network.alpha[i])) / 4
        coef.append(c)
        quart.append(q)
        # min over p of c p^2 / 2 + q p^4 = -c^2 / (16 q) when c < 0, else 0
        mins.append(arb(0) if c > 0 else -(c * c) / (16 * q))
    total = sum((int(counts[j]) * mins[j] for j in range(network.N)), arb(0))
    out = []
    for k in range(network.N):
        budget = (arb(level) - (total - int(counts[k]) * mins[k])) / int(counts[k])
        c, q = coef[k], quart[k]
        # q y^2 + (c / 2) y - budget = 0, y = p^2
        y = (-c / 2 + (c * c / 4 + 4 * q * budget).sqrt()) / (2 * q)
        out.append(math.sqrt(upper(y)) * (1 + 1e-12))
    return out


def position_bounds(network: Network, V: sp.Expr, level: float, strip: float, lam: Fraction = LAMBDA
                    ) -> list[float]:
    """Per node a proven bound of |p_k| on the set: the quartic bound of `node_position_bounds`
    for all, tightened by `sos_position_bound` for the largest ones in turn until the largest
    tightened bound exceeds every untightened one (so the box's p_M is the SOS bound)."""
    out = node_position_bounds(network, level, lam)
    scale = (pow2_scale(max(out)), pow2_scale(strip))
    done: set[int] = set()
    while True:
        k = max((i for i in range(network.N) if i not in done), key=lambda i: out[i], default=None)
        if k is None or (done and max(out[i] for i in done) >= out[k]):
            return out
        tight = sos_position_bound(V, network.N, k, level, strip, scale)
        if tight is not None:
            out[k] = min(out[k], tight)
        done.add(k)


def pow2_scale(x: float) -> float:
    """The power of two at or above x: exact scales for the SOS programs."""
    return float(2.0 ** math.ceil(math.log2(max(x, 1e-3))))
