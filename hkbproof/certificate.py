"""Independent numpy re-check of a QUAD certificate (P, W) before it is reported as a proof.

Nothing here trusts the solver: lambda_2(L_N) is recomputed from the adjacency by a different
route (the generalised symmetric eigenproblem L v = lambda D v, D = diag(N_i)), the LMI is
checked by eigenvalues with a positive margin, the index set l is re-derived from the signs of
W, and c-bar, d and epsilon are recomputed and compared with what is claimed.  M-bar is checked
against ||g_i|| evaluated on a grid of the box |x1| <= p_M, |x2| <= v_M for every node.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from . import graphs
from .model import Network
from .quad import (
    HARDEN,
    Bounds,
    Solution,
    Split,
    closed_form_c_bar,
    coupling_gamma,
    index_set,
    m_bar,
    paper_split,
    solve_c_bar,
    solve_epsilon,
    sound_epsilon,
    theorem_c_bar,
    theorem_epsilon,
)

REL_TOL = 1e-6
DENSE_LIMIT = 3000


@dataclasses.dataclass(frozen=True, kw_only=True)
class Certificate:
    """A claimed (P, W) for a split, Gamma and lambda_2, with the values claimed from it:
    `c_bar` (eq. QUADthMinc at this (P, W)) and, at coupling `c`, `epsilon`
    (eq. QUADthErrBound when `kind` is "theorem", our N_i-weighted bound when "sound")."""

    P: tuple[float, float]
    W: tuple[float, float]
    split: Split
    Gamma: tuple[float, float]
    lam2: float
    c_bar: float
    bounds: Bounds | None = None
    m_bar: float | None = None
    c: float | None = None
    epsilon: float | None = None
    kind: str = "theorem"

    def to_dict(self) -> dict[str, Any]:
        return {"P": list(self.P), "W": list(self.W), "split": self.split.to_dict(), "Gamma": list(self.Gamma),
                "lambda2": self.lam2, "c_bar": self.c_bar, "M_bar": self.m_bar, "c": self.c,
                "epsilon": self.epsilon, "kind": self.kind}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Check:
    """Outcome of `check_certificate`: `ok` iff every item in `items` passed."""

    ok: bool
    items: tuple[tuple[str, bool, str], ...]

    @property
    def failures(self) -> list[str]:
        return [f"{name}: {detail}" for name, passed, detail in self.items if not passed]

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "items": [{"check": n, "passed": p, "detail": d} for n, p, d in self.items]}


def independent_lambda2(adjacency: Any) -> float:
    """lambda_2 of the pencil (L, D), equal to lambda_2(L_N) since L_N = D^{-1} L; dense
    scipy.linalg.eigh for up to 3000 nodes, the sparse solver beyond."""
    if adjacency.shape[0] > DENSE_LIMIT:
        return graphs.lambda2(adjacency)
    a = adjacency.toarray() if sp.issparse(adjacency) else np.asarray(adjacency, dtype=float)
    lap = np.diag(a.sum(axis=1)) - a
    d = np.diag((a > 0).sum(axis=1).astype(float))
    vals = sla.eigh(lap, d, eigvals_only=True)
    return float(vals[1]) if vals[1] > 1e-12 else 0.0


def g_norm_max(network: Network, split: Split, bounds: Bounds, grid: int = 21) -> float:
    """max_i max over a grid of the box of ||f_i(x) - A x||_2 (a lower estimate of sup ||g_i||;
    M-bar must not be below it)."""
    p = np.linspace(-bounds.p_M, bounds.p_M, grid)
    v = np.linspace(-bounds.v_M, bounds.v_M, grid)
    x1, x2 = (m.ravel()[None, :] for m in np.meshgrid(p, v))
    al, be, ga, om = (arr[:, None] for arr in (network.alpha, network.beta, network.gamma, network.omega))
    a = split.matrix
    g1 = x2 - a[0, 0] * x1 - a[0, 1] * x2
    g2 = -(al * x1**2 + be * x2**2 - ga) * x2 - om**2 * x1 - a[1, 0] * x1 - a[1, 1] * x2
    return float(np.sqrt(g1**2 + g2**2).max())


def fmt_claim(v: float | None) -> str:
    return "none" if v is None else f"{v:.8g}"


def _close(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= REL_TOL * max(1.0, abs(a), abs(b))


def check_certificate(cert: Certificate, network: Network) -> Check:
    """Re-verify every hypothesis and every claimed number of `cert` for `network`."""
    items: list[tuple[str, bool, str]] = []
    P, W, G = np.asarray(cert.P, float), np.asarray(cert.W, float), np.asarray(cert.Gamma, float)
    finite = bool(np.all(np.isfinite(P)) and np.all(np.isfinite(W)))
    items.append(("finite", finite, "P = " + ", ".join(f"{v:.6g}" for v in P)
                  + "; W = " + ", ".join(f"{v:.6g}" for v in W)))
    if not finite:
        return Check(ok=False, items=tuple(items))
    items.append(("P ≻ 0", bool(P.min() > 0), f"min P_jj = {P.min():.3g}"))
    A = cert.split.matrix
    pa = np.diag(P) @ A
    lam_min = float(np.linalg.eigvalsh(np.diag(W) - (pa + pa.T) / 2).min())
    margin = HARDEN / 10 * float(P.max())
    items.append(("QUAD: W − sym(PA) ⪰ margin", lam_min >= margin,
                  f"λ_min(W − sym(PA)) = {lam_min:.3g}, margin {margin:.3g}"))
    l = index_set(W)
    hyp3 = bool(np.all(G >= 0) and all(G[j] > 0 for j in l))
    items.append(("hypotheses 2-3", hyp3, f"l = {[j + 1 for j in l]}, Γ = {G.tolist()}"))
    lam2 = independent_lambda2(network.adjacency)
    items.append(("λ2 recomputed", _close(lam2, cert.lam2) and lam2 > 0,
                  f"λ2 = {lam2:.10g} (claimed {cert.lam2:.10g})"))
    cbar = theorem_c_bar(P, W, G, lam2) if lam2 > 0 else math.inf
    items.append(("c̄ recomputed", _close(cbar, cert.c_bar), f"c̄(P, W) = {cbar:.10g} (claimed {cert.c_bar:.10g})"))
    if cert.bounds is not None:
        mbar = m_bar(network, cert.split, cert.bounds)
        sampled = g_norm_max(network, cert.split, cert.bounds)
        items.append(("M̄ recomputed", _close(mbar, cert.m_bar) and sampled <= mbar * (1 + 1e-12),
                      f"M̄ = {mbar:.8g} (claimed {fmt_claim(cert.m_bar)}), max ||g_i|| on a box grid {sampled:.6g}"))
    if cert.c is not None:
        if cert.bounds is None or cert.m_bar is None:
            items.append(("M̄ given", False, "an ε needs the bounds of hypothesis 4"))
        else:
            above = cert.c > cbar
            items.append(("c > c̄(P, W)", above, f"c = {cert.c:.6g}, c̄(P, W) = {cbar:.6g}"))
            if cert.kind == "sound":
                eps = sound_epsilon(P, W, G, lam2, cert.c, network.neighbour_counts, cert.m_bar)
            else:
                eps = theorem_epsilon(P, W, G, lam2, cert.c, network.N, cert.m_bar)
            items.append(("ε recomputed", math.isfinite(eps) and _close(eps, cert.epsilon),
                          f"ε(P, W) = {eps:.8g} (claimed {fmt_claim(cert.epsilon)})"))
    return Check(ok=all(p for _, p, _ in items), items=tuple(items))


# ---------------------------------------------------------------- the public entry point

DEFAULT_C_FACTOR = 1.02


@dataclasses.dataclass(frozen=True, kw_only=True)
class QuadResult:
    """Everything `certify_quad` found for one network and split.

    `certified`: a re-checked (P, W) proves eta -> [0, epsilon] at `c` (given hypothesis 4 with
    `bounds`); `verified`: every reported (P, W) passed `check_certificate`; `reason` says why
    not when something is missing.  `epsilon` is eq. QUADthErrBound, `epsilon_sound` the bound
    of our N_i-weighted proof (see `quad.sound_epsilon`)."""

    name: str
    N: int
    split: Split
    Gamma: tuple[float, float]
    lambda2: float
    c_bar: float | None
    c_bar_closed_form: float | None
    c_bar_solution: Solution
    c_bar_check: Check | None
    c: float | None
    bounds: Bounds | None
    m_bar: float | None
    epsilon: float | None
    epsilon_solution: Solution | None
    epsilon_check: Check | None
    epsilon_sound: float | None
    epsilon_sound_solution: Solution | None
    epsilon_sound_check: Check | None
    certified: bool
    verified: bool
    reason: str | None

    @property
    def certificate(self) -> Solution:
        """The (P, W) shown as the result: the one at c when there is one, else c-bar's."""
        s = self.epsilon_solution
        return s if s is not None and s.ok and self.epsilon is not None else self.c_bar_solution

    @property
    def solver_status(self) -> str:
        return self.certificate.status

    def to_dict(self) -> dict[str, Any]:
        cert = self.certificate
        return {
            "network": self.name, "N": self.N, "split": self.split.to_dict(), "Gamma": list(self.Gamma),
            "lambda2": self.lambda2, "c_bar": self.c_bar, "c_bar_closed_form": self.c_bar_closed_form,
            "P": cert.P and list(cert.P), "W": cert.W and list(cert.W),
            "M_bar": self.m_bar, "p_M": self.bounds and self.bounds.p_M, "v_M": self.bounds and self.bounds.v_M,
            "bounds_source": self.bounds and self.bounds.source, "c": self.c, "epsilon": self.epsilon,
            "epsilon_sound": self.epsilon_sound, "certified": self.certified, "verified": self.verified,
            "solver_status": self.solver_status, "reason": self.reason,
            "c_bar_program": self.c_bar_solution.to_dict(),
            "epsilon_program": self.epsilon_solution and self.epsilon_solution.to_dict(),
            "epsilon_sound_program": self.epsilon_sound_solution and self.epsilon_sound_solution.to_dict(),
            "recheck": {k: v and v.to_dict() for k, v in (("c_bar", self.c_bar_check), ("epsilon", self.epsilon_check),
                                                        ("epsilon_sound", self.epsilon_sound_check))},
        }


