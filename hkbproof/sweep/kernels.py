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
import mmap

import numba
import numpy as np
import scipy.fft
import scipy.sparse as sp

from ..couplings import COUPLINGS
from ..errors import DIVERGENCE_BOUND, InputError
from ..model import PARAMETER_NAMES, Network

LANES = 64  # members per lane block: long enough to amortise loop set-up and alias checks, short
# enough that a block's states stay in the L1 cache (measured at N = 6: 64 > 128 > 32 > 16)
RESEED = 64  # steps between exact evaluations of sin(w t), cos(w t) for the entrainment
# the integer each coupling's kernel branch is selected by (the registry's kernel_code)
KIND_CODES = {kind: cls.kernel_code for kind, cls in COUPLINGS.items()}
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
        for name in PARAMETER_NAMES:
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
    """(kind, coef1, coef2) of a network's coupling as the kernels take them (the coupling
    class's `kernel_coefficients`)."""
    c1, c2 = network.coupling.kernel_coefficients()
    return network.coupling.kind, float(c1[0]), float(c2[0])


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
        **{p: np.stack([getattr(n, p) for n in networks], axis=-1) for p in PARAMETER_NAMES},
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


def _coupling_csr(adjacency: sp.csr_array, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR matrix the stage loops run over: the Laplacian L = diag(sum_j a_ij) - A with its
    diagonal for the linear couplings (so (L x)_i is one sum), A itself for HKB."""
    a = sp.csr_array(adjacency, dtype=float)
    if kind in ("fsc", "psc"):
        a = sp.csr_array(sp.diags_array(np.asarray(a.sum(axis=1)).ravel()) - a)
    a.sort_indices()
    return a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data.astype(float)


# Slots of a lane block's work array W (N + 1, NSLOT, LANES).  Every per-lane quantity of the
# block lives in this one array, at offsets the compiler knows: node i's values in row i, the
# block's per-lane values (the coupling sums, zeta, the coupling coefficients) in row N.  With
# separate arrays the compiler could not rule out overlaps and guarded the lane loops with
# run-time overlap checks (16 check blocks in the compiled kernel, 4 with one array); the
# time did not change measurably on the benchmark machine, but a stage takes 13 arguments
# where it took 26.
# node rows: the state y, the RK4 accumulator, the two stage inputs, f(y) at the step start,
# y and f at the start of a step that holds a sample, the node parameters, the coupling factors
YP, YV, AP, AV, S1P, S1V, S2P, S2V, FP, FV, Y0P, Y0V, F0P, F0V, AL, BE, GA, OM2, G0, G1, G2 = range(21)
NSLOT = 21
# the shared row: coupling sums, zeta at t, t + h/2, t + h, the coupling coefficients, the
# entrainment phasor (sin, cos of w t), its rotation by w h/2, the amplitude
SUM1, SUM2, Z0, ZM, Z1, C1, C2, SIN, COS, ROTC, ROTS, AMP = range(12)


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _laplacian_sums(W, i, xp, xv, indptr, indices, lw):
    """W[N, SUM1] = (L p)_i, W[N, SUM2] = (L v)_i for every lane, p, v the slots xp, xv (L with
    its diagonal, so no separate deg_i x_i term).  Four entries per pass: each pass loads and
    stores the sums once, and those loads and stores, not the flops, bound this loop."""
    r = W.shape[0] - 1
    e = indptr[i]
    end = indptr[i + 1]
    if e + 4 <= end:  # the first four entries set the sums: no zeroing pass
        j0, j1, j2, j3 = indices[e], indices[e + 1], indices[e + 2], indices[e + 3]
        w0, w1, w2, w3 = lw[e], lw[e + 1], lw[e + 2], lw[e + 3]
        for w in range(LANES):
            W[r, SUM1, w] = w0 * W[j0, xp, w] + w1 * W[j1, xp, w] + w2 * W[j2, xp, w] + w3 * W[j3, xp, w]
            W[r, SUM2, w] = w0 * W[j0, xv, w] + w1 * W[j1, xv, w] + w2 * W[j2, xv, w] + w3 * W[j3, xv, w]
        e += 4
    else:
        for w in range(LANES):
            W[r, SUM1, w] = 0.0
            W[r, SUM2, w] = 0.0
    while e + 4 <= end:
        j0, j1, j2, j3 = indices[e], indices[e + 1], indices[e + 2], indices[e + 3]
        w0, w1, w2, w3 = lw[e], lw[e + 1], lw[e + 2], lw[e + 3]
        for w in range(LANES):
            W[r, SUM1, w] += w0 * W[j0, xp, w] + w1 * W[j1, xp, w] + w2 * W[j2, xp, w] + w3 * W[j3, xp, w]
            W[r, SUM2, w] += w0 * W[j0, xv, w] + w1 * W[j1, xv, w] + w2 * W[j2, xv, w] + w3 * W[j3, xv, w]
        e += 4
    if e + 2 <= end:
        j0, j1 = indices[e], indices[e + 1]
        w0, w1 = lw[e], lw[e + 1]
        for w in range(LANES):
            W[r, SUM1, w] += w0 * W[j0, xp, w] + w1 * W[j1, xp, w]
            W[r, SUM2, w] += w0 * W[j0, xv, w] + w1 * W[j1, xv, w]
        e += 2
    if e < end:
        j0 = indices[e]
        w0 = lw[e]
        for w in range(LANES):
            W[r, SUM1, w] += w0 * W[j0, xp, w]
            W[r, SUM2, w] += w0 * W[j0, xv, w]


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _hkb_sums(W, i, xp, xv, indptr, indices, wts):
    """W[N, SUM2] = sum_j a_ij (c a + c b (p_i - p_j)^2)(v_i - v_j) for every lane
    (eq. gshkbc), two neighbours per pass."""
    r = W.shape[0] - 1
    e = indptr[i]
    end = indptr[i + 1]
    for w in range(LANES):
        W[r, SUM2, w] = 0.0
    while e + 2 <= end:
        j0, j1 = indices[e], indices[e + 1]
        w0, w1 = wts[e], wts[e + 1]
        for w in range(LANES):
            d0 = W[i, xp, w] - W[j0, xp, w]
            d1 = W[i, xp, w] - W[j1, xp, w]
            W[r, SUM2, w] += (w0 * (W[r, C1, w] + W[r, C2, w] * d0 * d0) * (W[i, xv, w] - W[j0, xv, w])
                              + w1 * (W[r, C1, w] + W[r, C2, w] * d1 * d1) * (W[i, xv, w] - W[j1, xv, w]))
        e += 2
    if e < end:
        j0 = indices[e]
        w0 = wts[e]
        for w in range(LANES):
            d0 = W[i, xp, w] - W[j0, xp, w]
            W[r, SUM2, w] += w0 * (W[r, C1, w] + W[r, C2, w] * d0 * d0) * (W[i, xv, w] - W[j0, xv, w])


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _stage(kind, mode, W, xp, xv, z, op, ov, h_acc, h_next, indptr, indices, wts):
    """One RK4 stage for a lane block, k = f(t, x) of eq. networkeq at the slots x = (xp, xv)
    with zeta in slot z of the shared row, fused with the update it feeds:  mode 0:
    A = Y + h_acc k, O = Y + h_next k;  mode 1: A += h_acc k, O = Y + h_next k;  mode 2:
    O = A + h_acc k (the new state);  mode 3: mode 0 and F = k kept (the slope at a step
    start, for the dense output).  Y, A, F are the slots YP/YV, AP/AV, FP/FV, O = (op, ov);
    O is never x, because the other nodes' coupling terms still read it.

    Every coupling enters as kp = v + g0 s1, kv = ... + g1 s1 + g2 s2 with per-node, per-lane
    factors g (see `_block_inputs`) and the sums s1 = (L p)_i, s2 = (L v)_i (FSC, PSC) or
    s2 = sum_j a_ij (c a + c b d1^2) d2 (HKB); s1 = s2 = 0 without coupling."""
    n = W.shape[0] - 1
    for i in range(n):
        if kind == 1 or kind == 2:
            _laplacian_sums(W, i, xp, xv, indptr, indices, wts)
        elif kind == 3:
            _hkb_sums(W, i, xp, xv, indptr, indices, wts)
        for w in range(LANES):  # mode is a constant where this is inlined: one branch is left
            p = W[i, xp, w]
            v = W[i, xv, w]
            s1 = W[n, SUM1, w]
            kp = v + W[i, G0, w] * s1
            kv = (-(W[i, AL, w] * p * p + W[i, BE, w] * v * v - W[i, GA, w]) * v - W[i, OM2, w] * p + W[n, z, w]
                  + W[i, G1, w] * s1 + W[i, G2, w] * W[n, SUM2, w])
            if mode == 1:
                W[i, AP, w] += h_acc * kp
                W[i, AV, w] += h_acc * kv
                W[i, op, w] = W[i, YP, w] + h_next * kp
                W[i, ov, w] = W[i, YV, w] + h_next * kv
            elif mode == 2:
                W[i, op, w] = W[i, AP, w] + h_acc * kp
                W[i, ov, w] = W[i, AV, w] + h_acc * kv
            else:
                W[i, AP, w] = W[i, YP, w] + h_acc * kp
                W[i, AV, w] = W[i, YV, w] + h_acc * kv
                W[i, op, w] = W[i, YP, w] + h_next * kp
                W[i, ov, w] = W[i, YV, w] + h_next * kv
                if mode == 3:
                    W[i, FP, w] = kp
                    W[i, FV, w] = kv


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _block_inputs(kind, alpha, beta, gamma, omega, x0, coef1, coef2, amp, freq, invn, b0, h2):
    """The work array W of one lane block (see NSLOT): its states, node parameters, coupling
    factors g (`_stage`), coupling coefficients and entrainment."""
    n = alpha.shape[0]
    W = np.zeros((n + 1, NSLOT, LANES))
    for i in range(n):
        for w in range(LANES):
            b = b0 + w
            W[i, YP, w] = x0[i, 0, b]
            W[i, YV, w] = x0[i, 1, b]
            W[i, AL, w] = alpha[i, b]
            W[i, BE, w] = beta[i, b]
            W[i, GA, w] = gamma[i, b]
            W[i, OM2, w] = omega[i, b] ** 2
            if kind == 1:  # FSC, eq. gsldc: -(c Gamma_1 / N_i) (L p)_i, -(c Gamma_2 / N_i) (L v)_i
                W[i, G0, w] = -coef1[b] * invn[i]
                W[i, G2, w] = -coef2[b] * invn[i]
            elif kind == 2:  # PSC, eq. gsipvc: -(1/N_i) (c1 (L p)_i + c2 (L v)_i) on v only
                W[i, G1, w] = -coef1[b] * invn[i]
                W[i, G2, w] = -coef2[b] * invn[i]
            elif kind == 3:  # HKB, eq. gshkbc: (1/N_i) sum_j a_ij (c a + c b d1^2) d2
                W[i, G2, w] = invn[i]
    for w in range(LANES):
        W[n, C1, w] = coef1[b0 + w]
        W[n, C2, w] = coef2[b0 + w]
        W[n, AMP, w] = amp[b0 + w]
        W[n, ROTC, w] = np.cos(freq[b0 + w] * h2)
        W[n, ROTS, w] = np.sin(freq[b0 + w] * h2)
    return W


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _check_and_park(W, ok, bad):
    """Flag lanes whose state left |x| < DIVERGENCE_BOUND (NaN and inf fail the test too)
    and park them at zero: NaN or inf would only slow the other lanes.  The test counts
    the passing states per lane without a branch, so that it vectorises."""
    n = W.shape[0] - 1
    for w in range(LANES):
        ok[w] = 0
    for i in range(n):
        for w in range(LANES):
            ok[w] += (abs(W[i, YP, w]) < DIVERGENCE_BOUND) & (abs(W[i, YV, w]) < DIVERGENCE_BOUND)
    for w in range(LANES):
        if ok[w] < n or bad[w]:
            bad[w] = True
            for i in range(n):
                W[i, YP, w] = 0.0
                W[i, YV, w] = 0.0


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _keep_step_start(W):
    """Y0 = Y, F0 = F: the step that holds a sample, for its dense output."""
    n = W.shape[0] - 1
    for i in range(n):
        for w in range(LANES):
            W[i, Y0P, w] = W[i, YP, w]
            W[i, Y0V, w] = W[i, YV, w]
            W[i, F0P, w] = W[i, FP, w]
            W[i, F0V, w] = W[i, FV, w]


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _emit(out, m, b0, theta, h, W, bad):
    """Sample m into out[m, :, :, b0:b0 + LANES] (contiguous across lanes): y_n itself when
    theta = 0, else the cubic Hermite interpolant at t_n + theta h through (y_n, f_n) = Y0, F0
    and (y_{n+1}, f_{n+1}) = Y, F (the RK4 dense output, error O(h^4)); NaN for flagged lanes.
    (Time innermost instead, as the metrics read the records, made every store land on
    another page: the integration took 0.5 s longer for the 2500 cells of the benchmark.)"""
    n = W.shape[0] - 1
    t2 = theta * theta
    t3 = t2 * theta
    h00 = 2 * t3 - 3 * t2 + 1
    h10 = (t3 - 2 * t2 + theta) * h
    h01 = 3 * t2 - 2 * t3
    h11 = (t3 - t2) * h
    for i in range(n):
        for w in range(LANES):
            if theta == 0.0:
                out[m, i, 0, b0 + w] = W[i, YP, w]
                out[m, i, 1, b0 + w] = W[i, YV, w]
            else:
                out[m, i, 0, b0 + w] = (h00 * W[i, Y0P, w] + h10 * W[i, F0P, w]
                                        + h01 * W[i, YP, w] + h11 * W[i, FP, w])
                out[m, i, 1, b0 + w] = (h00 * W[i, Y0V, w] + h10 * W[i, F0V, w]
                                        + h01 * W[i, YV, w] + h11 * W[i, FV, w])
    for w in range(LANES):
        if bad[w]:
            for i in range(n):
                out[m, i, 0, b0 + w] = np.nan
                out[m, i, 1, b0 + w] = np.nan


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _zeta_step(W):
    """zeta = A sin(w t) at t, t + h/2, t + h for every lane, by rotating (sin, cos) of w t
    by w h/2 (no sine in the stages)."""
    r = W.shape[0] - 1
    for w in range(LANES):
        s = W[r, SIN, w]
        co = W[r, COS, w]
        rc = W[r, ROTC, w]
        rs = W[r, ROTS, w]
        W[r, Z0, w] = W[r, AMP, w] * s
        sm = s * rc + co * rs
        cm = co * rc - s * rs
        W[r, ZM, w] = W[r, AMP, w] * sm
        s = sm * rc + cm * rs
        W[r, SIN, w] = s
        W[r, COS, w] = cm * rc - sm * rs
        W[r, Z1, w] = W[r, AMP, w] * s


@numba.njit(fastmath=_FM, cache=True, parallel=True)
def _integrate_lanes(kind, indptr, indices, wts, invn, alpha, beta, gamma, omega, x0,
                     coef1, coef2, amp, freq, dt, n_steps, sample_step, sample_theta, out, diverged):
    """RK4 over n_steps for every lane block (one block per thread at a time); sample m is
    taken at step sample_step[m] + sample_theta[m] (steps, theta in [0, 1))."""
    nb = alpha.shape[1]
    n_samples = sample_step.size
    h2, h3, h6 = dt / 2, dt / 3, dt / 6
    for blk in numba.prange(nb // LANES):
        b0 = blk * LANES
        W = _block_inputs(kind, alpha, beta, gamma, omega, x0, coef1, coef2, amp, freq, invn, b0, h2)
        r = W.shape[0] - 1
        bad = np.zeros(LANES, dtype=np.bool_)
        ok = np.zeros(LANES, dtype=np.int64)
        m = 0
        pending = False  # samples inside the previous step wait for f at its end
        for step in range(n_steps + 1):
            if step % RESEED == 0:  # exact (sin, cos) now and then: rounding cannot accumulate
                for w in range(LANES):
                    W[r, SIN, w] = np.sin(freq[b0 + w] * (step * dt))
                    W[r, COS, w] = np.cos(freq[b0 + w] * (step * dt))
            on_grid = m < n_samples and sample_step[m] == step and sample_theta[m] == 0.0
            if pending or on_grid:
                _check_and_park(W, ok, bad)
            _zeta_step(W)
            # stage inputs y -> s1 -> s2 -> s1 -> y, so no stage overwrites what it reads;
            # the first stage also keeps f(y) for the dense output
            _stage(kind, 3, W, YP, YV, Z0, S1P, S1V, h6, h2, indptr, indices, wts)
            while pending and m < n_samples and sample_step[m] == step - 1:
                _emit(out, m, b0, sample_theta[m], dt, W, bad)
                m += 1
            pending = False
            if m < n_samples and sample_step[m] == step and sample_theta[m] == 0.0:
                _emit(out, m, b0, 0.0, dt, W, bad)
                m += 1
            if step == n_steps:
                break
            if m < n_samples and sample_step[m] == step:  # a sample inside this step
                pending = True
                _keep_step_start(W)
            _stage(kind, 1, W, S1P, S1V, ZM, S2P, S2V, h3, h2, indptr, indices, wts)
            _stage(kind, 1, W, S2P, S2V, ZM, S1P, S1V, h3, dt, indptr, indices, wts)
            _stage(kind, 2, W, S1P, S1V, Z1, YP, YV, h6, 0.0, indptr, indices, wts)
        for w in range(LANES):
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


def sample_buffer(shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """An uninitialised array like np.empty, on ordinary pages of an anonymous mapping.

    np.empty asks the kernel for transparent huge pages on large arrays (MADV_HUGEPAGE).
    Where THP defrag is "madvise" (the common default), each first touch of such a page may
    compact memory on the spot: on this project's benchmark machine, first-touching a 500 MB
    np.empty took 3.4-3.8 s against 0.36 s on ordinary pages, and that dominated the sweep
    kernel's time.  The mapping is released when the last view of the array goes."""
    count = int(np.prod(shape))
    size = np.dtype(dtype).itemsize
    return np.frombuffer(mmap.mmap(-1, max(size * count, size)), dtype=dtype, count=count).reshape(shape)


def _pad(a: np.ndarray, nb: int) -> np.ndarray:
    """Pad the last axis to nb by repeating the last member (padding lanes are discarded)."""
    extra = nb - a.shape[-1]
    if extra == 0:
        return np.ascontiguousarray(a, dtype=float)
    return np.ascontiguousarray(np.concatenate([a, np.repeat(a[..., -1:], extra, axis=-1)], axis=-1), dtype=float)


def sample_grid(n_steps: int, sample_every: int) -> tuple[np.ndarray, np.ndarray]:
    """The output grid of `integrate_batch`: M = next_fast_len(n_steps / sample_every + 1)
    samples evenly over [0, T] (so the FFTs of the phase metrics have a 5-smooth length), as
    (step index, fraction of the step) pairs from exact integer arithmetic; M equals
    n_steps / sample_every + 1, and the samples fall on every sample_every-th step, when
    that count is already 5-smooth."""
    m = scipy.fft.next_fast_len(n_steps // sample_every + 1, real=True)
    pos = np.arange(m, dtype=np.int64) * n_steps  # sample k lies at step k n_steps / (m - 1)
    return pos // (m - 1), (pos % (m - 1)) / (m - 1)


def sample_shape(batch: Batch, *, T: float, dt: float = 0.01, sample_every: int = 5) -> tuple[int, int, int, int]:
    """The array `integrate_batch` writes its samples into: (M, N, 2, B'), M samples
    (`sample_grid`), B' = B rounded up to a multiple of LANES; time-major with the members
    contiguous, so that every sample is one vector store per node and component."""
    n_steps, _ = _steps(T, dt, sample_every)
    return int(sample_grid(n_steps, sample_every)[0].size), batch.N, 2, -(-batch.size // LANES) * LANES


def integrate_batch(batch: Batch, *, T: float, dt: float = 0.01, sample_every: int = 5,
                    buffer: np.ndarray | None = None) -> BatchTrajectory:
    """RK4 with step dt over [0, T] for every member, sampled on the grid of `sample_grid`:
    M evenly spaced samples, at least one every `sample_every` steps (default 5, 0.05 s at
    dt = 0.01, which keeps the phase metrics within 1e-3), M a 5-smooth count (T = 200,
    dt = 0.01: 4050 samples, one every 0.0494 s, where every fifth step would give 4001, a
    prime).  Samples between steps come from the cubic Hermite interpolant of the two step
    ends and their slopes (local error O(dt^4), below the scheme's own error).

    A member whose state leaves |x| < 1e6 (or becomes non-finite) is flagged in `diverged`
    and its samples are NaN from the first sample where that is seen.

    `buffer`: contiguous float64 memory of at least prod(`sample_shape`) elements to write
    the samples into, for callers that integrate batch after
    batch and drop each trajectory before the next (`spec.compute_chunk`): first touches of
    new memory cost more than the arithmetic on some machines (see `sample_buffer`).  The
    returned x is a view of it."""
    n_steps, _ = _steps(T, dt, sample_every)
    sample_step, sample_theta = sample_grid(n_steps, sample_every)
    b = batch.size
    nb = -(-b // LANES) * LANES
    indptr, indices, wts = _coupling_csr(batch.adjacency, batch.kind)
    invn = 1.0 / np.diff(sp.csr_array(batch.adjacency).indptr)
    shape = sample_shape(batch, T=T, dt=dt, sample_every=sample_every)
    count = int(np.prod(shape))
    if buffer is None:
        out = sample_buffer(shape)
    elif buffer.dtype != np.float64 or buffer.size < count or not buffer.flags.c_contiguous:
        raise ValueError(f"buffer: need a contiguous float64 array of at least {count} elements")
    else:
        out = buffer.reshape(-1)[:count].reshape(shape)
    diverged = np.zeros(nb, dtype=np.bool_)
    with numba.parallel_chunksize(1):  # blocks handed out one at a time: a busy core slows one thread only
        _integrate_lanes(KIND_CODES[batch.kind], indptr, indices, wts, invn,  # type: ignore[call-arg]
                         *(_pad(getattr(batch, p), nb) for p in (*PARAMETER_NAMES, "x0",
                                                                 "coef1", "coef2", "amplitude", "frequency")),
                         float(dt), n_steps, sample_step, sample_theta, out, diverged)
    t = np.linspace(0.0, n_steps * dt, sample_step.size)
    return BatchTrajectory(t=t, x=out[..., :b], diverged=diverged[:b])
