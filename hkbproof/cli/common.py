"""What every subcommand shares: the output options, argument parsers for common values, the
network, coupling, metric and recording options and their resolution, and `emit`, which renders
a command's result to stdout and, with --out, to a folder."""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hkbproof import paper
from hkbproof.data.c3d import AXES
from hkbproof.data.preprocess import Preprocessing, preprocess
from hkbproof.data.recordings import TIME_UNITS, Recording, read_recording
from hkbproof.data.timegrid import MAX_GAP, STEP_TOLERANCE
from hkbproof.errors import InputError, current_notes, finite_number
from hkbproof.io import check_writable_dir, load_network_and_defaults, write_atomic
from hkbproof.model.couplings import COUPLING_KINDS, COUPLINGS, Coupling, coupling_from_dict
from hkbproof.model.network import Entrainment, Network
from hkbproof.report import FORMATS, Document, publish, render
from hkbproof.report.document import Bullets, Heading, Paragraph
from hkbproof.simulation.experiment import PHASE_SOURCES, MetricSettings
from hkbproof.simulation.metrics import CENTERS


@dataclasses.dataclass(frozen=True)
class CommandOutput:
    """A command's result, ready to render.

    `build(figures)` makes the Document given {figure name: path relative to the report};
    `figures` maps a figure name to a function that writes it (PNG and PDF) at a path stem;
    `files` maps a file name to its text, written beside the report with --out (e.g. a CSV);
    `certified` is None for commands that certify nothing, else whether they did, and
    `status` the result's status (`hkbproof.status`)."""

    stem: str
    data: dict[str, Any]
    build: Callable[[Mapping[str, str]], Document]
    figures: Mapping[str, Callable[[Path], None]] = dataclasses.field(default_factory=dict)
    files: Mapping[str, str] = dataclasses.field(default_factory=dict)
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
    notes = current_notes()
    if notes:  # the solvers' warnings, as notes of the result (`errors.solver_warnings`)
        output = dataclasses.replace(output, data={**output.data, "solver_notes": notes},
                                     build=_with_notes(output.build, notes))
    if out_dir is None:
        doc = output.build({})
    else:
        check_writable_dir(out_dir)
        doc = publish(output.build, output.data, output.figures, out_dir, output.stem)
        for name, text in output.files.items():
            write_atomic(out_dir / name, text)
    sys.stdout.write(render(doc, output.data, args.format))
    if getattr(args, "require_certificate", False) and output.certified is not True:
        what = "this command certifies nothing" if output.certified is None else f"status {output.status}"
        sys.stderr.write(f"hkbproof {args.command}: no certificate ({what}); --require-certificate exits 1\n")
        return 1
    return 0


def _with_notes(build: Callable[[Mapping[str, str]], Document],
                notes: list[str]) -> Callable[[Mapping[str, str]], Document]:
    def with_notes(figures: Mapping[str, str]) -> Document:
        doc = build(figures)
        return dataclasses.replace(doc, blocks=(*doc.blocks, Heading("Solver notes"), Paragraph(
            "Warnings the numerical solvers gave on the way. No claim rests on them: a solver's answer is a "
            "candidate that the status check and the independent re-check accept or reject."), Bullets(tuple(notes))))
    return with_notes


def box_mode(text: str) -> str | tuple[float, float]:
    """--bounds / --zmax: auto, proven, simulated (`bounds.boxes.MODES`) or two positive numbers."""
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


# every strength any coupling has, as a command-line option
STRENGTH_OPTIONS = tuple(dict.fromkeys(name for cls in COUPLINGS.values() for name in cls.parameters))


def add_coupling_options(p: argparse.ArgumentParser) -> None:
    """The coupling and entrainment options every command that analyses a network shares."""
    defaults = "; ".join(paper.default_coupling(k).describe() for k in COUPLING_KINDS if k != "nc")
    p.add_argument("--coupling", choices=COUPLING_KINDS,
                   help="coupling kind (default: the network's own); a kind without strengths takes the paper's "
                        f"({paper.table('rhoKcomp')}: {defaults})")
    for name in STRENGTH_OPTIONS:
        owners = [cls for cls in COUPLINGS.values() if name in cls.parameters]
        p.add_argument(f"--{name}", type=nonneg_float if all(name in cls.nonneg for cls in owners) else finite_float,
                       help=f"strength {name} of the {' and '.join(cls.short for cls in owners)} coupling")
    p.add_argument("--entrain-amplitude", type=nonneg_float, metavar="A", help="entrainment amplitude A_zeta")
    p.add_argument("--entrain-frequency", type=positive_float, metavar="W", help="entrainment frequency omega_zeta")


