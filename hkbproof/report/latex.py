"""LaTeX renderer: a stand-alone article that compiles with pdflatex (amsmath, graphicx)."""

from __future__ import annotations

import re
from pathlib import PurePosixPath

from hkbproof.report.document import Bullets, Code, Document, Equation, Figure, Heading, Paragraph, Table, cited

# Unicode that reports use in prose, mapped to LaTeX (pdflatex cannot typeset it raw).
_UNICODE = {
    "α": r"$\alpha$", "β": r"$\beta$", "γ": r"$\gamma$", "ω": r"$\omega$", "λ": r"$\lambda$",
    "ε": r"$\varepsilon$", "η": r"$\eta$", "ρ": r"$\rho$", "θ": r"$\theta$", "φ": r"$\phi$",
    "ζ": r"$\zeta$", "μ": r"$\mu$", "σ": r"$\sigma$", "Γ": r"$\Gamma$", "Δ": r"$\Delta$", "τ": r"$\tau$",
    "°": r"$^\circ$", "Λ": r"$\Lambda$", "Ω": r"$\Omega$", "δ": r"$\delta$", "ö": r'\"{o}',
    "⊇": r"$\supseteq$", "∓": r"$\mp$",
    "≤": r"$\le$", "≥": r"$\ge$", "≈": r"$\approx$", "≠": r"$\ne$", "×": r"$\times$",
    "→": r"$\to$", "⪰": r"$\succeq$", "⪯": r"$\preceq$", "≻": r"$\succ$", "≺": r"$\prec$",
    "∞": r"$\infty$", "±": r"$\pm$", "·": r"$\cdot$", "−": "-", "–": "--", "—": "---",
    "…": r"\dots{}", "‖": r"$\|$", "√": r"$\surd$", "∈": r"$\in$", "⇒": r"$\Rightarrow$",
    "“": "``", "”": "''", "’": "'", "′": "'", "‘": "`", "²": r"$^2$", "✓": "yes", "✗": "no",
    "ᵀ": r"$^{\mathsf{T}}$",
    "~": r"\textasciitilde{}",
}
_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "#": r"\#", "_": r"\_",
            "{": r"\{", "}": r"\}", "^": r"\textasciicircum{}", "$": r"\$"}


def _escape_plain(text: str) -> str:
    out: list[str] = []
    for ch in text:
        if ch == "\u0304" and out and out[-1].isalpha():  # combining macron: c̄
            out[-1] = rf"$\bar{{{out[-1]}}}$"
        elif ch in _SPECIAL:
            out.append(_SPECIAL[ch])
        elif ch in _UNICODE:
            out.append(_UNICODE[ch])
        elif ord(ch) > 127:
            out.append("?")
        else:
            out.append(ch)
    s = "".join(out)
    s = re.sub(r"\*\*(.+?)\*\*", r"\\textbf{\1}", s)
    return re.sub(r"`([^`]+)`", r"\\texttt{\1}", s)


def escape(text: str) -> str:
    """Escape prose for LaTeX, keeping $...$ maths segments verbatim."""
    parts = re.split(r"(\$[^$]+\$)", text)
    return "".join(p if p.startswith("$") and p.endswith("$") and len(p) > 1 else _escape_plain(p) for p in parts)


def _figure_path(path: str) -> str:
    p = PurePosixPath(path)
    return str(p.with_suffix(".pdf")) if p.suffix == ".png" else path


_SECTION = {1: "section", 2: "section", 3: "subsection", 4: "subsubsection"}


def _columns(table: Table) -> str:
    """Plain 'l' columns for short cells; wrapped p-columns sharing the text width (in
    proportion to their longest cell) when the table would not fit on the page."""
    widths = [max(len(str(c)) for c in col) for col in zip(table.header, *table.rows, strict=True)]
    if sum(widths) <= 90:
        return "l" * len(widths)
    capped = [min(max(w, 6), 60) for w in widths]
    total = sum(capped)
    usable = 0.97 - 0.02 * len(widths)  # leave room for the column separators
    return "".join(rf">{{\raggedright\arraybackslash}}p{{{usable * w / total:.3f}\textwidth}}" for w in capped)


def render(doc: Document, *, pdf_figures: bool = True) -> str:
    doc = cited(doc)
    out = [
        r"\documentclass[11pt,a4paper]{article}",
        r"\usepackage[utf8]{inputenc}",
        r"\usepackage[T1]{fontenc}",
        r"\usepackage{amsmath,amssymb,graphicx,longtable,array}",
        r"\usepackage[margin=2.2cm]{geometry}",
        r"\setlength{\parindent}{0pt}\setlength{\parskip}{0.5em}",
        r"\begin{document}",
        rf"\title{{{escape(doc.title)}}}",
        r"\date{}",
        r"\maketitle",
    ]
    for b in doc.blocks:
        if isinstance(b, Heading):
            out.append(rf"\{_SECTION.get(b.level, 'paragraph')}*{{{escape(b.text)}}}")
        elif isinstance(b, Paragraph):
            out += [escape(b.text), ""]
        elif isinstance(b, Bullets):
            out += [r"\begin{itemize}"] + [rf"\item {escape(i)}" for i in b.items] + [r"\end{itemize}"]
        elif isinstance(b, Equation):
            out += [r"\begin{equation*}", b.latex, r"\end{equation*}"]
        elif isinstance(b, Table):
            if b.caption:
                out.append(rf"\textit{{{escape(b.caption)}}}")
            out += [rf"\begin{{longtable}}{{{_columns(b)}}}", r"\hline",
                    " & ".join(escape(h) for h in b.header) + r" \\", r"\hline", r"\endhead"]
            out += [" & ".join(escape(c) for c in row) + r" \\" for row in b.rows]
            out += [r"\hline", r"\end{longtable}"]
        elif isinstance(b, Figure):
            path = _figure_path(b.path) if pdf_figures else b.path
            out += [r"\begin{figure}[ht]\centering",
                    rf"\includegraphics[width=0.8\textwidth]{{{path}}}",
                    rf"\par\small {escape(b.caption)}",
                    r"\end{figure}"]
        elif isinstance(b, Code):
            out += [r"\begin{verbatim}", b.text.rstrip("\n"), r"\end{verbatim}"]
        else:  # pragma: no cover
            raise TypeError(f"unknown block {b!r}")
    out.append(r"\end{document}")
    return "\n".join(out) + "\n"
