"""Every threshold along one coupling's ray side by side: what `hkbproof thresholds` runs.

The ray is the coupling's direction (`Coupling.ray`: fsc c, psc (c1, c2) / max, hkb c with a,
b kept); each rung gives the least scale at which its notion of synchrony holds:

* observed (estimate, `ladder.observed`): batched simulations from random states of the box,
  one rung per criterion: bounded disagreement eta, mean rho_g, frequency locking;
* linear (estimate, `ladder.msf`): the master stability function of the mean node;
* phase (estimate, `ladder.phase`): the phase-reduced network's least locking scale, with
  Dörfler & Bullo's bounds for the sine model on a complete graph;
* proven: QUAD (`quad.theorem.certify_quad`: the least certified scale along the ray on the
  box, and eps there; the least scale proven on a box that `bounds.prove` proves there; the
  least scale with eps at the observed criterion's level, over the default split and the
  averaged node) and, for fsc on an unweighted complete graph, the contraction analysis's
  least verified strength (`contraction.analysis.analyse_contraction`).  Their status is
  their certificates': conditional on a given box (the default: the box the initial states
  are drawn from), proven with a proven one.

Beyond QUAD, on request (`sos`): the least scale at which the sum-of-squares bound of the
disagreement (`quad.sos_bound`: dV/dt <= -lam V + mu proven on the box, exactly) has eps at
the observed criterion's level, walked from QUAD's scale for that level (else from the observed
eta threshold); then the same bound on the set `hkbproof bounds` proves invariant (proven).

`conservativeness`, the headline number, compares like with like: the least certified scale at
which a certified eps (QUAD's, or the sum-of-squares bound's when run) is at most the observed
criterion's level (5 % of the box's largest state norm), over the observed eta threshold;
`proven_conservativeness` the same with proven bounds alone.
`reach`: the least certified scale of any bound over the observed frequency-locking threshold
(how far above where the group locks proofs begin).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hkbproof.bounds.boxes import choose_box
from hkbproof.contraction.analysis import analyse_contraction, is_complete_unweighted
from hkbproof.errors import BoundsNotProven, InputError
from hkbproof.ladder.cycles import Node, limit_cycle
from hkbproof.ladder.msf import MasterStability, master_stability
from hkbproof.ladder.observed import ETA_LEVEL, NOTIONS, Observed, observed_thresholds
from hkbproof.ladder.phase import KuramotoCheck, Locking, kuramoto_bounds, locking_threshold, phase_model
from hkbproof.ladder.rung import (
    EPS_RUNG,
    ETA,
    LOCKING,
    PROVEN_STEP,
    SOS_PROVEN_RUNG,
    SOS_RUNG,
    Rung,
    eps_level,
    strengths_at,
)
from hkbproof.model.couplings import Coupling, FullState
from hkbproof.model.network import Box, Network
from hkbproof.progress import step
from hkbproof.quad.search import epsilon_at
from hkbproof.quad.splits import averaged_node_split, default_split
from hkbproof.quad.theorem import certify_quad
from hkbproof.status import Status, is_certified

EPS_POINTS = 25  # the log grid on which QUAD's eps is compared with the eta criterion's level
EPS_RTOL = 0.01  # the bisection stops when the bracket's ends are within 1 %


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Ladder:
    """The rungs of the module docstring and what the report draws."""

    network: Network
    direction: Coupling
    rungs: tuple[Rung, ...]
    observed: Observed
    linear: MasterStability
    phase: Locking | None
    kuramoto: KuramotoCheck | None

    def rung(self, method: str) -> Rung | None:
        return next((r for r in self.rungs if r.method == method), None)

    def _least_certified(self, methods: tuple[str, ...]) -> float | None:
        found = [r.scale for r in self.rungs if r.method in methods and is_certified(r.status) and r.scale is not None]
        return min(found) if found else None

    @property
    def conservativeness(self) -> float | None:
        """Like with like: the least certified (proven or conditional) scale at which lim eta is
        at most the observed criterion's level (QUAD's eps, or the sum-of-squares bound's), over
        the observed eta threshold (None if either is missing)."""
        seen = self.rung("observed: eta")
        cert = self._least_certified((EPS_RUNG, SOS_RUNG, SOS_PROVEN_RUNG))
        return None if seen is None or not seen.scale or cert is None else cert / seen.scale

    @property
    def proven_conservativeness(self) -> float | None:
        """`conservativeness` with proven bounds alone (nothing assumed of the states: the
        sum-of-squares bound on the proven set)."""
        seen = self.rung("observed: eta")
        found = [r.scale for r in self.rungs if r.method in (EPS_RUNG, SOS_PROVEN_RUNG) and r.status == "proven"
                 and r.scale is not None]
        return None if seen is None or not seen.scale or not found else min(found) / seen.scale

    @property
    def quad_conservativeness(self) -> float | None:
        """`conservativeness` with QUAD's eps alone (what the sum-of-squares bound is compared with)."""
        seen, cert = self.rung("observed: eta"), self._least_certified((EPS_RUNG,))
        return None if seen is None or not seen.scale or cert is None else cert / seen.scale

    @property
    def reach(self) -> float | None:
        """The least certified scale of any bound (QUAD's first, contraction) over the observed
        frequency-locking threshold: how far above where the group locks the proofs begin."""
        seen = self.rung("observed: lock")
        cert = self._least_certified(("QUAD", "contraction"))
        return None if seen is None or not seen.scale or cert is None else cert / seen.scale

    @property
    def proven_reach(self) -> float | None:
        """The least scale with a proven certificate (QUAD on a proven box) over the observed
        frequency-locking threshold: where proofs without an assumed box begin."""
        seen = self.rung("observed: lock")
        cert = self._least_certified(("QUAD, proven box",))
        return None if seen is None or not seen.scale or cert is None else cert / seen.scale

    @property
    def own_scale(self) -> float | None:
        """Where the network's own coupling sits on the ray (None when the ray is not its own)."""
        return self.direction.scale if self.network.coupling == self.direction else None

    def reached_at(self, s: float) -> tuple[list[Rung], list[Rung]]:
        """The rungs at or below scale s, and those above it or never reached."""
        below = [r for r in self.rungs if r.scale is not None and r.scale <= s and r.status != "none"]
        return below, [r for r in self.rungs if r not in below]

    def to_dict(self) -> dict[str, Any]:
        return {"network": self.network.name, "coupling": self.direction.kind, "ray": self.direction.ray(),
                "own_scale": self.own_scale,
                "rungs": [r.to_dict() for r in self.rungs], "conservativeness": self.conservativeness,
                "quad_conservativeness": self.quad_conservativeness,
                "reach": self.reach, "proven_reach": self.proven_reach,
                "observed": {"members": self.observed.members, "T": self.observed.T, "dt": self.observed.dt,
                             "seed": self.observed.seed, "first": self.observed.first,
                             "relapses": self.observed.relapses, "diverged_from": self.observed.runs.diverged_from,
                             "scales": self.observed.runs.scales.tolist(),
                             "eta_ratio_max": np.nanmax(self.observed.runs.eta_ratio, axis=1).tolist(),
                             "rho_g_min": np.nanmin(self.observed.runs.rho_g, axis=1).tolist()},
                "kuramoto": None if self.kuramoto is None else dataclasses.asdict(self.kuramoto)}


