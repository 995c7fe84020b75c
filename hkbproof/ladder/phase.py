"""The phase rung: the network reduced to phases (Malkin's theorem; Kuramoto), for weak coupling.

The nodes are taken as near-identical: they share the limit cycle X(theta) and phase response
curve Z of the mean node (`cycles.limit_cycle` of the averaged parameters), and differ in
their frequencies w_i = 2 pi / T_i, each from node i's own limit cycle (the detuning, which
is what sets the threshold at weak coupling).  To first order in the scale s along the ray,

    theta_i' = w_i + s sum_j (a_ij / N_i) H(theta_j - theta_i),
    H(phi) = -<Z(theta) . psi_1(X(theta) - X(theta + phi))>_theta,

psi_1 the coupling's edge response at unit scale (`Coupling.edge_response`; every coupling
is linear in s along its ray), the average over one cycle; H(0) = 0.  H is computed on GRID
phases and kept as its first HARMONICS Fourier modes.  (With each node's own cycle in H
instead, H_ij(0) is not 0 where the amplitudes differ, and that first-order drift grows with
s and keeps psc from ever locking in the reduced model, against the simulations: the reduction
is not consistent for nodes that far apart, so the common cycle is used.)

A phase-locked state theta_i = W t + phi_i solves w_i + s sum_j H_ij(phi_j - phi_i) = W; it is
stable when the reduced Jacobian (d theta_i'/d theta_k) has every eigenvalue but the rotation's
zero in the left half-plane.  `locking_threshold` continues the locked state from strong
coupling (where it is near in-phase) down the ray until it disappears (a saddle-node: the
Newton iteration fails or the state loses stability) and bisects the last step: the least
scale with a stable locked state on that branch.  An estimate: the reduction holds for weak
coupling (s |H| small against w), and another branch could lock lower.

`kuramoto_bounds` is the check for the complete graph with H close to a sine: for theta_i' =
w_i + (K/n) sum_j sin(theta_j - theta_i), a locked state needs K >= n (w_max - w_min) / (2 (n - 1))
(the maximum and minimum equations subtracted) and K > w_max - w_min suffices (Dörfler &
Bullo 2011, Theorem 4.1), here with K = s h1 n / (n - 1) for H's first sine coefficient h1.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hkbproof.ladder.cycles import GRID, LimitCycle, Node, limit_cycle
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Network

HARMONICS = 16  # Fourier modes of H kept
NEWTON_TOL, NEWTON_STEPS = 1e-11, 40
STEP = 0.85  # the continuation's step down the ray (a factor)
BISECT = 30
START_TRIES = 40  # doublings of the starting scale before giving up


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class PhaseModel:
    """theta' = w + s sum_j (a_ij / N_i) H(theta_j - theta_i): `frequency` (n,), the directed
    edges (`source` i, `target` j, `weight` a_ij / N_i) and H as complex Fourier coefficients
    `modes` (HARMONICS + 1,): H(phi) = Re sum_k modes_k e^(i k phi) (k = 0 once, k > 0 twice)."""

    frequency: np.ndarray
    source: np.ndarray
    target: np.ndarray
    weight: np.ndarray
    modes: np.ndarray
    cycle: LimitCycle

    @property
    def n(self) -> int:
        return int(self.frequency.size)

    def _series(self, phi: np.ndarray, derivative: bool) -> np.ndarray:
        k = np.arange(self.modes.size)
        coef = self.modes * np.where(k == 0, 1.0, 2.0) * ((1j * k) if derivative else 1.0)
        return np.real(np.exp(1j * np.outer(phi, k)) @ coef)

    def h(self, phi: np.ndarray) -> np.ndarray:
        """H(phi) at each phase difference."""
        return self._series(np.asarray(phi, dtype=float), False)

    def dh(self, phi: np.ndarray) -> np.ndarray:
        """H'(phi) at each phase difference."""
        return self._series(np.asarray(phi, dtype=float), True)

    def rates(self, s: float, theta: np.ndarray) -> np.ndarray:
        """theta' of every node at phases theta."""
        out = self.frequency.copy()
        np.add.at(out, self.source, s * self.weight * self.h(theta[self.target] - theta[self.source]))
        return out

    def jacobian(self, s: float, theta: np.ndarray) -> np.ndarray:
        """d theta_i' / d theta_k (n, n): its rows sum to zero (a common shift changes nothing)."""
        d = s * self.weight * self.dh(theta[self.target] - theta[self.source])
        jac = np.zeros((self.n, self.n))
        np.add.at(jac, (self.source, self.target), d)
        np.add.at(jac, (self.source, self.source), -d)
        return jac

    @property
    def h1(self) -> float:
        """H's first sine coefficient: H(phi) ~ h1 sin(phi) + ..."""
        return float(-2 * np.imag(self.modes[1]))

    @property
    def sine_share(self) -> float:
        """The first sine's share of H's odd part, in the L2 norm (1: H's odd part is a sine)."""
        odd = np.abs(np.imag(self.modes[1:])) ** 2
        return float(np.sqrt(odd[0] / odd.sum())) if odd.sum() > 0 else 0.0


