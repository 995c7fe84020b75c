"""`hkbproof quad NETWORK`: the QUAD theorem for the network's coupling (fsc, psc or hkb), by
convex programs, re-checked in interval arithmetic, then validated by simulation."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hkbproof.cli.common import (
    CommandOutput,
    add_coupling_options,
    add_output_options,
    box_mode,
    emit,
    positive_float,
    resolve_network,
)
from hkbproof.io import read_json

if TYPE_CHECKING:
    from hkbproof.quad.splits import Split

SCAN_POINTS = 17  # the validation scan's strengths with --extras


def read_split(path: Path) -> Split:
    from hkbproof.quad.splits import split_from_dict

    return split_from_dict(read_json(path, "--split"), where=f"--split {path.name}")


def run(args: argparse.Namespace) -> int:
    # the engine loads only when this command runs, not for every `hkbproof` invocation
    from hkbproof.quad.study import quad_study
    from hkbproof.report.quad import paper_couplings, quad_document, quad_figures

    req = resolve_network(args)
    net = req.network
    split = read_split(args.split) if args.split is not None else None
    scan_points = args.scan_points if args.scan_points is not None else (SCAN_POINTS if args.extras else 0)
    study = quad_study(net, bounds=args.bounds, split=split, T=req.T, extras=args.extras,
                       extra_scales=paper_couplings(net.name) if args.extras else (), scan_points=scan_points)
    notes = req.notes
    return emit(CommandOutput(stem="quad", data={**study.to_dict(), "notes": list(notes)},
                              build=lambda figs: quad_document(study, figs, notes),
                              figures=quad_figures(study), certified=study.result.certified,
                              status=study.result.status), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("quad", help="QUAD theorem: certified coupling strengths and epsilon, re-checked",
                       description=__doc__)
    p.add_argument("network", metavar="NETWORK", help="graph.json path or preset (paper-6, paper-5)")
    add_coupling_options(p)
    p.add_argument("--bounds", type=box_mode, default="auto", metavar="auto|proven|simulated|PM,VM",
                   help="the box of hypothesis 4: proven (an invariant set, as `hkbproof bounds`), simulated (read "
                        "off a run at the coupling analysed: an estimate), or p_M,v_M given; auto (default) tries "
                        "proven and falls back to simulated")
    p.add_argument("--split", type=Path, metavar="FILE",
                   help='JSON {"A": [[a11, a12], [a21, a22]]} for h(x) = A x, or {"kind": "averaged"}')
    p.add_argument("--T", type=positive_float, help="duration of each simulation in s (default: the network's, "
                                                     "else 200)")
    p.add_argument("--scan-points", type=int, default=None, metavar="K",
                   help=f"runs at K strengths along the ray, the measured eta tail beside the certified eps (default: "
                        f"{SCAN_POINTS} with --extras, else none: the certificate is checked against the run at the "
                        "analysed strength)")
    p.add_argument("--extras", action="store_true",
                   help="also the comparisons the reproduce report shows: the other splits, the certified region "
                        "(psc), epsilon along the ray, the validation scan, runs at the paper's other strengths "
                        "(default: only the certificate, its re-check and its check against the run)")
    add_output_options(p)
    p.set_defaults(run=run)
