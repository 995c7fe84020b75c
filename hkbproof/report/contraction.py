"""The report of `hkbproof contraction`: the symbolic derivation (virtual system, Jacobian,
RdB09 truth table, CFS, interval of Theorem ctheorythm) and, with parameters, the theorem
evaluated beside the rigorous thresholds, the error bound and the simulation check."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof import paper
from hkbproof.contraction.analysis import ContractionResult
from hkbproof.contraction.virtual import latex
from hkbproof.model.couplings import COUPLINGS
from hkbproof.model.network import PARAMETER_NAMES
from hkbproof.report.boxes import box_blocks
from hkbproof.report.document import (
    Block,
    Bullets,
    Document,
    Equation,
    Figure,
    Heading,
    Paragraph,
    Table,
    fmt,
    status_blocks,
)

NORM_NAMES = {
    "inf-diag": "$\\lVert Dx \\rVert_\\infty$, $D$ diagonal",
    "2-diag": "$\\sqrt{x^T P x}$, $P$ diagonal",
    "2-full": "$\\sqrt{x^T P x}$, $P$ full",
}


def _box_word(res: ContractionResult) -> str:
    """'proven box', 'given box' or 'estimated box': the figure and the text say where it came from."""
    return f"{res.box_source or 'assumed'} box"


def _tf(v: bool | None) -> str:
    return "undecidable" if v is None else ("true" if v else "false")


def _derivation(res: ContractionResult) -> list[Block]:
    vs, rd = res.virtual, res.rdb09
    n_txt = f"N = {res.N}" if isinstance(res.N, int) else "symbolic N"
    blocks: list[Block] = [
        Heading("Virtual system"),
        Paragraph(f"Complete graph, {n_txt}, {COUPLINGS[res.coupling].label}; every node has N - 1 neighbours, so "
                  "$\\hat c = c/(N-1)$. Replacing $x_i$ by the virtual state $z$ and the node parameters by their "
                  "averages $\\tilde\\alpha, \\tilde\\beta, \\tilde\\gamma, \\tilde\\omega$ gives (sums over the nodes "
                  "enter as symbols):"),
        Equation(f"\\dot z = {latex(vs.rhs)}"),
        Bullets(vs.notes),
        Heading("Jacobian" + (" (eq. jacVS)" if res.coupling == "fsc" else "")),
        Equation(f"J(z) = \\frac{{\\partial \\dot z}}{{\\partial z}} = {latex(vs.jacobian)}"),
    ]
    if vs.state_dependent:
        blocks.append(Paragraph("**The Jacobian depends on the node states** (through the sums over the nodes): "
                                "any certificate must treat their bounds as parameters."))
    a = rd.assumptions
    blocks += [
        Heading("RdB09 algorithm: statements S1-S3"),
        Paragraph("Sign assumptions: " + ("$\\tilde\\alpha, \\tilde\\beta > 0$" if a.alpha_beta_positive
                                          else "no sign assumed for $\\tilde\\alpha, \\tilde\\beta$")
                  + "; coupling strengths positive; N >= 2; "
                  + ("c possibly time-varying, so S2 is false wherever c enters (as the paper)."
                     if a.c_time_varying else "c constant.")),
        Table(("pair (i, j)", "S1: $J(i,i) < 0$", "S2: $J(i,i) = -\\rho_i$, $0 < \\rho_i < \\infty$",
               "S3: $J(i,j) \\ne 0 \\Rightarrow J(j,i) = 0$"),
              tuple((f"({s.i}, {s.j})", _tf(s.S1), _tf(s.S2), _tf(s.S3)) for s in rd.statements),
              caption="Truth table (undecidable: depends on the parameters or the state)"),
        Paragraph(f"Zero entries per row: $n_{{0_i}}$ = {', '.join(str(k) for k in rd.n0)}. {rd.reason}."),
    ]
    if not rd.certifiable:
        blocks.append(Paragraph(f"**The algorithm cannot certify anything here.** {rd.reason}."))
        return blocks
    blocks.append(Heading("Conditions for synchronization (CFS) and the interval for c"))
    blocks.append(Paragraph("The 'or vice versa' of the cases without S3 makes the CFS a disjunction; each branch "
                            "is listed, then its worst case over $|z_1| \\le z_{1_{max}}, |z_2| \\le z_{2_{max}}$ "
                            "and the interval for c it implies."))
    for k, br in enumerate(rd.branches, 1):
        tag = "the branch the paper keeps" if br.paper else "the other branch (not in the paper)"
        blocks.append(Heading(f"Branch {k}: {tag}", 3))
        blocks.append(Equation("\\begin{cases}" + " \\\\ ".join(latex(r) for r in br.relations) + "\\end{cases}"))
        blocks.append(Paragraph("Worst case over the box:"))
        blocks.append(Equation("\\begin{cases}" + " \\\\ ".join(latex(r) for r in br.worst_case) + "\\end{cases}"))
        lo = "-\\infty" if br.c_lower is None else latex(br.c_lower)
        hi = "\\infty" if br.c_upper is None else latex(br.c_upper)
        blocks.append(Equation(f"{lo} < c < {hi}"))
        if br.unsolved:
            blocks.append(Paragraph("Not solved for c: " + "; ".join(f"${latex(r)}$" for r in br.unsolved)))
    if res.coupling == "fsc":
        blocks.append(Paragraph("The paper's branch is eq. coupStrenCT2, "
                                "$\\frac{N-1}{N}(2\\tilde\\alpha z_{1_{max}} z_{2_{max}} + \\tilde\\omega^2 + "
                                "\\tilde\\gamma) < c < \\frac{N-1}{N}$. These CFS are claims; the sections below check "
                                "them against exact contraction conditions."))
    return blocks


def _threshold_rows(res: ContractionResult) -> tuple[tuple[str, ...], ...]:
    return tuple((NORM_NAMES[x.norm], x.norm, f"**{fmt(x.c_min)}**" if x.verified else "none (check failed)",
                  fmt(x.c_candidate), fmt(x.c_sampled), str(x.cells), ", ".join(x.solver_statuses) or "none")
                 for x in res.thresholds)


def _numeric(res: ContractionResult, figs: Mapping[str, str]) -> list[Block]:
    if res.params is None or res.box is None:
        if res.params is None:
            return [Paragraph("No parameters given (`--params NETWORK`): the derivation is symbolic only.")]
        return []
    th, p, box = res.theorem, res.params, res.box
    blocks: list[Block] = [
        Heading("Theorem 1 evaluated"),
        Table(("quantity", "value"), (
            ("parameters", f"averaged over the nodes of {res.network_name}" if res.network_name else "given"),
            ("$\\tilde\\alpha, \\tilde\\beta, \\tilde\\gamma, \\tilde\\omega$",
             ", ".join(f"{p[k]:.5g}" for k in PARAMETER_NAMES)),
            ("box $z_{1_{max}}, z_{2_{max}}$", f"{box.x1_max:.4g}, {box.x2_max:.4g} ({res.box_source}: "
                                               f"{res.box_detail})"),
            (f"lower end of {paper.eq('coupStrenCT2')}", fmt(th.c_lower_value)),
            ("upper end (N - 1)/N", fmt(th.c_upper_value)),
            ("interval empty", "**yes**" if th.interval_empty else "no"),
        ), caption=f"{paper.thm('ctheorythm')} with numbers"),
    ]
    if th.interval_empty:
        who = res.network_name or "these parameters"
        floor = (res.N - 1) / res.N * (p["omega"] ** 2 + p["gamma"])
        why = (f" Already $(N-1)/N\\,(\\tilde\\omega^2 + \\tilde\\gamma)$ = {floor:.4g} exceeds (N-1)/N, so no "
               "bounds on z can help." if p["omega"] ** 2 + p["gamma"] >= 1 else "")
        blocks.append(Paragraph(f"**The interval is empty: Theorem 1 certifies nothing for {who}.**{why}"))
    if res.thresholds:
        blocks += [
            Heading("Rigorous check over the box"),
            Paragraph("One constant weight or metric must serve at every attainable Jacobian. The box is covered by "
                      "cells; on a cell the features $(z_1z_2, z_1^2, z_2^2)$, in which $J$ is affine, lie in the "
                      "convex hull of finitely many points (the corners of their exact ranges, or a first-order "
                      "expansion plus its $O(h^2)$ remainder box, whichever is tighter), so $J$ on the cell lies in "
                      "the "
                      "hull of $J$ at those points. Matrix measures are convex in $J$: a weight whose measure is "
                      "$\\le 0$ at every such point of every cell makes the virtual system non-expanding on the whole "
                      "box. The least c over the points is found by bisection (inf-norm: the optimal $r$ of "
                      "$\\max(J_{11} + |J_{12}| r, J_{22} + |J_{21}|/r)$; 2-norms: LMIs $PJ + J^TP \\preceq 0$, "
                      "second-order cones in Clarabel, answers other than solved counted as infeasible), the cells "
                      "whose relaxation binds are split, and the result is checked in "
                      "interval arithmetic (python-flint arb) at $c_{min}(1 + 1\\%)$ on every cell."),
            Paragraph("*Every larger c contracts too.* For fsc on the complete graph $J(z, c) = J(z, 0) - s c I$ with "
                      "$s = N/(N-1)$ (eq. (27) [jacVS]), and for any fixed weight $\\mu(J - scI) = \\mu(J) - sc$. A "
                      "weight verified at $c_{min}$ therefore gives $\\mu(J(z, c)) \\le -s(c - c_{min}) < 0$ on the "
                      "box for every $c > c_{min}$. $\\square$"),
            Table(("norm", "name", "verified $c_{min}$", "solver's proposal", "sampled (lower estimate)", "cells",
                   "solver answers not optimal (counted as infeasible)"),
                  _threshold_rows(res),
                  caption="Least coupling strength from which the virtual system provably contracts on the box; the "
                          "true threshold lies between the sampled lower estimate and the verified value"),
            Bullets((
                f"paper's interval ({paper.eq('coupStrenCT2')}): {fmt(th.c_lower_value)} < c < "
                f"{fmt(th.c_upper_value)}" + (" — empty" if th.interval_empty else ""),
                "interval matrix (each entry bounded separately; valid but cruder), inf-norm: "
                f"$c_{{min}}$ = {fmt(res.interval_matrix_c_min)}",
            )),
        ]
        if "contraction_thresholds" in figs:
            blocks.append(Figure(figs["contraction_thresholds"],
                                 "The paper's interval against the verified thresholds"))
    if res.rates:
        rows = tuple((NORM_NAMES[r.norm], r.norm, fmt(r.rate) if r.verified else "none",
                      "yes" if r.verified else "no") for r in res.rates)
        blocks += [Heading(f"At the chosen c = {res.c:g}"),
                   Table(("norm", "name", "verified rate k", "verified"), rows,
                         caption="Contraction rate at the chosen c: s (c - c_min) with the threshold's weight, or a "
                                 "better weight found at c (90 % of the solver's rate, interval-checked)")]
        items = [f"paper's CFS (worst case) hold at c: {_tf(th.holds_at_c)}; before the worst case, on a grid of "
                 f"the box: {_tf(th.pointwise_at_c)}"]
        if res.spectral_abscissa is not None:
            v, a, b = res.spectral_abscissa
            items.append(f"largest real part of an eigenvalue of J over the box: {v:.4g} at z = ({a:.3g}, {b:.3g})"
                         + (" — **not Hurwitz: no norm contracts**" if v > 0 else ""))
        blocks.append(Bullets(tuple(items)))
    return blocks


def _bound_and_simulation(res: ContractionResult, figs: Mapping[str, str]) -> list[Block]:
    blocks: list[Block] = []
    eb, sim = res.error_bound, res.simulation
    if eb is not None:
        blocks += [
            Heading("Explicit error bound (beyond the paper)"),
            Paragraph("With averaged parameters the nodes are not solutions of the virtual system: node i obeys it "
                      "up to $d_i = f_i - \\tilde f$, bounded on the box by $D_i$ (interval arithmetic). Contraction "
                      "with rate k gives $\\limsup |x_i - x_j| \\le (D_i + D_j)/k$ in the certificate's norm, hence "
                      "$|x_i - \\bar x| \\le E_i = \\frac{1}{N}\\sum_{j \\ne i}(D_i + D_j)/k$ and "
                      "$\\limsup \\eta \\le C \\sqrt{\\sum_i E_i^2}$ with $|v|_2 \\le C |v|$: "
                      "$C = \\sqrt{1 + 1/r^2}$ for $\\max(r|v_1|, |v_2|)$, $C = 1/\\sqrt{\\lambda_{min}(P)}$ for "
                      "$\\sqrt{v^T P v}$. Its status is the result's: " + res.status + "."),
            Bullets((
                f"norm {eb.norm}, verified rate k = {eb.rate:.4g}, C = {eb.euclid_constant:.4g}",
                "$D_i$ = " + ", ".join(f"{d:.3g}" for d in eb.D),
                f"$\\max_{{i,j}} (D_i + D_j)/k$ = {eb.pair_bound_max:.4g}; bound on $\\lim\\sup\\eta$ = "
                f"**{eb.eta_bound:.4g}**",
            )),
        ]
    elif res.rates:
        why = "the box hypothesis failed" if sim is not None and not sim.inside_box else \
            f"nothing is certified at c = {res.c:g}"
        blocks.append(Paragraph(f"No error bound: {why}."))
    if sim is not None:
        blocks.append(Heading("Numerical check"))
        box = res.box
        assert box is not None
        bound = f", bound {eb.eta_bound:.4g}" if eb is not None else ""
        items = [f"simulated at c = {sim.c:g} for T = {sim.T:g} s (DOP853): measured $\\max\\eta$ over the last half "
                 f"= **{sim.eta_tail_max:.4g}**{bound}",
                 f"trajectory bounds max $|x_{{i1}}|$ = {sim.bounds[0]:.4g}, max $|x_{{i2}}|$ = {sim.bounds[1]:.4g}; "
                 f"box {box.x1_max:.4g}, {box.x2_max:.4g}"]
        if eb is not None:
            trivial = 2 * box.largest_norm(res.N)
            items.append(f"for scale: any states in the box have $\\eta \\le 2\\sqrt{{N(z_{{1_{{max}}}}^2 + "
                         f"z_{{2_{{max}}}}^2)}}$ = {trivial:.4g}")
        items.append("trajectories stayed inside the box" + (" (by construction: the box was read off this run)"
                                                             if res.box_source == "estimated" else "")
                     if sim.inside_box else
                     f"**the trajectories LEFT the {_box_word(res)} ({sim.exit}): the box hypothesis FAILED**")
        blocks.append(Bullets(tuple(items)))
        for name, cap in (("contraction_eta", "$\\eta(t)$ of the simulation" + (" and the asymptotic bound"
                                                                                if eb is not None else "")),
                          ("contraction_phase",
                           f"Node trajectories in the $(x_1, x_2)$ plane and the {_box_word(res)}")):
            if name in figs:
                blocks.append(Figure(figs[name], cap))
    return blocks


def contraction_document(res: ContractionResult, figs: Mapping[str, str]) -> Document:
    title = f"hkbproof contraction: N = {res.N}, {res.coupling}" + (f", {res.network_name}" if res.network_name else "")
    reason = None if res.certified else ("the box hypothesis is contradicted by the simulation"
                                         if res.simulation is not None and not res.simulation.inside_box else None)
    blocks: list[Block] = status_blocks(res.status, reason) if res.rates else []
    if res.findings:
        blocks += [Heading("Findings"), Bullets(res.findings)]
    blocks += _derivation(res) + _numeric(res, figs) + box_blocks(res.box_choice, ("z_{1_{max}}", "z_{2_{max}}")) \
        + _bound_and_simulation(res, figs)
    return Document(title=title, blocks=tuple(blocks))


def contraction_figures(res: ContractionResult) -> dict[str, Callable[[Path], None]]:
    out: dict[str, Callable[[Path], None]] = {}
    from hkbproof.report import figures

    if res.thresholds:
        def thresholds(stem: Path) -> None:
            fig, ax = figures.new_figure(7.5, 3.2)
            th = res.theorem
            rows: list[tuple[str, float, float | None]] = []
            if th.c_lower_value is not None:  # None when eq. coupStrenCT2 could not be evaluated
                rows.append((f"paper, {paper.eq('coupStrenCT2')}", th.c_lower_value, th.c_upper_value))
            rows += [(f"{x.norm} (verified on the box)", x.c_min, None) for x in res.thresholds if x.c_min is not None]
            if res.interval_matrix_c_min is not None:
                rows.append(("inf-diag, interval matrix", res.interval_matrix_c_min, None))
            right = max(v for _, lo, hi in rows for v in (lo, hi) if v is not None) * 1.3
            for k, (_, lo, hi) in enumerate(rows):
                y = len(rows) - 1 - k
                if hi is None:
                    ax.plot([lo, right], [y, y], lw=6, color=f"C{k}", solid_capstyle="butt")
                    ax.annotate(f"c > {lo:.3g}", (lo, y), xytext=(3, 6), textcoords="offset points", fontsize=9)
                elif lo < hi:
                    ax.plot([lo, hi], [y, y], lw=6, color=f"C{k}")
                else:  # empty interval: show both ends
                    ax.plot([hi, lo], [y, y], ls=":", color="grey")
                    ax.plot([hi], [y], "<", color="C0")
                    ax.plot([lo], [y], ">", color="C0")
                    ax.annotate(f"empty: needs c > {lo:.3g} and c < {hi:.3g}", ((lo + hi) / 2, y),
                                xytext=(0, 6), textcoords="offset points", ha="center", fontsize=9)
            if res.c is not None:
                ax.axvline(res.c, color="k", ls="--", lw=1, label=f"chosen c = {res.c:g}")
                ax.legend(fontsize=9, loc="upper right")
            ax.set_yticks(range(len(rows)), [r[0] for r in rows][::-1])
            ax.set_xlim(0, right)
            ax.set_ylim(-0.6, len(rows) - 0.3)
            ax.set_xlabel("coupling strength c")
            ax.set_title("Values of c for which contraction is claimed (paper) or proved (norms)", fontsize=10)
            figures.save(fig, stem)

        out["contraction_thresholds"] = thresholds
    sim = res.simulation
    if sim is not None:
        def eta_plot(stem: Path) -> None:
            b = res.box
            assert b is not None
            lines = {} if res.error_bound is None else {"asymptotic bound (contraction)": res.error_bound.eta_bound}
            lines["any states in the box"] = 2 * b.largest_norm(res.N)
            figures.plot_series(sim.t, {"$\\eta(t)$ (simulation)": np.maximum(sim.eta, 1e-16)}, stem,
                                ylabel="$\\eta(t)$", logy=True, hlines=lines,
                                title=f"Synchronization error at c = {sim.c:g}")

        def phase(stem: Path) -> None:
            fig, ax = figures.new_figure(7.5, 4.5)
            for i in range(sim.x.shape[1]):
                ax.plot(sim.x[:, i, 0], sim.x[:, i, 1], lw=0.6, color=figures.NODE_COLOURS[i % 10],
                        label=f"node {sim.node_ids[i]}")
            b = res.box
            assert b is not None
            ax.plot([-b.x1_max, b.x1_max, b.x1_max, -b.x1_max, -b.x1_max],
                    [-b.x2_max, -b.x2_max, b.x2_max, b.x2_max, -b.x2_max], "k--", lw=1.2, label=_box_word(res))
            ax.set_xlabel("position $x_{i,1}$")
            ax.set_ylabel("velocity $x_{i,2}$")
            ax.set_title(f"Trajectories at c = {sim.c:g}", fontsize=10)
            if sim.x.shape[1] <= 10:
                ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            figures.save(fig, stem)

        out["contraction_eta"] = eta_plot
        out["contraction_phase"] = phase
    return out
