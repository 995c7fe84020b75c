"""The couplings of the paper, each defined once: everything another module needs to know
about a coupling it asks the coupling's class (the registry `COUPLINGS`).

Every coupling acts edge by edge through an odd *edge response* psi of the mismatch
Delta = x_i - x_j of the two ends, normalised by N_i, the number of neighbours of node i:

    u_i = -(1/N_i) sum_j a_ij psi(x_i - x_j)

* `NoCoupling`    psi = 0                                   (the paper's NC, eyes closed)
* `FullState`     psi(D) = c Gamma D, Gamma diagonal         eq. gsldc (Gamma = I), eq. qvflc
* `PartialState`  psi(D) = [0, c1 D1 + c2 D2]                eq. gsipvc
* `HKBCoupling`   psi(D) = [0, -c (a + b D1^2) D2]           eq. gshkbc (a = b = -1 attracts)

A linear coupling has psi(D) = Gamma D with a constant 2 x 2 matrix `gamma()` (strengths
included), so that u = -(L_N (x) Gamma) x; HKB is nonlinear (`gamma()` is None).
`edge_response` is written with +, -, * only, so it evaluates floats, numpy arrays and
interval balls (python-flint `arb`) alike: the rigorous checks use the very same formula.

A new coupling is one class here with its tests: kind, label, parameters, edge response,
its Gamma when linear (its linearisation at D = 0 when not), its vectorised field and its kernel coefficients.

For fitting recordings (`hkbproof.fit.estimate`) a coupling also says what positions alone identify:
`regression_basis` gives u_i2 as a linear function of the `coefficients` (combinations of
the strengths) when the coupling acts on the acceleration only, and `from_coefficients`
builds the coupling back (`normalisation` says how; `fixed` names strengths the data cannot
set).  FSC also moves the position equation (`moves_position`): there the velocity is not the
derivative of the position and its one strength is found by profiling, not by the regression.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import InputError, finite_number, unknown_key

PAIRWISE_MAX = 64  # nodes up to which a dense graph's HKB coupling is summed edge by edge (the hot path)
if TYPE_CHECKING:
    from flint import arb

    from hkbproof.model.network import Network


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Coupling:
    """What every coupling class states (class attributes) and provides (methods)."""

    kind: ClassVar[str]
    short: ClassVar[str]  # the paper's abbreviation (NC, FSC, PSC, HKB)
    label: ClassVar[str]
    equation: ClassVar[str]  # the paper's LaTeX label of its defining equation
    parameters: ClassVar[tuple[str, ...]]  # the strengths, in the order the CLI and sweeps name them
    nonneg: ClassVar[frozenset[str]] = frozenset()  # strengths that must be >= 0
    scaled: ClassVar[tuple[str, ...]] = ()  # the strengths that the scale s multiplies (its ray)
    kernel_code: ClassVar[int]  # the integer the numba kernels dispatch on

    def __post_init__(self) -> None:
        for name in self.parameters:
            object.__setattr__(self, name, finite_number(getattr(self, name), f"coupling.{name}",
                                                         nonneg=name in self.nonneg))

    def strengths(self) -> dict[str, Any]:
        """The fields of the JSON form besides 'kind' (`to_dict`)."""
        return {name: getattr(self, name) for name in self.parameters}

    def to_dict(self) -> dict[str, Any]:
        """{'kind': ..., plus the strengths}: the JSON form used everywhere."""
        return {"kind": self.kind, **self.strengths()}

    def describe(self) -> str:
        """'FSC c = 0.15' for reports and messages."""
        return " ".join([self.short, ", ".join(f"{k} = {getattr(self, k):g}" for k in self.parameters)]).strip()

    @property
    def scale(self) -> float:
        """s, the size of this coupling along its ray: max of the strengths in `scaled`
        (fsc, hkb: c; psc: max(c1, c2)).  psi is linear in s along the ray.  The one name
        for this number everywhere; a strength (c, c1, c2, a, b) is a field of the coupling."""
        return max((float(getattr(self, k)) for k in self.scaled), default=0.0)

    def ray(self) -> dict[str, float]:
        """The strengths in `scaled` divided by the scale (psc c1 = c2: [1, 1])."""
        s = self.scale
        return {k: (float(getattr(self, k)) / s if s > 0 else 1.0) for k in self.scaled}

    def with_scale(self, s: float) -> Coupling:
        """The coupling at s times its ray (the other strengths, e.g. HKB a and b, kept)."""
        return dataclasses.replace(self, **{k: s * v for k, v in self.ray().items()})  # type: ignore[return-value]

    def gamma(self) -> np.ndarray | None:
        """Gamma with psi(D) = Gamma D (strengths included) for a linear coupling, else None."""
        return None

    def linearisation(self) -> np.ndarray:
        """d psi / dD at D = 0 (strengths included): the coupling's gain at synchrony, the Gamma
        of the master stability function (`ladder.msf`).  A linear coupling's is `gamma()`."""
        g = self.gamma()
        assert g is not None
        return g

    def aligns_velocities(self) -> bool:
        """Is the velocity part psi_2(D) = kappa(D1) D2 with kappa >= 0?  Then at the node with
        the largest velocity the coupling can only slow it down (`bounds.strip`)."""
        raise NotImplementedError

    def edge_response(self, d1: Any, d2: Any) -> tuple[Any, Any]:
        """psi(D) for D = (d1, d2): floats, arrays or interval balls."""
        raise NotImplementedError

    def secant_vertices(self, d1_max: float | arb) -> tuple[np.ndarray, ...]:
        """Matrices G_k with psi(D) = G(D) D and G(D) in their convex hull for every edge
        mismatch |D1| <= d1_max: the coupling's "gain" as the QUAD programs use it.  A linear
        coupling has the single vertex Gamma.  d1_max is a float or, for the
        rigorous re-checks, an interval ball (arb)."""
        g = self.gamma()
        assert g is not None
        return (g,)

    @cached_property
    def _gamma_t(self) -> np.ndarray | None:  # Gamma^T once (None: no linear coupling): add_to runs per step
        g = self.gamma()
        return None if g is None or not g.any() else np.ascontiguousarray(g.T)

    def add_to(self, network: Network, x: np.ndarray, out: np.ndarray) -> None:
        """out += u(x) for the network state x (N, 2), in place: the integrator's hot path."""
        gt = self._gamma_t
        if gt is None:
            return
        lx = network.coupling_matrix @ x  # L_N x: row i is (1/N_i) sum_j a_ij (x_i - x_j)
        out -= lx @ gt

    def kernel_coefficients(self, **swept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(coef1, coef2) that the batched kernels take, for strengths given as arrays
        (swept values override this coupling's own)."""
        raise NotImplementedError

    # fitting (hkbproof.fit.estimate): what positions alone identify
    coefficients: ClassVar[tuple[str, ...]] = ()  # the identifiable combinations of the strengths
    normalisation: ClassVar[str] = ""  # how the strengths are read off the coefficients
    fixed: ClassVar[frozenset[str]] = frozenset()  # strengths set by the normalisation, not by data
    moves_position: ClassVar[bool] = False  # u_i1 != 0: the velocity is not the position's derivative

    @classmethod
    def regression_basis(cls, adjacency: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """(F, names): F of shape (M, N, k) with u_i2(t) = F[t, i] @ theta for states x (M, N, 2)
        on the graph `adjacency`, theta the `coefficients` named by `names`."""
        raise NotImplementedError(f"{cls.kind} acts on the position equation: it has no linear regression basis")

    @classmethod
    def from_coefficients(cls, theta: Sequence[float] | np.ndarray) -> Coupling:
        """The coupling with fitted coefficients theta (normalised; strengths that must be
        non-negative clipped at 0)."""
        raise NotImplementedError

    def _values(self, swept: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        size = max((np.size(v) for v in swept.values()), default=1)
        return {k: np.broadcast_to(np.asarray(swept.get(k, getattr(self, k)), dtype=float), (size,))
                for k in self.parameters}


@dataclasses.dataclass(frozen=True, kw_only=True)
class NoCoupling(_Coupling):
    """Uncoupled nodes (the paper's NC, the eyes-closed condition)."""

    kind: ClassVar[str] = "nc"
    short: ClassVar[str] = "NC"
    label: ClassVar[str] = "no coupling"
    equation: ClassVar[str] = "networkeq"
    parameters: ClassVar[tuple[str, ...]] = ()
    kernel_code: ClassVar[int] = 0

    def gamma(self) -> np.ndarray:
        return np.zeros((2, 2))

    def aligns_velocities(self) -> bool:
        return True

    def edge_response(self, d1: Any, d2: Any) -> tuple[Any, Any]:
        return 0 * d1, 0 * d2

    def kernel_coefficients(self, **swept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        size = max((np.size(v) for v in swept.values()), default=1)
        return np.zeros(size), np.zeros(size)

    @classmethod
    def regression_basis(cls, adjacency: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        return np.zeros((*x.shape[:2], 0)), ()

    @classmethod
    def from_coefficients(cls, theta: Sequence[float] | np.ndarray) -> Coupling:
        return cls()


@dataclasses.dataclass(frozen=True, kw_only=True)
class FullState(_Coupling):
    """Linear diffusive coupling of both states, eq. gsldc; `Gamma` is the diagonal of the
    inner coupling matrix of eq. qvflc (the paper's FSC is Gamma = (1, 1))."""

    c: float
    Gamma: tuple[float, float] = (1.0, 1.0)
    kind: ClassVar[str] = "fsc"
    short: ClassVar[str] = "FSC"
    label: ClassVar[str] = "full state coupling"
    equation: ClassVar[str] = "gsldc"
    parameters: ClassVar[tuple[str, ...]] = ("c",)
    nonneg: ClassVar[frozenset[str]] = frozenset({"c"})
    scaled: ClassVar[tuple[str, ...]] = ("c",)
    kernel_code: ClassVar[int] = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        gam = self.Gamma
        if not isinstance(gam, (list, tuple)) or len(gam) != 2:
            raise InputError(f"coupling.Gamma: expected the two diagonal entries [g1, g2], got {gam!r}")
        object.__setattr__(self, "Gamma", tuple(finite_number(g, f"coupling.Gamma[{k}]", nonneg=True)
                                                for k, g in enumerate(gam)))

    def strengths(self) -> dict[str, Any]:
        return {"c": self.c, "Gamma": list(self.Gamma)}

    def gamma(self) -> np.ndarray:
        return self.c * np.diag(self.Gamma)

    def aligns_velocities(self) -> bool:
        return True  # psi_2 = c Gamma_2 D2, both >= 0 (the position part does not enter the velocity equation)

    def secant_vertices(self, d1_max: float | arb) -> tuple[np.ndarray, ...]:
        # c Gamma_jj as the products of d1_max's kind of number (exact with interval balls)
        one = d1_max * 0 + 1
        return (np.array([[one * self.c * self.Gamma[0], 0 * one], [0 * one, one * self.c * self.Gamma[1]]]),)

    def edge_response(self, d1: Any, d2: Any) -> tuple[Any, Any]:
        return self.c * self.Gamma[0] * d1, self.c * self.Gamma[1] * d2

    def kernel_coefficients(self, **swept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self._values(swept)["c"]
        return c * self.Gamma[0], c * self.Gamma[1]

    coefficients: ClassVar[tuple[str, ...]] = ("c",)
    normalisation: ClassVar[str] = "Gamma = (1, 1), the paper's FSC"
    moves_position: ClassVar[bool] = True

    @classmethod
    def from_coefficients(cls, theta: Sequence[float] | np.ndarray) -> Coupling:
        return cls(c=max(float(theta[0]), 0.0))


@dataclasses.dataclass(frozen=True, kw_only=True)
class PartialState(_Coupling):
    """Position and velocity mismatches fed to the acceleration only, eq. gsipvc."""

    c1: float
    c2: float
    kind: ClassVar[str] = "psc"
    short: ClassVar[str] = "PSC"
    label: ClassVar[str] = "partial state coupling"
    equation: ClassVar[str] = "gsipvc"
    parameters: ClassVar[tuple[str, ...]] = ("c1", "c2")
    nonneg: ClassVar[frozenset[str]] = frozenset({"c1", "c2"})
    scaled: ClassVar[tuple[str, ...]] = ("c1", "c2")
    kernel_code: ClassVar[int] = 2

    def gamma(self) -> np.ndarray:
        return np.array([[0.0, 0.0], [self.c1, self.c2]])

    def aligns_velocities(self) -> bool:
        return self.c1 == 0  # psi_2 = c1 D1 + c2 D2: the position mismatch can push the fastest node on

    def edge_response(self, d1: Any, d2: Any) -> tuple[Any, Any]:
        return 0 * d1, self.c1 * d1 + self.c2 * d2

    def kernel_coefficients(self, **swept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self._values(swept)
        return v["c1"].copy(), v["c2"].copy()

    coefficients: ClassVar[tuple[str, ...]] = ("c1", "c2")

    @classmethod
    def regression_basis(cls, adjacency: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        d1, d2, _ = _mismatch_sums(adjacency, x)
        return -np.stack([d1, d2], axis=-1), cls.coefficients

    @classmethod
    def from_coefficients(cls, theta: Sequence[float] | np.ndarray) -> Coupling:
        return cls(c1=max(float(theta[0]), 0.0), c2=max(float(theta[1]), 0.0))


@dataclasses.dataclass(frozen=True, kw_only=True)
class HKBCoupling(_Coupling):
    """The nonlinear HKB interaction extended to networks, eq. gshkbc
    (a = b = -1 is the paper's attractive case)."""

    a: float
    b: float
    c: float
    kind: ClassVar[str] = "hkb"
    short: ClassVar[str] = "HKB"
    label: ClassVar[str] = "HKB coupling"
    equation: ClassVar[str] = "gshkbc"
    parameters: ClassVar[tuple[str, ...]] = ("a", "b", "c")
    nonneg: ClassVar[frozenset[str]] = frozenset({"c"})
    scaled: ClassVar[tuple[str, ...]] = ("c",)
    kernel_code: ClassVar[int] = 3

    def edge_response(self, d1: Any, d2: Any) -> tuple[Any, Any]:
        return 0 * d1, -self.c * (self.a + self.b * d1 * d1) * d2

    def linearisation(self) -> np.ndarray:
        return np.array([[0.0, 0.0], [0.0, -self.c * self.a]])  # the b D1^2 D2 term is of third order

    def aligns_velocities(self) -> bool:
        return self.a <= 0 and self.b <= 0  # kappa = -c (a + b D1^2) >= 0 for every D1: the attractive case

    def secant_vertices(self, d1_max: float | arb) -> tuple[np.ndarray, ...]:
        # psi(D) = diag(0, -c (a + b D1^2)) D exactly; the gain a + b D1^2 is monotone in
        # D1^2 in [0, d1_max^2], so its two ends span it.  Both ends in d1_max's kind of number:
        # with an arb ball the product c a is a ball too, not a float rounded to nearest
        zero = 0 * d1_max
        return tuple(np.diag([zero, -self.c * (self.a + self.b * g)]) for g in (zero, d1_max**2))

    def add_to(self, network: Network, x: np.ndarray, out: np.ndarray) -> None:
        # sum_j a_ij (a + b d1_ij^2) d2_ij, d_ij = x_i - x_j: edge by edge on a small dense graph, else as
        # matrix-vector products: a (deg_i v_i - (A v)_i) + b sum_j a_ij (p_i^2 - 2 p_i p_j + p_j^2)(v_i - v_j)
        a_mat = network.adjacency
        p, v = x[:, 0], x[:, 1]
        if not sp.issparse(a_mat) and len(p) <= PAIRWISE_MAX:
            d1 = p[:, None] - p[None, :]
            terms = (self.b * (d1 * d1) + self.a) * a_mat * (v[:, None] - v[None, :])
            out[:, 1] += self.c / network.neighbour_counts * terms.sum(axis=1)
            return
        p2 = p * p
        lin = network.weighted_degrees * v - a_mat @ v
        quad = (p2 * lin - 2 * p * (v * (a_mat @ p) - a_mat @ (p * v))
                + v * (a_mat @ p2) - a_mat @ (p2 * v))
        out[:, 1] += self.c / network.neighbour_counts * (self.a * lin + self.b * quad)

    def kernel_coefficients(self, **swept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self._values(swept)
        return v["c"] * v["a"], v["c"] * v["b"]

    coefficients: ClassVar[tuple[str, ...]] = ("c*a", "c*b")
    normalisation: ClassVar[str] = ("|a| = 1 (the paper's a = b = -1): c = |c a|, a = sign(c a), b = (c b) / |c a|; "
                                    "only the products c a and c b are identifiable")
    fixed: ClassVar[frozenset[str]] = frozenset({"a"})

    @classmethod
    def regression_basis(cls, adjacency: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        _, d2, d112 = _mismatch_sums(adjacency, x)
        return np.stack([d2, d112], axis=-1), cls.coefficients

    @classmethod
    def from_coefficients(cls, theta: Sequence[float] | np.ndarray) -> Coupling:
        ca, cb = float(theta[0]), float(theta[1])
        if ca == 0.0:  # no linear part: normalise |b| = 1 instead
            return cls(a=0.0, b=-1.0 if cb <= 0 else 1.0, c=abs(cb))
        return cls(a=float(np.sign(ca)), b=cb / abs(ca), c=abs(ca))


def _mismatch_sums(adjacency: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(1/N_i) sum_j a_ij of D1, D2 and D1^2 D2 with D = x_i - x_j, each (M, N), for states
    x (M, N, 2); the last expanded into matrix products as in `HKBCoupling.add_to`."""
    a = np.asarray(adjacency, dtype=float)
    n_i = (a > 0).sum(axis=1).astype(float)
    deg = a.sum(axis=1)
    p, v = x[..., 0], x[..., 1]

    def lap(z: np.ndarray) -> np.ndarray:  # sum_j a_ij (z_i - z_j)
        return z * deg - z @ a.T

    d112 = (p**2 * lap(v) - 2 * p * (v * (p @ a.T) - (p * v) @ a.T) + v * (p**2 @ a.T) - (p**2 * v) @ a.T)
    return lap(p) / n_i, lap(v) / n_i, d112 / n_i


Coupling = NoCoupling | FullState | PartialState | HKBCoupling
COUPLINGS: dict[str, type[Coupling]] = {cls.kind: cls for cls in (NoCoupling, FullState, PartialState, HKBCoupling)}
COUPLING_KINDS = tuple(COUPLINGS)


def coupling_from_dict(data: Any, where: str = "coupling") -> Coupling:
    """Inverse of `to_dict`; unknown kinds or fields raise InputError naming the closest one."""
    if not isinstance(data, dict) or "kind" not in data:
        raise InputError(f"{where}: expected an object with a 'kind' field, got {str(data)[:60]}")
    kind = data["kind"]
    if not isinstance(kind, str) or kind not in COUPLINGS:
        raise unknown_key("coupling", kind, COUPLINGS, f"{where}.kind")
    cls = COUPLINGS[kind]
    fields = {k: v for k, v in data.items() if k != "kind"}
    allowed = {f.name for f in dataclasses.fields(cls)}
    for name in fields:
        if name not in allowed:
            raise unknown_key("field", name, allowed, where, of=f"coupling {kind!r}")
    missing = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING and f.name not in fields]
    if missing:
        raise InputError(f"{where}.{missing[0]}: missing for coupling {kind!r}")
    return cls(**fields)
