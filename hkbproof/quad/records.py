"""The records of a QUAD analysis: the spectrum enclosure, a re-check's outcome, the
certificate, the certified scales along a coupling's ray and the result of `certify_quad`.

They hold data and derived numbers only; the theorem that produces them is in `theorem`, the
re-check in `recheck`.  Keeping them here lets every QUAD module use them without an import
cycle.
"""

from __future__ import annotations

import dataclasses
import decimal
import math
from typing import Any

import numpy as np

from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Box
from hkbproof.quad.splits import Split
from hkbproof.status import Hypothesis, Status, is_certified


@dataclasses.dataclass(frozen=True, kw_only=True)
class Spectrum:
    """lambda_2 and lambda_N of L_N, and an enclosure [lo, hi] of lambda_2 ... lambda_N that is
    `verified` (proven by `prove_positive_definite`) or only computed."""

    lam2: float
    lamN: float
    lo: float
    hi: float
    verified: bool
    method: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Check:
    """Outcome of a re-check: `ok` iff every item in `items` passed."""

    ok: bool
    items: tuple[tuple[str, bool, str], ...]

    @property
    def failures(self) -> list[str]:
        return [f"{name}: {detail}" for name, passed, detail in self.items if not passed]

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "items": [{"check": n, "passed": p, "detail": d} for n, p, d in self.items]}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class QuadCertificate:
    """(P, W, S, delta) for one coupling, split and box, with the bound it gives: everything
    `recheck.check_certificate` re-checks (and nothing it trusts)."""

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
    M_parts: np.ndarray  # (N, 2): per-node bounds of |g_i1|, |g_i2| on the box (what eps is computed from)
    epsilon: float
    node_boxes: np.ndarray | None = None  # (N, 2): each node's own proven box, where M_i is taken (None: the box)
    node_sets: np.ndarray | None = None  # (N, 4): each node's proven ellipse (q11, q12, q22, level) in its box

    def eta_bound(self, t: np.ndarray, x0: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """The transient bound on eta(t) of the module docstring, from the initial state x0 (N, 2)."""
        e0 = x0 - (counts[:, None] * x0).sum(0) / counts.sum()
        r0 = math.sqrt(float(np.einsum("i,ij,jk,ik->", counts, e0, self.P, e0)))
        lmin = float(np.linalg.eigvalsh(self.P)[0])
        r_inf = self.epsilon * math.sqrt(lmin * counts.min())
        return (r_inf + max(r0 - r_inf, 0.0) * np.exp(-self.delta * np.asarray(t))) / math.sqrt(lmin * counts.min())

    def to_dict(self) -> dict[str, Any]:
        return {"P": self.P.tolist(), "W": self.W.tolist(), "S": self.S.tolist(), "delta": self.delta,
                "lambda_range": [self.lam_lo, self.lam_hi], "M": self.M.tolist(), "M_parts": self.M_parts.tolist(),
                "node_boxes": None if self.node_boxes is None else self.node_boxes.tolist(),
                "node_sets": None if self.node_sets is None else self.node_sets.tolist(),
                "epsilon": self.epsilon,
                "coupling": self.coupling.to_dict(), "split": self.split.to_dict()}


def sound_epsilon(P: np.ndarray, delta: float, parts: np.ndarray, counts: np.ndarray) -> float:
    """eps of `quad.theorem`: sqrt(sum_i N_i G_i^2 / min_i N_i) / (delta sqrt(lambda_min(P))), with
    G_i^2 = p11 m_i1^2 + 2 |p12| m_i1 m_i2 + p22 m_i2^2 >= sup ||g_i||_P^2 over |g_ik| <= m_ik."""
    g2 = P[0, 0] * parts[:, 0] ** 2 + 2 * abs(P[0, 1]) * parts[:, 0] * parts[:, 1] + P[1, 1] * parts[:, 1] ** 2
    lmin = float(np.linalg.eigvalsh(P)[0])
    return float(math.sqrt(float(np.sum(counts * g2)) / float(counts.min())) / (delta * math.sqrt(lmin)))


SCAN_POINTS = 25  # scales tried (log-spaced) where feasibility is not proven monotone
DEFAULT_SCAN = (1e-3, 1e3)


RANGE_DIGITS = 4  # significant digits of a printed range end


def _rounded(x: float, *, up: bool, digits: int = RANGE_DIGITS) -> str:
    """x to `digits` significant digits, rounded up (a lower end) or down (an upper end), in
    exact decimal arithmetic (the float x is converted exactly, then rounded once)."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    d = decimal.Decimal(x)
    q = d.quantize(decimal.Decimal(1).scaleb(d.adjusted() - digits + 1),
                   rounding=decimal.ROUND_CEILING if up else decimal.ROUND_FLOOR)
    return f"{float(q):.{digits}g}"  # q has `digits` significant digits: the float prints back as q


def interval_text(lo: float, hi: float) -> str:
    """[lo, hi) as printed everywhere: the lower end rounded up and the upper end down, so the
    printed interval lies inside the proven one."""
    return f"[{_rounded(lo, up=True)}, {'∞' if math.isinf(hi) else _rounded(hi, up=False)})"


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
    estimated: bool = False  # resting on a spectrum of L_N that is not proven (large graphs): no range is claimed

    @property
    def every_scale(self) -> bool:
        """Proven for every scale > 0 (`scale_bar` is 0: the certificate scales down, W ⪯ 0)."""
        return self.scale_bar == 0.0 and bool(self.ranges) and self.ranges[0][0] == 0.0

    def text(self, most: int = 3) -> str:
        """The certified ranges for a reader: the first `most` in full, the rest summarised;
        every end rounded inwards (`interval_text`), so no printed digit claims more than the
        proof."""
        if not self.ranges:
            return "none"
        tag = " (estimates: the spectrum of L_N is not proven)" if self.estimated else ""
        if self.every_scale and math.isinf(self.ranges[0][1]):
            return "every scale > 0" + tag
        shown = ", ".join(interval_text(lo, hi) for lo, hi in self.ranges[:most])
        if len(self.ranges) <= most:
            return shown + tag
        end = self.ranges[-1][1]
        return (f"{shown} and {len(self.ranges) - most} more intervals up to "
                + ("∞" if math.isinf(end) else _rounded(end, up=False)) + tag)

    def to_dict(self) -> dict[str, Any]:
        return {"monotone": self.monotone, "scale_bar": self.scale_bar, "every_scale": self.every_scale,
                "estimated": self.estimated,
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
    spectrum: Spectrum
    box: Box
    box_source: str
    box_detail: str
    threshold: Threshold | None
    certificate: QuadCertificate | None
    check: Check | None
    m_bar_paper: float
    epsilon_paper: float | None
    epsilon_paper_note: str
    hypotheses: tuple[Hypothesis, ...]
    status: Status
    reason: str | None
    solver_statuses: tuple[str, ...]
    obstruction: Check | None = None  # the re-check of a proven infeasibility (`obstruction.Obstruction`)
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
            "ray": list(self.coupling.ray().values()) if len(self.coupling.scaled) > 1 else None,
            "certified_range": ranges[0] if ranges else None, "certified_ranges": ranges,
            "threshold": t and t.to_dict(), "scale": self.coupling.scale,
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


