"""What every subcommand shares: the output options, argument parsers for common values,
and `emit`, which renders a command's result to stdout and, with --out, to a folder."""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hkbproof.errors import InputError, finite_number
from hkbproof.io import check_writable_dir
from hkbproof.report import FORMATS, Document, publish, render


@dataclasses.dataclass(frozen=True)
class CommandOutput:
    """A command's result, ready to render.

    `build(figures)` makes the Document given {figure name: path relative to the report};
    `figures` maps a figure name to a function that writes it (PNG and PDF) at a path stem;
    `certified` is None for commands that certify nothing, else whether they did, and
    `status` the result's status (`hkbproof.status`)."""

    stem: str
    data: dict[str, Any]
    build: Callable[[Mapping[str, str]], Document]
    figures: Mapping[str, Callable[[Path], None]] = dataclasses.field(default_factory=dict)
    certified: bool | None = None
    status: str | None = None


def add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", choices=FORMATS, default="md", help="what to print on stdout (default: md)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write the report in every format plus figures into DIR")
    p.add_argument("--require-certificate", action="store_true",
                   help="exit 1 unless the result's status is proven or conditional (for scripts)")


def emit(output: CommandOutput, args: argparse.Namespace) -> int:
    """Print the report in --format; with --out write all formats and the figures."""
    out_dir: Path | None = args.out
    if out_dir is None:
        doc = output.build({})
    else:
        check_writable_dir(out_dir)
        doc = publish(output.build, output.data, output.figures, out_dir, output.stem)
    sys.stdout.write(render(doc, output.data, args.format))
    if getattr(args, "require_certificate", False) and output.certified is not True:
        what = "this command certifies nothing" if output.certified is None else f"status {output.status}"
        sys.stderr.write(f"hkbproof {args.command}: no certificate ({what}); --require-certificate exits 1\n")
        return 1
    return 0


def box_mode(text: str) -> str | tuple[float, float]:
    """--bounds / --zmax: auto, proven, simulated (`boxes.MODES`) or two positive numbers."""
    from hkbproof.bounds.boxes import MODES

    return text if text in MODES else positive_pair(text)


def _number(text: str, **kind: bool) -> float:
    """A command-line number through the one check every number passes (`errors.finite_number`)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text[:40]!r}") from None
    try:
        return finite_number(value, "value", **kind)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None


def finite_float(text: str) -> float:
    return _number(text)


def nonneg_float(text: str) -> float:
    return _number(text, nonneg=True)


def positive_float(text: str) -> float:
    return _number(text, positive=True)


def positive_pair(text: str) -> tuple[float, float]:
    """'A,B' -> (A, B), both positive, finite and within the accepted magnitude (argparse type)."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'A,B', got {text[:40]!r}")
    a, b = (_number(p, positive=True) for p in parts)
    return a, b


# Core errors name a parameter as the Python API spells it, in backticks (`resample_hz` = HZ);
# the command line says the flag instead (--resample HZ).  Parameters without an entry keep
# their API name.
FLAGS = {"coupling": "--coupling", "window": "--sg-window", "folds": "--folds", "band": "--band",
         "max_gap": "--max-gap", "step_tolerance": "--step-tolerance", "resample_hz": "--resample",
         "time_unit": "--time-unit", "time_column": "--time-column", "executor": "--executor",
         "workers": "--workers", "scheduler": "--scheduler", "only": "--only", "bounds": "--bounds"}


def in_cli_words(message: str) -> str:
    """`name` = value -> --flag value and `name` -> --flag, for the parameters in FLAGS."""
    def flag(m: re.Match[str]) -> str:
        name = m.group(1)
        return FLAGS[name] + (" " if m.group(2) else "") if name in FLAGS else m.group(0)

    return re.sub(r"`(\w+)`( = )?", flag, message)
