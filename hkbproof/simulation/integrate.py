"""Accurate integration of a network (scipy solve_ivp, DOP853, on the field compiled in
`model.field`) and what is read off a run: the error norm eta(t) of eq. gbseqdef, the average
trajectory and the trajectory bounds p_M, v_M used by the QUAD corollary (eq. boundM)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from scipy.integrate import solve_ivp

from hkbproof import progress
from hkbproof.errors import DIVERGENCE_BOUND, InputError, SimulationDiverged, WorkBudgetExceeded
from hkbproof.model.field import compiled_field
from hkbproof.model.network import Network

# right-hand-side evaluations allowed per run: the paper's networks need about 100 per second of
# simulated time, strongly coupled ones a few thousand; stiff extreme inputs stop within seconds
BUDGET_BASE = 500_000
BUDGET_PER_SECOND = 500
MAX_OUTPUT_BYTES = 2 * 2**30
# finite-time growth: looked for every WATCH evaluations; a run whose time advanced per evaluation
# fell below COLLAPSE of its first look's, whose largest |x| over a look is GROWTH-fold the first
# look's and has risen by RISE at each of the last RISING looks is blowing up (the step shrinks as
# the state runs away), not merely stiff (stiff and bounded: the size levels off)
WATCH = 2000
COLLAPSE = 0.01
GROWTH = 10.0
RISE = 1.02
RISING = 3


def record_length(T: float, dt: float) -> int:
    """N_T = T / dt, the samples of a record of duration T at sampling period dt, the paper's
    convention (sec. metrics: N_T samples, Delta T := T / N_T), the inputs checked.  They fall
    on t_i = i dt, i = 0 .. N_T - 1 (`record_times`), so the record covers [0, T) and t = T,
    the first sample of the next period of its DFT, is not in it.  Every simulation in hkbproof
    samples on this grid (`simulate`, the sweep kernels through `kernels.steps`)."""
    if not (np.isfinite(T) and T > 0):
        raise InputError(f"T: must be a positive finite duration, got {T}")
    if not (np.isfinite(dt) and 0 < dt <= T / 10):
        raise InputError(f"dt: must be positive and at most T/10, got {dt}")
    return round(T / dt)


def record_times(T: float, dt: float) -> np.ndarray:
    """t_i = i dt, i = 0 .. N_T - 1: the sample times of `record_length`."""
    return np.arange(record_length(T, dt)) * dt


class _Budget(Exception):
    def __init__(self, t: float) -> None:
        self.t = t


class _Growth(Exception):
    def __init__(self, t: float, y: np.ndarray) -> None:
        self.t, self.y = t, y


class _Watch:
    """The right-hand side's evaluations counted against the work budget, and looked at every
    WATCH of them for finite-time growth (see WATCH)."""

    def __init__(self, budget: float) -> None:
        self.budget, self.calls = budget, 0
        self.t_look, self.first_rate, self.rate, self.window_peak = 0.0, 0.0, 0.0, 0.0
        self.peaks: list[float] = []  # the largest |x| over each look
        self.last: tuple[float, np.ndarray] | None = None

    def __call__(self, t: float, y: np.ndarray, peak: float) -> None:
        """One evaluation at (t, y), peak = max |y| (NaN ignored), as the compiled field returns it."""
        self.calls += 1
        if self.calls > self.budget:
            raise _Budget(t)
        self.window_peak = max(self.window_peak, peak)
        self.last = (t, y)
        if self.calls % WATCH:
            return
        self.rate, self.t_look = (t - self.t_look) / WATCH, t
        self.peaks.append(self.window_peak)
        self.window_peak = 0.0
        if len(self.peaks) == 1:
            self.first_rate = self.rate
        elif self.growing():
            raise _Growth(t, y)

    def growing(self) -> bool:
        """The state runs away: the step has collapsed while |x| keeps rising far above its start."""
        recent = self.peaks[-RISING - 1:]
        return (len(recent) == RISING + 1 and self.rate < COLLAPSE * self.first_rate
                and recent[-1] > GROWTH * max(self.peaks[0], 1e-300)
                and all(b > RISE * a for a, b in itertools.pairwise(recent)))


def _diverged(network: Network, t: float, y: np.ndarray, bound: float, how: str | None = None) -> SimulationDiverged:
    """The error naming the time, the largest |x| and its node."""
    a = np.abs(np.nan_to_num(y, nan=np.inf))
    k = int(np.argmax(a))
    return SimulationDiverged(t, bound, norm=float(a[k]), node=str(network.node_ids[k // 2]), how=how)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Trajectory:
    """t of shape (M,) on a uniform grid; x of shape (M, N, 2) (position, velocity)."""

    t: np.ndarray
    x: np.ndarray

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.x.ndim != 3 or self.x.shape[0] != self.t.size or self.x.shape[2] != 2:
            raise ValueError(f"Trajectory: t {self.t.shape} and x {self.x.shape} do not match (M,), (M, N, 2)")
        for arr in (self.t, self.x):
            arr.setflags(write=False)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def duration(self) -> float:
        """T = N_T dt, the duration of the record (its last sample is at T - dt)."""
        return self.t.size * self.dt

    @property
    def positions(self) -> np.ndarray:
        """x_i1(t), shape (M, N): the signals the phase metrics are computed from."""
        return self.x[:, :, 0]


def simulate(
    network: Network,
    *,
    T: float = 200.0,
    dt: float = 0.01,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "DOP853",
    bound: float = DIVERGENCE_BOUND,
) -> Trajectory:
    """Integrate eq. networkeq from network.x0, output on the record's grid (`record_times`:
    every dt over [0, T), N_T = T / dt samples).

    Raises SimulationDiverged if a state becomes non-finite or exceeds `bound` (default
    DIVERGENCE_BOUND) in modulus, WorkBudgetExceeded when the integration needs more than BUDGET_BASE +
    BUDGET_PER_SECOND T evaluations of the field (stiff extreme inputs), InputError when the
    output grid would not fit in memory."""
    n_samples = record_length(T, dt)
    if not (0 < rtol < 1 and 0 < atol < 1):
        raise InputError(f"rtol, atol: must lie in (0, 1), got {rtol}, {atol}")
    if n_samples * network.N * 2 * 8 > MAX_OUTPUT_BYTES:
        raise InputError(f"T, dt: {n_samples:.3g} samples of {network.N} nodes would need "
                         f"{n_samples * network.N * 16 / 2**30:.3g} GB; shorten T or coarsen dt")
    t_eval = record_times(T, dt)
    progress.step("simulating", detail=f"{network.N} nodes, T = {T:g} s, {network.coupling.kind}")
    budget = BUDGET_BASE + BUDGET_PER_SECOND * T
    field = compiled_field(network)
    watch = _Watch(budget)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(y.size)
        watch(t, y, field.into(t, y, out))
        return out

    def blowup(t: float, y: np.ndarray) -> float:
        return bound - float(np.max(np.abs(y))) if np.all(np.isfinite(y)) else -1.0

    blowup.terminal = True  # type: ignore[attr-defined]
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            sol = solve_ivp(rhs, (0.0, t_eval[-1]), network.x0.reshape(-1),
                            method=method, t_eval=t_eval, rtol=rtol, atol=atol, events=blowup)
        except _Growth as stop:
            raise _diverged(network, stop.t, stop.y, bound, how="the state runs away while the step size collapses "
                            "(finite-time growth)") from None
        except _Budget as stop:
            if watch.last is not None and watch.growing():
                raise _diverged(network, stop.t, watch.last[1], bound, how="the state runs away while the step "
                                "size collapses (finite-time growth)") from None
            raise WorkBudgetExceeded(
                f"integration stopped at t = {stop.t:.4g} s of {T:g} s after {budget:.3g} evaluations (the work "
                "budget): the network is too stiff for these parameters (very large alpha, beta, omega or "
                "coupling)") from None
    if sol.status != 0 or sol.t.size < t_eval.size:  # the bound event fired, or the solver failed
        if sol.t_events and sol.t_events[0].size:
            raise _diverged(network, float(sol.t_events[0][0]), sol.y_events[0][0], bound)
        t_bad, y_bad = watch.last if watch.last is not None else (0.0, network.x0.reshape(-1))
        raise _diverged(network, t_bad, y_bad, bound)
    x = sol.y.T.reshape(t_eval.size, network.N, 2)
    return Trajectory(t=t_eval, x=np.ascontiguousarray(x))


def average_trajectory(traj: Trajectory) -> np.ndarray:
    """x_bar(t) = (1/N) sum_j x_j(t), shape (M, 2)."""
    return traj.x.mean(axis=1)


def eta_of(x: np.ndarray) -> np.ndarray:
    """eta(t) = ||e(t)||_2 with e_i = x_i - x_bar (eq. gbseqdef) for states x (M, N, 2), shape (M,)."""
    e = x - x.mean(axis=1, keepdims=True)
    return np.sqrt((e**2).sum(axis=(1, 2)))


def eta(traj: Trajectory) -> np.ndarray:
    """eta(t) of a trajectory (`eta_of` its states)."""
    return eta_of(traj.x)


def eta_tail_max(traj: Trajectory) -> float:
    """max of eta over the last half of the record: the measured 'lim eta'."""
    e = eta(traj)
    return float(e[e.size // 2:].max())


def trajectory_bounds(traj: Trajectory) -> tuple[float, float]:
    """(p_M, v_M) = (max_i sup_t |x_i1|, max_i sup_t |x_i2|) over the record."""
    return float(np.abs(traj.x[:, :, 0]).max()), float(np.abs(traj.x[:, :, 1]).max())
