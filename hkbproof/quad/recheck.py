"""Independent re-check of a QUAD certificate before it is reported as a proof.

Nothing here trusts the solver or the code that built the certificate: the node and secant
vertices are recomputed from the network, the split, the coupling and the box; the spectrum
of L_N is enclosed afresh (`verified_spectrum`); every matrix inequality is decided in
interval arithmetic (python-flint arb, `verified.intervals`) on the float entries of P, W, S, delta;
the bounds M_i and eps are recomputed and must not exceed what is claimed.  A certificate
is claimed only if every item passes.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.model import graphs
from hkbproof.model.network import Box, Network
from hkbproof.quad.records import Check, QuadCertificate, Spectrum
from hkbproof.quad.splits import Split
from hkbproof.verified import spectrum as spectrum_proof
from hkbproof.verified.intervals import arb, prove_positive_definite, upper, weighted_square_sum
from hkbproof.verified.intervals import pos_definite_2x2 as _pd2
from hkbproof.verified.regions import sup_on_ellipse

DENSE_LIMIT = 3000  # spectra of larger graphs: Lanczos, then a sparse verified-inertia proof (`_sparse_spectrum`)
SPECTRUM_SLACK = 1e-9  # relative: the enclosure [lam2 (1 - .), lamN (1 + .)] that is proven


def _symmetric_dense(network: Network) -> tuple[np.ndarray, np.ndarray]:
    a = network.adjacency.toarray() if graphs.is_sparse(network.adjacency) else np.asarray(network.adjacency)
    counts = network.neighbour_counts.astype(float)
    s = 1.0 / np.sqrt(counts)
    lap = np.diag(a.sum(axis=1)) - a
    return lap * s[:, None] * s[None, :], np.sqrt(counts)


@functools.lru_cache(maxsize=16)
def verified_spectrum(network: Network) -> Spectrum:
    """Enclose lambda_2(L_N) ... lambda_N(L_N) for the symmetric form Sym = D^-1/2 L D^-1/2.

    lambda_2 >= lo: Sym + mu u u^T - lo I is positive definite for the float unit vector u
    along D^{1/2} 1 and mu = lamN (a rank-one update lowers no eigenvalue but the first by
    more than it, so lambda_2(Sym) >= lambda_1(Sym + mu u u^T) > lo; u need not be exact).
    lambda_N <= hi: hi I - Sym is positive definite.  Both by `prove_positive_definite`,
    with the rounding of forming Sym bounded entrywise ((N + 8) u |entries|)."""
    n = network.N
    if n > DENSE_LIMIT:
        return _sparse_spectrum(network)
    sym, root = _symmetric_dense(network)
    vals = np.linalg.eigvalsh(sym)
    lam2, lamN = float(vals[1]), float(vals[-1])
    tau = SPECTRUM_SLACK * lamN
    lo, hi = lam2 - tau, lamN + tau
    u = root / np.linalg.norm(root)
    err = (n + 8) * 2.0**-53 * (np.abs(sym) + lamN * np.abs(np.outer(u, u)) + hi * np.eye(n))
    ok_lo = lo > 0 and prove_positive_definite(sym + lamN * np.outer(u, u) - lo * np.eye(n), entry_error=err)
    ok_hi = prove_positive_definite(hi * np.eye(n) - sym, entry_error=err)
    return Spectrum(lam2=lam2, lamN=lamN, lo=lo, hi=hi, verified=bool(ok_lo and ok_hi),
                    method="dense eigvalsh, enclosure proven by verified Cholesky")


def _sparse_spectrum(network: Network) -> Spectrum:
    """The spectrum of a graph above DENSE_LIMIT nodes: residual-checked Lanczos estimates
    (`model.graphs.lambda_extremes`: each lies within its residual of an eigenvalue, but that
    proves no enclosure), then the enclosure proven by verified inertia (`verified.spectrum`:
    sparse LDLᵀ within a memory and time budget).  Where the proof cannot finish (an expander's
    factor fills in) the enclosure stays an estimate and says why."""
    lam2, lamN = graphs.lambda_extremes(network.adjacency)
    tau = SPECTRUM_SLACK * lamN
    estimate = f"sparse Lanczos, residual-checked (N = {network.N} > {DENSE_LIMIT})"
    if not lam2 > 0:
        return Spectrum(lam2=lam2, lamN=lamN, lo=lam2 - tau, hi=lamN + tau, verified=False,
                        method=f"{estimate}: λ2 = 0, not proven")
    proof = spectrum_proof.prove_in_budget(sp.csr_array(network.adjacency), lam2, lamN)
    if isinstance(proof, str) or proof.lo is None:
        why = proof if isinstance(proof, str) else f"no inertia count confirmed a lower bound ({proof.detail})"
        return Spectrum(lam2=lam2, lamN=lamN, lo=lam2 - tau, hi=lamN + tau, verified=False,
                        method=f"{estimate}: not interval-verified, an estimate, because {why}")
    return Spectrum(lam2=lam2, lamN=lamN, lo=min(proof.lo, lam2 - tau), hi=max(proof.hi, lamN + tau), verified=True,
                    method=f"{estimate}, enclosure proven by verified inertia: {proof.detail}")


def _arb_matrix(m: np.ndarray) -> list[list[arb]]:
    """The 2 x 2 matrix as arb balls: floats enter exactly, balls as they are."""
    return [[m[i, j] if isinstance(m[i, j], arb) else arb(float(m[i, j])) for j in range(2)] for i in range(2)]


def _pd(m: list[list[arb]]) -> bool:
    """Symmetric part of the 2 x 2 arb matrix m positive definite."""
    off = (m[0][1] + m[1][0]) / 2
    return _pd2(m[0][0], off, m[1][1])


def _lin(*terms: tuple[float | arb, list[list[arb]]]) -> list[list[arb]]:
    """sum of coef * matrix over arb 2 x 2 matrices."""
    return [[sum((c * m[i][j] for c, m in terms), arb(0)) for j in range(2)] for i in range(2)]


def _mul(a: list[list[arb]], b: list[list[arb]]) -> list[list[arb]]:
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] for j in range(2)] for i in range(2)]


def _sym(m: list[list[arb]]) -> list[list[arb]]:
    return [[(m[i][j] + m[j][i]) / 2 for j in range(2)] for i in range(2)]


def check_certificate(cert: QuadCertificate, network: Network, spectrum: Spectrum | None = None,
                      g_bounds: list[tuple[arb, arb]] | None = None) -> Check:
    """Re-verify every condition of `quad` and every claimed number of `cert` for `network`.
    `g_bounds`: `certificate_g_bounds(cert, network)` computed before, for a certificate of the
    same split, box and node regions (a search re-checks many candidates against the same bounds)."""
    items: list[tuple[str, bool, str]] = []
    items.append(("the certificate's coupling is the network's", cert.coupling == network.coupling,
                  f"{cert.coupling.describe()} (network: {network.coupling.describe()})"))
    mats = (cert.P, cert.W, cert.S)
    finite = all(np.all(np.isfinite(m)) and m.shape == (2, 2) for m in mats) and math.isfinite(cert.delta)
    items.append(("finite", finite, f"delta = {cert.delta:.6g}"))
    if not finite:
        return Check(ok=False, items=tuple(items))
    P, W, S = (_arb_matrix(m) for m in mats)
    items.append(("P ≻ 0, symmetric", _pd(P) and cert.P[0, 1] == cert.P[1, 0],
                  "P = " + np.array2string(cert.P, precision=6)))
    box = cert.box
    ok1 = all(_pd(_lin((1, W), (-1, _sym(_mul(P, _arb_matrix(a)))))) or _psd_equal(cert.W, cert.P, a)
              for a in cert.split.vertices(network, box, balls=True))
    items.append(("hypothesis 1: W − sym(P A_v) ⪰ 0 at every node vertex", ok1,
                  f"{len(cert.split.vertices(network, box))} vertices ({cert.split.label}) on the box "
                  f"|x1| ≤ {box.x1_max:.6g}, |x2| ≤ {box.x2_max:.6g}"))
    gains = cert.coupling.secant_vertices(2 * arb(box.x1_max))
    ok2 = all(_pd(_lin((1, _sym(_mul(P, _arb_matrix(g)))), (-1, S))) for g in gains)
    items.append(("lemma: sym(P G_k) − S ⪰ 0 at the secant vertices", ok2,
                  f"{len(gains)} vertices of {cert.coupling.describe()}, |Δx1| ≤ {2 * box.x1_max:.6g}"))
    spec = spectrum or verified_spectrum(network)
    covers = cert.lam_lo <= spec.lo and cert.lam_hi >= spec.hi and cert.lam_lo > 0
    # the enclosure's own proof (spec.verified) decides the status of the network condition
    # (`quad.theorem.certify_quad`), not whether the certificate is consistent with it
    items.append(("spectrum of L_N enclosed", covers,
                  f"[{cert.lam_lo:.10g}, {cert.lam_hi:.10g}] ⊇ [{spec.lo:.10g}, {spec.hi:.10g}] ({spec.method})"))
    ok3 = all(_pd(_lin((-1, W), (arb(lam), S), (-arb(cert.delta), P))) for lam in (cert.lam_lo, cert.lam_hi))
    items.append(("network: W − λ S + δ P ≺ 0 at both ends", ok3 and cert.delta > 0,
                  f"δ = {cert.delta:.6g}, λ ∈ {{{cert.lam_lo:.6g}, {cert.lam_hi:.6g}}}"))
    corners, inside, sets = _regions(cert, network)
    if corners is not None:
        items.append(("each node's own box inside the box", inside,
                      f"{network.N} node boxes, the largest {np.max(corners, axis=0).tolist()}"))
    m_true = certificate_g_bounds(cert, network) if g_bounds is None else g_bounds
    claimed = np.asarray(cert.M, dtype=float)
    parts = np.asarray(cert.M_parts, dtype=float)
    ok_m = (claimed.shape == (network.N,) and parts.shape == (network.N, 2)
            and all(bool(arb(float(c)) >= m1 + m2) and bool(arb(float(q[0])) >= m1) and bool(arb(float(q[1])) >= m2)
                    for c, q, (m1, m2) in zip(claimed, parts, m_true, strict=True)))
    where = "node i's proven ellipse (or box)" if sets is not None else "box"
    items.append((f"M_i ≥ sup |g_i1| + |g_i2| ≥ sup ‖g_i‖ over {where}, each part too (recomputed in arb)", ok_m,
                  f"max M_i ≤ {max(upper(a + b) for a, b in m_true):.6g} (claimed max {float(np.max(claimed)):.6g})"))
    counts = network.neighbour_counts.astype(float)
    eps = epsilon_ball(P, arb(cert.delta), parts, counts) if _pd(P) and ok_m else None
    ok_eps = eps is not None and bool(eps <= arb(cert.epsilon))
    items.append(("ε recomputed (interval) ≤ claimed", ok_eps,
                  f"ε ≤ {upper(eps):.8g} (claimed {cert.epsilon:.8g})" if eps is not None else "P not ≻ 0"))
    return Check(ok=all(p for _, p, _ in items), items=tuple(items))


def _regions(cert: QuadCertificate, network: Network) -> tuple[np.ndarray | None, bool, np.ndarray | None]:
    """(node boxes, whether they lie in the box, node sets) of `cert` as the re-check uses them: the
    sets only with boxes inside the box, and only when well formed (else the boxes alone, and a
    claim below them fails)."""
    corners = cert.node_boxes
    inside = corners is None or (np.shape(corners) == (network.N, 2) and bool(np.all(corners <= cert.box.corner))
                                 and bool(np.all(corners > 0)))
    sets = cert.node_sets if inside and corners is not None else None
    if sets is not None and np.shape(sets) != (network.N, 4):
        sets = None
    return corners, inside, sets


def certificate_g_bounds(cert: QuadCertificate, network: Network) -> list[tuple[arb, arb]]:
    """The re-check's own bounds of |g_i1|, |g_i2| on the regions `cert` names (`g_bound_balls`)."""
    corners, inside, sets = _regions(cert, network)
    return g_bound_balls(cert.split, network, cert.box, corners if inside else None, sets)


