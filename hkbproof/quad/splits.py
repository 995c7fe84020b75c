"""Splits f_i = h + g_i of the node field for the QUAD theorem (Theorem qvflcthm): h common to
all nodes (QUAD(P, W), hypothesis 1), g_i bounded on a box (hypothesis 4).

`vertices` gives matrices whose convex hull contains every Jacobian of h on the box (one
matrix A for h(x) = A x); `g_bounds` the per-node bounds M_i of ||g_i|| on the box.  The
paper's corollary uses h(x) = [0, gamma~ x2] (`paper_split`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof.errors import InputError, finite_number
from hkbproof.model.couplings import FullState
from hkbproof.model.network import PARAMETER_NAMES, Box, Network
from hkbproof.verified.intervals import arb, upper
from hkbproof.verified.regions import sup_on_ellipse

MARGIN = 1e-12  # relative, on top of rigorous upper ends: the re-check's own balls may end a rounding higher
ELLIPSE_MAX_NODES = 64  # M_i over the nodes' proven ellipses up to this many nodes (12-20 ms a node), else boxes


@dataclasses.dataclass(frozen=True, kw_only=True)
class Split:
    """f_i = h + g_i.  kind "linear": h(x) = A x; kind "averaged": h is the averaged node
    f~ (parameters averaged over the nodes), so g_i is only the heterogeneity f_i - f~ and
    the whole nonlinearity is kept in hypothesis 1."""

    label: str
    A: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    kind: str = "linear"

    def __post_init__(self) -> None:
        if self.kind not in ("linear", "averaged"):
            raise InputError(f"split.kind: expected 'linear' or 'averaged', got {self.kind!r}")
        a = np.asarray(self.A, dtype=float)
        if a.shape != (2, 2):
            raise InputError(f"split.A: expected a 2 x 2 matrix, got {self.A!r}")
        vals = [finite_number(v, f"split.A[{i}][{j}]") for (i, j), v in np.ndenumerate(a)]
        object.__setattr__(self, "A", ((vals[0], vals[1]), (vals[2], vals[3])))

    @property
    def matrix(self) -> np.ndarray:
        return np.array(self.A)

    def vertices(self, network: Network, box: Box, *, balls: bool = False) -> tuple[np.ndarray, ...]:
        """Matrices whose convex hull contains every Jacobian of h on the box (hypothesis 1):
        floats for the solver, or (balls=True) arb balls that provably enclose the exact
        vertices, for the interval re-check."""
        if self.kind == "linear":
            return (self.matrix,)
        av = network.averaged()
        num: Any = arb if balls else float
        p, v = num(box.x1_max), num(box.x2_max)
        a, b, g, w = (num(av[k]) for k in PARAMETER_NAMES)
        # J = [[0, 1], [-2 a x1 x2 - w^2, -a x1^2 - 3 b x2^2 + g]] is affine in (x1 x2, x1^2, x2^2),
        # whose exact ranges on the box are [-p v, p v], [0, p^2], [0, v^2]
        out = []
        for f12 in (-p * v, p * v):
            for f11 in (0 * p, p * p):
                for f22 in (0 * v, v * v):
                    out.append(np.array([[num(0), num(1)], [-2 * a * f12 - w * w, -a * f11 - 3 * b * f22 + g]],
                                        dtype=object if balls else float))
        return tuple(out)

    def vertex_features(self, box: Box) -> tuple[tuple[float, float, float], ...]:
        """(x1 x2, x1^2, x2^2) at each vertex of `vertices` (averaged split): where in the box."""
        p, v = box.x1_max, box.x2_max
        return tuple((f12, f11, f22) for f12 in (-p * v, p * v) for f11 in (0.0, p * p) for f22 in (0.0, v * v))

    def g_bounds(self, network: Network, box: Box, corners: np.ndarray | None = None,
                 sets: np.ndarray | None = None) -> np.ndarray:
        """M_i >= sup over the box of ||g_i||_2, per node: |g_i1| + |g_i2| bounded term by term
        (`g_parts`, the paper's eq. boundM generalised)."""
        return self.g_parts(network, box, corners, sets).sum(axis=1) * (1 + MARGIN)

    def g_parts(self, network: Network, box: Box, corners: np.ndarray | None = None,
                sets: np.ndarray | None = None) -> np.ndarray:
        """(N, 2): m_ik >= sup over the box of |g_ik|, per node and component, by the triangle
        inequality on each term, evaluated in arb from the network's numbers and rounded up, so
        that no cancellation (omega_i^2 + a21 for omega_i one ulp from the split's) can make a
        bound smaller than the supremum.  The re-check recomputes them on its own
        (`quad.recheck.g_bound_balls`, whose balls may end a rounding above these: the claimed
        values carry a margin of MARGIN over the rigorous upper ends).  `corners` (N, 2): node i's
        own box (p_i, v_i), inside `box`, where a proof bounds each node apart (default: every node on `box`);
        `sets` (N, 4): node i's proven ellipse (q11, q12, q22, level), where the term-by-term bound is
        taken over the ellipse's part inside node i's box when that is smaller (`verified.regions`)."""
        pv = np.tile(box.corner, (network.N, 1)) if corners is None else np.asarray(corners, dtype=float)
        al, be, ga, om = (np.abs(network.alpha), np.abs(network.beta), network.gamma, network.omega)
        out = np.zeros((network.N, 2))
        if self.kind == "averaged":  # g_i1 = 0: the position equation x1' = x2 is common
            av = {k: arb(float(x)) for k, x in network.averaged().items()}
            for i in range(network.N):
                p, v = arb(float(pv[i, 0])), arb(float(pv[i, 1]))
                m = (abs(arb(float(network.alpha[i])) - av["alpha"]) * p * p * v
                     + abs(arb(float(network.beta[i])) - av["beta"]) * v * v * v
                     + abs(arb(float(ga[i])) - av["gamma"]) * v
                     + abs(arb(float(om[i])) ** 2 - av["omega"] ** 2) * p)
                out[i, 1] = upper(m)
        else:
            a = [[arb(float(x)) for x in row] for row in self.A]
            for i in range(network.N):
                p, v = arb(float(pv[i, 0])), arb(float(pv[i, 1]))
                out[i, 0] = upper(abs(a[0][0]) * p + abs(1 - a[0][1]) * v)
                out[i, 1] = upper((arb(float(al[i])) * p * p + arb(float(be[i])) * v * v) * v
                                  + abs(arb(float(ga[i])) - a[1][1]) * v + abs(arb(float(om[i])) ** 2 + a[1][0]) * p)
        if sets is not None:
            for i in range(network.N):
                for k, coef in enumerate(self.term_coefficients(network, i)):
                    q = (float(sets[i, 0]), float(sets[i, 1]), float(sets[i, 2]))
                    found = sup_on_ellipse(coef, q, float(sets[i, 3]), float(pv[i, 0]), float(pv[i, 1]))
                    if found is not None:
                        out[i, k] = min(out[i, k], found)
        return out * (1 + MARGIN)

    def term_coefficients(self, network: Network, i: int) -> tuple[tuple[arb, arb, arb, arb], ...]:
        """For g_i1 and g_i2, the arb coefficients (k1, k2, k3, k4) >= 0 of |g_ik| <= k1 |x1| +
        k2 |x2| + k3 x1^2 |x2| + k4 |x2|^3 (the triangle inequality on each term, as `g_parts`)."""
        zero = arb(0)
        al, be, ga, om = (arb(float(getattr(network, k)[i])) for k in ("alpha", "beta", "gamma", "omega"))
        if self.kind == "averaged":
            av = {k: arb(float(x)) for k, x in network.averaged().items()}
            return ((zero, zero, zero, zero),
                    (abs(om * om - av["omega"] ** 2), abs(ga - av["gamma"]), abs(al - av["alpha"]),
                     abs(be - av["beta"])))
        (a11, a12), (a21, a22) = ((arb(float(x)) for x in row) for row in self.A)
        return ((abs(a11), abs(1 - a12), zero, zero), (abs(om * om + a21), abs(ga - a22), abs(al), abs(be)))

    def to_dict(self) -> dict[str, Any]:
        a = [list(r) for r in self.A] if self.kind == "linear" else None
        return {"label": self.label, "kind": self.kind, "A": a}


def paper_split(network: Network) -> Split:
    """The corollary's h(x) = [0, gamma~ x_2], gamma~ the mean of gamma_i; for unequal gamma_i the
    rest (gamma_i - gamma~) x_i2 goes into g_i (beyond the paper)."""
    return Split(A=((0.0, 0.0), (0.0, float(np.mean(network.gamma)))), label="paper: A = diag(0, γ~)")


def zero_split() -> Split:
    """h = 0: the whole field is the bounded part."""
    return Split(label="A = 0 (all of f_i bounded)")


def averaged_linear_split(network: Network) -> Split:
    """h = the linearisation at 0 of the averaged node, A = [[0, 1], [-omega~^2, gamma~]]."""
    av = network.averaged()
    return Split(A=((0.0, 1.0), (-av["omega"] ** 2, av["gamma"])), label="averaged linear part")


def averaged_node_split() -> Split:
    """h = the averaged node itself (nonlinear): g_i is only the heterogeneity."""
    return Split(label="averaged node (nonlinear h)", kind="averaged")


def split_from_dict(data: Any, where: str = "split") -> Split:
    """{"A": [[a11, a12], [a21, a22]], "label": "..."} or {"kind": "averaged"} (the --split file)."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected an object {{\"A\": [[a11, a12], [a21, a22]]}}")
    for key in data:
        if key not in ("A", "label", "kind"):
            raise InputError(f"{where}: unknown key {key!r} (expected A, label, kind)")
    label = data.get("label", "user split")
    if not isinstance(label, str):
        raise InputError(f"{where}: label must be a string")
    if data.get("kind") == "averaged":
        return Split(label=label, kind="averaged")
    a = data.get("A")
    if not (isinstance(a, list) and len(a) == 2 and all(isinstance(r, list) and len(r) == 2 for r in a)):
        raise InputError(f"{where}: A must be a 2 x 2 list of numbers, got {str(a)[:40]}")
    return Split(A=((a[0][0], a[0][1]), (a[1][0], a[1][1])), label=label)


def default_split(network: Network) -> Split:
    """The paper's split for fsc (its corollary).  For psc and hkb, whose coupling acts on the
    velocity only, the averaged linear part h(x) = [[0, 1], [-omega~^2, gamma~]] x: the
    position dynamics x1' = x2 stays in h (the paper's split would put it in g_i and leave the
    position difference uncontracted: no certificate at any strength), the nonlinearity goes
    into the bounded part."""
    return paper_split(network) if isinstance(network.coupling, FullState) else averaged_linear_split(network)
