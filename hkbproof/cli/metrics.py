"""`hkbproof metrics DATA.csv`: the paper's synchronization metrics for measured movement
data (a header row, a time column, then one position column per person)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..experiment import MetricSettings, analyse_record
from ..io import read_movement_csv
from ..report.simulation import record_document, record_figures
from .common import CommandOutput, add_output_options, emit
from .simulate import add_metric_options


def run(args: argparse.Namespace) -> int:
    t, positions, names = read_movement_csv(args.data)
    settings = MetricSettings(discard=args.discard, n_surrogates=args.surrogates, seed=args.seed)
    res = analyse_record(t, positions, tuple(names), settings)
    source = Path(args.data).name
    return emit(CommandOutput(stem="metrics", data={"source": source, **res.to_dict()},
                              build=lambda figs: record_document(res, source, figs),
                              figures=record_figures(res)), args)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("metrics", help="metrics of measured movement data (CSV)", description=__doc__)
    p.add_argument("data", metavar="DATA.csv", help="CSV: time column, then one column per person")
    add_metric_options(p)
    add_output_options(p)
    p.set_defaults(run=run)
