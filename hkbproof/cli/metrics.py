"""`hkbproof metrics DATA.csv`: the paper's synchronization metrics for measured movement
data (wide CSV: a header row, a time column, then one position column per person; or long
CSV: person,time,position).  Times in seconds (--time-unit ms converts); steps that agree to
--step-tolerance are taken as a uniform grid, anything else needs --resample HZ (cubic
spline).  Nothing else is changed unless asked: --detrend removes a linear trend, --band
LO,HI applies a zero-phase Butterworth band-pass (order 2 per pass)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hkbproof.cli.common import CommandOutput, add_output_options, emit, positive_float, positive_pair
from hkbproof.cli.simulate import add_metric_options, metric_settings
from hkbproof.data.preprocess import Preprocessing, preprocess
from hkbproof.data.recordings import MAX_GAP, STEP_TOLERANCE, TIME_UNITS, Recording, read_recording
from hkbproof.report.simulation import record_document, record_figures
from hkbproof.simulation.experiment import analyse_record


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """How a recording is read and prepared (shared by `metrics` and `fit`)."""
    p.add_argument("data", metavar="DATA.csv",
                   help="CSV: a time column then one position column per person, or long person,time,position")
    p.add_argument("--time-column", metavar="NAME", help="the time column of a wide file (default: the first)")
    p.add_argument("--time-unit", choices=tuple(TIME_UNITS), default="s", help="unit of the times (default s)")
    p.add_argument("--units", default="", help="unit of the positions, for the reports (e.g. deg, m)")
    p.add_argument("--resample", type=positive_float, metavar="HZ",
                   help="resample onto a uniform grid at HZ by a cubic spline (needed for jittered or irregular "
                        "times)")
    p.add_argument("--step-tolerance", type=positive_float, default=STEP_TOLERANCE, metavar="REL",
                   help=f"relative spread of time steps accepted as uniform (default {STEP_TOLERANCE:g})")
    p.add_argument("--max-gap", type=positive_float, default=MAX_GAP, metavar="S",
                   help=f"refuse gaps: steps longer than S seconds and than twice the median step (default "
                        f"{MAX_GAP:g})")
    p.add_argument("--detrend", action="store_true", help="remove a linear trend from each position (default: off, "
                                                          "the paper removes only the mean)")
    p.add_argument("--band", type=positive_pair, metavar="LO,HI",
                   help="zero-phase Butterworth band-pass LO-HI Hz (default: none; the report suggests a band)")


def load_recording(args: argparse.Namespace) -> Recording:
    rec = read_recording(args.data, time_column=args.time_column, time_unit=args.time_unit, units=args.units,
                         resample_hz=args.resample, step_tolerance=args.step_tolerance, max_gap=args.max_gap)
    return preprocess(rec, Preprocessing(detrend=args.detrend, band=args.band))


def run(args: argparse.Namespace) -> int:
    rec = load_recording(args)
    res = analyse_record(rec, metric_settings(args))
    source = Path(args.data).name
    return emit(CommandOutput(stem="metrics", data={"source": source, **res.to_dict()},
                              build=lambda figs: record_document(res, source, figs),
                              figures=record_figures(res)), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("metrics", help="metrics of measured movement data (CSV)", description=__doc__)
    add_recording_options(p)
    add_metric_options(p)
    add_output_options(p)
    p.set_defaults(run=run)
