"""The report of `hkbproof thresholds`: every rung of the ladder side by side, what each measures,
and the figure of the ray (each rung marked; the runs' eta tail and mean rho_g along it)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof.ladder.observed import ETA_LEVEL, RHO_LEVEL
from hkbproof.ladder.rung import SOS_PROVEN_RUNG, SOS_RUNG, Rung
from hkbproof.ladder.study import Ladder
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table, fmt

STATUS_WORD = {"proven": "proven", "conditional": "conditional", "estimate": "estimate", "none": "none"}


def _scale(r: Rung) -> str:
    if r.scale is None:
        return "not reached"
    return "every scale > 0" if r.scale == 0 else fmt(r.scale, 4)


def _ratio(x: float | None) -> str:
    return "–" if x is None else f"{x:.3g}×"


def _rows(ladder: Ladder) -> tuple[tuple[str, ...], ...]:
    return tuple((r.method, f"**{STATUS_WORD[r.status]}**", _scale(r),
                  ", ".join(f"{k} = {v:.4g}" for k, v in (r.strengths or {}).items()) or "–", r.notion,
                  "–" if r.box is None else f"{r.box['x1_max']:.4g}, {r.box['x2_max']:.4g}", r.detail)
                 for r in ladder.rungs)


def _sos_note(ladder: Ladder) -> str:
    """What the sum-of-squares rung, where run, did to the conservativeness."""
    sos = ladder.rung(SOS_RUNG)
    if sos is None:
        return ""
    if sos.scale is None:
        return " (the sum-of-squares bound reaches no scale here: see its rung)"
    if ladder.conservativeness != ladder.quad_conservativeness:
        return f" (the sum-of-squares bound's; QUAD's ε alone: {_ratio(ladder.quad_conservativeness)})"
    return " (the sum-of-squares bound is not lower than QUAD's)"


def _proven_note(ladder: Ladder) -> tuple[str, ...]:
    """The conservativeness with proven bounds alone, where the sum-of-squares rungs ran."""
    if ladder.rung(SOS_PROVEN_RUNG) is None:
        return ()
    return ("proven conservativeness: the same with nothing assumed of the states (the sum-of-squares bound on "
            f"the set `hkbproof bounds` proves invariant): **{_ratio(ladder.proven_conservativeness)}**",)


def ladder_blocks(ladder: Ladder, figs: Mapping[str, str]) -> list[Block]:
    """The ladder's table, its conservativeness and the figure: what another report embeds."""
    d = ladder.direction
    ray = ", ".join(f"{k} = {v:g} s" for k, v in d.ray().items())
    blocks: list[Block] = [
        Paragraph(f"Along the ray of {d.label} ({ray}; s is the scale), each rung is the least s at which its notion "
                  "of synchrony holds. Only the rungs marked proven or conditional are certificates; the others are "
                  "estimates, labelled so."),
        Table(("rung", "status", "scale s", "strengths", "measures", "box ($p_M$, $v_M$)", "how"), _rows(ladder)),
        Bullets((f"conservativeness, like with like (bounded disagreement at the observed criterion's level): the "
                 f"least certified scale with $\\varepsilon$ at most {ETA_LEVEL:.0%} of the box's largest state norm, "
                 f"over the observed $\\eta$ threshold: **{_ratio(ladder.conservativeness)}**"
                 + _sos_note(ladder),
                 "reach: the least certified scale of any bound over the observed frequency-locking threshold: "
                 f"**{_ratio(ladder.reach)}** (how far above where the group locks the proofs begin)",
                 *_proven_note(ladder),
                 "proven reach: the same for the least scale proven without an assumed box (QUAD on a box of "
                 f"`hkbproof bounds`): **{_ratio(ladder.proven_reach)}**")),
    ]
    if (own := ladder.own_scale) is not None:
        below, above = ladder.reached_at(own)
        blocks.append(Paragraph(
            f"The network's own coupling sits at s = {fmt(own, 4)}. Reached there: "
            + (", ".join(r.method for r in below) or "no rung") + "; not reached: "
            + (", ".join(f"{r.method} ({_scale(r)})" for r in above) or "none") + "."))
    if "ladder" in figs:
        blocks.append(Figure(figs["ladder"], "The ray: the runs' worst $\\eta$ tail over the state scale and worst "
                                             "mean $\\rho_g$ at each scale, with every rung marked."))
    return blocks


