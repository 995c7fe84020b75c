"""The QUAD theorem (Theorem qvflcthm, after DeLellis et al. 2014) as convex programs.

Network (eq. qvflc): x_i' = f_i(x_i) - c sum_j (a_ij / N_i) Gamma (x_i - x_j), n = 2, Gamma
diagonal.  The node field is split f_i = h + g_i with a common linear part h(x) = A x (the
paper's corollary: A = diag(0, gamma~)) and a remainder g_i(x) = f_i(x) - A x that is bounded
along trajectories (hypothesis 4, bound M-bar of eq. boundM).

For linear h, "h is QUAD(P, W)" is the linear matrix inequality sym(P A) <= W with P diagonal
positive and W diagonal.  The theorem's two quantities,

    c-bar   = min_{P,W} max(lambda_M(W_l), 0) / (lambda_2(L_N) min_{j in l} P_jj Gamma_jj)   (QUADthMinc)
    epsilon = min_{P,W} sqrt(N) M-bar ||P||_2 / d(P, W, c),                                  (QUADthErrBound)
    d       = min(c lambda_2(L_N) min_{j in l} P_jj Gamma_jj - lambda_M(W_l), -lambda_M(W_{n-l})),

are ratios of functions that are homogeneous of degree one in (P, W); we fix the scale of the
denominator and solve a small semidefinite program per sign pattern l of diag(W)
(l = {j : W_jj >= 0}; hypothesis 3 asks Gamma_jj > 0 on l).  lambda_2(L_N (x) P_l Gamma_l)
of the paper is read as lambda_2(L_N) min_{j in l} P_jj Gamma_jj, its smallest eigenvalue on
the disagreement subspace (taken literally it is 0, see `report/quad.py`).

This module states the theorem (`theorem_c_bar`, `theorem_epsilon`, `m_bar`) and solves the
programs (`solve_c_bar`, `solve_epsilon`); `certificate.py` re-checks every answer in numpy.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np

from .couplings import FullState
from .errors import InputError
from .model import Network

# Solutions are hardened by this much (relative to the scale of P) so that the LMI holds
# strictly; the independent re-check then demands a margin of a tenth of it.
HARDEN = 1e-8
# W_jj < 0 on the complement of l is strict in the theorem; a closed program needs a margin.
NEG_MARGIN = 1e-6


@dataclasses.dataclass(frozen=True, kw_only=True)
class Split:
    """f_i = h + g_i with h(x) = A x common to all nodes; `label` says where A comes from."""

    A: tuple[tuple[float, float], tuple[float, float]]
    label: str

    def __post_init__(self) -> None:
        a = np.asarray(self.A, dtype=float)
        if a.shape != (2, 2) or not np.all(np.isfinite(a)):
            raise InputError(f"split.A: expected a finite 2 x 2 matrix, got {self.A!r}")
        object.__setattr__(self, "A", tuple(tuple(float(v) for v in row) for row in a))

    @property
    def matrix(self) -> np.ndarray:
        return np.array(self.A)

    def to_dict(self) -> dict[str, Any]:
        return {"A": [list(r) for r in self.A], "label": self.label}


def paper_split(network: Network) -> Split:
    """The corollary's h(x) = [0, gamma~ x_2] with gamma~ the mean of gamma_i; for unequal
    gamma_i the rest (gamma_i - gamma~) x_i2 goes into g_i (beyond the paper)."""
    g = float(np.mean(network.gamma))
    return Split(A=((0.0, 0.0), (0.0, g)), label="paper: A = diag(0, γ~)")


def zero_split() -> Split:
    """h = 0: the whole field is the bounded part."""
    return Split(A=((0.0, 0.0), (0.0, 0.0)), label="A = 0 (all of f_i bounded)")


def averaged_linear_split(network: Network) -> Split:
    """h = the linearisation at 0 of the averaged node, A = [[0, 1], [-omega~^2, gamma~]]."""
    av = network.averaged()
    return Split(A=((0.0, 1.0), (-av["omega"] ** 2, av["gamma"])), label="averaged linear part")


def split_from_dict(data: Any, where: str = "split") -> Split:
    """{"A": [[a11, a12], [a21, a22]], "label": "..."} (the --split JSON file)."""
    if not isinstance(data, dict) or "A" not in data:
        raise InputError(f"{where}: expected an object {{\"A\": [[a11, a12], [a21, a22]]}}")
    a = data["A"]
    ok = isinstance(a, list) and len(a) == 2 and all(isinstance(r, list) and len(r) == 2 for r in a)
    if not ok or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for r in a for v in r):
        raise InputError(f"{where}: A must be a 2 x 2 list of numbers, got {a!r}")
    return Split(A=tuple(tuple(float(v) for v in r) for r in a), label=str(data.get("label", "user split")))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Bounds:
    """Trajectory bounds p_M = sup |x_i1|, v_M = sup |x_i2| used by hypothesis 4.
    `source` is "given" (by the user) or "simulated" (read off a run: an estimate)."""

    p_M: float
    v_M: float
    source: str

    def __post_init__(self) -> None:
        for name in ("p_M", "v_M"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"bounds.{name}: expected a finite non-negative number, got {v!r}")
        if self.source not in ("given", "simulated"):
            raise ValueError(f"bounds.source: {self.source!r}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def coupling_gamma(network: Network) -> tuple[float, float]:
    """diag(Gamma) of eq. qvflc: the network's FSC Gamma, else the paper's FSC Gamma = I."""
    cp_ = network.coupling
    return cp_.Gamma if isinstance(cp_, FullState) else (1.0, 1.0)


# ---------------------------------------------------------------- the theorem's statement

def m_bar(network: Network, split: Split, bounds: Bounds) -> float:
    """M-bar of eq. boundM, for the remainder g_i = f_i - A x of any linear split.

    With g_i = [(1 - A12) x2 - A11 x1, -(alpha_i x1^2 + beta_i x2^2) x2 - (omega_i^2 + A21) x1
    + (gamma_i - A22) x2], ||g_i||_2 <= |g_i1| + |g_i2| gives
    M-bar = (|1 - A12| + alpha_M p^2 + beta_M v^2 + max_i |gamma_i - A22|) v
            + (|A11| + max_i |omega_i^2 + A21|) p,
    which for the paper's split and equal gamma_i is eq. boundM exactly."""
    a = split.matrix
    p, v = bounds.p_M, bounds.v_M
    alpha_m, beta_m = float(np.max(np.abs(network.alpha))), float(np.max(np.abs(network.beta)))
    gam = float(np.max(np.abs(network.gamma - a[1, 1])))
    om = float(np.max(np.abs(network.omega**2 + a[1, 0])))
    return float((abs(1 - a[0, 1]) + alpha_m * p**2 + beta_m * v**2 + gam) * v + (abs(a[0, 0]) + om) * p)