def cycle_box(network: Network) -> Box:
    """The smallest box |x1| <= p, |x2| <= v holding every node's limit cycle and x0."""
    amp = np.max([limit_cycle(Node.of(network, i)).amplitude for i in range(network.N)], axis=0)
    x0 = np.abs(network.x0).max(axis=0)
    return Box(x1_max=float(max(amp[0], x0[0])), x2_max=float(max(amp[1], x0[1])))


def _observed_rungs(direction: Coupling, obs: Observed) -> list[Rung]:
    out = []
    for criterion, notion in NOTIONS.items():
        s = obs.thresholds[criterion]
        bits = [f"{obs.members} runs (x0 and random states of the box), T = {obs.T:g}, dt = {obs.dt:g}, "
                f"seed {obs.seed}"]
        if obs.relapses[criterion]:
            bits.append(f"passes from {obs.first[criterion]:.4g} but fails again at "
                        + ", ".join(f"{r:.3g}" for r in obs.relapses[criterion]))
        if obs.runs.diverged_from is not None:
            bits.append(f"runs diverge from scale {obs.runs.diverged_from:.3g} (fixed-step RK4): not judged there")
        if s is None:
            bits.append("not reached on the grid")
        out.append(Rung(method=f"observed: {criterion}", status="estimate", scale=s,
                        strengths=strengths_at(direction, s), notion=notion, box=obs.box.to_dict(),
                        detail="; ".join(bits)))
    return out


