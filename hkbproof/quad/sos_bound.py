"""Beyond QUAD: the disagreement bounded by a sum-of-squares proof that dV/dt <= -lam V + mu.

With V(x) = sum_i N_i (x_i - m)^T Q (x_i - m), m = sum_i N_i x_i / sum_i N_i (the weighted mean,
which the coupling leaves alone), suppose that for every network state in a region R (`Region`:
node i in {form_k(x_i) <= r_k for every k}), exactly,

    -dV/dt - lam V + mu = sigma_0(x) + sum_(i,k) sigma_ik(x) (r_k - form_k(x_i))               (S)

with sums of squares sigma (the S-procedure for R).  Then dV/dt <= -lam V + mu on R, so along
any solution that stays in R, V(t) <= e^(-lam t) V(0) + (mu / lam)(1 - e^(-lam t)) and

    lim sup eta <= eps = sqrt(mu / (lam N_min lambda_min(Q)))

(eta of eq. gbseqdef uses the unweighted mean, which minimises the sum of squared deviations,
so eta^2 <= sum_i |x_i - m|^2 <= V / (N_min lambda_min(Q))).  dV/dt = grad V . F with F the
network's polynomial field (eq. networkeq, every coupling's edge response exact), so the
heterogeneity enters where it acts, not through QUAD's bounds of the node field over the box
(M-bar) and of the nodes' differences: at strong coupling eps is several times smaller.

R is the box |x_i1| <= p_M, |x_i2| <= v_M (`box_region`: the bound is conditional on the box,
as QUAD's on a given box), or the set `hkbproof bounds` proves invariant (`proven_region`: its
box, and the partial-state parallelogram's slanted faces or each node's ellipse within it): then
nothing is assumed and the bound is proven.

Q is chosen by the program itself: (S) is linear in (Q, mu) at a fixed lam, so mu is minimised
over Q >= I (`_fit`), at decay rates lam walked and bisected for the least mu / (lam
lambda_min(Q)) (`_choose`).  A fixed Q cannot serve partial-state coupling: sym(Q Gamma) is
semidefinite only for q12 = q22 c1 / c2, and then the coupling damps one direction and leaves
the other to the nodes' own (expanding) dynamics, where the kinematics p' = v, seen by a free
q11, damp it too.  Everything found in floats (Clarabel; `optimal_inaccurate` is only a
proposal here) is rounded to rationals, re-solved at mu raised by SLACK with the largest margin
and checked exactly (`verified.sos.check`): only a checked identity gives an eps.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from typing import Any

import cvxpy as cp
import numpy as np
import sympy as sp

from hkbproof.bounds.energy import _exact, _scaled, exact_edge_response, pow2_scale
from hkbproof.bounds.energy_set import _q, symbols
from hkbproof.bounds.node import acceleration
from hkbproof.model.network import Box, Network
from hkbproof.progress import step
from hkbproof.verified import sos
from hkbproof.verified.intervals import arb, upper

MAX_NODES = 6  # the degree-4 block has 1 + 2N (2N + 1) / 2 monomials: 79 at N = 6 (10-20 s a solve)
LAM_START = Fraction(1, 2)  # the first decay rate tried (1/s) when neither a neighbouring scale nor sampling does
SAMPLES = 20000  # box states sampled for that suggestion (`sampled_rate`)
LAM_STEP = Fraction(2)  # the decay rates tried are LAM_START times powers of LAM_STEP ...
LAM_TRIES = 6  # ... at most this many, each a program with Q free
LAM_REFINE = 2  # then bisections towards the next rate up
SLACK = (Fraction(101, 100), Fraction(105, 100))  # mu raised by these before the margin solve, in turn
UNITS = ((Fraction(1), Fraction(0), Fraction(0)), (Fraction(0), Fraction(1), Fraction(0)),
         (Fraction(0), Fraction(0), Fraction(1)))  # Q = q11 U1 + q12 U2 + q22 U3

Form = tuple[Fraction, Fraction, Fraction]  # (a, b, c): the quadratic form a x1^2 + 2 b x1 x2 + c x2^2


@dataclasses.dataclass(frozen=True, kw_only=True)
class Region:
    """The set of network states on which the decrease is proven: node i's state in {x : form(x) <=
    r for every (form, r) in constraints[i]}, inside `box` (which sets the variables' scale)."""

    constraints: tuple[tuple[tuple[Form, Fraction], ...], ...]
    box: Box
    label: str

    @property
    def largest_norm(self) -> float:
        """sqrt(N (p_M^2 + v_M^2)), the largest state norm in the box: an eps at or above it says
        nothing the region does not."""
        return self.box.largest_norm(len(self.constraints))


def box_region(n: int, box: Box) -> Region:
    """|x_i1| <= p_M and |x_i2| <= v_M for every node."""
    sides = ((UNITS[0], Fraction(box.x1_max) ** 2), (UNITS[2], Fraction(box.x2_max) ** 2))
    return Region(constraints=(sides,) * n, box=box, label=f"the box p_M = {box.x1_max:.4g}, v_M = {box.x2_max:.4g}")


def proven_region(n: int, proof: Any) -> Region:
    """The proven invariant set of `bounds.prove.ProvenBounds` (proven): its box, and within it the
    parallelogram's slanted faces |c1 x1 + c2 x2| <= Z or each node's ellipse, where it has them."""
    from hkbproof.bounds.parallelogram import Parallelogram

    if not proof.proven or proof.box is None:
        raise ValueError("proven_region: the proof did not prove a box")
    region = box_region(n, proof.box)
    pi = proof.network_set
    if isinstance(pi, Parallelogram):
        c1, c2 = Fraction(pi.c1), Fraction(pi.c2)
        slant = ((c1 * c1, c1 * c2, c2 * c2), Fraction(pi.Z) ** 2)
        return dataclasses.replace(region, constraints=tuple((*c, slant) for c in region.constraints),
                                   label=f"the proven parallelogram |x1| <= {pi.X:.4g}, |{pi.c1:.4g} x1 + {pi.c2:.4g} "
                                         f"x2| <= {pi.Z:.4g} of every node")
    sets = [nb.set for nb in proof.nodes]
    if len(sets) == n and all(e is not None for e in sets):
        return dataclasses.replace(region, constraints=tuple(
            (*c, ((Fraction(e.q11), Fraction(e.q12), Fraction(e.q22)), Fraction(e.level)))
            for c, e in zip(region.constraints, sets, strict=True)), label="the proven ellipse of each node")
    box = proof.box
    return dataclasses.replace(region, label=f"the proven box p_M = {box.x1_max:.4g}, v_M = {box.x2_max:.4g}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SosBound:
    """lim sup eta <= epsilon on the region (conditional on staying in it), with lam, mu, Q, the
    check's detail; or epsilon None and why."""

    epsilon: float | None
    lam: float | None
    mu: float | None
    detail: str
    q: tuple[float, float, float] | None = None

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


def _lambda_min(q: Form) -> arb:
    """The smallest eigenvalue of Q, an arb ball."""
    q11, q12, q22 = (arb(x.numerator) / arb(x.denominator) for x in q)
    return (q11 + q22) / 2 - (((q11 - q22) / 2) ** 2 + q12**2).sqrt()


def polynomials(network: Network, q: Form) -> tuple[sp.Expr, sp.Expr]:
    """(V, dV/dt) of the module docstring with Q = ((q11, q12), (q12, q22)), exact sympy polynomials
    in x{i}_1, x{i}_2."""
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
    q11, q12, q22 = (sp.Rational(x) for x in q)
    V = sp.expand(sum(c * (q11 * (p[i] - mp) ** 2 + 2 * q12 * (p[i] - mp) * (v[i] - mv) + q22 * (v[i] - mv) ** 2)
                      for i, c in enumerate(counts)))
    dV = sp.expand(sum(sp.diff(V, p[i]) * field[i][0] + sp.diff(V, v[i]) * field[i][1] for i in range(n)))
    return V, dV


def _scale(region: Region) -> tuple[Fraction, ...]:
    return _scaled(len(region.constraints), (pow2_scale(region.box.x1_max), pow2_scale(region.box.x2_max)))


def _blocks(region: Region) -> tuple[sos.Block, ...]:
    """The sums of squares of (S): sigma_0 (even and odd parts) and, for every constraint r -
    form(x_i) >= 0 of the region, a multiplier c + (odd part)^2, in the scaled variables."""
    n = len(region.constraints)
    m, sc = 2 * n, _scale(region)

    def mono(*k: int) -> sos.Monomial:
        return sos.monomial(m, *k)

    even = (mono(), *(mono(i, j) for i in range(m) for j in range(i, m)))  # V and the field are even and odd
    odd = tuple(mono(i) for i in range(m))
    blocks = [sos.Block(basis=even, weight=sos.constant(m, 1)), sos.Block(basis=odd, weight=sos.constant(m, 1))]
    for i, node in enumerate(region.constraints):
        sp_, sv = sc[i], sc[n + i]
        for (a, b, c), r in node:  # 1 - form(x_i) / r: the same set, its multiplier's scale near 1
            weight = {mono(): Fraction(1), mono(i, i): -a * sp_ * sp_ / r, mono(i, n + i): -2 * b * sp_ * sv / r,
                      mono(n + i, n + i): -c * sv * sv / r}
            weight = {k: w for k, w in weight.items() if w != 0}
            blocks += [sos.Block(basis=(mono(),), weight=weight), sos.Block(basis=odd, weight=weight)]
    return tuple(blocks)


def problem(network: Network, V: sp.Expr, dV: sp.Expr, lam: Fraction, region: Region) -> sos.SosProblem:
    """(S) with mu the free coefficient, in the variables scaled by powers of two (exact)."""
    p, v = symbols(network.N)
    m = 2 * network.N
    target = _exact(-dV - sp.Rational(lam) * V, (*p, *v), _scale(region))
    return sos.SosProblem(target=target, free_basis=(sos.monomial(m),), free_weight={sos.monomial(m): Fraction(-1)},
                          blocks=_blocks(region))


@dataclasses.dataclass(frozen=True)
class _Fit:
    score: float  # mu / (lam lambda_min(Q)): eps^2 N_min
    lam: Fraction
    q: Form
    mu: float


def _fit(network: Network, parts: list[tuple[sp.Expr, sp.Expr]], region: Region, lam: Fraction) -> _Fit | None:
    """Q and mu minimising mu subject to (S) and Q >= I at the decay rate lam (floats: a proposal)."""
    p, v = symbols(network.N)
    m, sc = 2 * network.N, _scale(region)
    extra = tuple(_exact(dV + sp.Rational(lam) * V, (*p, *v), sc) for V, dV in parts)
    prob = sos.SosProblem(target={}, free_basis=(sos.monomial(m),), free_weight={sos.monomial(m): Fraction(-1)},
                          blocks=_blocks(region), extra=extra)
    sol = sos.solve(prob, cost=[1.0, 0.0, 0.0, 0.0], floor=1e-7,
                    restrict=lambda y: [cp.bmat([[y[1] - 1, y[2]], [y[2], y[3] - 1]]) >> 0])
    mu = float(sol.free[0])
    if sol.status not in ("optimal", "optimal_inaccurate") or not mu > 0:  # a proposal: `sos.check` decides
        return None
    q11, q12, q22 = (Fraction(float(x)).limit_denominator(10**6) for x in sol.free[1:])
    low = float(_lambda_min((q11, q12, q22)).mid())
    return None if not low > 0 else _Fit(score=mu / (float(lam) * low), lam=lam, q=(q11, q12, q22), mu=mu)


def _choose(network: Network, parts: list[tuple[sp.Expr, sp.Expr]], region: Region, hint: Fraction) -> _Fit | None:
    """The decay rate and Q with the least eps: lam walked from the hint by LAM_STEP, up while eps
    falls, else down, then LAM_REFINE bisections (in log scale) towards the next rate up, where
    eps turns sharply (lam meets the slowest decay the coupling can give)."""
    tried: dict[Fraction, _Fit | None] = {}

    def at(lam: Fraction) -> _Fit | None:
        if lam not in tried:
            tried[lam] = _fit(network, parts, region, lam)
        return tried[lam]

    def better(f: _Fit | None, than: _Fit | None) -> bool:
        return f is not None and (than is None or f.score < than.score)

    best = at(hint)
    for factor in (LAM_STEP, 1 / LAM_STEP):
        lam = hint
        while len(tried) < LAM_TRIES and better(f := at(lam := lam * factor), best):
            best = f
        if best is not None and best.lam != hint:
            break  # it improved upwards: the rates below only do worse
    if best is None:
        return None
    up = best.lam * LAM_STEP
    for _ in range(LAM_REFINE):
        mid = Fraction(math.sqrt(best.lam * up)).limit_denominator(1000)
        if (f := at(mid)) is not None and f.score < best.score:
            best = f
        else:
            up = mid
    return best


def sampled_rate(network: Network, parts: list[tuple[sp.Expr, sp.Expr]], box: Box, seed: int = 0) -> float:
    """A float estimate, only where the decay rates are first tried: 3/4 of the least -dV/dt / V with
    Q = I over SAMPLES states of the box where V is at least a quarter of its sampled maximum (the
    rate grows with full-state coupling, so a fixed start would waste the walk)."""
    p, v = symbols(network.N)
    f = sp.lambdify([(*p, *v)], (parts[0][0] + parts[2][0], parts[0][1] + parts[2][1]), "numpy")
    ends = np.array([box.x1_max] * network.N + [box.x2_max] * network.N)
    x = np.random.default_rng(seed).uniform(-1.0, 1.0, (SAMPLES, ends.size)) * ends
    val, rate = (np.asarray(a, dtype=float) for a in f(x.T))
    big = val >= 0.25 * val.max()
    return 0.75 * float(np.min(-rate[big] / val[big]))


def sos_epsilon(network: Network, region: Region | Box, lam_hint: float | None = None) -> SosBound:
    """The certified eps of the module docstring at the network's coupling, on the region (a box
    is the region of its sides), Q and lam chosen for the least eps."""
    why = applies(network)
    if why is not None:
        return SosBound(epsilon=None, lam=None, mu=None, detail=why)
    if isinstance(region, Box):
        region = box_region(network.N, region)
    parts = [polynomials(network, u) for u in UNITS]
    rate = sampled_rate(network, parts, region.box) if lam_hint is None else lam_hint
    hint = LAM_START if not rate > 0 else Fraction(rate).limit_denominator(1000)
    fit = _choose(network, parts, region, hint)
    if fit is None:
        return SosBound(epsilon=None, lam=None, mu=None, detail=f"no sum-of-squares proposal on {region.label}")
    V, dV = (sum((qk * part[j] for qk, part in zip(fit.q, parts, strict=True)), sp.Integer(0)) for j in (0, 1))
    prob = problem(network, sp.expand(V), sp.expand(dV), fit.lam, region)
    m, lam = 2 * network.N, fit.lam
    reason = ""
    for slack in SLACK:
        mu = (Fraction(fit.mu) * slack).limit_denominator(10**9) + Fraction(1, 10**9)
        fixed = sos.SosProblem(target=sos.plus(prob.target, sos.constant(m, mu)), free_basis=(),
                               free_weight={sos.monomial(m): Fraction(1)}, blocks=prob.blocks)
        ok, reason = sos.check(fixed, sos.solve(fixed))
        if ok:
            n_min = arb(float(network.neighbour_counts.min()))
            eps = upper((arb(mu.numerator) / arb(mu.denominator) * arb(lam.denominator)
                         / (arb(lam.numerator) * n_min * _lambda_min(fit.q))).sqrt())
            vacuous = "" if eps < region.largest_norm else (
                f"; vacuous: ε ≥ {region.largest_norm:.4g}, the largest state norm the region allows")
            q = (float(fit.q[0]), float(fit.q[1]), float(fit.q[2]))
            return SosBound(epsilon=eps, lam=float(lam), mu=float(mu), q=q, detail=(
                f"dV/dt <= -{float(lam):.4g} V + {float(mu):.4g} on {region.label}, V = sum_i N_i (x_i - m)^T Q "
                f"(x_i - m), (q11, q12, q22) = ({', '.join(f'{x:.4g}' for x in q)}) (sum of squares, "
                f"checked exactly: {reason}){vacuous}"))
    return SosBound(epsilon=None, lam=float(lam), mu=None, detail=f"the exact check failed: {reason}")


def least_sos_scale(network: Network, direction: Any, region: Region | Box, level: float, start: float,
                    down: float = 1.5, up: float = 3.0, steps: int = 8, refine: int = 2,
                    top: float = 1000.0) -> tuple[float | None, SosBound | None, str]:
    """The least scale at which the certified eps is at most `level`: from `start`, walked down by
    factors `down` while it holds or up by `up` while it does not (up to `top`), then bisected
    `refine` times in log scale: (scale, its bound, how the walk went); None when no scale up to
    `top` holds."""
    tried, hint = 0, None

    def at(s: float) -> SosBound:
        nonlocal tried, hint
        tried += 1
        step("sum-of-squares bound", tried, steps + refine + 1, detail=f"s = {s:.4g}")
        b = sos_epsilon(network.replace(coupling=direction.with_scale(s)), region, lam_hint=hint)
        hint = b.lam if b.lam is not None else hint  # the best decay rate moves slowly along the ray
        return b

    def holds(b: SosBound) -> bool:
        return b.epsilon is not None and b.epsilon <= level

    first = at(start)
    good: SosBound | None = first if holds(first) else None
    hi: float | None = start if good is not None else None
    lo: float | None = None if good is not None else start
    for _ in range(steps):
        s = (hi / down) if hi is not None else (lo or start) * up
        if s > top:
            break
        b = at(s)
        if holds(b):
            hi, good = s, b
            if lo is not None:
                break  # walking up: the first scale that holds
        else:
            lo = s
            if hi is not None:
                break  # walking down: the first scale that fails
    if hi is None or good is None:
        last = f"ε = {first.epsilon:.4g}" if first.epsilon is not None else first.detail
        return None, first, f"ε above {level:.3g} from {start:.4g} up to {lo:.4g} (at {start:.4g}: {last})"
    if lo is not None:
        for _ in range(refine):
            s = math.sqrt(lo * hi)
            b = at(s)
            if holds(b):
                hi, good = s, b
            else:
                lo = s
    return hi, good, (f"walked from {start:.4g} {'up' if start < hi else 'down'} by factors "
                      f"{up if start < hi else down:g}, then bisected {refine} times"
                      + ("" if lo is None else f"; fails at {lo:.4g}"))
