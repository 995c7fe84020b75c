"""The rigorous re-check of the node-wise certificate: interval arithmetic (python-flint arb)
over a cover of every node's level curve, independent of the search that proposed the sets.

What is checked, for every node i and its ellipse {x^T Q_i x <= r_i} (floats, read exactly):

* Q_i is positive definite (Sylvester, in arb);
* on the whole level curve x(theta) = sqrt(r_i) L_i^{-T} (cos theta, sin theta), theta over
  a cover of [0, 2 pi] by intervals (cos, sin, sqrt in arb), the worst-case rate
  max dW_i/dt over all admissible inputs is < 0 for certain (`own_rate` plus the input
  bound, evaluated with balls).  Admissible: every neighbour in its own ellipse (the exact
  support function for a linear coupling; the ellipse's box, edge by edge, for HKB) and
  |zeta| <= A.

Every model number enters as a ball containing the exact value: a_ij / N_i, d_i = sum_j
a_ij / N_i, omega^2 and the coupling's Gamma (whose float entries c * G may be rounded)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.bounds.node import own_rate
from hkbproof.bounds.sets import Ellipse
from hkbproof.model.network import Network
from hkbproof.verified.intervals import (
    Cells,
    CoverResult,
    Interval,
    arb,
    ball,
    cholesky_2x2,
    cover,
    ellipse_point,
    nonneg_sqrt,
    split_at_zero,
    sqr,
    two_pi_upper,
    upper,
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class NodeCheck:
    """The re-check of one node's boundary condition: `ok` iff every cell passed."""

    node: Any
    ok: bool
    cells: int
    depth: int
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def exact_ball(value: float) -> arb:
    """A ball containing the exact product that `value` (one float multiplication) rounded."""
    return arb(value, abs(value) * 2.0**-52)


def _neighbours(network: Network, i: int) -> tuple[list[int], list[arb]]:
    a = sp.csr_array(network.adjacency)
    lo, hi = a.indptr[i], a.indptr[i + 1]
    count = int(network.neighbour_counts[i])
    pairs = [(int(j), arb(float(w)) / count) for j, w in zip(a.indices[lo:hi], a.data[lo:hi], strict=True) if w > 0]
    return [j for j, _ in pairs], [w for _, w in pairs]


@dataclasses.dataclass(frozen=True)
class NodeBalls:
    """Node i's data as balls: (alpha, beta, gamma, omega^2, own entries), weights, Gamma."""

    params: tuple[arb, ...]
    neighbours: list[int]
    weights: list[arb]
    gamma: tuple[arb, arb, arb, arb] | None  # Gamma11, Gamma12, Gamma21, Gamma22
    amplitude: arb


def node_balls(network: Network, i: int) -> NodeBalls:
    nbrs, weights = _neighbours(network, i)
    g = network.coupling.gamma()
    gam = None if g is None else tuple(exact_ball(float(v)) for v in g.ravel())
    d = sum(weights, arb(0))
    own = [arb(0)] * 4 if gam is None else [d * v for v in gam]
    om = arb(float(network.omega[i]))
    params = (arb(float(network.alpha[i])), arb(float(network.beta[i])), arb(float(network.gamma[i])), om * om, *own)
    amp = arb(network.entrainment.amplitude) if network.entrainment is not None else arb(0)
    return NodeBalls(params, nbrs, weights, gam, amp)  # type: ignore[arg-type]


def quadratic_ball(ell: Ellipse, x: np.ndarray) -> arb:
    """W(x) = x^T Q x at the float state x (2,) as an arb ball (x enters exactly)."""
    x1, x2 = arb(float(x[0])), arb(float(x[1]))
    return arb(ell.q11) * x1 * x1 + 2 * arb(ell.q12) * x1 * x2 + arb(ell.q22) * x2 * x2


def inside_set(ell: Ellipse, x: np.ndarray) -> bool:
    """x lies in {W <= level}, decided in arb (a float comparison could decide it wrongly)."""
    return bool(quadratic_ball(ell, x) <= arb(ell.level))


def box_upper(ell: Ellipse) -> tuple[float, float]:
    """Float upper bounds of the ellipse's half-widths sqrt(r Q^{-1}_kk), from arb."""
    q11, q12, q22, r = (arb(v) for v in (ell.q11, ell.q12, ell.q22, ell.level))
    det = q11 * q22 - q12 * q12
    return upper((r * q22 / det).sqrt()), upper((r * q11 / det).sqrt())


