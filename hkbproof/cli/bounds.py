"""`hkbproof bounds NETWORK`: trajectory bounds proven (a forward-invariant set and its box),
so that no certificate has to rest on a simulation."""

from __future__ import annotations

import argparse

from hkbproof.cli.common import CommandOutput, add_network_options, add_output_options, emit, resolve_network


def run(args: argparse.Namespace) -> int:
    from hkbproof.bounds.study import bounds_study
    from hkbproof.report.bounds import bounds_document, bounds_figures

    req = resolve_network(args)
    study = bounds_study(req.network, T=req.T, dt=args.dt, rtol=args.rtol, atol=args.atol)
    return emit(CommandOutput(stem="bounds", data=study.to_dict(), build=lambda figs: bounds_document(study, figs),
                              figures=bounds_figures(study), certified=study.bounds.proven,
                              status="proven" if study.bounds.proven else "none"), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("bounds", help="prove trajectory bounds: a forward-invariant set and its box (p_M, v_M)",
                       description=__doc__)
    add_network_options(p)
    add_output_options(p)
    p.set_defaults(run=run)