def add_network_options(p: argparse.ArgumentParser) -> None:
    """The network, its coupling and entrainment, and the integration options of `simulate`."""
    p.add_argument("network", metavar="NETWORK", help="graph.json path or preset (paper-6, paper-5)")
    add_coupling_options(p)
    p.add_argument("--T", type=positive_float, help="duration in s (default: the network's, else 200)")
    p.add_argument("--dt", type=positive_float, default=0.01, help="output step in s (default 0.01)")
    p.add_argument("--rtol", type=positive_float, default=1e-10, help="DOP853 relative tolerance")
    p.add_argument("--atol", type=positive_float, default=1e-12, help="DOP853 absolute tolerance")


def resolve_coupling(args: argparse.Namespace, current: Coupling) -> tuple[Coupling, str | None]:
    """The coupling the options ask for: --coupling picks the kind (paper strengths by
    default), --c/--c1/--c2/--a/--b override strengths of that kind; and a note for the
    report when strengths were taken from the paper rather than given."""
    given = {k: getattr(args, k) for k in STRENGTH_OPTIONS if getattr(args, k) is not None}
    kind = args.coupling or current.kind
    implied = None
    if args.coupling is None and current.kind == "nc" and given:
        # a file that names no coupling, strengths on the command line: the first kind that has them all
        # (--c alone: fsc, the paper's corollary)
        implied = next((k for k in ("fsc", "psc", "hkb") if set(given) <= set(COUPLINGS[k].parameters)), None)
        kind = implied or kind
    from_paper = kind != current.kind
    base = (paper.default_coupling(kind) if from_paper else current).strengths()
    unused = set(given) - set(COUPLINGS[kind].parameters)
    if unused:
        raise InputError(f"--{sorted(unused)[0]}: not a parameter of coupling {kind!r}")
    defaulted = [k for k in COUPLINGS[kind].parameters if k not in given] if from_paper else []
    note = (f"--coupling {kind} without " + ", ".join(f"--{k}" for k in defaulted) + ": "
            + ", ".join(f"{k} = {base[k]:g}" for k in defaulted) + f" taken from the paper ({paper.table('rhoKcomp')})"
            if defaulted else None)
    if implied is not None:
        flags = " ".join(f"--{k} {v:g}" for k, v in given.items())
        note = (f"the network names no coupling: {flags} taken as {COUPLINGS[kind].short} ({kind})"
                + (f"; {note}" if note else ""))
    return coupling_from_dict({"kind": kind, **base, **given}), note


@dataclasses.dataclass(frozen=True, kw_only=True)
class ResolvedNetwork:
    """The network the options ask for, its duration T, and the notes for the report (which
    strengths were taken from the paper rather than given)."""

    network: Network
    T: float
    notes: tuple[str, ...]


def resolve_network(args: argparse.Namespace) -> ResolvedNetwork:
    """The network of NETWORK with the requested coupling and entrainment, and its duration."""
    net, defaults = load_network_and_defaults(args.network)
    coupling, note = resolve_coupling(args, net.coupling)
    net = net.replace(coupling=coupling)
    amp, freq = args.entrain_amplitude, args.entrain_frequency
    if (amp is None) != (freq is None):
        raise InputError("--entrain-amplitude and --entrain-frequency go together")
    if amp is not None:
        net = net.replace(entrainment=Entrainment(amplitude=amp, frequency=freq))
    T = args.T if getattr(args, "T", None) is not None else float(defaults.get("T", 200.0))
    return ResolvedNetwork(network=net, T=T, notes=(note,) if note else ())


def add_metric_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--discard", type=nonneg_float, default=0.0, metavar="T0",
                   help="drop the first T0 seconds after the Hilbert transform (default 0)")
    p.add_argument("--phase", choices=PHASE_SOURCES, default="position",
                   help="phases of the positions (default, as the paper) or of the velocities")
    add_center_option(p)
    p.add_argument("--window", type=nonneg_float, default=0.0, metavar="S",
                   help="also rho_g(t) with mean relative phases over a sliding window of S seconds, and with --out "
                        "a tidy CSV of rho_g, rho_k and each pair's relative phase in consecutive windows of S "
                        "seconds (default 0: only the paper's whole-record values)")
    p.add_argument("--surrogates", type=int, default=0, metavar="K",
                   help="K surrogates of each kind (circular shifts, phase randomisation) for the chance level "
                        "and p-values of rho_g and rho_k (default 0: none)")
    p.add_argument("--level", type=positive_float, default=0.05,
                   help="significance level for the surrogate tests (default 0.05)")
    p.add_argument("--seed", type=int, default=0, help="seed for the surrogates")


def add_center_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--center", choices=CENTERS, default="mean",
                   help="what is removed from each signal before its Hilbert transform: its mean (default, as the "
                        "paper), its least-squares line, or nothing (as multiSyncPy)")