def ladder_document(ladder: Ladder, figs: Mapping[str, str], notes: tuple[str, ...] = ()) -> Document:
    obs = ladder.observed
    blocks: list[Block] = [
        *([Bullets(notes)] if notes else []),
        Heading("The ladder"),
        *ladder_blocks(ladder, figs),
        Heading("What each rung measures"),
        Bullets((f"observed, eta: max $\\eta(t)$ over the second half of each run at most {ETA_LEVEL:.0%} of the "
                 "largest $|x(t)|$ there (eq. gbseqdef), for every run; the paper's theorems bound $\\eta$",
                 f"observed, rho: the time mean of $\\rho_g$ (eqs. r2, r3) at least {RHO_LEVEL:g} in every run",
                 "observed, lock: no node slips against another: every pair's unwrapped phase difference stays within "
                 "an arc shorter than $\\pi$ over the tail (from half the run to 95 % of it)",
                 "linear: the master stability function $\\Lambda(K)$, the largest Floquet exponent of "
                 "$\\dot\\xi = (J(s(t)) - K\\Gamma)\\xi$ on the mean node's limit cycle (Pecora & Carroll 1998), "
                 "$\\Gamma$ the coupling's linearisation at synchrony; stable when $\\Lambda(s\\lambda_k) < 0$ for "
                 "every nonzero eigenvalue of $L_N$. Exact for identical nodes only",
                 "phase: the phase-reduced network (adjoint phase response curve of the mean node's cycle, the "
                 "interaction function $H$ averaged over a cycle, each node's own cycle frequency); the least scale "
                 "with a stable phase-locked state, continued from strong coupling. Valid for weak coupling and "
                 "near-identical nodes: for two nodes detuned by 5 % it meets the simulated locking threshold within "
                 "10 % under every coupling (the tests); where it sits far from the observed rung, the group is far "
                 "from those assumptions",
                 "QUAD (eq. QUADthMinc) and contraction (Theorem ctheorythm's virtual system, verified on a cover of "
                 "the box): certificates of bounded disagreement, on the box of the table; a given box makes them "
                 "conditional (the states are assumed to stay in it)",
                 "sum of squares (beyond QUAD, where run): $\\dot V \\le -\\lambda V + \\mu$ on a region for "
                 "$V = \\sum_i N_i (x_i - m)^T Q (x_i - m)$ ($m$ the degree-weighted mean), an exact polynomial "
                 "identity with sums of squares (the S-procedure for the region), checked in exact arithmetic; then "
                 "$\\limsup \\eta \\le \\sqrt{\\mu / (\\lambda N_{min} \\lambda_{min}(Q))}$. $Q \\succeq I$ and "
                 "$\\lambda$ are chosen by the program for the least bound ($Q$ in the rung). It uses the network's "
                 "polynomial field itself where QUAD bounds the node field and the heterogeneity over the box. On "
                 "the box it is conditional like QUAD's (walked from QUAD's scale for the level, else from the "
                 "observed η threshold); on the set `hkbproof bounds` proves invariant (its box, and the "
                 "partial-state parallelogram or the nodes' ellipses in it) it is proven")),
    ]
    if ladder.kuramoto is not None:
        k = ladder.kuramoto
        blocks += [Heading("Check of the phase rung against Dörfler & Bullo (2011)"), Paragraph(
            f"With $H$ replaced by its first sine term ($h_1$ = {k.h1:.4g}; the sine carries "
            f"{k.sine_share:.1%} of $H$'s odd part), the complete graph's phase model is Kuramoto's with "
            f"$K = s h_1 n/(n-1)$. Locking needs $K \\ge n(\\omega_{{max}} - \\omega_{{min}})/(2(n-1))$, i.e. s ≥ "
            f"{k.necessary:.4g}, and $K > \\omega_{{max}} - \\omega_{{min}}$ suffices (their Theorem 4.1), i.e. s > "
            f"{k.sufficient:.4g}. The continuation on the sine model locks from s = {fmt(k.scale, 4)}: "
            + ("between the two, as it must." if k.consistent else "**outside them: the continuation fails here**."))]
    blocks.append(Heading("The runs"))
    blocks.append(Paragraph(
        f"{obs.members} runs per scale (x0 and uniform random states of the box {obs.box.x1_max:.4g}, "
        f"{obs.box.x2_max:.4g}; seed {obs.seed}), T = {obs.T:g} s, RK4 at dt = {obs.dt:g} (the sweep kernels), "
        f"{obs.runs.scales.size} scales." + (f" Runs diverge from s = {obs.runs.diverged_from:.3g} on; those scales "
                                            "are not judged." if obs.runs.diverged_from is not None else "")))
    title = f"hkbproof thresholds: {ladder.network.name}, {ladder.direction.short} ray"
    return Document(title=title, blocks=tuple(blocks))


def ladder_figures(ladder: Ladder) -> dict[str, Callable[[Path], None]]:
    from hkbproof.report import figures

    runs = ladder.observed.runs

    def draw(stem: Path) -> None:
        fig, ax = figures.new_figure(7.5, 4.6)
        with np.errstate(all="ignore"):
            eta = np.nanmax(np.where(runs.diverged, np.nan, runs.eta_ratio), axis=1)
            rho = np.nanmin(np.where(runs.diverged, np.nan, runs.rho_g), axis=1)
        ax.plot(runs.scales, eta, "o-", ms=3, color="C0", label="worst $\\eta$ tail / state scale")
        ax.plot(runs.scales, rho, "s-", ms=3, color="C2", label="worst mean $\\rho_g$")
        ax.axhline(ETA_LEVEL, color="C0", ls=":", lw=1)
        ax.axhline(RHO_LEVEL, color="C2", ls=":", lw=1)
        for r in ladder.rungs:
            if r.scale == 0:  # nothing to mark on a log axis: said in the legend
                ax.plot([], [], " ", label=f"{r.method} ({r.status}): every scale > 0")
        marks = [r for r in ladder.rungs if r.scale]
        for k, r in enumerate(marks):
            ax.axvline(float(r.scale or 0), color=f"C{(k + 3) % 10}", ls="--", lw=1.2,
                       label=f"{r.method} ({r.status}): {r.scale:.3g}")
        if ladder.own_scale:
            ax.axvline(ladder.own_scale, color="k", lw=2, alpha=0.6, label=f"the network's own: {ladder.own_scale:.3g}")
        ax.set_xscale("log")
        ax.set_xlabel(f"scale s along the {ladder.direction.short} ray")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
        figures.save(fig, stem)

    return {"ladder": draw}
