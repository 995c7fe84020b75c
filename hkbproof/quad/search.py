"""Searches over coupling strengths that return only verified results: the certificate with the
least eps at a scale, the certified scales (bisection where feasibility is proven monotone, a
scan with gap filling otherwise), eps along a curve, the certified region of psc in the
(c1, c2) plane, and the proven obstruction when nothing exists.  The programs are in
`quad.programs`, the re-checks in `quad.recheck`."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hkbproof import progress
from hkbproof.model.couplings import Coupling, FullState
from hkbproof.model.network import Box, Network
from hkbproof.quad import recheck
from hkbproof.quad.obstruction import position_obstruction
from hkbproof.quad.paper_formulas import closed_form_c_bar
from hkbproof.quad.programs import GAP_PROBES, MAX_SCALE, Candidate, Programs, best_epsilon, max_rate, scale_range
from hkbproof.quad.recheck import check_certificate
from hkbproof.quad.records import (
    DEFAULT_SCAN,
    SCAN_POINTS,
    QuadCertificate,
    QuadResult,
    Spectrum,
    Threshold,
    sound_epsilon,
)
from hkbproof.quad.splits import MARGIN, Split
from hkbproof.verified.intervals import arb, pos_definite_2x2

SCALE_FLOOR = 1e-6  # fsc bisection: the least strength tried, relative to a certified one
BISECTION_TOL = 1e-7  # fsc bisection: relative width at which it stops


def obstructed(st: Setting, base: QuadResult) -> QuadResult:
    """When nothing was found: a proven obstruction if there is one (re-checked), where in the box
    it sits, and what removing it would take (a smaller box)."""
    network, split, box = st.network, st.split, st.box
    ob = position_obstruction(st.progs.node_vertices, st.progs.secant_vertices)
    if ob is None:
        return base
    balls = split.vertices(network, box, balls=True)
    gains = network.coupling.with_scale(1.0).secant_vertices(2 * arb(box.x1_max))
    check = recheck.check_obstruction(ob, balls, gains)
    if split.kind == "linear":
        where = "h(x) = A x has no position dynamics (A11 = A21 = 0) and the coupling none either"
    else:
        feats = [split.vertex_features(box)[i] for i in ob.vertices]
        where = ("J21 = -2 α~ x1 x2 - ω~² changes sign over the box: it is positive at x1 x2 = "
                 f"{feats[0][0]:.4g} and negative at x1 x2 = {feats[1][0]:.4g} (the box corners (±{box.x1_max:.4g}, "
                 f"∓{box.x2_max:.4g}) against (±{box.x1_max:.4g}, ±{box.x2_max:.4g}))")
    relief = None
    av = network.averaged()
    if split.kind == "averaged" and av["alpha"] > 0:
        rho = math.sqrt(av["omega"] ** 2 / (2 * av["alpha"] * box.x1_max * box.x2_max))
        if rho < 1:
            small = Box(x1_max=0.9 * rho * box.x1_max, x2_max=0.9 * rho * box.x2_max)
            th = find_threshold(setting(network, split, small, st.spec), DEFAULT_SCAN)
            got = f"certified there for scales {th.text()}" if th.ranges else "still none on the scanned scales"
            relief = (f"J21 keeps its sign on boxes ρ·B with ρ < {rho:.3g} (2 α~ ρ² p_M v_M < ω~²); on 0.9 ρ·B = "
                      f"({small.x1_max:.3g}, {small.x2_max:.3g}) the obstruction is gone and the program is {got}. "
                      "The trajectories need the larger box, so this does not certify the network; a state-dependent "
                      "metric P(x) was not tried.")
    reason = ("proven: no certificate of this form exists on this box at any strength" if check.ok
              else base.reason)
    return dataclasses.replace(base, obstruction=check, obstruction_where=where, relief=relief, reason=reason)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Setting:
    """One search's fixed data: the network (its coupling gives the ray), the split, the box,
    the spectrum enclosure, the compiled programs and the bounds M_i of the g_i on the box."""

    network: Network
    split: Split
    box: Box
    spec: Spectrum
    progs: Programs
    M: np.ndarray
    M_parts: np.ndarray
    node_boxes: np.ndarray | None = None
    node_sets: np.ndarray | None = None
    # the re-check's bounds of the g_i on this setting's regions, computed at the first re-check (they
    # do not depend on the candidate: the ellipses' covers cost about 10 ms a node)
    _g_bounds: list[Any] = dataclasses.field(default_factory=list, repr=False)

    def coupling_at(self, s: float) -> Coupling:
        """The coupling at scale s: the network's own at its own scale (s (c_k / s) may differ
        from c_k in the last bit), else s times its ray."""
        own = self.network.coupling
        return own if s == own.scale else own.with_scale(s)

    def certificate(self, s: float, cand: Candidate, epsilon: float) -> QuadCertificate:
        """The certificate record of `cand` at scale s with the claimed `epsilon`."""
        return QuadCertificate(P=cand.P, W=cand.W, S=cand.S, delta=cand.delta, coupling=self.coupling_at(s),
                               split=self.split, box=self.box, lam_lo=self.spec.lo, lam_hi=self.spec.hi, M=self.M,
                               M_parts=self.M_parts, epsilon=epsilon, node_boxes=self.node_boxes,
                               node_sets=self.node_sets)

    def recheck(self, cert: QuadCertificate) -> recheck.Check:
        """The independent re-check of `cert` (one of this setting's), for the network under the
        certificate's coupling."""
        network = self.network.replace(coupling=cert.coupling)
        ours = (cert.split == self.split and cert.box == self.box and cert.node_boxes is self.node_boxes
                and cert.node_sets is self.node_sets)
        if ours and not self._g_bounds:
            self._g_bounds.extend(recheck.certificate_g_bounds(cert, network))
        return check_certificate(cert, network, self.spec, g_bounds=self._g_bounds if ours else None)

    def check(self, cert: QuadCertificate) -> bool:
        return self.recheck(cert).ok


def setting(network: Network, split: Split, box: Box, spec: Spectrum,
            corners: np.ndarray | None = None, sets: np.ndarray | None = None) -> Setting:
    """The compiled programs and the bounds M_i for one network, split and box (`corners`: each
    node's own box inside it, where a proof bounds the nodes apart: M_i on node i's; `sets`:
    node i's proven ellipse (q11, q12, q22, level), over whose part inside node i's box M_i is taken
    when smaller)."""
    coupling = network.coupling
    parts = split.g_parts(network, box, corners, sets)
    progs = Programs(split.vertices(network, box), coupling.with_scale(1.0).secant_vertices(2 * box.x1_max),
                     spec.lo, spec.hi, diagonal=isinstance(coupling, FullState) and split.kind == "linear",
                     weights=epsilon_weights(parts, network.neighbour_counts.astype(float)))
    return Setting(network=network, split=split, box=box, spec=spec, progs=progs,
                   M=parts.sum(axis=1) * (1 + MARGIN), M_parts=parts, node_boxes=corners,
                   node_sets=sets)


def epsilon_weights(parts: np.ndarray, counts: np.ndarray) -> tuple[float, float, float]:
    """(sum N_i m_i1^2, sum N_i m_i1 m_i2, sum N_i m_i2^2): eps^2 delta^2 lambda_min(P) min N_i is
    w11 p11 + 2 w12 |p12| + w22 p22 (`records.sound_epsilon`), what the conditioning program minimises."""
    m1, m2 = parts[:, 0], parts[:, 1]
    return float(counts @ m1**2), float(counts @ (m1 * m2)), float(counts @ m2**2)


def epsilon_at(network: Network, *, box: Box, split: Split) -> Callable[[float], float | None]:
    """The re-checked eps at a scale of the network's coupling (None where none is found), as a
    function: the programs are compiled once, for every scale it is asked at."""
    spec = recheck.verified_spectrum(network)
    if network.coupling.kind == "nc" or not spec.lo > 0:
        return lambda s: None
    st = setting(network, split, box, spec)

    def eps(s: float) -> float | None:
        cert = certificate_at(st, s) if s > 0 else None
        return cert.epsilon if cert is not None and st.check(cert) else None
    return eps


def epsilon_curve(network: Network, scales: tuple[float, ...], *, box: Box, split: Split) -> list[float | None]:
    """`epsilon_at` at each of the scales."""
    eps = epsilon_at(network, box=box, split=split)
    return [eps(s) for s in scales]


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Region:
    """Where in the (c1, c2) plane a psc certificate exists on the box: `certified[i, j]` for
    (c1[i], c2[j]), each True cell an interval-checked certificate (nothing between cells)."""

    c1: np.ndarray
    c2: np.ndarray
    certified: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"c1": self.c1.tolist(), "c2": self.c2.tolist(), "certified": self.certified.tolist()}


