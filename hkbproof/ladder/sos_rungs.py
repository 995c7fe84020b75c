"""The sum-of-squares rungs of the threshold ladder (`ladder.study`, on request): the bound of
`quad.sos_bound` on the box the runs start in (conditional), walked from QUAD's scale for the
observed criterion's level, else from the observed eta threshold; then on the set `hkbproof
bounds` proves invariant there (proven: nothing is assumed of the states)."""

from __future__ import annotations

from hkbproof.bounds.boxes import choose_box
from hkbproof.errors import BoundsNotProven, InputError
from hkbproof.ladder.observed import ETA_LEVEL
from hkbproof.ladder.rung import EPS_RUNG, ETA, PROVEN_STEP, SOS_PROVEN_RUNG, SOS_RUNG, Rung, eps_level, strengths_at
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Box, Network
from hkbproof.progress import step
from hkbproof.quad.sos_bound import applies, least_sos_scale, proven_region, sos_epsilon

SOS_PROVEN_TRIES = 4  # scales tried on the proven set, from the box rung's up in steps of PROVEN_STEP ...
SOS_PROVEN_GAP = 2.0  # ... while eps is within this factor of the level


def _sos_rung(network: Network, direction: Coupling, box: Box, start: float | None, level: float) -> Rung:
    """The least scale with the sum-of-squares bound's eps at `level` on the box, walked from
    `start` (QUAD's scale for that level, else the observed eta threshold) by
    `quad.sos_bound.least_sos_scale`."""
    why = applies(network.replace(coupling=direction))
    if why is None and start is None:
        why = "not tried: neither QUAD's eps rung nor the observed eta rung gives a scale to start from"
    if why is not None:
        return Rung(method=SOS_RUNG, status="none", scale=None, strengths=None, notion=ETA, box=box.to_dict(),
                    detail=why)
    assert start is not None
    s, bound, how = least_sos_scale(network, direction, box, level, start)
    if s is None or bound is None or bound.epsilon is None:
        return Rung(method=SOS_RUNG, status="none", scale=None, strengths=None, notion=ETA, box=box.to_dict(),
                    detail=f"not reached: {how}")
    return Rung(method=SOS_RUNG, status="conditional", scale=s, strengths=strengths_at(direction, s), notion=ETA,
                box=box.to_dict(), detail=f"ε = {bound.epsilon:.4g} ≤ {level:.3g} ({ETA_LEVEL:.0%} of sqrt(N (p_M² + "
                f"v_M²))): {bound.detail}; {how}")


def _sos_proven_rung(network: Network, direction: Coupling, first: float, level: float) -> Rung:
    """The sum-of-squares bound on the set `hkbproof bounds` proves invariant (x0 inside) at the
    scales first * PROVEN_STEP^k: the least with eps at `level`, nothing assumed."""
    why, hint = [], None
    for k in range(SOS_PROVEN_TRIES):
        s = first * PROVEN_STEP**k
        net = network.replace(coupling=direction.with_scale(s))
        step("sum-of-squares bound on the proven set", k + 1, SOS_PROVEN_TRIES, detail=f"s = {s:.4g}")
        try:
            choice = choose_box(net, "proven", None)
        except (BoundsNotProven, InputError) as exc:
            why.append(f"s = {s:.4g}: {exc}")
            continue
        assert choice.proof is not None
        bound = sos_epsilon(net, proven_region(net.N, choice.proof), lam_hint=hint)
        hint = bound.lam or hint
        if bound.epsilon is not None and bound.epsilon <= level:
            return Rung(method=SOS_PROVEN_RUNG, status="proven", scale=s, strengths=strengths_at(direction, s),
                        notion=ETA, box=choice.box.to_dict(),
                        detail=f"ε = {bound.epsilon:.4g} ≤ {level:.3g}, the set proven at s = {s:.4g} "
                               f"({choice.proof.method}, x0 inside): {bound.detail}; tried from the conditional "
                               f"rung's {first:.4g} up in steps of {PROVEN_STEP:g}")
        why.append(f"s = {s:.4g}: " + (bound.detail if bound.epsilon is None else f"ε = {bound.epsilon:.4g}"))
        if bound.epsilon is not None and bound.epsilon > SOS_PROVEN_GAP * level:
            why.append(f"stopped: {bound.epsilon / level:.3g}× the level, more than the few steps up can close")
            break
    return Rung(method=SOS_PROVEN_RUNG, status="none", scale=None, strengths=None, notion=ETA, box=None,
                detail=f"ε above {level:.3g} on the proven set from {first:.4g} up: "
                       + "; ".join(why))


def sos_rungs(network: Network, direction: Coupling, box: Box, rungs: list[Rung]) -> list[Rung]:
    """The sum-of-squares rungs: on the box (walked from QUAD's eps rung's scale, else from the
    observed eta threshold), then on the proven set from the scale found."""
    level = eps_level(network, box)
    starts = [r.scale for method in (EPS_RUNG, "observed: eta") for r in rungs if r.method == method and r.scale]
    on_box = _sos_rung(network, direction, box, starts[0] if starts else None, level)
    if on_box.scale is None:
        return [on_box, Rung(method=SOS_PROVEN_RUNG, status="none", scale=None, strengths=None, notion=ETA, box=None,
                             detail="not tried: the bound on the box reaches no scale")]
    return [on_box, _sos_proven_rung(network, direction, on_box.scale, level)]
