"""hkbproof: prove, falsify and measure synchronization in heterogeneous HKB networks.

Implements Alderisio, Bardy & di Bernardo, "Entrainment and synchronization in heterogeneous
networks of Haken-Kelso-Bunz (HKB) oscillators", and checks every bound it states.

The names in `__all__` are the public API; everything else may change.  They load on first use
(PEP 562), so that `import hkbproof` and every command stay fast: the analyses pull in sympy,
Clarabel, cvxpy or numba.  One package per capability holds the rest (`model`, `verified`, `simulation`,
`data`, `bounds`, `quad`, `contraction`, `ladder`, `dyad`, `fit`, `sweep`, `report`, `reproduce`,
`cli`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

# name -> module that defines it
_API = {
    # the model
    "Network": "hkbproof.model.network",
    "Box": "hkbproof.model.network",
    "Entrainment": "hkbproof.model.network",
    "NoCoupling": "hkbproof.model.couplings",
    "FullState": "hkbproof.model.couplings",
    "PartialState": "hkbproof.model.couplings",
    "HKBCoupling": "hkbproof.model.couplings",
    "lambda2": "hkbproof.model.graphs",
    "normalised_laplacian": "hkbproof.model.graphs",
    "load_network": "hkbproof.io",
    "InputError": "hkbproof.errors",
    "SimulationDiverged": "hkbproof.errors",
    # simulation and metrics
    "simulate": "hkbproof.simulation.integrate",
    "Trajectory": "hkbproof.simulation.integrate",
    "eta": "hkbproof.simulation.integrate",
    "trajectory_bounds": "hkbproof.simulation.integrate",
    "sync_metrics": "hkbproof.simulation.metrics",
    "rho_g_independent": "hkbproof.simulation.metrics",
    "SyncMetrics": "hkbproof.simulation.metrics",
    "run_simulation": "hkbproof.simulation.experiment",
    "MetricSettings": "hkbproof.simulation.experiment",
    # recordings
    "read_recording": "hkbproof.data.recordings",
    "Recording": "hkbproof.data.recordings",
    "read_c3d": "hkbproof.data.c3d",
    # proofs
    "prove_bounds": "hkbproof.bounds.prove",
    "choose_box": "hkbproof.bounds.boxes",
    "analyse_contraction": "hkbproof.contraction.analysis",
    "derive_virtual_system": "hkbproof.contraction.virtual",
    "run_rdb09": "hkbproof.contraction.rdb09",
    "certify_quad": "hkbproof.quad.theorem",
    "closed_form_c_bar": "hkbproof.quad.paper_formulas",
    "quad_study": "hkbproof.quad.study",
    "threshold_ladder": "hkbproof.ladder.study",
    "dyad_states": "hkbproof.dyad.locking",
    # fitting and sweeps
    "fit_recording": "hkbproof.fit.estimate",
    "FitSettings": "hkbproof.fit.estimate",
    "true_network": "hkbproof.fit.synthetic",
    "synthetic_samples": "hkbproof.fit.synthetic",
    "csv_text": "hkbproof.fit.synthetic",
    "plan_sweep": "hkbproof.sweep.spec",
    "run_sweep": "hkbproof.sweep.executors",
}

__all__ = [  # the curated API; `tests/test_api.py` checks that it matches _API
    "Box",
    "Entrainment",
    "FitSettings",
    "FullState",
    "HKBCoupling",
    "InputError",
    "MetricSettings",
    "Network",
    "NoCoupling",
    "PartialState",
    "Recording",
    "SimulationDiverged",
    "SyncMetrics",
    "Trajectory",
    "analyse_contraction",
    "certify_quad",
    "choose_box",
    "closed_form_c_bar",
    "csv_text",
    "derive_virtual_system",
    "dyad_states",
    "eta",
    "fit_recording",
    "lambda2",
    "load_network",
    "normalised_laplacian",
    "paper",
    "plan_sweep",
    "prove_bounds",
    "quad_study",
    "read_c3d",
    "read_recording",
    "rho_g_independent",
    "run_rdb09",
    "run_simulation",
    "run_sweep",
    "simulate",
    "sync_metrics",
    "synthetic_samples",
    "threshold_ladder",
    "trajectory_bounds",
    "true_network",
]

if TYPE_CHECKING:
    from hkbproof import paper
    from hkbproof.bounds.boxes import choose_box
    from hkbproof.bounds.prove import prove_bounds
    from hkbproof.contraction.analysis import analyse_contraction
    from hkbproof.contraction.rdb09 import run_rdb09
    from hkbproof.contraction.virtual import derive_virtual_system
    from hkbproof.data.c3d import read_c3d
    from hkbproof.data.recordings import Recording, read_recording
    from hkbproof.dyad.locking import dyad_states
    from hkbproof.errors import InputError, SimulationDiverged
    from hkbproof.fit.estimate import FitSettings, fit_recording
    from hkbproof.fit.synthetic import csv_text, synthetic_samples, true_network
    from hkbproof.io import load_network
    from hkbproof.ladder.study import threshold_ladder
    from hkbproof.model.couplings import FullState, HKBCoupling, NoCoupling, PartialState
    from hkbproof.model.graphs import lambda2, normalised_laplacian
    from hkbproof.model.network import Box, Entrainment, Network
    from hkbproof.quad.paper_formulas import closed_form_c_bar
    from hkbproof.quad.study import quad_study
    from hkbproof.quad.theorem import certify_quad
    from hkbproof.simulation.experiment import MetricSettings, run_simulation
    from hkbproof.simulation.integrate import Trajectory, eta, simulate, trajectory_bounds
    from hkbproof.simulation.metrics import SyncMetrics, rho_g_independent, sync_metrics
    from hkbproof.sweep.executors import run_sweep
    from hkbproof.sweep.spec import plan_sweep


def __getattr__(name: str) -> object:
    if name == "paper":
        return importlib.import_module("hkbproof.paper")
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hkbproof' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
