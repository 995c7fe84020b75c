"""The batched fixed-step integrator used by sweeps: many networks on one graph at once.

Each member of a batch is the network of eq. networkeq, node dynamics eq. hkbInternalDynamics
plus the entrainment zeta(t) = A sin(w t) of eq. hkbExtSig, with one of the couplings

* FSC, eq. gsldc:  u_i = -(c/N_i) sum_j a_ij Gamma (x_i - x_j)
* PSC, eq. gsipvc: u_i2 = -(1/N_i) sum_j a_ij (c1 (x_i1 - x_j1) + c2 (x_i2 - x_j2))
* HKB, eq. gshkbc: u_i2 = (c/N_i) sum_j a_ij (a + b (x_i1 - x_j1)^2)(x_i2 - x_j2)

integrated by the classical RK4 scheme with a fixed step.  All members share the graph
(in CSR form, so sparse graphs cost O(edges)); node parameters, coupling strengths and the
entrainment may differ per member.  The batch is the innermost, contiguous dimension:
members are processed in lanes of LANES, each lane block on its own thread, so the loop over
lanes has a compile-time trip count and vectorises.  A member's arithmetic never depends on
which lane block it lands in (blocks are padded to full width), so results are identical
whatever the batch size or chunking.  Output is decimated on the fly (one sample every
`sample_every` steps) so memory stays bounded.

`kernels_large.integrate_large` is the same scheme node by node, for one network with many
nodes.
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import scipy.sparse as sp

from .couplings import FullState, HKBCoupling, NoCoupling, PartialState
from .errors import InputError
from .model import Network

LANES = 128  # members per lane block: long loops amortise set-up and alias checks (measured: 128 > 64 > 32)
DIVERGENCE_BOUND = 1e6  # the bound simulate.simulate uses
KIND_CODES = {"nc": 0, "fsc": 1, "psc": 2, "hkb": 3}
# fastmath without nnan/ninf: the divergence test must still see NaN and inf
_FM = {"nsz", "arcp", "contract", "afn", "reassoc"}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Batch:
    """Inputs of B members on one graph.  Node parameters are (N, B), x0 is (N, 2, B);
    `coef1`, `coef2` are (B,): FSC c*Gamma_1, c*Gamma_2; PSC c1, c2; HKB c*a, c*b; NC unused.
    `amplitude`, `frequency` (B,) give zeta = A sin(w t) (A = 0: no entrainment)."""

    adjacency: sp.csr_array
    kind: str
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    x0: np.ndarray
    coef1: np.ndarray
    coef2: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in KIND_CODES:
            raise InputError(f"coupling kind: unknown {self.kind!r}")
        n, b = self.alpha.shape
        for name in ("alpha", "beta", "gamma", "omega"):
            if getattr(self, name).shape != (n, b):
                raise ValueError(f"Batch.{name}: expected shape {(n, b)}")
        if self.x0.shape != (n, 2, b):
            raise ValueError(f"Batch.x0: expected shape {(n, 2, b)}, got {self.x0.shape}")
        for name in ("coef1", "coef2", "amplitude", "frequency"):
            if getattr(self, name).shape != (b,):
                raise ValueError(f"Batch.{name}: expected shape {(b,)}")

    @property
    def size(self) -> int:
        return int(self.alpha.shape[1])

    @property
    def N(self) -> int:
        return int(self.alpha.shape[0])


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class BatchTrajectory:
    """t (M,) decimated; x (M, N, 2, B); diverged (B,) True where a state left the bound
    (those members' samples from then on are NaN)."""

    t: np.ndarray
    x: np.ndarray
    diverged: np.ndarray


def coefficients(network: Network) -> tuple[str, float, float]:
    """(kind, coef1, coef2) of a network's coupling as the kernels take them."""
    cp = network.coupling
    if isinstance(cp, NoCoupling):
        return "nc", 0.0, 0.0
    if isinstance(cp, FullState):
        return "fsc", cp.c * cp.Gamma[0], cp.c * cp.Gamma[1]
    if isinstance(cp, PartialState):
        return "psc", cp.c1, cp.c2
    if isinstance(cp, HKBCoupling):
        return "hkb", cp.c * cp.a, cp.c * cp.b
    raise TypeError(f"unknown coupling {cp!r}")  # pragma: no cover


def batch_from_networks(networks: list[Network]) -> Batch:
    """Stack networks that share a graph and a coupling kind into one Batch."""
    first = networks[0]
    adj = sp.csr_array(first.adjacency)
    coefs = [coefficients(n) for n in networks]
    if len({k for k, _, _ in coefs}) != 1:
        raise InputError("a batch needs one coupling kind for all members")
    ents = [n.entrainment for n in networks]
    return Batch(
        adjacency=adj, kind=coefs[0][0],
        **{p: np.stack([getattr(n, p) for n in networks], axis=-1) for p in ("alpha", "beta", "gamma", "omega")},
        x0=np.stack([n.x0 for n in networks], axis=-1),
        coef1=np.array([c[1] for c in coefs]), coef2=np.array([c[2] for c in coefs]),
        amplitude=np.array([0.0 if e is None else e.amplitude for e in ents]),
        frequency=np.array([1.0 if e is None else e.frequency for e in ents]),
    )


def _csr_parts(adjacency: sp.csr_array) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """indptr, indices, weights, weighted degree sum_j a_ij, and 1/N_i (N_i = neighbour count)."""
    a = sp.csr_array(adjacency, dtype=float)
    a.sort_indices()
    counts = np.diff(a.indptr)
    return (a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data.astype(float),
            np.asarray(a.sum(axis=1)).ravel(), 1.0 / counts)


@numba.njit(fastmath=_FM, cache=True)
def _neighbour_sums(i, yp, yv, indptr, indices, wts, acc1, acc2, hkb, c1, c2):
    """acc1 = sum_j a_ij p_j, acc2 = sum_j a_ij v_j (linear couplings) or
    acc2 = sum_j a_ij (c a + c b d1^2) d2 (HKB, eq. gshkbc), for every lane.

    Neighbours go four at a time so that each lane's accumulator is loaded and stored once
    per four terms (stores, not flops, bound this loop)."""
    lanes = yp.shape[1]
    e = indptr[i]
    end = indptr[i + 1]
    if hkb:
        for w in range(lanes):
            acc1[w] = 0.0
            acc2[w] = 0.0
        while e + 2 <= end:
            j0, j1 = indices[e], indices[e + 1]
            a0, a1 = wts[e], wts[e + 1]
            for w in range(lanes):
                d0 = yp[i, w] - yp[j0, w]
                d1 = yp[i, w] - yp[j1, w]
                acc2[w] += (a0 * (c1[w] + c2[w] * d0 * d0) * (yv[i, w] - yv[j0, w])
                            + a1 * (c1[w] + c2[w] * d1 * d1) * (yv[i, w] - yv[j1, w]))
            e += 2
        while e < end:
            j0 = indices[e]
            a0 = wts[e]
            for w in range(lanes):
                d0 = yp[i, w] - yp[j0, w]
                acc2[w] += a0 * (c1[w] + c2[w] * d0 * d0) * (yv[i, w] - yv[j0, w])
            e += 1
        return
    if e + 4 <= end:  # the first four neighbours set the sums: one pass less over acc
        j0, j1, j2, j3 = indices[e], indices[e + 1], indices[e + 2], indices[e + 3]
        a0, a1, a2, a3 = wts[e], wts[e + 1], wts[e + 2], wts[e + 3]
        for w in range(lanes):
            acc1[w] = a0 * yp[j0, w] + a1 * yp[j1, w] + a2 * yp[j2, w] + a3 * yp[j3, w]
            acc2[w] = a0 * yv[j0, w] + a1 * yv[j1, w] + a2 * yv[j2, w] + a3 * yv[j3, w]
        e += 4
    else:
        for w in range(lanes):
            acc1[w] = 0.0
            acc2[w] = 0.0
    while e + 4 <= end:
        j0, j1, j2, j3 = indices[e], indices[e + 1], indices[e + 2], indices[e + 3]
        a0, a1, a2, a3 = wts[e], wts[e + 1], wts[e + 2], wts[e + 3]
        for w in range(lanes):
            acc1[w] += a0 * yp[j0, w] + a1 * yp[j1, w] + a2 * yp[j2, w] + a3 * yp[j3, w]
            acc2[w] += a0 * yv[j0, w] + a1 * yv[j1, w] + a2 * yv[j2, w] + a3 * yv[j3, w]
        e += 4
    while e < end:
        j0 = indices[e]
        a0 = wts[e]
        for w in range(lanes):
            acc1[w] += a0 * yp[j0, w]
            acc2[w] += a0 * yv[j0, w]
        e += 1


@numba.njit(fastmath=_FM, cache=True)
def _stage(kind, mode, ip, iv, z, al, be, ga, om2, c1, c2, indptr, indices, wts, deg, invn, acc1, acc2,
           yp, yv, ap, av, op, ov, h_acc, h_next):
    """One RK4 stage for a lane block, fused with the update it feeds: k = f(t, input) then
    mode 0: ap = y + h_acc k, out = y + h_next k;  mode 1: ap += h_acc k, out = y + h_next k;
    mode 2: out = ap + h_acc k (the new state).  `out` never aliases the input, because the
    other nodes' coupling terms still read it."""
    n, lanes = ip.shape
    for i in range(n):
        if kind == 0:
            for w in range(lanes):
                acc1[w] = 0.0
                acc2[w] = 0.0
        else:
            _neighbour_sums(i, ip, iv, indptr, indices, wts, acc1, acc2, kind == 3, c1, c2)
            di = deg[i]
            ni = invn[i]
            if kind == 1:  # FSC, eq. gsldc: u = -(c/N_i) Gamma (deg_i x_i - sum_j a_ij x_j)
                for w in range(lanes):
                    acc1[w] = -c1[w] * ni * (di * ip[i, w] - acc1[w])
                    acc2[w] = -c2[w] * ni * (di * iv[i, w] - acc2[w])
            elif kind == 2:  # PSC, eq. gsipvc
                for w in range(lanes):
                    acc2[w] = -ni * (c1[w] * (di * ip[i, w] - acc1[w]) + c2[w] * (di * iv[i, w] - acc2[w]))
                    acc1[w] = 0.0
            else:  # HKB, eq. gshkbc
                for w in range(lanes):
                    acc2[w] = ni * acc2[w]
                    acc1[w] = 0.0
        if mode == 0:
            for w in range(lanes):
                p = ip[i, w]
                v = iv[i, w]
                kp = v + acc1[w]
                kv = -(al[i, w] * p * p + be[i, w] * v * v - ga[i, w]) * v - om2[i, w] * p + z[w] + acc2[w]
                ap[i, w] = yp[i, w] + h_acc * kp
                av[i, w] = yv[i, w] + h_acc * kv
                op[i, w] = yp[i, w] + h_next * kp
                ov[i, w] = yv[i, w] + h_next * kv
        elif mode == 1:
            for w in range(lanes):
                p = ip[i, w]
                v = iv[i, w]
                kp = v + acc1[w]
                kv = -(al[i, w] * p * p + be[i, w] * v * v - ga[i, w]) * v - om2[i, w] * p + z[w] + acc2[w]
                ap[i, w] += h_acc * kp
                av[i, w] += h_acc * kv
                op[i, w] = yp[i, w] + h_next * kp
                ov[i, w] = yv[i, w] + h_next * kv
        else:
            for w in range(lanes):
                p = ip[i, w]
                v = iv[i, w]
                kp = v + acc1[w]
                kv = -(al[i, w] * p * p + be[i, w] * v * v - ga[i, w]) * v - om2[i, w] * p + z[w] + acc2[w]
                op[i, w] = ap[i, w] + h_acc * kp
                ov[i, w] = av[i, w] + h_acc * kv


@numba.njit(fastmath=_FM, cache=True, parallel=True)
def _integrate_lanes(kind, indptr, indices, wts, deg, invn, alpha, beta, gamma, omega, x0,
                     coef1, coef2, amp, freq, dt, n_steps, every, lanes, out, diverged):
    n, nb = alpha.shape
    n_blocks = nb // lanes
    h2, h3, h6 = dt / 2, dt / 3, dt / 6
    for blk in numba.prange(n_blocks):
        b0 = blk * lanes
        al = np.ascontiguousarray(alpha[:, b0:b0 + lanes])
        be = np.ascontiguousarray(beta[:, b0:b0 + lanes])
        ga = np.ascontiguousarray(gamma[:, b0:b0 + lanes])
        om2 = np.ascontiguousarray(omega[:, b0:b0 + lanes]) ** 2
        c1 = coef1[b0:b0 + lanes].copy()
        c2 = coef2[b0:b0 + lanes].copy()
        yp = np.ascontiguousarray(x0[:, 0, b0:b0 + lanes])
        yv = np.ascontiguousarray(x0[:, 1, b0:b0 + lanes])
        ap = np.empty((n, lanes))
        av = np.empty((n, lanes))
        sp1 = np.empty((n, lanes))
        sv1 = np.empty((n, lanes))
        sp2 = np.empty((n, lanes))
        sv2 = np.empty((n, lanes))
        acc1 = np.empty(lanes)
        acc2 = np.empty(lanes)
        # zeta at t, t + h/2, t + h by rotating (sin, cos) of w t by w h/2; re-seeded exactly
        # at every output sample so rounding cannot accumulate over the run
        s, co = np.empty(lanes), np.empty(lanes)
        rc, rs = np.empty(lanes), np.empty(lanes)
        z0, zm, z1 = np.empty(lanes), np.empty(lanes), np.empty(lanes)
        bad = np.zeros(lanes, dtype=np.bool_)
        for w in range(lanes):
            rc[w] = np.cos(freq[b0 + w] * h2)
            rs[w] = np.sin(freq[b0 + w] * h2)
        for step in range(n_steps + 1):
            if step % every == 0:
                m = step // every
                for w in range(lanes):
                    s[w] = np.sin(freq[b0 + w] * (step * dt))
                    co[w] = np.cos(freq[b0 + w] * (step * dt))
                for i in range(n):
                    for w in range(lanes):
                        if not (abs(yp[i, w]) < DIVERGENCE_BOUND and abs(yv[i, w]) < DIVERGENCE_BOUND):
                            bad[w] = True
                for w in range(lanes):
                    if bad[w]:
                        for i in range(n):
                            yp[i, w] = 0.0  # park the lane: NaN/inf would only slow the others
                            yv[i, w] = 0.0
                    for i in range(n):
                        out[b0 + w, i, 0, m] = np.nan if bad[w] else yp[i, w]
                        out[b0 + w, i, 1, m] = np.nan if bad[w] else yv[i, w]
            if step == n_steps:
                break
            for w in range(lanes):
                z0[w] = amp[b0 + w] * s[w]
                sm = s[w] * rc[w] + co[w] * rs[w]
                cm = co[w] * rc[w] - s[w] * rs[w]
                zm[w] = amp[b0 + w] * sm
                s[w] = sm * rc[w] + cm * rs[w]
                co[w] = cm * rc[w] - sm * rs[w]
                z1[w] = amp[b0 + w] * s[w]
            # stage inputs y -> s1 -> s2 -> s1 -> y, so no stage overwrites what it reads
            _stage(kind, 0, yp, yv, z0, al, be, ga, om2, c1, c2, indptr, indices, wts, deg, invn, acc1, acc2,
                   yp, yv, ap, av, sp1, sv1, h6, h2)
            _stage(kind, 1, sp1, sv1, zm, al, be, ga, om2, c1, c2, indptr, indices, wts, deg, invn, acc1, acc2,
                   yp, yv, ap, av, sp2, sv2, h3, h2)
            _stage(kind, 1, sp2, sv2, zm, al, be, ga, om2, c1, c2, indptr, indices, wts, deg, invn, acc1, acc2,
                   yp, yv, ap, av, sp1, sv1, h3, dt)
            _stage(kind, 2, sp1, sv1, z1, al, be, ga, om2, c1, c2, indptr, indices, wts, deg, invn, acc1, acc2,
                   ap, av, ap, av, yp, yv, h6, 0.0)
        for w in range(lanes):
            diverged[b0 + w] = bad[w]


def _steps(T: float, dt: float, sample_every: int) -> tuple[int, int]:
    if not (np.isfinite(T) and T > 0):
        raise InputError(f"T: must be a positive finite duration, got {T}")
    if not (np.isfinite(dt) and 0 < dt <= T / 10):
        raise InputError(f"dt: must be positive and at most T/10, got {dt}")
    n_steps = round(T / dt)
    if not (isinstance(sample_every, int) and sample_every >= 1 and n_steps % sample_every == 0):
        raise InputError(f"sample_every: must be a positive integer dividing T/dt = {n_steps}, got {sample_every}")
    return n_steps, n_steps // sample_every + 1


def _pad(a: np.ndarray, nb: int) -> np.ndarray:
    """Pad the last axis to nb by repeating the last member (padding lanes are discarded)."""
    extra = nb - a.shape[-1]
    if extra == 0:
        return np.ascontiguousarray(a, dtype=float)
    return np.ascontiguousarray(np.concatenate([a, np.repeat(a[..., -1:], extra, axis=-1)], axis=-1), dtype=float)


def integrate_batch(batch: Batch, *, T: float, dt: float = 0.01, sample_every: int = 5) -> BatchTrajectory:
    """RK4 with step dt over [0, T] for every member; a sample every `sample_every` steps
    (default 5: 0.05 s at dt = 0.01, which keeps the phase metrics within 1e-3).

    A member whose state leaves |x| < 1e6 (or becomes non-finite) is flagged in `diverged`
    and its samples are NaN from the first sample where that is seen."""
    n_steps, n_samples = _steps(T, dt, sample_every)
    b = batch.size
    nb = -(-b // LANES) * LANES
    indptr, indices, wts, deg, invn = _csr_parts(batch.adjacency)
    # stored member-major with time contiguous (what the FFT of the metrics wants),
    # exposed as the (M, N, 2, B) view every caller reads
    out = np.empty((nb, batch.N, 2, n_samples))
    diverged = np.zeros(nb, dtype=np.bool_)
    _integrate_lanes(KIND_CODES[batch.kind], indptr, indices, wts, deg, invn,
                     *(_pad(getattr(batch, p), nb) for p in ("alpha", "beta", "gamma", "omega", "x0",
                                                             "coef1", "coef2", "amplitude", "frequency")),
                     float(dt), n_steps, sample_every, LANES, out, diverged)
    return BatchTrajectory(t=np.arange(n_samples) * (dt * sample_every), x=out[:b].transpose(3, 1, 2, 0),
                           diverged=diverged[:b])
