"""Does the fitted model explain the recording?  Residual diagnostics and a verdict.

A fit always returns numbers; whether they mean anything is another question.  Two checks,
each with its numbers:

* **whiteness of each person's residual** (the chosen protocol's acceleration residual): the
  Ljung-Box test on the residual sampled once per derivative window (the Savitzky-Golay filter
  correlates neighbouring samples by construction, so only samples a window apart are tested),
  `LAGS` lags.  A model that misses a delay, a saturating coupling or a drifting rhythm leaves
  structure in the residual;
* **the group's synchronization reproduced**: the fitted network, simulated from the record's
  first state, against the recording: mean rho_g and every rho_k (the metrics are not what the
  regression fits, so this is a check out of sample);
* **a coupling that is not the model's** (`Linearity`, Ramsey's RESET): the chosen coupling
  with the cube of its fitted term as one more column (`fit.protocols.linearity_folds`);
  when that lowers the held-out error by more than `RESET_MATERIAL` beyond the folds' noise,
  the coupling saturates or is otherwise nonlinear in the mismatch (a tanh coupling).

A delay tau in the coupling much shorter than the movement period is not in this list on
purpose: u(t - tau) = u(t) - tau u'(t) + ..., and for PSC u' brings c1 D2 and about
-omega^2 c2 D1, so a delayed PSC is close to an instantaneous one with c2 lowered and c1
raised (for identical nodes, to first order, by tau c1 and tau omega^2 c2): the record does
not tell them apart (a 0.1 s delay at c1 = c2 = 1 on paper-6 fits as c1 = 1.08, c2 = 0.96,
against 1.02, 0.98 without the delay, with white residuals).  A scan of
delayed coupling terms was tried and is not shipped: the noise of smoothed derivatives,
shared by the regressors and the target, makes a lag of 0.17 s "fit better" on records
with no delay at all.

The verdict "explains" needs the residuals of most people white at level `LEVEL` and the
metrics within `RHO_G_TOL` (rho_g) and `RHO_K_TOL` (every rho_k); otherwise "does not
explain", naming what failed.  Both are estimates from one recording, and say so.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.stats import chi2

LAGS = 10  # Ljung-Box lags, in derivative windows
LEVEL = 0.01  # a residual is called white when its Ljung-Box p-value is above this
WHITE_FRACTION = 0.5  # the model explains the record only if more than this fraction of residuals are white
RHO_G_TOL = 0.1
RHO_K_TOL = 0.15
RESET_MATERIAL = 0.02  # the cubed coupling term must lower the held-out error by this fraction


def ljung_box(x: np.ndarray, lags: int = LAGS) -> tuple[float, float]:
    """(Q, p) of the Ljung-Box test that the series x is white up to `lags` lags."""
    x = np.asarray(x, dtype=float) - float(np.mean(x))
    n = x.size
    denom = float(x @ x)
    if n <= lags + 1 or denom == 0:
        return float("nan"), float("nan")
    acf = np.array([float(x[:-k] @ x[k:]) / denom for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(acf**2 / (n - np.arange(1, lags + 1))))
    return q, float(chi2.sf(q, lags))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Linearity:
    """RESET on the chosen coupling: the held-out error per fold with and without the cubed term."""

    folds: tuple[float, ...]
    folds_with_cube: tuple[float, ...]

    @property
    def improvement(self) -> float:
        """The median paired fall of the error, over the median error (> 0: the cube helps)."""
        base = np.asarray(self.folds)
        return float(np.median(base - np.asarray(self.folds_with_cube)) / np.median(base))

    @property
    def rejects(self) -> bool:
        """The cube lowers the error by more than RESET_MATERIAL and beyond the folds' noise."""
        diff = np.asarray(self.folds) - np.asarray(self.folds_with_cube)
        mad = 1.4826 * float(np.median(np.abs(diff - np.median(diff))))
        return bool(self.improvement > RESET_MATERIAL and float(np.median(diff)) > mad / np.sqrt(diff.size))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Diagnostics:
    """The residual checks and the verdict (an estimate)."""

    names: tuple[str, ...]
    ljung_box_p: tuple[float, ...]  # per person
    rho_g_recording: float
    rho_g_model: float | None
    rho_k_recording: tuple[float, ...]
    rho_k_model: tuple[float, ...] | None
    linearity: Linearity | None  # None: not tested (no coupling, or one that moves the position)
    explains: bool
    reasons: tuple[str, ...]

    @property
    def verdict(self) -> str:
        head = "the model explains this recording" if self.explains else "the model does not explain this recording"
        return head + (f": {'; '.join(self.reasons)}" if self.reasons else "") + " (an estimate from one recording)"

    def to_dict(self) -> dict[str, Any]:
        out = {**dataclasses.asdict(self), "verdict": self.verdict, "status": "estimate",
               "ljung_box": {"lags_in_windows": LAGS, "level": LEVEL}}
        if self.linearity is not None:
            out["linearity"] |= {"improvement": self.linearity.improvement, "rejects": self.linearity.rejects}
        return out


def diagnose(names: tuple[str, ...], residuals: np.ndarray, window_samples: int, *, rho_g: float,
             rho_k: np.ndarray, model_rho_g: float | None, model_rho_k: np.ndarray | None,
             linearity: Linearity | None = None) -> Diagnostics:
    """The checks of the module docstring; `residuals` (M, N) of the chosen protocol, sampled
    every `window_samples` samples for the whiteness test."""
    step = max(1, int(window_samples))
    ps = tuple(ljung_box(residuals[::step, j])[1] for j in range(residuals.shape[1]))
    white = [p > LEVEL for p in ps if np.isfinite(p)]
    reasons = []
    if white and sum(white) <= WHITE_FRACTION * len(white):
        bad = [f"{n} (p = {p:.2g})" for n, p in zip(names, ps, strict=True) if np.isfinite(p) and p <= LEVEL]
        reasons.append(f"the residuals of {len(bad)} of {len(white)} people are not white (Ljung-Box, {LAGS} "
                       f"window lags, p <= {LEVEL:g}): " + ", ".join(bad))
    if model_rho_g is None or model_rho_k is None:
        reasons.append("the fitted network was not simulated, so its synchronization is not compared")
    else:
        if abs(model_rho_g - rho_g) > RHO_G_TOL:
            reasons.append(f"the fitted network's mean rho_g is {model_rho_g:.3f} against the recording's "
                           f"{rho_g:.3f} (tolerance {RHO_G_TOL:g})")
        gap = np.abs(np.asarray(model_rho_k) - np.asarray(rho_k))
        if float(gap.max()) > RHO_K_TOL:
            k = int(np.argmax(gap))
            reasons.append(f"rho_k of {names[k]} is {float(model_rho_k[k]):.3f} in the fitted network against "
                           f"{float(rho_k[k]):.3f} in the recording (tolerance {RHO_K_TOL:g})")
    if linearity is not None and linearity.rejects:
        reasons.append(f"the coupling is not linear in the model's terms: the cube of its fitted term lowers the "
                       f"held-out error by {100 * linearity.improvement:.2g} % (RESET; a saturating coupling?)")
    explains = not reasons
    return Diagnostics(names=names, ljung_box_p=ps, rho_g_recording=float(rho_g), rho_g_model=model_rho_g,
                       rho_k_recording=tuple(float(v) for v in rho_k),
                       rho_k_model=None if model_rho_k is None else tuple(float(v) for v in model_rho_k),
                       linearity=linearity, explains=explains, reasons=tuple(reasons))
