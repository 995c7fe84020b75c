"""What `hkbproof bounds` reports: the proof (`bounds.prove.prove_bounds`), a simulation from x0 to
measure how tight the proven box is, and, for the figures, trajectories started on the
boundary of the proven set."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from hkbproof.bounds.prove import ProvenBounds, prove_bounds
from hkbproof.errors import SimulationDiverged, WorkBudgetExceeded
from hkbproof.model.couplings import HKBCoupling
from hkbproof.model.network import Network
from hkbproof.simulation.integrate import Trajectory, simulate
from hkbproof.status import Status, describe, is_certified


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class BoundsStudy:
    """`bounds` and the run from x0 on `simulate`'s grid over [0, T) (`trajectory` None when it
    diverged, then `diverged` says when); `seconds` is the wall time of the proof alone."""

    network: Network
    bounds: ProvenBounds
    T: float
    trajectory: Trajectory | None
    diverged: str | None
    seconds: float

    @property
    def status(self) -> Status:
        return "proven" if self.bounds.proven else "none"

    @property
    def simulated(self) -> tuple[float, float] | None:
        """(p_M, v_M): the sup of |x_i1| and |x_i2| over the nodes and the run from x0."""
        if self.trajectory is None:
            return None
        x = self.trajectory.x
        return float(np.abs(x[..., 0]).max()), float(np.abs(x[..., 1]).max())

    def node_simulated(self) -> list[tuple[float, float]] | None:
        if self.trajectory is None:
            return None
        x = np.abs(self.trajectory.x)
        return [(float(x[:, i, 0].max()), float(x[:, i, 1].max())) for i in range(self.network.N)]

    @property
    def tightness(self) -> tuple[float, float] | None:
        """Proven box over the simulated sup, per component (>= 1 when the run starts in the set)."""
        sim, box = self.simulated, self.bounds.box
        if sim is None or box is None:
            return None
        return box.x1_max / sim[0], box.x2_max / sim[1]

    @property
    def velocity_tightness(self) -> float | None:
        """The proven v_M (the box's, or the velocity strip's alone) over the simulated one."""
        sim, v = self.simulated, self.bounds.velocity_bound
        return None if sim is None or v is None else v / sim[1]

    def stayed_inside(self) -> bool | None:
        """Did the run from x0 stay in the proven set (a consistency check, not part of the proof)?"""
        if self.trajectory is None or not self.bounds.proven or not self.bounds.contains_x0:
            return None
        x = self.trajectory.x
        return bool(self.bounds.level_ratio(x[:: max(1, x.shape[0] // 2000)]) <= 1.0)  # every sample at once

    def product_obstruction(self) -> list[dict[str, Any]] | None:
        """Why no product of node sets can be forward invariant under the HKB coupling (eq.
        gshkbc), read off the run from x0 (an estimate: it trusts the simulated orbits).

        A forward-invariant product set that contains x0 contains the whole run, so node i's
        set reaches the positive x1-axis at some x1* >= X_i, the rightmost crossing of its
        orbit.  At (x1*, 0) its velocity equation is x2' = -omega_i^2 x1* + zeta + u_i2 with
        u_i2 = -(c/N_i) sum_j a_ij (a + b (x1* - y_j1)^2) y_j2 for the neighbours' states y_j
        anywhere in their sets (so on their orbits).  If u_i2 can exceed omega_i^2 x1* + A for
        every x1* >= X_i, x2' takes both signs there and the flow leaves the set through the
        boundary near (x1*, 0) (Nagumo's condition fails), whatever the set's shape."""
        cp = self.network.coupling
        if self.trajectory is None or not isinstance(cp, HKBCoupling) or self.bounds.proven:
            return None
        from hkbproof.bounds.sets import node_data

        half = self.trajectory.x[self.trajectory.x.shape[0] // 2:]
        out = []
        for nd in node_data(self.network):
            orbit = half[:, nd.index]
            near = orbit[(np.abs(orbit[:, 1]) < 0.02 * np.abs(orbit[:, 1]).max()) & (orbit[:, 0] > 0), 0]
            if near.size == 0:
                continue
            start = float(near.max())
            xs = np.linspace(start, start + 20 * max(1.0, start), 1000)
            push = np.zeros_like(xs)
            for j, w in zip(nd.neighbours, nd.weights, strict=True):
                y = half[::10, j]
                gain = -(cp.a + cp.b * (xs[:, None] - y[None, :, 0]) ** 2) * y[None, :, 1]
                push += w * cp.c * np.maximum(gain.max(axis=1), 0.0)
            gap = push - nd.omega**2 * xs - nd.amplitude
            out.append({"node": self.network.node_ids[nd.index], "X": start, "min_gap": float(gap.min()),
                        "at": float(xs[int(np.argmin(gap))])})
        return out

    def to_dict(self) -> dict[str, Any]:
        sim, tight = self.simulated, self.tightness
        return {
            **self.bounds.to_dict(),
            "status": self.status,
            "status_meaning": describe(self.status),
            "certified": is_certified(self.status),
            "network": self.network.name,
            "N": self.network.N,
            "entrainment": None if self.network.entrainment is None else self.network.entrainment.to_dict(),
            "simulated": None if sim is None else {"p_M": sim[0], "v_M": sim[1], "T": self.T, "from": "x0"},
            "simulation_diverged": self.diverged,
            "tightness": None if tight is None else {"p_M": tight[0], "v_M": tight[1]},
            "velocity_tightness": self.velocity_tightness,
            "run_stayed_inside": self.stayed_inside(),
            "product_obstruction": self.product_obstruction(),
            "seconds": self.seconds,
        }


ESCAPE = 100.0  # a run from x0 whose |x| exceeds ESCAPE * max(1, |x0|) is declared escaped


def run_from_x0(network: Network, *, T: float, dt: float, rtol: float, atol: float) -> tuple[Trajectory | None,
                                                                                            str | None]:
    """The run from x0 as `simulate` does it (DOP853, the same tolerances and work budget),
    stopped as soon as |x| exceeds ESCAPE max(1, |x0|): an unbounded network turns stiff long
    before `simulate`'s divergence bound (its cubic damping), and then only the escape itself
    matters.  (None, why) when the run escapes or needs more than the work budget: the proof
    does not need it, only the tightness does."""
    limit = ESCAPE * max(1.0, float(np.abs(network.x0).max()))
    try:
        return simulate(network, T=T, dt=dt, rtol=rtol, atol=atol, bound=limit), None
    except SimulationDiverged as exc:
        return None, f"the run from x0 left |x| <= {limit:g} at t = {exc.t:.4g} s"
    except WorkBudgetExceeded as exc:
        return None, f"the run from x0 was not made: {exc}"


def bounds_study(network: Network, *, T: float = 200.0, dt: float = 0.01, rtol: float = 1e-10,
                 atol: float = 1e-12) -> BoundsStudy:
    """Prove the bounds, then integrate from x0 (DOP853) for the tightness."""
    start = time.perf_counter()
    proof = prove_bounds(network)
    seconds = time.perf_counter() - start
    traj, diverged = run_from_x0(network, T=T, dt=dt, rtol=rtol, atol=atol)
    return BoundsStudy(network=network, bounds=proof, T=T, trajectory=traj, diverged=diverged, seconds=seconds)


def boundary_states(proof: ProvenBounds, count: int, seed: int = 0) -> list[np.ndarray]:
    """`count` network states on the boundary of the proven set (seeded): every node on its own
    level curve at a random angle, scaled into the network set and the velocity strip when
    the proof has them (scaling towards 0 keeps every node in its ellipse)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        if all(nb.set is not None for nb in proof.nodes):
            x = np.array([nb.set.boundary(np.array(rng.uniform(0, 2 * np.pi))) for nb in proof.nodes
                          if nb.set is not None])
        else:  # a network set alone: a random state of its box, scaled onto the set's boundary below
            x = rng.uniform(-1, 1, (len(proof.nodes), 2)) * proof.node_corners()
        if proof.strip is not None:
            x = x * min(1.0, proof.strip.bound / float(np.abs(x[:, 1]).max()))
        if proof.network_set is not None:
            x = proof.network_set.scale_into(x, 1.0)
        out.append(x)
    return out


def boundary_runs(network: Network, proof: ProvenBounds, *, count: int = 3, T: float = 40.0) -> list[Trajectory]:
    """Runs from `boundary_states` (what the figures draw; they must stay in the set)."""
    runs = []
    for x in boundary_states(proof, count):
        try:
            runs.append(simulate(network.replace(x0=x), T=T, dt=0.02))
        except SimulationDiverged:
            continue
    return runs
