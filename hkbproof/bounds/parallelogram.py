"""One parallelogram for every node: forward invariance under partial-state coupling at every
strength along its ray and on every graph, at a cost independent of the coupling and of the graph.

THEOREM_PARALLELOGRAM: with u_i = -(1/N_i) sum_j a_ij [0, c1 (x_i1 - x_j1) + c2 (x_i2 - x_j2)]
(PSC, eq. gsipvc), put z = c1 x1 + c2 x2 and Pi = {|x1| <= X, |z| <= Z} with c1 X > Z.  The
coupling moves node i's z by -(c2 / N_i) sum_j a_ij (z_i - z_j): diffusively.  On a face
z_i = Z with every neighbour in Pi, z_j <= Z, so the coupling cannot raise z_i there; on a face
x_i1 = X it does not act at all (x1' = x2 = (z - c1 X) / c2 < 0).  So if every node's own field
(with its forcing) points strictly into Pi on the face z = Z, Pi^N is forward invariant, and
the faces -X, -Z follow because the field is odd and the forcing bound symmetric.

Pi's normals are the directions whose level lines the coupling respects: e1 (the coupling
leaves x1' alone) and (c1, c2) (the coupling is diffusive in z).  These are the eigenvectors of
Gamma^T, Gamma = [[0, 0], [c1, c2]], and no other convex set is shared by the nodes in this way;
under HKB coupling only x2 = const faces are respected, which cannot close a set around an
oscillator (x1 = X needs x2 < 0 all along it), so this argument is for PSC alone.

The face condition scales with the ray: (c1, c2, Z) -> s (c1, c2, Z) multiplies it by s, so one
set proven on the ray holds at every strength on it (a stronger coupling never loses it).

The proof: c1 X > Z in outward-rounded arithmetic; for every node, the rate z' = c1 x2 +
c2 (x2' + A) on the face, over a cover of x1 in [-X, X] whose cells carry the face's x2 range
rounded outward (`verified.rounded`); the nodes one by one up to PER_NODE_UP_TO, above that one
node whose parameters are the intervals [min, max] over the network (the rate is affine in
each parameter).  The search (floats) samples the face for the smallest Z that holds with a
margin and contains every x0.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof.bounds.common import parameter_corners
from hkbproof.bounds.node import acceleration
from hkbproof.model.couplings import PartialState
from hkbproof.model.network import Network
from hkbproof.verified.intervals import Cells, CoverResult, cover
from hkbproof.verified.rounded import Rounded, certainly_above, certainly_below, quietly, square

METHOD = "one parallelogram for every node (partial-state coupling)"
THEOREM_PARALLELOGRAM = (
    "Let u_i = -(1/N_i) sum_j a_ij [0, c1 (x_i1 - x_j1) + c2 (x_i2 - x_j2)] with a_ij >= 0, c1 > 0, c2 > 0 "
    "(partial-state coupling), z = c1 x1 + c2 x2 and Pi = {|x1| <= X, |z| <= Z} with c1 X > Z. If every node's "
    "own field (eq. hkbInternalDynamics, forcing |zeta| <= A) has z' = c1 x2 + c2 (x2' + zeta) < 0 at every point of "
    "Pi with z = Z, then Pi x ... x Pi is forward invariant, on every graph and at every strength s (c1, c2) on the "
    "ray. Proof: the coupling adds -(c2/N_i) sum_j a_ij (z_i - z_j) to z_i', which is <= 0 when z_i = Z and every "
    "z_j <= Z; it leaves x1' = x2 = (z - c1 X)/c2 < 0 on x1 = X. The faces -X, -Z follow by the oddness of the "
    "field (f_i(-x) = -f_i(x), |zeta| <= A symmetric). At a first exit time every active face has a strictly "
    "inward rate, a contradiction (as in the node-wise theorem). The face condition is homogeneous in (c1, c2, Z), "
    "so the same set, scaled, holds along the whole ray.")
PER_NODE_UP_TO = 200  # nodes checked one by one; above, one node with interval parameters
STRICT = 1e-3  # the search asks z' < -STRICT * Z on its samples (a margin for the rigorous check)
SLACK = (1e-9, 1e-6, 1e-3)  # X = (1 + slack) Z / c1: the x1 faces need c1 X > Z, the z faces x2 near 0 there
RAISES = (1.0, 1.01, 1.05, 1.2)  # levels tried above the search's for the rigorous check
GROWTH = 1.5  # ratio of consecutive trial Z in the search
TRIALS = 60  # ... at most (a factor 4e10 above the start), then BISECTIONS halvings of the last step
BISECTIONS = 10
SAMPLES = 2001


@dataclasses.dataclass(frozen=True, kw_only=True)
class Parallelogram:
    """Every node in {|x1| <= X, |c1 x1 + c2 x2| <= Z}: a set of network states (N nodes), its
    gauge max(|x1| / X, |z| / Z) over the nodes, level 1."""

    c1: float
    c2: float
    X: float
    Z: float
    n: int
    level: float = 1.0

    def gauges(self, x: np.ndarray) -> np.ndarray:
        """Each node's gauge max(|x1| / X, |z| / Z) for x (..., N, 2)."""
        x = np.asarray(x, dtype=float)
        z = self.c1 * x[..., 0] + self.c2 * x[..., 1]
        return np.maximum(np.abs(x[..., 0]) / self.X, np.abs(z) / self.Z)

    def value(self, x: np.ndarray) -> np.ndarray:
        """The largest gauge over the nodes of x (..., N, 2): <= 1 exactly in the set."""
        return self.gauges(x).max(axis=-1)

    def scale_into(self, x: np.ndarray, fraction: float) -> np.ndarray:
        """Every node of x (N, 2) scaled onto gauge `fraction` (the gauge is homogeneous and the set a
        product: each node on its own boundary when fraction is 1, the hardest start for the set)."""
        x = np.asarray(x, dtype=float)
        g = self.gauges(x)
        return x * np.where(g > 0, fraction / np.where(g > 0, g, 1.0), 1.0)[:, None]

    def contains_exactly(self, x: np.ndarray) -> bool:
        """Every node of x (N, 2) in the set, decided with outward rounding."""
        x1, x2 = Rounded.of(x[:, 0]), Rounded.of(x[:, 1])
        with quietly():
            z = Rounded.of(self.c1) * x1 + Rounded.of(self.c2) * x2
        return bool(np.all(np.abs(x[:, 0]) <= self.X) and np.all(certainly_below(abs(z), np.nextafter(self.Z, np.inf))))

    def node_box(self) -> tuple[float, float]:
        """(max |x1|, max |x2|) over Pi, rounded up: X and (Z + c1 X) / c2 (at x1 = -X, z = Z)."""
        with quietly():
            top = Rounded.of(self.Z) + Rounded.of(self.c1) * self.X
        return self.X, float(np.nextafter(top.hi / self.c2, np.inf))

    def vertices(self) -> np.ndarray:
        """The four corners in the (x1, x2) plane (for figures)."""
        x1 = np.array([self.X, self.X, -self.X, -self.X])
        z = np.array([self.Z, -self.Z, -self.Z, self.Z])
        return np.c_[x1, (z - self.c1 * x1) / self.c2]

    def formula(self) -> str:
        return f"max(|x1| / {self.X!r}, |{self.c1!r} x1 + {self.c2!r} x2| / {self.Z!r})"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "parallelogram", "c1": self.c1, "c2": self.c2, "X": self.X, "Z": self.Z,
                "gauge": self.formula(), "level": self.level}


