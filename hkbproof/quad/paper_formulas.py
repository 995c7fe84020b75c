"""The paper's own statement of the QUAD corollary (eqs. (37)-(40), (46)), evaluated for
comparison: M-bar of eq. boundM, the closed-form c-bar of eq. cbarQuad and eps of eq.
QUADthErrBound at a certificate's (P, W), and whether that eps bounds eta on a given network.
Nothing here is claimed; `quad` proves its own bound."""

from __future__ import annotations

import math

import numpy as np

from hkbproof.model.couplings import FullState
from hkbproof.model.network import Box, Network
from hkbproof.quad.records import QuadCertificate
from hkbproof.quad.splits import Split


def paper_m_bar(network: Network, split: Split, box: Box) -> float:
    """M-bar of eq. boundM: the per-node bound with the maxima alpha_M, beta_M, omega_M taken
    separately (for the paper's split and equal gamma_i exactly the paper's formula)."""
    if split.kind != "linear":
        return float(np.max(split.g_bounds(network, box)))
    a = split.matrix
    p, v = box.x1_max, box.x2_max
    alpha_m, beta_m = float(np.max(np.abs(network.alpha))), float(np.max(np.abs(network.beta)))
    gam = float(np.max(np.abs(network.gamma - a[1, 1])))
    om = float(np.max(np.abs(network.omega**2 + a[1, 0])))
    return float((abs(1 - a[0, 1]) + alpha_m * p**2 + beta_m * v**2 + gam) * v + (abs(a[0, 0]) + om) * p)


def paper_epsilon(P: np.ndarray, W: np.ndarray, gain: np.ndarray, lam2: float, n_nodes: int,
                  mbar: float) -> float | None:
    """eq. QUADthErrBound at diagonal (P, W) and a diagonal coupling gain (c Gamma):
    sqrt(N) M-bar ||P||_2 / d, d = -max(lambda_M(W_l) - lambda_2 min_l P Gamma, lambda_M(W_{n-l})),
    l = {j : W_jj >= 0}; None when d <= 0 or (P, W, gain) are not diagonal."""
    if any(abs(m[0, 1]) + abs(m[1, 0]) > 0 for m in (P, W, gain)):
        return None
    w, pg = np.diag(W), np.diag(P) * np.diag(gain)
    l = [j for j in range(2) if w[j] >= 0]
    terms = [max(w[j] for j in l) - lam2 * min(pg[j] for j in l)] if l else []
    terms += [w[j] for j in range(2) if j not in l]
    d = -max(terms)
    return math.sqrt(n_nodes) * mbar * float(np.max(np.diag(P))) / d if d > 0 else None


def closed_form_c_bar(gamma_tilde: float, Gamma: tuple[float, float], lam2: float) -> float:
    """The corollary's c-bar (eq. cbarQuad) for A = diag(0, gamma~): gamma~ / (lambda_2 Gamma_22).
    The minimum is attained by any P11 Gamma11 >= P22 Gamma22 > 0 and 0 < W11 <= gamma~ P22; the
    theorem then certifies every c > c-bar."""
    return gamma_tilde / (lam2 * Gamma[1])


def paper_note(network: Network, cert: QuadCertificate | None, eps_paper: float | None) -> str:
    """Whether the paper's formula bounds eta here: it does when it is at least our proven eps,
    and otherwise the note says which step of the paper's argument fails on this network."""
    if not isinstance(network.coupling, FullState) or cert is None or cert.split.kind != "linear":
        return "the paper's corollary covers a diagonal Gamma (fsc) with a linear split only"
    if eps_paper is None:
        return "the paper's d is not positive at this (P, W)"
    if eps_paper >= cert.epsilon:
        return "a bound here (it is at least our proven ε)"
    counts = network.neighbour_counts
    ev = np.linalg.eigvalsh(cert.P)
    why = []
    if counts.min() != counts.max():
        why.append("the N_i differ, so L_N is not symmetric and the paper's V = sum e_i^T P e_i does not give "
                   "the rate lambda_2(L_N)")
    if ev[-1] > ev[0] * (1 + 1e-6):
        why.append(f"cond P = {ev[-1] / ev[0]:.4g} > 1 and the level-set argument costs sqrt(cond P)")
    return "not a bound here: " + ("; ".join(why) if why else "it is below our proven ε")
