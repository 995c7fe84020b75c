"""A small document model that every command fills and every renderer reads.

Text fields may hold inline maths between single dollars ($\\lambda_2$) and **bold**;
`Equation` holds display maths (LaTeX source, e.g. from `sympy.latex`).  Markdown (GitHub
renders $...$) and LaTeX are produced from the same blocks, so the two reports never
disagree.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hkbproof.status import Status


@dataclasses.dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclasses.dataclass(frozen=True)
class Paragraph:
    text: str


@dataclasses.dataclass(frozen=True)
class Bullets:
    items: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class Equation:
    latex: str


@dataclasses.dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.header):
                raise ValueError(f"table row {row!r} has {len(row)} cells, header has {len(self.header)}")


@dataclasses.dataclass(frozen=True)
class Figure:
    """`path` is relative to the report's folder; the LaTeX report uses the PDF twin
    when one exists beside the PNG."""

    path: str
    caption: str


@dataclasses.dataclass(frozen=True)
class Code:
    text: str


Block = Heading | Paragraph | Bullets | Equation | Table | Figure | Code


@dataclasses.dataclass(frozen=True)
class Document:
    title: str
    blocks: tuple[Block, ...]


def fmt(x: float | None, digits: int = 4) -> str:
    """A number for a report cell: `digits` significant figures, '-' for None."""
    if x is None:
        return "–"
    if x != x:  # NaN
        return "NaN"
    return f"{x:.{digits}g}"


def status_blocks(status: Status, reason: str | None, what: str = "Certificate") -> list[Block]:
    """The one way every report states how strong its result is (see `hkbproof.status`)."""
    from hkbproof.status import MEANING, is_certified

    text = (f"**Status: {status}** ({MEANING[status]}; certified: {'yes' if is_certified(status) else 'no'})."
            + (f" {reason}" if reason else ""))
    return [Heading(what), Paragraph(text)]


def cited(doc: Document) -> Document:
    """The document with every citation of the paper by LaTeX label in the published numbering
    ("eq. QUADthMinc" -> "eq. (37) [QUADthMinc]", see `paper.cite`): both renderers show it so."""
    from hkbproof.paper import cite

    def block(b: Block) -> Block:
        if isinstance(b, (Heading, Paragraph)):
            return dataclasses.replace(b, text=cite(b.text))
        if isinstance(b, Bullets):
            return Bullets(tuple(cite(t) for t in b.items))
        if isinstance(b, Table):
            return Table(tuple(cite(h) for h in b.header), tuple(tuple(cite(c) for c in r) for r in b.rows),
                         cite(b.caption))
        if isinstance(b, Figure):
            return Figure(b.path, cite(b.caption))
        return b

    return Document(title=cite(doc.title), blocks=tuple(block(b) for b in doc.blocks))
