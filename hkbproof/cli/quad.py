"""`hkbproof quad NETWORK`: the QUAD theorem as convex programs, re-checked and simulated."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InputError
from ..io import load_network
from .common import CommandOutput, add_output_options, emit, float_pair, nonneg_float, positive_float

if TYPE_CHECKING:
    from ..quad import Split


def read_split(path: Path) -> Split:
    from ..quad import split_from_dict

    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"--split {path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"--split {path.name}: malformed JSON at line {exc.lineno}: {exc.msg}") from None
    return split_from_dict(data, where=f"--split {path.name}")


def run(args: argparse.Namespace) -> int:
    # cvxpy loads only when this command runs, not for every `hkbproof` invocation
    from ..report.quad import paper_couplings, quad_document, quad_figures
    from ..validate import quad_study

    net = load_network(args.network)
    split = read_split(args.split) if args.split is not None else None
    study = quad_study(net, c=args.c, bounds=args.bounds, split=split, T=args.T,
                       extra_c=paper_couplings(net.name), scan_points=args.scan_points)
    return emit(CommandOutput(stem="quad", data=study.to_dict(), build=lambda figs: quad_document(study, figs),
                              figures=quad_figures(study), certified=study.result.certified), args)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("quad", help="QUAD theorem: c-bar and epsilon by convex optimisation, re-checked",
                       description=__doc__)
    p.add_argument("network", metavar="NETWORK", help="graph.json path or preset (paper-6, paper-5)")
    p.add_argument("--c", type=nonneg_float, help="coupling strength to certify (default 1.02 c-bar)")
    p.add_argument("--bounds", type=float_pair, metavar="PM,VM",
                   help="trajectory bounds p_M,v_M for hypothesis 4 (default: measured by a simulation at c)")
    p.add_argument("--split", type=Path, metavar="FILE", help='JSON {"A": [[a11, a12], [a21, a22]]}: h(x) = A x')
    p.add_argument("--T", type=positive_float, default=200.0, help="duration of each simulation in s (default 200)")
    p.add_argument("--scan-points", type=int, default=17, metavar="K",
                   help="couplings in the validation scan (default 17; 0: no scan)")
    add_output_options(p)
    p.set_defaults(run=run)
