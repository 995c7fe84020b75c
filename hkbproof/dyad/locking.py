"""The phase-locked states of any two coupled nodes (`hkbproof dyad`): from STARTS initial
relative phases the dyad runs SETTLE_PERIODS periods, the periodic orbit it approaches is
refined by Newton's method on the return to the section x_{1,1} = 0 (unknowns: the state on the
section and the period; equations: one period later the state is back), and its Floquet
multipliers are the eigenvalues of the converged monodromy: one is 1 (the orbit's direction),
the state is stable when every other lies inside the unit circle.  The relative phase is
360 (t_2 - t_1) / T degrees, t_k the times at which node k's position crosses 0 downwards (so
a positive phase means node 1 leads), wrapped into (-180, 180].  A start from which no orbit
closes is drifting (no locking from there).  Orbits closer than MERGE_DEG are one.  Estimates.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hkbproof import progress
from hkbproof.dyad.orbits import crossings, settle, shoot
from hkbproof.dyad.transition import averaged_amplitude
from hkbproof.errors import InputError, SimulationDiverged, WorkBudgetExceeded
from hkbproof.model.network import Network

STARTS = 8
SETTLE_PERIODS = 100
MERGE_DEG = 1.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Locked:
    """A phase-locked periodic orbit of the dyad."""

    relative_phase_deg: float
    period: float
    multipliers: np.ndarray  # all four, the trivial one first
    starts: int  # how many of the starts reached it

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers[1:])) < 1)

    def to_dict(self) -> dict[str, object]:
        return {"relative_phase_deg": self.relative_phase_deg, "period": self.period,
                "frequency": 2 * math.pi / self.period, "stable": self.stable, "starts": self.starts,
                "multipliers": [{"re": float(m.real), "im": float(m.imag), "modulus": float(abs(m))}
                                for m in self.multipliers]}


@dataclasses.dataclass(frozen=True, kw_only=True)
class DyadStates:
    network: Network
    locked: tuple[Locked, ...]
    drifting: int  # starts from which no orbit closed
    diverged: int  # starts from which the state ran away (or the integration gave up)

    def to_dict(self) -> dict[str, object]:
        return {"locked": [s.to_dict() for s in self.locked], "drifting_starts": self.drifting,
                "diverged_starts": self.diverged, "starts": STARTS}


def _amplitude(net: Network, k: int) -> float:
    r = averaged_amplitude(*(float(getattr(net, p)[k]) for p in ("alpha", "beta", "gamma", "omega")))
    return max(r, 1e-3)  # a start off the origin even for a node with (nearly) no cycle


def _start(net: Network, phase: float) -> np.ndarray:
    r0, r1, w1 = _amplitude(net, 0), _amplitude(net, 1), float(net.omega[1])
    return np.array([r0, 0.0, r1 * math.cos(phase), -r1 * w1 * math.sin(phase)])


def _on_section(net: Network, y: np.ndarray, guess: float) -> tuple[np.ndarray, float] | None:
    t, ys = crossings(net, y, 3.5 * guess)
    return None if t.size < 3 else (ys[1], float(t[2] - t[1]))


def _relative_phase(net: Network, y: np.ndarray, T: float) -> float:
    t2, _ = crossings(net, y, 1.999 * T, node=1)
    lag = float(t2[0]) if t2.size else 0.0  # node 1 crosses at t = 0 (on the section)
    deg = 360.0 * lag / T
    deg = (deg + 180.0) % 360.0 - 180.0
    return 180.0 if deg <= -180.0 else deg


def dyad_states(network: Network) -> DyadStates:
    """The locked states of a two-node network (see the module docstring)."""
    if network.N != 2:
        raise InputError(f"dyad: the network must have two nodes, it has {network.N}")
    if network.entrainment is not None:
        raise InputError("dyad: the network is entrained; the locked states here are of the two people alone")
    guess = 2 * math.pi / float(np.min(network.omega))
    found: list[Locked] = []
    drifting = diverged = 0
    for k, phase in enumerate(np.linspace(0.0, 2 * math.pi, STARTS, endpoint=False)):
        progress.step("dyad: locked states", k + 1, STARTS)
        try:
            y = settle(network, _start(network, float(phase)), SETTLE_PERIODS * guess)
            first = _on_section(network, y, guess)
            orbit = None if first is None else shoot(network, *first)
        except (SimulationDiverged, WorkBudgetExceeded):
            diverged += 1
            continue
        if orbit is None:
            drifting += 1
            continue
        y, T, m, _ = orbit
        mult = np.linalg.eigvals(m)
        trivial = int(np.argmin(np.abs(mult - 1)))
        mult = np.concatenate([[mult[trivial]], np.delete(mult, trivial)])
        deg = _relative_phase(network, y, T)
        same = next((i for i, s in enumerate(found)
                     if abs((s.relative_phase_deg - deg + 180) % 360 - 180) < MERGE_DEG), None)
        if same is None:
            found.append(Locked(relative_phase_deg=deg, period=T, multipliers=mult, starts=1))
        else:
            found[same] = dataclasses.replace(found[same], starts=found[same].starts + 1)
    found.sort(key=lambda s: abs(s.relative_phase_deg))
    return DyadStates(network=network, locked=tuple(found), drifting=drifting, diverged=diverged)
