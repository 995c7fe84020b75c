"""A proven velocity bound for every network whose coupling aligns velocities: the strip
{|x_i2| <= B for every node i} is forward invariant, whatever the positions.

The coupling's velocity part is u_i2 = -(1/N_i) sum_j a_ij kappa_ij (v_i - v_j) with
kappa_ij >= 0 (`Coupling.aligns_velocities`: FSC, PSC with c1 = 0, HKB with a, b <= 0, where
kappa = -c (a + b D1^2) depends on the positions).  At a node with the largest velocity
v_i = B >= v_j it can only slow the node down, so only the node's own field matters there:

    dv_i/dt <= -(alpha_i p^2 + beta_i B^2 - gamma_i) B - omega_i^2 p + A
            <= -(beta_i B^2 - gamma_i) B + omega_i^4 / (4 alpha_i B) + A    (max over p in R, alpha_i > 0),

and the node's margin F_i(B) = (beta_i B^2 - gamma_i) B - omega_i^4 / (4 alpha_i B) - A > 0 makes
it strictly negative (by oddness the same at v_i = -B).  No position bound is used: the strip
holds for HKB coupling on any graph, where no product of node sets can close
(`bounds.study.BoundsStudy.product_obstruction`).  F_i is increasing beyond its largest root, so every
B above max_i (root of F_i) works; the check proves F_i(B) > 0 in arb for the B claimed.

The argument is the first exit of `THEOREM_STRIP`; it needs no symmetry of the graph."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.optimize import brentq

from hkbproof.model.network import Network
from hkbproof.verified.intervals import arb, is_positive

MARGIN = 1.0 + 1e-6  # B is this factor above the largest node threshold (slack for the arb check)

THEOREM_STRIP = (
    "Let the coupling's velocity part be u_i2 = -(1/N_i) sum_j a_ij kappa_ij(x) (v_i - v_j) with a_ij >= 0 and "
    "kappa_ij >= 0, and let every node satisfy F_i(B) = (beta_i B^2 - gamma_i) B - omega_i^4 / (4 alpha_i B) - A > 0 "
    "with alpha_i > 0. Then the strip {|v_i| <= B for all i} is forward invariant, for every initial position. Proof "
    "(first exit): let t* be the first time some node leaves, so that |v_j(t*)| <= B for all j and |v_i(t*)| = B "
    "for some i, say v_i = B (the case -B is the same with all signs reversed: f_i is odd, |zeta| <= A). Every term "
    "kappa_ij (v_i - v_j) is >= 0, so u_i2 <= 0 and dv_i/dt <= -(alpha_i p_i^2 + beta_i B^2 - gamma_i) B "
    "- omega_i^2 p_i + A <= -F_i(B) < 0 at t*, maximising over the position p_i in R. So v_i < B just after t*, and "
    "the nodes strictly inside stay inside by continuity: a contradiction.")


@dataclasses.dataclass(frozen=True, kw_only=True)
class VelocityStrip:
    """The proven strip {|v_i| <= bound for all i}: `thresholds[i]` is node i's smallest
    admissible B (floats, from the search), `checks` the arb proof of F_i(bound) > 0 per node."""

    bound: float
    thresholds: tuple[float, ...]
    checks: tuple[tuple[str, bool, str], ...]

    def contains(self, x: np.ndarray) -> bool:
        return bool(np.all(np.abs(np.asarray(x, dtype=float)[:, 1]) <= self.bound))

    def to_dict(self) -> dict[str, Any]:
        return {"v_M": self.bound, "node_thresholds": list(self.thresholds), "theorem": THEOREM_STRIP,
                "checks": [{"claim": c, "passed": ok, "detail": d} for c, ok, d in self.checks]}


def margin(alpha: float, beta: float, gamma: float, omega: float, amp: float, b: float) -> float:
    """F_i(b) in floats (the search)."""
    return (beta * b * b - gamma) * b - omega**4 / (4 * alpha * b) - amp


def threshold(alpha: float, beta: float, gamma: float, omega: float, amp: float) -> float | None:
    """The largest root of F_i (every B above it is admissible), None when there is none:
    alpha <= 0 (the worst position is unbounded) or beta <= 0 (no cubic damping)."""
    if alpha <= 0 or beta <= 0:
        return None
    hi = 1.0
    while margin(alpha, beta, gamma, omega, amp, hi) <= 0:
        hi *= 2
    lo = hi / 2
    while margin(alpha, beta, gamma, omega, amp, lo) > 0:
        if lo < 1e-12:
            return lo  # positive down to 0 (omega = A = 0, gamma <= 0): any B > 0 works
        lo /= 2  # F_i is increasing where it is positive (F_i' = 3 beta B^2 - gamma + ... > 0 there)
    return float(brentq(lambda b: margin(alpha, beta, gamma, omega, amp, b), lo, hi, xtol=1e-14, rtol=1e-14))


def holds(network: Network, i: int, bound: float) -> bool:
    """F_i(bound) > 0 for certain: arb, the model's floats read exactly (omega^2 from omega)."""
    alpha, beta, gamma, omega = (arb(float(getattr(network, k)[i])) for k in ("alpha", "beta", "gamma", "omega"))
    om2 = omega * omega
    amp = arb(network.entrainment.amplitude) if network.entrainment is not None else arb(0)
    b = arb(bound)
    return bool(is_positive(alpha) and is_positive((beta * b * b - gamma) * b - om2 * om2 / (4 * alpha * b) - amp))


def check_strip(network: Network, bound: float) -> tuple[tuple[str, bool, str], ...]:
    """The proof for a claimed bound, as two rows: the coupling aligns velocities, and
    F_i(bound) > 0 at every node (naming the first node where it is not proven)."""
    aligned = network.coupling.aligns_velocities()
    rows = [("the coupling aligns velocities (kappa_ij >= 0)", aligned, network.coupling.describe())]
    if aligned:
        bad = next((network.node_ids[i] for i in range(network.N) if not holds(network, i, bound)), None)
        rows.append((f"velocity strip B = {bound:.6g}: F_i(B) > 0 at every node", bad is None,
                     f"arb, {network.N} nodes" if bad is None else f"not proven at node {bad!r}"))
    return tuple(rows)


def prove_strip(network: Network, *, contain_x0: bool = True) -> VelocityStrip | str:
    """The smallest proven strip (containing x0's velocities when `contain_x0`), or why none."""
    if not network.coupling.aligns_velocities():
        return (f"{network.coupling.describe()} does not align velocities (its acceleration input depends on the "
                "position mismatch, or its gain can be negative)")
    amp = network.entrainment.amplitude if network.entrainment is not None else 0.0
    found = []
    for i in range(network.N):
        t = threshold(float(network.alpha[i]), float(network.beta[i]), float(network.gamma[i]),
                      float(network.omega[i]), amp)
        if t is None:
            return (f"node {network.node_ids[i]!r} has alpha <= 0 or beta <= 0: the velocity strip needs the cubic "
                    "damping of both")
        found.append(t)
    bound = max(found) * MARGIN
    if contain_x0:
        bound = max(bound, float(np.abs(network.x0[:, 1]).max()) * MARGIN)
    rows = check_strip(network, bound)
    if not all(ok for _, ok, _ in rows):
        bad = next(r for r in rows if not r[1])
        return f"the arb check failed: {bad[2]}"
    return VelocityStrip(bound=bound, thresholds=tuple(found), checks=rows)