def g_bound_balls(split: Split, network: Network, box: Box, corners: np.ndarray | None = None,
                  sets: np.ndarray | None = None) -> list[tuple[arb, arb]]:
    """Balls (m_i1, m_i2) that contain upper bounds of sup_box |g_i1| and sup_box |g_i2| for each
    node, from the network's own numbers in arb (never the float `Split.g_parts` that proposed
    the claimed ones), each term bounded by the triangle inequality on the box.
    linear split h = A x: g_i1 = (1 - a12) x2 - a11 x1, g_i2 = -(alpha_i x1^2 + beta_i x2^2) x2
    + (gamma_i - a22) x2 - (omega_i^2 + a21) x1; averaged split: g_i1 = 0, g_i2 = f_i2 - f~2 term by term.
    `corners` (N, 2): node i's own box instead of `box` (the caller checks that each lies in `box`);
    `sets` (N, 4): node i's ellipse (q11, q12, q22, level), over whose part inside node i's box the
    same terms are bounded (`verified.regions.sup_on_ellipse`, a cover in outward-rounded interval
    arithmetic) where that is smaller."""
    pv = np.tile(box.corner, (network.N, 1)) if corners is None else np.asarray(corners, dtype=float)
    params = [[arb(float(network.alpha[i])), arb(float(network.beta[i])), arb(float(network.gamma[i])),
               arb(float(network.omega[i])), arb(float(pv[i, 0])), arb(float(pv[i, 1]))] for i in range(network.N)]
    zero = arb(0)
    if split.kind == "averaged":
        avg = network.averaged()
        ref = [arb(float(avg[k])) for k in ("alpha", "beta", "gamma", "omega")]
        balls = [(arb(0), abs(al - ref[0]) * P1 * P1 * V1 + abs(be - ref[1]) * V1 * V1 * V1 + abs(ga - ref[2]) * V1
                  + abs(om * om - ref[3] * ref[3]) * P1) for al, be, ga, om, P1, V1 in params]
        # (k1, k2, k3, k4) of |g_ik| <= k1 |x1| + k2 |x2| + k3 x1^2 |x2| + k4 |x2|^3
        terms = [((zero,) * 4, (abs(om * om - ref[3] * ref[3]), abs(ga - ref[2]), abs(al - ref[0]), abs(be - ref[1])))
                 for al, be, ga, om, _, _ in params]
    else:
        (a11, a12), (a21, a22) = ((arb(float(x)) for x in row) for row in split.A)
        balls = [(abs(a11) * P1 + abs(arb(1) - a12) * V1,
                  (abs(al) * P1 * P1 + abs(be) * V1 * V1) * V1 + abs(ga - a22) * V1 + abs(om * om + a21) * P1)
                 for al, be, ga, om, P1, V1 in params]
        terms = [((abs(a11), abs(arb(1) - a12), zero, zero), (abs(om * om + a21), abs(ga - a22), abs(al), abs(be)))
                 for al, be, ga, om, _, _ in params]
    if sets is None:
        return balls
    out = []
    for i, pair in enumerate(balls):
        tight = []
        for k in (0, 1):
            q = (float(sets[i, 0]), float(sets[i, 1]), float(sets[i, 2]))
            found = sup_on_ellipse(terms[i][k], q, float(sets[i, 3]), float(pv[i, 0]), float(pv[i, 1]))
            tight.append(pair[k] if found is None or not bool(arb(found) < pair[k].upper()) else arb(found))
        out.append((tight[0], tight[1]))
    return out


