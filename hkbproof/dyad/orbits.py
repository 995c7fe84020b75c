"""Periodic orbits of a small network (a dyad) and their Floquet multipliers.

`settle` runs a state onto its attractor, `shoot` refines a periodic orbit by Newton's method
on the return to the section; `period` measures the return time to the section
x_{1,1} = 0 crossed downwards (node 1 at the top of its swing has x2 = 0; the section is the
same for every orbit of one dyad); `flow` integrates the variational equation
xi' = J(y(t)) xi over one period, J by central differences of the network's own vector field
(`model.field.compiled_field`, the model's field compiled, so every coupling is covered as
defined); the multipliers are the monodromy's eigenvalues, one of them 1 (the orbit's own
direction).  Everything here is an estimate: floating-point integration at tight tolerances.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from hkbproof.errors import DIVERGENCE_BOUND, InputError, SimulationDiverged
from hkbproof.model.field import compiled_field
from hkbproof.model.network import Network
from hkbproof.simulation.integrate import simulate

RTOL, ATOL = 1e-10, 1e-12
FD_STEP = 1e-6  # relative step of the central differences of the Jacobian
NEWTON_STEPS = 8
CLOSE = 1e-9  # |y(T) - y(0)| relative at which the orbit is taken as closed
LOCKED = 1e-4  # a settled start whose return mismatch exceeds this after Newton is drifting


def jacobian(field: Callable[[float, np.ndarray], np.ndarray], y: np.ndarray) -> np.ndarray:
    """dF/dy at y by central differences (2 n evaluations)."""
    n = y.size
    out = np.empty((n, n))
    for k in range(n):
        h = FD_STEP * max(1.0, abs(y[k]))
        e = np.zeros(n)
        e[k] = h
        out[:, k] = (field(0.0, y + e) - field(0.0, y - e)) / (2 * h)
    return out


def _bounded(t: float, y: np.ndarray) -> float:
    return DIVERGENCE_BOUND - float(np.max(np.abs(y)))


_bounded.terminal = True  # type: ignore[attr-defined]


def settle(network: Network, y0: np.ndarray, duration: float) -> np.ndarray:
    """The state near the end of `duration` from y0 (`simulation.integrate.simulate`, with its
    work budget and its finite-time growth check: SimulationDiverged if the state runs away)."""
    run = simulate(network.replace(x0=np.asarray(y0).reshape(network.N, 2)), T=duration, dt=duration / 10,
                   rtol=1e-9, atol=1e-11)
    return np.asarray(run.x[-1]).reshape(-1)


def crossings(network: Network, y0: np.ndarray, duration: float, node: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Times and states at which node `node`'s position crosses 0 downwards within `duration`."""
    def down(t: float, y: np.ndarray) -> float:
        return float(y[2 * node])

    down.direction = -1  # type: ignore[attr-defined]
    sol = solve_ivp(compiled_field(network), (0.0, duration), y0, method="DOP853", rtol=RTOL, atol=ATOL,
                    events=[down, _bounded])
    if sol.status == 1 and sol.t_events[1].size:
        raise SimulationDiverged(float(sol.t_events[1][0]), DIVERGENCE_BOUND)
    return np.asarray(sol.t_events[0]), np.asarray(sol.y_events[0])


def period(network: Network, y0: np.ndarray, guess: float) -> tuple[float, np.ndarray, float]:
    """(T, the state on the section, the mismatch |y(T) - y(0)| relative) of the orbit through
    y0's attractor: from the second section crossing to the next one."""
    t, ys = crossings(network, y0, 4.5 * guess)
    if t.size < 3:
        raise InputError("dyad: no periodic motion (the first node does not swing through 0)")
    T = float(t[2] - t[1])
    return T, ys[1], float(np.linalg.norm(ys[2] - ys[1])) / max(float(np.linalg.norm(ys[1])), 1e-300)


def flow(network: Network, y0: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(y(T), dy(T)/dy0) from y0: over one period of an orbit through y0, its monodromy."""
    field = compiled_field(network)
    n = y0.size

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        y, m = z[:n], z[n:].reshape(n, n)
        return np.concatenate([field(t, y), (jacobian(field, y) @ m).reshape(-1)])

    sol = solve_ivp(rhs, (0.0, T), np.concatenate([y0, np.eye(n).reshape(-1)]), method="DOP853", rtol=RTOL,
                    atol=ATOL)
    return np.asarray(sol.y[:n, -1]), np.asarray(sol.y[n:, -1]).reshape(n, n)


def shoot(network: Network, y: np.ndarray, T: float, basis: np.ndarray | None = None
          ) -> tuple[np.ndarray, float, np.ndarray, float] | None:
    """The periodic orbit through the section x_{1,1} = 0 near (y, T), by Newton's method on
    the return (unknowns: the state on the section and the period; equations: one period later
    the state is back, and it lies on the section): (state, period, monodromy), or None when
    Newton leaves the orbit it started near or the orbit does not close within LOCKED; and the
    closure |y(T) - y| / |y| of the orbit returned.
    `basis` (n, k), orthonormal columns: the state moves only in y + span(basis), an invariant
    subspace such as a dyad's anti-phase plane, so that a multiplier near 1 transverse to it
    (where the orbit loses its stability) leaves Newton's equations regular."""
    field = compiled_field(network)
    e = np.eye(y.size) if basis is None else np.asarray(basis, dtype=float)
    k = e.shape[1]
    t_first = T
    for _ in range(NEWTON_STEPS):
        yT, m = flow(network, y, T)
        if not (np.all(np.isfinite(yT)) and np.all(np.isfinite(m))):
            return None  # the orbit ran away within a period: no periodic orbit from here
        r = yT - y
        closure = float(np.linalg.norm(r)) / max(float(np.linalg.norm(y)), 1e-300)
        if closure <= CLOSE:
            return y, T, m, closure
        jac = np.zeros((k + 1, k + 1))
        jac[:k, :k] = e.T @ (m - np.eye(y.size)) @ e
        jac[:k, k] = e.T @ field(0.0, yT)
        jac[k, :k] = e[0]  # stay on the section x_{1,1} = 0
        step = np.linalg.lstsq(jac, -np.concatenate([e.T @ r, [y[0]]]), rcond=None)[0]
        y, T = y + e @ step[:k], T + float(step[k])
        if not (np.all(np.isfinite(y)) and 0.5 * t_first < T < 2 * t_first):
            return None
    yT, m = flow(network, y, T)
    if not (np.all(np.isfinite(yT)) and np.all(np.isfinite(m))):
        return None
    closure = float(np.linalg.norm(yT - y)) / max(float(np.linalg.norm(y)), 1e-300)
    return None if closure > LOCKED else (y, T, m, closure)