def metric_settings(args: argparse.Namespace) -> MetricSettings:
    """The MetricSettings the options of `add_metric_options` ask for."""
    return MetricSettings(discard=args.discard, n_surrogates=args.surrogates, seed=args.seed, phase=args.phase,
                          window=args.window, level=args.level, center=args.center)


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """How a recording is read and prepared (shared by `metrics` and `fit`)."""
    p.add_argument("data", metavar="DATA.csv",
                   help="CSV: a time column then one position column per person, or long person,time,position; "
                        "or a C3D motion-capture file (one marker per person)")
    p.add_argument("--markers", type=marker_names, metavar="NAME,...",
                   help="C3D: the marker of each person (default: every marker of the file)")
    p.add_argument("--axis", choices=AXES, help="C3D: the movement direction, a coordinate or pc1 (default: pc1, "
                                                 "the first principal component of each marker's path)")
    p.add_argument("--time-column", metavar="NAME", help="the time column of a wide file (default: the first)")
    p.add_argument("--time-unit", choices=tuple(TIME_UNITS), default="s", help="unit of the times (default s)")
    p.add_argument("--units", default="", help="unit of the positions, for the reports (e.g. deg, m)")
    p.add_argument("--resample", type=positive_float, metavar="HZ",
                   help="resample onto a uniform grid at HZ by a cubic spline (needed for jittered or irregular "
                        "times)")
    p.add_argument("--step-tolerance", type=positive_float, default=STEP_TOLERANCE, metavar="REL",
                   help="the largest distance of a time stamp from the uniform grid fitted to the stamps, in steps "
                        f"(default {STEP_TOLERANCE:g}: jittered stamps of a fixed-rate device are dejittered)")
    p.add_argument("--max-gap", type=positive_float, default=MAX_GAP, metavar="S",
                   help=f"refuse gaps: steps longer than S seconds and than twice the median step (default "
                        f"{MAX_GAP:g})")
    p.add_argument("--detrend", action="store_true", help="remove a linear trend from each position (default: off, "
                                                          "the paper removes only the mean)")
    p.add_argument("--drop-dead", action="store_true",
                   help="drop a dead sensor (a column that varies less than the others' noise floor) with a note, "
                        "instead of refusing the file")
    p.add_argument("--band", type=positive_pair, metavar="LO,HI",
                   help="zero-phase Butterworth band-pass LO-HI Hz (default: none; the report suggests a band)")


def load_recording(args: argparse.Namespace) -> Recording:
    """The recording of DATA: a CSV file, or a C3D file (one marker per person, --markers, --axis)."""
    common = {"units": args.units, "resample_hz": args.resample, "step_tolerance": args.step_tolerance,
              "max_gap": args.max_gap, "drop_dead": args.drop_dead}
    if Path(args.data).suffix.lower() == ".c3d":
        from hkbproof.data.c3d import read_c3d

        if args.time_column is not None or args.time_unit != "s":
            raise InputError("--time-column and --time-unit are for CSV files; a C3D file states its frame rate")
        rec = read_c3d(args.data, markers=args.markers, axis=args.axis or "pc1", **common)
    else:
        if args.markers is not None or args.axis is not None:
            raise InputError("--markers and --axis are for C3D files (motion capture); a CSV column is a person")
        rec = read_recording(args.data, time_column=args.time_column, time_unit=args.time_unit, **common)
    return preprocess(rec, Preprocessing(detrend=args.detrend, band=args.band))


def marker_names(text: str) -> tuple[str, ...]:
    """argparse type: NAME,NAME,... (one marker per person)."""
    names = tuple(n.strip() for n in text.split(","))
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected marker names separated by commas, got {text!r}")
    return names


# Core errors name a parameter as the Python API spells it, in backticks (`resample_hz` = HZ);
# the command line says the flag instead (--resample HZ).  Parameters without an entry keep
# their API name.
FLAGS = {"coupling": "--coupling", "window": "--sg-window", "folds": "--folds", "band": "--band",
         "max_gap": "--max-gap", "step_tolerance": "--step-tolerance", "resample_hz": "--resample",
         "time_unit": "--time-unit", "time_column": "--time-column", "drop_dead": "--drop-dead",
         "executor": "--executor", "workers": "--workers", "scheduler": "--scheduler", "only": "--only",
         "bounds": "--bounds", "markers": "--markers", "axis": "--axis"}


def in_cli_words(message: str) -> str:
    """`name` = value -> --flag value and `name` -> --flag, for the parameters in FLAGS."""
    def flag(m: re.Match[str]) -> str:
        name = m.group(1)
        return FLAGS[name] + (" " if m.group(2) else "") if name in FLAGS else m.group(0)

    return re.sub(r"`(\w+)`( = )?", flag, message)


def members_count(text: str) -> int:
    """argparse type: a number of runs per scale (1 to 4096)."""
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of runs, got {text!r}") from None
    if not 1 <= k <= 4096:
        raise argparse.ArgumentTypeError(f"expected 1 to 4096 runs per scale, got {k}")
    return k