def certified_region(network: Network, c1: np.ndarray, c2: np.ndarray, *, box: Box, split: Split) -> Region:
    """The psc certificates on a grid of (c1, c2), each re-checked (no eps is optimised)."""
    from hkbproof.model.couplings import PartialState

    spec = recheck.verified_spectrum(network)
    M, parts = split.g_bounds(network, box), split.g_parts(network, box)
    ok = np.zeros((c1.size, c2.size), dtype=bool)
    for j, b in enumerate(c2):
        for i, a in enumerate(c1):
            if (a == 0 and b == 0) or not spec.lo > 0:
                continue
            cp_ = PartialState(c1=float(a), c2=float(b))
            progs = Programs(split.vertices(network, box), cp_.secant_vertices(2 * box.x1_max), spec.lo, spec.hi,
                             diagonal=False)
            cand = progs.candidate(1.0)
            if cand is None:
                continue
            cert = QuadCertificate(P=cand.P, W=cand.W, S=cand.S, delta=cand.delta, coupling=cp_, split=split, box=box,
                                   lam_lo=spec.lo, lam_hi=spec.hi, M=M, M_parts=parts,
                                   epsilon=sound_epsilon(cand.P, cand.delta, parts, network.neighbour_counts) * 1.01)
            ok[i, j] = check_certificate(cert, network.replace(coupling=cp_), spec).ok

    return Region(c1=np.asarray(c1, dtype=float), c2=np.asarray(c2, dtype=float), certified=ok)