def index_set(W: np.ndarray) -> tuple[int, ...]:
    """l of hypothesis 3: the indices of the non-negative entries of diag(W)."""
    return tuple(int(j) for j in np.flatnonzero(np.asarray(W) >= 0))


def hypothesis_3(W: np.ndarray, Gamma: np.ndarray) -> bool:
    """Hypotheses 2-3: Gamma diagonal >= 0, and Gamma_jj > 0 wherever W_jj >= 0."""
    g = np.asarray(Gamma)
    return bool(np.all(g >= 0) and all(g[j] > 0 for j in index_set(W)))


def coupling_gain(P: np.ndarray, Gamma: np.ndarray, l: tuple[int, ...]) -> float:
    """min_{j in l} P_jj Gamma_jj: lambda_2(L_N (x) P_l Gamma_l) / lambda_2(L_N) on the
    disagreement subspace."""
    return float(min(P[j] * Gamma[j] for j in l)) if l else math.inf


def theorem_c_bar(P: np.ndarray, W: np.ndarray, Gamma: np.ndarray, lam2: float) -> float:
    """The objective of eq. QUADthMinc at one (P, W): max(lambda_M(W_l), 0) / (lambda_2 min_l PΓ)
    (0 when l is empty: h alone is contracting)."""
    l = index_set(W)
    if not l:
        return 0.0
    num = max(float(max(W[j] for j in l)), 0.0)
    den = lam2 * coupling_gain(P, Gamma, l)
    return num / den if den > 0 else math.inf


def decay_rate(P: np.ndarray, W: np.ndarray, Gamma: np.ndarray, lam2: float, c: float) -> float:
    """d of eq. QUADthErrBound: -max(lambda_M(W_l) - c lambda_2 min_l PΓ, lambda_M(W_{n-l}))."""
    l = index_set(W)
    rest = [j for j in range(len(W)) if j not in l]
    terms = []
    if l:
        terms.append(float(max(W[j] for j in l)) - c * lam2 * coupling_gain(P, Gamma, l))
    if rest:
        terms.append(float(max(W[j] for j in rest)))
    return -max(terms)


