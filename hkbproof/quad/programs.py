"""The convex programs behind `quad.theorem.certify_quad` (Clarabel's standard form, `conic`).

With the coupling at scale s along its ray (`Coupling.with_scale`) and a rate delta fixed, the
three conditions of `quad` are linear matrix inequalities in (P, W, S):

    W - sym(P A_v) >= 0              at the node vertices A_v (hypothesis 1)
    s sym(P G_k) - S >= 0            at the coupling's secant vertices G_k at s = 1 (lemma)
    -(W - lam S + delta P) >= 0      at lam = lam_lo and lam = lam_hi (network condition)

Two programs per (split vertices, secant vertices, lam range), assembled in numpy for each
(s, delta):

* `margin(s)`: max t s.t. trace P = 2, P >= 0, the conditions with delta P replaced by t I.
  t > 0 iff a certificate exists at s (shift the PSD P slightly; delta = t / lambda_max(P)).
* `conditioning(s, delta)`: min w11 p11 + 2 w12 |p12| + w22 p22 s.t. P >= I and the conditions:
  the least eps at that rate, since eps^2 delta^2 lambda_min(P) min N_i is that form in P
  (`quad.records.sound_epsilon`, the weights from the bounds of the g_i; P >= I makes
  lambda_min(P) >= 1, and eps is then computed from the hardened P itself).

A solver's answer is never used as it is.  `harden` keeps only P, rebuilds W and S from it
so that the first two conditions hold up to a relative 1e-12, and recomputes the rate the
rebuilt matrices give; `quad.recheck.check_certificate` then re-checks all of it in interval
arithmetic.  Any solver status other than `Solved` counts as "no certificate" and is reported.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from hkbproof import conic

TINY = 1e-12  # relative slack by which hardened conditions hold (the interval check covers rounding)
KAPPA_MAX = 1e8  # cond P beyond this is not searched (eps would be useless anyway)
MAX_SCALE = 1e5  # coupling strengths beyond this are not searched
GAP_PROBES = 24  # extra scales tried between certified ranges

def sym(m: np.ndarray) -> np.ndarray:
    return 0.5 * (m + m.T)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Candidate:
    """A hardened (P, W, S, delta) at scale s; `status` is the solver's for the last solve."""

    P: np.ndarray
    W: np.ndarray
    S: np.ndarray
    delta: float
    scale: float


