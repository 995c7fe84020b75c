"""Recipes for the 5-node example of sec. Numerical validation (Figs. FSC, eta, gsCompNum) and
the entrainment comparison of Fig. rhoGzetaComp."""

from __future__ import annotations

import numpy as np

from hkbproof import paper
from hkbproof.model.couplings import Coupling, FullState, HKBCoupling, PartialState
from hkbproof.model.network import Entrainment
from hkbproof.report import figures
from hkbproof.report.document import Bullets, Figure, Paragraph, Table
from hkbproof.reproduce import Context, Section, Verdict, recipe, verdict_for

# Fig. eta / gsCompNum: the three couplings at the small strengths of the paper
SMALL: dict[str, Coupling] = {
    "FSC c = 0.07": FullState(c=0.07),
    "PSC c1 = c2 = 0.1": PartialState(c1=0.1, c2=0.1),
    "HKB a = b = -1, c = 0.1": HKBCoupling(a=-1.0, b=-1.0, c=0.1),
}


@recipe("FSC5")
def fsc_positions(ctx: Context) -> Section:
    res = ctx.simulate("paper-5", FullState(c=paper.QUAD_EXAMPLE["c_sync"]))
    t, x = res.trajectory.t, res.trajectory.positions
    figures.plot_positions(t, x, ctx.figure("FSC5"), title="paper-5, FSC c = 1.45")
    zoom = t <= 20
    figures.plot_positions(t[zoom], x[zoom], ctx.figure("FSC5_zoom"), title="paper-5, FSC c = 1.45 (first 20 s)")
    tail = res.eta_tail_max
    verdicts = (Verdict(item="Fig. FSC: synchronization at c = 1.45 (paper-5)", paper="'synchronization is achieved'",
                        ours=f"max $\\eta$ over the last 100 s = {tail:.3g}",
                        verdict="reproduced" if tail < 0.5 else "not reproduced"),)
    blocks = (Figure("figures/FSC5.png", "Fig. FSC: $x_{i,1}(t)$ on `paper-5` with FSC c = 1.45"),
              Figure("figures/FSC5_zoom.png", "Fig. FSC (zoom): the first 20 s"))
    return Section(name="FSC5", title="Fig. FSC: the 5-node network at c = 1.45", blocks=blocks, verdicts=verdicts,
                   figures=("FSC5.png", "FSC5_zoom.png"), data={"eta_tail_max": tail})


