"""Recipes that go past what the paper proves: proven trajectory boxes for its examples (the
paper reads p_M, v_M off simulations) and QUAD certificates for the couplings that model
people (psc, hkb), which the paper only simulates (sec. Numerical validation: "we have
numerically shown that bounded synchronization can be achieved also when considering a
partial state coupling or a HKB coupling")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hkbproof import paper
from hkbproof.bounds.boxes import BoxChoice
from hkbproof.io import load_network
from hkbproof.model.couplings import Coupling, FullState, HKBCoupling, PartialState
from hkbproof.model.network import Box
from hkbproof.quad.records import DEFAULT_SCAN
from hkbproof.report.document import Block, Paragraph, Table, fmt
from hkbproof.reproduce import Context, Section, Verdict, recipe
from hkbproof.simulation.integrate import trajectory_bounds

# issue 11's cases: the paper's three couplings on paper-6 and the corollary's c on paper-5
BOUNDS_CASES: tuple[tuple[str, Coupling], ...] = (
    ("paper-6", FullState(c=0.15)),
    ("paper-6", PartialState(c1=0.15, c2=0.15)),
    ("paper-6", HKBCoupling(a=-1.0, b=-1.0, c=0.15)),
    (paper.QUAD_NETWORK, FullState(c=paper.QUAD_EXAMPLE["c_sync"])),
)

# where the paper shows bounded synchronization under psc and hkb by simulation only
PEOPLE_CASES: tuple[tuple[str, Coupling, str], ...] = (
    ("paper-6", PartialState(c1=0.15, c2=0.15), "Table rhoKcomp, Fig. syncLev6a"),
    ("paper-6", HKBCoupling(a=-1.0, b=-1.0, c=0.15), "Table rhoKcomp, Fig. syncLev6a"),
    (paper.QUAD_NETWORK, PartialState(c1=0.1, c2=0.1), "Fig. eta"),
    (paper.QUAD_NETWORK, HKBCoupling(a=-1.0, b=-1.0, c=0.1), "Fig. eta"),
)


# the one thing --quick leaves out of these recipes: the network-energy proof of HKB boxes, whose
# sum-of-squares programs take about a minute a case (the full reproduce runs it)
QUICK_SKIP = ("--quick does not run the sum-of-squares energy proof of HKB boxes (about a minute a case); the full "
              "`hkbproof reproduce` does")


def _methods(ctx: Context) -> tuple[str, ...]:
    from hkbproof.bounds.prove import ENERGY, NETWORK, NODEWISE

    return (NODEWISE, NETWORK) if ctx.quick else (NODEWISE, NETWORK, ENERGY)


def _pair(p: tuple[float, float] | None) -> str:
    return "–" if p is None else f"{p[0]:.4g}, {p[1]:.4g}"


@recipe("provenBounds")
def proven_bounds(ctx: Context) -> Section:
    from hkbproof.bounds.prove import prove_bounds
    from hkbproof.quad.theorem import certify_quad

    rows, data, why = [], [], []
    proven_ratios: list[float] = []
    quad_rows: list[Verdict] = []
    for name, coupling in BOUNDS_CASES:
        run = ctx.simulate(name, coupling)
        net = run.network
        proof = prove_bounds(net, methods=_methods(ctx))
        sim = trajectory_bounds(run.trajectory)
        box = None if proof.box is None else proof.box.pair
        ratio = None if box is None else (box[0] / sim[0], box[1] / sim[1])
        if proof.proven and ratio is not None:
            proven_ratios.append(max(ratio))
        strip = "–" if proof.strip is None else f"{proof.strip.bound:.4g} ({proof.strip.bound / sim[1]:.2f}×)"
        rows.append((f"{name}, {coupling.describe()}", "yes" if proof.proven else "**no**", proof.method,
                     _pair(box), strip, _pair(sim), _pair(ratio) if ratio else "see below"))
        if not proof.proven:
            why.append(f"{name}, {coupling.describe()}: {proof.reason}"
                       + (f" ({QUICK_SKIP})" if ctx.quick and coupling.kind == "hkb" else ""))
        data.append({"network": name, "coupling": coupling.to_dict(), "proven": proof.proven,
                     "box": box, "simulated": sim, "x0_inside": proof.contains_x0, "reason": proof.reason,
                     "velocity_strip": None if proof.strip is None else proof.strip.bound})
        if name == paper.QUAD_NETWORK and proof.box is not None:
            q = paper.QUAD_EXAMPLE
            runs = ((run.trajectory.t, run.trajectory.x),)
            on_proof = certify_quad(net, box=BoxChoice(box=proof.box, source="proven", detail=proof.method,
                                                       proof=proof), runs=runs)  # M_i on the proven node sets
            on_paper = certify_quad(net, box=Box(x1_max=q["p_M"], x2_max=q["v_M"]), runs=runs)
            quad_rows.append(Verdict(
                item=f"{paper.thm('corollary')} on {name} at c = {q['c_sync']}: the box $p_M$ = {q['p_M']}, "
                     f"$v_M$ = {q['v_M']}",
                paper="read off a simulation",
                ours=f"proven box {_pair(box)} (the run's sup {_pair(sim)}); on it status "
                     f"{on_proof.status}, ε = {fmt(on_proof.epsilon, 4)} (on the paper's box: {on_paper.status}, "
                     f"ε = {fmt(on_paper.epsilon, 4)})",
                verdict="beyond the paper",
                reason="the corollary's hypothesis 4 is proven here; the paper's box is a measurement with margin"))
    not_proven = [f"{name}, {coupling.kind}" + (" (its energy proof is not run in --quick)"
                                                if ctx.quick and coupling.kind == "hkb" else "")
                  for (name, coupling), r in zip(BOUNDS_CASES, data, strict=True) if not r["proven"]]
    hkb = [r for (_, coupling), r in zip(BOUNDS_CASES, data, strict=True) if coupling.kind == "hkb" and r["proven"]]
    hkb_ratio = "" if not hkb else f" ({hkb[0]['box'][0] / hkb[0]['simulated'][0]:.2f}× the run's)"  # type: ignore
    verdicts = (
        Verdict(item="Trajectory bounds of the paper's examples (hypothesis 4 of the corollary, the box of "
                     "Theorem 1)", paper="read off simulations",
                ours=f"proven for {len(proven_ratios)} of {len(data)} cases, within "
                     f"{max(proven_ratios, default=math.nan):.2f}× of the simulated sup"
                     + (f"; not proven: {', '.join(not_proven)}" if not_proven else ""),
                verdict="beyond the paper",
                reason="forward-invariant sets re-checked in interval or exact arithmetic (`hkbproof bounds`)"),
        *quad_rows,
    )
    blocks: tuple[Block, ...] = (
        Table(("case", "proven", "method", "proven box $p_M$, $v_M$", "velocity strip $B$ (over the run's $v_M$)",
               "sup of the run from $x_0$", "proven / simulated (or why not)"), tuple(rows),
              caption="Forward-invariant sets containing $x_0$, their boxes, and the sup of the run (T = 200 s)"),
        *(Paragraph(f"Not proven, {w}") for w in why),
        Paragraph("Under the HKB coupling on paper-6 no product of node sets can be invariant: at the point where a "
                  "node's set crosses the position axis, the neighbours' HKB input exceeds the node's own restoring "
                  "force for every crossing point (`hkbproof bounds paper-6 --coupling hkb` gives the numbers, read "
                  "off the simulated orbits: an estimate). The velocities are proven by the strip: the HKB coupling "
                  "with a, b ≤ 0 can only slow the fastest node, so $|x_{i2}| \\le B$ is forward invariant whatever "
                  "the positions (`bounds.strip`). The positions are proven by a network energy whose coupling only "
                  "dissipates, inside the strip, with a sum-of-squares certificate checked exactly (`bounds.energy`); "
                  f"its box is loose in the positions{hkb_ratio}, because the level must exceed every state where the "
                  "energy can still grow and each node is bounded as if it carried the whole level."
                  + (f" ({QUICK_SKIP}.)" if ctx.quick else "")),
    )
    return Section(name="provenBounds", title="Proven trajectory boxes for the paper's examples", blocks=blocks,
                   verdicts=verdicts, data={"cases": data})


@dataclasses.dataclass(frozen=True)
class _AtScale:
    """QUAD at one scale inside a certified range, on the box `bounds.boxes.choose_box` gives there."""
    coupling: str
    scale: float
    box: tuple[float, float]
    box_source: str
    box_proof_failed: str | None
    status: str
    epsilon: float | None
    eta: float

    def summary(self) -> str:
        return f"{self.coupling}: {self.status} (box {self.box_source}), ε = {fmt(self.epsilon, 4)}"


def _inside_first_range(ctx: Context, name: str, coupling: Coupling,
                        ranges: tuple[tuple[float, float], ...]) -> _AtScale | None:
    """QUAD at the geometric middle of the first certified range (capped at 4x its start), on
    the box of a run at that strength: proven where `hkbproof bounds` proves one."""
    from hkbproof.quad.study import quad_study
    from hkbproof.simulation.integrate import eta_tail_max, simulate

    if not ranges:
        return None
    lo, hi = ranges[0]
    scale = float(np.sqrt(lo * min(hi, 4 * lo)))
    net = load_network(name).replace(coupling=coupling.with_scale(scale))
    traj = simulate(net, T=ctx.T)
    quick_hkb = ctx.quick and coupling.kind == "hkb"  # its box would need the energy proof (QUICK_SKIP)
    study = quad_study(net, bounds="simulated" if quick_hkb else "auto", run=traj, extras=False, scan_points=0)
    choice, r = study.box, study.result
    return _AtScale(coupling=net.coupling.describe(), scale=scale, box=(choice.box.x1_max, choice.box.x2_max),
                    box_source=choice.source, box_proof_failed=QUICK_SKIP if quick_hkb else choice.proof_failed,
                    status=r.status,
                    epsilon=r.epsilon, eta=eta_tail_max(traj))


@recipe("peopleCouplings")
def people_couplings(ctx: Context) -> Section:
    """At the paper's strength: the run, and QUAD on the run's box; then along the coupling's
    ray the certified ranges on that box, and a certificate inside the first range on the box
    of a run at that strength (proven when `bounds.boxes.choose_box` can prove it)."""
    from hkbproof.quad.study import quad_study

    rows, verdicts, data, estimated = [], [], [], []
    for name, coupling, where in PEOPLE_CASES:
        run = ctx.simulate(name, coupling)
        net, traj = run.network, run.trajectory
        at_paper = quad_study(net, bounds="simulated", run=traj, extras=False, scan_points=0).result
        ranges = at_paper.threshold.ranges if at_paper.threshold is not None else ()
        ranges_str = at_paper.threshold.text() if at_paper.threshold is not None else "none"
        inside = _inside_first_range(ctx, name, coupling, ranges)
        case = f"{name}, {coupling.describe()}"
        if inside is not None and inside.box_source != "proven":
            estimated.append(f"{name}, {coupling.kind}")
        rows.append((case, f"{run.eta_tail_max:.3g}", at_paper.status, ranges_str,
                     "–" if inside is None else inside.summary(), "–" if inside is None else f"{inside.eta:.3g}"))
        data.append({"network": name, "coupling": coupling.to_dict(), "eta_tail_max": run.eta_tail_max,
                     "status_at_paper_strength": at_paper.status, "reason": at_paper.reason,
                     "ranges_on_run_box": [list(x) for x in ranges],
                     "inside_first_range": None if inside is None else dataclasses.asdict(inside)})
        verdicts.append(Verdict(
            item=f"{where}: bounded synchronization under {coupling.describe()} on {name}",
            paper="shown by simulation only",
            ours=f"simulated max η (last half) {run.eta_tail_max:.3g}; QUAD at this strength: {at_paper.status}; "
                 f"certified scales on the run's box {ranges_str}"
                 + ("" if inside is None else f"; at {inside.summary()}, simulated max η {inside.eta:.3g}"),
            verdict="beyond the paper",
            reason="the paper proves nothing for psc or hkb; the certificates here are interval re-checked; "
                   "a status below proven names the hypothesis that rests on a simulation (the box)"))
    estimated_note = ("" if not estimated else
                      f" Inside the range the box is read off a run for {', '.join(estimated)}: there `hkbproof "
                      "bounds` proved no box, or one too loose for a certificate, or (for hkb in --quick) was not "
                      "asked (`box_proof_failed` in the JSON says which), so those certificates are estimates.")
    blocks = (
        Table(("case", "simulated max η", "QUAD at the paper's strength", "certified scales along the ray (run's box)",
               "inside the first range (box of a run there)", "simulated max η there"), tuple(rows),
              caption="QUAD for the couplings that model people, at the paper's strengths and along their rays"),
        Paragraph("The box at the paper's strength is read off that run (an estimate); inside the first certified "
                  "range the box is proven where `hkbproof bounds` proves one, else read off the run there. A range "
                  "that ends is the analogue, for psc and hkb, of the paper's upper limit: beyond it the certificate "
                  "fails on that box, not necessarily synchronization (`hkbproof quad` simulates past the end). An end "
                  f"far beyond the scan (scales {DEFAULT_SCAN[0]:g} to {DEFAULT_SCAN[1]:g}) is where the proof of the "
                  "last certificate found stops covering (its S is indefinite), not a strength where certificates "
                  "were seen to fail." + estimated_note),
    )
    return Section(name="peopleCouplings", title="QUAD certificates for partial state and HKB coupling",
                   blocks=blocks, verdicts=tuple(verdicts), data={"cases": data})