def theorem_epsilon(P: np.ndarray, W: np.ndarray, Gamma: np.ndarray, lam2: float, c: float,
                    n_nodes: int, mbar: float) -> float:
    """eq. QUADthErrBound at one (P, W): sqrt(N) M-bar ||P||_2 / d (inf when d <= 0)."""
    d = decay_rate(P, W, Gamma, lam2, c)
    return math.sqrt(n_nodes) * mbar * float(np.max(P)) / d if d > 0 else math.inf


def sound_epsilon(P: np.ndarray, W: np.ndarray, Gamma: np.ndarray, lam2: float, c: float,
                  counts: np.ndarray, mbar: float) -> float:
    """The bound our own proof gives (V = sum_i N_i e_i^T P e_i, see report/quad.py):
    sqrt(cond P) M-bar ||P||_2 sqrt(sum_i N_i / min_i N_i) / d.

    Weighting by N_i makes D L_N = L symmetric, so lambda_2(L_N) (the generalised eigenvalue
    of (L, D)) is the right rate; the level-set argument costs sqrt(cond P), and going back
    from the N_i-weighted to the plain mean and norm costs sqrt(sum N_i / min N_i)."""
    d = decay_rate(P, W, Gamma, lam2, c)
    if d <= 0:
        return math.inf
    cond = float(np.max(P) / np.min(P))
    return math.sqrt(cond) * mbar * float(np.max(P)) * math.sqrt(float(np.sum(counts)) / float(np.min(counts))) / d


# ---------------------------------------------------------------- solving

@dataclasses.dataclass(frozen=True, kw_only=True)
class Solution:
    """One optimal (P, W) (diagonals) and its value, or why there is none."""

    status: str
    value: float | None = None
    P: tuple[float, float] | None = None
    W: tuple[float, float] | None = None
    pattern: tuple[int, ...] | None = None
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status == "optimal" and self.P is not None

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "value": self.value, "P": self.P and list(self.P),
                "W": self.W and list(self.W), "l": self.pattern and [j + 1 for j in self.pattern],
                "notes": list(self.notes)}


def _patterns(Gamma: np.ndarray) -> list[tuple[int, ...]]:
    """Sign patterns l of diag(W) that hypothesis 3 allows (Gamma_jj > 0 on l)."""
    out = []
    for r in range(3):
        for l in itertools.combinations(range(2), r):
            if all(Gamma[j] > 0 for j in l):
                out.append(l)
    return out


def _run(problem: cp.Problem) -> tuple[str, list[str]]:
    """Solve with clarabel; any status but optimal counts as failure; warnings are recorded
    (never ignored, never raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            return f"solver_error: {exc}", [str(w.message) for w in caught]
    return str(problem.status), [str(w.message) for w in caught]


def _lmi(P: cp.Variable, W: cp.Variable, A: np.ndarray) -> cp.Constraint:
    """W - sym(P A) >= 0 (QUAD(P, W) for h(x) = A x), as a 2 x 2 PSD constraint."""
    off = (P[0] * A[0, 1] + P[1] * A[1, 0]) / 2
    m = cp.bmat([[W[0] - P[0] * A[0, 0], -off], [-off, W[1] - P[1] * A[1, 1]]])
    return (m + m.T) / 2 >> 0


def _harden(P: np.ndarray, W: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Raise diag(W) just enough that W - sym(PA) >= HARDEN * max(P) strictly (solvers return
    points that are feasible only to ~1e-9)."""
    sym = (np.diag(P) @ A + (np.diag(P) @ A).T) / 2
    lam = float(np.linalg.eigvalsh(np.diag(W) - sym).min())
    return W + max(0.0, -lam) + HARDEN * float(np.max(P))


def _pair(v: np.ndarray) -> tuple[float, float]:
    return float(v[0]), float(v[1])


def _best(solutions: list[Solution], infeasible_note: str) -> Solution:
    good = [s for s in solutions if s.ok and s.value is not None and math.isfinite(s.value)]
    notes = tuple(n for s in solutions for n in s.notes)
    if not good:
        statuses = sorted({s.status for s in solutions}) or ["no admissible pattern"]
        return Solution(status=", ".join(statuses), notes=(*notes, infeasible_note))
    best = min(good, key=lambda s: s.value)  # type: ignore[arg-type, return-value]
    return dataclasses.replace(best, notes=notes)


