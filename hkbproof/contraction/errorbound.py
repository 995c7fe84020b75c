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

from hkbproof.contraction.norms import Norm
from hkbproof.model.network import PARAMETER_NAMES, Box
from hkbproof.verified.intervals import Cells, arb, half_box_cells, upper


def mismatch_bounds(node_params: dict[str, np.ndarray], box: Box, n: int = 48) -> np.ndarray:
    """D_i >= sup over the box of |d_i2(z)|, proven: d_i2 evaluated in arb on every cell of an
    n x n cover of the half box z2 >= 0 (d_i(-z) = -d_i(z)), rounded up."""
    avg = {p: float(np.mean(node_params[p])) for p in PARAMETER_NAMES}
    cells: Cells = half_box_cells(box, n)
    z = [cells.balls(k) for k in range(len(cells))]
    feats = [(b1 * b1 * b2, b2 * b2 * b2, b2, b1) for b1, b2 in z]  # z1^2 z2, z2^3, z2, z1
    out = []
    for i in range(len(node_params["alpha"])):
        coef = [-(arb(float(node_params["alpha"][i])) - arb(avg["alpha"])),
                -(arb(float(node_params["beta"][i])) - arb(avg["beta"])),
                arb(float(node_params["gamma"][i])) - arb(avg["gamma"]),
                -(arb(float(node_params["omega"][i])) ** 2 - arb(avg["omega"]) ** 2)]
        out.append(max(upper(abs(sum((c * f for c, f in zip(coef, fs, strict=True)), arb(0)))) for fs in feats))
    return np.array(out)


def norm_constants(norm: Norm, weight: Any) -> tuple[float, float]:
    """(|e2| in the norm, C with |v|_2 <= C |v|): d_i only has a second component.  Both are
    computed in arb and rounded up (C = 1 / sqrt(lambda_min(P)) from the 2 x 2 closed form: a
    float eigvalsh has relative error about u cond P)."""
    if norm == "inf-diag":
        r = arb(float(weight))
        return 1.0, upper((1 + 1 / (r * r)).sqrt())
    P = np.asarray(weight, dtype=float)
    p11, p12, p22 = arb(float(P[0, 0])), arb(float((P[0, 1] + P[1, 0]) / 2)), arb(float(P[1, 1]))
    lam_min = (p11 + p22 - ((p11 - p22) ** 2 + 4 * p12 * p12).sqrt()) / 2
    return upper(p22.sqrt()), upper(1 / lam_min.sqrt())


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
    # a handful of float operations on proven inputs: 1e-9 covers their rounding (and that of C)
    return ErrorBound(norm=norm, rate=rate, D=tuple(float(x) for x in D), pair_bound_max=pair * (1 + 1e-9),
                      euclid_constant=C, eta_bound=float(C * np.sqrt(np.sum(E**2))) * (1 + 1e-9))
