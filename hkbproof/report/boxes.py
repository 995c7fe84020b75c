"""The report section on the box of states a certificate assumes (`bounds.boxes.BoxChoice`), shared by
the QUAD and contraction reports: where the box comes from, the proven box beside the sup of
the run from x0, and whether x0 lies in the proven set."""

from __future__ import annotations

from hkbproof.bounds.boxes import BoxChoice
from hkbproof.report.document import Block, Heading, Paragraph, Table, fmt

SOURCE_TEXT = {
    "proven": "proven: the conclusion holds for every initial condition in the proven forward-invariant set",
    "given": "given by the user: the conclusion is conditional on it",
    "estimated": "read off one simulation from x0: an estimate, not a proof",
}


def box_blocks(choice: BoxChoice | None, names: tuple[str, str] = ("p_M", "v_M")) -> list[Block]:
    """Heading, a table (box, source, simulated sup, tightness, x0 inside) and, when `auto` fell
    back to the simulation, why no proven box was used."""
    if choice is None:
        return []
    p, v = names
    box, sim = choice.box, choice.simulated
    rows = [(f"box (${p}$, ${v}$)", f"{box.x1_max:.5g}, {box.x2_max:.5g}"),
            ("source", SOURCE_TEXT[choice.source])]
    if choice.proof is not None:
        rows += [("method", f"{choice.proof.method} (`hkbproof bounds` gives the sets and their checks)"),
                 ("$x_0$ in the proven set", "yes" if choice.x0_inside else "**no**")]
    if sim is not None:
        rows.append(("sup of the run from $x_0$ (max $|x_{i1}|$, max $|x_{i2}|$)", f"{sim[0]:.5g}, {sim[1]:.5g}"))
        if choice.source != "estimated":
            ratio = (box.x1_max / max(sim[0], 1e-300), box.x2_max / max(sim[1], 1e-300))
            rows.append(("box / simulated sup", f"{fmt(ratio[0], 3)}, {fmt(ratio[1], 3)}"))
    blocks: list[Block] = [Heading("The box of states"), Table(("quantity", "value"), tuple(rows))]
    if choice.proof_failed:
        blocks.append(Paragraph(f"No proven box was used: {choice.proof_failed}."))
    return blocks
