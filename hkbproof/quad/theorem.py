"""The QUAD theorem (Theorem qvflcthm, after DeLellis et al. 2014) for any coupling of the
paper, its proof as hkbproof runs it, and the entry point `certify_quad`.

Network (eq. qvflc, generalised): x_i' = f_i(x_i) - (1/N_i) sum_j a_ij psi(x_i - x_j) with the
coupling's odd edge response psi (`model.couplings`).  The node field is split f_i = h + g_i with h
common to all nodes and g_i bounded on a box B = {|x1| <= p_M, |x2| <= v_M} that contains
every trajectory (hypothesis 4): ||g_i|| <= M_i on B (on node i's own box B_i inside B where a
proven invariant set bounds each node apart: x_i stays in B_i, so g_i is only needed there; and
over the part of node i's proven ellipse E_i inside B_i where the proof gives one, `verified.regions`).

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

Then along any solution that stays in B, V' <= -delta R^2 + G R with R = sqrt(2V) and
G^2 = sum_i N_i G_i^2, G_i^2 = p11 m_i1^2 + 2 |p12| m_i1 m_i2 + p22 m_i2^2 >= sup ||g_i||_P^2 over
|g_ik| <= m_ik (the bounds of each component of g_i on the box; the paper's psc-type splits
have m_i1 = 0, so only p22 counts), so

    lim sup eta <= eps = sqrt(sum_i N_i G_i^2 / min_i N_i) / (delta sqrt(lambda_min(P))),

(at most the cond-P form sqrt(cond P) sqrt(sum_i N_i M_i^2 / min_i N_i) / delta with M_i = m_i1 + m_i2,
since G_i^2 <= lambda_max(P) (m_i1^2 + m_i2^2): the bound stays in the P-norm until eta is read off)

and at every t, eta(t) <= (R_inf + max(R(0) - R_inf, 0) e^{-delta t}) / sqrt(lambda_min(P)
min_i N_i) with R_inf = eps sqrt(lambda_min(P) min_i N_i).  Steps: sum_i N_i e_i = 0 removes the
mean's own motion; L = D L_N is symmetric, so the coupling contributes -e^T (L (x) S) e
(edge by edge, psi odd); in the D-orthonormal eigenbasis of (L, D) the disagreement has no
component along lam = 0, hence condition 3 bounds the sum; Cauchy-Schwarz in the P inner product
on the g_i term (e_i^T P g_i <= ||e_i||_P ||g_i||_P), then over the nodes;
eta is measured from the plain mean, which minimises sum ||x_i - m||^2, and sum ||e_i||^2 <=
sum N_i ||e_i||^2 / min N_i.

**The paper's statement** (eqs. QUADthMinc, QUADthErrBound, cbarQuad, enormQuad) uses
P, W diagonal, V without the N_i and eps = sqrt(N) M-bar ||P||_2 / d.  That is our bound when
every N_i is equal and cond P = 1; otherwise it is not a bound (L_N is not symmetric, the
level-set argument costs sqrt(cond P)), and hkbproof shows it only beside ours.

The programs that find (P, W, S, delta) are in `quad.programs`; every certificate is re-checked
independently in interval arithmetic by `quad.recheck.check_certificate` before it is claimed.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof.bounds.boxes import BoxChoice
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState
from hkbproof.model.network import Box, Network
from hkbproof.quad import recheck as rc
from hkbproof.quad.paper_formulas import paper_epsilon, paper_m_bar, paper_note
from hkbproof.quad.records import DEFAULT_SCAN, QuadCertificate, QuadResult, Threshold
from hkbproof.quad.search import certificate_at, find_threshold, obstructed, setting
from hkbproof.quad.splits import ELLIPSE_MAX_NODES, Split, default_split
from hkbproof.simulation.integrate import eta_of
from hkbproof.status import Hypothesis, Source, status_of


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


RUN_TOLERANCE = 1e-6  # a run's eta is trusted to this fraction of the state's size (DOP853, rtol 1e-10)


def _bound_contradicted(network: Network, cert: QuadCertificate,
                        runs: tuple[tuple[np.ndarray, np.ndarray], ...]) -> str | None:
    """Where a run (t, x) from its own x[0] exceeds the transient bound on eta by more than its
    integration error (RUN_TOLERANCE of the largest state), or None: a certificate that a run
    contradicts is not claimed, whatever its re-check said."""
    counts = network.neighbour_counts.astype(float)
    for t, x in runs:
        eta = eta_of(x)
        bound = cert.eta_bound(t, x[0], counts)
        tol = RUN_TOLERANCE * max(1.0, float(np.abs(x).max()))
        over = np.flatnonzero(eta > bound + tol)
        if over.size:
            k = int(over[0])
            with np.errstate(divide="ignore", invalid="ignore"):
                worst = float(np.nanmax(np.where(bound > 0, eta / bound, np.inf)))
            return (f"eta({t[k]:.4g} s) = {eta[k]:.4g} > the bound {bound[k]:.4g} + {tol:.2g} (the integration "
                    f"error allowed, {RUN_TOLERANCE:g} of max |x|); max eta/bound {worst:.3g}")
    return None


def certify_quad(network: Network, *, box: Box | BoxChoice, split: Split | None = None,
                 runs: tuple[tuple[np.ndarray, np.ndarray], ...] = (),
                 scan: tuple[float, float] = DEFAULT_SCAN) -> QuadResult:
    """The theorem of the module docstring for `network` under its coupling, on `box`: the
    certified scales along the coupling's ray (`Threshold`), and at the coupling's own scale the
    re-checked certificate with its eps, which none of `runs` may contradict (beyond
    RUN_TOLERANCE) for it to be claimed.  `box` is a `BoxChoice` (`bounds.boxes.choose_box`: the
    box with where it came from, which decides hypothesis 4's status) or a bare `Box`, which
    counts as given by the user.  `runs` are the tool's own simulations (t, x) that may
    contradict hypothesis 4."""
    choice = box if isinstance(box, BoxChoice) else BoxChoice.given(box)
    box, box_source, box_detail = choice.box, choice.source, choice.detail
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
    # a proven set bounds each node apart: M_i on node i's own box, or its proven ellipse where it has one
    # (the certificate is for this coupling only)
    proof = choice.proof if choice.source == "proven" else None
    if proof is None or not proof.proven or proof.coupling != coupling:
        proof = None
    st = setting(network, split, box, spec, None if proof is None else proof.node_corners(),
                 None if proof is None or network.N > ELLIPSE_MAX_NODES else proof.node_ellipses())
    threshold = find_threshold(st, scan)
    if not spec.verified:
        threshold = dataclasses.replace(threshold, estimated=True, method=threshold.method + "; on a spectrum of L_N "
                                        f"that is not proven ({spec.method}): every scale here is an estimate")
    s = coupling.scale
    cert = certificate_at(st, s) if s > 0 else None
    statuses = tuple(dict.fromkeys(st.progs.statuses))
    if cert is None:
        if not threshold.ranges and not threshold.monotone:
            return obstructed(st, nothing(
                f"no certificate at {coupling.describe()} on this box (none on the scanned scales)", threshold,
                statuses))
        where = "" if threshold.scale_bar is None else f"; certified scales: {threshold.text()}"
        return nothing(f"no certificate at {coupling.describe()} on this box{where}", threshold, statuses)
    check = st.recheck(cert)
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
    broken = _bound_contradicted(network, cert, runs) if check.ok and not h4.contradicted else None
    if not check.ok:
        reason = "no certificate: the re-check failed (" + "; ".join(check.failures) + ")"
    elif h4.contradicted:
        reason = f"not certified: hypothesis 4 is contradicted by the tool's own run: {h4.contradicted}"
    elif broken is not None:
        status, reason = "none", f"not certified: the tool's own run contradicts the bound: {broken}"
    elif status == "estimate":
        reason = "an estimate, not a certificate: " + "; ".join(f"{h.name} ({h.detail})" for h in hyps
                                                                 if h.source == "estimated")
    return QuadResult(**base, threshold=threshold, certificate=cert, check=check, epsilon_paper=eps_paper,
                      epsilon_paper_note=paper_note(network, cert, eps_paper), hypotheses=hyps, status=status,
                      reason=reason, solver_statuses=statuses)