def interaction(cycle: LimitCycle, coupling: Coupling) -> np.ndarray:
    """H's Fourier modes (module docstring) for the unit coupling along the ray of `coupling`."""
    unit = coupling.with_scale(1.0)
    x, z = cycle.orbit, cycle.prc
    shift = (np.arange(GRID)[:, None] + np.arange(GRID)[None, :]) % GRID  # theta_m + phi_k
    p1, p2 = unit.edge_response(x[:, 0, None] - x[shift, 0], x[:, 1, None] - x[shift, 1])
    h = -(z[:, 0, None] * p1 + z[:, 1, None] * p2).mean(axis=0)
    return np.fft.rfft(h)[: HARMONICS + 1] / GRID


def phase_model(network: Network, coupling: Coupling) -> PhaseModel:
    """The reduced model of the module docstring for `network` along the ray of `coupling`.
    Raises InputError (from `limit_cycle`) for a node without a limit cycle."""
    cycle = limit_cycle(Node.of(network))
    adj = network.adjacency
    adj = adj.toarray() if hasattr(adj, "toarray") else np.asarray(adj)
    source, target = np.nonzero(adj)
    return PhaseModel(frequency=np.array([limit_cycle(Node.of(network, i)).frequency for i in range(network.N)]),
                      source=source, target=target, weight=adj[source, target] / network.neighbour_counts[source],
                      modes=interaction(cycle, coupling), cycle=cycle)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Locking:
    """The least scale with a stable locked state on the continued branch (None: none found),
    its phases and common frequency, and the branch: (scale, W, spread of the phases)."""

    scale: float | None
    phases: tuple[float, ...] | None
    frequency: float | None
    branch: tuple[tuple[float, float, float], ...]
    detail: str


