"""Reports of one record: a simulated network (`simulate`) or measured data (`metrics`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from hkbproof.data import preprocess
from hkbproof.data.recordings import Recording
from hkbproof.model.network import Network
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table, fmt
from hkbproof.report.relphase import FIGURE_PEOPLE_UP_TO, relative_phase_blocks, relative_phase_figure
from hkbproof.simulation.experiment import RecordResult, SimulationResult
from hkbproof.simulation.metrics import SyncMetrics
from hkbproof.simulation.relphase import PAIRS_UP_TO

NODE_ROWS = 45  # rows of the per-node table
DYADIC_TABLE_UP_TO = 12  # nodes: the dyadic matrix as a table (N - 1 columns)

CENTRED = {"mean": "mean-removed", "linear": "linear-trend-removed (--center linear)",
           "none": "uncentred (--center none, as multiSyncPy)"}
CONVENTIONS = (
    "Phases are the angle of the analytic signal (Hilbert transform) of each mean-removed "
    "position over the whole record; $\\rho_k$, $\\rho_g(t)$ and $\\rho_{d}$ follow eqs. (r1), (r2), (r4) "
    "of the paper; the mean and standard deviation of $\\rho_g(t)$ are taken over all samples"
)


def coupling_text(network: Network) -> str:
    """'full state coupling (FSC c = 0.15)'."""
    cp = network.coupling
    return f"{cp.label} ({cp.describe()})"


def _significance(m: SyncMetrics, level: float) -> str:
    tests = ", ".join(f"{t.method} {t.p_rho_g:.3g}" for t in m.surrogates)
    k = m.surrogates[0].rho_g.size
    verdict = "**above chance**" if (m.rho_g_p_value or 1.0) <= level else "**not above chance**"
    return (f"p-value of mean $\\rho_g$ against {k} surrogates of each kind: "
            f"{fmt(m.rho_g_p_value, 3)} (the larger of: {tests}), so the group is {verdict} at level {level:g}. "
            "Circular shifts keep each rhythm and break the alignment; phase randomisation keeps each power "
            "spectrum and makes the people independent; p = (1 + #{surrogates ≥ observed}) / (K + 1)"
            + (f". With K = {k} no p-value can fall below {1 / (k + 1):.3g}: significance at {level:g} needs "
               f"K ≥ {int(np.ceil(1 / level)) - 1}" if 1 / (k + 1) > level else ""))


def metrics_blocks(m: SyncMetrics, names: tuple[str, ...], discard: float, level: float = 0.05,
                   figs: Mapping[str, str] | None = None) -> list[Block]:
    """The tables every record report shares: rho_g, rho_k, dyadic, relative phase (with its
    figure when `figs` has it), entrainment, and the surrogate p-values and windowed rho_g when
    they were asked for."""
    figs = figs or {}
    conv = CONVENTIONS + (f"; the first {discard:g} s are discarded." if discard else ".")
    conv = conv.replace("mean-removed position", f"{CENTRED[m.center]} {m.phase_source}")
    blocks: list[Block] = [Heading("Group synchronization"), Paragraph(conv)]
    items = [f"mean $\\rho_g$ = **{m.rho_g_mean:.3f}**, standard deviation $\\sigma_{{\\rho_g}}$ = {m.rho_g_std:.3f}"]
    if m.rho_g_independent is not None:
        items.append(f"level for {m.rho_k.size} independent uniform phases: {m.rho_g_independent:.3f} "
                     "(what an uncoupled group scores by chance alone)")
    if m.rho_g_chance is not None:
        items.append(
            f"surrogate level (each node's phase circularly shifted by a random lag): mean {m.rho_g_chance:.3f}, "
            f"95th percentile {fmt(m.rho_g_chance_p95, 3)}. Shifts keep every node's own rhythm; for nodes locked "
            "to a common frequency they only add constant phase offsets, which $\\rho_g$ removes, so a high "
            "surrogate level means the score reflects frequency locking rather than moment-to-moment alignment"
        )
    if m.surrogates:
        items.append(_significance(m, level))
    if m.rho_g_windowed_t is not None:
        items.append(f"windowed $\\rho_g(t)$ (mean relative phases over a sliding {fmt(m.rho_g_window, 3)} s window, "
                     f"so a slow drift is not counted): mean {m.rho_g_windowed_t.mean():.3f}, standard deviation "
                     f"{m.rho_g_windowed_t.std():.3f}")
    if m.rho_E is not None:
        items.append(f"entrainment index $\\rho_E$ = {m.rho_E:.3f}")
    blocks.append(Bullets(tuple(items)))
    p_k = m.rho_k_p_value
    header = (("node", "$\\rho_k$") + (("$\\rho_{E_k}$",) if m.rho_E_k is not None else ())
              + (("p-value", f"above chance at {level:g}") if p_k is not None else ()))
    rows = tuple(
        (names[k], f"{m.rho_k[k]:.3f}") + ((f"{m.rho_E_k[k]:.3f}",) if m.rho_E_k is not None else ())
        + ((f"{p_k[k]:.3g}", "yes" if p_k[k] <= level else "no") if p_k is not None else ())
        for k in range(min(m.rho_k.size, NODE_ROWS))
    )
    low = int(np.argmin(m.rho_k))
    n = m.rho_k.size
    more = f"; the first {NODE_ROWS} of {n} nodes (every node in the JSON)" if n > NODE_ROWS else ""
    blocks += [Table(header, rows, caption="Degree of synchronization of each node, eq. (r1)" + more),
               Paragraph(f"Lowest $\\rho_k$: {names[low]} ({m.rho_k[low]:.3f}).")]
    if n <= DYADIC_TABLE_UP_TO:
        dy_rows = tuple((names[i], *("–" if j <= i else f"{m.rho_dyadic[i, j]:.2f}" for j in range(1, n)))
                        for i in range(n - 1))
        blocks.append(Table(("", *names[1:]), dy_rows,
                            caption="Dyadic synchronization $\\rho_{d_{k,k'}}$, eq. (r4)"))
    elif m.rho_dyadic.size == 0:
        blocks.append(Paragraph(f"Dyadic synchronization $\\rho_{{d_{{k,k'}}}}$, eq. (r4): not computed for {n} "
                                f"people (the {n * (n - 1) // 2} pairs would need an {n} x {n} complex matrix)."))
    else:
        pairs = m.rho_dyadic[np.triu_indices(n, 1)]
        blocks.append(Paragraph(f"Dyadic synchronization $\\rho_{{d_{{k,k'}}}}$, eq. (r4), over the {pairs.size} "
                                f"pairs: mean {pairs.mean():.3f}, from {pairs.min():.3f} to {pairs.max():.3f} (a "
                                f"table of {n} nodes would not be read; the JSON has the matrix up to "
                                f"{PAIRS_UP_TO} people)."))
    if m.relative is not None:
        blocks += relative_phase_blocks(m.relative, names, figs.get("relative_phase"))
    return blocks


def simulation_document(res: SimulationResult, figs: Mapping[str, str], notes: tuple[str, ...] = ()) -> Document:
    net = res.network
    p_m, v_m = res.bounds
    names = tuple(f"node {nid}" for nid in net.node_ids)
    ent = net.entrainment
    setting_rows = [
        ("network", net.name or "(unnamed)"),
        ("nodes N", str(net.N)),
        ("coupling", coupling_text(net)),
        ("entrainment", "none" if ent is None else f"$\\zeta(t) = {ent.amplitude:g}\\sin({ent.frequency:g} t)$"),
        ("duration T, output step dt", f"{res.trajectory.duration:g} s (samples on [0, T)), {res.trajectory.dt:g} s"),
        ("integrator", f"DOP853, rtol = {res.rtol:g}, atol = {res.atol:g}"),
    ]
    blocks: list[Block] = [
        Table(("setting", "value"), tuple(setting_rows), caption="Simulation settings"),
        *metrics_blocks(res.metrics, names, res.settings.discard, res.settings.level, figs),
        Heading("Bounded synchronization"),
        Bullets((
            f"error norm: $\\max \\eta(t)$ over the last half of the record = {res.eta_tail_max:.4g} (eq. gbseqdef)",
            f"trajectory bounds: $p_M$ = {p_m:.4g}, $v_M$ = {v_m:.4g}",
        )),
    ]
    captions = {
        "simulation_positions": "Positions $x_{i,1}(t)$ of all nodes",
        "simulation_rho_g": "Group synchronization $\\rho_g(t)$",
        "simulation_eta": "Error norm $\\eta(t)$ (log scale)",
    }
    blocks += [Figure(figs[k], v) for k, v in captions.items() if k in figs]
    if notes:
        blocks = [Bullets(tuple(notes)), *blocks]
    return Document(title=f"hkbproof simulate: {net.name or 'network'}", blocks=tuple(blocks))


def simulation_figures(res: SimulationResult) -> dict[str, Callable[[Path], None]]:
    from hkbproof.report import figures  # matplotlib only when a figure is drawn

    t = res.trajectory.t
    m = res.metrics
    skip = t.size - m.rho_g_t.size
    lines = {"chance level": m.rho_g_chance} if m.rho_g_chance is not None else None

    def positions(stem: Path) -> None:
        figures.plot_positions(t, res.trajectory.positions, stem, title=coupling_text(res.network),
                               labels=[f"node {nid}" for nid in res.network.node_ids])

    def rho_g(stem: Path) -> None:
        figures.plot_series(t[skip:], {"$\\rho_g(t)$": m.rho_g_t}, stem, ylabel="$\\rho_g(t)$",
                            hlines=lines, ylim=(0, 1.02))

    def eta_plot(stem: Path) -> None:
        figures.plot_series(t, {"$\\eta(t)$": np.maximum(res.eta, 1e-16)}, stem, ylabel="$\\eta(t)$", logy=True)

    return {"simulation_positions": positions, "simulation_rho_g": rho_g, "simulation_eta": eta_plot,
            **_relative_figure(m, tuple(f"node {nid}" for nid in res.network.node_ids))}


def recording_table(rec: Recording) -> Table:
    """Where the record came from, everything done to it, and the movement frequencies with
    the band-pass they suggest."""
    freqs = preprocess.movement_frequencies(rec.positions, rec.dt)
    lo, hi = preprocess.suggest_band(freqs)
    rows = [("source", rec.source or "(samples)"), ("people N", f"{rec.N}: {', '.join(rec.names)}"),
            ("duration, sampling step", f"{rec.duration:g} s, {rec.dt:.6g} s ({rec.rate:.4g} Hz)"),
            ("positions in", rec.unit_label)]
    rows += [(f"step {k + 1}", h) for k, h in enumerate(rec.history)]
    rows += [("movement frequencies (Hz)", ", ".join(f"{n} {f:.3g}" for n, f in zip(rec.names, freqs, strict=True))),
             ("suggested band-pass, if one is wanted", f"--band {lo:.3g},{hi:.3g} (half the slowest to twice the "
                                                       "fastest movement frequency)")]
    return Table(("record", "value"), tuple(rows), caption="Record and its preparation, in order")


def record_document(res: RecordResult, source: str, figs: Mapping[str, str]) -> Document:
    blocks: list[Block] = [recording_table(res.recording),
                           *metrics_blocks(res.metrics, res.names, res.settings.discard, res.settings.level, figs)]
    captions = {"metrics_positions": "Positions of all people", "metrics_rho_g": "Group synchronization $\\rho_g(t)$"}
    blocks += [Figure(figs[k], v) for k, v in captions.items() if k in figs]
    return Document(title=f"hkbproof metrics: {source}", blocks=tuple(blocks))


def record_figures(res: RecordResult) -> dict[str, Callable[[Path], None]]:
    from hkbproof.report import figures

    skip = res.t.size - res.metrics.rho_g_t.size

    def positions(stem: Path) -> None:
        figures.plot_positions(res.t, res.positions, stem, labels=list(res.names))

    def rho_g(stem: Path) -> None:
        figures.plot_series(res.t[skip:], {"$\\rho_g(t)$": res.metrics.rho_g_t}, stem, ylabel="$\\rho_g(t)$",
                            ylim=(0, 1.02))

    return {"metrics_positions": positions, "metrics_rho_g": rho_g, **_relative_figure(res.metrics, res.names)}


def _relative_figure(m: SyncMetrics, names: tuple[str, ...]) -> dict[str, Callable[[Path], None]]:
    if m.relative is None or len(names) > FIGURE_PEOPLE_UP_TO:
        return {}
    return {"relative_phase": relative_phase_figure(m.relative, names)}
