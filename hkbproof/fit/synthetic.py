"""Recordings simulated from known networks, and how well `fit` recovers them.

`synthetic_samples` is what a motion-capture export of a known network would look like:
the network integrated by DOP853, each person's position read at jittered times t_k =
k / rate + U(-jitter, jitter) (a not-a-knot cubic spline through the integrator's output
every 1 / rate s), plus white measurement noise of standard deviation `noise` times the
person's amplitude (sqrt(2) times the rms of the mean-removed position, a sinusoid's
amplitude), seeded.  `identifiability_study` fits such recordings over a grid of record
lengths and noise levels and tabulates what is recovered: the protocol, omega, alpha, beta,
gamma and the coupling strengths (relative errors), and the fitted network's rho_g.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from hkbproof import paper
from hkbproof.data.preprocess import resample
from hkbproof.data.recordings import Recording, from_samples
from hkbproof.fit.estimate import FitResult, FitSettings, fit_recording
from hkbproof.io import load_network
from hkbproof.model.network import PARAMETER_NAMES, Network
from hkbproof.simulation.integrate import simulate


def synthetic_samples(network: Network, *, T: float, rate: float = 100.0, noise: float = 0.02,
                      jitter: float = 1e-3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(times (M,), positions (M, N)) as recorded: jittered times, noisy positions."""
    if not 0 <= jitter < 0.5 / rate:
        raise ValueError("jitter must be below half a sampling step")
    traj = simulate(network, T=T, dt=1.0 / rate)
    rng = np.random.default_rng(seed)
    t = traj.t + rng.uniform(-jitter, jitter, traj.t.size)
    t = np.clip(t, 0.0, traj.t[-1])
    x = resample(traj.t, traj.positions, t)
    amplitude = np.sqrt(2) * x.std(axis=0)
    return t, x + noise * amplitude * rng.standard_normal(x.shape)


def person_names(network: Network) -> tuple[str, ...]:
    return tuple(f"p{nid}" for nid in network.node_ids)


def synthetic_recording(network: Network, *, T: float, rate: float = 100.0, noise: float = 0.02,
                        jitter: float = 1e-3, seed: int = 0) -> Recording:
    """A Recording of `network` as `read_recording(..., resample_hz=rate)` would return it."""
    t, x = synthetic_samples(network, T=T, rate=rate, noise=noise, jitter=jitter, seed=seed)
    return from_samples(t, x, person_names(network), source=f"synthetic {network.coupling.describe()}",
                        resample_hz=rate if jitter else None)


def csv_text(t: np.ndarray, positions: np.ndarray, names: Sequence[str], digits: int = 6) -> str:
    """A wide CSV (time, then one column per person) as an export would write it."""
    lines = [",".join(["time", *names])]
    lines += [",".join(f"{v:.{digits}f}" for v in (ti, *row)) for ti, row in zip(t, positions, strict=True)]
    return "\n".join(lines) + "\n"


def true_network(kind: str) -> Network:
    """paper-6 (Table 6nodesTable, complete graph) with the paper's coupling of this kind
    (Table rhoKcomp: strengths 0.15, HKB a = b = -1)."""
    return load_network("paper-6").replace(coupling=paper.default_coupling(kind), name=f"paper-6 {kind}")


# ---------------------------------------------------------------- recovery

def _rel(est: float, true: float) -> float:
    return abs(est - true) / abs(true) if true else abs(est)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Recovery:
    """What one fit of one synthetic recording recovered."""

    kind: str
    T: float
    noise: float
    window_fraction: float  # of the shortest period: the Savitzky-Golay window
    chosen: str
    omega_error: float  # max over people of |omega_fit / omega - 1|
    alpha_error: float  # medians over people of the relative errors
    beta_error: float
    gamma_error: float
    strength_error: float | None  # max relative error over the strengths the data identify
    not_identifiable: int  # node parameters and strengths the fit marked not identifiable
    rho_g_measured: float
    rho_g_fitted: float | None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def recovery(truth: Network, res: FitResult, noise: float) -> Recovery:
    """Compare the fit `res` of a recording of `truth` with the truth."""
    nodes = res.result.nodes
    errs = {p: np.array([_rel(n.params[p].value, float(getattr(truth, p)[i])) for i, n in enumerate(nodes)])
            for p in PARAMETER_NAMES}
    strength = None
    if res.chosen == truth.coupling.kind and truth.coupling.parameters:
        true_s = truth.coupling.strengths()
        strength = max((_rel(e.value, true_s[k]) for k, e in res.result.strengths.items()
                        if k not in type(truth.coupling).fixed), default=None)
    missing = sum(not e.identifiable for n in nodes for e in n.params.values())
    missing += sum(not e.identifiable and not e.note.startswith("set by") for e in res.result.strengths.values())
    return Recovery(kind=truth.coupling.kind, T=res.recording.duration, noise=noise,
                    window_fraction=res.settings.period_fraction, chosen=res.chosen,
                    omega_error=float(errs["omega"].max()), alpha_error=float(np.median(errs["alpha"])),
                    beta_error=float(np.median(errs["beta"])), gamma_error=float(np.median(errs["gamma"])),
                    strength_error=strength, not_identifiable=int(missing),
                    rho_g_measured=res.measured.rho_g_mean,
                    rho_g_fitted=None if res.fitted is None else res.fitted.metrics.rho_g_mean)


def identifiability_study(*, kinds: Sequence[str] = ("nc", "fsc", "psc", "hkb"),
                          lengths: Sequence[float] = (30.0, 60.0, 120.0), noises: Sequence[float] = (0.0, 0.02, 0.05),
                          fractions: Sequence[float] = (0.25,), rate: float = 100.0, jitter: float = 1e-3,
                          seed: int = 0) -> tuple[Recovery, ...]:
    """Fit synthetic recordings of paper-6 under each protocol for every record length, noise
    level and Savitzky-Golay window (a fraction of the shortest period), seeded, and tabulate
    what is recovered."""
    rows = []
    for kind in kinds:
        truth = true_network(kind)
        for T in lengths:
            for noise in noises:
                rec = synthetic_recording(truth, T=T, rate=rate, noise=noise, jitter=jitter, seed=seed)
                rows += [recovery(truth, fit_recording(rec, settings=FitSettings(period_fraction=f)), noise)
                         for f in fractions]
    return tuple(rows)
