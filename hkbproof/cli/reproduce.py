"""`hkbproof reproduce`: regenerate every table and figure of the paper with ours beside it.

Writes README.md (the reproduction report: every verdict, then each recipe in full),
reproduction.tex and reproduction.json, simulation.md (the 6-node simulation tables), and
figures/ (PNG and PDF)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from hkbproof.report import render, write_atomic
from hkbproof.report.document import Document

SIMULATION_SECTIONS = ("rhoKcomp", "dyadSynch", "syncLev6", "node5_scan")

INTRO = (
    "Alderisio, Bardy and di Bernardo, *Entrainment and synchronization in heterogeneous networks of "
    "Haken-Kelso-Bunz (HKB) oscillators*, reproduced by `hkbproof reproduce`{quick}. For every table, figure and "
    "stated number: what the paper says, what we get, and a verdict. Simulations: DOP853 (rtol 1e-10), output "
    "every 0.01 s, T = 200 s; phases from the Hilbert transform of mean-removed positions over the whole record."
)


def run(args: argparse.Namespace) -> int:
    from hkbproof import reproduce  # sympy, cvxpy (the SOS programs) and numba load only when this command runs

    out: Path = args.out or Path("reports-quick" if args.quick else "reports")
    out.mkdir(parents=True, exist_ok=True)
    ctx = reproduce.Context(out_dir=out, quick=args.quick)
    start = time.perf_counter()
    sections = reproduce.run(ctx, args.only)
    wall = time.perf_counter() - start
    intro = INTRO.format(quick=" --quick (coarser grids, 4 runs per scale on the threshold ladders, no sum-of-squares "
                               "energy proof of the HKB boxes)" if args.quick else "")
    doc = reproduce.reproduction_document("Reproduction of Alderisio, Bardy & di Bernardo", intro, sections)
    data = {"quick": args.quick, "wall_time_s": wall, "sections": [s.to_dict() for s in sections]}
    written = [write_atomic_report(out / "README.md", doc, data)]
    for ext in ("tex", "json"):
        write_atomic(out / f"reproduction.{ext}", render(doc, data, ext))
        written.append(out / f"reproduction.{ext}")
    chosen = [s for s in sections if s.name in SIMULATION_SECTIONS]
    if chosen:
        sim = reproduce.reproduction_document("Simulations of the 6-node network (Tables rhoKcomp, dyadSynch)",
                                              intro, chosen)
        written.append(write_atomic_report(out / "simulation.md", sim, data))
    figs = [out / "figures" / f for s in sections for f in s.figures]
    data["artefacts"] = ([str(p) for p in written] + [str(p) for f in figs for p in (f, f.with_suffix(".pdf"))]
                         + [str(out / f) for s in sections for f in s.files])
    if args.format == "json":
        sys.stdout.write(render(doc, data, "json"))
    else:
        sys.stdout.write(f"wrote {len(data['artefacts'])} files into {out}/ in {wall:.0f} s; "
                         f"the report is {out / 'README.md'}\n")
    return 0


def write_atomic_report(path: Path, doc: Document, data: dict[str, object]) -> Path:
    write_atomic(path, render(doc, data, "md"))
    return path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("reproduce", help="regenerate the paper's tables and figures", description=__doc__)
    p.add_argument("--quick", action="store_true",
                   help="coarser grids, fewer runs, no SOS energy proof of the HKB boxes (about 2 minutes on 2 cores, "
                        "3 on the first run, which compiles the sweep kernels; the full run about 13)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these recipes")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: reports/, or reports-quick/ with --quick)")
    p.add_argument("--format", choices=("md", "json"), default="md",
                   help="json: print every artefact written as one JSON object")
    p.set_defaults(run=run)
