"""The QUAD theorem (Theorem qvflcthm, after DeLellis et al. 2014) for any coupling of the
paper, its proof as hkbproof runs it, and the entry point `certify_quad`.

Network (eq. qvflc, generalised): x_i' = f_i(x_i) - (1/N_i) sum_j a_ij psi(x_i - x_j) with the
coupling's odd edge response psi (`couplings`).  The node field is split f_i = h + g_i with h
common to all nodes and g_i bounded on a box B = {|x1| <= p_M, |x2| <= v_M} that contains
every trajectory (hypothesis 4): ||g_i|| <= M_i on B.

**What we prove** (the N_i-weighted version of the theorem; the paper's own statement is
loose, see below).  Let D = diag(N_i), xbar = sum N_i x_i / sum N_i, e_i = x_i - xbar and
V = (1/2) sum_i N_i e_i^T P e_i.  Suppose, for symmetric 2 x 2 matrices P > 0, W, S and a rate
delta > 0,

1. (h is QUAD(P, W) on B)  sym(P J) <= W for every J in the convex hull of the Jacobians of
   h on B (for h(x) = A x: sym(P A) <= W);
2. (coupling lemma)  D^T P psi(D) >= D^T S D for every edge mismatch D of two states of B;
   it holds when S <= sym(P G_k) at the coupling's secant vertices G_k (`secant_vertices`:
   Gamma for a linear coupling, so S = sym(P Gamma); HKB: the gain a + b D1^2 at its ends);
3. (network condition)  W - lam S <= -delta P at lam = lam_lo and lam = lam_hi, where
   [lam_lo, lam_hi] contains lambda_2(L_N), ..., lambda_N(L_N) (affine in lam, so both ends
   suffice).

Then along any solution that stays in B, V' <= -delta R^2 + sqrt(lambda_max(P)) sqrt(sum_i N_i
M_i^2) R with R = sqrt(2V), so

    lim sup eta <= eps = sqrt(cond P) sqrt(sum_i N_i M_i^2 / min_i N_i) / delta,

and at every t, eta(t) <= (R_inf + max(R(0) - R_inf, 0) e^{-delta t}) / sqrt(lambda_min(P)
min_i N_i) with R_inf = eps sqrt(lambda_min(P) min_i N_i).  Steps: sum_i N_i e_i = 0 removes the
mean's own motion; L = D L_N is symmetric, so the coupling contributes -e^T (L (x) S) e
(edge by edge, psi odd); in the D-orthonormal eigenbasis of (L, D) the disagreement has no
component along lam = 0, hence condition 3 bounds the sum; Cauchy-Schwarz on the g_i term;
eta is measured from the plain mean, which minimises sum ||x_i - m||^2, and sum ||e_i||^2 <=
sum N_i ||e_i||^2 / min N_i.

**The paper's statement** (eqs. QUADthMinc, QUADthErrBound, cbarQuad, enormQuad) uses
P, W diagonal, V without the N_i and eps = sqrt(N) M-bar ||P||_2 / d.  That is our bound when
every N_i is equal and cond P = 1; otherwise it is not a bound (L_N is not symmetric, the
level-set argument costs sqrt(cond P)), and hkbproof shows it only beside ours.

The programs that find (P, W, S, delta) are in `quad_program`; every certificate is re-checked
independently in interval arithmetic by `certificate.check_certificate` before it is claimed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from . import graphs
from .couplings import Coupling, FullState
from .model import Box, Network
from .quad_paper import paper_epsilon, paper_m_bar, paper_note
from .splits import Split, default_split
from .status import Hypothesis, Source, Status, is_certified, status_of

# ---------------------------------------------------------------- the certificate record

@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class QuadCertificate:
    """(P, W, S, delta) for one coupling, split and box, with the bound it gives: everything
    `certificate.check_certificate` re-checks (and nothing it trusts)."""

    P: np.ndarray
    W: np.ndarray
    S: np.ndarray
    delta: float
    coupling: Coupling
    split: Split
    box: Box
    lam_lo: float
    lam_hi: float
    M: np.ndarray  # per-node bounds of ||g_i|| on the box
    epsilon: float

    def eta_bound(self, t: np.ndarray, x0: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """The transient bound on eta(t) of the module docstring, from the initial state x0 (N, 2)."""
        e0 = x0 - (counts[:, None] * x0).sum(0) / counts.sum()
        r0 = math.sqrt(float(np.einsum("i,ij,jk,ik->", counts, e0, self.P, e0)))
        lmin = float(np.linalg.eigvalsh(self.P)[0])
        r_inf = self.epsilon * math.sqrt(lmin * counts.min())
        return (r_inf + max(r0 - r_inf, 0.0) * np.exp(-self.delta * np.asarray(t))) / math.sqrt(lmin * counts.min())

    def to_dict(self) -> dict[str, Any]:
        return {"P": self.P.tolist(), "W": self.W.tolist(), "S": self.S.tolist(), "delta": self.delta,
                "lambda_range": [self.lam_lo, self.lam_hi], "M": self.M.tolist(), "epsilon": self.epsilon,
                "coupling": self.coupling.to_dict(), "split": self.split.to_dict()}


def sound_epsilon(P: np.ndarray, delta: float, M: np.ndarray, counts: np.ndarray) -> float:
    """eps of the module docstring: sqrt(cond P) sqrt(sum N_i M_i^2 / min N_i) / delta."""
    ev = np.linalg.eigvalsh(P)
    return float(math.sqrt(ev[-1] / ev[0]) * math.sqrt(float(np.sum(counts * M**2)) / float(counts.min())) / delta)


# ---------------------------------------------------------------- thresholds and the entry point

SCAN_POINTS = 25  # scales tried (log-spaced) where feasibility is not proven monotone
DEFAULT_SCAN = (1e-3, 1e3)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Threshold:
    """The certified scales s of the coupling along its ray, on the result's box.

    `monotone`: proven that a certificate at s serves every larger s (S >= 0, fsc); then
    `ranges` is [(scale_bar, inf)].  Otherwise `ranges` is the union of the intervals that
    individual verified certificates cover (found on a scan of `tried` scales).  Every
    interval end is re-checked; nothing between scan points is claimed unless covered."""

    monotone: bool
    scale_bar: float | None
    ranges: tuple[tuple[float, float], ...]
    closed_form: float | None
    tried: tuple[float, ...]
    method: str

    def to_dict(self) -> dict[str, Any]:
        return {"monotone": self.monotone, "scale_bar": self.scale_bar,
                "ranges": [[lo, None if math.isinf(hi) else hi] for lo, hi in self.ranges],
                "closed_form": self.closed_form, "scales_tried": list(self.tried), "method": self.method}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class QuadResult:
    """Everything `certify_quad` found for one network, coupling, split and box.

    `status`/`certified` follow `status.status_of` over `hypotheses`; `epsilon` is our
    N_i-weighted bound (re-checked), `epsilon_paper` the paper's formula at the same (P, W)
    with `epsilon_paper_note` saying whether it is a bound here and why."""

    name: str
    N: int
    coupling: Coupling
    split: Split
    spectrum: Any  # certificate.Spectrum
    box: Box
    box_source: str
    box_detail: str
    threshold: Threshold | None
    certificate: QuadCertificate | None
    check: Any  # certificate.Check | None
    m_bar_paper: float
    epsilon_paper: float | None
    epsilon_paper_note: str
    hypotheses: tuple[Hypothesis, ...]
    status: Status
    reason: str | None
    solver_statuses: tuple[str, ...]
    obstruction: Any = None  # certificate.Check of a proven infeasibility (`quad_program.Obstruction`)
    obstruction_where: str | None = None
    relief: str | None = None  # what was tried to remove the obstruction, and how far it got

    @property
    def certified(self) -> bool:
        return is_certified(self.status)

    @property
    def epsilon(self) -> float | None:
        return self.certificate.epsilon if self.certificate is not None and self.check is not None \
            and self.check.ok else None

    @property
    def lambda2(self) -> float:
        return float(self.spectrum.lam2)

    @property
    def c_bar(self) -> float | None:
        """The threshold strength when it is a single proven threshold (fsc), else None."""
        t = self.threshold
        return t.scale_bar if t is not None and t.monotone else None

    def to_dict(self) -> dict[str, Any]:
        cert, t = self.certificate, self.threshold
        g = self.coupling.gamma()
        ranges = t.to_dict()["ranges"] if t is not None else []
        return {
            "network": self.name, "N": self.N, "coupling": self.coupling.to_dict(),
            "Gamma": None if g is None else g.tolist(), "split": self.split.to_dict(),
            "lambda2": self.spectrum.lam2, "lambdaN": self.spectrum.lamN, "spectrum": self.spectrum.to_dict(),
            "c_bar": self.c_bar, "c_bar_closed_form": t.closed_form if t else None,
            "scale_bar": None if self.c_bar is not None or t is None else t.scale_bar,
            "ray": list(self.coupling.ray().values()) if len(self.coupling.scale) > 1 else None,
            "certified_range": ranges[0] if ranges else None, "certified_ranges": ranges,
            "threshold": t and t.to_dict(), "scale": self.coupling.scale_value,
            "c": getattr(self.coupling, "c", None),
            "P": cert and cert.P.tolist(), "W": cert and cert.W.tolist(), "S": cert and cert.S.tolist(),
            "delta": cert and cert.delta,
            "box": {"p_M": self.box.x1_max, "v_M": self.box.x2_max, "source": self.box_source,
                    "detail": self.box_detail},
            "bounds_source": self.box_source,
            "M": cert and cert.M.tolist(), "M_bar": self.m_bar_paper,
            "epsilon": self.epsilon, "epsilon_paper": self.epsilon_paper,
            "epsilon_paper_note": self.epsilon_paper_note,
            "status": self.status, "certified": self.certified, "verified": bool(self.check is not None
                                                                                 and self.check.ok),
            "reason": self.reason, "hypotheses": [h.to_dict() for h in self.hypotheses],
            "solver_statuses": list(self.solver_statuses), "recheck": self.check and self.check.to_dict(),
            "infeasibility_verified": None if self.obstruction is None else bool(self.obstruction.ok),
            "obstruction": None if self.obstruction is None else {"where": self.obstruction_where,
                                                                   "recheck": self.obstruction.to_dict()},
            "relief": self.relief,
        }


def _box_hypothesis(network: Network, box: Box, source: Source, detail: str,
                    runs: tuple[tuple[np.ndarray, np.ndarray], ...]) -> Hypothesis:
    """Hypothesis 4: every trajectory stays in the box; contradicted by any of the tool's own
    runs (t, x) that leaves it (the first exit is named)."""
    contradicted = None
    for t, x in runs:
        hit = box.first_exit(t, x)
        if hit is not None:
            when, row, coord = hit
            value = float(x[int(np.searchsorted(t, when)), row, coord])
            contradicted = (f"node {network.node_ids[row]!r} left the box at t = {when:.4g} s "
                            f"(|x{coord + 1}| = {abs(value):.4g} > {box.corner[coord]:.4g})")
            break
    return Hypothesis(name="hypothesis 4: the trajectories stay in the box", source=source,
                      detail=f"|x1| ≤ {box.x1_max:.6g}, |x2| ≤ {box.x2_max:.6g}; {detail}".rstrip("; "),
                      contradicted=contradicted)


def certify_quad(network: Network, *, box: Box, box_source: Source = "given", box_detail: str = "",
                 split: Split | None = None, runs: tuple[tuple[np.ndarray, np.ndarray], ...] = (),
                 scan: tuple[float, float] = DEFAULT_SCAN) -> QuadResult:
    """The theorem of the module docstring for `network` under its coupling, on `box`: the
    certified scales along the coupling's ray (`Threshold`), and at the coupling's own scale the
    re-checked certificate with its eps.  `runs` are the tool's own simulations (t, x) that may
    contradict hypothesis 4; `box_source` says how the box was obtained."""
    from . import certificate as rc
    from .quad_search import certificate_at, find_threshold, obstructed, ranges_text, setting

    split = split or default_split(network)
    coupling = network.coupling
    spec = rc.verified_spectrum(network)
    h4 = _box_hypothesis(network, box, box_source, box_detail, runs)
    base: dict[str, Any] = {"name": network.name, "N": network.N, "coupling": coupling, "split": split,
                            "spectrum": spec, "box": box, "box_source": box_source, "box_detail": box_detail,
                            "m_bar_paper": paper_m_bar(network, split, box)}

    def nothing(reason: str, threshold: Threshold | None = None, statuses: tuple[str, ...] = ()) -> QuadResult:
        return QuadResult(**base, threshold=threshold, certificate=None, check=None, epsilon_paper=None,
                          epsilon_paper_note=paper_note(network, None, None), hypotheses=(h4,), status="none",
                          reason=reason, solver_statuses=statuses)

    if coupling.kind == "nc":
        return nothing("no certificate: the network is uncoupled (choose a coupling)")
    if not graphs.is_connected(network.adjacency):
        return nothing("no certificate: the graph is disconnected (λ2 = 0)")
    if not spec.lo > 0:
        return nothing(f"no certificate: the graph is numerically disconnected (λ2 = {spec.lam2:.3g} is not "
                       f"distinguishable from 0 relative to λN = {spec.lamN:.3g})")
    progs, M = setting(network, split, box, spec)
    threshold = find_threshold(network, progs, split, box, spec, M, scan)
    s = coupling.scale_value
    cert = certificate_at(network, progs, s, split, box, spec, M) if s > 0 else None
    statuses = tuple(dict.fromkeys(progs.statuses))
    if cert is None:
        if not threshold.ranges and not threshold.monotone:
            return obstructed(network, split, box, spec, progs, nothing(
                f"no certificate at {coupling.describe()} on this box (none on the scanned scales)", threshold,
                statuses))
        where = "" if threshold.scale_bar is None else f"; certified scales: {ranges_text(threshold)}"
        return nothing(f"no certificate at {coupling.describe()} on this box{where}", threshold, statuses)
    check = rc.check_certificate(cert, network, spec)
    hyps = (
        Hypothesis(name="hypothesis 1: h is QUAD(P, W) on the box", source="proven",
                   detail="LMI at every node vertex, interval-checked"),
        Hypothesis(name="coupling lemma on the edge box", source="proven",
                   detail="sym(P G_k) ⪰ S at the secant vertices, interval-checked"),
        Hypothesis(name="network condition at λ2 and λN", source="proven" if spec.verified else "estimated",
                   detail=spec.method),
        h4,
    )
    eps_paper = None
    if isinstance(coupling, FullState) and split.kind == "linear":
        eps_paper = paper_epsilon(cert.P, cert.W, coupling.gamma(), spec.lam2, network.N, base["m_bar_paper"])
    status = status_of(check.ok, hyps)
    reason = None
    if not check.ok:
        reason = "no certificate: the re-check failed (" + "; ".join(check.failures) + ")"
    elif h4.contradicted:
        reason = f"not certified: hypothesis 4 is contradicted by the tool's own run: {h4.contradicted}"
    elif status == "estimate":
        reason = "an estimate, not a certificate: " + "; ".join(f"{h.name} ({h.detail})" for h in hyps
                                                                 if h.source == "estimated")
    return QuadResult(**base, threshold=threshold, certificate=cert, check=check, epsilon_paper=eps_paper,
                      epsilon_paper_note=paper_note(network, cert, eps_paper), hypotheses=hyps, status=status,
                      reason=reason, solver_statuses=statuses)