def _linear_rung(direction: Coupling, msf: MasterStability) -> Rung:
    if msf.every_scale:
        detail = ("Λ(K) < 0 at every K tried: synchrony of identical (mean) nodes is locally stable at every "
                  "positive scale; the threshold of the heterogeneous group comes from the detuning")
    elif msf.scale is None:
        detail = "unstable at the largest scale tried"
    else:
        detail = (f"Λ(s λ_k) < 0 for every nonzero λ_k of L_N from this scale on (unstable at "
                  f"{len(msf.unstable)} scales below)")
    return Rung(method="linear (MSF)", status="estimate", scale=msf.scale, strengths=strengths_at(direction, msf.scale),
                notion="local stability of synchrony", box=None,
                detail=detail + "; the mean node's limit cycle (averaged parameters)")


def _phase_rung(direction: Coupling, lock: Locking | None, check: KuramotoCheck | None, why: str | None) -> Rung:
    if lock is None:
        return Rung(method="phase reduction", status="none", scale=None, strengths=None, notion=LOCKING, box=None,
                    detail=why or "")
    detail = lock.detail
    if check is not None:
        verdict = "consistent" if check.consistent else "INCONSISTENT"
        detail += (f"; sine model (h1 = {check.h1:.4g}): locks from {check.scale or 0:.4g}, Dörfler-Bullo bounds "
                   f"[{check.necessary:.4g}, {check.sufficient:.4g}] ({verdict})")
    return Rung(method="phase reduction", status="estimate", scale=lock.scale,
                strengths=strengths_at(direction, lock.scale), notion=LOCKING, box=None, detail=detail)


def _quad_rungs(network: Network, direction: Coupling, box: Box, source: str, proven: bool = True,
                eps_points: int = EPS_POINTS) -> list[Rung]:
    """The QUAD rungs: the first certified scale (bounded eta, any eps); with `proven`, the first
    proven on a box `hkbproof bounds` proves (`_proven_rung`); and the first at which the
    certified eps is at most ETA_LEVEL of the box's largest state norm sqrt(N (p_M^2 + v_M^2)),
    the observed eta criterion's level (like with like; `_eps_rung`)."""
    res = certify_quad(network.replace(coupling=direction), box=box)
    th = res.threshold
    if th is None or not th.ranges:
        return [Rung(method="QUAD", status="none", scale=None, strengths=None, notion=ETA, box=box.to_dict(),
                     detail=res.reason or "no certified scale")]
    first = th.ranges[0][0]
    probe = first if first > 0 else min(th.tried)
    at = certify_quad(network.replace(coupling=direction.with_scale(probe)), box=box)
    eps = None if at.certificate is None else at.certificate.epsilon
    detail = f"first certified scale on the box ({source}); certified ranges {th.text()}"
    detail += "" if eps is None else f"; lim η ≤ ε = {eps:.4g} at {probe:.4g}"
    rungs = [Rung(method="QUAD", status=at.status, scale=first, strengths=strengths_at(direction, first), notion=ETA,
                  box=box.to_dict(), detail=detail)]
    if proven:
        rungs.append(_proven_rung(network, direction, max(probe, 1e-3)))
    level = eps_level(network, box)
    rungs.append(_eps_rung(network, direction, box, probe, level, eps_points))
    return rungs


