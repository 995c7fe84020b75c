"""One ellipse for every node: forward invariance under full-state diffusive coupling at any
strength and on any graph, at a cost independent of the number of nodes.

THEOREM_COMMON: with u_i = c sum_j (a_ij / N_i)(x_j - x_i), c >= 0 (FSC, Gamma = c I), let
E = {x^T Q x <= r} be such that every node's own field (eq. hkbInternalDynamics, with its
forcing |zeta| <= A) satisfies dW/dt < 0 at every point of the level curve {W = r}.  At a point
x_i of that curve and any neighbours x_j in E, grad W(x_i) . (x_j - x_i) <= 0 (E is convex and
grad W(x_i) is its outward normal at x_i: W(x_j) <= W(x_i) and W convex), so the coupling never
increases W_i there, dW_i/dt < 0 for every admissible input, and the product E^N is forward
invariant by the first-exit argument of `bounds.prove.THEOREM_NODEWISE`.

The proof is one interval computation for a node whose parameters are the intervals [min, max]
over the network (`check.cover_level_curve` with no neighbour term: every node's rate lies in
that enclosure), and a vectorised outward-rounded check that every x0_i lies in E.  The search
(floats) picks the shape at the worst-looking parameter corner and the smallest level that holds
at all 16 corners and contains x0.
"""

from __future__ import annotations

import itertools

import numpy as np

from hkbproof.bounds.check import NodeBalls, NodeCheck, cover_level_curve
from hkbproof.bounds.node import best_set, smallest_level, start_shapes
from hkbproof.bounds.sets import Ellipse, NodeData
from hkbproof.model.network import Network
from hkbproof.verified.intervals import arb, ball, cholesky_2x2, sqr
from hkbproof.verified.rounded import Rounded, quietly

METHOD = "one ellipse for every node (diffusive full-state coupling)"
THEOREM_COMMON = (
    "Let u_i = c sum_j (a_ij / N_i)(x_j - x_i) with c >= 0 and a_ij >= 0 (full-state coupling), and let E = "
    "{W <= r}, W(x) = x^T Q x, be such that every node's own field (with its forcing) has dW/dt < 0 at every point "
    "of {W = r}. Then E x ... x E is forward invariant, at every strength c and on every graph. Proof: at a point "
    "x_i with W(x_i) = r and neighbours x_j in E, convexity of W gives grad W(x_i) . (x_j - x_i) <= W(x_j) - W(x_i) "
    "<= 0, so the coupling cannot raise W_i there and dW_i/dt < 0 for every admissible input; the first-exit "
    "argument of the node-wise theorem concludes. The condition is checked once, for a node whose parameters are "
    "the intervals [min, max] over the network: every node's rate lies in that enclosure.")
RAISES = (1.0, 1.05, 1.2, 1.5)  # levels tried above the search's, for the rigorous check's margin


def applies(network: Network) -> bool:
    """Full-state coupling Gamma = c I with c >= 0 (or no coupling)."""
    g = network.coupling.gamma()
    return g is not None and g[0, 1] == 0 == g[1, 0] and g[0, 0] == g[1, 1] >= 0


def parameter_corners(network: Network) -> list[NodeData]:
    """The uncoupled nodes at the 16 vertices of the parameter box (alpha, beta, gamma, omega^2 each
    enter the rate once and linearly, so the worst node at each point is a vertex; which one
    depends on the point), the worst-looking first (gamma largest, alpha and beta smallest)."""
    amp = network.entrainment.amplitude if network.entrainment is not None else 0.0
    ends = [(float(v.max()), float(v.min())) if name == "gamma" else (float(v.min()), float(v.max()))
            for name, v in (("alpha", network.alpha), ("beta", network.beta), ("gamma", network.gamma),
                            ("omega", network.omega))]
    return [NodeData(index=0, alpha=a, beta=b, gamma=g, omega=w, amplitude=amp, own=np.zeros((2, 2)),
                     neighbours=(), weights=()) for a, b, g, w in itertools.product(*ends)]


def interval_node(network: Network) -> NodeBalls:
    """A node whose parameters are balls covering every node's (the own field only)."""
    def span(v: np.ndarray) -> arb:
        return ball(float(v.min()), float(v.max()))

    zero = arb(0)
    amp = arb(network.entrainment.amplitude) if network.entrainment is not None else zero
    om2 = sqr(span(network.omega))  # not om * om: arb would treat the two factors as independent
    return NodeBalls((span(network.alpha), span(network.beta), span(network.gamma), om2, zero, zero, zero, zero),
                     [], [], (zero, zero, zero, zero), amp)


def contains_all(ell: Ellipse, x0: np.ndarray) -> bool:
    """Every x0_i in E, decided with outward rounding over all nodes at once."""
    x1, x2 = Rounded.of(x0[:, 0]), Rounded.of(x0[:, 1])
    with quietly():
        w = Rounded.of(ell.q11) * x1 * x1 + Rounded.of(2 * ell.q12) * x1 * x2 + Rounded.of(ell.q22) * x2 * x2
    return bool(np.all(w.hi <= ell.level))


def check_common(network: Network, ell: Ellipse) -> NodeCheck:
    """dW/dt < 0 on the whole level curve of E for the interval node, in arb."""
    try:
        chol = cholesky_2x2(*ell.shape)
    except ValueError as exc:
        return NodeCheck(node="every node", ok=False, cells=0, depth=0, detail=str(exc))
    q = (arb(ell.q11), arb(ell.q12), arb(ell.q22))
    res = cover_level_curve(network, interval_node(network), q, chol, arb(ell.level).sqrt(), [])
    detail = ("dW/dt < 0 on the whole level curve for every node's parameters and forcing" if res.ok else
              f"not proven near theta in [{res.failed[0][0]:.6g}, {res.failed[1][0]:.6g}]" if res.failed else "failed")
    return NodeCheck(node="every node", ok=res.ok, cells=res.cells, depth=res.depth, detail=detail)


def prove_common(network: Network, contain_x0: bool = True) -> tuple[Ellipse, NodeCheck] | str:
    """The common ellipse, re-checked, or the reason there is none."""
    if not applies(network):
        return ("needs full-state coupling (Gamma = c I): a partial or HKB coupling can push a node out of a common "
                "ellipse")
    corners = parameter_corners(network)
    found = best_set(network, corners[0], None, None, start_shapes(corners[0]), (1.0, 1.0), 80)
    if found is None:
        return "no ellipse is invariant for the worst parameter corner of the nodes' own fields"
    shape = found[0].shape
    probe = Ellipse(q11=shape[0], q12=shape[1], q22=shape[2], level=1.0)
    floor = float(np.max(probe.value(network.x0))) * 1.001 if contain_x0 else 1e-300
    levels = [smallest_level(network, c, shape, None, floor) for c in corners]
    if any(v is None for v in levels):
        return "no level of the shape found is invariant at every corner of the nodes' parameter box"
    level = max(v for v in levels if v is not None)
    check = None
    for factor in RAISES:
        ell = probe.with_level(level * factor)
        check = check_common(network, ell)
        if check.ok:
            return ell, check
    assert check is not None
    return f"the rigorous re-check failed: {check.detail}"