def _paper_like(split: Split) -> bool:
    a = split.matrix
    return bool(a[0, 0] == 0 and a[0, 1] == 0 and a[1, 0] == 0 and a[1, 1] >= 0)


def certify_epsilon(network: Network, *, split: Split, lam2: float, c: float, bounds: Bounds,
                    kind: str = "theorem") -> tuple[float | None, Solution, Check | None]:
    """epsilon at c (eq. QUADthErrBound, or our sound bound when kind = "sound") and its
    re-check; the value is None unless the re-check passed."""
    gamma = coupling_gamma(network)
    mbar = m_bar(network, split, bounds)
    counts = network.neighbour_counts if kind == "sound" else None
    es = solve_epsilon(split, gamma, lam2, c, network.N, mbar, counts=counts)
    if not es.ok:
        return None, es, None
    cb = theorem_c_bar(np.array(es.P), np.array(es.W), np.array(gamma), lam2)
    ec = check_certificate(Certificate(P=es.P, W=es.W, split=split, Gamma=gamma, lam2=lam2,  # type: ignore[arg-type]
                                       c_bar=cb, bounds=bounds, m_bar=mbar, c=c, epsilon=es.value, kind=kind),
                           network)
    return (es.value if ec.ok else None), es, ec


def certify_quad(network: Network, *, split: Split | None = None, c: float | None = None,
                 bounds: Bounds | None = None) -> QuadResult:
    """Theorem qvflcthm for `network`: c-bar (eq. QUADthMinc) and, at coupling c (default
    1.02 c-bar, just above the infimum) with the bounds of hypothesis 4, epsilon
    (eq. QUADthErrBound) and our sound epsilon; every (P, W) re-checked by `check_certificate`."""
    split = split or paper_split(network)
    gamma = coupling_gamma(network)
    lam2 = graphs.lambda2(network.adjacency)
    closed = closed_form_c_bar(split.matrix[1, 1], gamma, lam2) if _paper_like(split) and lam2 > 0 and gamma[1] > 0 \
        and gamma[0] > 0 else None
    sol = solve_c_bar(split, gamma, lam2)
    base: dict[str, Any] = {"name": network.name, "N": network.N, "split": split, "Gamma": gamma, "lambda2": lam2,
            "c_bar_closed_form": closed, "c_bar_solution": sol, "bounds": bounds}
    empty: dict[str, Any] = {"epsilon": None, "epsilon_solution": None, "epsilon_check": None, "epsilon_sound": None,
             "epsilon_sound_solution": None, "epsilon_sound_check": None}
    if lam2 <= 0:
        return QuadResult(**base, **empty, c_bar=None, c_bar_check=None, c=c, m_bar=None, certified=False,
                          verified=False, reason="no certificate: the graph is disconnected (λ2 = 0)")
    if not sol.ok:
        return QuadResult(**base, **empty, c_bar=None, c_bar_check=None, c=c, m_bar=None, certified=False,
                          verified=False, reason=f"no certificate: the c̄ program failed ({sol.status}); "
                          + "; ".join(sol.notes))
    cbar = float(sol.value)  # type: ignore[arg-type]
    check = check_certificate(Certificate(P=sol.P, W=sol.W, split=split, Gamma=gamma, lam2=lam2,  # type: ignore[arg-type]
                                          c_bar=cbar), network)
    if c is None:
        c = DEFAULT_C_FACTOR * cbar if cbar > 0 else 1.0
    mbar = m_bar(network, split, bounds) if bounds is not None else None
    common: dict[str, Any] = {**base, "c_bar": cbar if check.ok else None, "c_bar_check": check, "c": c, "m_bar": mbar}
    if not check.ok:
        return QuadResult(**common, **empty, certified=False, verified=False,
                          reason="no certificate: the c̄ witness failed the re-check ("
                          + "; ".join(check.failures) + ")")
    if c <= cbar:
        return QuadResult(**common, **empty, certified=False, verified=True,
                          reason=f"no ε: c = {c:.6g} ≤ c̄ = {cbar:.6g}, the theorem needs c > c̄")
    if mbar is None or bounds is None:
        return QuadResult(**common, **empty, certified=False, verified=True,
                          reason="no ε: no trajectory bounds (p_M, v_M) for hypothesis 4")
    out: dict[str, Any] = {}
    for key, kind in (("epsilon", "theorem"), ("epsilon_sound", "sound")):
        out[key], out[f"{key}_solution"], out[f"{key}_check"] = certify_epsilon(
            network, split=split, lam2=lam2, c=c, bounds=bounds, kind=kind)
    verified = all(out[f"{k}_check"] is None or out[f"{k}_check"].ok for k in ("epsilon", "epsilon_sound"))
    certified = out["epsilon"] is not None
    reason = None if certified else "no ε: the ε program " + (
        "failed the re-check" if out["epsilon_check"] is not None else f"failed ({out['epsilon_solution'].status})")
    return QuadResult(**common, **out, certified=certified, verified=verified, reason=reason)
