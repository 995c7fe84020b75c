"""Node-wise small gain: a robust invariant ellipse per node, and the fixed point over the
network that makes their product forward invariant (the search, in floats; the proof is
`bounds.check.check_nodewise`).

For node i with the set {W_i <= r_i}, W_i(x) = x^T Q_i x, the boundary condition is

    max over admissible inputs of  dW_i/dt  <  0   on  {W_i = r_i}                     (B_i)

where "admissible" means: every neighbour j in its own set {W_j <= r_j} and |zeta| <= A.
For a linear coupling the maximum is explicit: with u_i = -d_i Gamma x_i + w_i and
w_i = (1/N_i) sum_j a_ij Gamma x_j + (0, zeta),

    max dW_i/dt = grad W . (f_i(x) - d_i Gamma x) + A |d2 W| + sum_j (a_ij/N_i) h_j(Gamma^T grad W),

h_j(g) = sqrt(r_j g^T Q_j^{-1} g) the support function of neighbour j's ellipse (the
maximum of g . x_j over it, attained, so this is the exact worst case).  For the HKB
coupling the input is bounded edge by edge by interval arithmetic over the neighbour's box.

The fixed point: start from the sets of the nodes without neighbour input, then repeatedly
replace every set by the smallest one (over the quadratic family, shape and level) that
satisfies (B_i) for the inputs the current sets allow.  The sets grow monotonically; when
they stop growing the boundary conditions hold for the sets themselves, and the product is
forward invariant (first-exit argument in `bounds.prove.THEOREM_NODEWISE`).  When the loop gain of
the network is >= 1 they grow without end, and we say so.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import minimize

from hkbproof import progress
from hkbproof.bounds.level_scan import smallest_holding
from hkbproof.bounds.sets import Ellipse, NodeData, is_hkb, node_data
from hkbproof.model.network import Network
from hkbproof.verified.rounded import Rounded, Unrounded

THETA = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)  # the coarse scan of levels
THETA_FINE = np.linspace(0.0, 2 * np.pi, 2048, endpoint=False)  # bisection and consistency
FINE_CIRCLE = (np.cos(THETA_FINE), np.sin(THETA_FINE))
COARSE = THETA_FINE.size // THETA.size  # THETA is every COARSE-th angle of THETA_FINE, bit for bit
SCREEN = 8  # the coarse scan first screens the levels on every SCREEN-th of its angles
HALVINGS = 8  # bisection steps below the first level that holds: to a factor LEVEL_STEP^(1/256)
LEVEL_STEP = 1.25  # ratio of consecutive trial levels before bisection
STRICT = 1e-3  # the search asks dW/dt < -STRICT * level: a margin for the rigorous check
RAISE = (0.0, 0.01, 0.03, 0.1)  # level raises tried at every iteration (boxes grow by at most 5 %)
RAISE_EARLY = (0.2, 0.35)  # ... and from iteration EARLY_AFTER on while it still creeps (at most 16 %)
EARLY_AFTER = 15
INFEASIBLE = 1e9  # objective of a shape without an invariant level (finite: Nelder-Mead compares values)


def own_rate(q: Sequence[Any], nd: NodeData | Sequence[Any], x1: Any, x2: Any,
             sq: Callable[[Any], Any]) -> tuple[Any, Any, Any]:
    """(grad W . (f_i(x) - own x), dW/dx1, dW/dx2) for W = x^T Q x, eq. hkbInternalDynamics:
    written with +, -, * and `sq` only, so it evaluates numpy arrays and arb balls alike.
    `nd` is NodeData or the tuple (alpha, beta, gamma, omega^2, own11, own12, own21, own22)."""
    if isinstance(nd, NodeData):
        nd = (nd.alpha, nd.beta, nd.gamma, nd.omega**2, *nd.own.ravel())
    o11, o12, o21, o22 = nd[4:]
    q11, q12, q22 = q
    g1 = 2 * (q11 * x1 + q12 * x2)
    g2 = 2 * (q12 * x1 + q22 * x2)
    f1 = x2 - (o11 * x1 + o12 * x2)
    f2 = acceleration(nd, x1, x2, sq) - (o21 * x1 + o22 * x2)
    return g1 * f1 + g2 * f2, g1, g2


def acceleration(nd: Sequence[Any], x1: Any, x2: Any, sq: Callable[[Any], Any]) -> Any:
    """x2' of the uncoupled node, eq. hkbInternalDynamics: -(alpha x1^2 + beta x2^2 - gamma) x2 - omega^2 x1
    (nd = (alpha, beta, gamma, omega^2, ...); generic arithmetic, as `own_rate`)."""
    alpha, beta, gamma, om2 = nd[:4]
    return -(alpha * sq(x1) + beta * sq(x2) - gamma) * x2 - om2 * x1


def field_rate_gradient(q: Sequence[Any], nd: Sequence[Any], x1: Any, x2: Any,
                        sq: Callable[[Any], Any]) -> tuple[Any, Any]:
    """grad of phi(x) = grad W . f_i(x) (W = x^T Q x, the uncoupled field of eq.
    hkbInternalDynamics): 2 Q f + J^T grad W, J the Jacobian of f_i (generic arithmetic, as
    `own_rate`; nd = (alpha, beta, gamma, omega^2, ...))."""
    alpha, beta, gamma, om2 = nd[:4]
    q11, q12, q22 = q
    g1 = 2 * (q11 * x1 + q12 * x2)
    g2 = 2 * (q12 * x1 + q22 * x2)
    damp = alpha * sq(x1) + beta * sq(x2) - gamma
    f2 = acceleration(nd, x1, x2, sq)
    j21 = -2 * alpha * x1 * x2 - om2
    j22 = -(damp + 2 * beta * sq(x2))
    d1 = 2 * (q11 * x2 + q12 * f2) + j21 * g2
    d2 = 2 * (q12 * x2 + q22 * f2) + g1 + j22 * g2
    return d1, d2


def split_at_zero(d: Rounded) -> list[Rounded]:
    """[lo, hi] as [lo, min(hi, 0)] and [max(lo, 0), hi]: on each half a product d * d and
    b * d * d are exact ranges (both pieces are kept even when empty; they then coincide)."""
    return [type(d).between(d.lo, np.minimum(d.hi, 0.0)), type(d).between(np.maximum(d.lo, 0.0), d.hi)]


def input_sup(network: Network, nd: NodeData, x1: np.ndarray, x2: np.ndarray, g1: np.ndarray, g2: np.ndarray,
              sets: Sequence[Ellipse] | None) -> np.ndarray:
    """max over admissible inputs of grad W . input (floats; `sets` None: no neighbour input)."""
    out = nd.amplitude * np.abs(g2)
    if sets is None or not nd.neighbours:
        return out
    gam = network.coupling.gamma()
    if gam is not None:
        y1, y2 = gam[0, 0] * g1 + gam[1, 0] * g2, gam[0, 1] * g1 + gam[1, 1] * g2  # Gamma^T grad W
        for j, w in zip(nd.neighbours, nd.weights, strict=True):
            l11, l21, l22 = sets[j].cholesky()
            z1 = y1 / l11
            z2 = (y2 - l21 * z1) / l22
            out = out + w * np.sqrt(sets[j].level * (z1 * z1 + z2 * z2))
        return out
    u2: Rounded = Unrounded.of(0.0)  # a search: ranges in floats to nearest (the check re-proves the sets)
    for j, w in zip(nd.neighbours, nd.weights, strict=True):
        p, v = sets[j].box()
        d2 = Unrounded.between(x2 - v, x2 + v)
        pieces = [network.coupling.edge_response(d1, d2)[1]
                  for d1 in split_at_zero(Unrounded.between(x1 - p, x1 + p))]
        psi = Unrounded.between(np.minimum(pieces[0].lo, pieces[1].lo), np.maximum(pieces[0].hi, pieces[1].hi))
        u2 = u2 - w * psi
    return out + np.maximum(g2 * u2.lo, g2 * u2.hi)


def rate_max(network: Network, nd: NodeData, q: Sequence[float], x: np.ndarray,
             sets: Sequence[Ellipse] | None) -> np.ndarray:
    """max over admissible inputs of dW/dt at the points x (..., 2), floats."""
    x1, x2 = x[..., 0], x[..., 1]
    own, g1, g2 = own_rate(q, nd, x1, x2, np.square)
    return own + input_sup(network, nd, x1, x2, g1, g2, sets)


def boundary_holds(network: Network, nd: NodeData, ell: Ellipse, sets: Sequence[Ellipse] | None) -> bool:
    """(B_i) on the finely sampled level curve, with the search's margin."""
    return bool(rate_max(network, nd, ell.shape, ell.circle_image(*FINE_CIRCLE), sets).max() < -STRICT * ell.level)


