"""The heterogeneous HKB network: node parameters, couplings, entrainment, vector field.

Node dynamics (paper eq. hkbInternalDynamics, with the entrainment of eq. hkbExtSig)::

    x1' = x2
    x2' = -(alpha_i x1^2 + beta_i x2^2 - gamma_i) x2 - omega_i^2 x1 + zeta(t)

plus a coupling u_i normalised by N_i, the number of neighbours of node i:

* `NoCoupling`   u_i = 0
* `FullState`    u_i = -(c/N_i) sum_j a_ij Gamma (x_i - x_j)          eq. gsldc / qvflc
* `PartialState` u_i = -[0, sum_j (a_ij/N_i)(c1 (x_i1-x_j1) + c2 (x_i2-x_j2))]   eq. gsipvc
* `HKBCoupling`  u_i = [0, (c/N_i) sum_j a_ij (a + b (x_i1-x_j1)^2)(x_i2-x_j2)]  eq. gshkbc

The state of a network is an array x of shape (N, 2): x[:, 0] positions, x[:, 1] velocities.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import cached_property
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from . import graphs
from .errors import InputError


def _check_finite(name: str, value: float, *, positive: bool = False, nonneg: bool = False) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{name}: must be positive, got {value}")
    if nonneg and value < 0:
        raise InputError(f"{name}: must be non-negative, got {value}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class NoCoupling:
    """Uncoupled nodes (the paper's 'NC', the eyes-closed condition)."""

    kind: Literal["nc"] = "nc"

    def strengths(self) -> dict[str, Any]:
        return {}


@dataclasses.dataclass(frozen=True, kw_only=True)
class FullState:
    """Linear diffusive coupling of both states, eq. gsldc; `Gamma` is the diagonal of the
    inner coupling matrix of eq. qvflc (the paper's FSC is Gamma = (1, 1))."""

    c: float
    Gamma: tuple[float, float] = (1.0, 1.0)
    kind: Literal["fsc"] = "fsc"

    def __post_init__(self) -> None:
        _check_finite("coupling.c", self.c, nonneg=True)
        if len(self.Gamma) != 2:
            raise InputError(f"coupling.Gamma: expected two diagonal entries, got {self.Gamma!r}")
        for k, g in enumerate(self.Gamma):
            _check_finite(f"coupling.Gamma[{k}]", g, nonneg=True)
        object.__setattr__(self, "Gamma", (float(self.Gamma[0]), float(self.Gamma[1])))

    def strengths(self) -> dict[str, Any]:
        return {"c": self.c, "Gamma": list(self.Gamma)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class PartialState:
    """Position and velocity mismatches fed to the acceleration only, eq. gsipvc."""

    c1: float
    c2: float
    kind: Literal["psc"] = "psc"

    def __post_init__(self) -> None:
        _check_finite("coupling.c1", self.c1, nonneg=True)
        _check_finite("coupling.c2", self.c2, nonneg=True)

    def strengths(self) -> dict[str, Any]:
        return {"c1": self.c1, "c2": self.c2}


@dataclasses.dataclass(frozen=True, kw_only=True)
class HKBCoupling:
    """The nonlinear HKB interaction extended to networks, eq. gshkbc
    (a = b = -1 is the paper's attractive case)."""

    a: float
    b: float
    c: float
    kind: Literal["hkb"] = "hkb"

    def __post_init__(self) -> None:
        _check_finite("coupling.a", self.a)
        _check_finite("coupling.b", self.b)
        _check_finite("coupling.c", self.c, nonneg=True)

    def strengths(self) -> dict[str, Any]:
        return {"a": self.a, "b": self.b, "c": self.c}


Coupling = NoCoupling | FullState | PartialState | HKBCoupling
COUPLING_KINDS = ("nc", "fsc", "psc", "hkb")


def coupling_to_dict(coupling: Coupling) -> dict[str, Any]:
    """{'kind': ..., plus the strengths}: the JSON form used everywhere."""
    return {"kind": coupling.kind, **coupling.strengths()}


def coupling_from_dict(data: dict[str, Any]) -> Coupling:
    """Inverse of `coupling_to_dict`; unknown kinds or fields raise InputError."""
    if not isinstance(data, dict) or "kind" not in data:
        raise InputError(f"coupling: expected an object with a 'kind' field, got {data!r}")
    kind = data["kind"]
    fields = {k: v for k, v in data.items() if k != "kind"}
    classes: dict[str, type] = {"nc": NoCoupling, "fsc": FullState, "psc": PartialState, "hkb": HKBCoupling}
    if kind not in classes:
        raise InputError(f"coupling.kind: unknown coupling {kind!r} (expected one of {', '.join(COUPLING_KINDS)})")
    cls = classes[kind]
    allowed = {f.name for f in dataclasses.fields(cls)} - {"kind"}
    unknown = set(fields) - allowed
    if unknown:
        raise InputError(f"coupling: unknown field {sorted(unknown)[0]!r} for kind {kind!r}")
    missing = {f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING} - set(fields)
    if missing:
        raise InputError(f"coupling.{sorted(missing)[0]}: missing for kind {kind!r}")
    if "Gamma" in fields:
        fields["Gamma"] = tuple(fields["Gamma"])
    result: Coupling = cls(**fields)
    return result


@dataclasses.dataclass(frozen=True, kw_only=True)
class Entrainment:
    """zeta(t) = amplitude * sin(frequency * t), added to every node's acceleration (eq. hkbExtSig)."""

    amplitude: float
    frequency: float

    def __post_init__(self) -> None:
        _check_finite("entrainment.amplitude", self.amplitude, nonneg=True)
        _check_finite("entrainment.frequency", self.frequency, positive=True)

    def signal(self, t: np.ndarray | float) -> np.ndarray:
        return self.amplitude * np.sin(self.frequency * np.asarray(t))

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Exact phase of the analytic signal of A sin(w t): w t - pi/2."""
        return self.frequency * np.asarray(t) - np.pi / 2

    def to_dict(self) -> dict[str, float]:
        return {"amplitude": self.amplitude, "frequency": self.frequency}


PARAMETER_NAMES = ("alpha", "beta", "gamma", "omega")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Network:
    """A heterogeneous HKB network.  Arrays are copied and made read-only.

    `adjacency` is (N, N) dense or scipy sparse; `alpha`, `beta`, `gamma`, `omega` are (N,);
    `x0` is (N, 2) = [position, velocity] per node."""

    adjacency: np.ndarray | sp.csr_array
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    x0: np.ndarray
    coupling: Coupling = dataclasses.field(default_factory=NoCoupling)
    entrainment: Entrainment | None = None
    name: str = ""

    def __post_init__(self) -> None:
        graphs.check_adjacency(self.adjacency)
        if sp.issparse(self.adjacency):
            object.__setattr__(self, "adjacency", sp.csr_array(self.adjacency, dtype=float))
        else:
            adj = np.array(self.adjacency, dtype=float)
            adj.setflags(write=False)
            object.__setattr__(self, "adjacency", adj)
        n = self.adjacency.shape[0]
        for pname in PARAMETER_NAMES:
            arr = np.array(getattr(self, pname), dtype=float).reshape(-1)
            if arr.shape != (n,):
                raise InputError(f"{pname}: expected {n} values (one per node), got {arr.size}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise InputError(f"node {bad[0]}: parameter {pname} must be finite, got {arr[bad[0]]}")
            arr.setflags(write=False)
            object.__setattr__(self, pname, arr)
        x0 = np.array(self.x0, dtype=float)
        if x0.shape != (n, 2):
            raise InputError(f"x0: expected shape ({n}, 2) (position, velocity per node), got {x0.shape}")
        bad = np.argwhere(~np.isfinite(x0))
        if bad.size:
            raise InputError(f"node {bad[0][0]}: x0 must be finite, got {x0[bad[0][0]].tolist()}")
        x0.setflags(write=False)
        object.__setattr__(self, "x0", x0)

    @property
    def N(self) -> int:
        return int(self.adjacency.shape[0])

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
        """L_N = diag(1/N_i) L, so that the linear couplings read u = -c L_N x."""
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
        """The plain adjacency form of graph.json."""
        adj = self.adjacency.toarray() if sp.issparse(self.adjacency) else self.adjacency
        nodes = [
            {**{p: float(getattr(self, p)[i]) for p in PARAMETER_NAMES}, "x0": self.x0[i].tolist()}
            for i in range(self.N)
        ]
        graph: dict[str, Any] = {"coupling": coupling_to_dict(self.coupling)}
        if self.entrainment is not None:
            graph["entrainment"] = self.entrainment.to_dict()
        return {"name": self.name, "adjacency": adj.tolist(), "nodes": nodes, "graph": graph}


def coupling_term(network: Network, x: np.ndarray) -> np.ndarray:
    """u(x), shape (N, 2), for the network's coupling (see module docstring)."""
    u = np.zeros_like(x)
    add_coupling(network, x, u)
    return u


def add_coupling(network: Network, x: np.ndarray, out: np.ndarray) -> None:
    """out += u(x) in place (the hot path of the integrator)."""
    cp = network.coupling
    if isinstance(cp, NoCoupling):
        return
    ln = network.coupling_matrix
    if isinstance(cp, FullState):
        lx = ln @ x
        out[:, 0] -= cp.c * cp.Gamma[0] * lx[:, 0]
        out[:, 1] -= cp.c * cp.Gamma[1] * lx[:, 1]
        return
    if isinstance(cp, PartialState):
        out[:, 1] -= cp.c1 * (ln @ x[:, 0]) + cp.c2 * (ln @ x[:, 1])
        return
    # HKB: sum_j a_ij (a + b d1_ij^2) d2_ij with d_ij = x_i - x_j, expanded so that it is a
    # few matrix-vector products (works for sparse A too):
    #   a (deg_i x_i2 - (A x2)_i) + b sum_j a_ij (x_i1 - x_j1)^2 (x_i2 - x_j2)
    a_mat = network.adjacency
    p, v = x[:, 0], x[:, 1]
    lin = network.weighted_degrees * v - a_mat @ v
    # sum_j a_ij (p_i^2 - 2 p_i p_j + p_j^2)(v_i - v_j)
    quad = (
        p**2 * lin
        - 2 * p * (v * (a_mat @ p) - a_mat @ (p * v))
        + v * (a_mat @ p**2) - a_mat @ (p**2 * v)
    )
    out[:, 1] += cp.c / network.neighbour_counts * (cp.a * lin + cp.b * quad)


def node_field(network: Network, t: float, x: np.ndarray) -> np.ndarray:
    """f_i(t, x_i) for all nodes, eq. hkbInternalDynamics (+ zeta of eq. hkbExtSig)."""
    p, v = x[:, 0], x[:, 1]
    out = np.empty_like(x)
    out[:, 0] = v
    out[:, 1] = -(network.alpha * p * p + network.beta * v * v - network.gamma) * v - network.omega_squared * p
    if network.entrainment is not None:
        out[:, 1] += network.entrainment.signal(t)
    return out


def vector_field(network: Network) -> Callable[[float, np.ndarray], np.ndarray]:
    """The right-hand side of eq. networkeq on the flat state (2N,), for solve_ivp."""
    n = network.N

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y.reshape(n, 2)
        out = node_field(network, t, x)
        add_coupling(network, x, out)
        return out.reshape(-1)

    return rhs
