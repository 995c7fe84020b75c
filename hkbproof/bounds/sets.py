"""The objects a trajectory-bound certificate is made of, and the node data they refer to.

* `Ellipse`: a node set {x : x^T Q x <= level} in the plane of one node (x1 position,
  x2 velocity); Q and level are floats, and those floats *are* the certificate (every check
  reads them exactly).
* `NetworkQuadratic`: a network set {x : sum_i N_i x_i^T P x_i <= level}, one P for all
  nodes (the sum-type Lyapunov function of `bounds.network`).
* `NodeData`: what node i sees of the network in the node-wise argument: its parameters,
  the own part of a linear coupling, and its neighbours with the weights a_ij / N_i.

The coupling of node i is split as in eq. gsldc / gsipvc, u_i = -d_i Gamma x_i +
(1/N_i) sum_j a_ij Gamma x_j with d_i = sum_j a_ij / N_i: the first term is the node's
own (it stiffens and damps the node), the second is its input, bounded by the neighbours'
sets.  The HKB coupling (eq. gshkbc) is not split: it is bounded edge by edge over the
node's own cell and the neighbour's box.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.model.couplings import HKBCoupling
from hkbproof.model.network import Network


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ellipse:
    """{x in R^2 : q11 x1^2 + 2 q12 x1 x2 + q22 x2^2 <= level} with Q positive definite."""

    q11: float
    q12: float
    q22: float
    level: float

    def __post_init__(self) -> None:
        for name in ("q11", "q12", "q22", "level"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if not (self.q11 > 0 and self.q11 * self.q22 > self.q12**2 and self.level > 0):
            raise ValueError(f"Ellipse: Q must be positive definite and level positive, got {self}")

    @property
    def Q(self) -> np.ndarray:
        return np.array([[self.q11, self.q12], [self.q12, self.q22]])

    @property
    def shape(self) -> tuple[float, float, float]:
        return self.q11, self.q12, self.q22

    def value(self, x: np.ndarray) -> np.ndarray:
        """W(x) for x of shape (..., 2)."""
        x1, x2 = x[..., 0], x[..., 1]
        return self.q11 * x1 * x1 + 2 * self.q12 * x1 * x2 + self.q22 * x2 * x2

    def box(self) -> tuple[float, float]:
        """(p, v) = (max |x1|, max |x2|) over the set: sqrt(level (Q^{-1})_kk)."""
        det = self.q11 * self.q22 - self.q12**2
        return float(np.sqrt(self.level * self.q22 / det)), float(np.sqrt(self.level * self.q11 / det))

    def with_level(self, level: float) -> Ellipse:
        return dataclasses.replace(self, level=level)

    def cholesky(self) -> tuple[float, float, float]:
        """(l11, l21, l22) with Q = L L^T (floats, for the search)."""
        l11 = np.sqrt(self.q11)
        l21 = self.q12 / l11
        return float(l11), float(l21), float(np.sqrt(self.q22 - l21 * l21))

    def boundary(self, theta: np.ndarray, level: float | None = None) -> np.ndarray:
        """Points of {W = level} (default: this set's level) at the angles theta, shape (..., 2)."""
        return self.circle_image(np.cos(theta), np.sin(theta), level)

    def circle_image(self, cos: np.ndarray, sin: np.ndarray, level: float | None = None) -> np.ndarray:
        """`boundary` at the angles whose cosines and sines are given (a search reuses them)."""
        l11, l21, l22 = self.cholesky()
        s = np.sqrt(self.level if level is None else level)
        x2 = s * sin / l22
        return np.stack([(s * cos - l21 * x2) / l11, x2], axis=-1)

    def formula(self, x1: str = "x1", x2: str = "x2") -> str:
        """W as a sympy-parsable string (the floats printed exactly, by repr)."""
        return f"{self.q11!r}*{x1}**2 + {2 * self.q12!r}*{x1}*{x2} + {self.q22!r}*{x2}**2"

    def to_dict(self) -> dict[str, Any]:
        return {"Q": self.Q.tolist(), "level": self.level}


@dataclasses.dataclass(frozen=True, kw_only=True)
class NetworkQuadratic:
    """{x in R^{N x 2} : V(x) = sum_i N_i x_i^T P x_i <= level}, P = [[p11, p12], [p12, p22]]."""

    node_set: Ellipse  # P and level, read as the set of one node carrying the whole level
    counts: tuple[int, ...]  # N_i

    @property
    def level(self) -> float:
        return self.node_set.level

    def value(self, x: np.ndarray) -> np.ndarray:
        """V(x) for x of shape (..., N, 2)."""
        return np.tensordot(self.node_set.value(x), np.asarray(self.counts, dtype=float), axes=([-1], [0]))

    def node_boxes(self) -> list[tuple[float, float]]:
        """Node i's box: the ellipse N_i x^T P x <= level (the others at 0)."""
        return [self.node_set.with_level(self.level / n).box() for n in self.counts]

    def scale_into(self, x: np.ndarray, fraction: float) -> np.ndarray:
        """x scaled towards 0 until V(x) <= fraction * level (V is quadratic: exact)."""
        return np.asarray(x) * min(1.0, float(np.sqrt(fraction * self.level / float(self.value(x)))))

    def to_dict(self) -> dict[str, Any]:
        return {"W": self.formula(), "level": self.level, "P": self.node_set.Q.tolist(), "N_i": list(self.counts)}

    def formula(self) -> str:
        """V in the states x1_1, x1_2, ..., xN_1, xN_2 (node i's position and velocity)."""
        return " + ".join(f"{n}*({self.node_set.formula(f'x{i + 1}_1', f'x{i + 1}_2')})"
                          for i, n in enumerate(self.counts))


@dataclasses.dataclass(frozen=True, kw_only=True)
class NodeData:
    """Node i as the node-wise argument sees it (all floats taken from the Network)."""

    index: int
    alpha: float
    beta: float
    gamma: float
    omega: float
    amplitude: float  # |zeta(t)| <= amplitude (entrainment, eq. hkbExtSig)
    own: np.ndarray  # d_i Gamma (2 x 2) for a linear coupling, zeros for HKB
    neighbours: tuple[int, ...]
    weights: tuple[float, ...]  # a_ij / N_i


def node_data(network: Network) -> list[NodeData]:
    """NodeData of every node; `own` is d_i Gamma for a linear coupling, 0 for HKB."""
    a = sp.csr_array(network.adjacency)
    counts = network.neighbour_counts
    gam = network.coupling.gamma()
    amp = network.entrainment.amplitude if network.entrainment is not None else 0.0
    out = []
    for i in range(network.N):
        lo, hi = a.indptr[i], a.indptr[i + 1]
        nbrs, w = a.indices[lo:hi], a.data[lo:hi]
        keep = w > 0
        weights = tuple(float(v) / counts[i] for v in w[keep])
        own = np.zeros((2, 2)) if gam is None else sum(weights) * gam
        out.append(NodeData(index=i, alpha=float(network.alpha[i]), beta=float(network.beta[i]),
                            gamma=float(network.gamma[i]), omega=float(network.omega[i]), amplitude=amp,
                            own=own, neighbours=tuple(int(j) for j in nbrs[keep]), weights=weights))
    return out


def is_hkb(network: Network) -> bool:
    return isinstance(network.coupling, HKBCoupling)


@dataclasses.dataclass(frozen=True, kw_only=True)
class NetworkCertificate:
    """The certificate of `bounds.network`: the set

        K = {V <= level} and {x_i^T P x_i <= node_levels[i] for every i},   V = sum_i N_i x_i^T P x_i,

    the proven lower bound `lambda2` of lambda_2(L_N), and multipliers k = (eta1, eta2, lam)
    with claimed node bounds targets[k][i] >= max over {N_i x^T P x <= level} of

        h_i(x) = N_i [phi_i(x) - 2 lambda2 x^T M x + eta . x + lam x^T P x],

    phi_i(x) = 2 x^T P f_i(x) + 2 A |(P x)_2|, M = sym(P Gamma), such that every mean m
    (S m^T P m <= level) has a multiplier, with eta or -eta, for which

        sum_i targets[k][i] + 2 lambda2 S m^T M m -/+ S eta . m - lam level < 0."""

    set: NetworkQuadratic
    lambda2: float
    multipliers: tuple[tuple[float, float, float], ...]
    targets: tuple[tuple[float, ...], ...]
    node_levels: tuple[float, ...]

    def node_sets(self) -> tuple[Ellipse, ...]:
        return tuple(self.set.node_set.with_level(r) for r in self.node_levels)

    def to_dict(self) -> dict[str, Any]:
        return {"P": self.set.node_set.Q.tolist(), "level": self.set.level, "lambda2_lower": self.lambda2,
                "node_levels": list(self.node_levels), "multipliers": [list(m) for m in self.multipliers],
                "targets": [list(t) for t in self.targets]}