def epsilon_ball(P: list[list[arb]], delta: arb, parts: np.ndarray, counts: np.ndarray) -> arb | None:
    """eps of `quad.theorem` in arb from the claimed parts m_ik (checked against `g_bound_balls`
    separately): sqrt(sum_i N_i G_i^2 / min N_i) / (delta sqrt(lambda_min(P))), G_i^2 =
    p11 m_i1^2 + 2 |p12| m_i1 m_i2 + p22 m_i2^2; None unless lambda_min(P) > 0 for certain."""
    tr = P[0][0] + P[1][1]
    lmin = (tr - ((P[0][0] - P[1][1]) ** 2 + 4 * P[0][1] * P[1][0]).sqrt()) / 2
    if not lmin > 0:
        return None
    m1, m2 = (np.asarray(parts[:, k], dtype=float) for k in (0, 1))
    s11, s22 = weighted_square_sum(counts, m1), weighted_square_sum(counts, m2)
    # sum N_i m_i1 m_i2 from above: (sum N_i (m_i1 + m_i2)^2 - s11 - s22) / 2 with each float sum
    # m_i1 + m_i2 rounded up one step (it then is >= the exact sum): a ball of numbers >= the true value
    s12 = (weighted_square_sum(counts, np.nextafter(m1 + m2, np.inf)) - s11 - s22) / 2
    g2 = P[0][0] * s11 + 2 * abs(P[0][1]) * s12 + P[1][1] * s22
    return (g2 / arb(float(counts.min()))).sqrt() / (delta * lmin.sqrt())


