"""Beyond QUAD: the disagreement bounded by a sum-of-squares proof that dV/dt <= -lam V + mu.

With V(x) = sum_i N_i (x_i - m)^T Q (x_i - m), m = sum_i N_i x_i / sum_i N_i (the weighted mean,
which the coupling leaves alone), suppose that for every network state in the box B
(|x_i1| <= p_M, |x_i2| <= v_M for every node), exactly,

    -dV/dt - lam V + mu = sigma_0(x) + sum_k sigma_k(x) (b_k^2 - x_k^2)                    (S)

with sums of squares sigma (the S-procedure for the box).  Then dV/dt <= -lam V + mu on B, so
along any solution that stays in B, V(t) <= e^(-lam t) V(0) + (mu / lam)(1 - e^(-lam t)) and

    lim sup eta <= eps = sqrt(mu / (lam N_min lambda_min(Q)))

(eta of eq. gbseqdef uses the unweighted mean, which minimises the sum of squared deviations,
so eta^2 <= sum_i |x_i - m|^2 <= V / (N_min lambda_min(Q))).  dV/dt = grad V . F with F the
network's polynomial field (eq. networkeq, every coupling's edge response exact), so the
heterogeneity enters where it acts, not through QUAD's bounds of the node field over the box
(M-bar) and of the nodes' differences: at strong coupling eps is several times smaller.

The certificate is conditional on the box (the states are assumed to stay in it), as QUAD's on
a given box.  Found in floats (`verified.sos.solve`: mu minimised at a few lam, the best lam
re-solved at mu raised by SLACK with the largest margin) and checked exactly
(`verified.sos.check`): only a checked identity gives an eps.  Q (`metric`): the identity, or
for partial-state coupling the form in which the coupling damps (any Q > 0 is valid; the
choice decides only how tight eps is).
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from hkbproof.bounds.energy import _exact, _scaled, exact_edge_response, pow2_scale
from hkbproof.bounds.energy_set import _q, symbols
from hkbproof.bounds.node import acceleration
from hkbproof.model.couplings import PartialState
from hkbproof.model.network import Box, Network
from hkbproof.progress import step
from hkbproof.verified import sos
from hkbproof.verified.intervals import arb, upper

MAX_NODES = 6  # the degree-4 block has 1 + 2N (2N + 1) / 2 monomials: 79 at N = 6 (10-20 s a solve)
LAM_FRACTIONS = (0.9, 0.75)  # lam tried, as fractions of the sampled decay rate of V on the box
SLACK = (Fraction(101, 100), Fraction(105, 100))  # mu raised by these before the margin solve, in turn
SAMPLES = 20000  # box states sampled for the decay rate (a float estimate: it only picks lam)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SosBound:
    """lim sup eta <= epsilon on the box (conditional), with lam, mu, the check's detail; or
    epsilon None and why."""

    epsilon: float | None
    lam: float | None
    mu: float | None
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def applies(network: Network) -> str | None:
    """None when the certificate can be tried, else why not."""
    if network.N > MAX_NODES:
        return f"offered up to {MAX_NODES} nodes (the program has N^2 Gram entries per monomial), the network has " \
               f"{network.N}"
    if network.entrainment is not None and network.entrainment.amplitude > 0:
        return "does not take the entrainment (its input is not polynomial)"
    if network.coupling.kind == "nc":
        return "needs a coupling"
    return None


def metric(network: Network) -> tuple[Fraction, Fraction, Fraction]:
    """Q = (q11, q12, q22): the identity, except for partial-state coupling, whose Gamma = ((0, 0),
    (c1, c2)) makes sym(Q Gamma) semidefinite only for q12 = q22 c1 / c2; there Q = ((r^2 + 1, r),
    (r, 1)), r = c1 / c2 (q11 does not meet Gamma; the coupling then damps c1 x1 + c2 x2)."""
    c = network.coupling
    if isinstance(c, PartialState) and c.c2 > 0:
        r = Fraction(c.c1) / Fraction(c.c2)
        return r * r + 1, r, Fraction(1)
    return Fraction(1), Fraction(0), Fraction(1)


def _lambda_min(q: tuple[Fraction, Fraction, Fraction]) -> arb:
    """The smallest eigenvalue of Q, an arb ball."""
    q11, q12, q22 = (arb(x.numerator) / arb(x.denominator) for x in q)
    return (q11 + q22) / 2 - (((q11 - q22) / 2) ** 2 + q12**2).sqrt()


def polynomials(network: Network) -> tuple[sp.Expr, sp.Expr]:
    """(V, dV/dt) of the module docstring with Q = `metric`, exact sympy polynomials in x{i}_1, x{i}_2."""
    n = network.N
    p, v = symbols(n)
    adj = np.asarray(network.adjacency.todense() if hasattr(network.adjacency, "todense") else network.adjacency)
    counts = [_q(float(c)) for c in network.neighbour_counts]  # N_i, the coupling's normalisation
    d1, d2 = sp.symbols("d1 d2")
    psi = [sp.expand(e) for e in exact_edge_response(network.coupling, d1, d2)]
    field = []
    for i in range(n):
        al, be, ga, om = (_q(getattr(network, k)[i]) for k in ("alpha", "beta", "gamma", "omega"))
        u = [-sum((_q(adj[i, j]) * e.subs({d1: p[i] - p[j], d2: v[i] - v[j]}, simultaneous=True)
                   for j in range(n) if adj[i, j]), sp.Integer(0)) / counts[i] for e in psi]
        field.append((v[i] + u[0], acceleration((al, be, ga, om**2), p[i], v[i], lambda x: x**2) + u[1]))
    total = sum(counts)
    mp = sum(c * x for c, x in zip(counts, p, strict=True)) / total
    mv = sum(c * x for c, x in zip(counts, v, strict=True)) / total
    q11, q12, q22 = (sp.Rational(x) for x in metric(network))
    V = sp.expand(sum(c * (q11 * (p[i] - mp) ** 2 + 2 * q12 * (p[i] - mp) * (v[i] - mv) + q22 * (v[i] - mv) ** 2)
                      for i, c in enumerate(counts)))
    dV = sp.expand(sum(sp.diff(V, p[i]) * field[i][0] + sp.diff(V, v[i]) * field[i][1] for i in range(n)))
    return V, dV


def problem(network: Network, V: sp.Expr, dV: sp.Expr, lam: Fraction, box: Box) -> sos.SosProblem:
    """(S) with mu the free coefficient, in the variables scaled by powers of two (exact)."""
    n, m = network.N, 2 * network.N
    p, v = symbols(n)
    sc = _scaled(n, (pow2_scale(box.x1_max), pow2_scale(box.x2_max)))

    def mono(*k: int) -> sos.Monomial:
        return sos.monomial(m, *k)

    target = _exact(-dV - sp.Rational(lam) * V, (*p, *v), sc)
    even = (mono(), *(mono(i, j) for i in range(m) for j in range(i, m)))  # V and the field are even and odd
    odd = tuple(mono(i) for i in range(m))
    blocks = [sos.Block(basis=even, weight=sos.constant(m, 1)), sos.Block(basis=odd, weight=sos.constant(m, 1))]
    ends = [Fraction(box.x1_max)] * n + [Fraction(box.x2_max)] * n
    for k in range(m):
        weight = {mono(): (ends[k] / sc[k]) ** 2, mono(k, k): Fraction(-1)}
        blocks += [sos.Block(basis=(mono(),), weight=weight), sos.Block(basis=odd, weight=weight)]
    return sos.SosProblem(target=target, free_basis=(mono(),), free_weight={mono(): Fraction(-1)},
                          blocks=tuple(blocks))


def sampled_decay(network: Network, V: sp.Expr, dV: sp.Expr, box: Box, seed: int = 0) -> float:
    """A float estimate of the decay rate -dV/dt / V where the disagreement is large (V at least a
    quarter of its sampled maximum) on the box: only where lam is tried."""
    p, v = symbols(network.N)
    f = sp.lambdify([(*p, *v)], (V, dV), "numpy")
    ends = np.array([box.x1_max] * network.N + [box.x2_max] * network.N)
    x = np.random.default_rng(seed).uniform(-1.0, 1.0, (SAMPLES, ends.size)) * ends
    val, rate = (np.asarray(a, dtype=float) for a in f(x.T))
    big = val >= 0.25 * val.max()
    return float(np.min(-rate[big] / val[big]))


def sos_epsilon(network: Network, box: Box) -> SosBound:
    """The certified eps of the module docstring at the network's coupling, on the box."""
    why = applies(network)
    if why is not None:
        return SosBound(epsilon=None, lam=None, mu=None, detail=why)
    V, dV = polynomials(network)
    decay = sampled_decay(network, V, dV, box)
    if decay <= 0:
        return SosBound(epsilon=None, lam=None, mu=None, detail=(
            f"the coupling does not make V decay where the disagreement is large (sampled rate {decay:.3g})"))
    best: tuple[float, Fraction, Fraction, sos.SosProblem] | None = None
    for frac in LAM_FRACTIONS:
        lam = Fraction(decay * frac).limit_denominator(1000)
        prob = problem(network, V, dV, lam, box)
        sol = sos.solve(prob, cost=[1.0], floor=1e-7)
        if sol.status != "optimal" or not sol.free[0] > 0:
            continue
        mu = Fraction(float(sol.free[0]))
        if best is None or float(mu / lam) < best[0]:
            best = (float(mu / lam), lam, mu, prob)
    if best is None:
        return SosBound(epsilon=None, lam=None, mu=None, detail=f"no sum-of-squares proposal at lam = "
                        f"{', '.join(f'{f:g}' for f in LAM_FRACTIONS)} x the sampled decay rate {decay:.3g}")
    _, lam, mu0, prob = best
    m, q = 2 * network.N, metric(network)
    reason = ""
    for slack in SLACK:
        mu = (mu0 * slack).limit_denominator(10**9) + Fraction(1, 10**9)
        fixed = sos.SosProblem(target=sos.plus(prob.target, sos.constant(m, mu)), free_basis=(),
                               free_weight={sos.monomial(m): Fraction(1)}, blocks=prob.blocks)
        ok, reason = sos.check(fixed, sos.solve(fixed))
        if ok:
            n_min = arb(float(network.neighbour_counts.min()))
            eps = upper((arb(mu.numerator) / arb(mu.denominator) * arb(lam.denominator)
                         / (arb(lam.numerator) * n_min * _lambda_min(q))).sqrt())
            return SosBound(epsilon=eps, lam=float(lam), mu=float(mu), detail=(
                f"dV/dt <= -{float(lam):.4g} V + {float(mu):.4g} on the box, V = sum_i N_i (x_i - m)^T Q (x_i - m), "
                f"(q11, q12, q22) = ({', '.join(f'{float(x):.4g}' for x in q)}) (sum of squares, checked exactly: "
                f"{reason})"))
    return SosBound(epsilon=None, lam=float(lam), mu=None, detail=f"the exact check failed: {reason}")


