"""A network function of sum type for strong linear coupling, where the node-wise small gain
cannot close (each node follows its neighbours: loop gain 1): the search, in floats.  The
proof is `bounds.network_check.check_network`.

    V(x) = sum_i N_i x_i^T P x_i = S xbar^T P xbar + sum_i N_i e_i^T P e_i,

S = sum_i N_i, xbar the N_i-weighted mean and e_i = x_i - xbar: the mean (the averaged node)
and the disagreement in one function, their exchange terms closing inside it.  Along
eq. qvflc, with M = sym(P Gamma) positive definite,

    dV/dt = sum_i N_i phi_i(x_i) - 2 x^T (L (x) M) x
          <= sum_i N_i phi_i(x_i) - 2 lambda2 sum_i N_i (x_i - m)^T M (x_i - m),   m = xbar,

phi_i(x) = 2 x^T P f_i(x) + 2 A |(P x)_2|, lambda2 <= lambda_2(L_N), the generalised
eigenvalue of (L, D), D = diag(N_i) (x^T L x >= lambda2 sum_i N_i (x_i - xbar)^2).  On {V = R}
we may add nu . sum_i N_i (x_i - m) = 0 and lam (V - R) = 0 for any nu, lam, so

    dV/dt <= sum_i max over {N_i x^T P x <= R} of g_i(x, m),
    g_i(x, m) = N_i [phi_i(x) - 2 lambda2 (x - m)^T M (x - m) + nu . (x - m) + lam (x^T P x - R / S)],

separable in the nodes.  The means lie in {S m^T P m <= R} (convexity); we cut that set into
cells, give each its own (nu, lam) (cutting planes at its centre, `_Problem.best`; a multiplier fixed in m would
lose first order), and prove the node maxima with the cell's means as balls.  If every cell's
maxima sum to < 0, dV/dt < 0 on {V = R}.  Node sets inside {V <= R} (`bounds.budget`) then make the box
tight."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np

from hkbproof import progress
from hkbproof.bounds.budget import node_levels
from hkbproof.bounds.cut_lp import CutLP
from hkbproof.bounds.network_check import lambda2_lower, metric_balls, node_maxima
from hkbproof.bounds.network_cover import mean_cover
from hkbproof.bounds.node import averaged_node, best_set, own_rate, start_shapes
from hkbproof.bounds.node import smallest_level as node_level
from hkbproof.bounds.sets import Ellipse, NetworkCertificate, NetworkQuadratic
from hkbproof.model.network import Network
from hkbproof.verified.intervals import arb

STRICT = 1e-2  # the search asks for dV/dt < -STRICT * R at the sampled means (slack for the proof)
# levels tried for the proof, as multiples of the smallest level at which the sampled function
# closes: a higher level leaves more slack at the cost of a larger set (paper-6 under FSC c = 1
# closes at 2x, not at 1.15x or 1.4x; under c = 3 at 4x, not below)
RAISES = (1.15, 1.4, 2.0, 3.0, 4.0, 6.0)  # tried by `least_passing`
S = TypeVar("S")
T = TypeVar("T")
CUT_ROUNDS = 20  # cutting-plane rounds of the multiplier search at one mean
CUT_POINTS = 16  # ... each adds the grid's most active points per node at the LP's answer, and its maximisers
CUT_TOL = 1e-4  # ... stopped when the LP's lower bound is within this fraction of R (1 % of the STRICT margin)
MULTIPLIER_LIMIT = 1e4  # the LP's box on the multipliers (the sampled LP can be unbounded without it)


def coupling_metric(network: Network, p: np.ndarray) -> np.ndarray | None:
    """M = sym(P Gamma) when it is positive definite (floats; re-proven by the check), else None."""
    g = network.coupling.gamma()
    if g is None or not g.any():
        return None
    m = 0.5 * (p @ g + (p @ g).T)
    return m if np.linalg.eigvalsh(m).min() > 1e-9 * np.abs(m).max() else None


@dataclasses.dataclass(frozen=True)
class _Problem:
    """Everything the float bound needs for one (P, R), stacked over the nodes: the sampled
    regions x (N, G, 2), N_i phi_i there, N_i x^T P x; M, lambda2, S.  Node maxima are refined
    around the best samples (a coarse grid alone misses them, and the multipliers would
    exploit the holes)."""

    ell: Ellipse
    level: float
    m: np.ndarray
    lam2: float
    s: float
    x: np.ndarray
    base: np.ndarray
    w: np.ndarray
    counts: np.ndarray
    params: tuple[np.ndarray, ...]  # alpha, beta, gamma, omega^2, amplitude, each (N, 1)
    step: np.ndarray

    def _g(self, x: np.ndarray, base: np.ndarray, w: np.ndarray, mean: np.ndarray, mult: np.ndarray) -> np.ndarray:
        d = x - mean
        quad = np.einsum("nij,jk,nik->ni", d, self.m, d)
        n = self.counts[:, None]
        return base + n * (-2 * self.lam2 * quad + d @ mult[:2]) + mult[2] * (w - n * self.level / self.s)

    def _at(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N_i phi_i, N_i x^T P x) at points (N, K, 2) of each node's region."""
        alpha, beta, gamma, om2, amp = self.params
        zero = np.zeros_like(alpha)
        rate, _, g2 = own_rate(self.ell.shape, (alpha, beta, gamma, om2, zero, zero, zero, zero),
                               pts[..., 0], pts[..., 1], np.square)
        return self.counts[:, None] * (rate + amp * np.abs(g2)), self.counts[:, None] * self.ell.value(pts)

    def maxima(self, mean: np.ndarray, mult: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """max of g_i(., mean) over each node's region (N,), and where (N, 2): grid, then three
        local refinements."""
        vals = self._g(self.x, self.base, self.w, mean, mult)
        arg = vals.argmax(axis=1)
        best, where = vals.max(axis=1), self.x[np.arange(len(arg)), arg]
        top = np.argsort(vals, axis=1)[:, -4:]
        # the mean itself is a candidate (the synchronised state: near the boundary of the means it is
        # the only configuration, and without it the sampled dual is unbounded)
        centres = np.concatenate([np.take_along_axis(self.x, top[..., None], axis=1),
                                  np.broadcast_to(mean, (len(self.counts), 1, 2))], axis=1)
        step = self.step
        offs = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5)), -1).reshape(-1, 2)
        for _ in range(3):
            pts = (centres[:, :, None, :] + step[:, None, None, None] * offs[None, None]).reshape(len(step), -1, 2)
            base, w = self._at(pts)
            vals = np.where(w <= self.level, self._g(pts, base, w, mean, mult), -np.inf)
            arg = vals.argmax(axis=1)
            better = vals.max(axis=1) > best
            best = np.where(better, vals.max(axis=1), best)
            where = np.where(better[:, None], pts[np.arange(len(arg)), arg], where)
            top = np.argsort(vals, axis=1)[:, -4:]
            centres, step = np.take_along_axis(pts, top[..., None], axis=1), step / 2.5
        return best, where

    def node_maxima(self, mean: np.ndarray, mult: np.ndarray) -> np.ndarray:
        """max of g_i(., mean) over each node's region (N,) (`maxima`)."""
        return self.maxima(mean, mult)[0]

    def bound(self, mean: np.ndarray, mult: np.ndarray) -> float:
        """sum_i max over node i's region of g_i(x, mean) for mult = (nu1, nu2, lam)."""
        return float(self.node_maxima(mean, mult).sum())

    def node_max_over(self, means: Sequence[np.ndarray], mult: np.ndarray) -> np.ndarray:
        """Per node, the max over its region and the given means of g_i (the float screen of a box)."""
        return np.max([self.node_maxima(mean, mult) for mean in means], axis=0)

    def _cuts(self, pts: np.ndarray, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g_i at points (N, K, 2) as const + coef . mult: (N, K) and (N, K, 3) (g is affine in mult)."""
        base, w = self._at(pts)
        d = pts - mean
        n = self.counts[:, None]
        const = base - 2 * self.lam2 * n * np.einsum("nij,jk,nik->ni", d, self.m, d)
        coef = np.stack([n * d[..., 0], n * d[..., 1], w - n * self.level / self.s], axis=-1)
        return const, coef

    def best(self, mean: np.ndarray, start: np.ndarray, goal: float | None = None) -> tuple[float, np.ndarray]:
        """The multiplier minimising the bound at `mean` (or, given a `goal`, one whose bound is
        below it: the search stops once one is found or the LP's lower bound shows none exists).
        The bound is convex in the multiplier (a sum over nodes of maxima of functions affine in
        it), so cutting planes (Kelley): an LP over the sampled points, its answer's maximisers
        added as cuts, until the LP's lower bound meets the bound within CUT_TOL R; `start` is
        kept if nothing beats it.  One HiGHS model (`CutLP`) gains the cuts as rows."""
        n_nodes = len(self.counts)
        start = np.asarray(start, dtype=float)
        lp = CutLP(n_nodes, MULTIPLIER_LIMIT * (1.0 + float(np.abs(start).max())))

        def cut(mult: np.ndarray, extra: np.ndarray) -> None:  # the grid's most active points at mult, and extra
            top = np.argsort(self._g(self.x, self.base, self.w, mean, mult), axis=1)[:, -CUT_POINTS:]
            lp.add(*self._cuts(np.concatenate([np.take_along_axis(self.x, top[..., None], axis=1), extra], axis=1),
                               mean))

        cut(start, np.broadcast_to(mean, (n_nodes, 1, 2)))
        cut(np.zeros(3), np.broadcast_to(mean, (n_nodes, 1, 2)))
        out = (self.bound(mean, start), start)
        for _ in range(CUT_ROUNDS):
            solved = lp.solve()
            if solved is None:
                break
            low, mult = solved
            vals, where = self.maxima(mean, mult)
            if vals.sum() < out[0]:
                out = (float(vals.sum()), mult)
            if out[0] - low <= CUT_TOL * self.level or (goal is not None and (out[0] < goal or low >= goal)):
                break
            cut(mult, where[:, None, :])
        return out


def problem(network: Network, ell: Ellipse, lam2: float, level: float) -> _Problem:
    m = coupling_metric(network, ell.Q)
    assert m is not None
    inner = ell.with_level(1.0).boundary(np.linspace(0.0, 2 * np.pi, 48, endpoint=False))
    outer = ell.with_level(1.0).boundary(np.linspace(0.0, 2 * np.pi, 192, endpoint=False))
    unit = np.concatenate([(np.linspace(0.0, 0.9, 10))[:, None, None] * inner[None],
                           np.array([0.96, 1.0])[:, None, None] * outer[None]], axis=None).reshape(-1, 2)
    counts = network.neighbour_counts.astype(float)
    x = np.sqrt(level / counts)[:, None, None] * unit[None]
    col = [getattr(network, k)[:, None] for k in ("alpha", "beta", "gamma", "omega_squared")]
    amp = np.full_like(col[0], network.entrainment.amplitude if network.entrainment is not None else 0.0)
    zero = np.zeros_like(col[0])
    rate, _, g2 = own_rate(ell.shape, (*col, zero, zero, zero, zero), x[..., 0], x[..., 1], np.square)
    base = counts[:, None] * (rate + amp * np.abs(g2))
    step = np.sqrt(level / counts) * min(ell.with_level(1.0).box()) / 12
    return _Problem(ell=ell, level=level, m=m, lam2=lam2, s=float(counts.sum()), x=x, base=base,
                    w=counts[:, None] * ell.value(x), counts=counts, params=(*col, amp), step=step)


def mean_of(prob: _Problem, s: float, theta: float) -> np.ndarray:
    """The mean at polar coordinates (s, theta) of {S m^T P m <= R}."""
    return s * prob.ell.with_level(prob.level / prob.s).boundary(np.array(theta))


def closes(prob: _Problem) -> bool:
    """The sampled bound is < -STRICT R at sampled means (the boundary densely, the inside coarsely)."""
    start = np.zeros(3)
    for mean in sample_means(prob):
        val, start = prob.best(mean, start, goal=-STRICT * prob.level)
        if val >= -STRICT * prob.level:
            return False
    return True


def smallest_level(network: Network, ell: Ellipse, lam2: float, floor: float) -> float | None:
    """The smallest R >= floor, in steps of 1.25 from S times the averaged node's own smallest
    invariant level in this shape (the worst case of V is the synchronised state), at which
    the sampled bound closes."""
    guess = node_level(network, averaged_node(network), ell.shape, None, 1e-9)
    level = max(floor, float(network.neighbour_counts.sum()) * (guess or 1.0))
    for k in range(8):
        progress.step("bounds: network function, the smallest level", k + 1, 8, detail=f"R = {level:.4g}")
        if closes(problem(network, ell, lam2, level)):
            return level
        level *= 1.25
    return None


def multipliers(network: Network, prob: _Problem) -> tuple[list[tuple[float, float, float]],
                                                          list[tuple[float, ...]]] | None:
    """Multipliers and proven node bounds such that every mean is covered (claim 4 of
    `bounds.network_check`): start at the sampled means, then add one at the centre of each
    cluster of boxes the cover could not prove, a few rounds.  None if it does not close.

    The rounds run first on float targets (the sampled node maxima plus the tolerance the
    interval maxima are computed to): a level whose float bound is not negative at some mean
    cannot be proven, and finding that costs no interval maxima.  Once the float targets
    cover the means, the multipliers that cover no box are dropped, the interval maxima of the
    rest replace their targets, and the rounds go on from there.  The certificate keeps only
    the multipliers its cover uses (each costs the re-check a cover per node)."""
    cset = NetworkQuadratic(node_set=prob.ell.with_level(prob.level), counts=tuple(int(c) for c in prob.counts))
    p = (arb(prob.ell.q11), arb(prob.ell.q12), arb(prob.ell.q22))
    m = metric_balls(network, p)
    if m is None:
        return None
    mults: list[tuple[float, float, float]] = []
    targets: list[tuple[float, ...]] = []
    tols: list[float] = []
    proven: list[bool] = []

    def rigorous(ks: Sequence[int]) -> list[tuple[float, ...]]:  # the interval maxima of multipliers ks, node by node
        ups = [node_maxima(network, i, cset, prob.lam2, p, m, [mults[k] for k in ks], [tols[k] for k in ks])
               for i in range(network.N)]
        return [tuple(float(np.nextafter(ups[i][j].upper, np.inf)) for i in range(network.N)) for j in range(len(ks))]

    def add(mean: np.ndarray, start: np.ndarray, prove: bool) -> tuple[float, np.ndarray]:
        val, mu = prob.best(mean, start)
        eta = mu[:2] + 4 * prob.lam2 * prob.m @ mean  # the node maxima then no longer depend on the mean
        mults.append((float(eta[0]), float(eta[1]), float(mu[2])))
        tols.append(max(-val, 1e-3 * prob.level) / (4 * network.N))
        # h_i(x; eta) = g_i(x, mean; mu) + N_i (2 lambda2 mean^T M mean + mu . mean + lam R / S)
        shift = prob.counts * (2 * prob.lam2 * mean @ prob.m @ mean + mu[:2] @ mean + mu[2] * prob.level / prob.s)
        targets.append(rigorous([len(mults) - 1])[0] if prove else tuple(prob.node_maxima(mean, mu) + shift + tols[-1]))
        proven.append(prove)
        return val, mu

    start = np.zeros(3)
    for mean in sample_means(prob):
        start = add(mean, start, False)[1]
    before, rounds = np.inf, 0
    while rounds < 6:
        rigour = all(proven)
        progress.step("bounds: network function, multipliers for the means", rounds + 1, 6,
                      detail=f"{len(mults)} so far" + ("" if rigour else " (float targets)"))
        cert = NetworkCertificate(set=cset, lambda2=prob.lam2, multipliers=tuple(mults), targets=tuple(targets),
                                  node_levels=())
        used: set[int] = set()
        res, bad = mean_cover(network, cert, p, m, max_depth=6, used=used)
        if res.ok:
            keep = sorted(used)
            mults, tols = [mults[k] for k in keep], [tols[k] for k in keep]
            if rigour:
                return mults, [targets[k] for k in keep]
            # the float targets close: the interval maxima in their place, and on from there
            fresh = iter(rigorous([i for i, k in enumerate(keep) if not proven[k]]))
            targets = [targets[k] if proven[k] else next(fresh) for k in keep]
            proven = [True] * len(mults)
            before = np.inf
            continue
        if len(bad) >= 0.7 * before:
            return None  # the added multipliers stopped helping: too little slack at this R
        before, rounds = len(bad), rounds + 1
        centres = 0.5 * (bad.lo + bad.hi)
        width = 4 * float(np.max(bad.hi[0] - bad.lo[0]))
        _, first = np.unique(np.round(centres / width), axis=0, return_index=True)
        for k in first[:30]:
            if add(_inside(prob, centres[k]), np.zeros(3), rigour)[0] >= 0:
                return None  # even the float bound is not negative there: R is too small, not the multipliers
    return None


def _closed(network: Network, prob: _Problem) -> tuple[float, Any] | None:
    got = multipliers(network, prob)
    return None if got is None else (prob.level, got)


def least_passing(items: Sequence[S], attempt: Callable[[S], T | None]) -> T | None:
    """attempt's result at the first item where it is not None, for an attempt that keeps passing
    after it passes (more slack at higher levels): every other item first, then the one skipped
    before the first pass (the answer of trying them in turn, with about half the failures)."""
    for k in range(0, len(items), 2):
        if (res := attempt(items[k])) is not None:
            return (below if k and (below := attempt(items[k - 1])) is not None else res)
    return attempt(items[-1]) if len(items) % 2 == 0 else None


def sample_means(prob: _Problem) -> list[np.ndarray]:
    """The means the level search samples: the boundary of S m^T P m <= R densely, the inside coarsely
    (upper half: the lower half is the same problem with eta -> -eta)."""
    pts = []  # (not on the boundary itself: only the synchronised state has such a mean, and the samples miss it)
    for s in (0.999, 0.9, 0.5, 0.0):
        for theta in (np.linspace(0, np.pi, 9)[:-1] if s > 0 else [0.0]):
            pts.append(mean_of(prob, s, theta))
    return pts


def _inside(prob: _Problem, mean: np.ndarray) -> np.ndarray:
    """`mean` pulled radially into {S m^T P m <= R} when it lies outside."""
    ratio = prob.s * float(prob.ell.value(mean)) / (0.999 * prob.level)
    return mean / np.sqrt(ratio) if ratio > 1 else mean


def shapes(network: Network) -> list[Ellipse]:
    """Candidate P: the averaged node's own best invariant ellipse (the worst case of V is the
    synchronised state), then an energy-like ellipse."""
    nd = averaged_node(network)
    out = []
    found = best_set(network, nd, None, None, start_shapes(nd), (1.0, 1.0), 80)
    if found is not None:
        e = found[0]
        out.append(Ellipse(q11=e.q11 / e.q22, q12=e.q12 / e.q22, q22=1.0, level=1.0))
    w2 = nd.omega**2
    out.append(Ellipse(q11=4 * w2, q12=0.15 * np.sqrt(4 * w2), q22=1.0, level=1.0))
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class NetworkSearch:
    certificate: NetworkCertificate | None
    reason: str | None


def search_network(network: Network, *, contain_x0: bool = True) -> NetworkSearch:
    """Search P = [[k, rho sqrt(k)], [rho sqrt(k), 1]] on a grid and the smallest R for each;
    certify the one whose box (max over nodes) has the smallest area."""
    g = network.coupling.gamma()
    if g is None or not g.any():
        return NetworkSearch(certificate=None, reason="the network function needs a linear coupling")
    lam2 = lambda2_lower(network)
    if lam2 <= 0:
        return NetworkSearch(certificate=None, reason="lambda_2(L_N) is not proven positive (disconnected graph?)")
    counts = network.neighbour_counts
    found: list[tuple[float, Ellipse, float]] = []
    for ell in shapes(network):
        if found:
            break  # the first shape that closes (the averaged node's own) is kept
        if coupling_metric(network, ell.Q) is None:
            continue
        floor = float(counts @ ell.value(network.x0)) * 1.001 if contain_x0 else 1e-6
        level = smallest_level(network, ell, lam2, max(floor, 1e-6))
        if level is not None:
            boxes = np.array(NetworkQuadratic(node_set=ell.with_level(level), counts=tuple(counts)).node_boxes())
            found.append((float(boxes[:, 0].max() * boxes[:, 1].max()), ell, level))
    if not found:
        return NetworkSearch(certificate=None, reason=(
            "no network function sum_i N_i x_i^T P x_i closes: for every P tried (sym(P Gamma) positive definite), "
            "dV/dt is not negative on any level set up to the largest tried"))
    for _, ell, level in sorted(found, key=lambda f: f[0])[:2]:
        probs = [problem(network, ell, lam2, level * r) for r in RAISES]
        if (closed := least_passing(probs, functools.partial(_closed, network))) is not None:
            cand = NetworkQuadratic(node_set=ell.with_level(closed[0]), counts=tuple(int(c) for c in counts))
            return NetworkSearch(certificate=NetworkCertificate(
                set=cand, lambda2=lam2, multipliers=tuple(closed[1][0]), targets=tuple(closed[1][1]),
                node_levels=node_levels(network, cand, strict=STRICT, contain_x0=contain_x0)), reason=None)
    return NetworkSearch(certificate=None, reason=(
        "the sampled network function closed, but its proof did not: some means kept a positive bound "
        f"after six rounds of added multipliers, at every level tried ({', '.join(f'{r:g}' for r in RAISES)} "
        "times the smallest that closes)"))
