"""One experiment, simulated or measured: a record of positions and the metrics read off it.

`run_simulation` integrates a network accurately and measures it; `analyse_record` measures a
`Recording` of movement data (e.g. rocking-chair positions from a CSV file).  Both return
results that the `simulate` and `metrics` commands render the same way.  Velocity phases use
the exact velocity of a simulation and the Savitzky-Golay velocity of a record
(`data.preprocess.derivatives`, window a quarter of the shortest movement period)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof.data import preprocess
from hkbproof.data.recordings import Recording
from hkbproof.errors import InputError
from hkbproof.model.network import Network
from hkbproof.simulation.integrate import Trajectory, eta, eta_tail_max, simulate, trajectory_bounds
from hkbproof.simulation.metrics import CENTERS, SyncMetrics, sync_metrics

PHASE_SOURCES = ("position", "velocity")


@dataclasses.dataclass(frozen=True, kw_only=True)
class MetricSettings:
    """How phases are read: from the positions (the paper) or the velocities; drop the first
    `discard` seconds after the Hilbert transform; `n_surrogates` > 0 adds a chance level for
    rho_g and surrogate p-values (seeded), judged at `level`; `window` > 0 s adds rho_g(t)
    with mean relative phases over a sliding window; `center` is what is removed from each
    signal before its analytic signal (`metrics.centred`: mean, as the paper; linear; none)."""

    discard: float = 0.0
    n_surrogates: int = 0
    seed: int = 0
    phase: str = "position"
    window: float = 0.0
    level: float = 0.05
    center: str = "mean"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.discard) and self.discard >= 0):
            raise InputError(f"discard: must be a non-negative time, got {self.discard}")
        if self.n_surrogates < 0:
            raise InputError(f"surrogates: must be non-negative, got {self.n_surrogates}")
        if self.phase not in PHASE_SOURCES:
            raise InputError(f"phase: expected one of {', '.join(PHASE_SOURCES)}, got {self.phase!r}")
        if not (np.isfinite(self.window) and self.window >= 0):
            raise InputError(f"window: must be a non-negative time, got {self.window}")
        if self.center not in CENTERS:
            raise InputError(f"center: expected one of {', '.join(CENTERS)}, got {self.center!r}")
        if not 0 < self.level < 1:
            raise InputError(f"level: expected a significance level in (0, 1), got {self.level}")


def relative_dict(metrics: SyncMetrics, names: tuple[str, ...]) -> dict[str, Any]:
    """The relative phases per pair and against the group, named by the people's ids."""
    return {} if metrics.relative is None else metrics.relative.to_dict(names)


def window_files(metrics: SyncMetrics, names: tuple[str, ...], t: np.ndarray, stem: str) -> dict[str, str]:
    """{stem_windows.csv: the tidy table of the consecutive windows} when a window was asked for."""
    if metrics.windows is None:
        return {}
    skip = t.size - metrics.rho_g_t.size  # the discarded samples
    return {f"{stem}_windows.csv": metrics.windows.csv_text(names, float(t[skip]), float(t[1] - t[0]))}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class RecordResult:
    """Metrics of a measured record (no model behind it)."""

    recording: Recording
    metrics: SyncMetrics
    settings: MetricSettings

    @property
    def t(self) -> np.ndarray:
        return self.recording.t

    @property
    def positions(self) -> np.ndarray:
        return self.recording.positions

    @property
    def names(self) -> tuple[str, ...]:
        return self.recording.names

    @property
    def dt(self) -> float:
        return self.recording.dt

    def window_files(self, stem: str) -> dict[str, str]:
        return window_files(self.metrics, self.names, self.t, stem)

    def to_dict(self) -> dict[str, Any]:
        return {"names": list(self.names), **self.metrics.to_dict(), **relative_dict(self.metrics, self.names),
                "T": self.recording.duration,
                "dt": self.dt, "units": self.recording.units, "history": list(self.recording.history),
                "discard": self.settings.discard, "n_surrogates": self.settings.n_surrogates,
                "seed": self.settings.seed, "level": self.settings.level}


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

    def window_files(self, stem: str) -> dict[str, str]:
        return window_files(self.metrics, tuple(str(i) for i in self.network.node_ids), self.trajectory.t, stem)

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
            **relative_dict(self.metrics, tuple(str(i) for i in self.network.node_ids)),
            "eta_tail_max": self.eta_tail_max,
            "p_M": p_m,
            "v_M": v_m,
            "coupling": self.network.coupling.to_dict(),
            "entrainment": None if ent is None else ent.to_dict(),
            "T": self.trajectory.duration,
            "dt": self.trajectory.dt,
            "integrator": {"method": "DOP853", "rtol": self.rtol, "atol": self.atol},
            "discard": self.settings.discard,
            "n_surrogates": self.settings.n_surrogates,
            "seed": self.settings.seed,
        }


def _measure(t: np.ndarray, signals: np.ndarray, settings: MetricSettings,
             theta_zeta: np.ndarray | None) -> SyncMetrics:
    dt = float(t[1] - t[0])
    skip = round(settings.discard / dt)
    if signals.shape[0] - skip < 10:
        raise InputError(f"discard: {settings.discard} s leaves fewer than 10 samples of the record")
    window = 0
    if settings.window:
        window = 2 * round(settings.window / dt / 2) + 1
        if window >= signals.shape[0] - skip:
            raise InputError(f"window: {settings.window:g} s is not shorter than the record")
    return sync_metrics(signals, theta_zeta=theta_zeta, discard=skip, n_surrogates=settings.n_surrogates,
                        seed=settings.seed, window=window, dt=dt, phase_source=settings.phase,
                        center=settings.center, block=round(settings.window / dt))


def run_simulation(network: Network, *, T: float = 200.0, dt: float = 0.01, rtol: float = 1e-10,
                   atol: float = 1e-12, settings: MetricSettings | None = None) -> SimulationResult:
    """Integrate `network` (DOP853) and compute every metric of its positions."""
    settings = settings or MetricSettings()
    traj = simulate(network, T=T, dt=dt, rtol=rtol, atol=atol)
    ent = network.entrainment
    theta_zeta = ent.angle(traj.t) if ent is not None and ent.amplitude > 0 else None
    signals = traj.positions if settings.phase == "position" else traj.x[:, :, 1]
    metrics = _measure(traj.t, signals, settings, theta_zeta)
    return SimulationResult(network=network, trajectory=traj, metrics=metrics, settings=settings,
                            rtol=rtol, atol=atol)


def record_velocities(recording: Recording) -> np.ndarray:
    """Savitzky-Golay velocities (M, N) of a record, window a quarter of the shortest period."""
    freqs = preprocess.movement_frequencies(recording.positions, recording.dt)
    window = preprocess.savgol_window(freqs, recording.dt)
    return preprocess.derivatives(recording.positions, recording.dt, window).velocity


def analyse_record(recording: Recording, settings: MetricSettings | None = None) -> RecordResult:
    """The paper's metrics for a measured record (positions, or velocities when asked)."""
    settings = settings or MetricSettings()
    signals = recording.positions if settings.phase == "position" else record_velocities(recording)
    return RecordResult(recording=recording, settings=settings,
                        metrics=_measure(recording.t, signals, settings, None))
