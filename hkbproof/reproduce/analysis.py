"""Recipes for the paper's analytic results: Theorem ctheorythm on `paper-6` and the QUAD
Corollary on `paper-5`.  Each regenerates the full command report (contraction.md, quad.md)
beside the reproduction report and states the paper's claims against ours."""

from __future__ import annotations

from hkbproof import paper
from hkbproof.io import load_network
from hkbproof.model.network import Box
from hkbproof.report.document import Paragraph
from hkbproof.reproduce import Context, Section, Verdict, recipe


@recipe("corollary")
def quad_corollary(ctx: Context) -> Section:
    from hkbproof.quad.study import quad_study
    from hkbproof.report.quad import quad_document, quad_figures

    q = paper.QUAD_EXAMPLE
    net = load_network("paper-5")
    study = quad_study(net, scale=q["c_sync"], bounds=(q["p_M"], q["v_M"]), extra_scales=(q["c_small"],),
                       scan_points=9 if ctx.quick else 17, T=ctx.T)
    files = ctx.publish("quad", lambda figs: quad_document(study, figs), study.to_dict(), quad_figures(study))
    r = study.result
    tail = study.simulation["eta_tail_max"] if study.simulation else None
    small = dict(study.extra).get(q["c_small"])
    conservative = r.epsilon / tail if r.epsilon and tail else None
    closed = r.threshold.closed_form if r.threshold else None
    verdicts = (
        Verdict(item=f"{paper.thm('corollary')}, paper-5: $\\lambda_2(L_N)$", paper=f"{q['lambda2']}",
                ours=f"{r.lambda2:.5f}",
                verdict="reproduced" if abs(r.lambda2 - q["lambda2"]) < 5e-5 else "not reproduced"),
        Verdict(item=f"{paper.thm('corollary')}, paper-5: $\\bar M$ ({paper.eq('boundM')}) from $p_M$ = 2.6, "
                     "$v_M$ = 0.96",
                paper=f"{q['M_bar']}", ours=f"{r.m_bar_paper:.4f}",
                verdict="reproduced" if abs(r.m_bar_paper - q["M_bar"]) < 0.05 else "not reproduced"),
        Verdict(item=f"{paper.thm('corollary')}, paper-5: $\\bar c$ ({paper.eq('cbarQuad')})", paper=f"{q['c_bar']}",
                ours=f"{r.c_bar:.5f} (closed form $\\tilde\\gamma/\\lambda_2$ = {closed:.5f})"
                     if r.c_bar is not None and closed is not None else "none",
                verdict="paper is wrong",
                reason="the paper's W(2,2) = 0.045 is 0.58 × 0.077 = 0.04466 rounded up; "
                       "0.045 / (0.41124 × 0.077) = 1.4211; the minimum is $\\tilde\\gamma/\\lambda_2$"),
        Verdict(item=f"{paper.fig('FSC')}: c = 1.45 > $\\bar c$ synchronizes, with $\\epsilon$ "
                     f"({paper.eq('enormQuad')})",
                paper="ε not given",
                ours=(f"ε = {r.epsilon:.4g} (proven, N_i-weighted; the paper's formula gives {r.epsilon_paper:.4g}); "
                      f"simulated max η = {tail:.3g}") if r.epsilon and tail and r.epsilon_paper else "no ε",
                verdict="beyond the paper",
                reason=f"the bound is {conservative:,.0f} times the measured error" if conservative else ""),
        Verdict(item=f"{paper.fig('eta')}: c = 0.07 lies below $\\bar c$",
                paper="bounded synchronization shown by simulation",
                ours=f"nothing is certified at 0.07 < {r.c_bar:.4f}; simulated max η = {small:.3g}"
                     if small is not None and r.c_bar is not None else "not simulated",
                verdict="reproduced", reason="the paper does not claim a certificate there; see the η figure below"),
    )
    f = study.findings
    blocks = (
        Paragraph(f"Full report: [quad.md](quad.md). The theorem is solved as convex programs (Clarabel) and "
                  f"every certificate is re-checked in interval arithmetic; status **{r.status}** (the box "
                  f"$p_M$ = 2.6, $v_M$ = 0.96 is the paper's, given, not proven). Taken literally, "
                  f"$\\lambda_2(L_N \\otimes P\\Gamma)$ is {f.get('lambda2_literal', 0.0):.3g} for n = 2. $L_N$ of the "
                  f"weighted graph is not symmetric, so the paper's Lyapunov function gives the rate "
                  f"{f.get('mu2_unweighted', float('nan')):.6f} rather than $\\lambda_2$; an $N_i$-weighted Lyapunov "
                  "function restores $\\lambda_2$."),
    )
    return Section(name="corollary", title=f"{paper.thm('corollary')} (QUAD) on the 5-node network", blocks=blocks,
                   verdicts=verdicts, files=files,
                   data={"c_bar": r.c_bar, "epsilon": r.epsilon, "epsilon_paper": r.epsilon_paper, "eta_tail": tail,
                         "status": r.status})


