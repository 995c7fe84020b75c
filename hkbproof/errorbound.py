"""An explicit asymptotic synchronization error from contraction (beyond the paper, which
gives none).

With averaged parameters the node trajectories are not solutions of the virtual system:
node i obeys  x_i' = F(x_i, t) + d_i(x_i)  where F is the virtual system (its coupling term
-c_hat N z + c_hat sum_j x_j(t) is the same input for every node on the complete graph) and

    d_i(z) = f_i(z) - f~(z) = [0, -((a_i - a~) z1^2 + (b_i - b~) z2^2 - (g_i - g~)) z2 - (w_i^2 - w~^2) z1]

(note w~^2 = (mean w)^2, not the mean of w^2).  If F is contracting with rate k in a norm |.|
on the convex box that contains all node trajectories and |d_i| <= D_i there, the standard
perturbed-contraction argument gives  d/dt |x_i - x_j| <= -k |x_i - x_j| + D_i + D_j,  so

    limsup |x_i - x_j| <= (D_i + D_j) / k,
    limsup |x_i - x_bar| <= (1/N) sum_{j != i} (D_i + D_j) / k =: E_i,
    limsup eta <= C sqrt(sum_i E_i^2)       (eta of eq. gbseqdef, Euclidean)

where C is the norm-equivalence constant |v|_2 <= C |v|: C = sqrt(1 + 1/r^2) for
|v| = max(r |v1|, |v2|), C = 1/sqrt(lambda_min(P)) for |v| = sqrt(v^T P v).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .norms import Box, Norm, _imul, _isq

PARAMS = ("alpha", "beta", "gamma", "omega")


def mismatch_bounds(node_params: dict[str, np.ndarray], box: Box, n: int = 200) -> np.ndarray:
    """D_i >= sup over the box of |d_i2(z)|, sound (interval arithmetic on n x n cells of the
    half box z2 >= 0; d_i(-z) = -d_i(z))."""
    avg = {p: float(np.mean(node_params[p])) for p in PARAMS}
    e1 = np.linspace(-box.z1_max, box.z1_max, n + 1)
    e2 = np.linspace(0.0, box.z2_max, n + 1)
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    l1, h1 = e1[a.ravel()], e1[a.ravel() + 1]
    l2, h2 = e2[b.ravel()], e2[b.ravel() + 1]
    q = _isq(l1, h1)
    w = _isq(l2, h2)
    t1 = _imul(*q, l2, h2)  # z1^2 z2
    t2 = _imul(*w, l2, h2)  # z2^3
    out = []
    for i in range(len(node_params["alpha"])):
        da = float(node_params["alpha"][i]) - avg["alpha"]
        db = float(node_params["beta"][i]) - avg["beta"]
        dg = float(node_params["gamma"][i]) - avg["gamma"]
        dw = float(node_params["omega"][i]) ** 2 - avg["omega"] ** 2
        lo = np.zeros_like(l1)
        hi = np.zeros_like(l1)
        for coef, (tl, th) in ((-da, t1), (-db, t2), (dg, (l2, h2)), (-dw, (l1, h1))):
            lo += np.minimum(coef * tl, coef * th)
            hi += np.maximum(coef * tl, coef * th)
        out.append(float(np.max(np.maximum(np.abs(lo), np.abs(hi)))))
    return np.array(out)


def norm_constants(norm: Norm, weight: Any) -> tuple[float, float]:
    """(|e2| in the norm, C with |v|_2 <= C |v|): d_i only has a second component."""
    if norm == "inf-diag":
        r = float(weight)
        return 1.0, float(np.sqrt(1.0 + 1.0 / r**2))
    P = np.asarray(weight, dtype=float)
    return float(np.sqrt(P[1, 1])), float(1.0 / np.sqrt(np.linalg.eigvalsh(P)[0]))


@dataclasses.dataclass(frozen=True, kw_only=True)
class ErrorBound:
    """The asymptotic bounds of one certificate (norm, weight, verified rate k)."""

    norm: Norm
    rate: float
    D: tuple[float, ...]  # sup_box |d_i| in the certificate's norm
    pair_bound_max: float  # max_{i,j} (D_i + D_j) / k, in the norm
    euclid_constant: float
    eta_bound: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self) | {"D": list(self.D)}


def error_bound(norm: Norm, weight: Any, rate: float, node_params: dict[str, np.ndarray],
                box: Box) -> ErrorBound:
    """The bounds of the module docstring for a verified rate k > 0."""
    if not rate > 0:
        raise ValueError(f"rate: the error bound needs a positive contraction rate, got {rate}")
    e2, C = norm_constants(norm, weight)
    D = e2 * mismatch_bounds(node_params, box)
    n = D.size
    total = D.sum()
    pair = float(np.max(D[:, None] + D[None, :] - 2 * np.diag(D)) / rate) if n > 1 else 0.0
    E = ((n - 2) * D + total) / (n * rate)
    return ErrorBound(norm=norm, rate=rate, D=tuple(float(x) for x in D), pair_bound_max=pair,
                      euclid_constant=C, eta_bound=float(C * np.sqrt(np.sum(E**2))))
