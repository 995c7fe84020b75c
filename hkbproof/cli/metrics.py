"""`hkbproof metrics DATA.csv`: the paper's synchronization metrics for measured movement
data (wide CSV: a header row, a time column, then one position column per person; or long
CSV: person,time,position).  Times in seconds (--time-unit ms converts); stamps within
--step-tolerance steps of the uniform grid fitted to them by least squares are dejittered onto
it, anything else (a missing sample, a drifting rate) needs --resample HZ (cubic spline).
Nothing else is changed unless asked: --detrend removes a linear trend, --band LO,HI applies a
zero-phase Butterworth band-pass (order 2 per pass).  With --window S and --out DIR,
DIR/metrics_windows.csv holds rho_g, every rho_k and every pair's mean relative phase in
consecutive windows of S seconds, one row per window and quantity (tidy: pandas and R read it
directly)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hkbproof.cli.common import (
    CommandOutput,
    add_metric_options,
    add_output_options,
    add_recording_options,
    emit,
    load_recording,
    metric_settings,
)
from hkbproof.report.simulation import record_document, record_figures
from hkbproof.simulation.experiment import analyse_record


def run(args: argparse.Namespace) -> int:
    rec = load_recording(args)
    res = analyse_record(rec, metric_settings(args))
    source = Path(args.data).name
    return emit(CommandOutput(stem="metrics", data={"source": source, **res.to_dict()},
                              build=lambda figs: record_document(res, source, figs),
                              figures=record_figures(res), files=res.window_files("metrics")), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("metrics", help="metrics of measured movement data (CSV)", description=__doc__)
    add_recording_options(p)
    add_metric_options(p)
    add_output_options(p)
    p.set_defaults(run=run)