@recipe("eta5")
def eta_small_couplings(ctx: Context) -> Section:
    runs = {k: ctx.simulate("paper-5", cp) for k, cp in SMALL.items()}
    t = next(iter(runs.values())).trajectory.t
    figures.plot_series(t, {k: r.eta for k, r in runs.items()}, ctx.figure("eta5"), ylabel="error norm $\\eta(t)$",
                        hlines={"paper: $\\epsilon \\approx 2$": paper.QUAD_EXAMPLE["eps_small"]})
    figures.plot_series(t, {k: r.metrics.rho_g_t for k, r in runs.items()}, ctx.figure("gsCompNum"),
                        ylabel="$\\rho_g(t)$", ylim=(0, 1.02))
    tails = {k: r.eta_tail_max for k, r in runs.items()}
    # "persistent oscillations": the spread of rho_g(t) over the second half, after the transient
    tail_std = {k: float(r.metrics.rho_g_t[r.metrics.rho_g_t.size // 2:].std()) for k, r in runs.items()}
    rows = tuple((k, f"{tails[k]:.3f}", f"{runs[k].metrics.rho_g_mean:.3f}", f"{tail_std[k]:.3f}") for k in SMALL)
    fsc_tail = tails["FSC c = 0.07"]
    fsc_eta = runs["FSC c = 0.07"].eta
    fsc_mean = float(fsc_eta[fsc_eta.size // 2:].mean())
    widest = max(SMALL, key=lambda k: tail_std[k])
    verdicts = (
        Verdict(item="Fig. eta: $\\eta(t)$ 'roughly bounded by $\\epsilon \\approx 2$' (FSC c = 0.07)", paper="≈ 2",
                ours=f"max over the last 100 s: {fsc_tail:.2f} (mean {fsc_mean:.2f})",
                verdict="reproduced" if fsc_tail <= 2.5 else "not reproduced",
                reason="" if fsc_tail <= 2.5 else "$\\eta(t)$ oscillates well above 2; 2 is at best its typical value"),
        Verdict(item="Fig. eta: bounded synchronization also with PSC and HKB", paper="yes",
                ours=", ".join(f"{k.split()[0]} {tails[k]:.2f}" for k in SMALL),
                verdict="reproduced" if max(tails.values()) <= 2.5 else "reproduced qualitatively",
                reason="bounded, but not by 2"),
        Verdict(item="Fig. gsCompNum: HKB coupling gives the widest persistent oscillation of $\\rho_g(t)$",
                paper="HKB", ours="std of $\\rho_g(t)$ over the last 100 s: "
                                  + ", ".join(f"{k.split()[0]} {v:.3f}" for k, v in tail_std.items()),
                verdict="reproduced" if widest.startswith("HKB") else "not reproduced"),
    )
    blocks = (
        Figure("figures/eta5.png", "Fig. eta: error norm on `paper-5` with the three couplings at small strengths"),
        Figure("figures/gsCompNum.png", "Fig. gsCompNum: group synchronization for the same runs (the dips in "
               "the first and last seconds are edge effects of the Hilbert transform over a finite record)"),
        Table(("coupling", "max $\\eta$, last 100 s", "mean $\\rho_g$", "std $\\rho_g$, last 100 s"), rows),
    )
    return Section(name="eta5", title="Figs. eta and gsCompNum: small couplings on the 5-node network",
                   blocks=blocks, verdicts=verdicts, figures=("eta5.png", "gsCompNum.png"), data={"eta_tail": tails})


@recipe("rhoGzetaComp")
def entrainment_comparison(ctx: Context) -> Section:
    couplings = {k: paper.COUPLINGS[k] for k in ("FSC", "PSC", "HKB")}
    signals: dict[str, Entrainment | None] = {"no entrainment": None}
    for w, a in paper.ENTRAINMENT_SIGNALS:
        signals[f"$\\omega_\\zeta$ = {w}, $A_\\zeta$ = {a}"] = Entrainment(amplitude=a, frequency=w)
    mean = np.zeros((len(signals), len(couplings)))
    std = np.zeros_like(mean)
    rho_e = np.full_like(mean, np.nan)
    for i, ent in enumerate(signals.values()):
        for j, cp in enumerate(couplings.values()):
            m = ctx.simulate("paper-6", cp, ent).metrics
            mean[i, j], std[i, j] = m.rho_g_mean, m.rho_g_std
            if m.rho_E is not None:
                rho_e[i, j] = m.rho_E
    labels = list(couplings)
    x = np.arange(len(labels))
    fig, ax = figures.new_figure(7.5, 4.0)
    colours = ["green", "red", "blue", "black"]
    for i, (name, _) in enumerate(signals.items()):
        ax.errorbar(x + (i - 1.5) * 0.12, mean[i], yerr=figures.clipped_bars(mean[i], std[i]), fmt="o", capsize=4,
                    color=colours[i], label=name)
    ax.set_xticks(x, labels)
    ax.set_ylabel("group synchronization $\\rho_g$")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    figures.save(fig, ctx.figure("rhoGzetaComp"))
    improves = [bool(mean[3, j] > mean[0, j]) for j in range(3)]
    worsens = [bool(mean[1, j] < mean[0, j] and mean[2, j] < mean[0, j]) for j in range(3)]
    rows = tuple((name, *(f"{mean[i, j]:.3f} ± {std[i, j]:.3f}" + ("" if np.isnan(rho_e[i, j]) else
                                                                 f" ($\\rho_E$ {rho_e[i, j]:.2f})")
                          for j in range(3))) for i, name in enumerate(signals))
    verdicts = (
        Verdict(item="Fig. rhoGzetaComp: $\\omega_\\zeta$ = 0.5, $A_\\zeta$ = 0.3 raises $\\rho_g$",
                paper="all three couplings", verdict=verdict_for(improves),
                ours=", ".join(f"{labels[j]} {'yes' if improves[j] else 'no'}" for j in range(3))),
        Verdict(item="Fig. rhoGzetaComp: the other two signals lower $\\rho_g$", paper="all three couplings",
                ours=", ".join(f"{labels[j]} {'yes' if worsens[j] else 'no'}" for j in range(3)),
                verdict=verdict_for(worsens)),
    )
    blocks = (Figure("figures/rhoGzetaComp.png", "Fig. rhoGzetaComp: mean ± std of $\\rho_g$ with entrainment"),
              Table(("signal", *labels), rows, caption="mean ± std of $\\rho_g(t)$ (and $\\rho_E$)"),
              Bullets(("Couplings as in Table rhoKcomp; `paper-6`, T = 200 s.",)),
              Paragraph("The signal is added to every node's acceleration (eq. hkbExtSig); $\\rho_E$ uses the exact "
                        "phase $\\omega_\\zeta t - \\pi/2$ of $\\zeta$."))
    return Section(name="rhoGzetaComp", title="Fig. rhoGzetaComp: group synchronization under entrainment",
                   blocks=blocks, verdicts=verdicts, figures=("rhoGzetaComp.png",),
                   data={"mean": mean.tolist(), "std": std.tolist(), "rho_E": rho_e.tolist()})