def _solve(model: PhaseModel, s: float, guess: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Newton on (phi_1..phi_{n-1}, W) with phi_0 = 0; None when it does not converge."""
    y = np.concatenate([guess[1:] - guess[0], [float(model.rates(s, guess).mean())]])
    for _ in range(NEWTON_STEPS):
        theta = np.concatenate([[0.0], y[:-1]])
        f = model.rates(s, theta) - y[-1]
        if np.abs(f).max() < NEWTON_TOL * max(1.0, np.abs(model.frequency).max(), s * float(np.abs(model.modes).sum())):
            return theta, float(y[-1])
        jac = np.concatenate([model.jacobian(s, theta)[:, 1:], -np.ones((model.n, 1))], axis=1)
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            return None
        y = y + step * min(1.0, 0.5 / max(np.abs(step[:-1]).max(initial=0.0), 1e-300))
    return None


def _stable(model: PhaseModel, s: float, theta: np.ndarray) -> bool:
    ev = np.sort(np.linalg.eigvals(model.jacobian(s, theta)).real)[::-1]
    return bool(ev[1] < -1e-9) if model.n > 1 else True


def _locked(model: PhaseModel, s: float, guess: np.ndarray) -> tuple[np.ndarray, float] | None:
    found = _solve(model, s, guess)
    return found if found is not None and _stable(model, s, found[0]) else None


def locking_threshold(model: PhaseModel, s_start: float | None = None) -> Locking:
    """The continuation of the module docstring.  It starts where the in-phase guess converges
    to a stable locked state (s_start, or doubled from the spread of the frequencies over the
    coupling's typical slope until it does)."""
    if model.n < 2:
        return Locking(scale=0.0, phases=(0.0,), frequency=float(model.frequency[0]), branch=(), detail="one node")
    spread = float(np.ptp(model.frequency))
    slope = float(model.dh(np.zeros(1))[0])
    if slope <= 0:
        return Locking(scale=None, phases=None, frequency=None, branch=(),
                       detail="H'(0) <= 0: in-phase is not attracting in the reduced model")
    s = s_start or max(spread, 1e-6) / slope
    zero = np.zeros(model.n)
    for _ in range(START_TRIES):
        state = _locked(model, s, zero)
        if state is not None:
            break
        s *= 2.0
    else:
        return Locking(scale=None, phases=None, frequency=None, branch=(),
                       detail=f"no stable locked state near in-phase up to scale {s:.3g}")
    branch = [(s, state[1], float(np.ptp(state[0])))]
    while True:
        nxt = s * STEP
        found = _locked(model, nxt, state[0])
        if found is None:
            break
        s, state = nxt, found
        branch.append((s, state[1], float(np.ptp(state[0]))))
        if s < 1e-9:
            return Locking(scale=0.0, phases=tuple(state[0]), frequency=state[1], branch=tuple(branch),
                           detail="locked at every scale tried (identical frequencies)")
    lo, hi = s * STEP, s
    for _ in range(BISECT):
        mid = float(np.sqrt(lo * hi))
        found = _locked(model, mid, state[0])
        if found is None:
            lo = mid
        else:
            hi, state = mid, found
        if hi / lo - 1 < 1e-7:
            break
    branch.append((hi, state[1], float(np.ptp(state[0]))))
    return Locking(scale=hi, phases=tuple(state[0]), frequency=state[1], branch=tuple(branch),
                   detail="continued from near in-phase down to where it is lost (Newton fails or it turns unstable)")


@dataclasses.dataclass(frozen=True, kw_only=True)
class KuramotoCheck:
    """The pure-sine model of the module docstring (H replaced by h1 sin): its own continued
    threshold `scale` and Dörfler & Bullo's necessary and sufficient scales."""

    h1: float
    necessary: float
    sufficient: float
    scale: float | None
    sine_share: float

    @property
    def consistent(self) -> bool:
        """Does the continuation of the sine model land between the two bounds?"""
        return self.scale is not None and self.necessary * (1 - 1e-6) <= self.scale <= self.sufficient * (1 + 1e-6)


def kuramoto_bounds(model: PhaseModel) -> KuramotoCheck:
    """The check of the module docstring (for a complete unweighted graph: a_ij / N_i = 1 / (n - 1))."""
    n, h1 = model.n, model.h1
    spread = float(np.ptp(model.frequency))
    modes = np.zeros_like(model.modes)
    modes[1] = -0.5j * h1  # H(phi) = h1 sin(phi)
    lock = locking_threshold(dataclasses.replace(model, modes=modes))
    inf = float("inf")
    return KuramotoCheck(h1=h1, necessary=spread / (2 * h1) if h1 > 0 else inf,
                         sufficient=spread * (n - 1) / (n * h1) if h1 > 0 else inf, scale=lock.scale,
                         sine_share=model.sine_share)
