"""Report prose reaches LaTeX intact: every non-ASCII character the package writes has a LaTeX
spelling (pdflatex cannot typeset it raw, and the escaper would print '?')."""

from __future__ import annotations

from pathlib import Path

import hkbproof
from hkbproof.report.latex import escape

SOURCES = Path(hkbproof.__file__).parent


def test_every_character_in_the_sources_has_a_latex_spelling() -> None:
    chars = {ch for p in SOURCES.rglob("*.py") for ch in p.read_text(encoding="utf-8") if ord(ch) > 127}
    unmapped = sorted(ch for ch in chars if "?" in escape(f"x{ch}"))
    assert not unmapped, f"no LaTeX spelling for {unmapped}"


def test_the_bar_and_the_greek_capitals() -> None:
    assert escape("c̄ = 0.95") == r"$\bar{c}$ = 0.95"
    assert escape("Λ(K) < 0, Dörfler") == r"$\Lambda$(K) < 0, D\"{o}rfler"
    assert escape("a ? b") == "a ? b"