def applies(network: Network) -> str | None:
    """None when the theorem applies, else why not."""
    cp = network.coupling
    if not isinstance(cp, PartialState):
        return ("needs partial-state coupling: its faces are the level lines the PSC coupling respects "
                "(x1, c1 x1 + c2 x2)")
    if not (cp.c1 > 0 and cp.c2 > 0):
        return "needs c1 > 0 and c2 > 0 (the z faces need the velocity term, the x1 faces the position term)"
    return None


def _params(network: Network) -> list[tuple[Any, ...]]:
    """(alpha, beta, gamma, omega^2) as Rounded: each node up to PER_NODE_UP_TO, else one interval node."""
    if network.N <= PER_NODE_UP_TO:
        return [(*(Rounded.of(float(getattr(network, k)[i])) for k in ("alpha", "beta", "gamma")),
                 square(Rounded.of(float(network.omega[i])))) for i in range(network.N)]

    def span(v: np.ndarray) -> Rounded:
        return Rounded.between(float(v.min()), float(v.max()))

    return [(span(network.alpha), span(network.beta), span(network.gamma), square(span(network.omega)))]


def face_rate(params: tuple[Any, ...], c1: float, c2: float, amp: float, Z: float, cells: Cells) -> Rounded:
    """An enclosure of z' = c1 x2 + c2 (x2' + A) on the face z = Z over each x1 cell: the cell's
    x2 range (Z - c1 x1) / c2, rounded outward (IEEE division is correctly rounded: one step out)."""
    with quietly():
        x1 = Rounded.between(cells.lo[:, 0], cells.hi[:, 0])
        num = Rounded.of(Z) - Rounded.of(c1) * x1
        x2 = Rounded(np.nextafter(num.lo / c2, -np.inf), np.nextafter(num.hi / c2, np.inf))
        return Rounded.of(c1) * x2 + Rounded.of(c2) * (acceleration(params, x1, x2, square) + Rounded.of(amp))


