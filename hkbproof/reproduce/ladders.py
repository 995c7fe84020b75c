"""Beyond the paper: the threshold ladder (`hkbproof thresholds`) for each of the paper's examples
and couplings.  The paper simulates its groups at one strength each and proves bounded
synchronization far above it (c-bar); the ladder places the two on one ray, next to where the
runs synchronize, the linearisation and the phase reduction, and says how far the proofs sit
above what the group needs."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from hkbproof import paper
from hkbproof.io import load_network
from hkbproof.ladder.observed import CRITERIA
from hkbproof.model.couplings import Coupling, FullState, HKBCoupling, PartialState
from hkbproof.report.document import Document, Paragraph, Table, fmt
from hkbproof.reproduce import Context, Section, Verdict, recipe

if TYPE_CHECKING:
    from hkbproof.ladder.study import Ladder

# (preset, the paper's coupling there, where the paper uses it): the ray is that coupling's direction
LADDER_CASES: tuple[tuple[str, Coupling, str], ...] = (
    ("paper-6", FullState(c=0.15), "Table rhoKcomp"),
    ("paper-6", PartialState(c1=0.15, c2=0.15), "Table rhoKcomp"),
    ("paper-6", HKBCoupling(a=-1.0, b=-1.0, c=0.15), "Table rhoKcomp"),
    (paper.QUAD_NETWORK, FullState(c=paper.QUAD_EXAMPLE["c_sync"]), "Fig. FSC5"),
    (paper.QUAD_NETWORK, PartialState(c1=0.1, c2=0.1), "Fig. eta"),
    (paper.QUAD_NETWORK, HKBCoupling(a=-1.0, b=-1.0, c=0.1), "Fig. eta"),
)
MEMBERS = {True: 4, False: 16}  # runs per scale: --quick, full
EPS_POINTS = {True: 9, False: 25}  # the eps rung's log grid to 1000 (bisected to 1 % after): --quick, full


def _s(x: float | None) -> str:
    if x is None:
        return "not reached"
    return "every s > 0" if x == 0 else fmt(x, 3)


def _observed(ladder: Ladder, criterion: str) -> str:
    """The observed threshold, or where the criterion first passes when it fails again later."""
    obs = ladder.observed
    if obs.thresholds[criterion] is not None or obs.first[criterion] is None or not obs.relapses[criterion]:
        return _s(obs.thresholds[criterion])
    first, again = obs.first[criterion], obs.relapses[criterion][0]
    return f"not reached (passes at {fmt(first, 3)}, fails again at {fmt(again, 3)})"


def _ratio(x: float | None) -> str:
    return "–" if x is None else f"{x:.3g}×"


def _document(ladder: Ladder, figure: str) -> Callable[[Mapping[str, str]], Document]:
    """The case's own `hkbproof thresholds` report, its figure written under a name of its own."""
    from hkbproof.report.ladder import ladder_document

    return lambda figs: ladder_document(ladder, {"ladder": figs[figure]})


def _conservativeness(ladder: Ladder) -> str:
    """The conservativeness, QUAD's alone in brackets where the sum-of-squares bound lowered it, and
    the proven one where the sum-of-squares rungs ran."""
    from hkbproof.ladder.rung import SOS_PROVEN_RUNG

    extra = [] if ladder.conservativeness == ladder.quad_conservativeness else \
        [f"QUAD {_ratio(ladder.quad_conservativeness)}"]
    if ladder.rung(SOS_PROVEN_RUNG) is not None:
        extra.append(f"proven {_ratio(ladder.proven_conservativeness)}")
    return _ratio(ladder.conservativeness) + (f" ({'; '.join(extra)})" if extra else "")