# averaged parameters where the paper's conditions hold on the box but J is not Hurwitz at a
# vertex (found by tests/test_contraction.py): weak damping (small beta, gamma = 0)
CFS_COUNTER_EXAMPLE = {"alpha": 0.25, "beta": 0.001, "gamma": 0.0, "omega": 0.1}


@recipe("theorem1")
def contraction_theorem(ctx: Context) -> Section:
    """Theorem ctheorythm on paper-6: at the paper's c = 0.15 (box read off that run), and the
    full report at c = 3, where every norm certifies contraction."""
    from hkbproof.contraction.analysis import analyse_contraction
    from hkbproof.contraction.theorem1 import affine_jacobian, evaluate_theorem, spectral_abscissa
    from hkbproof.report.contraction import contraction_document, contraction_figures

    net = load_network("paper-6")
    own = analyse_contraction(network=net, c=0.15, T=ctx.T)
    high = analyse_contraction(network=net, c=3.0, T=ctx.T)
    files = ctx.publish("contraction", lambda figs: contraction_document(high, figs), high.to_dict(),
                        contraction_figures(high))
    th = own.theorem
    zero = evaluate_theorem(own.rdb09, own.params, (0.0, 0.0), net.N, 0.15)
    certs = {c.norm: c.c_min for c in high.thresholds if c.c_min is not None}
    # the counter-example needs the theorem's interval and the spectral abscissa, not the thresholds
    counter_theorem = evaluate_theorem(own.rdb09, CFS_COUNTER_EXAMPLE, (0.5, 2.0), net.N, 0.5)
    abscissa = spectral_abscissa(affine_jacobian(own.virtual, CFS_COUNTER_EXAMPLE), Box(x1_max=0.5, x2_max=2.0), 0.5)
    eb = high.error_bound
    sim = high.simulation
    # one box for every threshold below: the one at c = 3, proven or read off its run (the theorem's interval is
    # empty on any box)
    hb = high.box
    high_box = ("no box" if hb is None else
                f"the box ($z_{{1,max}}$, $z_{{2,max}}$) = ({hb.x1_max:.3g}, {hb.x2_max:.3g}), {high.box_source}, "
                "at c = 3")
    ob = own.box
    own_box = "" if ob is None else f" ({ob.x1_max:.3g}, {ob.x2_max:.3g}, {own.box_source})"
    verdicts = (
        Verdict(item=f"{paper.thm('ctheorythm')} ({paper.eq('coupStrenCT2')}) on paper-6, box at c = 0.15"
                     + own_box,
                paper="bounded synchronization for c in the interval",
                ours=f"{th.c_lower_value:.3f} < c < {th.c_upper_value:.3f}: empty", verdict="not reproduced",
                reason=f"the theorem certifies nothing for the paper's own example: the interval is empty for any "
                       f"bounds (even $z_{{max}}$ = 0 gives {zero.c_lower_value:.3f} > 5/6)"),
        Verdict(item="Theorem 1: c in the interval implies a contracting virtual system",
                paper="yes (via the RdB09 CFS)",
                ours=(f"counter-example {', '.join(f'{k}~ = {v:g}' for k, v in CFS_COUNTER_EXAMPLE.items())}, "
                      f"box (0.5, 2), c = 0.5 in the interval "
                      f"{counter_theorem.c_lower_value:.3f} < c < {counter_theorem.c_upper_value:.3f}: the Jacobian "
                      f"has an eigenvalue with real part {abscissa[0]:+.3f} "
                      f"at z = ({abscissa[1]:.2g}, {abscissa[2]:.2g})"
                      if abscissa else "not computed"),
                verdict="paper is wrong" if abscissa and abscissa[0] > 0 else "reproduced",
                reason="the CFS are not equivalent to contraction: no norm contracts where J is not Hurwitz"),
        Verdict(item="Theorem 1: the upper limit c < (N-1)/N", paper="needed",
                ours=f"contraction holds for c > {min(certs.values()):.3f} (full P, on {high_box}), all above 5/6",
                verdict="paper is wrong", reason="the limit comes from the CFS |J(1,2)| > |J(1,1)|, not from "
                                                 "contraction; it excludes every contracting c here"),
        Verdict(item=f"Verified contraction thresholds over {high_box}", paper="(none)",
                ours=", ".join(f"{k} {v:.4f}" for k, v in certs.items())
                     + f"; interval matrix {high.interval_matrix_c_min:.3f}", verdict="beyond the paper"),
        Verdict(item="Explicit error bound at c = 3", paper="(none)",
                ours=f"η ≤ {eb.eta_bound:.3g} (status {high.status}, on {high_box}), simulated max η = "
                     f"{sim.eta_tail_max:.3g}" if eb and sim else "none",
                verdict="beyond the paper"),
    )
    blocks = (Paragraph("Full report: [contraction.md](contraction.md) (the symbolic derivation, the RdB09 "
                        "statements, the CFS, the rigorous checks at c = 3). " + " ".join(own.findings[:4])),)
    return Section(name="theorem1", title="Theorem 1 (contraction) on the 6-node network", blocks=blocks,
                   verdicts=verdicts, files=files,
                   data={"interval": [th.c_lower_value, th.c_upper_value], "thresholds": certs})
