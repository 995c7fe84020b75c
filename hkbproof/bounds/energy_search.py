"""The float side of `bounds.energy`: an estimate of the critical level of the network energy
(a local search, not a proof) and `prove_energy`, which proposes levels from it, solves the
SOS program at each and returns the first certificate that `verified.sos.check` proves."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import sympy as sp
from scipy.optimize import minimize

from hkbproof.bounds.energy import (
    LAMBDA,
    RAISES,
    applies,
    energy,
    node_position_bounds,
    pow2_scale,
    sos_problem,
)
from hkbproof.bounds.energy_set import EnergyCertificate, EnergySet, symbols
from hkbproof.model.network import Network
from hkbproof.verified import sos


class _Numeric:
    """V, dV/dt and their gradients as numpy functions of the flat state (p_1..p_N, v_1..v_N)."""

    def __init__(self, V: sp.Expr, dV: sp.Expr, n: int):
        p, v = symbols(n)
        gens = [*p, *v]
        self.V = sp.lambdify([gens], V, "numpy")
        self.dV = sp.lambdify([gens], dV, "numpy")
        self.gV = sp.lambdify([gens], [sp.diff(V, g) for g in gens], "numpy")
        self.gdV = sp.lambdify([gens], [sp.diff(dV, g) for g in gens], "numpy")
        self.n = n


def _worst_rate(num: _Numeric, level: float, strip: float, rng: np.random.Generator, starts: int = 8) -> float:
    """max dV/dt on {V = level} within the strip, by SLSQP from the best of random points
    scaled onto the level set (an estimate: a local search)."""
    n = num.n
    pts = rng.normal(size=(400, 2 * n))
    best = []
    for x in pts:
        lo, hi = 0.0, 1.0
        while num.V(hi * x) < level and hi < 1e6:
            hi *= 2
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if num.V(mid * x) < level else (lo, mid)
        y = hi * x
        y[n:] = np.clip(y[n:], -strip, strip)
        best.append((float(num.dV(y)), y))
    best.sort(key=lambda t: -t[0])
    worst = best[0][0]
    cons = [{"type": "eq", "fun": lambda y: num.V(y) - level, "jac": lambda y: np.asarray(num.gV(y))}]
    for _, y0 in best[:starts]:
        r = minimize(lambda y: -num.dV(y), y0, jac=lambda y: -np.asarray(num.gdV(y)), method="SLSQP",
                     constraints=cons, bounds=[(None, None)] * n + [(-strip, strip)] * n, options={"maxiter": 300})
        if abs(num.V(r.x) - level) <= 1e-6 * level and np.all(np.abs(r.x[n:]) <= strip):
            worst = max(worst, float(num.dV(r.x)))
    return worst


def critical_level(num: _Numeric, strip: float, floor: float, seed: int = 0,
                   deadline: float = math.inf) -> float:
    """An estimate of the smallest R beyond which dV/dt < 0 on {V = R} in the strip: doubling
    from `floor` until the local search finds no increase, then bisection (8 steps); nan when
    this process's CPU clock passes `deadline` (time.process_time) first."""
    rng = np.random.default_rng(seed)
    lo, hi = 0.0, max(floor, 1e-3)
    while _worst_rate(num, hi, strip, rng) >= 0:
        lo, hi = hi, 2 * hi
        if hi > 1e8:
            return math.inf
        if time.process_time() > deadline:
            return math.nan
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _worst_rate(num, mid, strip, rng) >= 0 else (lo, mid)
    return hi


# CPU seconds for the float search and the SOS programs (about a minute on the paper's examples): CPU time, so
# that a loaded machine does not change the answer (a wall-clock budget did: paper-6 hkb at c = 0.964 beside CI)
ENERGY_BUDGET = 120.0


def prove_energy(network: Network, strip: float, *, contain_x0: bool = True) -> EnergyCertificate | str:
    """The certificate at the lowest level tried for which it is proven, or why there is none."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    why = applies(network)
    if why is not None:
        return why
    V, dV = energy(network)
    num = _Numeric(V, dV, network.N)
    flat0 = np.concatenate([network.x0[:, 0], network.x0[:, 1]])
    v0 = float(num.V(flat0))
    deadline = cpu0 + ENERGY_BUDGET
    estimate = critical_level(num, strip, floor=max(v0, 1.0), deadline=deadline)
    if math.isnan(estimate):
        return (f"the energy search exceeded its work budget of {ENERGY_BUDGET:g} s of CPU (extreme parameters make "
                "the level sets hard to search)")
    if not math.isfinite(estimate):
        return "the local search finds dV/dt >= 0 on every level set tried (up to 1e8)"
    tried = []
    for raise_ in RAISES:
        if time.process_time() > deadline:
            tried.append(f"stopped: the work budget of {ENERGY_BUDGET:g} s of CPU")
            break
        level = raise_ * estimate
        if contain_x0:
            level = max(level, 1.01 * v0)
        pmax = max(node_position_bounds(network, level))
        scale = (pow2_scale(pmax), pow2_scale(strip))
        problem = sos_problem(V, dV, network.N, level, strip, scale)
        sol = sos.solve(problem)
        tried.append(f"R = {level:.4g}: margin {sol.margin:.2e} ({sol.status})")
        if sol.margin <= 0:
            continue
        cert = EnergyCertificate(set=EnergySet(V=V, level=level, lam=LAMBDA, n=network.N), strip=strip, scale=scale,
                                 problem=problem, solution=sol, estimated_level=estimate,
                                 seconds=time.perf_counter() - t0)
        ok, detail = cert.check()
        if ok:
            return dataclasses.replace(cert, check_detail=detail)
        tried[-1] += f", not proven: {detail}"
    return "no level closed the certificate (" + "; ".join(tried) + ")"
