"""The report of `hkbproof quad`: the status first, then the graph and its spectrum, the theorem
we prove (with its proof), the program, the certificate and its interval re-check, the
hypotheses (proven, given or estimated), the splits compared, the simulation check, the
paper's statements beside ours, and where the paper is loose."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof import paper
from hkbproof.quad.records import QuadCertificate
from hkbproof.quad.study import SIMULATED_MAX_NODES, QuadStudy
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
from hkbproof.report.quad_theorem import theorem_blocks


def paper_couplings(name: str) -> tuple[float, ...]:
    """Couplings at which the paper reports a simulation of this network (for the comparison)."""
    q = paper.QUAD_EXAMPLE
    return (q["c_sync"], q["c_small"]) if name == paper.QUAD_NETWORK else ()


def _matrix(m: list[list[float]] | np.ndarray, digits: int = 4) -> str:
    rows = " \\\\ ".join(" & ".join(f"{v:.{digits}g}" for v in r) for r in np.asarray(m))
    return f"\\begin{{pmatrix}} {rows} \\end{{pmatrix}}"


LISTED_NODES = 12  # per-node values are listed up to this many nodes, summarised beyond


def _per_node(values: np.ndarray) -> str:
    """Per-node values, one by one for a small graph, as their range for a large one (the JSON
    keeps every value)."""
    if len(values) <= LISTED_NODES:
        return ", ".join(f"{v:.4g}" for v in values)
    return f"{np.min(values):.4g} to {np.max(values):.4g} over the {len(values)} nodes (each in the JSON)"


def _ranges(study: QuadStudy) -> str:
    t = study.result.threshold
    return "none found" if t is None or not t.ranges else t.text(most=99)


def _hkb_lemma(study: QuadStudy) -> list[Block]:
    if study.result.coupling.kind != "hkb":
        return []
    return [Paragraph("*Lemma (HKB coupling).* On each edge $\\psi(\\Delta) = G(\\Delta)\\Delta$ with "
                      "$G(\\Delta) = \\mathrm{diag}(0, -c(a + b\\Delta_1^2))$ (" + paper.eq("gshkbc") + "). For two "
                      "states of the box $\\Delta_1^2 \\in [0, (2p_M)^2]$, and $G$ is affine in $\\Delta_1^2$, so "
                      "$G(\\Delta)$ lies in the hull of $G_0 = G|_{\\Delta_1^2 = 0}$ and $G_1 = G|_{\\Delta_1^2 = "
                      "(2p_M)^2}$. Then $\\Delta^T P \\psi(\\Delta) = \\Delta^T \\mathrm{sym}(P G(\\Delta))\\Delta "
                      "\\ge "
                      "\\Delta^T S \\Delta$ whenever $S \\preceq \\mathrm{sym}(P G_0)$ and $S \\preceq \\mathrm{sym}(P "
                      "G_1)$ (a convex combination of PSD matrices is PSD). $\\square$ The HKB gain, like psc with "
                      "$c_1 = "
                      "0$, acts on velocities only: $S_{11} \\le 0$, so the node part alone must contract positions, "
                      "which needs $J_{21}$ of one sign over the box (or a linear $h$ that moves positions).")]


def _strengths(study: QuadStudy) -> list[Block]:
    r = study.result
    t = r.threshold
    if r.coupling.kind == "fsc" or t is None:
        return []
    ray = ", ".join(f"{k} = {v:.4g} s" for k, v in r.coupling.ray().items())
    items = [f"along the ray {ray}: certified for s in {_ranges(study)} (the box of hypothesis 4 as above; "
             f"{t.method})"]
    bounded = [hi for _, hi in t.ranges if math.isfinite(hi)]
    if bounded:
        items.append(f"the range is bounded above (s < {bounded[-1]:.4g}): the coupling term $S$ is indefinite, so "
                     "the $\\lambda_N$ end of the network condition fails for strong coupling. This is the true "
                     "analogue of the paper's upper limit $(N-1)/N$ of " + paper.thm("ctheorythm")
                     + ", which contraction does not need for fsc")
    for scale, tail in study.beyond:
        items.append(f"beyond it, at s = {scale:.4g}, the simulated $\\eta$ tail is {tail:.3g} (nothing is claimed "
                     "there)")
    blocks: list[Block] = [Heading("Certified coupling strengths"), Bullets(tuple(items))]
    if r.obstruction is not None:
        blocks += [Heading("Infeasibility" + (" proven" if r.obstruction.ok else " not proven")),
                   Paragraph(f"{r.reason}. Where: {r.obstruction_where}. The Farkas multipliers are supported on the "
                             "position coordinate (proof in `quad.obstruction.position_obstruction`): the coupling "
                             "does not act on the position difference, and the node part cannot contract it on this "
                             "box."),
                   Table(("re-check (arb)", "passed", "detail"),
                         tuple((n, "yes" if p else "**NO**", d) for n, p, d in r.obstruction.items))]
        if r.relief:
            blocks.append(Paragraph("What would remove it: " + r.relief))
    return blocks


def _program(study: QuadStudy) -> list[Block]:
    r = study.result
    t = r.threshold
    return [
        Heading("The programs solved"),
        Paragraph(f"Split: {r.split.label}" + (f", $h(x) = A x$ with $A = {_matrix(r.split.matrix)}$" if r.split.kind
                                              == "linear" else ", $h$ = the averaged node, its Jacobian enclosed on "
                                              "the box by the 8 vertices of the exact ranges of $x_1x_2, x_1^2, x_2^2$")
                  + f". Coupling {r.coupling.describe()} ({r.coupling.label}), scale $s$ along its ray; "
                  + ("$P, W$ diagonal (the paper's corollary form)." if r.certificate is not None
                     and r.certificate.P[0, 1] == 0 and r.certificate.W[0, 1] == 0 else "$P, W, S$ full symmetric.")),
        Paragraph("With $s$ and $\\delta$ fixed the three conditions are linear matrix inequalities. Clarabel "
                  "solves them in its standard form (each $2 \\times 2$ LMI a second-order cone): (a) max $t$ s.t. "
                  "tr $P = 2$ and $W - \\lambda S \\preceq -tI$ (a certificate exists iff $t > 0$), and (b) min "
                  "$w_{11} p_{11} + 2 w_{12} |p_{12}| + w_{22} p_{22}$ (the least $\\varepsilon$ at that rate) s.t. "
                  "$P \\succeq I$ at a trial $\\delta$; "
                  "$\\varepsilon$ is minimised over $\\delta$ by golden-section search. A solver's answer is never "
                  "used "
                  "as is: only $P$ is kept, $W$ and $S$ are rebuilt from it with a relative slack $10^{-12}$, the rate "
                  "$\\delta$ is recomputed from the rebuilt matrices, and everything is re-checked in interval "
                  "arithmetic (python-flint arb) before it is claimed. Solver statuses other than Solved count as "
                  "failure" + (f" (seen: {', '.join(r.solver_statuses)})" if r.solver_statuses else "") + "."),
        Paragraph("Certified scales: " + (t.method if t is not None else "not searched") + "."),
    ]


def _result(study: QuadStudy) -> list[Block]:
    r = study.result
    cert, t, spec = r.certificate, r.threshold, r.spectrum
    box = f"$|x_1| \\le$ {r.box.x1_max:.5g}, $|x_2| \\le$ {r.box.x2_max:.5g} ({r.box_source}: {r.box_detail})"
    rows = [("$\\lambda_2(L_N)$, $\\lambda_N(L_N)$", f"{spec.lam2:.6g}, {spec.lamN:.6g}"),
            ("enclosure $[\\lambda_{lo}, \\lambda_{hi}]$", f"[{spec.lo:.8g}, {spec.hi:.8g}] "
             + ("(proven)" if spec.verified else "(**not verified**)")),
            ("box $B$ of hypothesis 4", box),
            ("certified scales on $B$", _ranges(study)),
            ("closed form $\\tilde\\gamma/(\\lambda_2\\Gamma_{22})$ (" + paper.eq("cbarQuad") + ")",
             fmt(t.closed_form if t else None, 8)),
            ("coupling analysed", r.coupling.describe()),
            ("$M_i$ (per node, $\\ge \\sup \\lVert g_i\\rVert$ over " + _m_region(cert) + ")",
             "–" if cert is None else _per_node(cert.M)),
            ("$\\bar M$ (" + paper.eq("boundM") + ")", fmt(r.m_bar_paper, 6))]
    if cert is not None:
        rows += [("$P$", f"${_matrix(cert.P, 6)}$"), ("$W$", f"${_matrix(cert.W, 6)}$"),
                 ("$S$", f"${_matrix(cert.S, 6)}$"), ("rate $\\delta$", f"{cert.delta:.6g}")]
    rows += [("**$\\varepsilon$ (our bound, re-checked)**", f"**{fmt(r.epsilon, 6)}**"),
             ("the paper's $\\varepsilon$ (" + paper.eq("QUADthErrBound") + ") at the same $P, W$",
              f"{fmt(r.epsilon_paper, 6)} ({r.epsilon_paper_note})"),
             ("status", r.status), ("certified", "yes" if r.certified else "no")]
    if study.simulation is not None:
        sim = study.simulation
        rows.append((f"simulated max $\\eta$ over the last half ({r.coupling.describe()})",
                     f"{sim['eta_tail_max']:.4g} (T = {study.T:g} s)"))
        if "max_eta_over_bound" in sim:
            rows.append(("max over t of $\\eta(t)$ / transient bound", f"{sim['max_eta_over_bound']:.3g} (≤ 1)"))
    elif r.N > SIMULATED_MAX_NODES:
        rows.append(("simulation from $x_0$", f"none: N = {r.N} > {SIMULATED_MAX_NODES} nodes are not simulated "
                     "by this command (the box is not checked by a run)"))
    blocks: list[Block] = [Heading("Result"), Table(("quantity", "value"), tuple(rows))]
    if r.check is not None:
        blocks.append(Table(("interval re-check", "passed", "detail"),
                            tuple((n, "yes" if p else "**NO**", d) for n, p, d in r.check.items)))
    return blocks


def _m_region(cert: QuadCertificate | None) -> str:
    """Where the M_i of a certificate are taken."""
    if cert is None or cert.node_boxes is None:
        return "$B$"
    return "its proven ellipse within its own proven box" if cert.node_sets is not None else "its own proven box"


def _published_box(study: QuadStudy) -> list[Block]:
    pub, r = study.published_box, study.result
    if pub is None:
        return []
    larger = r.box.x1_max >= pub.box.x1_max and r.box.x2_max >= pub.box.x2_max
    on_sets = r.certificate is not None and r.certificate.node_sets is not None
    smaller = r.epsilon is not None and pub.epsilon is not None and r.epsilon < pub.epsilon
    why = ""
    if larger and on_sets:
        why = (" The proven box contains the paper's, but each $M_i$ is taken over node $i$'s proven ellipse "
               "inside it, which misses the box's corner where every term of $g_i$ peaks at once"
               + (": the proven bound is the smaller one." if smaller else "."))
    elif larger:
        why = (" The proven box contains the paper's, so its $M_i$ are larger: the price of a bound that no "
               "longer rests on one simulation.")
    return [Paragraph(f"On the paper's box ($p_M$ = {pub.box.x1_max:g}, $v_M$ = {pub.box.x2_max:g}, read off a "
                      f"simulation in the paper) the same program gives $\\varepsilon$ = {fmt(pub.epsilon, 5)} "
                      f"(status {pub.status}); on the proven box $\\varepsilon$ = {fmt(r.epsilon, 5)} (status "
                      f"{r.status})." + why)]


def _hypotheses(study: QuadStudy) -> list[Block]:
    r = study.result
    items = [f"{h.name}: **{h.source}** ({h.detail})" + (f"; **contradicted**: {h.contradicted}" if h.contradicted
                                                         else "") for h in r.hypotheses]
    items.append("Unequal $\\gamma_i$ (beyond the paper's corollary): with $A_{22} = \\tilde\\gamma$ the rest "
                 "$(\\gamma_i - \\tilde\\gamma) x_{i2}$ is part of $g_i$ and of $M_i$.")
    return [Heading("Hypotheses: proven, given or estimated"), Bullets(tuple(items))]


def _splits(study: QuadStudy) -> list[Block]:
    rows = tuple((s.label, s.threshold, fmt(s.epsilon, 5), s.status) for s in study.splits)
    return [Heading("Effect of the split (beyond the paper)"),
            Table(("split", "certified scales on $B$", f"$\\varepsilon$ at {study.result.coupling.describe()}",
                   "status"), rows),
            Paragraph(_splits_note(study))]


def _splits_note(study: QuadStudy) -> str:
    if study.result.threshold is None and not any(s.epsilon is not None for s in study.splits):
        return "No split certifies anything here: " + (study.result.reason or "see the status above") + "."
    return ("The split decides both numbers: $A = 0$ puts all of $f_i$ into the bounded part, so no node dynamics "
            "is left to dominate (a lower threshold where the coupling is monotone, as for fsc) at the price of "
            "larger $M_i$; the rows above compare them. The threshold is a property of the proof, not of the "
            "network.")


def _paper(study: QuadStudy) -> list[Block]:
    r = study.result
    if r.name != paper.QUAD_NETWORK:
        return []
    q = paper.QUAD_EXAMPLE
    tails = dict(study.extra)
    on_paper_box = (r.box.x1_max, r.box.x2_max) == (q["p_M"], q["v_M"])
    m_bar = r.m_bar_paper if on_paper_box else (study.published_box.m_bar_paper if study.published_box else None)
    w22 = q["W22"] / (r.lambda2 * q["P22"])
    rows = (
        ("$\\lambda_2(L_N)$", f"{q['lambda2']}", f"{r.lambda2:.4f}"),
        ("$\\bar M$ ($p_M$ = 2.6, $v_M$ = 0.96)", f"{q['M_bar']}", fmt(m_bar, 4) if m_bar is not None
         else "– (another box)"),
        ("$\\bar c$", f"{q['c_bar']}", fmt(r.c_bar, 6)),
        (f"$\\varepsilon$ at {r.coupling.describe()}", "not given",
         f"{fmt(r.epsilon, 4)} (paper's formula: {fmt(r.epsilon_paper, 4)})"),
        (f"$\\eta$ tail at c = {q['c_sync']}", "\"synchronization is achieved\"", fmt(tails.get(q["c_sync"]), 3)),
        (f"$\\eta$ tail at c = {q['c_small']}", "\"$\\eta$ roughly bounded by $\\varepsilon \\simeq 2$\"",
         fmt(tails.get(q["c_small"]), 3)),
    )
    return [Heading("The paper's statements beside ours (5-node example)"),
            Table(("quantity", "paper", "ours"), rows),
            Paragraph("Our $\\bar c$ is the corollary's closed form "
                      f"$\\tilde\\gamma/\\lambda_2 = 0.58/{r.lambda2:.5g}$ = "
                      f"{fmt(r.threshold.closed_form if r.threshold else None, 6)} "
                      "(the reported $\\bar c$ is the smallest strength at which a certificate passed the interval "
                      "re-check, within $10^{-7}$ of it). The paper's 1.4211 comes from its rounded $W(2,2) = 0.045$ "
                      f"for $0.58 \\times 0.077 = 0.04466$: $0.045/({r.lambda2:.5g} \\times 0.077)$ = {w22:.5g}. At "
                      f"c = {q['c_small']}, far below $\\bar c$, nothing is certified, yet the simulated tail is "
                      f"{fmt(tails.get(q['c_small']), 3)}: the paper's \"$\\varepsilon \\simeq 2$\" is a measurement, "
                      "not a bound.")]


def _loose(study: QuadStudy) -> list[Block]:
    f, r = study.findings, study.result
    if not f:
        return []
    items = []
    if "lambda2_literal" in f:
        items.append(f"(i) $\\lambda_2(L_N \\otimes P_l\\Gamma_l)$ of {paper.eq('QUADthMinc')} taken literally is "
                     f"{f['lambda2_literal']:.3g}: $L_N$'s eigenvalue 0 appears once per state component, so the "
                     "quotient divides by zero. The intended quantity is the rate on the disagreement subspace, used "
                     "here.")
    if not f["L_N_symmetric"]:
        items.append(f"(ii) $L_N = D^{{-1}}L$ is not symmetric here. With the paper's $V = \\sum_i e_i^T P e_i$ "
                     "the coupling contributes $e^T(\\mathrm{sym}(L_N) \\otimes P\\Gamma)e$, whose rate on "
                     f"$\\mathbf 1^\\perp$ is $\\mu_2$ = {f['mu2_unweighted']:.6g} instead of $\\lambda_2(L_N)$ = "
                     f"{r.lambda2:.6g}. The "
                     "$N_i$-weighted $V$ above restores $\\lambda_2$; going back to the plain $\\eta$ costs at most "
                     f"$\\sqrt{{\\sum_i N_i/(N\\min_i N_i)}}$ = {f['count_factor']:.4g}.")
    if r.epsilon_paper is not None:
        items.append(f"(iii) The paper's formula at the certificate's $(P, W)$ gives {r.epsilon_paper:.4g}: "
                     f"{r.epsilon_paper_note}.")
    if r.epsilon is not None and study.tightness is not None and study.simulation is not None:
        items.append(f"(iv) Tightness: $\\varepsilon$ = {r.epsilon:.4g} against a simulated $\\eta$ tail of "
                     f"{study.simulation['eta_tail_max']:.3g}, a factor {study.tightness:.3g} (`tightness` in "
                     "the JSON).")
    src = {"given": "are given by the user: " + ("the certificate is conditional on them" if r.certified
                                                  else "a certificate on them would be conditional on them"),
           "estimated": "are read off a simulation, as in the paper: hypothesis 4 is estimated, not proven",
           "proven": "are proven (an invariant set contains every trajectory from its initial states)"}
    items.append(f"(v) Here $p_M$, $v_M$ {src.get(r.box_source, r.box_source)}.")
    return [Heading("Where the paper is loose"), Bullets(tuple(items))]


def _graph(study: QuadStudy) -> list[Block]:
    f, r = study.findings, study.result
    blocks: list[Block] = [Heading("Graph"), Paragraph(
        f"N = {r.N} nodes; $L_N = \\mathrm{{diag}}(1/N_i) L$ with $N_i$ the number of neighbours (an unweighted count, "
        "also for weighted graphs).")]
    if f.get("L_N") is not None:
        blocks.append(Equation(f"L_N = {_matrix(f['L_N'], 3)}"))
    if "spectrum" in f:
        vals = [0.0 if abs(v) < 1e-12 * max(1.0, abs(f["spectrum"][-1])) else v for v in f["spectrum"]]
        blocks.append(Paragraph("Spectrum of $L_N$ (real: $L_N$ is similar to $D^{-1/2} L D^{-1/2}$): "
                                + ", ".join(f"{v:.5g}" for v in vals) + "."))
    return blocks


def _question(study: QuadStudy) -> list[Block]:
    """An uncoupled network: the threshold question, fsc above and the other rays here."""
    rows = tuple((f"{o.coupling['kind']} along {', '.join(f'{k} : {v:g}' for k, v in o.ray.items())}", o.ranges,
                  o.status, f"{o.box['p_M']:.4g}, {o.box['v_M']:.4g} ({o.box['source']})") for o in study.others)
    return [] if not study.question else [Heading("How strong must the coupling be?"), Paragraph(study.question + "."),
            Table(("coupling, its ray", "certified scales on the box", "status at the paper's strength", "box"), rows,
                  caption="The psc and hkb rays in the paper's directions (strengths 0.15, HKB a = b = −1), each on "
                          "the box chosen at the paper's example strength")]


def quad_document(study: QuadStudy, figs: Mapping[str, str], notes: tuple[str, ...] = ()) -> Document:
    r = study.result
    notes = (*notes, *([study.validation] if study.validation else []))
    blocks: list[Block] = [*status_blocks(r.status, r.reason), *([Bullets(notes)] if notes else []), *_question(study),
                           *_graph(study), *theorem_blocks(), *_hkb_lemma(study), *_program(study), *_strengths(study),
                           *_result(study), *box_blocks(study.box), *_published_box(study), *_hypotheses(study),
                           *_splits(study), *_paper(study), *_loose(study)]
    if "quad_validation" in figs and study.scan is not None:
        has_eps = any(e is not None for e in study.scan.epsilon)
        caption = (f"Measured max $\\eta$ over the last half of T = {study.T:g} s against the coupling strength"
                   + (", beside the certified $\\varepsilon$ on the same box (log scale: the gap is how conservative "
                      "the bound is)" if has_eps else "; no certificate was found on the scanned strengths, so no "
                      "bound is drawn")
                   + ("; the dotted line is the smallest certified strength." if r.threshold is not None
                      and r.threshold.scale_bar is not None else "."))
        blocks += [Heading("Validation by simulation"), Figure(figs["quad_validation"], caption)]
    if "quad_region" in figs and study.region is not None:
        n_ok = int(study.region.certified.sum())
        blocks += [Heading("Certified region of the partial state coupling"),
                   Figure(figs["quad_region"],
                          f"Grid points of ($c_1$, $c_2$) with an interval-checked certificate on the box (filled: "
                          f"{n_ok} of {study.region.certified.size}); nothing is claimed between grid points.")]
    return Document(title=f"hkbproof quad: {r.name or 'network'}", blocks=tuple(blocks))


def quad_figures(study: QuadStudy) -> dict[str, Callable[[Path], None]]:
    if study.scan is None:
        return {}
    from hkbproof.report import figures

    scan, r = study.scan, study.result

    def draw(stem: Path) -> None:
        fig, ax = figures.new_figure(7.5, 4.4)
        pos = [(c, e) for c, e in zip(scan.c, scan.eta_tail, strict=True) if e > 0]
        if pos:
            ax.plot(*zip(*pos, strict=True), "o-", color="C0", label="simulated max $\\eta$, last half of the run")
        pts = [(c, e) for c, e in zip(scan.c_eps, scan.epsilon, strict=True) if e is not None]
        if pts:
            ax.plot(*zip(*pts, strict=True), "-", color="C3", label="certified $\\varepsilon$ (re-checked)")
        lo = r.threshold.scale_bar if r.threshold else None
        if lo is not None:
            ax.axvline(lo, color="k", ls=":", lw=1.5, label=f"smallest certified strength {lo:.4g}")
        ax.set_yscale("log")
        ax.set_xlabel(f"coupling strength (scale of {r.coupling.short} along its ray)")
        ax.set_ylabel("error norm $\\eta$ / bound $\\varepsilon$")
        ax.set_title(f"{r.name}: certified bound vs simulation (box {r.box_source})", fontsize=11)
        ax.legend(fontsize=9, loc="upper right")
        figures.save(fig, stem)

    out: dict[str, Callable[[Path], None]] = {"quad_validation": draw}
    if study.region is not None:
        reg = study.region

        def region(stem: Path) -> None:
            fig, ax = figures.new_figure(7.4, 4.6)
            a, b = np.meshgrid(reg.c1, reg.c2, indexing="ij")
            ax.scatter(a[~reg.certified], b[~reg.certified], s=18, facecolors="none", edgecolors="0.5",
                       label="no certificate")
            ax.scatter(a[reg.certified], b[reg.certified], s=22, color="C2", label="certified (re-checked)")
            cp_ = r.coupling
            ax.plot([getattr(cp_, "c1", 0.0)], [getattr(cp_, "c2", 0.0)], "r*", ms=12, label="the coupling analysed")
            ax.set_xlabel("position coupling $c_1$")
            ax.set_ylabel("velocity coupling $c_2$")
            ax.set_title(f"{r.name}: psc certificates on the box ({r.box_source})", fontsize=10)
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            figures.save(fig, stem)

        out["quad_region"] = region
    return out
