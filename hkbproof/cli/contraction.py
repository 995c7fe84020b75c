"""`hkbproof contraction --N N`: the virtual system, the RdB09 algorithm and Theorem 1 (section
"Contraction theory"), with parameters also the rigorous thresholds, the error bound and a
simulation check."""

from __future__ import annotations

import argparse

from hkbproof.cli.common import CommandOutput, add_output_options, box_mode, emit, nonneg_float, positive_float
from hkbproof.io import load_network


def node_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer number of nodes, got {text!r}") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"expected N >= 2 nodes, got {n}")
    return n


def run(args: argparse.Namespace) -> int:
    # sympy loads only when this command runs
    from hkbproof.contraction.analysis import analyse_contraction
    from hkbproof.report.contraction import contraction_document, contraction_figures

    network = load_network(args.params) if args.params is not None else None
    res = analyse_contraction(N=args.N, coupling=args.coupling, network=network, zmax=args.zmax, c=args.c, T=args.T)
    return emit(CommandOutput(stem="contraction", data=res.to_dict(),
                              build=lambda figs: contraction_document(res, figs),
                              figures=contraction_figures(res), certified=res.certified, status=res.status), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("contraction", help="derive and check the contraction theorem", description=__doc__)
    p.add_argument("--N", type=node_count, help="number of nodes of the complete graph (default: the network's)")
    p.add_argument("--coupling", choices=("fsc", "psc", "hkb"), default="fsc", help="coupling (default fsc)")
    p.add_argument("--params", metavar="NETWORK", help="graph.json or preset whose averaged parameters to use")
    p.add_argument("--zmax", type=box_mode, default="auto", metavar="auto|proven|simulated|Z1,Z2",
                   help="the box of the virtual state: proven (the node sets of `hkbproof bounds` at c), simulated "
                        "(read off a run at c: an estimate) or Z1,Z2 given; auto (default) tries proven, then "
                        "simulated")
    p.add_argument("--c", type=nonneg_float, help="coupling strength to check (default: the network's)")
    p.add_argument("--T", type=positive_float, default=200.0, help="simulated duration in s (default 200)")
    add_output_options(p)

    def check(args: argparse.Namespace) -> int:
        if args.N is None and args.params is None:
            p.error("give --N or --params NETWORK")
        if args.params is None and (args.zmax != "auto" or args.c is not None):
            p.error("--zmax and --c need --params NETWORK (its averaged parameters)")
        return run(args)

    p.set_defaults(run=check)