def _extract(prob: cp.Problem, P: cp.Variable, W: cp.Variable, A: np.ndarray, l: tuple[int, ...],
             value_of: Callable[[np.ndarray, np.ndarray], float]) -> Solution:
    """Solve `prob`; keep its (P, W) only if the status is optimal and the hardened W (LMI with
    a margin) keeps the sign pattern l; the objective is recomputed from (P, W) in numpy."""
    status, notes = _run(prob)
    if status != cp.OPTIMAL:
        return Solution(status=status, pattern=l, notes=tuple(notes))
    Pv = np.maximum(np.asarray(P.value, dtype=float), NEG_MARGIN)
    Wv = _harden(Pv, np.asarray(W.value, dtype=float), A)
    if index_set(Wv) != l:  # hardening moved an entry across zero: not this pattern
        return Solution(status="pattern_lost", pattern=l, notes=tuple(notes))
    return Solution(status=status, value=float(value_of(Pv, Wv)), P=_pair(Pv), W=_pair(Wv), pattern=l,
                    notes=tuple(notes))


def solve_c_bar(split: Split, Gamma: tuple[float, float], lam2: float) -> Solution:
    """eq. QUADthMinc: for each admissible pattern l, normalise min_{j in l} P_jj Gamma_jj = 1
    (the ratio is scale invariant) and minimise t >= max(W_l, 0) subject to the LMI."""
    A, g = split.matrix, np.asarray(Gamma, dtype=float)
    if lam2 <= 0:
        return Solution(status="disconnected", notes=("the graph is disconnected (λ2 = 0)",))
    sols = []
    for l in _patterns(g):
        P, W, t = cp.Variable(2), cp.Variable(2), cp.Variable()
        cons = [_lmi(P, W, A), t >= 0, P >= NEG_MARGIN]
        cons += [P[j] * g[j] >= 1 for j in l] + [W[j] >= 0 for j in l] + [t >= W[j] for j in l]
        cons += [W[j] <= -NEG_MARGIN for j in range(2) if j not in l]
        sols.append(_extract(cp.Problem(cp.Minimize(t), cons), P, W, A, l,
                             lambda Pv, Wv: theorem_c_bar(Pv, Wv, g, lam2)))
    return _best(sols, "no (P, W) satisfies hypotheses 1-3 for this split")


def solve_epsilon(split: Split, Gamma: tuple[float, float], lam2: float, c: float, n_nodes: int,
                  mbar: float, *, counts: np.ndarray | None = None) -> Solution:
    """eq. QUADthErrBound at coupling c: per pattern l, normalise d >= 1 and minimise ||P||_2
    (= max_j P_jj).  With `counts` (the N_i) minimise instead our sound bound
    sqrt(cond P) ||P|| / d (`sound_epsilon`), using m^3 <= s^2 min_j P_jj, i.e.
    m <= geo_mean(s, s, p_min), a convex constraint."""
    A, g = split.matrix, np.asarray(Gamma, dtype=float)
    if lam2 <= 0:
        return Solution(status="disconnected", notes=("the graph is disconnected (λ2 = 0)",))
    sols = []
    for l in _patterns(g):
        P, W, m = cp.Variable(2), cp.Variable(2), cp.Variable()
        cons = [_lmi(P, W, A), P >= NEG_MARGIN, m >= P]
        cons += [W[j] >= 0 for j in l]
        cons += [c * lam2 * P[j] * g[j] - W[k] >= 1 for j in l for k in l]
        cons += [W[j] <= -1 for j in range(2) if j not in l]
        if counts is None:
            objective = m
        else:
            s, pmin = cp.Variable(), cp.Variable()
            cons += [pmin <= P, pmin >= NEG_MARGIN, m <= cp.geo_mean(cp.hstack([s, s, pmin]))]
            objective = s
        def value(Pv: np.ndarray, Wv: np.ndarray) -> float:
            return float(theorem_epsilon(Pv, Wv, g, lam2, c, n_nodes, mbar) if counts is None
                         else sound_epsilon(Pv, Wv, g, lam2, c, counts, mbar))

        sols.append(_extract(cp.Problem(cp.Minimize(objective), cons), P, W, A, l, value))
    return _best(sols, f"no (P, W) gives d > 0 at c = {c:g}")


def closed_form_c_bar(gamma_tilde: float, Gamma: tuple[float, float], lam2: float) -> float:
    """The corollary's c-bar (eq. cbarQuad) in closed form for A = diag(0, gamma~):
    gamma~ / (lambda_2 Gamma_22), the infimum as W_11 -> 0 with P_11 Gamma_11 >= P_22 Gamma_22."""
    return gamma_tilde / (lam2 * Gamma[1])

