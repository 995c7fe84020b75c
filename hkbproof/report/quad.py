"""The report of `hkbproof quad`: L_N and its spectrum, the program solved, the certificate and
its re-check, the assumptions, the splits compared, the simulation check, the paper's
statements beside ours, and where the paper is loose."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..validate import QuadStudy, SplitRow
from .document import Block, Bullets, Document, Equation, Figure, Heading, Paragraph, Table, fmt

# The paper's numbers for its 5-node example (section "Numerical validation").
PAPER_5 = {"lambda2": 0.4112, "p_M": 2.6, "v_M": 0.96, "M_bar": 7.6, "P": (0.077, 0.077), "W": (0.001, 0.045),
           "c_bar": 1.4211, "c_sync": 1.45, "c_small": 0.07, "eps_small": 2.0}


def paper_couplings(name: str) -> tuple[float, ...]:
    """Couplings at which the paper reports a simulation of this network (for the comparison)."""
    return (PAPER_5["c_sync"], PAPER_5["c_small"]) if name == "paper-5" else ()


def _matrix(m: list[list[float]], digits: int = 4) -> str:
    rows = " \\\\ ".join(" & ".join(f"{v:.{digits}g}" for v in r) for r in m)
    return f"\\begin{{pmatrix}} {rows} \\end{{pmatrix}}"


def _pair(v: tuple[float, float] | None, digits: int = 6) -> str:
    return "–" if v is None else f"({fmt(v[0], digits)}, {fmt(v[1], digits)})"


def _program(study: QuadStudy) -> list[Block]:
    r = study.result
    a = np.array(r.split.A)
    return [
        Heading("The program solved"),
        Paragraph(f"Split $f_i = h + g_i$ with $h(x) = A x$, $A = {_matrix(a.tolist())}$ ({r.split.label}); "
                  f"$\\Gamma = \\mathrm{{diag}}({r.Gamma[0]:g}, {r.Gamma[1]:g})$. For linear $h$, QUAD(P, W) is "
                  "the LMI below; $l = \\{j : W_{jj} \\ge 0\\}$ is enumerated (hypothesis 3 needs "
                  "$\\Gamma_{jj} > 0$ on $l$, and $W_{jj} \\le -10^{-6}$ off $l$). "
                  "The ratios are scale invariant in $(P, W)$, so each "
                  "is a semidefinite program after fixing the denominator, solved with Clarabel:"),
        Equation("\\bar c = \\min_{l}\\ \\min_{P, W, t}\\ \\frac{t}{\\lambda_2(L_N)} \\quad \\text{(eq. QUADthMinc)}"),
        Equation("\\text{s.t.}\\ W - \\tfrac12 (PA + A^T P) \\succeq 0,\\ P_{jj}\\Gamma_{jj} \\ge 1,\\ "
                 "0 \\le W_{jj} \\le t\\ (j \\in l),\\ W_{jj} \\le -10^{-6}\\ (j \\notin l)"),
        Equation("\\varepsilon(c) = \\min_{l}\\ \\min_{P, W}\\ \\sqrt N \\bar M \\max_j P_{jj} "
                 "\\quad \\text{(eq. QUADthErrBound)}"),
        Equation("\\text{s.t. the LMI},\\ c\\lambda_2 P_{jj}\\Gamma_{jj} - W_{kk} \\ge 1\\ (j, k \\in l),\\ "
                 "W_{jj} \\ge 0\\ (j \\in l),\\ W_{jj} \\le -1\\ (j \\notin l)"),
        Paragraph("Each returned $(P, W)$ is hardened (diag $W$ raised by the LMI's infeasibility plus "
                  "$10^{-8}\\max P$) and then re-checked in numpy, independently of the solver: $P \\succ 0$, "
                  "$\\lambda_{min}(W - \\mathrm{sym}(PA)) \\ge 10^{-9} \\max P$, hypotheses 2-3 from the signs of $W$, "
                  "$\\lambda_2$ recomputed from the pencil $(L, D)$, $\\bar M$ against $\\lVert g_i \\rVert$ on "
                  "a grid of the box, and $\\bar c$, $\\varepsilon$ recomputed from $(P, W)$. A failing re-check is "
                  "not reported."),
    ]


def _result(study: QuadStudy) -> list[Block]:
    r = study.result
    b = r.bounds
    rows = [("$\\lambda_2(L_N)$", f"{r.lambda2:.6g}"),
            ("$\\bar c$ (optimiser, eq. QUADthMinc)", fmt(r.c_bar, 8)),
            ("$\\bar c$ closed form $\\tilde\\gamma/(\\lambda_2 \\Gamma_{22})$", fmt(r.c_bar_closed_form, 8)),
            ("$P$, $W$ at $\\bar c$ (diagonals)", f"{_pair(r.c_bar_solution.P)}, {_pair(r.c_bar_solution.W)}"),
            ("c analysed", fmt(r.c, 6)),
            ("$p_M$, $v_M$", "–" if b is None else f"{b.p_M:.4g}, {b.v_M:.4g} ({b.source})"),
            ("$\\bar M$ (eq. boundM)", fmt(r.m_bar, 6)),
            ("$P$, $W$ at c (diagonals)", f"{_pair(r.certificate.P)}, {_pair(r.certificate.W)}"
             if r.epsilon is not None else "–"),
            ("$\\varepsilon$ (eq. QUADthErrBound)", fmt(r.epsilon, 6)),
            ("$\\varepsilon$ of our $N_i$-weighted proof", fmt(r.epsilon_sound, 6)),
            ("solver status", r.solver_status),
            ("certified", "yes" if r.certified else "no"),
            ("re-check passed", "yes" if r.verified else "no")]
    if study.simulation is not None:
        rows.append((f"simulated $\\max\\eta$ over the last half, c = {study.simulation['c']:.4g}",
                     f"{study.simulation['eta_tail_max']:.4g} (T = {study.T:g} s)"))
    blocks: list[Block] = [Heading("Result"), Table(("quantity", "value"), tuple(rows))]
    if r.reason:
        blocks.append(Paragraph(f"**{r.reason}**"))
    blocks.append(Paragraph(
        "$\\bar c$ is an infimum: the theorem certifies only $c > \\bar c$. With the corollary's $W(1,1) > 0$ it is "
        "approached as $W(1,1) \\to 0$ with $P(1,1)\\Gamma(1,1) \\ge P(2,2)\\Gamma(2,2)$; the certificate is "
        "therefore given at a concrete $c$ above it (by default $1.02\\,\\bar c$). All $(P, W)$ are defined up to "
        "a common positive factor."))
    checks = (("at c̄", r.c_bar_check), ("at c (ε)", r.epsilon_check), ("at c (sound ε)", r.epsilon_sound_check))
    for key, check in checks:
        if check is not None:
            blocks.append(Table(("re-check " + key, "passed", "detail"),
                                tuple((n, "yes" if p else "**NO**", d) for n, p, d in check.items)))
    return blocks


def _assumptions(study: QuadStudy) -> list[Block]:
    r = study.result
    b = r.bounds
    src = ("given by the user (not checked)" if b is not None and b.source == "given"
           else "read off a simulation at the analysed c, over [0, T]: an estimate, not a proof")
    return [Heading("Assumptions: proven or estimated"), Bullets((
        "Hypothesis 1 (h is QUAD(P, W)): **proven** by the re-checked LMI.",
        "Hypotheses 2-3 ($\\Gamma$ diagonal $\\succeq 0$, positive on $l$): **proven** (checked).",
        f"Hypothesis 4 ($\\lVert g_i \\rVert < \\bar M$ along trajectories): $p_M$, $v_M$ {src}. "
        "$\\bar M$ bounds $\\lVert g_i \\rVert$ on the box $|x_1| \\le p_M, |x_2| \\le v_M$ (checked on a grid), "
        "but that the trajectories stay in the box is assumed. The paper, too, reads $p_M$, $v_M$ off a simulation, "
        "so its hypothesis 4 is not proven either.",
        "Unequal $\\gamma_i$ (beyond the paper): with $A_{22} = \\tilde\\gamma$ the rest $(\\gamma_i - \\tilde\\gamma) "
        "x_{i2}$ is moved into $g_i$ and bounded by $\\max_i|\\gamma_i - \\tilde\\gamma|\\, v_M$ in $\\bar M$.",
    ))]


def _splits(study: QuadStudy) -> list[Block]:
    def eps(s: SplitRow) -> str:
        return fmt(s.epsilon, 5) if s.epsilon is not None else "– (c ≤ c̄)" if s.c_bar is not None else "–"

    rows = tuple((s.label, f"[[{s.A[0][0]:.4g}, {s.A[0][1]:.4g}], [{s.A[1][0]:.4g}, {s.A[1][1]:.4g}]]",
                  fmt(s.c_bar, 6), fmt(s.m_bar, 5), eps(s))
                 for s in study.splits)
    return [Heading("Effect of the split (beyond the paper)"),
            Table(("split", "A", "$\\bar c$", "$\\bar M$", f"$\\varepsilon$ at c = {study.result.c:.4g}"), rows),
            Paragraph("The split decides both numbers: $A = 0$ puts all of $f_i$ into the bounded part, so $W = 0$ "
                      "is admissible and $\\bar c = 0$ (up to the hardening margin): given hypothesis 4, any $c > 0$ "
                      "is certified, at the price of a larger $\\bar M$. The threshold $\\bar c$ is an artefact of "
                      "the split, not a property of the network.")]


def _loose(study: QuadStudy) -> list[Block]:
    f, r = study.findings, study.result
    if not f:
        return []
    items = []
    if "lambda2_literal" in f:
        items.append(f"(i) $\\lambda_2(L_N \\otimes P_l\\Gamma_l)$ taken literally is {f['lambda2_literal']:.3g}: "
                     "$L_N$'s eigenvalue 0 appears once per state component, so for n = 2 the two smallest "
                     "eigenvalues are 0 and eq. QUADthMinc would divide by zero. The intended quantity is the smallest "
                     "eigenvalue on the disagreement subspace, $\\lambda_2(L_N)\\min_j P_{jj}\\Gamma_{jj}$, used here.")
    if not f["L_N_symmetric"]:
        items.append(
            f"(ii) $L_N = D^{{-1}}L$ is not symmetric here. With the paper's $V = \\sum_i e_i^T P e_i$ the coupling "
            "contributes $e^T(\\mathrm{sym}(L_N) \\otimes P\\Gamma)e$, whose rate on $\\mathbf 1^\\perp$ is "
            f"$\\mu_2$ = {f['mu2_unweighted']:.6g} < $\\lambda_2(L_N)$ = {r.lambda2:.6g}: that argument proves only "
            f"$\\bar c$ = {fmt(f.get('c_bar_unweighted'), 6)}. A sound version: $V = \\sum_i N_i e_i^T P e_i$ "
            "with the $N_i$-weighted mean; $D L_N = L$ is symmetric and $e^T(L \\otimes P\\Gamma)e \\ge "
            "\\lambda_2(L_N)\\, e^T(D \\otimes P\\Gamma)e$ on the $D$-orthogonal complement ($\\lambda_2(L_N)$ is the "
            "generalised eigenvalue of $(L, D)$), so $\\bar c$ stands. The error bound becomes "
            "$\\varepsilon_{sound} = \\sqrt{\\mathrm{cond}\\,P}\\,\\bar M \\lVert P\\rVert_2 "
            "\\sqrt{\\sum_i N_i/\\min_i N_i}/d$: the level-set argument costs $\\sqrt{\\mathrm{cond}\\,P}$ (the "
            "paper omits it; it is 1 for the optimal P of its split) and returning to the plain mean and norm "
            f"costs $\\sqrt{{\\sum_i N_i/(N\\min_i N_i)}}$ = {f['count_factor']:.4g} "
            "$\\le \\sqrt{\\max N_i/\\min N_i}$. Both are reported; $\\varepsilon_{sound}$ is the one we prove.")
    if r.epsilon is not None and study.simulation is not None:
        ratio = r.epsilon / max(study.simulation["eta_tail_max"], 1e-300)
        items.append(f"(iii) Conservatism: at c = {r.c:.4g}, $\\varepsilon$ = {r.epsilon:.4g} while the simulated "
                     f"$\\eta$ tail is {study.simulation['eta_tail_max']:.3g}, a factor {ratio:.3g}.")
    items.append("(iv) $p_M$, $v_M$ come from a simulation, in the paper as here by default, so hypothesis 4 is "
                 "assumed, not proven.")
    return [Heading("Where the paper is loose"), Bullets(tuple(items))]


def _paper(study: QuadStudy) -> list[Block]:
    r = study.result
    if r.name != "paper-5":
        return []
    p = PAPER_5
    tails = dict(study.extra)
    w22 = p["W"][1] / (r.lambda2 * p["P"][1])
    rows = (
        ("$\\lambda_2(L_N)$", f"{p['lambda2']}", f"{r.lambda2:.4f}"),
        ("$\\bar M$ ($p_M$ = 2.6, $v_M$ = 0.96)", f"{p['M_bar']}", fmt(r.m_bar, 4) if r.bounds and r.bounds.source ==
         "given" else "– (bounds simulated)"),
        ("$\\bar c$", f"{p['c_bar']}", fmt(r.c_bar, 6)),
        (f"$\\varepsilon$ at c = {r.c:.4g}", "not given", fmt(r.epsilon, 4)),
        ("$\\eta$ tail at c = 1.45", "\"synchronization is achieved\"", fmt(tails.get(p["c_sync"]), 3)),
        ("$\\eta$ tail at c = 0.07", "\"$\\eta$ roughly bounded by $\\varepsilon \\simeq 2$\"",
         fmt(tails.get(p["c_small"]), 3)),
    )
    return [Heading("The paper's statements beside ours (5-node example)"),
            Table(("quantity", "paper", "ours"), rows),
            Paragraph("Our $\\bar c$ is the corollary's closed form "
                      f"$\\tilde\\gamma/\\lambda_2 = 0.58/{r.lambda2:.5g}$ = {fmt(r.c_bar_closed_form, 6)}. "
                      "The paper's 1.4211 comes from its rounded $W(2,2) = 0.045$ "
                      f"for $0.58 \\times 0.077 = 0.04466$: $0.045/({r.lambda2:.5g} \\times 0.077)$ = {w22:.5g}. "
                      "Its $W(1,1) = 0.001$ does not matter (it is below $W(2,2)$). At c = 0.07, far below "
                      f"$\\bar c$, the theorem certifies nothing, yet the simulated tail is {fmt(tails.get(0.07), 3)}, "
                      "the paper's \"$\\varepsilon \\simeq 2$\" is a measurement, not a bound.")]


def _graph(study: QuadStudy) -> list[Block]:
    f, r = study.findings, study.result
    blocks: list[Block] = [Heading("Graph"), Paragraph(
        f"N = {r.N} nodes; $L_N = \\mathrm{{diag}}(1/N_i) L$ with $N_i$ the number of neighbours (an unweighted count, "
        "also for weighted graphs).")]
    if f.get("L_N") is not None:
        blocks.append(Equation(f"L_N = {_matrix(f['L_N'], 3)}"))
    if "spectrum" in f:
        blocks.append(Paragraph("Spectrum of $L_N$ (real: $L_N$ is similar to $D^{-1/2} L D^{-1/2}$): "
                                + ", ".join(f"{v:.5g}" for v in f["spectrum"]) + "."))
    return blocks


def quad_document(study: QuadStudy, figs: Mapping[str, str]) -> Document:
    blocks: list[Block] = [*_graph(study), *_program(study), *_result(study), *_assumptions(study),
                           *_splits(study), *_paper(study), *_loose(study)]
    if "quad_validation" in figs:
        blocks += [Heading("Validation by simulation"), Figure(figs["quad_validation"], (
            f"Measured max $\\eta$ over the last half of T = {study.T:g} s against c, beside the proven "
            "$\\varepsilon(c)$ (eq. QUADthErrBound and our sound version) with the same bounds; the dotted line is "
            "$\\bar c$. Log scale: the gap is how conservative the theorem is."))]
    return Document(title=f"hkbproof quad: {study.result.name or 'network'}", blocks=tuple(blocks))


def quad_figures(study: QuadStudy) -> dict[str, Callable[[Path], None]]:
    if study.scan is None:
        return {}
    from . import figures

    scan, r = study.scan, study.result

    def draw(stem: Path) -> None:
        fig, ax = figures.new_figure(7.5, 4.4)
        ax.plot(scan.c, scan.eta_tail, "o-", color="C0", label="simulated max $\\eta$, last half of the run")
        for vals, style, lab in ((scan.epsilon, "-", "$\\varepsilon(c)$, eq. QUADthErrBound"),
                                 (scan.epsilon_sound, "--", "$\\varepsilon(c)$, our $N_i$-weighted proof")):
            pts = [(c, e) for c, e in zip(scan.c_eps, vals, strict=True) if e is not None]
            if pts:
                ax.plot(*zip(*pts, strict=True), style, color="C3" if style == "-" else "C1", label=lab)
        if r.c_bar is not None:
            ax.axvline(r.c_bar, color="k", ls=":", lw=1.5, label=f"$\\bar c$ = {r.c_bar:.4g}")
        ax.set_yscale("log")
        ax.set_xlabel("coupling strength c")
        ax.set_ylabel("error norm $\\eta$ / bound $\\varepsilon$")
        src = r.bounds.source if r.bounds else "none"
        ax.set_title(f"{r.name}: proven bound vs simulation ($p_M$, $v_M$ {src})", fontsize=11)
        ax.legend(fontsize=9, loc="upper left")
        figures.save(fig, stem)

    return {"quad_validation": draw}
