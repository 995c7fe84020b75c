"""The report of a parameter sweep: a summary table, the settings, and a heatmap (two swept
parameters) or a line figure (one; mean +- standard deviation for rho_g), as in the paper's
figures rhoG_coupStr_* and rhoEplotFSC."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof.report import figures
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table, fmt
from hkbproof.sweep.executors import SweepResult

PARAM_LABELS = {
    "c": "coupling strength $c$", "c1": "position coupling $c_1$", "c2": "velocity coupling $c_2$",
    "a": "HKB coupling $a$", "b": "HKB coupling $b$", "A_zeta": "entrainment amplitude $A_\\zeta$",
    "omega_zeta": "entrainment frequency $\\omega_\\zeta$ (rad/s)", "x0_seed": "initial-state seed",
    "graph_seed": "graph seed", "alpha": "$\\alpha$ (all nodes)", "beta": "$\\beta$ (all nodes)",
    "gamma": "$\\gamma$ (all nodes)", "omega": "$\\omega$ (all nodes, rad/s)",
}
METRIC_LABELS = {
    "rho_g_mean": "mean group synchronization $\\bar\\rho_g$", "rho_g_std": "std of $\\rho_g(t)$",
    "rho_E": "entrainment index $\\rho_E$", "eta_tail_max": "max of $\\eta$ over the second half",
    "rho_k": "$\\rho_k$",
}
SCALAR_METRICS = ("rho_g_mean", "rho_g_std", "rho_E", "eta_tail_max")


def param_label(name: str) -> str:
    if name in PARAM_LABELS:
        return PARAM_LABELS[name]
    if "[" in name:  # a node parameter, "omega[5]": the node id of the graph file
        base, node = name.split("[", 1)
        return f"$\\{base}$ of node {node.rstrip(']')}"
    return name


def _heatmap(res: SweepResult, metric: str, stem: Path) -> None:
    d0, d1 = res.plan.dims
    x, y = res.plan.coords[d0], res.plan.coords[d1]
    fig, ax = figures.new_figure(6.4, 4.8)
    ax.grid(False)
    vals = np.ma.masked_invalid(res.data[metric]).T  # rows follow the second parameter
    cmap = figures.plt.get_cmap("viridis").copy()
    cmap.set_bad("0.6")
    mesh = ax.pcolormesh(x, y, vals, cmap=cmap, shading="nearest",
                         vmin=0.0 if metric in ("rho_g_mean", "rho_E") else None,
                         vmax=1.0 if metric in ("rho_g_mean", "rho_E") else None)
    cbar = fig.colorbar(mesh, ax=ax)
    cbar.set_label(METRIC_LABELS[metric])
    ax.set_xlabel(param_label(d0))
    ax.set_ylabel(param_label(d1))
    ax.set_title(f"{METRIC_LABELS[metric]} ({res.plan.network.coupling.short}, T = {res.plan.T:g} s)",
                 fontsize=10)
    figures.save(fig, stem)


def _line(res: SweepResult, metric: str, stem: Path) -> None:
    (d0,) = res.plan.dims
    x = res.plan.coords[d0]
    fig, ax = figures.new_figure()
    y = res.data[metric]
    ax.plot(x, y, "-o", ms=3, lw=1.4, color="C0", label=METRIC_LABELS[metric])
    if metric == "rho_g_mean" and "rho_g_std" in res.data:
        s = res.data["rho_g_std"]
        ax.plot(x, y + s, "--", color="C3", lw=1.0, label="mean ± standard deviation")
        ax.plot(x, y - s, "--", color="C3", lw=1.0)
    ax.set_xlabel(param_label(d0))
    ax.set_ylabel(METRIC_LABELS[metric])
    if metric.startswith("rho"):  # room for the mean + std curve, which may pass 1
        top = np.nanmax(y + res.data["rho_g_std"]) if metric == "rho_g_mean" and "rho_g_std" in res.data else 1.0
        ax.set_ylim(0.0, max(1.05, float(top) + 0.05) if np.isfinite(top) else 1.05)
    ax.legend(fontsize=9, loc="best")
    figures.save(fig, stem)


def sweep_figures(res: SweepResult) -> dict[str, Callable[[Path], None]]:
    """{figure name: drawer} — one per scalar metric kept (rho_g_std joins rho_g_mean's line)."""
    nd = len(res.plan.dims)
    if nd not in (1, 2):
        return {}
    # on a line figure rho_g_std is drawn as the band around rho_g_mean
    banded = nd == 1 and "rho_g_mean" in res.data
    kept = [m for m in SCALAR_METRICS if m in res.data and not (banded and m == "rho_g_std")]
    draw = _heatmap if nd == 2 else _line
    return {f"sweep_{m}": functools.partial(draw, res, m) for m in kept}


def _summary_rows(res: SweepResult) -> tuple[tuple[str, ...], ...]:
    rows = []
    for m in SCALAR_METRICS:
        if m not in res.data:
            continue
        v = res.data[m]
        if np.all(np.isnan(v)):
            rows.append((m, "NaN", "NaN", "NaN", "–"))
            continue
        at = np.unravel_index(int(np.nanargmax(v)), v.shape)
        where = ", ".join(f"{d} = {res.plan.coords[d][i]:.4g}" for d, i in zip(res.plan.dims, at, strict=True))
        rows.append((m, fmt(float(np.nanmin(v))), fmt(float(np.nanmedian(v))), fmt(float(np.nanmax(v))), where))
    return tuple(rows)


def sweep_document(res: SweepResult, figs: Mapping[str, str]) -> Document:
    plan = res.plan
    cp = plan.network.coupling
    fixed = ", ".join(f"{k} = {v}" for k, v in cp.strengths().items() if k not in plan.dims) or "none"
    ent = plan.spec["entrainment"]
    grid = [f"{param_label(d)}: {plan.coords[d].size} values from {plan.coords[d][0]:.4g} to {plan.coords[d][-1]:.4g}"
            for d in plan.dims]
    counts = res.to_dict()["status_counts"]
    blocks: list[Block] = [
        Paragraph(f"Network **{plan.network.name or 'spec network'}** (N = {plan.network.N}), coupling "
                  f"{cp.short} (fixed strengths: {fixed})"
                  + (f", entrainment $\\zeta(t) = A_\\zeta \\sin(\\omega_\\zeta t)$ with defaults "
                     f"A = {ent['amplitude']:g}, ω = {ent['frequency']:g}" if ent else "")
                  + f"; {plan.n_cells} cells."),
        Bullets(tuple(grid)),
        Heading("Summary"),
        Table(("metric", "min", "median", "max", "at the max"), _summary_rows(res),
              caption="Over all cells of the grid (NaN cells left out)"),
        Paragraph(f"Status: {counts['ok']} ok, {counts['diverged']} diverged (|x| > 1e6; their metrics are NaN), "
                  f"{counts['invalid graph']} with an invalid random graph."),
    ]
    if "rho_k" in res.data:
        rk = res.data["rho_k"].reshape(-1, plan.network.N)
        rows = tuple((f"node {nid}", fmt(float(np.nanmin(rk[:, k]))), fmt(float(np.nanmedian(rk[:, k]))),
                      fmt(float(np.nanmax(rk[:, k])))) for k, nid in enumerate(plan.network.node_ids))
        blocks.append(Table(("$\\rho_k$ (eq. r1)", "min", "median", "max"), rows,
                            caption="Degree of synchronization of each node over all cells (node ids of the graph "
                                    "file; the array rho_k in sweep.npz has one entry per node)"))
    for name, path in figs.items():
        metric = name.removeprefix("sweep_")
        blocks.append(Figure(path, f"{METRIC_LABELS[metric]} over the grid"
                             + (" (dashed: mean ± standard deviation of $\\rho_g(t)$)" if metric == "rho_g_mean"
                                and len(plan.dims) == 1 else "")))
    if not figs and len(plan.dims) > 2:
        blocks.append(Paragraph("No figure: more than two parameters are swept; read the arrays from sweep.npz."))
    blocks += [
        Heading("Method"),
        Bullets((
            f"Integration: classical RK4, fixed step dt = {plan.dt:g} s, all cells batched "
            f"(hkbproof.sweep.kernels, the {res.kernel} kernel); output on {plan.samples} samples over "
            f"[0, {plan.T:g}) s, one every {plan.sample_every} step(s), {plan.sample_dt:.4g} s apart: the paper's "
            f"$N_T = T / \\Delta T$ samples of a record of duration T.",
            "Phases: angle of the analytic signal (Hilbert transform) of each mean-removed position over the whole "
            "decimated record, equal to scipy.signal.hilbert to rounding; $\\rho_k$, $\\rho_g(t)$ by eqs. (r1), "
            "(r2); mean and standard deviation of $\\rho_g(t)$ over all samples; $\\rho_E$ by eq. (entrIndexHKB) "
            "with $\\theta_\\zeta = \\omega_\\zeta t - \\pi/2$.",
            f"Run: executor {res.executor}, {res.seconds:.1f} s, {res.chunks_computed} chunk(s) computed, "
            f"{res.chunks_resumed} resumed from disk.",
            "Data: sweep.npz (one array per metric, dims and coordinates included).",
        )),
    ]
    return Document(title=f"Parameter sweep{': ' + plan.spec['name'] if plan.spec['name'] else ''}",
                    blocks=tuple(blocks))