def certificate_at(st: Setting, s: float) -> QuadCertificate | None:
    """The best certificate at scale s (least eps), or None when no certificate exists there.
    Near the threshold the least-eps candidate has a rate so small that it may fail the
    interval re-check where the margin program's candidate (the largest shift) passes: then
    that one, with its larger eps (the caller re-checks what it gets)."""
    cand = st.progs.candidate(s)
    if cand is None:
        return None
    counts = st.network.neighbour_counts.astype(float)
    dmax = max_rate(st.progs, s, cand.delta)

    def eps(c: Candidate) -> float:
        return sound_epsilon(c.P, c.delta, st.M_parts, counts)

    best = (best_epsilon(st.progs, s, dmax, eps) if dmax > 0 else None) or cand
    cert = st.certificate(s, best, eps(best) * (1 + 1e-9))
    if best is not cand and not st.check(cert):
        return st.certificate(s, cand, eps(cand) * (1 + 1e-9))
    return cert


def _verified(st: Setting, s: float) -> Candidate | None:
    """A candidate at s that passes the interval re-check (with its rate), else None."""
    progress.step("QUAD: a certificate at scale", detail=f"{s:.6g}")
    cand = st.progs.candidate(s)
    if cand is None:
        return None
    cert = st.certificate(s, cand, sound_epsilon(cand.P, cand.delta, st.M_parts, st.network.neighbour_counts) * 1.01)
    return cand if st.check(cert) else None


