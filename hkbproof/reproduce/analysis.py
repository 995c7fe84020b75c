"""Recipes for the paper's analytic results: Theorem ctheorythm on `paper-6` and the QUAD
Corollary on `paper-5`.  Each regenerates the full command report (contraction.md, quad.md)
beside the reproduction report and states the paper's claims against ours."""

from __future__ import annotations

from .. import paper
from ..io import load_network
from ..report.document import Paragraph
from . import Context, Section, Verdict, recipe


@recipe("corollary")
def quad_corollary(ctx: Context) -> Section:
    from ..report.quad import quad_document, quad_figures
    from ..validate import quad_study

    q = paper.QUAD_EXAMPLE
    net = load_network("paper-5")
    study = quad_study(net, c=q["c_sync"], bounds=(q["p_M"], q["v_M"]), extra_c=(q["c_small"],),
                       scan_points=9 if ctx.quick else 17, T=ctx.T)
    files = ctx.publish("quad", lambda figs: quad_document(study, figs), study.to_dict(), quad_figures(study))
    r = study.result
    tail = study.simulation["eta_tail_max"] if study.simulation else None
    small = dict(study.extra).get(q["c_small"])
    conservative = r.epsilon / tail if r.epsilon and tail else None
    verdicts = (
        Verdict(item="Corollary, paper-5: $\\lambda_2(L_N)$", paper=f"{q['lambda2']}", ours=f"{r.lambda2:.5f}",
                verdict="reproduced" if abs(r.lambda2 - q["lambda2"]) < 5e-5 else "not reproduced"),
        Verdict(item="Corollary, paper-5: $\\bar M$ (eq. boundM) from $p_M$ = 2.6, $v_M$ = 0.96",
                paper=f"{q['M_bar']}", ours=f"{r.m_bar:.4f}",
                verdict="reproduced" if r.m_bar is not None and abs(r.m_bar - q["M_bar"]) < 0.05 else "not reproduced"),
        Verdict(item="Corollary, paper-5: $\\bar c$ (eq. cbarQuad)", paper=f"{q['c_bar']}",
                ours=f"{r.c_bar:.5f} (closed form $\\tilde\\gamma/\\lambda_2$ = {r.c_bar_closed_form:.5f})",
                verdict="paper is wrong",
                reason="the paper's W(2,2) = 0.045 is 0.58 × 0.077 = 0.04466 rounded up; "
                       "0.045 / (0.41124 × 0.077) = 1.4211; the infimum is $\\tilde\\gamma/\\lambda_2$"),
        Verdict(item="Fig. FSC: c = 1.45 > $\\bar c$ synchronizes, with $\\epsilon$ (eq. enormQuad)",
                paper="ε not given",
                ours=f"ε = {r.epsilon:.4g}; simulated max η = {tail:.3g}" if r.epsilon and tail else "no ε",
                verdict="beyond the paper",
                reason=f"the bound is {conservative:,.0f} times the measured error" if conservative else ""),
        Verdict(item="Fig. eta: c = 0.07 synchronizes with 'ε ≈ 2'", paper="ε ≈ 2",
                ours=f"c = 0.07 < $\\bar c$: the Corollary certifies nothing; simulated max η = {small:.3g}"
                     if small is not None else "not simulated",
                verdict="reproduced qualitatively",
                reason="bounded synchronization is observed, but '≈ 2' is a reading of a simulation, not a bound"),
    )
    f = study.findings
    blocks = (
        Paragraph(f"Full report: [quad.md](quad.md). The QUAD theorem is solved as convex programs (cvxpy, Clarabel) "
                  f"and every (P, W) is re-checked in numpy. Taken literally, $\\lambda_2(L_N \\otimes P\\Gamma)$ "
                  f"is {f.get('lambda2_literal', 0.0):.3g} for n = 2. $L_N$ of the weighted graph is not symmetric, "
                  f"so the paper's Lyapunov function gives the rate {f.get('mu2_unweighted', float('nan')):.6f} "
                  f"rather than $\\lambda_2$. An $N_i$-weighted Lyapunov function restores $\\lambda_2$, at a "
                  f"factor {f.get('count_factor', float('nan')):.3f} on ε."),
    )
    return Section(name="corollary", title="Corollary (QUAD) on the 5-node network", blocks=blocks,
                   verdicts=verdicts, files=files, data={"c_bar": r.c_bar, "epsilon": r.epsilon, "eta_tail": tail})