def worst_rate(network: Network, nb: NodeBalls, q: tuple[arb, arb, arb], x1: arb, x2: arb,
          nbr_data: list[tuple[Any, ...]]) -> arb:
    """A ball containing max over admissible inputs of dW/dt at every point of (x1, x2)."""
    own, g1, g2 = own_rate(q, nb.params, x1, x2, sqr)
    total: arb = own + nb.amplitude * abs(g2)
    if nb.gamma is not None:
        G11, G12, G21, G22 = nb.gamma
        y1, y2 = G11 * g1 + G21 * g2, G12 * g1 + G22 * g2
        for w, (l11, l21, l22, sr) in zip(nb.weights, nbr_data, strict=True):
            z1 = y1 / l11
            z2 = (y2 - l21 * z1) / l22
            total += w * sr * nonneg_sqrt(sqr(z1) + sqr(z2))
        return total
    u2 = Interval(arb(0))
    for w, (p, v) in zip(nb.weights, nbr_data, strict=True):
        d2 = Interval(x2 - ball(-v, v))
        psi = None
        for half in split_at_zero(x1 - ball(-p, p)):
            piece = network.coupling.edge_response(Interval(half), d2)[1]
            psi = piece.v if psi is None else psi.union(piece.v)
        u2 = u2 - Interval(w) * Interval(psi)  # type: ignore[arg-type]
    return total + (Interval(g2) * u2).v


def cover_level_curve(network: Network, nb: NodeBalls, q: tuple[Any, Any, Any], chol: tuple[Any, ...], radius: Any,
                      nbr_data: list[tuple[Any, ...]], *, max_depth: int = 14,
                      max_cells: int = 50_000) -> CoverResult:
    """dW/dt < 0 proven on the whole level curve x^T Q x = radius^2 of a node (parametrised by
    theta over a full turn, cells of theta in arb), for every input `nbr_data` allows."""
    def check(cells: Cells) -> np.ndarray:
        out = np.zeros(len(cells), dtype=bool)
        for k in range(len(cells)):
            x1, x2 = ellipse_point(chol, radius, ball(cells.lo[k, 0], cells.hi[k, 0]))
            out[k] = bool(worst_rate(network, nb, q, x1, x2, nbr_data) < 0)
        return out

    return cover(Cells.grid([0.0], [two_pi_upper()], 64), check, max_depth=max_depth, max_cells=max_cells)


def check_node(network: Network, i: int, sets: Sequence[Ellipse], *, max_depth: int = 14,
               max_cells: int = 50_000) -> NodeCheck:
    """Boundary condition (B_i) of `bounds.node` on the whole level curve of node i, in arb."""
    node = network.node_ids[i]
    ell = sets[i]
    try:
        chol = cholesky_2x2(*ell.shape)
        nbr_chols = [cholesky_2x2(*sets[j].shape) for j in _neighbours(network, i)[0]]
    except ValueError as exc:
        return NodeCheck(node=node, ok=False, cells=0, depth=0, detail=str(exc))
    nb = node_balls(network, i)
    q = (arb(ell.q11), arb(ell.q12), arb(ell.q22))
    radius = arb(ell.level).sqrt()
    nbr_data: list[tuple[Any, ...]]
    if nb.gamma is not None:
        nbr_data = [(*c, arb(sets[j].level).sqrt()) for j, c in zip(nb.neighbours, nbr_chols, strict=True)]
    else:
        nbr_data = [box_upper(sets[j]) for j in nb.neighbours]

    res = cover_level_curve(network, nb, q, chol, radius, nbr_data, max_depth=max_depth, max_cells=max_cells)
    detail = ("dW/dt < 0 on the whole level curve for every admissible input" if res.ok else
              f"not proven near theta in [{res.failed[0][0]:.6g}, {res.failed[1][0]:.6g}]" if res.failed else "failed")
    return NodeCheck(node=node, ok=res.ok, cells=res.cells, depth=res.depth, detail=detail)


def check_nodewise(network: Network, sets: Sequence[Ellipse]) -> tuple[NodeCheck, ...]:
    """Every node's boundary condition re-checked in arb (the whole certificate)."""
    if len(sets) != network.N:
        raise ValueError(f"expected {network.N} node sets, got {len(sets)}")
    return tuple(check_node(network, i, sets) for i in range(network.N))

