"""Renderers over one document model: Markdown, LaTeX, JSON, plus report writing (atomic, through `io.write_atomic`).

Every command builds a `Document` (see `document.py`) and a JSON-ready dict from its result;
`render` turns them into the requested format and `write_report` puts all three formats in a
folder without ever leaving a half-written file behind.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hkbproof.io import write_atomic
from hkbproof.report import latex, markdown
from hkbproof.report.document import Bullets, Code, Document, Equation, Figure, Heading, Paragraph, Table, fmt

FORMATS = ("md", "json", "tex")

__all__ = [
    "FORMATS", "Bullets", "Code", "Document", "Equation", "Figure", "Heading", "Paragraph",
    "Table", "fmt", "publish", "render", "to_json", "write_atomic", "write_report",
]


def _json_safe(obj: Any) -> Any:
    """Strict JSON: numpy scalars and arrays become Python values, NaN/inf become None."""
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        return _json_safe(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def to_json(data: dict[str, Any]) -> str:
    return json.dumps(_json_safe(data), indent=2, allow_nan=False) + "\n"


def render(doc: Document, data: dict[str, Any], fmt_name: str) -> str:
    """The report in one format: 'md', 'tex' or 'json' (the JSON comes from `data`)."""
    if fmt_name == "md":
        return markdown.render(doc)
    if fmt_name == "tex":
        return latex.render(doc)
    if fmt_name == "json":
        return to_json(data)
    raise ValueError(f"unknown format {fmt_name!r}")


def publish(build: Callable[[Mapping[str, str]], Document], data: dict[str, Any],
            figures: Mapping[str, Callable[[Path], None]], out_dir: Path, stem: str) -> Document:
    """Draw every figure into out_dir (name.png and name.pdf), build the document that shows
    them, and write it in every format: what `--out DIR` does for every command."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, draw in figures.items():
        draw(out_dir / name)
        paths[name] = f"{name}.png"
    doc = build(paths)
    write_report(doc, data, out_dir, stem)
    return doc


def write_report(doc: Document, data: dict[str, Any], out_dir: Path, stem: str) -> list[Path]:
    """Write stem.md, stem.tex and stem.json into out_dir atomically; return the paths."""
    paths = []
    for ext in FORMATS:
        p = out_dir / f"{stem}.{ext}"
        write_atomic(p, render(doc, data, ext))
        paths.append(p)
    return paths
