"""What every subcommand shares: the output options, argument parsers for common values,
and `emit`, which renders a command's result to stdout and, with --out, to a folder."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..report import FORMATS, Document, publish, render


@dataclasses.dataclass(frozen=True)
class CommandOutput:
    """A command's result, ready to render.

    `build(figures)` makes the Document given {figure name: path relative to the report};
    `figures` maps a figure name to a function that writes it (PNG and PDF) at a path stem;
    `certified` is None for commands that certify nothing, else whether they did."""

    stem: str
    data: dict[str, Any]
    build: Callable[[Mapping[str, str]], Document]
    figures: Mapping[str, Callable[[Path], None]] = dataclasses.field(default_factory=dict)
    certified: bool | None = None


def add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=FORMATS, default="md", help="what to print on stdout (default: md)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write the report in every format plus figures into DIR")
    p.add_argument("--require-certificate", action="store_true",
                   help="exit 1 when the run certifies nothing (for scripts)")


def emit(output: CommandOutput, args: argparse.Namespace) -> int:
    """Print the report in --format; with --out write all formats and the figures."""
    out_dir: Path | None = args.out
    if out_dir is None:
        doc = output.build({})
    else:
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError(f"--out {out_dir}: exists and is not a folder")
        doc = publish(output.build, output.data, output.figures, out_dir, output.stem)
    sys.stdout.write(render(doc, output.data, args.format))
    if getattr(args, "require_certificate", False) and output.certified is False:
        return 1
    return 0


def float_pair(text: str) -> tuple[float, float]:
    """'A,B' -> (A, B), both finite and non-negative (argparse type)."""
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}") from None
    if len(vals) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text!r}")
    if not all(v == v and abs(v) != float("inf") and v >= 0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected two finite non-negative numbers, got {text!r}")
    return vals[0], vals[1]


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if v != v or abs(v) == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v
