"""The rigorous re-check of a `NetworkCertificate` (bounds_network), in arb, independent of
the search: every claim is proven again from the certificate's floats.

1. lambda2 <= lambda_2(L_N): L - lambda2 (D - d d^T / S), last row and column removed, is
   positive definite (LDL^T in arb).
2. M = sym(P Gamma) is positive definite (Sylvester in arb, Gamma as balls).
3. For every multiplier k and node i, h_i < targets[k][i] on the whole region
   {N_i x^T P x <= R}: a cover of its bounding box by boxes (those certainly outside the
   region dropped), h bounded by the mean-value form h(c) + grad h(X) . (X - c).
4. Every mean m of the set (S m^T P m <= R) has a multiplier whose bound is negative there
   (`bounds.network_cover`, which also holds the covers' shared helpers).
5. Every node set x_i^T P x_i <= r_i below the trivial R / N_i satisfies its boundary
   condition with the budget input bound (a cover of its level curve).

3 and 4 give dV/dt < 0 on {V = R} (`bounds.network`), 5 gives dW_i/dt < 0 on {W_i = r_i}
within K, so K is forward invariant (`bounds.prove.THEOREM_NETWORK`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hkbproof.bounds.check import NodeBalls, NodeCheck, cover_level_curve, exact_ball, node_balls
from hkbproof.bounds.network_cover import NEAR, Q3, bounding_cells, mean_cover, quad
from hkbproof.bounds.node import field_rate_gradient, own_rate
from hkbproof.bounds.sets import NetworkCertificate, NetworkQuadratic
from hkbproof.model import graphs
from hkbproof.model.network import Network
from hkbproof.verified.branch import cover_many, maximise_many
from hkbproof.verified.intervals import (
    Cells,
    CoverResult,
    MaxResult,
    arb,
    ball,
    cholesky_2x2,
    is_pos_definite,
    pos_definite_2x2,
    sqr,
    upper,
)
from hkbproof.verified.rounded import Rounded, certainly_above, quietly, square


def lambda2_lower(network: Network) -> float:
    """The search's lower bound of lambda_2(L_N) (claim 1 re-proves it from the exact weights):
    L - l (D - d d^T / S) with its last row and column removed is positive definite (arb
    LDL^T), hence x^T L x >= l sum_i N_i (x_i - xbar)^2 for all x (both sides are invariant
    under x -> x + t 1).  0 when none is proven."""
    lam = graphs.lambda2(network.adjacency)
    d = network.neighbour_counts.astype(float)
    lap = graphs.laplacian(network.adjacency)
    for shrink in (1e-6, 1e-4, 1e-2, 1e-1):
        low = lam * (1 - shrink)
        m = lap - low * (np.diag(d) - np.outer(d, d) / d.sum())
        if low > 0 and is_pos_definite(m[:-1, :-1]):
            return float(low)
    return 0.0


def check_lambda2(network: Network, low: float) -> bool:
    """Claim 1: x^T L x >= low sum_i N_i (x_i - xbar)^2 for all x."""
    if low < 0:
        return False
    d = [int(k) for k in network.neighbour_counts]
    w = network.adjacency.toarray() if graphs.is_sparse(network.adjacency) else network.adjacency
    n, total, lo = len(d), sum(d), arb(float(low))
    # assembled in arb from the exact weights and counts: L - low (D - d d^T / S), leading (n-1) block
    deg = [sum((arb(float(v)) for v in w[i] if v), arb(0)) for i in range(n - 1)]
    m = [[(deg[i] if i == j else -arb(float(w[i, j]))) - lo * ((d[i] if i == j else 0) - arb(d[i] * d[j]) / total)
          for j in range(n - 1)] for i in range(n - 1)]
    return is_pos_definite(m)


def metric_balls(network: Network, p: Q3) -> Q3 | None:
    """Claim 2: M = sym(P Gamma) as balls, or None unless it is positive definite for certain."""
    g = network.coupling.gamma()
    if g is None:
        return None
    g11, g12, g21, g22 = (exact_ball(float(v)) for v in g.ravel())
    p11, p12, p22 = p
    a12, a21 = p11 * g12 + p12 * g22, p12 * g11 + p22 * g21
    m = (p11 * g11 + p12 * g21, (a12 + a21) / 2, p12 * g12 + p22 * g22)
    return m if pos_definite_2x2(*m) else None


def _h_terms(p: tuple[Any, ...], m: tuple[Any, ...], params: tuple[Any, ...], lam2: Any, mult: tuple[Any, ...],
             amplitude: Any, count: int, sq: Callable[[Any], Any]) -> tuple[Callable[..., Any], ...]:
    """(value, grad, entrain) of h_i for constants as arb balls or `Rounded` (one formula, two arithmetics)."""
    eta1, eta2, lam = mult

    def value(x1: Any, x2: Any) -> Any:  # h_i without the entrainment term
        rate = own_rate(p, params, x1, x2, sq)[0]
        return count * (rate - 2 * lam2 * quad(m, x1, x2, sq) + eta1 * x1 + eta2 * x2 + lam * quad(p, x1, x2, sq))

    def grad(x1: Any, x2: Any) -> tuple[Any, Any]:
        d1, d2 = field_rate_gradient(p, params, x1, x2, sq)
        return (count * (d1 - 4 * lam2 * (m[0] * x1 + m[1] * x2) + eta1 + 2 * lam * (p[0] * x1 + p[1] * x2)),
                count * (d2 - 4 * lam2 * (m[1] * x1 + m[2] * x2) + eta2 + 2 * lam * (p[1] * x1 + p[2] * x2)))

    def entrain(x1: Any, x2: Any) -> Any:
        return count * amplitude * abs(2 * (p[1] * x1 + p[2] * x2))

    return value, grad, entrain


Owned = Callable[[Cells, np.ndarray | None], np.ndarray]  # (cells, each cell's multiplier or None: the first)


@dataclasses.dataclass(frozen=True)
class NodeBound:
    """Upper bounds of h_i over boxes of node i's region (boxes certainly outside it get -inf:
    they hold no state), by the mean-value form h(c) + grad h(X) . (X - c), for several
    multipliers at once (`owner`: each cell's): `fast` for a whole cover at once
    (`verified.rounded`, elementwise: a cell's bound does not depend on the others), `exact`
    cell by cell in arb (the referee), `centre` a float estimate (only to prune)."""

    fast: Owned
    exact: Owned
    centre: Owned

    def upper_of(self, cells: Cells, owner: np.ndarray | None = None) -> np.ndarray:
        """Rigorous upper bounds: the fast ones, arb's where the fast one is not finite."""
        out = self.fast(cells, owner)
        redo = ~np.isfinite(out) & (out != -np.inf)
        if redo.any():
            out[redo] = self.exact(cells.select(redo), None if owner is None else owner[redo])
        return out

    def below(self, cells: Cells, target: float | np.ndarray, owner: np.ndarray | None = None) -> np.ndarray:
        """Per cell: h_i < target (per cell or one) proven on it (fast first; arb re-decides what
        the fast path does not)."""
        target = np.broadcast_to(np.asarray(target, dtype=float), (len(cells),))
        fast = self.fast(cells, owner)
        ok = fast < target
        # arb evaluates the same mean-value form, so it decides differently only within rounding of the
        # fast bound (or where that overflowed): the cells that miss by more are split, not re-decided
        near = ~ok & (~np.isfinite(fast) | (fast - target <= NEAR * (np.abs(fast) + np.abs(target))))
        if near.any():
            ok[near] = self.exact(cells.select(near), None if owner is None else owner[near]) < target[near]
        return ok


def node_bound(network: Network, i: int, cset: NetworkQuadratic, lambda2: float, p: Q3, m: Q3,
               mults: Sequence[float] | Sequence[Sequence[float]]) -> NodeBound:
    """h_i's bounds over boxes of node i's region (`NodeBound`), for one multiplier (eta1, eta2,
    lam) or a sequence of them."""
    mu = np.atleast_2d(np.asarray(mults, dtype=float))
    nb = node_balls(network, i)
    params = (*nb.params[:4], arb(0), arb(0), arb(0), arb(0))  # the coupling is in the -2 lambda2 M term
    count = int(network.neighbour_counts[i])
    region = arb(cset.level) / count
    arb_terms: dict[int, tuple[Callable[..., Any], ...]] = {}
    rp, rm = tuple(Rounded.of(v) for v in p), tuple(Rounded.of(v) for v in m)
    rparams, rlam2, ramp = tuple(Rounded.of(v) for v in params), Rounded.of(lambda2), Rounded.of(nb.amplitude)
    region_hi = Rounded.of(region)

    def owners(cells: Cells, owner: np.ndarray | None) -> np.ndarray:
        return np.zeros(len(cells), dtype=int) if owner is None else owner

    def exact(cells: Cells, owner: np.ndarray | None = None) -> np.ndarray:
        own = owners(cells, owner)
        out = np.empty(len(cells))
        for c in range(len(cells)):
            k = int(own[c])
            if k not in arb_terms:
                arb_terms[k] = _h_terms(p, m, params, arb(lambda2), tuple(arb(float(v)) for v in mu[k]), nb.amplitude,
                                        count, sqr)
            value, grad, entrain = arb_terms[k]
            x1, x2 = ball(cells.lo[c, 0], cells.hi[c, 0]), ball(cells.lo[c, 1], cells.hi[c, 1])
            if quad(p, x1, x2, sqr) > region:
                out[c] = -np.inf
                continue
            c1, c2 = arb(float(x1.mid())), arb(float(x2.mid()))
            g1, g2 = grad(x1, x2)
            mean_value = value(c1, c2) + g1 * (x1 - c1) + g2 * (x2 - c2)
            out[c] = upper(mean_value + entrain(x1, x2))
        return out

    def fast(cells: Cells, owner: np.ndarray | None = None) -> np.ndarray:
        own = owners(cells, owner)
        out = np.full(len(cells), -np.inf)
        with quietly():
            x1, x2 = Rounded.between(cells.lo[:, 0], cells.hi[:, 0]), Rounded.between(cells.lo[:, 1], cells.hi[:, 1])
            inside = ~certainly_above(quad(rp, x1, x2, square), region_hi)
            if not inside.any():
                return out
            x1, x2 = Rounded(x1.lo[inside], x1.hi[inside]), Rounded(x2.lo[inside], x2.hi[inside])
            cell_mu = mu[own[inside]]  # each cell's multiplier, as points (exact)
            f_value, f_grad, f_entrain = _h_terms(rp, rm, rparams, rlam2, tuple(Rounded.of(cell_mu[:, j])
                                                                               for j in range(3)), ramp, count, square)
            c1, c2 = Rounded.of(x1.midpoint()), Rounded.of(x2.midpoint())
            g1, g2 = f_grad(x1, x2)
            out[inside] = (f_value(c1, c2) + g1 * (x1 - c1) + g2 * (x2 - c2) + f_entrain(x1, x2)).hi
        return out

    pf = np.array([[float(p[0].mid()), float(p[1].mid())], [float(p[1].mid()), float(p[2].mid())]])
    mf = np.array([[float(m[0].mid()), float(m[1].mid())], [float(m[1].mid()), float(m[2].mid())]])
    fparams = tuple(float(v.mid()) for v in params)
    amp, limit = float(nb.amplitude.mid()), float(region.mid())

    def centre_value(cells: Cells, owner: np.ndarray | None = None) -> np.ndarray:  # floats: only to prune
        cell_mu = mu[owners(cells, owner)]
        x = 0.5 * (cells.lo + cells.hi)
        rate, _, g2 = own_rate((pf[0, 0], pf[0, 1], pf[1, 1]), fparams, x[:, 0], x[:, 1], np.square)
        qp, qm = np.einsum("ij,jk,ik->i", x, pf, x), np.einsum("ij,jk,ik->i", x, mf, x)
        val = count * (rate - 2 * lambda2 * qm + (x * cell_mu[:, :2]).sum(axis=1) + cell_mu[:, 2] * qp
                       + amp * np.abs(g2))
        return np.where(qp <= limit, val, -np.inf)

    return NodeBound(fast=fast, exact=exact, centre=centre_value)


def _region(cset: NetworkQuadratic, i: int) -> Cells:
    return bounding_cells(cset.node_set.shape, arb(cset.level) / int(cset.counts[i]))


def node_maxima(network: Network, i: int, cset: NetworkQuadratic, lambda2: float, p: Q3, m: Q3,
                mults: Sequence[tuple[float, float, float]], tols: Sequence[float]) -> list[MaxResult]:
    """Rigorous upper bounds of max h_i for each multiplier (what the search proposes as
    targets), to within its tolerance: one branch and bound per multiplier, run together."""
    nb = node_bound(network, i, cset, lambda2, p, m, mults)
    return maximise_many(_region(cset, i), len(mults), nb.upper_of, nb.centre, tol=np.asarray(tols, dtype=float),
                         max_depth=9, max_cells=20_000)


def targets_hold(network: Network, i: int, cset: NetworkQuadratic, lambda2: float, p: Q3, m: Q3,
                 mults: Sequence[tuple[float, float, float]], targets: Sequence[float]) -> list[CoverResult]:
    """Claim 3 for node i and each multiplier with its target: one cover per multiplier, run together."""
    nb = node_bound(network, i, cset, lambda2, p, m, mults)
    goal = np.asarray(targets, dtype=float)
    return cover_many(_region(cset, i), len(mults), lambda cells, owner: nb.below(cells, goal[owner], owner),
                      max_depth=9, max_cells=40_000)


def budget_bound(mu: float, weights: list[arb], caps: list[arb], counts: list[arb], budget: arb) -> arb:
    """The water-filling dual bound of `bounds.budget.budget_dual`, in arb."""
    if mu <= 0:
        return sum((w * r.sqrt() for w, r in zip(weights, caps, strict=True)), arb(0))
    a_mu = arb(mu)
    total = a_mu * budget
    for w, r, n in zip(weights, caps, counts, strict=True):
        clamped = w >= 2 * a_mu * n * r.sqrt()  # the maximiser sqrt(t) = w / (2 mu n) lies beyond sqrt(r)
        total += w * r.sqrt() - a_mu * n * r if clamped else w * w / (4 * a_mu * n)
    return total


def check_node_in_network(network: Network, i: int, cert: NetworkCertificate) -> NodeCheck:
    """Claim 5 for node i."""
    from hkbproof.bounds.budget import budget_mu

    node = network.node_ids[i]
    count = int(network.neighbour_counts[i])
    r_i = cert.node_levels[i]
    if bool(arb(r_i) * count >= arb(cert.set.level)):  # exactly: fl(R / N_i) N_i may round up to R
        return NodeCheck(node=node, ok=True, cells=0, depth=0, detail="level R / N_i: implied by V <= R")
    nb = node_balls(network, i)
    caps = [arb(cert.node_levels[j]) for j in nb.neighbours]
    ncounts = [arb(int(network.neighbour_counts[j])) for j in nb.neighbours]
    budget = arb(cert.set.level) - count * arb(r_i)
    mu = budget_mu([float(w.mid()) for w in nb.weights], [cert.node_levels[j] for j in nb.neighbours],
                   [float(network.neighbour_counts[j]) for j in nb.neighbours], float(budget.mid()))
    g_bound = budget_bound(mu, nb.weights, caps, ncounts, budget)
    ell = cert.set.node_set
    chol = cholesky_2x2(*ell.shape)
    one = NodeBalls(nb.params, [0], [arb(1)], nb.gamma, nb.amplitude)  # one "neighbour": P at radius G_i
    data = [(*chol, g_bound)]
    q, radius = (arb(ell.q11), arb(ell.q12), arb(ell.q22)), arb(r_i).sqrt()

    res = cover_level_curve(network, one, q, chol, radius, data)
    return NodeCheck(node=node, ok=res.ok, cells=res.cells, depth=res.depth,
                     detail="dW/dt < 0 on the whole level curve (budget input bound)" if res.ok else "not proven")


def check_network(network: Network, cert: NetworkCertificate) -> tuple[tuple[str, bool, str], ...]:
    """Every claim re-proven in arb: rows (claim, passed, detail), up to the first that fails;
    the certificate holds iff all pass."""
    rows: list[tuple[str, bool, str]] = []
    p: Q3 = (arb(cert.set.node_set.q11), arb(cert.set.node_set.q12), arb(cert.set.node_set.q22))
    lam_ok = check_lambda2(network, cert.lambda2)
    rows.append(("lambda_2(L_N) lower bound", lam_ok, f"{cert.lambda2:.8g} (LDL^T in arb)"))
    m = metric_balls(network, p)
    rows.append(("sym(P Gamma) positive definite", m is not None, "Sylvester in arb"))
    shapes_ok = len(cert.targets) == len(cert.multipliers) > 0 and all(len(t) == network.N for t in cert.targets)
    rows.append(("one target per multiplier and node", shapes_ok, f"{len(cert.multipliers)} multipliers"))
    if m is None or not lam_ok or not shapes_ok:
        return tuple(rows)
    bad: list[str] = []
    held = [targets_hold(network, i, cert.set, cert.lambda2, p, m, cert.multipliers, [t[i] for t in cert.targets])
            for i in range(network.N)]  # held[i][k]
    used = 0
    for k in range(len(cert.multipliers)):  # reported as the pairs were checked one by one: up to the first failure
        for i in range(network.N):
            used += held[i][k].cells
            if not held[i][k].ok:
                bad.append(f"multiplier {k}, node {network.node_ids[i]!r}")
                break
        if bad:
            break
    rows.append(("node maxima below their targets", not bad,
                 f"{used} cells" + (f"; not proven: {bad[0]}" if bad else "")))
    if bad:
        return tuple(rows)  # the first claim that fails ends the check
    res, _ = mean_cover(network, cert, p, m)
    rows.append(("a multiplier for every mean", res.ok, f"{res.cells} cells"))
    if not res.ok:
        return tuple(rows)
    for i in range(network.N):
        nc = check_node_in_network(network, i, cert)
        rows.append((f"node {nc.node!r} boundary in K", nc.ok, f"{nc.detail} ({nc.cells} cells)"))
    return tuple(rows)


def passed(rows: tuple[tuple[str, bool, str], ...]) -> bool:
    return bool(rows) and all(ok for _, ok, _ in rows)
