"""`hkbproof sweep SPEC.json`: run a parameter sweep (resumable), write its data, figure and report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hkbproof.cli.common import CommandOutput, add_output_options, emit
from hkbproof.errors import InputError
from hkbproof.report import FORMATS

# the sweep machinery (numba, matplotlib, dask) is imported in `run`, so that building the
# parser for other subcommands stays fast
EXECUTORS = ("serial", "processes", "dask")


def run(args: argparse.Namespace) -> int:
    if args.example:
        from hkbproof.report import to_json
        from hkbproof.sweep.spec import EXAMPLE_SPEC

        sys.stdout.write(to_json(EXAMPLE_SPEC))
        return 0
    if args.spec is None:
        raise InputError("give a SPEC.json (or --example to print one)")
    from hkbproof.report.sweep import sweep_document, sweep_figures
    from hkbproof.sweep.executors import run_sweep
    from hkbproof.sweep.spec import load_spec, plan_sweep

    plan = plan_sweep(load_spec(args.spec))
    if args.out is None:  # the data has to live somewhere: a folder named after the spec
        args.out = Path(f"{Path(args.spec).stem}-sweep")
    res = run_sweep(plan, args.out, executor=args.executor, scheduler=args.scheduler, workers=args.workers)
    figs = sweep_figures(res)
    data = res.to_dict()
    data["files"] = {
        "data": str(args.out / "sweep.npz"),
        "chunks": str(args.out / "chunks"),
        "reports": {ext: str(args.out / f"sweep.{ext}") for ext in FORMATS},
        "figures": {name: str(args.out / f"{name}.png") for name in figs},
    }
    data["timing"] = {"seconds": res.seconds, "per_cell_s": res.seconds / max(res.plan.n_cells, 1)}
    return emit(CommandOutput(stem="sweep", data=data, build=lambda f: sweep_document(res, f), figures=figs), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from hkbproof.sweep.spec import SPEC_FORMAT

    p = sub.add_parser("sweep", help="run a parameter sweep from a JSON spec (resumable)", description=__doc__,
                       epilog=SPEC_FORMAT, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", metavar="SPEC.json", nargs="?", help="the sweep spec (format below)")
    p.add_argument("--example", action="store_true", help="print an example spec and exit")
    p.add_argument("--executor", choices=EXECUTORS, default="processes",
                   help="where chunks run (default: local processes)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address (with --executor dask; default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, help="number of local processes (default: all cores)")
    add_output_options(p)
    p.set_defaults(run=run)
