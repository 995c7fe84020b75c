"""Relative phase, coordination dynamics' first measure: for every pair of people and for each
person against the group's cluster phase, the mean relative phase, its spread and its mode.

For phases theta (M, N) and a pair (i, j), with Delta = theta_i - theta_j:

* the mean relative phase phibar_ij = arg <e^{j Delta}>_t, in degrees in (-180, 180]; its
  length R_ij = |<e^{j Delta}>_t| is rho_d (eq. r4), so rho_d alone cannot tell in-phase
  from anti-phase coordination and phibar_ij can;
* the circular standard deviation sqrt(-2 ln R_ij) (Mardia & Jupp 2000, eq. 2.3.11), in degrees;
* the mode: in-phase when |phibar| <= 30 degrees, anti-phase when |phibar| >= 150 degrees,
  otherwise neither; a pair with R < MODE_LEVEL has no mean to speak of and is neither too;
* the distribution of |Delta| (wrapped to [0, 180] degrees) in the customary 20-degree bins,
  as fractions of the samples.

Against the group, Delta = theta_k - q(t) with q the cluster phase (eq. r1's phi_k), whose mean
direction is the angle of rho_k.  Pair histograms are kept for up to PAIR_HISTOGRAMS_UP_TO
people (each pair costs a pass over the record), the pairs are listed (JSON, windows) for up to
PAIRS_UP_TO people; the means and spreads come from one matrix product for any N, and every
person's phase against the group is always kept.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

BIN_DEG = 20.0
EDGES_DEG = np.arange(0.0, 180.0 + BIN_DEG, BIN_DEG)  # 0, 20, ..., 180: 9 bins
MODE_WIDTH_DEG = 30.0
MODE_LEVEL = 0.5  # below this R (circular std above 67 degrees) there is no preferred relative phase
PAIR_HISTOGRAMS_UP_TO = 32
PAIRS_UP_TO = 100  # 4950 pairs; a larger group is reported against its cluster phase only
MODES = ("in-phase", "anti-phase", "neither")


def wrap_deg(angle_rad: np.ndarray) -> np.ndarray:
    """Radians to degrees in (-180, 180]."""
    deg = np.degrees(np.angle(np.exp(1j * np.asarray(angle_rad))))
    return np.where(deg <= -180.0, deg + 360.0, deg)


def circular_std_deg(r: np.ndarray) -> np.ndarray:
    """sqrt(-2 ln R) in degrees (infinite at R = 0)."""
    with np.errstate(divide="ignore"):
        return np.degrees(np.sqrt(np.maximum(-2.0 * np.log(np.clip(np.asarray(r, dtype=float), 0.0, 1.0)), 0.0)))


def mode(mean_deg: float, r: float) -> str:
    """in-phase, anti-phase or neither (see the module docstring)."""
    if r < MODE_LEVEL:
        return "neither"
    if abs(mean_deg) <= MODE_WIDTH_DEG:
        return "in-phase"
    return "anti-phase" if abs(mean_deg) >= 180.0 - MODE_WIDTH_DEG else "neither"


def histogram(delta: np.ndarray) -> np.ndarray:
    """Fractions of |delta| (wrapped, degrees) in the 20-degree bins from 0 to 180, along axis 0."""
    a = np.abs(wrap_deg(delta))
    idx = np.minimum((a // BIN_DEG).astype(int), EDGES_DEG.size - 2)
    counts = np.stack([(idx == b).sum(axis=0) for b in range(EDGES_DEG.size - 1)], axis=-1)
    return counts / a.shape[0]


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class RelativePhases:
    """Pairs: mean (N, N) degrees and R (N, N), histograms (N, N, 9) or None; the group: the
    same for each person against the cluster phase, (N,), (N,) and (N, 9)."""

    pair_mean_deg: np.ndarray
    pair_r: np.ndarray
    pair_histogram: np.ndarray | None
    group_mean_deg: np.ndarray
    group_r: np.ndarray
    group_histogram: np.ndarray

    def _entry(self, mean: float, r: float, hist: np.ndarray | None) -> dict[str, Any]:
        std = float(circular_std_deg(np.array(r)))
        return {"mean_deg": float(mean), "circular_std_deg": std if np.isfinite(std) else None,
                "R": float(r), "mode": mode(float(mean), float(r)),
                "histogram": None if hist is None else [float(v) for v in hist]}

    def pairs(self, names: tuple[str, ...]) -> list[dict[str, Any]]:
        """Every pair i < j, named as the file names the people: phibar_ij is theta_i - theta_j."""
        n = len(names) if self.pair_r.size else 0  # not computed above PAIRS_UP_TO people
        return [{"a": names[i], "b": names[j],
                 **self._entry(self.pair_mean_deg[i, j], self.pair_r[i, j],
                               None if self.pair_histogram is None else self.pair_histogram[i, j])}
                for i in range(n) for j in range(i + 1, n)]

    def group(self, names: tuple[str, ...]) -> list[dict[str, Any]]:
        """Each person against the cluster phase (theta_k - q)."""
        return [{"person": name, **self._entry(self.group_mean_deg[k], self.group_r[k], self.group_histogram[k])}
                for k, name in enumerate(names)]

    def to_dict(self, names: tuple[str, ...]) -> dict[str, Any]:
        """The JSON keys of `simulate` and `metrics`: pairs (None above PAIRS_UP_TO people),
        relative_to_group, and the bins."""
        return {"pairs": self.pairs(names) if len(names) <= PAIRS_UP_TO else None,
                "relative_to_group": self.group(names),
                "relative_phase_bins_deg": EDGES_DEG.tolist()}


def relative_phases(theta: np.ndarray) -> RelativePhases:
    """The relative phases of phases theta (M, N) in (-pi, pi]."""
    z = np.exp(1j * theta)
    m, n = theta.shape
    # <e^{j (theta_i - theta_j)}>, only where the pairs are reported: at 10^4 people the N x N complex
    # matrix alone is 1.6 GB, at 10^5 160 GB
    pair = (z.T @ z.conj()) / m if n <= PAIRS_UP_TO else np.empty((0, 0), dtype=complex)
    hist = None
    if n <= PAIR_HISTOGRAMS_UP_TO:
        hist = np.zeros((n, n, EDGES_DEG.size - 1))
        for i in range(n):
            hist[i] = histogram(theta[:, [i]] - theta)  # (N, 9): person i against each j
    q = np.angle(z.mean(axis=1))
    phi = theta - q[:, None]
    group = np.exp(1j * phi).mean(axis=0)
    return RelativePhases(pair_mean_deg=wrap_deg(np.angle(pair)), pair_r=np.abs(pair), pair_histogram=hist,
                          group_mean_deg=wrap_deg(np.angle(group)), group_r=np.abs(group),
                          group_histogram=histogram(phi))


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Windows:
    """The metrics of consecutive windows of `width` samples (the last partial one dropped):
    rho_g (W,) (eq. r2, mean relative phases within the window, averaged over it), rho_k (W, N),
    and the mean relative phase of each pair, phi (W, N, N) in degrees (None above PAIRS_UP_TO
    people)."""

    start: np.ndarray  # first sample of each window, counted from the first analysed sample
    width: int
    rho_g: np.ndarray
    rho_k: np.ndarray
    phi_deg: np.ndarray | None

    def csv_text(self, names: tuple[str, ...], t0: float, dt: float) -> str:
        """Tidy CSV, one row per window and quantity: window_start, window_end (s), quantity
        (rho_g, rho_k or phi), a, b (the people it concerns; empty where none), value."""
        lines = ["window_start,window_end,quantity,a,b,value"]
        n = len(names)
        for w, s in enumerate(self.start):
            span = f"{t0 + s * dt:.6g},{t0 + (s + self.width) * dt:.6g}"
            lines.append(f"{span},rho_g,,,{self.rho_g[w]:.6g}")
            lines += [f"{span},rho_k,{names[k]},,{self.rho_k[w, k]:.6g}" for k in range(n)]
            if self.phi_deg is not None:
                lines += [f"{span},phi,{names[i]},{names[j]},{self.phi_deg[w, i, j]:.6g}"
                          for i in range(n) for j in range(i + 1, n)]
        return "\n".join(lines) + "\n"

