"""The report of `hkbproof dyad`: the locked states of two coupled people with their Floquet
multipliers and, for identical nodes, the averaged relative-phase equation and its potential."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from hkbproof.dyad.locking import STARTS, DyadStates
from hkbproof.dyad.transition import Averaged
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table


def _mults(m: np.ndarray) -> str:
    return ", ".join(f"{abs(v):.4f}" for v in m[1:])


def dyad_document(states: DyadStates, avg: Averaged | None, figs: Mapping[str, str],
                  notes: Sequence[str] = ()) -> Document:
    net = states.network
    ids = [str(i) for i in net.node_ids]
    rows = tuple((f"{s.relative_phase_deg:.2f}", f"{s.period:.5g}", f"{2 * np.pi / s.period:.5g}",
                  _mults(s.multipliers), "**stable**" if s.stable else "unstable", f"{s.starts} of {STARTS}")
                 for s in states.locked)
    blocks: list[Block] = [
        *([Bullets(tuple(notes))] if notes else []),
        Paragraph(f"Two nodes, {ids[0]} and {ids[1]}, under {net.coupling.label} ({net.coupling.describe()}). From "
                  f"{STARTS} initial relative phases the dyad runs 100 periods, the orbit it approaches is refined by "
                  "Newton's method on the return to the section where node 1 crosses 0 downwards, and its Floquet "
                  "multipliers are the monodromy's eigenvalues; one is 1 (the orbit's own direction), the others are "
                  f"listed. Relative phase: 360 (t_2 - t_1)/T degrees (positive: {ids[0]} leads). Estimates "
                  "(floating-point integration)."),
        Heading("Locked states"),
        Table(("relative phase (°)", "period", "frequency (rad/s)", "other multipliers |μ|", "stability",
               "reached from"), rows) if rows else Paragraph("**No locked state** was found from any start."),
    ]
    if states.drifting or states.diverged:
        blocks.append(Paragraph(f"{states.drifting} start(s) drift (no orbit closes: no locking from there); "
                                f"{states.diverged} run(s) away (finite-time growth) or exhaust the work budget."))
    if avg is not None:
        stable = [name for name, ok in (("in-phase (0°)", avg.a + 4 * avg.b > 0),
                                        ("anti-phase (180°)", avg.antiphase_stable)) if ok]
        blocks += [Heading("The averaged relative-phase equation (HKB 1985)"), Paragraph(
            "For identical nodes and weak coupling, $\\dot\\phi = -a \\sin\\phi - 2b \\sin 2\\phi$ with "
            f"a = {avg.a:.4g}, b = {avg.b:.4g} (amplitude r = {avg.r:.4g}; other harmonics at most "
            f"{avg.rest:.2g}), b/a = "
            + (f"{avg.b / avg.a:.4g}" if avg.a else "∞")
            + f"; stable by it: {', '.join(stable) or 'neither'} (anti-phase needs b/a > 1/4 with a > 0).")]
        if "dyad_potential" in figs:
            blocks.append(Figure(figs["dyad_potential"], "The relative-phase potential V(φ) = −a cos φ − b cos 2φ"))
    return Document(title=f"hkbproof dyad: {net.name or 'two nodes'}", blocks=tuple(blocks))


def potential_figure(curves: Mapping[str, Averaged]) -> Callable[[Path], None]:
    """V(phi) of each labelled averaged equation, on one axis (scaled by its largest |V|)."""
    from hkbproof.report import figures

    def draw(stem: Path) -> None:
        fig, ax = figures.new_figure(6.5, 3.6)
        phi = np.linspace(-np.pi, np.pi, 721)
        for label, avg in curves.items():
            v = avg.potential(phi)
            ax.plot(np.degrees(phi), v / max(float(np.max(np.abs(v))), 1e-300), label=label)
        ax.set_xlabel("relative phase φ (degrees)")
        ax.set_ylabel("V(φ) / max |V|")
        ax.set_xticks([-180, -90, 0, 90, 180])
        ax.legend(fontsize=8)
        figures.save(fig, stem)

    return draw
