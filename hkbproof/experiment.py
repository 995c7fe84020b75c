"""One experiment, simulated or measured: a record of positions and the metrics read off it.

`run_simulation` integrates a network accurately and measures it; `analyse_record` measures a
record of movement data (e.g. rocking-chair positions from a CSV file).  Both return results
that the `simulate` and `metrics` commands render the same way."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .errors import InputError
from .metrics import SyncMetrics, sync_metrics
from .model import Network
from .simulate import Trajectory, eta, eta_tail_max, simulate, trajectory_bounds


@dataclasses.dataclass(frozen=True, kw_only=True)
class MetricSettings:
    """How phases are read: drop the first `discard` seconds after the Hilbert transform;
    `n_surrogates` > 0 adds a chance level for rho_g (seeded)."""

    discard: float = 0.0
    n_surrogates: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.discard) and self.discard >= 0):
            raise InputError(f"discard: must be a non-negative time, got {self.discard}")
        if self.n_surrogates < 0:
            raise InputError(f"surrogates: must be non-negative, got {self.n_surrogates}")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class RecordResult:
    """Metrics of a measured record (no model behind it)."""

    t: np.ndarray
    positions: np.ndarray
    names: tuple[str, ...]
    metrics: SyncMetrics
    settings: MetricSettings

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def to_dict(self) -> dict[str, Any]:
        return {"names": list(self.names), **self.metrics.to_dict(), "T": float(self.t[-1] - self.t[0]),
                "dt": self.dt, "discard": self.settings.discard, "n_surrogates": self.settings.n_surrogates}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SimulationResult:
    """A simulated network and everything measured on it."""

    network: Network
    trajectory: Trajectory
    metrics: SyncMetrics
    settings: MetricSettings
    rtol: float
    atol: float

    @property
    def eta(self) -> np.ndarray:
        return eta(self.trajectory)

    @property
    def eta_tail_max(self) -> float:
        return eta_tail_max(self.trajectory)

    @property
    def bounds(self) -> tuple[float, float]:
        return trajectory_bounds(self.trajectory)

    def to_dict(self) -> dict[str, Any]:
        p_m, v_m = self.bounds
        ent = self.network.entrainment
        return {
            "network": self.network.name,
            "N": self.network.N,
            **self.metrics.to_dict(),
            "eta_tail_max": self.eta_tail_max,
            "p_M": p_m,
            "v_M": v_m,
            "coupling": self.network.coupling.to_dict(),
            "entrainment": None if ent is None else ent.to_dict(),
            "T": float(self.trajectory.t[-1]),
            "dt": self.trajectory.dt,
            "integrator": {"method": "DOP853", "rtol": self.rtol, "atol": self.atol},
            "discard": self.settings.discard,
            "n_surrogates": self.settings.n_surrogates,
            "seed": self.settings.seed,
        }


def _measure(t: np.ndarray, positions: np.ndarray, settings: MetricSettings,
             theta_zeta: np.ndarray | None) -> SyncMetrics:
    dt = float(t[1] - t[0])
    skip = round(settings.discard / dt)
    if positions.shape[0] - skip < 10:
        raise InputError(f"discard: {settings.discard} s leaves fewer than 10 samples of the record")
    return sync_metrics(positions, theta_zeta=theta_zeta, discard=skip,
                        n_surrogates=settings.n_surrogates, seed=settings.seed)


def run_simulation(network: Network, *, T: float = 200.0, dt: float = 0.01, rtol: float = 1e-10,
                   atol: float = 1e-12, settings: MetricSettings | None = None) -> SimulationResult:
    """Integrate `network` (DOP853) and compute every metric of its positions."""
    settings = settings or MetricSettings()
    traj = simulate(network, T=T, dt=dt, rtol=rtol, atol=atol)
    ent = network.entrainment
    theta_zeta = ent.phase(traj.t) if ent is not None and ent.amplitude > 0 else None
    metrics = _measure(traj.t, traj.positions, settings, theta_zeta)
    return SimulationResult(network=network, trajectory=traj, metrics=metrics, settings=settings,
                            rtol=rtol, atol=atol)


def analyse_record(t: np.ndarray, positions: np.ndarray, names: tuple[str, ...],
                   settings: MetricSettings | None = None) -> RecordResult:
    """The paper's metrics for measured positions (M, N) sampled at times t."""
    settings = settings or MetricSettings()
    return RecordResult(t=t, positions=positions, names=names, settings=settings,
                        metrics=_measure(t, positions, settings, None))
