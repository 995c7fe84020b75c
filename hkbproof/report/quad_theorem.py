"""The theorem that `hkbproof quad` proves, as report blocks: its hypotheses, the bound in the
P-norm, the proof, and the paper's looser statement beside it (`quad.theorem` has the same in
its docstring)."""

from __future__ import annotations

from hkbproof import paper
from hkbproof.report.document import Block, Equation, Heading, Paragraph


def theorem_blocks() -> list[Block]:
    """The N_i-weighted QUAD theorem with its proof, and the paper's statement beside it."""
    return [
        Heading("The theorem proven here"),
        Paragraph("Network " + paper.eq("qvflc") + " with any coupling of the paper written edge by edge, "
                  "$u_i = -\\frac{1}{N_i}\\sum_j a_{ij}\\psi(x_i - x_j)$, and the split $f_i = h + g_i$ with "
                  "$|g_{ik}| \\le m_{ik}$ on the box $B$ (hypothesis 4; $M_i = m_{i1} + m_{i2}$; where a proof "
                  "bounds each node apart, over node $i$'s proven set: its box $B_i \\subseteq B$, or its ellipse "
                  "within $B_i$, bounded on a cover in outward-rounded interval arithmetic). "
                  "Let $D = \\mathrm{diag}(N_i)$, "
                  "$\\bar x = \\sum_i N_i x_i/\\sum_i N_i$, $e_i = x_i - \\bar x$, $V = \\frac12\\sum_i N_i e_i^T P "
                  "e_i$. "
                  "If $P \\succ 0$, $W$, $S$ and $\\delta > 0$ satisfy"),
        Equation("\\mathrm{sym}(P J) \\preceq W\\ \\ (J \\in \\mathrm{conv}\\{J_h(B)\\}),\\qquad "
                 "S \\preceq \\mathrm{sym}(P G_k)\\ \\ (\\text{secant vertices of }\\psi),\\qquad "
                 "W - \\lambda S \\preceq -\\delta P\\ \\ (\\lambda \\in \\{\\lambda_{lo}, \\lambda_{hi}\\})"),
        Paragraph("with $[\\lambda_{lo}, \\lambda_{hi}] \\supseteq [\\lambda_2(L_N), \\lambda_N(L_N)]$, then every "
                  "solution that stays in $B$ has"),
        Equation("\\limsup_{t\\to\\infty} \\eta(t) \\le \\varepsilon = "
                 "\\sqrt{\\textstyle\\sum_i N_i G_i^2 / \\min_i N_i}\\,/\\,(\\delta\\sqrt{\\lambda_{min}(P)}),\\quad "
                 "G_i^2 = p_{11} m_{i1}^2 + 2|p_{12}| m_{i1} m_{i2} + p_{22} m_{i2}^2 ."),
        Paragraph("*Proof.* $\\sum_i N_i e_i = 0$, so the mean's own motion drops out of $\\dot V$ and $h$ enters "
                  "through $\\sum_i N_i e_i^T P (h(x_i) - h(\\bar x)) \\le \\sum_i N_i e_i^T W e_i$ (mean value "
                  "theorem on the convex box). $\\psi$ is odd and $a_{ij}$ symmetric, so the coupling contributes "
                  "$-\\frac12\\sum_{ij} a_{ij}\\Delta_{ij}^T P \\psi(\\Delta_{ij}) \\le -e^T (L \\otimes S) e$ with "
                  "$L = D L_N$ symmetric; for a linear coupling $\\psi(\\Delta) = \\Gamma\\Delta$ and $S = "
                  "\\mathrm{sym}(P\\Gamma)$, for HKB $\\psi(\\Delta) = G(\\Delta)\\Delta$ with $G$ in the hull of its "
                  "values at the two ends of the gain $a + b\\Delta_1^2$. In the $D$-orthonormal eigenbasis of "
                  "$(L, D)$ the disagreement has no component along $\\lambda = 0$, so the third condition (affine in "
                  "$\\lambda$) gives $\\dot V \\le -\\delta R^2 + \\sqrt{\\sum_i N_i "
                  "G_i^2}\\,R$ "
                  "with $R = \\sqrt{2V}$ (Cauchy-Schwarz in the $P$ inner product, $G_i \\ge \\sup \\lVert g_i "
                  "\\rVert_P$, then over the nodes). Hence $\\limsup R \\le \\sqrt{\\sum_i N_i G_i^2}/\\delta$ "
                  "(never more than the $\\sqrt{\\mathrm{cond}\\,P}$ form: $G_i^2 \\le \\lambda_{max}(P) M_i^2$); "
                  "finally $\\eta^2 = \\sum_i \\lVert x_i - \\frac1N\\sum_j x_j "
                  "\\rVert^2 \\le \\sum_i \\lVert e_i\\rVert^2 \\le R^2/(\\lambda_{min}(P)\\min_i N_i)$. $\\square$ "
                  "The same steps bound $\\eta(t)$ at every $t$ from $R(0)$ (the transient bound checked below)."),
        Paragraph("The paper's statement (" + paper.thm("qvflcthm") + ", " + paper.eq("QUADthErrBound") + ") has "
                  "$P, W$ diagonal, $V$ without the $N_i$ and $\\varepsilon = \\sqrt N \\bar M \\lVert P\\rVert_2/d$. "
                  "That is the bound above when every $N_i$ is equal and cond $P$ = 1; otherwise it is not a bound "
                  "(the $N_i$-free $V$ gets the rate of $\\mathrm{sym}(L_N)$, not $\\lambda_2(L_N)$, and the level-set "
                  "argument costs $\\sqrt{\\mathrm{cond}\\,P}$), and it is shown only beside ours."),
    ]
