"""`hkbproof simulate NETWORK`: integrate a network accurately and report its synchronization."""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from hkbproof.cli.common import (
    CommandOutput,
    add_metric_options,
    add_network_options,
    add_output_options,
    emit,
    metric_settings,
    resolve_network,
)
from hkbproof.errors import InputError
from hkbproof.io import check_writable_dir, write_atomic
from hkbproof.report.simulation import simulation_document, simulation_figures
from hkbproof.simulation.experiment import SimulationResult, run_simulation


def _check_save(path: Path | None) -> None:
    if path is None:
        return
    if path.suffix not in (".npz", ".csv"):
        raise InputError(f"--save {path}: the file must end in .npz or .csv")
    check_writable_dir(path.parent, "--save")
    if path.is_dir():
        raise InputError(f"--save {path}: is a folder")


def save_trajectory(res: SimulationResult, path: Path) -> None:
    """The run's t and x as .npz (t (M,), x (M, N, 2), node_ids, the network as JSON) or as .csv
    (a header row t, x1_<id>, x2_<id> per node, then one row per sample), written atomically."""
    net, traj = res.network, res.trajectory
    if path.suffix == ".npz":
        buf = io.BytesIO()
        np.savez(buf, t=traj.t, x=traj.x, node_ids=np.array([str(i) for i in net.node_ids]),
                 network=np.array(json.dumps(net.to_dict())))
        write_atomic(path, buf.getvalue())
        return
    cols = ["t"] + [f"x{k}_{nid}" for nid in net.node_ids for k in (1, 2)]
    flat = np.column_stack([traj.t, traj.x.reshape(traj.t.size, -1)])
    text = ",".join(cols) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in row) for row in flat) + "\n"
    write_atomic(path, text)


def run(args: argparse.Namespace) -> int:
    _check_save(args.save)
    req = resolve_network(args)
    settings = metric_settings(args)
    res = run_simulation(req.network, T=req.T, dt=args.dt, rtol=args.rtol, atol=args.atol, settings=settings)
    if args.save is not None:
        save_trajectory(res, args.save)
    return emit(CommandOutput(stem="simulation", data={**res.to_dict(), "notes": list(req.notes)},
                              build=lambda figs: simulation_document(res, figs, req.notes),
                              figures=simulation_figures(res), files=res.window_files("simulation")), args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("simulate", help="simulate a network and measure its synchronization",
                       description=__doc__)
    add_network_options(p)
    add_metric_options(p)
    p.add_argument("--save", type=Path, metavar="FILE",
                   help="also write the trajectory: FILE.npz (t, x, node_ids, network) or FILE.csv (t, then x1_ID, "
                        "x2_ID per node)")
    add_output_options(p)
    p.set_defaults(run=run)