def _least_scale_below(eps_at: Callable[[float], float | None], probe: float, level: float,
                       points: int = EPS_POINTS) -> float | None:
    """The least scale on a log grid of `points` from `probe` to 1e3, bisected, at which eps <= level
    (None if none)."""
    scales = tuple(float(x) for x in np.geomspace(max(probe, 1e-3), 1e3, points))
    good = next((k for k, x in enumerate(scales) if (e := eps_at(x)) is not None and e <= level), None)
    if good is None:
        return None
    hi = scales[good]
    lo = scales[good - 1] if good > 0 else hi
    while hi > lo * (1 + EPS_RTOL):
        mid = math.sqrt(lo * hi)
        e = eps_at(mid)
        lo, hi = (lo, mid) if e is not None and e <= level else (mid, hi)
    return hi


def _eps_rung(network: Network, direction: Coupling, box: Box, probe: float, level: float,
              points: int = EPS_POINTS) -> Rung:
    """The least certified scale with eps <= level, over the default split and the averaged node
    (whose g_i is the heterogeneity alone: a higher first scale, a smaller eps at strong coupling)."""
    name = EPS_RUNG
    net = network.replace(coupling=direction)
    found = []
    for split in (default_split(network), averaged_node_split()):
        hi = _least_scale_below(epsilon_at(net, box=box, split=split), probe, level, points)
        if hi is not None:
            found.append((hi, split))
    if not found:
        return Rung(method=name, status="none", scale=None, strengths=None, notion=ETA, box=box.to_dict(),
                    detail=f"ε above {level:.3g} at every scale up to 1000 (default split and averaged node)")
    hi, split = min(found, key=lambda f: f[0])
    at = certify_quad(network.replace(coupling=direction.with_scale(hi)), box=box, split=split)
    eps = None if at.certificate is None else at.certificate.epsilon
    others = "; ".join(f"{sp.label}: {h:.4g}" for h, sp in found if sp is not split)
    return Rung(method=name, status=at.status if eps is not None and eps <= level else "none", scale=hi,
                strengths=strengths_at(direction, hi), notion=ETA, box=box.to_dict(),
                detail=f"least scale on a log grid of {points} points from {probe:.4g} to 1000, bisected, with "
                       f"certified ε ≤ {level:.3g} "
                       f"({ETA_LEVEL:.0%} of sqrt(N (p_M² + v_M²))), split {split.label}"
                       + ("" if eps is None else f"; ε = {eps:.4g}") + (f" (other split {others})" if others else ""))


PROVEN_TRIES = 6  # scales tried for a proven box, from QUAD's first certified scale up in steps of PROVEN_STEP


def _proven_rung(network: Network, direction: Coupling, first: float) -> Rung:
    """QUAD on a proven box (`hkbproof bounds` at that scale, x0 inside): the least of the scales
    first * PROVEN_STEP^k at which the certificate is proven, the box no longer assumed."""
    name, why = "QUAD, proven box", []
    for k in range(PROVEN_TRIES):
        s = first * PROVEN_STEP**k
        net = network.replace(coupling=direction.with_scale(s))
        try:
            choice = choose_box(net, "proven", None)
        except (BoundsNotProven, InputError) as exc:
            why.append(f"s = {s:.4g}: {exc}")
            continue
        res = certify_quad(net, box=choice)
        if res.status == "proven" and res.certificate is not None and choice.proof is not None:
            return Rung(method=name, status="proven", scale=s, strengths=strengths_at(direction, s), notion=ETA,
                        box=choice.box.to_dict(),
                        detail=f"the box proven at s = {s:.4g} ({choice.proof.method}, x0 inside); "
                               f"lim η ≤ ε = {res.certificate.epsilon:.4g}; tried from QUAD's first certified scale "
                               f"{first:.4g} up in steps of {PROVEN_STEP:g}")
        why.append(f"s = {s:.4g}: {res.reason or res.status}")
    return Rung(method=name, status="none", scale=None, strengths=None, notion=ETA, box=None,
                detail=f"no proven certificate at {PROVEN_TRIES} scales from {first:.4g} up; " + "; ".join(why[:2]))