def find_threshold(st: Setting, scan: tuple[float, float]) -> Threshold:
    """The certified scales (see `quad.theorem.Threshold`).  fsc: P, Gamma diagonal make S = P Gamma >= 0,
    so a certificate at s serves every s' > s (scale S by s'/s: W - lam S' + delta P only
    decreases); the threshold is then found by bisection, and checked S >= 0.  Otherwise a scan,
    each verified certificate contributing the interval of scales it covers (`scale_range`)."""
    network, split, progs = st.network, st.split, st.progs
    closed = None
    if isinstance(network.coupling, FullState) and split.kind == "linear" and _paper_like(split):
        closed = closed_form_c_bar(split.matrix[1, 1], network.coupling.Gamma, st.spec.lam2)
    if isinstance(network.coupling, FullState):
        return _bisect(st, closed)
    tried = [float(v) for v in np.geomspace(scan[0], scan[1], SCAN_POINTS)]
    ranges: list[tuple[float, float]] = []
    failed: list[float] = []

    def probe(s: float) -> None:
        cand = _verified(st, s)
        if cand is None:
            failed.append(s)
            return
        lo, hi = scale_range(cand, progs.lams, 0.5 * cand.delta)
        lo, hi = max(lo * (1 + 1e-6), 0.0), hi * (1 - 1e-6)
        ok = lo <= s <= hi and check_scale_range(cand, progs.lams, 0.5 * cand.delta, lo, hi)
        ranges.append((lo, hi) if ok else (s, s))

    for s in tried:
        probe(s)
    # fill the gaps next to certified ranges with a few more probes (the widest gap first; a
    # failed probe splits its gap, so no gap is tried twice)
    for _ in range(GAP_PROBES):
        merged = _merge(ranges)
        if not merged:
            break
        marks = sorted({*failed, *(v for r in merged for v in r if math.isfinite(v)), scan[0]})
        gaps = [(a, b) for a, b in itertools.pairwise(marks)
                if b > a * 1.02 and not any(lo <= a and b <= hi for lo, hi in merged)
                and any(abs(a - v) < 1e-12 * v or abs(b - v) < 1e-12 * v for r in merged for v in r)]
        if not gaps:
            break
        a, b = max(gaps, key=lambda g: g[1] / max(g[0], 1e-300))
        mid = math.sqrt(max(a, 1e-300) * b)
        tried.append(mid)
        probe(mid)
    merged = _merge(ranges)
    return Threshold(monotone=False, scale_bar=merged[0][0] if merged else None, ranges=tuple(merged),
                     closed_form=None, tried=tuple(sorted(tried)),
                     method=f"scan of {SCAN_POINTS} scales in [{scan[0]:g}, {scan[1]:g}] and "
                            f"{len(tried) - SCAN_POINTS} more in the gaps; each verified certificate covers the "
                            "interval of scales it proves "
                            "(interval-checked ends); nothing between them is claimed")


