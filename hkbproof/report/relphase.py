"""The relative-phase part of a record's report (`simulate`, `metrics`): per pair and per person
against the group, the mean relative phase, its circular spread, the mode, and the distribution
of |phi| in 20-degree bins (a table and a figure)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from hkbproof.report.document import Block, Figure, Heading, Paragraph, Table
from hkbproof.simulation.relphase import EDGES_DEG, MODE_LEVEL, MODE_WIDTH_DEG, PAIRS_UP_TO, RelativePhases

FIGURE_PAIRS_UP_TO = 45  # pairs drawn in the figure (10 people); the JSON has every pair
TABLE_PAIRS_UP_TO = 45  # pairs tabulated in the report
FIGURE_PEOPLE_UP_TO = 45  # people drawn against the cluster phase (one row each); no figure for more


def _std(v: float | None) -> str:
    return "–" if v is None else f"{v:.1f}"


def _modal_bin(hist: list[float] | None) -> str:
    if hist is None:
        return "–"
    b = int(np.argmax(hist))
    return f"{EDGES_DEG[b]:.0f}–{EDGES_DEG[b + 1]:.0f}° ({hist[b]:.0%})"


def relative_phase_blocks(rel: RelativePhases, names: tuple[str, ...], figure: str | None) -> list[Block]:
    tabulate = len(names) * (len(names) - 1) // 2 <= TABLE_PAIRS_UP_TO
    pairs, group = rel.pairs(names) if tabulate else [], rel.group(names)
    rows = tuple((f"{p['a']} – {p['b']}", f"{p['mean_deg']:.1f}", _std(p["circular_std_deg"]), f"{p['R']:.2f}",
                  p["mode"], _modal_bin(p["histogram"])) for p in pairs)
    g_rows = tuple((g["person"], f"{g['mean_deg']:.1f}", _std(g["circular_std_deg"]), f"{g['R']:.2f}", g["mode"],
                    _modal_bin(g["histogram"])) for g in group)
    header = ("", "mean $\\bar\\phi$ (°)", "circular sd (°)", "R", "mode", "most frequent |φ| bin")
    blocks: list[Block] = [
        Heading("Relative phase"),
        Paragraph("For a pair (a, b), $\\bar\\phi_{ab} = \\arg\\langle e^{j(\\theta_a - \\theta_b)}\\rangle_t$ in "
                  "(−180°, 180°], its length R (= $\\rho_d$, which alone cannot tell in-phase from anti-phase), the "
                  "circular standard deviation $\\sqrt{-2 \\ln R}$ (Mardia & Jupp 2000) and the mode: in-phase "
                  f"within ±{MODE_WIDTH_DEG:g}° of 0, anti-phase within ±{MODE_WIDTH_DEG:g}° of 180°, otherwise "
                  f"neither (also neither when R < {MODE_LEVEL:g}: no preferred relative phase). The distribution "
                  "of |φ| is in 20° bins from 0 to 180° (the JSON has every bin)."),
        Table(header, rows, caption="Relative phase of each pair (a's phase minus b's)")
        if tabulate else
        Paragraph(f"{len(names)} people: the pairs are in the JSON (`pairs`, up to {PAIRS_UP_TO} people), not "
                  "tabulated here."),
        Table(header, g_rows, caption="Relative phase of each person against the group's cluster phase q(t)"),
    ]
    if figure is not None:
        blocks.append(Figure(figure, "Distribution of the relative phase |φ| in 20° bins: each pair (left) and "
                                     "each person against the cluster phase (right); the shade is the fraction "
                                     "of samples"))
    return blocks


def relative_phase_figure(rel: RelativePhases, names: tuple[str, ...]) -> Callable[[Path], None]:
    from hkbproof.report import figures

    def draw(stem: Path) -> None:
        pairs = rel.pairs(names)[:FIGURE_PAIRS_UP_TO]
        group = rel.group(names)
        with_pairs = bool(pairs) and pairs[0]["histogram"] is not None
        fig, axes = figures.new_subplots(1, 2 if with_pairs else 1, 9.0 if with_pairs else 5.0,
                                         max(2.5, 0.22 * max(len(pairs), len(group)) + 1.2))
        panels = [(axes[0], [f"{p['a']}–{p['b']}" for p in pairs], [p["histogram"] for p in pairs])] if with_pairs \
            else []
        panels.append((axes[-1], [g["person"] for g in group], [g["histogram"] for g in group]))
        for ax, labels, hists in panels:
            im = ax.imshow(np.array(hists), aspect="auto", cmap="Greys", vmin=0, vmax=1,
                           extent=(0, 180, len(labels) - 0.5, -0.5))
            ax.set_yticks(range(len(labels)), labels, fontsize=7)
            ax.set_xticks(EDGES_DEG[::3])
            ax.set_xlabel("|relative phase| (degrees)")
            ax.grid(False)
        axes[-1].set_title("against the cluster phase", fontsize=9)
        if with_pairs:
            axes[0].set_title("pairs", fontsize=9)
        fig.colorbar(im, ax=axes[-1], fraction=0.05, label="fraction of samples")
        figures.save(fig, stem)

    return draw
