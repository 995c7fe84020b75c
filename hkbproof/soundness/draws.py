"""What every soundness case shares: the random networks it draws, the random states inside a
proven set it starts its runs from, and the record of a case (`Case`)."""

from __future__ import annotations

import dataclasses
from typing import Any, TypedDict

import numpy as np
import scipy.sparse.csgraph as csgraph

from hkbproof.bounds.prove import ProvenBounds
from hkbproof.model import graphs
from hkbproof.model.network import Network

T_RUN = 40.0  # the transient bound is checked at every t, so a short run tests it fully
MAX_SCALE = 30.0  # stronger couplings make stiff runs; such cases count as skipped
MAX_STIFFNESS = 2000.0  # scale x lambda_N beyond which a case is skipped (the run would be stiff)
STARTS = 3


@dataclasses.dataclass(frozen=True, kw_only=True)
class Case:
    """One campaign case: what was certified and what the runs inside the box showed."""

    seed: int
    kind: str
    N: int
    detail: str
    status: str
    runs_checked: int = 0
    runs_left_box: int = 0
    worst_ratio: float = 0.0  # max over runs and t of eta(t) / bound(t) (or measure / -rate)
    violation: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def random_graph(rng: np.random.Generator, n: int) -> np.ndarray:
    """A connected weighted graph, weights log-uniform over three decades, edge probability
    random, then scaled so that lambda_2(L_N) is log-uniform in [0.05, 0.5] (the ratios of the
    weights, and so the non-normality of L_N, are kept; the thresholds stay simulable)."""
    while True:
        upper = np.triu(rng.random((n, n)) < rng.uniform(0.25, 0.9), 1)
        w = np.exp(rng.uniform(np.log(1e-3), 0.0, (n, n))) * upper
        a = w + w.T
        if (a > 0).sum(1).min() > 0 and csgraph.connected_components(a > 0)[0] == 1:
            target = float(np.exp(rng.uniform(np.log(0.05), np.log(0.5))))
            return a * target / graphs.lambda2(a)


class NodeArrays(TypedDict):
    """The node parameters and initial state of a `Network`, as keyword arguments."""

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    x0: np.ndarray


def random_nodes(rng: np.random.Generator, n: int) -> NodeArrays:
    return {"alpha": rng.uniform(0.05, 1.5, n), "beta": rng.uniform(0.05, 1.5, n), "gamma": rng.uniform(0.1, 1.5, n),
            "omega": rng.uniform(0.2, 1.5, n), "x0": rng.uniform(-1.0, 1.0, (n, 2))}



def random_inside(proof: ProvenBounds, network: Network, rng: np.random.Generator, shrink: float = 0.999,
                  spread: float = 6.0) -> np.ndarray:
    """A random state in the proven set, biased to its boundary: each node uniform in its
    ellipse or, with probability 1/2, on it (radius `shrink`), then scaled into the network set
    and the strip when the proof has them.  With the strip alone: positions uniform in
    [-spread, spread], velocities in the strip, and one node at the strip theorem's worst point
    (p, v) = (-omega^2 / (2 alpha B), B), scaled by `shrink`."""
    if proof.strip is not None and not proof.proven:
        b = proof.strip.bound * shrink
        x = np.c_[rng.uniform(-spread, spread, network.N), rng.uniform(-b, b, network.N)]
        k = int(rng.integers(network.N))
        x[k] = (-network.omega[k] ** 2 / (2 * network.alpha[k] * proof.strip.bound), b)
        return x
    if all(nb.set is None for nb in proof.nodes):  # a network set alone: a random ray, to its level curve or inside
        box = proof.node_corners()
        x = rng.uniform(-1, 1, (network.N, 2)) * box
        x = x * min(1.0, shrink * proof.strip.bound / float(np.abs(x[:, 1]).max())) if proof.strip else x
        assert proof.network_set is not None
        return proof.network_set.scale_into(x, shrink * (1.0 if rng.random() < 0.5 else rng.uniform()))
    radius = np.where(rng.random(network.N) < 0.5, 1.0, np.sqrt(rng.uniform(size=network.N))) * shrink
    theta = rng.uniform(0, 2 * np.pi, network.N)
    shapes = [nb.set if nb.set is not None else proof.network_set.node_set  # type: ignore[union-attr]
              for nb in proof.nodes]
    x = np.array([e.boundary(np.asarray(t)) * r for e, t, r in zip(shapes, theta, radius, strict=True)])
    if proof.network_set is not None:
        x = proof.network_set.scale_into(x, shrink)
    if proof.strip is not None:
        x *= min(1.0, shrink * proof.strip.bound / float(np.abs(x[:, 1]).max()))
    return x