def least_sos_scale(network: Network, direction: Any, box: Box, level: float, start: float,
                    down: float = 1.5, steps: int = 8, refine: int = 2) -> tuple[float | None, SosBound | None, str]:
    """The least scale, walking down from `start` by factors `down` and then bisecting `refine`
    times in log scale, at which the certified eps is at most `level`: (scale, its bound, how
    the walk went).  None when even `start` is not certified below the level."""
    tried = 0

    def at(s: float) -> SosBound:
        nonlocal tried
        tried += 1
        step("sum-of-squares bound", tried, steps + refine + 1, detail=f"s = {s:.4g}")
        return sos_epsilon(network.replace(coupling=direction.with_scale(s)), box)

    good = at(start)
    if good.epsilon is None or good.epsilon > level:
        return None, good, f"not certified at QUAD's scale {start:.4g} ({good.detail if good.epsilon is None else ''}" \
                           f"{'' if good.epsilon is None else f'ε = {good.epsilon:.4g}'})"
    hi, lo = start, None
    for _ in range(steps):
        s = hi / down
        b = at(s)
        if b.epsilon is None or b.epsilon > level:
            lo = s
            break
        hi, good = s, b
    if lo is not None:
        for _ in range(refine):
            s = math.sqrt(lo * hi)
            b = at(s)
            if b.epsilon is not None and b.epsilon <= level:
                hi, good = s, b
            else:
                lo = s
    return hi, good, (f"walked down from QUAD's scale {start:.4g} by factors {down:g}, then bisected {refine} times"
                      + ("" if lo is None else f"; fails at {lo:.4g}"))