class Programs:
    """The two programs for one setting (see the module docstring); `statuses` records every
    solver status that was not `Solved` (reported, never silently used)."""

    def __init__(self, node_vertices: Sequence[np.ndarray], secant_vertices: Sequence[np.ndarray],
                 lam_lo: float, lam_hi: float, *, diagonal: bool,
                 weights: tuple[float, float, float] = (1.0, 0.0, 1.0)) -> None:
        self.node_vertices = tuple(np.asarray(a, dtype=float) for a in node_vertices)
        self.secant_vertices = tuple(np.asarray(g, dtype=float) for g in secant_vertices)
        self.lams = (float(lam_lo), float(lam_hi))
        self.diagonal = diagonal
        total = weights[0] + weights[2]
        self.weights = tuple(w / total for w in weights) if total > 0 else (0.5, 0.0, 0.5)  # unit size for the solver
        self.statuses: list[str] = []
        # x = (P, W, S, t): P and W diagonal or full, S full (`conic.basis`); each matrix
        # variable as its coefficients' matrices over the whole of x
        e_p, e_s = conic.basis(diagonal), conic.basis(False)
        q, n = len(e_p), 2 * len(e_p) + len(e_s) + 1
        self._n = n
        self._P, self._W, self._S = (np.zeros((n, 2, 2)) for _ in range(3))
        self._P[:q], self._W[q:2 * q], self._S[2 * q:n - 1] = e_p, e_p, e_s
        self._t = np.zeros((n, 2, 2))
        self._t[-1] = np.eye(2)
        # conditions 1 and 2 at unit kappa and scale: W - sym(P A_v), sym(P G_k) and -S apart
        self._node = np.stack([-self._sym_p(a) for a in self.node_vertices])
        self._gain = np.stack([self._sym_p(g) for g in self.secant_vertices])

    def _sym_p(self, a: np.ndarray) -> np.ndarray:
        """sym(P a) as coefficients over x (n, 2, 2)."""
        pa = self._P @ a
        return 0.5 * (pa + np.swapaxes(pa, -1, -2))

    def _program(self, kappa: float, kappa_s: float, delta: float | None) -> conic.Program:
        """The margin program (delta None) or the conditioning program at kappa delta = delta
        (the data scaled by kappa, see `_scale`)."""
        n, eye = self._n, np.eye(2)
        coef = [self._W[None] + kappa * self._node, kappa_s * self._gain - self._S[None]]
        const = [np.zeros((len(self._node), 2, 2)), np.zeros((len(self._gain), 2, 2))]
        t = np.zeros(n)
        t[-1] = 1.0
        p11, p12, p22 = (self._P[:, 0, 0], self._P[:, 0, 1], self._P[:, 1, 1])
        if delta is None:  # max t: tr P = 2, P >= 0, t <= 1, -(W - lam S) - t I >= 0
            coef += [self._P[None]] + [(-self._W + lam * self._S - self._t)[None] for lam in self.lams]
            const += [np.zeros((1 + len(self.lams), 2, 2))]
            eq_a, eq_b, le_a, le_b, c = p11 + p22, np.array([2.0]), t[None], np.ones(1), -t
        else:
            # P >= I, P <= KAPPA_MAX I, |p12| <= t, -(W - lam S + delta P) >= 0; the small trace
            # term keeps a component the bound does not weigh (w11 = 0 for psc, whose g_i has no
            # position part) from drifting, and P <= KAPPA_MAX I bounds it
            coef += [self._P[None], -self._P[None]] + [(-self._W + lam * self._S - delta * self._P)[None]
                                                       for lam in self.lams]
            const += [-eye[None], KAPPA_MAX * eye[None], np.zeros((len(self.lams), 2, 2))]
            eq_a, eq_b, le_a, le_b = np.zeros((0, n)), np.zeros(0), np.stack([p12 - t, -p12 - t]), np.zeros(2)
            w11, w12, w22 = self.weights
            c = w11 * p11 + 2 * w12 * t + w22 * p22 + 1e-6 * (p11 + p22)
        a, b = conic.psd_rows(np.concatenate(const), np.concatenate(coef))
        return conic.Program(c=c, eq_a=eq_a, eq_b=eq_b, le_a=le_a, le_b=le_b, psd_a=a, psd_b=b)

    def _solve(self, program: conic.Program) -> tuple[np.ndarray, ...] | None:
        """(P, W, S, t) at the solver's solution, or None (its status recorded)."""
        x = program.solve("the QUAD program")
        if isinstance(x, str):
            self.statuses.append(x)
            return None
        p, w, s = (np.einsum("i,ijk->jk", x, m) for m in (self._P, self._W, self._S))
        return p, w, s, np.asarray(x[-1])

    def _scale(self, s: float) -> float:
        """kappa: one over the largest entry of the data at scale s.  The data enter scaled by
        kappa (a change of time scale: the conditions are homogeneous in (A, G, delta) for
        fixed P), so that the solver sees unit-size numbers whatever the size of gamma~ or
        lambda_2; only P is kept from a solution."""
        size = max(max(float(np.abs(a).max()) for a in self.node_vertices),
                   s * self.lams[1] * max(float(np.abs(g).max()) for g in self.secant_vertices))
        return 1.0 / size if size > 0 else 1.0

    def candidate(self, s: float) -> Candidate | None:
        """A hardened certificate at scale s from the margin program (largest shift)."""
        kappa = self._scale(s)
        out = self._solve(self._program(kappa, kappa * float(s), None))
        if out is None or out[3] <= 0:
            return None
        return harden(out[0], out[1] / kappa, out[2] / kappa, self, s)

    def conditioned(self, s: float, delta: float) -> Candidate | None:
        """A hardened certificate at scale s with rate about delta and the least eps (the weights)."""
        kappa = self._scale(s)
        out = self._solve(self._program(kappa, kappa * float(s), kappa * float(delta)))
        return None if out is None else harden(out[0], out[1] / kappa, out[2] / kappa, self, s)


def _lam_max(m: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(sym(m))[-1])


def rate(P: np.ndarray, W: np.ndarray, S: np.ndarray, lams: Sequence[float]) -> float:
    """The largest delta with W - lam S + delta P <= 0 at every lam (a generalised eigenvalue)."""
    ev, vec = np.linalg.eigh(P)
    half = vec @ np.diag(ev**-0.5) @ vec.T
    return min(-_lam_max(half @ (W - lam * S) @ half) for lam in lams)


def _shifted(base: np.ndarray, mats: Sequence[np.ndarray], *, upper: bool) -> np.ndarray:
    """base shifted by the largest violation so that it is >= every m in mats (upper) or <=
    every one; exact when base is the only matrix."""
    sign = 1.0 if upper else -1.0
    worst = max(_lam_max(sign * (m - base)) for m in mats)
    return base + sign * max(worst, 0.0) * np.eye(2)