def _psd_equal(W: np.ndarray, P: np.ndarray, a: np.ndarray) -> bool:
    """W - sym(PA) is exactly zero in a coordinate the node does not act on (e.g. the paper's
    split has sym(PA)_11 = 0 = W_11): positive semidefinite, checked exactly in arb."""
    Wa, Pa, Aa = _arb_matrix(W), _arb_matrix(P), _arb_matrix(a)
    d = _lin((1, Wa), (-1, _sym(_mul(Pa, Aa))))
    off = d[0][1]
    return bool(d[0][0] >= 0 and d[1][1] >= 0 and d[0][0] * d[1][1] - off * off >= 0)


def dissipative(P: np.ndarray, split: Split, network: Network, box: Box) -> bool:
    """sym(P A_v) ⪯ 0 at every node vertex of the split on the box, decided in arb: then W = 0
    satisfies hypothesis 1 for this P, so a certificate at one fsc strength scales down to every
    smaller one (`search._bisect`)."""
    Pa = _arb_matrix(P)
    for a in split.vertices(network, box, balls=True):
        m = _lin((-1, _sym(_mul(Pa, _arb_matrix(a)))))
        if not (m[0][0] >= 0 and m[1][1] >= 0 and m[0][0] * m[1][1] - m[0][1] * m[1][0] >= 0):
            return False
    return True