def _contraction_rung(network: Network, direction: Coupling, box: Box) -> Rung | None:
    if not isinstance(direction, FullState) or not is_complete_unweighted(network):
        return None
    res = analyse_contraction(network=network.replace(coupling=direction), coupling="fsc",
                              zmax=(box.x1_max, box.x2_max), c=direction.c)
    verified = [t.c_min for t in res.thresholds if t.c_min is not None]
    s = min(verified) if verified else None
    status: Status = "conditional" if s is not None else "none"
    return Rung(method="contraction", status=status, scale=s, strengths=strengths_at(direction, s), notion=ETA,
                box=box.to_dict(), detail="least verified strength of the virtual system's contraction on the box "
                "(given: states assumed to stay in it)" if s is not None else "no norm verified on the box")


def threshold_ladder(network: Network, direction: Coupling | None = None, *, box: Box | None = None,
                     members: int = 16, T: float = 600.0, seed: int = 0, proven: bool = True,
                     eps_points: int = EPS_POINTS, sos: bool = False) -> Ladder:
    """The ladder of the module docstring.  `direction` defaults to the network's coupling, or
    fsc when it has none; `box` to `cycle_box`; `proven` False leaves out the rung of QUAD on a
    proven box (a proof of the box per scale tried: seconds for fsc and psc, minutes for HKB's
    sum-of-squares energy); `eps_points` the grid of the eps rung; `sos` adds the sum-of-squares
    bound's rung (about a minute per case on paper-5, three on paper-6)."""
    direction = direction if direction is not None else network.coupling
    if direction.kind == "nc":
        direction = FullState(c=1.0)
    if direction.scale <= 0:
        raise InputError("thresholds: the coupling's strengths give no direction (all zero)")
    if network.entrainment is not None:
        raise InputError("thresholds: the network is entrained by a common drive; its rungs (the phase model, the "
                         "master stability function, QUAD) are for coupling alone: remove the entrainment")
    box = box or cycle_box(network)
    step("observed thresholds", 1, 4, f"{members} runs per scale, T = {T:g}")
    obs = observed_thresholds(network, direction, box, members=members, T=T, seed=seed)
    step("master stability function", 2, 4)
    msf = master_stability(network, direction)
    step("phase reduction", 3, 4)
    lock = check = why = None
    try:
        model = phase_model(network, direction)
        lock = locking_threshold(model)
        if is_complete_unweighted(network):
            check = kuramoto_bounds(model)
    except InputError as exc:
        why = str(exc)
    step("proofs (QUAD, contraction)", 4, 4)
    rungs = [*_observed_rungs(direction, obs), _linear_rung(direction, msf), _phase_rung(direction, lock, check, why),
             *_quad_rungs(network, direction, box, "the box the runs start in, given", proven, eps_points)]
    if sos:
        step("sum-of-squares bound of the disagreement")
        from hkbproof.ladder.sos_rungs import sos_rungs

        rungs += sos_rungs(network, direction, box, rungs)
    if (con := _contraction_rung(network, direction, box)) is not None:
        rungs.append(con)
    return Ladder(network=network, direction=direction, rungs=tuple(rungs), observed=obs, linear=msf, phase=lock,
                  kuramoto=check)

