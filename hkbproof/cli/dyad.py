"""`hkbproof dyad NODES.json`: the phase-locked states of two coupled people (a graph.json of two
nodes, coupling from the file or the options), each with its relative phase, period and Floquet
multipliers, found from several initial relative phases; for identical nodes also the averaged
relative-phase equation of Haken, Kelso & Bunz (1985) and its potential V(phi)."""

from __future__ import annotations

import argparse

from hkbproof.cli.common import CommandOutput, add_coupling_options, add_output_options, emit, resolve_network
from hkbproof.errors import InputError


def run(args: argparse.Namespace) -> int:
    from hkbproof.dyad.locking import dyad_states
    from hkbproof.dyad.transition import Pair, averaged
    from hkbproof.report.dyad import dyad_document, potential_figure

    req = resolve_network(args)
    net = req.network
    if net.coupling.kind == "nc":
        raise InputError("dyad: the two nodes are uncoupled; choose a coupling (e.g. --coupling hkb --a -1 --b 10 "
                         "--c 0.01)")
    states = dyad_states(net)
    avg, pair = None, Pair.of(net)
    if pair is not None:
        try:
            avg = averaged(pair)
        except InputError:
            avg = None  # a coupling that moves the positions: no averaged equation here
    data = {**states.to_dict(), "network": net.name, "coupling": net.coupling.to_dict(),
            "averaged": None if avg is None else {"a": avg.a, "b": avg.b, "amplitude": avg.r,
                                                  "antiphase_stable": avg.antiphase_stable},
            "notes": list(req.notes)}
    figures = {} if avg is None else {"dyad_potential": potential_figure({"averaged": avg})}
    return emit(CommandOutput(stem="dyad", data=data, build=lambda figs: dyad_document(states, avg, figs, req.notes),
                              figures=figures), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("dyad", help="the locked states of two coupled people and their Floquet multipliers",
                       description=__doc__)
    p.add_argument("network", metavar="NODES.json",
                   help="graph.json with two nodes (parameters, x0, and optionally the coupling)")
    add_coupling_options(p)
    add_output_options(p)
    p.set_defaults(run=run)
