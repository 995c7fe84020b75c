"""`hkbproof simulate NETWORK`: integrate a network accurately and report its synchronization."""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from hkbproof import paper
from hkbproof.cli.common import CommandOutput, add_output_options, emit, finite_float, nonneg_float, positive_float
from hkbproof.errors import InputError
from hkbproof.io import check_writable_dir, load_network_and_defaults, write_atomic
from hkbproof.model.couplings import COUPLING_KINDS, COUPLINGS, Coupling, coupling_from_dict
from hkbproof.model.network import Entrainment, Network
from hkbproof.report.simulation import simulation_document, simulation_figures
from hkbproof.simulation.experiment import PHASE_SOURCES, MetricSettings, SimulationResult, run_simulation

# every strength any coupling has, as a command-line option
STRENGTH_OPTIONS = tuple(dict.fromkeys(name for cls in COUPLINGS.values() for name in cls.parameters))


def add_coupling_options(p: argparse.ArgumentParser) -> None:
    """The coupling and entrainment options every command that analyses a network shares."""
    defaults = "; ".join(paper.default_coupling(k).describe() for k in COUPLING_KINDS if k != "nc")
    p.add_argument("--coupling", choices=COUPLING_KINDS,
                   help="coupling kind (default: the network's own); a kind without strengths takes the paper's "
                        f"({paper.table('rhoKcomp')}: {defaults})")
    for name in STRENGTH_OPTIONS:
        owners = [cls for cls in COUPLINGS.values() if name in cls.parameters]
        p.add_argument(f"--{name}", type=nonneg_float if all(name in cls.nonneg for cls in owners) else finite_float,
                       help=f"strength {name} of the {' and '.join(cls.short for cls in owners)} coupling")
    p.add_argument("--entrain-amplitude", type=nonneg_float, metavar="A", help="entrainment amplitude A_zeta")
    p.add_argument("--entrain-frequency", type=positive_float, metavar="W", help="entrainment frequency omega_zeta")


def add_network_options(p: argparse.ArgumentParser) -> None:
    """The network, its coupling and entrainment, and the integration options of `simulate`."""
    p.add_argument("network", metavar="NETWORK", help="graph.json path or preset (paper-6, paper-5)")
    add_coupling_options(p)
    p.add_argument("--T", type=positive_float, help="duration in s (default: the network's, else 200)")
    p.add_argument("--dt", type=positive_float, default=0.01, help="output step in s (default 0.01)")
    p.add_argument("--rtol", type=positive_float, default=1e-10, help="DOP853 relative tolerance")
    p.add_argument("--atol", type=positive_float, default=1e-12, help="DOP853 absolute tolerance")


def resolve_coupling(args: argparse.Namespace, current: Coupling) -> tuple[Coupling, str | None]:
    """The coupling the options ask for: --coupling picks the kind (paper strengths by
    default), --c/--c1/--c2/--a/--b override strengths of that kind; and a note for the
    report when strengths were taken from the paper rather than given."""
    kind = args.coupling or current.kind
    from_paper = kind != current.kind
    base = (paper.default_coupling(kind) if from_paper else current).strengths()
    given = {k: getattr(args, k) for k in STRENGTH_OPTIONS if getattr(args, k) is not None}
    unused = set(given) - set(COUPLINGS[kind].parameters)
    if unused:
        raise InputError(f"--{sorted(unused)[0]}: not a parameter of coupling {kind!r}")
    defaulted = [k for k in COUPLINGS[kind].parameters if k not in given] if from_paper else []
    note = (f"--coupling {kind} without " + ", ".join(f"--{k}" for k in defaulted) + ": "
            + ", ".join(f"{k} = {base[k]:g}" for k in defaulted) + f" taken from the paper ({paper.table('rhoKcomp')})"
            if defaulted else None)
    return coupling_from_dict({"kind": kind, **base, **given}), note


def coupling_notes(args: argparse.Namespace) -> tuple[str, ...]:
    """The notes `resolve_network` left for the report (defaults taken from the paper)."""
    return tuple(getattr(args, "notes", ()))


def resolve_network(args: argparse.Namespace) -> tuple[Network, float]:
    """(network with the requested coupling and entrainment, duration T)."""
    net, defaults = load_network_and_defaults(args.network)
    coupling, note = resolve_coupling(args, net.coupling)
    net = net.replace(coupling=coupling)
    args.notes = (note,) if note else ()
    amp, freq = args.entrain_amplitude, args.entrain_frequency
    if (amp is None) != (freq is None):
        raise InputError("--entrain-amplitude and --entrain-frequency go together")
    if amp is not None:
        net = net.replace(entrainment=Entrainment(amplitude=amp, frequency=freq))
    T = args.T if getattr(args, "T", None) is not None else float(defaults.get("T", 200.0))
    return net, T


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
    net, T = resolve_network(args)
    settings = metric_settings(args)
    res = run_simulation(net, T=T, dt=args.dt, rtol=args.rtol, atol=args.atol, settings=settings)
    if args.save is not None:
        save_trajectory(res, args.save)
    return emit(CommandOutput(stem="simulation", data={**res.to_dict(), "notes": list(coupling_notes(args))},
                              build=lambda figs: simulation_document(res, figs, coupling_notes(args)),
                              figures=simulation_figures(res)), args)


def add_metric_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--discard", type=nonneg_float, default=0.0, metavar="T0",
                   help="drop the first T0 seconds after the Hilbert transform (default 0)")
    p.add_argument("--phase", choices=PHASE_SOURCES, default="position",
                   help="phases of the positions (default, as the paper) or of the velocities")
    p.add_argument("--window", type=nonneg_float, default=0.0, metavar="S",
                   help="also rho_g(t) with mean relative phases over a sliding window of S seconds (default 0: "
                        "only the paper's whole-record rho_g)")
    p.add_argument("--surrogates", type=int, default=0, metavar="K",
                   help="K surrogates of each kind (circular shifts, phase randomisation) for the chance level "
                        "and p-values of rho_g and rho_k (default 0: none)")
    p.add_argument("--level", type=positive_float, default=0.05,
                   help="significance level for the surrogate tests (default 0.05)")
    p.add_argument("--seed", type=int, default=0, help="seed for the surrogates")


def metric_settings(args: argparse.Namespace) -> MetricSettings:
    """The MetricSettings the options of `add_metric_options` ask for."""
    return MetricSettings(discard=args.discard, n_surrogates=args.surrogates, seed=args.seed, phase=args.phase,
                          window=args.window, level=args.level)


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
