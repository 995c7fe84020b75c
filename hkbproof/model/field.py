"""The right-hand side of eq. networkeq compiled with numba, for the accurate integrator.

`network.vector_field` is the field as the model defines it (`node_field` and the coupling's
`add_to`, in numpy).  This module evaluates the same field node by node over the graph in CSR
form, reading the coupling through the contract the sweep kernels read it by (`kernel_code`,
`kernel_coefficients`), so a new coupling class is covered here once it has those.  It is
compiled without fast-math: every operation is an IEEE one, only their order differs from
numpy's (tests/test_model.py checks both fields against the paper's equations written out, on
every coupling, on a weighted irregular graph and with a drive).

Why: DOP853 calls the field 12 times a step, a million times in a `reproduce --quick`, on
networks of 2 to 7 nodes, where numpy's per-call overhead was the cost (7 us a call for the
field and 2 us for the integrator's watch on the state; 1 us compiled, the watch's largest
|x| included).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from hkbproof.model.graphs import csr_parts
from hkbproof.model.network import Entrainment, Network

# the columns of the per-node table: alpha, beta, gamma, omega^2, sum_j a_ij, 1 / N_i
_AL, _BE, _GA, _OM2, _DEG, _INVN = range(6)


@numba.njit(cache=True)
def _field(kind, y, z, nodes, indptr, indices, wts, c1, c2, out):  # pragma: no cover - compiled
    """out = f(t, y) on the flat state y (2N,) with zeta(t) = z; returns max |y_k| (NaN ignored,
    as the integrator's watch takes it).  kind: the coupling's kernel_code (0 none, 1 FSC,
    2 PSC, 3 HKB), (c1, c2) its kernel_coefficients."""
    peak = 0.0
    for k in range(y.size):
        a = abs(y[k])
        if a > peak:
            peak = a
    for i in range(nodes.shape[0]):
        p = y[2 * i]
        v = y[2 * i + 1]
        kp = v
        kv = -(nodes[i, _AL] * p * p + nodes[i, _BE] * v * v - nodes[i, _GA]) * v - nodes[i, _OM2] * p + z
        if kind == 3:  # sum_j a_ij (c a + c b d1^2) (v_i - v_j) / N_i
            s = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                d1 = p - y[2 * j]
                s += wts[e] * (c1 + c2 * d1 * d1) * (v - y[2 * j + 1])
            kv += nodes[i, _INVN] * s
        elif kind != 0:  # (L_N x)_i = (deg_i x_i - sum_j a_ij x_j) / N_i
            s1 = 0.0
            s2 = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                s1 += wts[e] * y[2 * j]
                s2 += wts[e] * y[2 * j + 1]
            lp = (nodes[i, _DEG] * p - s1) * nodes[i, _INVN]
            lv = (nodes[i, _DEG] * v - s2) * nodes[i, _INVN]
            if kind == 1:
                kp -= c1 * lp
                kv -= c2 * lv
            else:
                kv -= c1 * lp + c2 * lv
        out[2 * i] = kp
        out[2 * i + 1] = kv
    return peak


@dataclasses.dataclass(frozen=True, eq=False)
class CompiledField:
    """The field of one network: `field(t, y)` as solve_ivp calls it, `field.into(t, y, out)`
    writing into out and returning max |y| (for the integrator's watch)."""

    drive: Entrainment | None
    kind: int
    c1: float
    c2: float
    nodes: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    wts: np.ndarray

    def into(self, t: float, y: np.ndarray, out: np.ndarray) -> float:
        z = 0.0 if self.drive is None else float(self.drive.signal(t))
        return float(_field(self.kind, y, z, self.nodes, self.indptr, self.indices, self.wts, self.c1, self.c2, out))

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(y.size)
        self.into(t, y, out)
        return out


def compiled_field(network: Network) -> CompiledField:
    """The compiled right-hand side of eq. networkeq for `network` (flat state (2N,))."""
    indptr, indices, wts, deg, invn = csr_parts(network.adjacency)
    c1, c2 = network.coupling.kernel_coefficients()
    nodes = np.column_stack([network.alpha, network.beta, network.gamma, network.omega_squared, deg, invn])
    return CompiledField(drive=network.entrainment, kind=network.coupling.kernel_code, c1=float(c1[0]), c2=float(c2[0]),
                         nodes=np.ascontiguousarray(nodes, dtype=float), indptr=indptr, indices=indices, wts=wts)