def _bisect(st: Setting, closed: float | None) -> Threshold:
    """The least certified strength of a monotone (fsc) ray by bisection between a certified
    strength and a floor SCALE_FLOOR below it.  Certified at the floor c, with S ⪰ 0 and
    sym(P A_v) ⪯ 0 at every node vertex (`recheck.dissipative`): for t = c'/c in (0, 1],
    W' = t W still satisfies hypothesis 1 (sym(P A_v) lies below both W and 0, hence below
    their convex combination t W + (1 - t) 0), and (P, t W, t S, t delta) satisfies the
    network condition, which is t times the one that holds at c; so every c' < c is certified
    and, with S ⪰ 0, every c' > c: the answer is every scale > 0 (scale_bar 0).  Certified at
    the floor otherwise: from the floor on, nothing below it claimed."""
    hi = closed * 1.001 if closed else 1.0
    if hi > MAX_SCALE:
        return Threshold(monotone=True, scale_bar=None, ranges=(), closed_form=closed, tried=(),
                         method=f"the closed form exceeds c = {MAX_SCALE:g}, the largest strength searched")
    while _verified(st, hi) is None:
        if 2 * hi > MAX_SCALE:
            return Threshold(monotone=True, scale_bar=None, ranges=(), closed_form=closed, tried=(hi,),
                             method=f"bisection (S ⪰ 0); no certificate up to c = {hi:.3g}")
        hi *= 2
    floor = hi * SCALE_FLOOR
    low = _verified(st, floor)
    if low is not None:
        if not _psd(low.S):
            return Threshold(monotone=True, scale_bar=None, ranges=(), closed_form=closed, tried=(hi, floor),
                             method="S ⪰ 0 failed its interval check: no range is claimed")
        if recheck.dissipative(low.P, st.split, st.network, st.box):
            return Threshold(monotone=True, scale_bar=0.0, ranges=((0.0, math.inf),), closed_form=closed,
                             tried=(hi, floor),
                             method=f"every scale > 0: at c = {floor:.3g} S = P Γ ⪰ 0 and sym(P A_v) ⪯ 0 at every node "
                                    "vertex (interval-checked), so (P, tW, tS, tδ) certifies c' = t c for "
                                    "every t in (0, 1], and S ⪰ 0 every larger c")
        return Threshold(monotone=True, scale_bar=floor, ranges=((floor, math.inf),), closed_form=closed,
                         tried=(hi, floor),
                         method=f"certified down to the search's floor c = {floor:.3g} (S = P Γ ⪰ 0, "
                                "interval-checked); nothing is claimed below it")
    lo = floor
    while hi - lo > BISECTION_TOL * hi:
        mid = 0.5 * (lo + hi)
        if _verified(st, mid) is not None:
            hi = mid
        else:
            lo = mid
    cand = _verified(st, hi)
    ok = cand is not None and _psd(cand.S)
    return Threshold(monotone=True, scale_bar=hi if ok else None, ranges=((hi, math.inf),) if ok else (),
                     closed_form=closed, tried=(hi,),
                     method="bisection; a certificate at c serves every larger c since S = P Γ ⪰ 0 "
                            "(interval-checked)")


def _psd(S: np.ndarray) -> bool:
    a = [[arb(float(S[i, j])) for j in range(2)] for i in range(2)]
    return bool(a[0][0] >= 0 and a[1][1] >= 0 and a[0][0] * a[1][1] - a[0][1] * a[1][0] >= 0)


def check_scale_range(c: Candidate, lams: Sequence[float], delta: float, lo: float, hi: float) -> bool:
    """Interval check that c certifies every scale in [lo, hi] with rate delta: the network
    condition at the two extreme mu (convexity in mu), and S >= 0 when hi is infinite."""
    lam_lo, lam_hi = min(lams), max(lams)
    # mu = lambda s' / s at the two ends, as balls that contain the exact quotients
    mus = [arb(lam_lo) * arb(lo) / arb(c.scale)]
    if math.isinf(hi):
        if not _psd(c.S):
            return False
    else:
        mus.append(arb(lam_hi) * arb(hi) / arb(c.scale))
    P, W, S = ([[arb(float(m[i, j])) for j in range(2)] for i in range(2)] for m in (c.P, c.W, c.S))
    for mu in mus:
        m = [[-W[i][j] + mu * S[i][j] - arb(delta) * P[i][j] for j in range(2)] for i in range(2)]
        if not pos_definite_2x2(m[0][0], (m[0][1] + m[1][0]) / 2, m[1][1]):
            return False
    return True


def _merge(ranges: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(ranges):
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def _paper_like(split: Split) -> bool:
    a = split.matrix
    return bool(a[0, 0] == 0 and a[0, 1] == 0 and a[1, 0] == 0 and a[1, 1] >= 0)