def check(network: Network, pi: Parallelogram) -> tuple[bool, str, int]:
    """The theorem's hypotheses, proven (outward rounding): c1 X > Z, and z' < 0 on the face for every node."""
    amp = network.entrainment.amplitude if network.entrainment is not None else 0.0
    if not bool(certainly_above(Rounded.of(pi.c1) * pi.X, pi.Z)):
        return False, "c1 X > Z is not certain", 0
    cells_used = 0
    for k, params in enumerate(_params(network)):
        def negative(cells: Cells, params: tuple[Any, ...] = params) -> np.ndarray:
            return certainly_below(face_rate(params, pi.c1, pi.c2, amp, pi.Z, cells), 0.0)

        res: CoverResult = cover(Cells.grid([-pi.X], [pi.X], 64), negative, max_depth=14)
        cells_used += res.cells
        if not res.ok:
            who = f"node {network.node_ids[k]!r}" if network.N <= PER_NODE_UP_TO else "the interval node"
            where = f" near x1 = {res.failed[0][0]:.6g}" if res.failed else ""
            return False, f"z' < 0 on the face z = Z not proven for {who}{where}", cells_used
    who = "every node" if network.N <= PER_NODE_UP_TO else "the interval node (parameters over the network)"
    return True, f"z' < 0 on the whole face z = Z for {who}, c1 X > Z", cells_used


def _search_nodes(network: Network) -> tuple[np.ndarray, ...]:
    """(alpha, beta, gamma, omega^2), each (K, 1), for the sampled search: the nodes themselves up to
    PER_NODE_UP_TO, else the 16 corners of their parameter box (`common.parameter_corners`: the rate is
    affine in each parameter, so its worst node at a point is a corner, as for the interval node checked)."""
    if network.N <= PER_NODE_UP_TO:
        cols = [network.alpha, network.beta, network.gamma, network.omega_squared]
    else:
        corners = parameter_corners(network)
        cols = [np.array([getattr(nd, k) for nd in corners]) for k in ("alpha", "beta", "gamma", "omega")]
        cols[3] = cols[3] ** 2
    return tuple(np.asarray(c, dtype=float)[:, None] for c in cols)


def _holds(nd: tuple[np.ndarray, ...], c1: float, c2: float, amp: float, Z: float, X: float, x1: np.ndarray) -> bool:
    """The sampled face condition with the search's margin, every search node at once (floats)."""
    x2 = (Z - c1 * x1) / c2
    rate = c1 * x2 + c2 * (acceleration(nd, x1[None], x2[None], np.square) + amp)
    return bool(rate.max() < -STRICT * Z)


def prove_parallelogram(network: Network, contain_x0: bool = True) -> tuple[Parallelogram, str, int] | str:
    """The smallest parallelogram found whose hypotheses are proven, with the check's detail and
    cell count, or the reason there is none."""
    why = applies(network)
    if why is not None:
        return why
    cp = network.coupling
    assert isinstance(cp, PartialState)
    c1, c2 = float(cp.c1), float(cp.c2)
    amp = network.entrainment.amplitude if network.entrainment is not None else 0.0
    x0 = np.asarray(network.x0, dtype=float)
    z_floor = float(np.abs(c1 * x0[:, 0] + c2 * x0[:, 1]).max()) * 1.001 if contain_x0 else 0.0
    x_floor = float(np.abs(x0[:, 0]).max()) * 1.001 if contain_x0 else 0.0
    nodes = _search_nodes(network)
    def closes(z: float) -> float | None:  # the X of the first slack at which Z = z holds when sampled
        for slack in SLACK:
            x = max((1 + slack) * z / c1, x_floor)
            if _holds(nodes, c1, c2, amp, z, x, np.linspace(-x, x, SAMPLES)):
                return x
        return None

    lo, Z = 0.0, max(z_floor, 1e-3 * (c1 + c2))
    X = closes(Z)
    for _ in range(TRIALS):
        if X is not None:
            break
        lo, Z = Z, Z * GROWTH
        X = closes(Z)
    else:
        return "no parallelogram closes: the sampled face condition fails at every Z tried"
    for _ in range(BISECTIONS if lo > 0 else 0):  # the smallest Z that holds, to 0.1 % (hi always holds)
        mid = 0.5 * (lo + Z)
        found = closes(mid)
        lo, Z, X = (lo, mid, found) if found is not None else (mid, Z, X)
    assert X is not None
    detail = "not tried"
    for factor in RAISES:
        pi = Parallelogram(c1=c1, c2=c2, X=max(X * factor, x_floor), Z=Z * factor, n=network.N)
        ok, detail, cells = check(network, pi)
        if ok and (not contain_x0 or pi.contains_exactly(x0)):
            return pi, detail, cells
    return f"the rigorous re-check failed: {detail}"
