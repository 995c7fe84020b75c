"""`hkbproof fit DATA.csv`: an HKB network fitted to a recording of people moving together.

Per person alpha, beta, gamma, omega (eq. hkbInternalDynamics) by least squares on
Savitzky-Golay velocities and accelerations (order 4, window a quarter of the shortest
movement period unless --sg-window); the coupling of every protocol positions alone identify
(NC; FSC by profiling its strength, its velocity being hidden; PSC; HKB up to |a| = 1) on
--graph or the complete graph; the protocol chosen by blocked cross-validation in time
(--coupling forces one).  Then the QUAD theorem on the fitted network, on the box --bounds
names (as `hkbproof quad`), and the threshold ladder of the fitted network along its coupling's
ray (as `hkbproof thresholds`, fsc for an uncoupled fit; --no-thresholds skips it, --no-certify
skips both).  --out DIR also writes DIR/fitted.json, a
graph.json that `simulate`, `quad`, `bounds` and `contraction` accept."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hkbproof.cli.common import (
    CommandOutput,
    add_center_option,
    add_output_options,
    add_recording_options,
    box_mode,
    emit,
    load_recording,
    members_count,
    positive_float,
)
from hkbproof.data.recordings import Recording
from hkbproof.errors import InputError, SimulationDiverged, WorkBudgetExceeded
from hkbproof.fit.protocols import FIT_KINDS
from hkbproof.io import check_writable_dir, load_topology, write_atomic
from hkbproof.report import to_json
from hkbproof.report.document import Block, Document, Heading, Paragraph
from hkbproof.simulation.experiment import MetricSettings


def graph_for(path: str, rec: Recording) -> tuple[np.ndarray, str]:
    """The adjacency of --graph in the record's column order (node ids = column names)."""
    a, ids, label = load_topology(path)
    names = [str(i) for i in ids]
    for name in names:
        if name not in rec.names:
            raise InputError(f"--graph {label}: node {name!r} is not a column of {rec.source} "
                             f"(columns: {', '.join(rec.names)})")
    for name in rec.names:
        if name not in names:
            raise InputError(f"column {name!r} of {rec.source} has no node in --graph {label}")
    order = [names.index(n) for n in rec.names]
    return a[np.ix_(order, order)], label


def run(args: argparse.Namespace) -> int:
    # the fit (scipy.stats) and its report load only when this command runs
    from hkbproof.fit.estimate import FitSettings, fit_recording
    from hkbproof.report.fit import certificate_blocks, certificate_dict, fit_document, fit_figures
    from hkbproof.report.ladder import ladder_blocks, ladder_figures

    if args.out is not None:
        check_writable_dir(args.out)
    rec = load_recording(args)
    adjacency, graph = graph_for(args.graph, rec) if args.graph else (None, "")
    settings = FitSettings(coupling=args.coupling, window=args.sg_window, folds=args.folds,
                           metrics=MetricSettings(n_surrogates=args.surrogates, seed=args.seed, level=args.level,
                                                  center=args.center))
    res = fit_recording(rec, adjacency=adjacency, graph_source=graph, settings=settings)
    if args.out is not None:  # the fit first: nothing that follows may lose it
        write_atomic(Path(args.out) / "fitted.json", to_json(res.network_dict()))
    certified, not_certified = None, None
    if not args.no_certify and res.fitted is not None:
        from hkbproof.quad.study import quad_study  # the certificates load only when one is asked for

        try:
            coupled = res.network.coupling.kind != "nc"  # else the study asks how strong a coupling must be
            study = quad_study(res.network, bounds=args.bounds, run=res.fitted.trajectory if coupled else None,
                               extras=False, scan_points=0)
            certified = study
        except (WorkBudgetExceeded, SimulationDiverged) as exc:  # the fit stands without it
            not_certified = f"the certificate was not computed: {exc}"
    ladder, no_ladder = None, None
    if not args.no_certify and not args.no_thresholds:
        from hkbproof.ladder.study import threshold_ladder

        try:
            # without the rung of QUAD on a proven box: the fit's own certificate above already tries the
            # proven box at the fitted strength (`hkbproof thresholds DIR/fitted.json` walks the ray with it)
            ladder = threshold_ladder(res.network, members=args.members, seed=args.seed, proven=False)
        except (InputError, SimulationDiverged, WorkBudgetExceeded) as exc:  # e.g. a person without a limit cycle
            no_ladder = f"the threshold ladder was not computed: {exc}"
    data = {**res.to_dict(), "certificate": None if certified is None else certificate_dict(certified),
            "certificate_not_computed": not_certified,
            "thresholds": None if ladder is None else ladder.to_dict(), "thresholds_not_computed": no_ladder}
    figures = fit_figures(res)
    if ladder is not None:
        figures |= ladder_figures(ladder)

    def build(figs: Mapping[str, str]) -> Document:
        extra = (certificate_blocks(certified) if certified is not None else _said(not_certified))
        if ladder is not None:
            extra = [*extra, Heading("Thresholds of the fitted network"), *ladder_blocks(ladder, figs)]
        return fit_document(res, figs, extra=[*extra, *_said(no_ladder)])

    return emit(CommandOutput(stem="fit", data=data, build=build, figures=figures), args)


def _said(why: str | None) -> list[Block]:
    return [Paragraph(why[0].upper() + why[1:] + ".")] if why else []


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("fit", help="fit an HKB network (parameters, coupling, protocol) to a recording",
                       description=__doc__)
    add_recording_options(p)
    p.add_argument("--graph", metavar="G.json",
                   help="who sees whom: a graph.json whose node ids are the column names (node parameters, "
                        "if any, are ignored; default: the complete graph)")
    p.add_argument("--coupling", choices=FIT_KINDS, default="auto",
                   help="protocol of the fitted network (default auto: the best by cross-validation; every "
                        "protocol is fitted and reported either way)")
    p.add_argument("--sg-window", type=positive_float, metavar="S",
                   help="Savitzky-Golay window in s (default: a quarter of the shortest movement period)")
    p.add_argument("--folds", type=int, default=5, help="blocks of time for cross-validation (default 5)")
    p.add_argument("--surrogates", type=int, default=0, metavar="K",
                   help="K surrogates of each kind for the p-values of the measured rho_g and rho_k (default 0)")
    p.add_argument("--level", type=positive_float, default=0.05, help="significance level (default 0.05)")
    add_center_option(p)
    p.add_argument("--seed", type=int, default=0, help="seed for the surrogates")
    p.add_argument("--bounds", type=box_mode, default="auto", metavar="auto|proven|simulated|PM,VM",
                   help="the box for the QUAD certificate of the fitted network, as for `hkbproof quad` "
                        "(default auto: proven if `hkbproof bounds` proves one, else read off the fitted "
                        "network's run: an estimate)")
    p.add_argument("--no-certify", action="store_true",
                   help="skip the QUAD certificate and the threshold ladder of the fitted network")
    p.add_argument("--no-thresholds", action="store_true",
                   help="skip the threshold ladder of the fitted network (observed, linear, phase, proven)")
    p.add_argument("--members", type=members_count, default=8, metavar="K",
                   help="runs per scale of the ladder's observed thresholds (default 8; T = 600 s)")
    add_output_options(p)
    p.set_defaults(run=run)