def _homogeneous(network: Network, nd: NodeData, sets: Sequence[Ellipse] | None) -> bool:
    """Whether the worst-case rate along rays is a polynomial a s^4 + b s^2 + c s in the radius s
    (`ray_coefficients`): always, except for the HKB coupling with neighbour input (an interval bound
    over the neighbours' boxes)."""
    return sets is None or not nd.neighbours or network.coupling.gamma() is not None


def ray_coefficients(network: Network, nd: NodeData, q: Sequence[float], unit: np.ndarray,
                     sets: Sequence[Ellipse] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`rate_max` at the points s * unit as a polynomial a s^4 + b s^2 + c s in s: (a, b, c) per
    point.  Along a ray the field's energy rate is a s^4 + b s^2 (grad W is linear, the field
    linear plus cubic) and the worst input c s (|grad W| is linear and the support functions
    homogeneous), so three coefficients per point replace a field evaluation per trial level
    (floats: a search).  Every operation is elementwise: the coefficients of a subset of the
    points are those of the subset, bit for bit."""
    x1, x2 = unit[..., 0], unit[..., 1]
    rate, g1, g2 = own_rate(q, nd, np.stack([x1, 2 * x1]), np.stack([x2, 2 * x2]), np.square)  # at s = 1 and 2
    a = (rate[1] - 4 * rate[0]) / 12
    return a, rate[0] - a, input_sup(network, nd, x1, x2, g1[0], g2[0], sets)


def _first_passing(rates: Callable[[np.ndarray, slice], np.ndarray], levels: np.ndarray) -> int | None:
    """The first of `levels` at which every sampled point's rate is below -STRICT * level, or None;
    rates(k, points) gives the rates (len(k), n) at levels[k] on the points (a slice).  A level
    that fails on every SCREEN-th point fails on all, so the levels are screened on those first
    and only the survivors evaluated on every point (the same answer as evaluating all)."""
    bound = -STRICT * levels
    survivors = np.flatnonzero(rates(np.arange(levels.size), slice(None, None, SCREEN)).max(axis=1) < bound)
    for chunk in (survivors[:4], survivors[4:]):  # usually the first survivor passes
        if chunk.size and (ok := rates(chunk, slice(None)).max(axis=1) < bound[chunk]).any():
            return int(chunk[np.argmax(ok)])
    return None


def smallest_level(network: Network, nd: NodeData, shape: tuple[float, float, float],
                   sets: Sequence[Ellipse] | None, at_least: float) -> float | None:
    """The smallest level >= at_least (to a factor 1.25^(1/256)) at which (B_i) holds on
    the sampled curve, or None when none does for boxes up to 1e4: the first level of a
    geometric scan that holds on THETA, then a bisection on THETA_FINE below it."""
    probe = Ellipse(q11=shape[0], q12=shape[1], q22=shape[2], level=1.0)
    p1 = probe.box()[0]  # position half-width at level 1; the box scales with sqrt(level)
    lo = max(at_least, (1e-3 / p1) ** 2)
    levels = lo * LEVEL_STEP ** np.arange(int(np.log((1e4 / p1) ** 2 / lo) / np.log(LEVEL_STEP)) + 1)
    if levels.size == 0:
        return None
    if _homogeneous(network, nd, sets):  # the scan and bisection compiled (the same floats)
        a, b, c = (np.ascontiguousarray(x, dtype=float)
                   for x in ray_coefficients(network, nd, shape, probe.circle_image(*FINE_CIRCLE), sets))
        level = smallest_holding(a, b, c, levels, COARSE, SCREEN, STRICT, HALVINGS)
        return None if np.isnan(level) else float(level)
    unit = probe.boundary(THETA)
    radius = np.sqrt(levels)
    first = _first_passing(lambda k, at: rate_max(network, nd, shape, radius[k][:, None, None] * unit[at][None], sets),
                           levels)
    if first is None:
        return None
    if first == 0:
        return float(levels[0])
    bad, good = levels[first - 1], levels[first]
    for _ in range(HALVINGS):
        mid = np.sqrt(bad * good)
        if boundary_holds(network, nd, probe.with_level(mid), sets):
            good = mid
        else:
            bad = mid
    return float(good)


def _shape(params: np.ndarray) -> tuple[float, float, float]:
    """(q11, q12, q22) = (w, rho sqrt(w), 1), w = exp(params[0]), rho = tanh(params[1])."""
    w = float(np.exp(params[0]))
    return w, float(np.tanh(params[1]) * np.sqrt(w)), 1.0


def best_set(network: Network, nd: NodeData, sets: Sequence[Ellipse] | None, x0: np.ndarray | None,
             start: Sequence[np.ndarray], scale: tuple[float, float],
             max_evals: int) -> tuple[Ellipse, np.ndarray] | None:
    """The ellipse minimising p/p0 + v/v0 (scale = (p0, v0)) among those satisfying (B_i),
    with x0 inside when given; Nelder-Mead over (log q11, atanh rho) from each start."""
    def make(params: np.ndarray) -> Ellipse | None:
        q = _shape(params)
        need = 1e-300 if x0 is None else float(Ellipse(q11=q[0], q12=q[1], q22=q[2], level=1).value(x0)) * 1.001
        level = smallest_level(network, nd, q, sets, need)
        return None if level is None else Ellipse(q11=q[0], q12=q[1], q22=q[2], level=level)

    def objective(params: np.ndarray) -> float:
        if abs(params[1]) > 3.0 or abs(params[0]) > 20:
            return INFEASIBLE
        ell = make(params)
        if ell is None:
            return INFEASIBLE
        p, v = ell.box()
        return p / scale[0] + v / scale[1]

    best: tuple[float, np.ndarray] | None = None
    for s in start:
        res = minimize(objective, s, method="Nelder-Mead",
                       options={"maxfev": max_evals, "xatol": 1e-3, "fatol": 1e-4, "initial_simplex":
                                s + np.array([[0.0, 0.0], [0.4, 0.0], [0.0, 0.3]])})
        if res.fun < INFEASIBLE and (best is None or res.fun < best[0]):
            best = (float(res.fun), np.asarray(res.x))
    if best is None:
        return None
    ell = make(best[1])
    return None if ell is None else (ell, best[1])


@dataclasses.dataclass(frozen=True, kw_only=True)
class NodewiseSearch:
    """Outcome of the fixed-point iteration: `sets` when it closed (consistent at their
    levels, with margin), else None and `reason`; `history` holds (p_M, v_M) per iteration."""

    sets: tuple[Ellipse, ...] | None
    history: tuple[tuple[float, float], ...]
    reason: str | None
    last: tuple[Ellipse, ...] = ()  # the last iterate (not proven when sets is None)


def start_shapes(nd: NodeData) -> list[np.ndarray]:
    """Initial shapes: q11 around omega^2 (the energy), small positive cross terms."""
    return [np.array([np.log(max(nd.omega**2, 1e-3) * f), r]) for f in (0.5, 1.0, 2.0) for r in (0.1, 0.4)]


def _box_of(sets: Sequence[Ellipse]) -> tuple[float, float]:
    boxes = np.array([s.box() for s in sets])
    return float(boxes[:, 0].max()), float(boxes[:, 1].max())


def search_nodewise(network: Network, *, contain_x0: bool = True, shape_iterations: int = 8,
                    level_iterations: int = 40, tol: float = 1e-3, growth_cap: float = 100.0) -> NodewiseSearch:
    """Iterate sets -> input bounds -> smallest invariant sets until they stop growing: first
    shapes and levels (Nelder-Mead per node), then, the shapes frozen, the levels alone (a
    monotone iteration that settles instead of jittering with the shapes)."""
    nodes = node_data(network)
    ids = network.node_ids
    x0 = network.x0 if contain_x0 else None
    sets: list[Ellipse] = []
    params: list[np.ndarray] = []
    for nd in nodes:  # iteration 0: no neighbour input
        found = best_set(network, nd, None, None if x0 is None else x0[nd.index], start_shapes(nd), (1.0, 1.0), 60)
        if found is None:
            return NodewiseSearch(sets=None, history=(), reason=(
                f"node {ids[nd.index]!r}: no ellipse in the quadratic family is invariant for it even without "
                "neighbour input (its own dynamics have no such set: e.g. alpha = beta = 0 with gamma > 0 is an "
                "unstable linear oscillator)"))
        sets.append(found[0])
        params.append(found[1])
    scale = [s.box() for s in sets]
    history = [_box_of(sets)]
    frozen = False
    for it in range(1, shape_iterations + level_iterations + 1):
        progress.step("bounds: node-wise small-gain iteration", it, shape_iterations + level_iterations,
                      detail=f"p_M, v_M = {history[-1][0]:.4g}, {history[-1][1]:.4g}")
        new_sets, new_params = [], []
        for nd in nodes:
            x0_i = None if x0 is None else x0[nd.index]
            found = _update(network, nd, sets, x0_i, params[nd.index], scale[nd.index], frozen)
            if found is None:
                return NodewiseSearch(sets=None, history=tuple(history), reason=(
                    f"the small-gain iteration did not close: at iteration {it} node {ids[nd.index]!r} has no "
                    "invariant ellipse for the inputs its neighbours' sets allow"))
            new_sets.append(found[0])
            new_params.append(found[1])
        growth = max(max(n.box()[0] / o.box()[0], n.box()[1] / o.box()[1]) for n, o in zip(new_sets, sets, strict=True))
        box_change = max(abs(a / b - 1) for a, b in zip(_box_of(new_sets), history[-1], strict=True))
        sets, params = new_sets, new_params
        history.append(_box_of(sets))
        if history[-1][0] > growth_cap * history[0][0] or history[-1][1] > growth_cap * history[0][1]:
            return NodewiseSearch(sets=None, history=tuple(history), reason=(
                f"the small-gain iteration did not close: the boxes grew {growth_cap:g}-fold in {it} iterations "
                "(node-wise loop gain >= 1: each node follows its neighbours)"))
        # any family that the update maps into itself will do, not only the least fixed point: when the
        # iteration creeps (loop gain just below 1), the raised sets close long before it converges
        raises = RAISE + (RAISE_EARLY if it >= EARLY_AFTER and growth >= 1 + tol else ())
        final = _consistent(network, nodes, sets, raises)
        if final is not None:
            return NodewiseSearch(sets=final, history=tuple(history), reason=None)
        frozen = frozen or it >= shape_iterations or box_change < tol
    return NodewiseSearch(sets=None, history=tuple(history), last=tuple(sets), reason=(
        f"the small-gain iteration did not close: the boxes still grew after {len(history) - 1} iterations "
        f"(p_M, v_M from {history[0][0]:.3g}, {history[0][1]:.3g} to {history[-1][0]:.3g}, {history[-1][1]:.3g})"))


def _update(network: Network, nd: NodeData, sets: Sequence[Ellipse], x0: np.ndarray | None, params: np.ndarray,
            scale: tuple[float, float], frozen: bool) -> tuple[Ellipse, np.ndarray] | None:
    """Node i's next set: the best shape and level (from its last shape, else afresh), or with
    the shape frozen the smallest level alone."""
    if frozen:
        shape = sets[nd.index].shape
        need = 1e-300 if x0 is None else float(sets[nd.index].with_level(1.0).value(x0)) * 1.001
        level = smallest_level(network, nd, shape, sets, need)
        return None if level is None else (sets[nd.index].with_level(level), params)
    found = best_set(network, nd, sets, x0, [params], scale, 40)
    return found if found is not None else best_set(network, nd, sets, x0, start_shapes(nd), scale, 40)


def _consistent(network: Network, nodes: Sequence[NodeData], sets: Sequence[Ellipse],
                raises: Sequence[float]) -> tuple[Ellipse, ...] | None:
    """The sets with every level raised by a common factor 1 + eps (the first of `raises`
    that works) such that (B_i) holds for each node at its raised level with the inputs of
    the raised sets (sampled check), or None."""
    for eps in raises:
        raised = [s.with_level(s.level * (1 + eps)) for s in sets]
        if all(boundary_holds(network, nd, raised[nd.index], raised) for nd in nodes):
            return tuple(raised)
    return None


def applies(network: Network) -> bool:
    """The node-wise argument covers every coupling (HKB through interval bounds)."""
    return network.coupling.gamma() is not None or is_hkb(network)


def averaged_node(network: Network) -> NodeData:
    """The N_i-weighted averaged node (the mean's own dynamics when the nodes agree), uncoupled."""
    w = network.neighbour_counts / network.neighbour_counts.sum()
    nd = node_data(network)[0]
    return dataclasses.replace(nd, alpha=float(w @ network.alpha), beta=float(w @ network.beta),
                               gamma=float(w @ network.gamma), omega=float(np.sqrt(w @ network.omega_squared)),
                               own=np.zeros((2, 2)), neighbours=(), weights=())