def harden(P: np.ndarray, W: np.ndarray, S: np.ndarray, progs: Programs, s: float) -> Candidate | None:
    """Rebuild (W, S) so that conditions 1-2 hold with a relative slack TINY, then the rate
    they give.  With one vertex and full matrices W = sym(P A) and S = s sym(P G) exactly
    (the best choices, taken from P alone); otherwise the solver's W (S) shifted by its
    largest violation, so that a diagonal W stays diagonal."""
    P = sym(P)
    if progs.diagonal:
        P = np.diag(np.diag(P))
    ev = np.linalg.eigvalsh(P)
    if not ev[0] > 1e-9 * ev[-1]:
        return None
    P, W, S = P / ev[0], sym(W) / ev[0], sym(S) / ev[0]  # lambda_min(P) = 1, the programs' normalisation
    quads = [sym(P @ a) for a in progs.node_vertices]
    gains = [s * sym(P @ g) for g in progs.secant_vertices]
    if progs.diagonal:
        W, S = np.diag(np.diag(W)), np.diag(np.diag(S))
    W = quads[0] if len(quads) == 1 and not progs.diagonal else _shifted(W, quads, upper=True)
    S = gains[0] if len(gains) == 1 and not progs.diagonal else _shifted(S, gains, upper=False)
    size = max(float(np.abs(W).max()), float(np.abs(S).max()) * max(progs.lams), 1e-300)
    tau = TINY * size
    W, S = W + tau * np.eye(2), S - tau / max(progs.lams) * np.eye(2)
    delta = rate(P, W, S, progs.lams) * (1 - 1e-9)
    if not delta > 0 or not math.isfinite(delta):
        return None
    return Candidate(P=P, W=W, S=S, delta=float(delta), scale=float(s))


def scale_range(c: Candidate, lams: Sequence[float], delta: float) -> tuple[float, float]:
    """The scales s' that the certificate c certifies with rate >= delta: at s' the lemma holds
    with S' = (s'/s) S, so the network condition asks W - mu S + delta P <= 0 for mu in
    [lam_lo s'/s, lam_hi s'/s]; that set of mu is an interval (lambda_max of an affine matrix
    function is convex) containing [lam_lo, lam_hi] (c is a certificate at s), found by
    bisection outwards from it.  Returns (s_lo, s_hi), s_hi = inf when unbounded."""
    ev, vec = np.linalg.eigh(c.P)
    half = vec @ np.diag(ev**-0.5) @ vec.T
    a0, b = sym(half @ (c.W + delta * c.P) @ half), sym(half @ c.S @ half)
    lam_lo, lam_hi = min(lams), max(lams)

    def inside(mu: float) -> bool:
        return _lam_max(a0 - mu * b) <= 0

    if not (inside(lam_lo) and inside(lam_hi)):
        return math.inf, -math.inf
    lo = 0.0 if inside(0.0) else _edge(inside, 0.0, lam_lo)
    top = lam_hi
    while inside(2 * top) and top < 1e15:
        top *= 2
    hi = math.inf if top >= 1e15 else _edge(inside, 2 * top, top)
    return lo / lam_lo * c.scale, (hi / lam_hi * c.scale if math.isfinite(hi) else math.inf)


def _edge(inside: Callable[[float], bool], out: float, into: float) -> float:
    """Bisection between a point outside and a point inside: the last inside point."""
    for _ in range(100):
        mid = 0.5 * (out + into)
        if inside(mid):
            into = mid
        else:
            out = mid
        if abs(out - into) <= 1e-12 * max(abs(into), 1e-300):
            break
    return into


def best_epsilon(progs: Programs, s: float, delta_max: float,
                 epsilon: Callable[[Candidate], float]) -> Candidate | None:
    """The certificate at s with the least `epsilon` (`records.sound_epsilon` of the hardened
    candidate): a golden-section search over log delta in (delta_max 1e-4, delta_max], P by the
    conditioning program at each trial delta."""
    def eps(logd: float) -> tuple[float, Candidate | None]:
        cand = progs.conditioned(s, math.exp(logd))
        return (math.inf, None) if cand is None else (epsilon(cand), cand)

    lo, hi = math.log(delta_max) - 4 * math.log(10), math.log(delta_max)
    grid = np.linspace(lo, hi, 9)
    trials = [eps(g) for g in grid]
    j = int(np.argmin([v for v, _ in trials]))
    best = trials[j]
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(12):
        m1, m2 = b - phi * (b - a), a + phi * (b - a)
        t1, t2 = eps(m1), eps(m2)
        for t in (t1, t2):
            if t[0] < best[0]:
                best = t
        a, b = (a, m2) if t1[0] <= t2[0] else (m1, b)
    return best[1]


def max_rate(progs: Programs, s: float, start: float) -> float:
    """The largest delta for which the conditioning program is feasible (bisection: the
    feasible deltas form an interval [0, delta_max], the constraint tightening with delta)."""
    lo, hi = 0.0, max(start, 1e-12)
    while progs.conditioned(s, hi) is not None and hi < 1e12:
        lo, hi = hi, 2 * hi
    for _ in range(40):
        if hi - lo <= 1e-6 * hi:
            break
        mid = 0.5 * (lo + hi)
        if progs.conditioned(s, mid) is not None:
            lo = mid
        else:
            hi = mid
    return lo
