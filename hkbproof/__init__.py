"""hkbproof: prove, falsify and measure synchronization in heterogeneous HKB networks.

Implements Alderisio, Bardy & di Bernardo, "Entrainment and synchronization in heterogeneous
networks of Haken-Kelso-Bunz (HKB) oscillators", and checks every bound it states.
"""

from . import paper as paper
from .couplings import COUPLINGS as COUPLINGS
from .couplings import FullState as FullState
from .couplings import HKBCoupling as HKBCoupling
from .couplings import NoCoupling as NoCoupling
from .couplings import PartialState as PartialState
from .errors import InputError as InputError
from .errors import SimulationDiverged as SimulationDiverged
from .experiment import MetricSettings as MetricSettings
from .experiment import run_simulation as run_simulation
from .graphs import lambda2 as lambda2
from .graphs import normalised_laplacian as normalised_laplacian
from .io import load_network as load_network
from .metrics import SyncMetrics as SyncMetrics
from .metrics import rho_g_independent as rho_g_independent
from .metrics import sync_metrics as sync_metrics
from .model import Entrainment as Entrainment
from .model import Network as Network
from .recordings import Recording as Recording
from .recordings import read_recording as read_recording
from .simulate import Trajectory as Trajectory
from .simulate import eta as eta
from .simulate import simulate as simulate
from .simulate import trajectory_bounds as trajectory_bounds

__version__ = "0.1.0"

# The analyses load sympy, cvxpy or numba; they are imported on first use (PEP 562) so that
# `import hkbproof` and every command stay fast.
_LAZY = {
    "analyse_contraction": "contraction",
    "derive_virtual_system": "virtual",
    "run_rdb09": "rdb09",
    "certify_quad": "certificate",
    "quad_study": "validate",
    "plan_sweep": "sweep",
    "run_sweep": "sweep",
    "integrate_batch": "sweep.kernels",
    "fit_recording": "fit",
    "FitSettings": "fit",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'hkbproof' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
