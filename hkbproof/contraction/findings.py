"""The findings of a contraction analysis: plain statements of where Theorem 1's conditions
and the rigorous checks agree or not, each citing only verified numbers."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from hkbproof import paper

if TYPE_CHECKING:
    from hkbproof.contraction.analysis import NormRate, NormThreshold, SimulationCheck
    from hkbproof.contraction.errorbound import ErrorBound
    from hkbproof.contraction.theorem1 import TheoremCheck
    from hkbproof.model.network import Box, Network


def _quad_pointer(network: Network, coupling: str, box: Box | None) -> str:
    """What the QUAD certificate says for this network and coupling on the same box."""
    from hkbproof.bounds.boxes import BoxChoice
    from hkbproof.quad.theorem import certify_quad

    net = network.replace(coupling=paper.default_coupling(coupling).with_scale(
        network.coupling.scale if network.coupling.scale else 1.0))
    r = certify_quad(net, box=BoxChoice(box=box, source="estimated", detail="")) if box is not None else None
    if r is None or r.threshold is None or not r.threshold.ranges:
        return "the QUAD program finds no certificate of that form on this box either (see `hkbproof quad`)"
    return (f"on the same box the QUAD certificate holds for strengths {r.threshold.text(most=99)} of "
            f"{net.coupling.short} "
            f"(`hkbproof quad {network.name or 'NETWORK'} --coupling {coupling}`)")


def findings_for(*, theorem: TheoremCheck, thresholds: tuple[NormThreshold, ...], rates: tuple[NormRate, ...],
                 im: float | None, sim: SimulationCheck | None, c_val: float | None, N: Any, network: Network | None,
                 spec: tuple[float, float, float] | None, error: ErrorBound | None, complete: bool, coupling: str,
                 box: Box | None) -> list[str]:
    out: list[str] = []
    name = network.name if network is not None else "these parameters"
    if network is not None and (not complete or coupling != "fsc"):
        why = ("the graph is not the unweighted complete graph Theorem 1 and its virtual system need" if not complete
               else f"for {coupling} J(1,1) = 0, so no diagonally weighted norm can contract")
        out.append(f"No contraction certificate here: {why}; " + _quad_pointer(network, coupling, box) + ".")
    elif coupling != "fsc":
        out.append(f"Rigorous checks are implemented for fsc only: for {coupling} J(1,1) = 0, so no diagonally "
                   "weighted norm can contract (row 1 of the measure is at least J(1,1) = 0).")
    if theorem.interval_empty:
        out.append(f"The interval of {paper.thm('ctheorythm')} is EMPTY for {name}: c_lower = "
                   f"{theorem.c_lower_value:.4g} >= c_upper = {theorem.c_upper_value:.4g}; the theorem certifies "
                   "nothing here.")
    verified = [x for x in thresholds if x.c_min is not None]
    if verified and box is not None:
        top = min(verified, key=lambda x: x.c_min or np.inf)
        out.append(f"Rigorously (interval-checked on a cover of the box |z1| ≤ {box.x1_max:.4g}, |z2| ≤ "
                   f"{box.x2_max:.4g}), the virtual system contracts for every c > {top.c_min:.4g} ({top.norm}).")
        if c_val is not None and top.c_min is not None and c_val < top.c_min:
            out.append(f"That box belongs to the network at c = {c_val:g}: at a c above the threshold the "
                       "trajectories must be shown to stay in it again before contraction there says anything "
                       "about synchronization.")
        if network is not None and network.coupling.scale and network.coupling.scale < (top.c_min or 0) \
                and c_val != network.coupling.scale:
            out.append(f"The network's own coupling c = {network.coupling.scale:g} lies below every verified "
                       "threshold over this box: no norm certifies contraction there.")
        upper = (N - 1) / N
        if top.c_min is not None and top.c_min >= upper:
            out.append(f"Every certified c exceeds the paper's upper limit (N-1)/N = {upper:.4g}: that limit (from "
                       "|J12| > |J11|) is not needed for contraction and here excludes it.")
        inf = next((x for x in thresholds if x.norm == "inf-diag"), None)
        if im is not None and inf is not None and inf.c_min and im > inf.c_min:
            out.append(f"Bounding each entry separately (interval matrix) would need c > {im:.4g} for the inf-norm, "
                       f"{im / inf.c_min:.2f} times the verified {inf.c_min:.4g}.")
    for x in thresholds:
        if x.c_min is None and x.c_candidate is not None:
            out.append(f"{x.norm}: the solver proposed c = {x.c_candidate:.4g}, but the interval check did not pass "
                       "within the cell budget: no threshold is claimed for this norm.")
    if theorem.holds_at_c and rates and not any(r.verified for r in rates):
        out.append(f"At c = {c_val:g} the paper's CFS hold but no norm certifies contraction: the CFS do not "
                   "prove it.")
    if spec is not None and spec[0] > 0:
        out.append(f"At c = {c_val:g} the Jacobian is not Hurwitz at z = ({spec[1]:.3g}, {spec[2]:.3g}) "
                   f"(eigenvalue real part {spec[0]:.3g} > 0): no norm whatsoever contracts.")
    if rates and any(r.verified for r in rates) and theorem.holds_at_c is False:
        out.append(f"At c = {c_val:g} the paper's CFS fail, yet contraction is certified.")
    if sim is not None and not sim.inside_box:
        out.append(f"The simulated trajectories at c = {sim.c:g} LEFT the assumed box ({sim.exit}; max |x1| = "
                   f"{sim.bounds[0]:.4g}, max |x2| = {sim.bounds[1]:.4g}): the box hypothesis FAILED, so no bound is "
                   "claimed.")
    elif sim is not None and error is not None and box is not None:
        trivial = 2 * box.largest_norm(N)
        ratio = "" if not sim.eta_tail_max > 0 else f" (tightness {error.eta_bound / sim.eta_tail_max:.3g}×)"
        out.append(f"Error bound at c = {sim.c:g}: lim sup η ≤ {error.eta_bound:.4g}; measured {sim.eta_tail_max:.4g}"
                   + ratio
                   + (f" (valid but loose: any states in the box give η ≤ {trivial:.4g}; the bound shrinks like 1/k)."
                      if error.eta_bound > trivial else "."))
    return out