@recipe("thresholdLadder")
def threshold_ladders(ctx: Context) -> Section:
    from hkbproof.ladder.study import threshold_ladder
    from hkbproof.report.ladder import ladder_figures

    members = MEMBERS[ctx.quick]
    rows: list[tuple[str, ...]] = []
    data: list[dict[str, Any]] = []
    verdicts: list[Verdict] = []
    files: list[str] = []
    for name, coupling, where in LADDER_CASES:
        ladder = threshold_ladder(load_network(name).replace(coupling=coupling), members=members, T=600.0,
                                  proven=not ctx.quick, eps_points=EPS_POINTS[ctx.quick], sos=not ctx.quick)
        at = coupling.scale
        scale = {r.method: r.scale for r in ladder.rungs} | ({} if not ctx.quick else {"QUAD, proven box": None})
        cert = [r for r in ladder.rungs if r.method in ("QUAD", "contraction") and r.scale is not None]
        first = min(cert, key=lambda r: float(r.scale or 0)) if cert else None
        rows.append((f"{name}, {coupling.short}", fmt(at, 3), *(_observed(ladder, k) for k in CRITERIA),
                     _s(scale["linear (MSF)"]), _s(scale["phase reduction"]),
                     "none" if first is None else f"{_s(first.scale)} ({first.method}, {first.status})",
                     _conservativeness(ladder),
                     _ratio(ladder.reach),
                     ("not run (--quick)" if ctx.quick else "none") if scale["QUAD, proven box"] is None else
                     f"{_s(scale['QUAD, proven box'])} ({_ratio(ladder.proven_reach)})"))
        stem = f"thresholds_{name}_{coupling.kind}"
        files += ctx.publish(stem, _document(ladder, f"ladder_{name}_{coupling.kind}"), ladder.to_dict(),
                             {f"ladder_{name}_{coupling.kind}": ladder_figures(ladder)["ladder"]})
        data.append({"paper_coupling": coupling.to_dict(), "paper_scale": at, "report": stem,
                     **ladder.to_dict()})
        lock = scale["observed: lock"]
        locks = "" if lock is None else (f"; the paper's strength is {at / lock:.3g}× the observed locking threshold"
                                         if lock > 0 else "")
        verdicts.append(Verdict(
            item=f"thresholds along the {coupling.short} ray on {name} (the paper's s = {at:g}, {where})",
            paper="simulated at s = " + f"{at:g}" + ("; proven from c̄" if coupling.kind == "fsc" else "; not proven"),
            ours=f"observed lock {_s(lock)}, first certified {_s(None if first is None else first.scale)}"
                 f"{locks}; reach {_ratio(ladder.reach)}; first proven "
                 + ("not run (--quick)" if ctx.quick else _s(scale["QUAD, proven box"])),
            verdict="beyond the paper"))
    blocks = (
        Paragraph(f"For each of the paper's examples the ray through its coupling is walked with "
                  f"{members} runs per scale (x0 and random states of the limit cycles' box; T = 600 s) and each "
                  "rung found as in `hkbproof thresholds` (its own report, per case, beside this one). Scales are "
                  "the coupling's strengths scaled by s (fsc: c = s; psc: c1 = c2 = s; hkb: c = s with a = b = −1, "
                  "the paper's). The observed, linear and phase rungs are estimates; the first certified scale is "
                  "QUAD's or contraction's on that box (conditional: the box is given). Conservativeness compares "
                  "the scale at which a certified ε falls to the observed η criterion's level with the observed η "
                  "threshold: QUAD's ε, or (in the full run) the sum-of-squares bound's, beyond QUAD, where it is "
                  "lower (QUAD's alone in brackets, and the proven one: the sum-of-squares bound on the set "
                  "`hkbproof bounds` proves invariant); reach, the first certified scale with the observed locking "
                  "threshold; first proven, "
                  "the least scale at which QUAD is proven on a box that `hkbproof bounds` proves there (x0 inside), "
                  "with its reach."),
        Table(("case", "paper's s", "η (obs.)", "ρ_g ≥ 0.9 (obs.)", "lock (obs.)", "linear", "phase",
               "first certified", "conservativeness", "reach", "first proven (reach)"), tuple(rows)),
        Paragraph("Linear 'every s > 0': the master stability function is negative for every positive strength "
                  "(a limit cycle's phase is neutral and the coupling damps the rest), so for identical nodes any "
                  "coupling would synchronize; the observed thresholds come from the nodes' heterogeneity, which "
                  "the phase rung measures."),
    )
    return Section(name="thresholdLadder", title="Every threshold side by side (beyond the paper)", blocks=blocks,
                   verdicts=tuple(verdicts), files=tuple(files), data={"cases": data, "members": members})
