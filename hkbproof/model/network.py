"""The heterogeneous HKB network: node parameters, entrainment, the network and its field.

Node dynamics (paper eq. hkbInternalDynamics, with the entrainment of eq. hkbExtSig)::

    x1' = x2
    x2' = -(alpha_i x1^2 + beta_i x2^2 - gamma_i) x2 - omega_i^2 x1 + zeta(t)

plus a coupling u_i normalised by N_i, the number of neighbours of node i (the coupling
classes and their registry live in `model.couplings`).

The state of a network is an array x of shape (N, 2): x[:, 0] positions, x[:, 1] velocities.
Nodes carry the ids of the graph file (`Network.node_ids`; the presets number them 1..N as
the paper does): every report, error message and sweep spec names a node by its id.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import MAX_MAGNITUDE, InputError, finite_number
from hkbproof.model import graphs
from hkbproof.model.couplings import Coupling, NoCoupling

NodeId = int | str

@dataclasses.dataclass(frozen=True, kw_only=True)
class Entrainment:
    """zeta(t) = amplitude * sin(frequency * t + phase), added to every node's acceleration
    (eq. hkbExtSig, whose phase is 0; a fitted drive has its own, `fit` on a recording)."""

    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", finite_number(self.amplitude, "entrainment.amplitude", nonneg=True))
        object.__setattr__(self, "frequency", finite_number(self.frequency, "entrainment.frequency", positive=True))
        object.__setattr__(self, "phase", finite_number(self.phase, "entrainment.phase"))

    def signal(self, t: np.ndarray | float) -> np.ndarray:
        return self.amplitude * np.sin(self.frequency * np.asarray(t) + self.phase)

    def angle(self, t: np.ndarray) -> np.ndarray:
        """Exact phase of the analytic signal of A sin(w t + phase): w t + phase - pi/2."""
        return self.frequency * np.asarray(t) + self.phase - np.pi / 2

    def to_dict(self) -> dict[str, float]:
        out = {"amplitude": self.amplitude, "frequency": self.frequency}
        return out | {"phase": self.phase} if self.phase else out


PARAMETER_NAMES = ("alpha", "beta", "gamma", "omega")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Box:
    """The symmetric box |x1| <= x1_max, |x2| <= x2_max of one node's state (p_M, v_M of the
    QUAD corollary), or of the virtual state z of the contraction analysis (z1_max, z2_max)."""

    x1_max: float
    x2_max: float

    def __post_init__(self) -> None:
        for name in ("x1_max", "x2_max"):
            object.__setattr__(self, name, finite_number(getattr(self, name), f"box.{name}", positive=True))

    @property
    def corner(self) -> np.ndarray:
        return np.array([self.x1_max, self.x2_max])

    @property
    def pair(self) -> tuple[float, float]:
        """(x1_max, x2_max): (p_M, v_M) as the reports print them."""
        return self.x1_max, self.x2_max

    def largest_norm(self, n: int) -> float:
        """sqrt(n (x1_max^2 + x2_max^2)): the largest norm of n node states in the box."""
        return math.sqrt(n * (self.x1_max**2 + self.x2_max**2))

    def first_exit(self, t: np.ndarray, x: np.ndarray) -> tuple[float, int, int] | None:
        """(time, node row, coordinate 0/1) of the first sample of x (M, N, 2) outside the box, or None."""
        outside = np.abs(x) > self.corner
        hits = np.argwhere(outside)
        if hits.size == 0:
            return None
        k = int(np.argmin(hits[:, 0]))
        step, node, coord = (int(v) for v in hits[k])
        return float(t[step]), node, coord

    def to_dict(self) -> dict[str, float]:
        return {"x1_max": self.x1_max, "x2_max": self.x2_max}


def _node_array(values: Any, n: int, what: str, ids: tuple[NodeId, ...], shape: tuple[int, ...]) -> np.ndarray:
    """A read-only float array of `shape`, finite and within MAX_MAGNITUDE, errors naming the node."""
    arr = np.array(values, dtype=float)
    if arr.shape != shape:
        raise InputError(f"{what}: expected shape {shape} (one entry per node), got {arr.shape}")
    bad = np.flatnonzero(~(np.abs(arr.reshape(n, -1)) <= MAX_MAGNITUDE).all(axis=1))
    if bad.size:
        raise InputError(f"node {ids[bad[0]]!r}: {what} must be finite with modulus at most {MAX_MAGNITUDE:g}, "
                         f"got {arr.reshape(n, -1)[bad[0]].tolist()}")
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Network:
    """A heterogeneous HKB network.  Arrays are copied and made read-only.

    `adjacency` is (N, N) dense or scipy sparse; `alpha`, `beta`, `gamma`, `omega` are (N,);
    `x0` is (N, 2) = [position, velocity] per node; `node_ids` name the nodes (default 1..N)."""

    adjacency: np.ndarray | sp.csr_array
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    x0: np.ndarray
    coupling: Coupling = dataclasses.field(default_factory=NoCoupling)
    entrainment: Entrainment | None = None
    name: str = ""
    node_ids: tuple[NodeId, ...] = ()

    def __post_init__(self) -> None:
        if not sp.issparse(self.adjacency):
            object.__setattr__(self, "adjacency", np.asarray(self.adjacency, dtype=float))
        n = self.adjacency.shape[0] if self.adjacency.ndim == 2 else 0
        ids = tuple(self.node_ids) or tuple(range(1, n + 1))
        if len(ids) != n or len(set(ids)) != n or not all(isinstance(i, (int, str)) and not isinstance(i, bool)
                                                          for i in ids):
            raise InputError(f"node_ids: expected {n} distinct integers or strings, got {list(ids)[:8]}")
        graphs.check_adjacency(self.adjacency, ids)
        # the weights as the proofs use them: exactly symmetric ((a_ij + a_ji) / 2 rounds the same both
        # ways), so that the model simulated is the one proven (the check allows 1e-12 of asymmetry)
        if sp.issparse(self.adjacency):
            a = sp.csr_array(self.adjacency, dtype=float)
            object.__setattr__(self, "adjacency", sp.csr_array((a + a.T) / 2))
        else:
            a = np.array(self.adjacency, dtype=float)
            adj = (a + a.T) / 2
            adj.setflags(write=False)
            object.__setattr__(self, "adjacency", adj)
        object.__setattr__(self, "node_ids", ids)
        for pname in PARAMETER_NAMES:
            object.__setattr__(self, pname, _node_array(getattr(self, pname), n, f"parameter {pname}", ids, (n,)))
        object.__setattr__(self, "x0", _node_array(self.x0, n, "x0", ids, (n, 2)))

    @property
    def N(self) -> int:
        return int(self.adjacency.shape[0])

    def node_index(self, node_id: Any) -> int:
        """The row of the node with this id (InputError naming the valid ids otherwise)."""
        for k, nid in enumerate(self.node_ids):
            if nid == node_id and type(nid) is type(node_id):
                return k
        shown = ", ".join(repr(i) for i in self.node_ids[:12]) + (", ..." if self.N > 12 else "")
        raise InputError(f"node {node_id!r} does not exist (node ids: {shown})")

    @cached_property
    def neighbour_counts(self) -> np.ndarray:
        return graphs.neighbour_counts(self.adjacency)

    @cached_property
    def weighted_degrees(self) -> np.ndarray:
        return np.asarray(self.adjacency.sum(axis=1)).ravel()

    @cached_property
    def omega_squared(self) -> np.ndarray:
        return self.omega**2

    @cached_property
    def coupling_matrix(self) -> np.ndarray | sp.csr_array:
        """L_N = diag(1/N_i) L, so that a linear coupling reads u = -(L_N (x) Gamma) x."""
        if sp.issparse(self.adjacency):
            a = self.adjacency
            lap = sp.diags_array(np.asarray(a.sum(axis=1)).ravel()) - a
            return sp.csr_array(sp.diags_array(1.0 / self.neighbour_counts) @ lap)
        return graphs.normalised_laplacian(self.adjacency)

    def replace(self, **changes: Any) -> Network:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def averaged(self) -> dict[str, float]:
        """Averaged parameters alpha~, beta~, gamma~, omega~ (the virtual system's)."""
        return {p: float(np.mean(getattr(self, p))) for p in PARAMETER_NAMES}

    def to_dict(self) -> dict[str, Any]:
        """The node-link form of graph.json (edges listed once: sparse graphs stay small)."""
        a = sp.triu(sp.csr_array(self.adjacency), k=1).tocoo()
        ids = self.node_ids
        nodes = [{"id": ids[i], **{p: float(getattr(self, p)[i]) for p in PARAMETER_NAMES},
                  "x0": self.x0[i].tolist()} for i in range(self.N)]
        edges = [{"source": ids[int(i)], "target": ids[int(j)], "weight": float(w)}
                 for i, j, w in zip(a.row, a.col, a.data, strict=True)]
        graph: dict[str, Any] = {"coupling": self.coupling.to_dict()}
        if self.entrainment is not None:
            graph["entrainment"] = self.entrainment.to_dict()
        return {"name": self.name, "nodes": nodes, "edges": edges, "graph": graph}


def node_field(network: Network, t: float, x: np.ndarray) -> np.ndarray:
    """f_i(t, x_i) for all nodes, eq. hkbInternalDynamics (+ zeta of eq. hkbExtSig)."""
    p, v = x[:, 0], x[:, 1]
    out = np.empty_like(x)
    out[:, 0] = v
    # -(alpha p^2 + beta v^2 - gamma) v - omega^2 p, with as few array operations as it takes (the hot path)
    damp = network.alpha * p
    damp *= p
    vv = network.beta * v
    vv *= v
    damp += vv
    damp -= network.gamma
    damp *= v
    damp += network.omega_squared * p
    np.negative(damp, out=out[:, 1])
    if network.entrainment is not None:
        out[:, 1] += network.entrainment.signal(t)
    return out


def vector_field(network: Network) -> Callable[[float, np.ndarray], np.ndarray]:
    """The right-hand side of eq. networkeq on the flat state (2N,), for solve_ivp."""
    n = network.N

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y.reshape(n, 2)
        out = node_field(network, t, x)
        network.coupling.add_to(network, x, out)
        return out.reshape(-1)

    return rhs
