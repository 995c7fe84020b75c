"""`hkbproof thresholds NETWORK`: every threshold along the coupling's ray side by side:
observed (batched simulations), linear (master stability function), phase (phase reduction),
proven (QUAD, contraction; with --sos a sum-of-squares bound beyond QUAD), and how far the proofs
sit above what the group needs."""

from __future__ import annotations

import argparse

from hkbproof.cli.common import (
    CommandOutput,
    add_coupling_options,
    add_output_options,
    emit,
    members_count,
    positive_float,
    positive_pair,
    resolve_network,
)
from hkbproof.errors import InputError


def run(args: argparse.Namespace) -> int:
    from hkbproof.ladder.study import threshold_ladder
    from hkbproof.model.network import Box
    from hkbproof.report.ladder import ladder_document, ladder_figures

    if args.coupling == "nc":
        raise InputError("--coupling nc: no coupling has no ray; choose fsc, psc or hkb (a network without a "
                         "coupling is taken along fsc)")
    req = resolve_network(args)
    box = None if args.box is None else Box(x1_max=args.box[0], x2_max=args.box[1])
    ladder = threshold_ladder(req.network, box=box, members=args.members, T=args.T or 600.0, seed=args.seed,
                              proven=not args.no_proven_box, sos=args.sos)
    certified = [r for r in ladder.rungs if r.status in ("proven", "conditional")]
    notes = req.notes
    return emit(CommandOutput(stem="thresholds", data={**ladder.to_dict(), "notes": list(notes)},
                              build=lambda figs: ladder_document(ladder, figs, notes), figures=ladder_figures(ladder),
                              certified=bool(certified), status=certified[0].status if certified else "none"), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("thresholds", help="every threshold side by side: observed, linear (MSF), phase, proven",
                       description=__doc__)
    p.add_argument("network", metavar="NETWORK", help="graph.json path or preset (paper-6, paper-5)")
    add_coupling_options(p)
    p.add_argument("--box", type=positive_pair, metavar="PM,VM",
                   help="the box the runs start in and the certificates assume (default: the smallest box holding "
                        "every node's limit cycle and x0)")
    p.add_argument("--members", type=members_count, default=16, metavar="K", help="runs per scale (default 16)")
    p.add_argument("--T", type=positive_float, help="duration of each run in s (default 600)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random initial states (default 0)")
    p.add_argument("--no-proven-box", action="store_true",
                   help="leave out the rung of QUAD on a box proven by `hkbproof bounds` (one proof per scale "
                        "tried: seconds for fsc and psc, minutes for HKB's sum-of-squares energy)")
    p.add_argument("--sos", action="store_true",
                   help="add the rung of the sum-of-squares bound of the disagreement (beyond QUAD: dV/dt <= -lam V "
                        "+ mu proven exactly on the box), walked down from QUAD's scale with eps at 5%% of the box "
                        "(up to 6 nodes; about a minute on paper-5, three on paper-6)")
    add_output_options(p)
    p.set_defaults(run=run)