def check_obstruction(ob: Any, node_vertices: tuple[np.ndarray, ...], secant_vertices: tuple[np.ndarray, ...]) -> Check:
    """Re-verify a position obstruction (`quad.obstruction.position_obstruction`) on vertices the
    caller recomputed as arb balls (`Split.vertices(balls=True)`, `secant_vertices(arb)`): the
    signs and zeros it rests on must hold for the exact vertices, decided in arb."""
    A = [_arb_matrix(node_vertices[i]) for i in ob.vertices]
    G = _arb_matrix(secant_vertices[ob.secant])
    zero = [bool(a[0][0] == 0) for a in A]  # arb: an exact zero ball
    if len(A) == 1:
        node_ok = zero[0] and bool(A[0][1][0] == 0)
        node_detail = "one vertex with A21 = 0 and A11 = 0: h does not move positions"
    else:
        node_ok = all(zero) and bool(A[0][1][0] > 0) and bool(A[1][1][0] < 0)
        node_detail = "two vertices with A11 = 0 and A21 > 0, A21 < 0: J21 changes sign over the box"
    items = (("node part: z_v weights cancel A21, A11 = 0", node_ok, node_detail),
             ("coupling part: G21 = 0 and G11 ≤ 0", bool(G[1][0] == 0) and bool(G[0][0] <= 0),
              "the coupling does not act on the position difference"))
    return Check(ok=all(p for _, p, _ in items), items=items)
