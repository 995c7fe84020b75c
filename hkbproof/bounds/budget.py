"""Node sets inside a proven network set (`bounds.network`): the budget input bound.

In K = {V <= R} and {x_i^T P x_i <= r_i}, node i on its boundary leaves the budget
sum_{j != i} N_j x_j^T P x_j <= R - N_i r_i to the others, so its input is at most
    ||Gamma^T grad W_i||_{P^{-1}} G_i,   G_i = max { sum_j (a_ij/N_i) sqrt(t_j) : t_j <= r_j, sum_j N_j t_j <= B },
a water-filling problem whose dual gives, for any mu >= 0, the upper bound
    G_i <= mu B + sum_j max_{0 <= t <= r_j} ((a_ij/N_i) sqrt(t) - mu N_j t).
The budget makes the node-wise loop gain < 1 where plain node sets cannot close.

`node_levels` searches the levels r_i in floats; `bounds.network_check` proves them in arb.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hkbproof.bounds.node import THETA, own_rate
from hkbproof.bounds.sets import Ellipse, NetworkQuadratic, NodeData, node_data
from hkbproof.model.network import Network


def budget_dual(mu: float, weights: Sequence[float], caps: Sequence[float], counts: Sequence[float],
                budget: float) -> float:
    """The dual bound on G_i at mu (floats; `bounds.check` evaluates the same in arb)."""
    if mu <= 0:
        return float(sum(w * np.sqrt(r) for w, r in zip(weights, caps, strict=True)))
    total = mu * budget
    for w, r, n in zip(weights, caps, counts, strict=True):
        total += w * np.sqrt(r) - mu * n * r if w >= 2 * mu * n * np.sqrt(r) else w * w / (4 * mu * n)
    return float(total)


def budget_mu(weights: Sequence[float], caps: Sequence[float], counts: Sequence[float], budget: float) -> float:
    """The mu minimising the dual bound (0 when the budget does not bind), in closed form.

    The dual is convex in mu, with a continuous increasing derivative
        budget - sum_{mu < mu_j} N_j r_j - sum_{mu >= mu_j} a_j^2 / (4 N_j mu^2),   mu_j = a_j / (2 N_j sqrt(r_j)),
    negative near 0 when the budget binds; between consecutive break points mu_j it vanishes at
    sqrt(T / (budget - S)) (S, T the two sums' constants there)."""
    w, r, n = (np.asarray(v, dtype=float) for v in (weights, caps, counts))
    if float(n @ r) <= budget or budget <= 0:
        return 0.0
    keep = (w > 0) & (r > 0)
    w, r, n = w[keep], r[keep], n[keep]
    order = np.argsort(w / (2 * n * np.sqrt(r)))
    w, r, n = w[order], r[order], n[order]
    breaks = w / (2 * n * np.sqrt(r))
    # after the first k break points: S = sum over the rest of N_j r_j, T = sum over the first k of a_j^2 / (4 N_j)
    s_after = np.concatenate([np.cumsum((n * r)[::-1])[::-1], [0.0]])
    t_after = np.concatenate([[0.0], np.cumsum(w * w / (4 * n))])
    for k in range(len(breaks) + 1):
        right = breaks[k] if k < len(breaks) else np.inf
        slope_right = budget - s_after[k + 1] - t_after[k + 1] / right**2 if k < len(breaks) else budget
        if slope_right >= 0:  # the root lies in (breaks[k - 1], right]
            gap = budget - s_after[k]
            mu = float(np.sqrt(t_after[k] / gap)) if gap > 0 and t_after[k] > 0 else float(right)
            mu = min(max(mu, float(breaks[k - 1]) if k > 0 else 0.0), float(right))
            break
    else:  # pragma: no cover - the slope at infinity is the budget, > 0
        return 0.0
    return mu if mu > 0 and budget_dual(mu, weights, caps, counts, budget) < budget_dual(
        0.0, weights, caps, counts, budget) else 0.0


def budget_rate(network: Network, nd: NodeData, ell: Ellipse, level: float, g_bound: float) -> float:
    """max over node i's sampled level curve of dW/dt with the budget input bound."""
    x = ell.with_level(level).boundary(THETA)
    rate, g1, g2 = own_rate(ell.shape, nd, x[:, 0], x[:, 1], np.square)
    gam = network.coupling.gamma()
    assert gam is not None
    y1, y2 = gam[0, 0] * g1 + gam[1, 0] * g2, gam[0, 1] * g1 + gam[1, 1] * g2
    l11, l21, l22 = ell.cholesky()
    z1 = y1 / l11
    z2 = (y2 - l21 * z1) / l22
    amp = nd.amplitude
    return float((rate + amp * np.abs(g2) + g_bound * np.sqrt(z1 * z1 + z2 * z2)).max())


def node_levels(network: Network, cand: NetworkQuadratic, *, strict: float, iterations: int = 25,
                contain_x0: bool = True) -> tuple[float, ...]:
    """Node levels r_i, from the trivial R / N_i (implied by V <= R) downwards: each update
    takes the smallest level (on a grid, ratio 1.02) at which node i's boundary condition
    holds with the budget input bound for the current caps, dW/dt < -strict r_i on the
    sampled curve.  Caps only decrease, so every iterate stays consistent."""
    counts = [float(n) for n in cand.counts]
    ell, big = cand.node_set, cand.level
    # R / N_i rounded up, so that the trivial levels are implied by V <= R exactly (checked in arb)
    levels = [float(np.nextafter(big / n, np.inf)) for n in counts]
    nodes = node_data(network)
    for _ in range(iterations):
        new = list(levels)
        for nd in nodes:
            caps = [levels[j] for j in nd.neighbours]
            ncount = [counts[j] for j in nd.neighbours]
            r = levels[nd.index]
            floor = float(ell.value(network.x0[nd.index])) * 1.001 if contain_x0 else 0.0
            while True:
                trial = r / 1.02
                if trial < floor:
                    break
                budget = big - counts[nd.index] * trial
                mu = budget_mu(nd.weights, caps, ncount, budget)
                g_bound = budget_dual(mu, nd.weights, caps, ncount, budget)
                if budget_rate(network, nd, ell, trial, g_bound) >= -strict * trial:
                    break
                r = trial
            new[nd.index] = r
        done = max(o / n for o, n in zip(levels, new, strict=True)) < 1.001
        levels = new
        if done:
            break
    return tuple(levels)

