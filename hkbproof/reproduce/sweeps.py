"""Recipes for the paper's sweeps (Figs. rhoG_coupStr_FSC/PSC/HKB, rhoG_coupStr_PSC_HKB,
rhoEplotFSC), run by the batched kernel of `sweep.kernels` through `sweep.executors`."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from hkbproof.report import figures, write_atomic
from hkbproof.report.document import Figure, Paragraph
from hkbproof.reproduce import Context, Section, Verdict, recipe, verdict_for
from hkbproof.sweep.executors import run_sweep
from hkbproof.sweep.spec import plan_sweep

OMEGA_MEAN = 0.5133  # mean natural frequency of paper-6 (Table 6nodesTable); the paper says "Omega ≈ 0.5"


def _sweep(ctx: Context, name: str, spec: dict[str, Any]) -> dict[str, Any]:
    """Run a sweep in a scratch store and keep its labelled arrays as data/<name>.npz."""
    plan = plan_sweep({"network": "paper-6", "T": ctx.T, **spec, "name": name})
    with tempfile.TemporaryDirectory() as tmp:
        res = run_sweep(plan, Path(tmp), executor="processes")
        target = ctx.out_dir / "data" / f"{name}.npz"
        write_atomic(target, (Path(tmp) / "sweep.npz").read_bytes())
    if res.n_diverged:
        raise RuntimeError(f"sweep {name}: {res.n_diverged} cells diverged")
    return {"coords": plan.coords, **res.data}


def _n(ctx: Context, full: int, quick: int) -> int:
    return quick if ctx.quick else full


def _increasing(y: np.ndarray, slack: float = 0.02) -> bool:
    """True when y never drops more than `slack` below its running maximum (noisy monotone)."""
    return bool(np.all(y >= np.maximum.accumulate(y) - slack))


def _strength_figure(ctx: Context, x: np.ndarray, mean: np.ndarray, std: np.ndarray, stem: str, xlabel: str,
                     title: str) -> None:
    label = "mean $\\rho_g$ (band: ± std)"
    figures.plot_lines(x, {label: mean}, ctx.figure(stem), xlabel=xlabel, ylabel="$\\rho_g$",
                       bands={label: (mean - std, mean + std)}, title=title, ylim=(0, 1.05))


def _coupling_strength(ctx: Context, kind: str, label: str, fixed: dict[str, float]) -> Section:
    """rho_g against c (full range and zoom) for FSC or HKB."""
    full = _sweep(ctx, f"rhoG_coupStr_{kind}", {"coupling": {"kind": kind.lower(), "c": 0.0, **fixed},
                                                "sweep": {"c": {"start": 0.0, "stop": 1.0, "num": _n(ctx, 51, 11)}}})
    zoom = _sweep(ctx, f"rhoG_coupStr_{kind}_zoom",
                  {"coupling": {"kind": kind.lower(), "c": 0.0, **fixed},
                   "sweep": {"c": {"start": 0.0, "stop": 0.3, "num": _n(ctx, 31, 7)}}})
    name = f"rhoG_coupStr_{kind}"
    _strength_figure(ctx, full["coords"]["c"], full["rho_g_mean"], full["rho_g_std"], name,
                     "coupling strength c", f"{label}: mean ± std of $\\rho_g(t)$")
    _strength_figure(ctx, zoom["coords"]["c"], zoom["rho_g_mean"], zoom["rho_g_std"], f"{name}_zoom",
                     "coupling strength c", f"{label} (zoom)")
    cz = zoom["coords"]["c"]
    at = int(np.argmin(np.abs(cz - 0.15)))
    inc = _increasing(full["rho_g_mean"])
    verdicts = (
        Verdict(item=f"Fig. {name}: $\\rho_g$ increases with c", paper="yes",
                ours=f"{full['rho_g_mean'][0]:.2f} at c = 0 to {full['rho_g_mean'][-1]:.2f} at c = 1"
                     + ("" if inc else " (not monotone)"), verdict="reproduced" if inc else "reproduced qualitatively"),
        Verdict(item=f"Fig. {name}b: c ≈ 0.15 suffices to synchronize well", paper="yes",
                ours=f"mean $\\rho_g$ = {zoom['rho_g_mean'][at]:.2f} at c = {cz[at]:.2f}",
                verdict="reproduced" if zoom["rho_g_mean"][at] >= 0.8 else "not reproduced"),
    )
    blocks = (Figure(f"figures/{name}.png", f"Fig. {name}a: mean (line) ± standard deviation (band) of $\\rho_g$"),
              Figure(f"figures/{name}_zoom.png", f"Fig. {name}b: zoom on small c"),
              Paragraph("Batched RK4 kernel, dt = 0.01 s, metrics on output decimated to 0.1 s "
                        "(see benchmarks/RESULTS.md for its accuracy against DOP853)."))
    return Section(name=name, title=f"Fig. {name}: $\\rho_g$ against the coupling strength ({label})", blocks=blocks,
                   verdicts=verdicts, figures=(f"{name}.png", f"{name}_zoom.png"),
                   data={"c": full["coords"]["c"].tolist(), "rho_g_mean": full["rho_g_mean"].tolist()})


@recipe("rhoG_coupStr_FSC")
def fsc(ctx: Context) -> Section:
    return _coupling_strength(ctx, "FSC", "full state coupling", {})


@recipe("rhoG_coupStr_PSC")
def psc(ctx: Context) -> Section:
    num = _n(ctx, 51, 11)
    grid = {"start": 0.0, "stop": 1.0, "num": num}
    a = _sweep(ctx, "rhoG_coupStr_PSC_c1", {"coupling": {"kind": "psc", "c1": 0.0, "c2": 0.0}, "sweep": {"c1": grid}})
    b = _sweep(ctx, "rhoG_coupStr_PSC_c2", {"coupling": {"kind": "psc", "c1": 0.0, "c2": 0.0}, "sweep": {"c2": grid}})
    _strength_figure(ctx, a["coords"]["c1"], a["rho_g_mean"], a["rho_g_std"], "rhoG_coupStr_PSC_c1",
                     "position coupling $c_1$ ($c_2$ = 0)", "PSC: $c_1$ variable")
    _strength_figure(ctx, b["coords"]["c2"], b["rho_g_mean"], b["rho_g_std"], "rhoG_coupStr_PSC_c2",
                     "velocity coupling $c_2$ ($c_1$ = 0)", "PSC: $c_2$ variable")
    stronger = float(np.mean(b["rho_g_mean"] - a["rho_g_mean"]))
    verdicts = (Verdict(item="Fig. rhoG_coupStr_PSC: $c_2$ influences $\\rho_g$ more than $c_1$", paper="yes",
                        ours=f"mean over the grid: {b['rho_g_mean'].mean():.2f} ($c_2$ swept) vs "
                             f"{a['rho_g_mean'].mean():.2f} ($c_1$ swept)",
                        verdict="reproduced" if stronger > 0 else "not reproduced"),)
    blocks = (Figure("figures/rhoG_coupStr_PSC_c1.png", "Fig. rhoG_coupStr_PSCa: $c_2$ = 0, $c_1$ variable"),
              Figure("figures/rhoG_coupStr_PSC_c2.png", "Fig. rhoG_coupStr_PSCb: $c_1$ = 0, $c_2$ variable"))
    return Section(name="rhoG_coupStr_PSC", title="Fig. rhoG_coupStr_PSC: $\\rho_g$ against $c_1$ and $c_2$",
                   blocks=blocks, verdicts=verdicts,
                   figures=("rhoG_coupStr_PSC_c1.png", "rhoG_coupStr_PSC_c2.png"))


@recipe("rhoG_coupStr_HKB")
def hkb(ctx: Context) -> Section:
    return _coupling_strength(ctx, "HKB", "HKB coupling, a = b = -1", {"a": -1.0, "b": -1.0})


@recipe("rhoG_coupStr_PSC_HKB")
def heatmaps(ctx: Context) -> Section:
    num = _n(ctx, 26, 6)
    psc = _sweep(ctx, "rhoG_PSC_c1c2", {"coupling": {"kind": "psc", "c1": 0.0, "c2": 0.0},
                                        "sweep": {"c2": {"start": 0.0, "stop": 1.0, "num": num},
                                                  "c1": {"start": 0.0, "stop": 1.0, "num": num}}})
    hkb = _sweep(ctx, "rhoG_HKB_ab", {"coupling": {"kind": "hkb", "a": 0.0, "b": 0.0, "c": 1.0},
                                      "sweep": {"b": {"start": -1.0, "stop": 0.0, "num": num},
                                                "a": {"start": -1.0, "stop": 0.0, "num": num}}})
    figures.plot_heatmap(psc["coords"]["c1"], psc["coords"]["c2"], psc["rho_g_mean"],
                         ctx.figure("rhoG_PSC_c1c2"), xlabel="position coupling $c_1$",
                         ylabel="velocity coupling $c_2$", cbar_label="mean $\\rho_g$", title="PSC")
    figures.plot_heatmap(hkb["coords"]["a"], hkb["coords"]["b"], hkb["rho_g_mean"], ctx.figure("rhoG_HKB_ab"),
                         xlabel="a", ylabel="b", cbar_label="mean $\\rho_g$", title="HKB coupling, c = 1")
    z = psc["rho_g_mean"]  # rows: c2, columns: c1
    c2_more = float(z[:, 0].mean()) > float(z[0, :].mean())
    h = hkb["rho_g_mean"]  # rows: b, columns: a; |a| grows to the left, |b| downwards
    grows = [bool(h[-1, :].mean() < h[0, :].mean()), bool(h[:, -1].mean() < h[:, 0].mean())]
    verdicts = (
        Verdict(item="Fig. rhoG_coupStr_PSC_HKBa: $c_2$ matters more than $c_1$", paper="yes",
                ours=f"mean over $c_2$ at $c_1$ = 0: {z[:, 0].mean():.2f}; "
                     f"over $c_1$ at $c_2$ = 0: {z[0, :].mean():.2f}",
                verdict="reproduced" if c2_more else "not reproduced"),
        Verdict(item="Fig. rhoG_coupStr_PSC_HKBb: $\\rho_g$ grows with |a| and |b| (c = 1)", paper="yes",
                ours=f"|b| larger: {'yes' if grows[0] else 'no'}; |a| larger: {'yes' if grows[1] else 'no'}",
                verdict=verdict_for(grows)),
    )
    blocks = (Figure("figures/rhoG_PSC_c1c2.png", "Fig. rhoG_coupStr_PSC_HKBa: mean $\\rho_g$ over ($c_1$, $c_2$)"),
              Figure("figures/rhoG_HKB_ab.png", "Fig. rhoG_coupStr_PSC_HKBb: mean $\\rho_g$ over (a, b), c = 1"),
              Paragraph("The paper does not give the ranges of its heatmaps; we use $c_1, c_2$ in [0, 1] and "
                        "a, b in [-1, 0] (the attractive side, a = b = -1 being the paper's case)."))
    return Section(name="rhoG_coupStr_PSC_HKB", title="Fig. rhoG_coupStr_PSC_HKB: the two heatmaps",
                   blocks=blocks, verdicts=verdicts, figures=("rhoG_PSC_c1c2.png", "rhoG_HKB_ab.png"))


@recipe("rhoEplotFSC")
def entrainment_map(ctx: Context) -> Section:
    num = _n(ctx, 50, 12)
    res = _sweep(ctx, "rhoEplotFSC", {"coupling": {"kind": "fsc", "c": 0.15},
                                      "sweep": {"A_zeta": {"start": 0.0, "stop": 1.0, "num": num},
                                                "omega_zeta": {"start": 0.1, "stop": 1.0, "num": num}},
                                      "metrics": ["rho_E", "rho_g_mean"]})
    w, amp, e = res["coords"]["omega_zeta"], res["coords"]["A_zeta"], res["rho_E"]  # e[A, w]
    figures.plot_heatmap(w, amp, e, ctx.figure("rhoEplotFSC"), xlabel="entrainment frequency $\\omega_\\zeta$",
                         ylabel="entrainment amplitude $A_\\zeta$", cbar_label="entrainment index $\\rho_E$",
                         title="FSC, c = 0.15")
    rising = float(np.mean(np.diff(e[1:], axis=0) >= -0.02))
    best_w = w[np.argmax(e[-1])]
    verdicts: tuple[Verdict, ...] = (
        Verdict(item="Fig. rhoEplotFSC: for each $\\omega_\\zeta$, $\\rho_E$ grows with $A_\\zeta$", paper="yes",
                ours=f"{100 * rising:.0f}% of amplitude steps do not lower $\\rho_E$ by more than 0.02",
                verdict="reproduced" if rising >= 0.9 else "reproduced qualitatively"),
        Verdict(item="Fig. rhoEplotFSC: largest $\\rho_E$ near the mean natural frequency Ω ≈ 0.5", paper="yes",
                ours=f"at $A_\\zeta$ = {amp[-1]:.1f} the maximum is at $\\omega_\\zeta$ = {best_w:.2f} "
                     f"(Ω = {OMEGA_MEAN:.2f})",
                verdict="reproduced" if abs(best_w - OMEGA_MEAN) <= 0.15 else "not reproduced"),
    )
    zero = int(np.argmax(e[0]))
    verdicts += (
        Verdict(item="$\\rho_E$ without any signal ($A_\\zeta$ = 0)", paper="(not discussed)",
                ours=f"up to {e[0, zero]:.2f}, at $\\omega_\\zeta$ = {w[zero]:.2f}", verdict="beyond the paper",
                reason="$\\rho_E$ also measures how close the group's own frequency is to $\\omega_\\zeta$"),
    )
    blocks = (Figure("figures/rhoEplotFSC.png",
                     "Fig. rhoEplotFSC: entrainment index over ($\\omega_\\zeta$, $A_\\zeta$)"),
              Paragraph(f"The bottom row has no entrainment signal at all, yet $\\rho_E$ reaches {e[0, zero]:.2f} "
                        f"at $\\omega_\\zeta$ = {w[zero]:.2f}: the synchronized group oscillates near that frequency "
                        "on its own, and $\\rho_E$ (eq. entrIndexHKB) compares phases with a reference of the same "
                        "frequency whether or not the reference acts on the nodes. Part of the 'entrainment' the paper "
                        "reads near Ω ≈ 0.5 is this coincidence; the increase of $\\rho_E$ with $A_\\zeta$ at other "
                        "frequencies is the entrainment proper."),)
    return Section(name="rhoEplotFSC", title="Fig. rhoEplotFSC: entrainment index (FSC, c = 0.15)", blocks=blocks,
                   verdicts=verdicts, figures=("rhoEplotFSC.png",))

