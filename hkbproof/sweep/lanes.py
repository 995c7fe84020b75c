"""The numba core of `kernels.integrate_batch`: RK4 for one lane block of LANES members at a
time, all members on one graph, the members in the innermost, vectorised loop.

`_integrate_lanes` runs a range of blocks; `Threaded` hands the blocks out to a thread pool
(for this kernel and for the `unrolled` ones).  A block's state lives in one
work array W (see the slots below), its stages are fused with the RK4 updates they feed
(`_stage`), the entrainment sine is rotated rather than evaluated (`_zeta_step`), diverging
members are parked (`_check_and_park`) and every sample_every-th step is written out
(`_emit`).  The couplings enter through per-node factors and two sums
(`_laplacian_sums` for FSC and PSC, `_hkb_sums` for HKB); see `_stage`.
"""

from __future__ import annotations

import concurrent.futures
from typing import Any

import numba
import numpy as np

from hkbproof.errors import DIVERGENCE_BOUND

LANES = 64  # members per lane block.  Measured at N = 6: in the first round 64 > 128 > 32 > 16;
# in the second 128 and 256 came out faster (256 by 20-30 %), but every batch is padded to a
# multiple of LANES, so a sweep of 50 cells would do the work of 256
RESEED = 64  # steps between exact evaluations of sin(w t), cos(w t) for the entrainment
STAGE = 8  # samples of a lane block staged before they go to its records (a 64-byte line when M % 8 == 0)
# fastmath without nnan/ninf: the divergence test must still see NaN and inf
_FM = {"nsz", "arcp", "contract", "afn", "reassoc"}

# Slots of a lane block's work array W (N + 1, NSLOT, LANES).  Every per-lane quantity of the
# block lives in this one array, at offsets the compiler knows: node i's values in row i, the
# block's per-lane values (the coupling sums, zeta, the coupling coefficients) in row N.  With
# separate arrays the compiler could not rule out overlaps and guarded the lane loops with
# run-time overlap checks (16 check blocks in the compiled kernel, 4 with one array); the
# time did not change measurably on the benchmark machine, but a stage takes 13 arguments
# where it took 26.
# node rows: the state y, the RK4 accumulator, the two stage inputs, the node parameters, the
# coupling factors
YP, YV, AP, AV, S1P, S1V, S2P, S2V, AL, BE, GA, OM2, G0, G1, G2 = range(15)
NSLOT = 15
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
    O = A + h_acc k (the new state).  Y, A are the slots YP/YV, AP/AV, O = (op, ov);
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
def _emit(out, m, b0, W, bad, staged):
    """Sample m, the state y, into the records out[b0:b0 + LANES, :, :, m] (record-major: each
    member's node and component a row of samples, as the metrics read them; NaN for flagged
    lanes).  Staged STAGE samples at a time in `staged` (LANES, 2N, STAGE), then written out
    a cache line per record (`_flush`): stored into the records one sample at a time, every
    store of the kernel landed on another page and the integration took 0.5 s longer for the
    2500 cells of the benchmark."""
    n = W.shape[0] - 1
    s = m % STAGE
    for i in range(n):
        for w in range(LANES):
            staged[w, 2 * i, s] = np.nan if bad[w] else W[i, YP, w]
            staged[w, 2 * i + 1, s] = np.nan if bad[w] else W[i, YV, w]
    if s == STAGE - 1 or m == out.shape[3] - 1:
        _flush(out, m, b0, staged)


@numba.njit(fastmath=_FM, cache=True, inline="always")
def _flush(out, m, b0, staged):
    """The staged samples m - m % STAGE .. m of a lane block into its records (also the
    generated `unrolled` kernels' flush; their template writes it out again)."""
    first = m - m % STAGE
    for w in range(staged.shape[0]):
        for q in range(staged.shape[1]):
            for s in range(m + 1 - first):
                out[b0 + w, q // 2, q % 2, first + s] = staged[w, q, s]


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


@numba.njit(fastmath=_FM, cache=True, nogil=True)
def _integrate_lanes(first, last, kind, indptr, indices, wts, invn, alpha, beta, gamma, omega, x0,
                     coef1, coef2, amp, freq, dt, n_steps, every, out, diverged):
    """RK4 over n_steps for lane blocks first .. last - 1; sample m is the state at step
    m * every."""
    h2, h3, h6 = dt / 2, dt / 3, dt / 6
    for blk in range(first, last):
        b0 = blk * LANES
        W = _block_inputs(kind, alpha, beta, gamma, omega, x0, coef1, coef2, amp, freq, invn, b0, h2)
        r = W.shape[0] - 1
        bad = np.zeros(LANES, dtype=np.bool_)
        ok = np.zeros(LANES, dtype=np.int64)
        staged = np.empty((LANES, 2 * (W.shape[0] - 1), STAGE))
        for step in range(n_steps + 1):
            if step % every == 0:
                _check_and_park(W, ok, bad)
                _emit(out, step // every, b0, W, bad, staged)
            if step == n_steps:
                break
            if step % RESEED == 0:  # exact (sin, cos) now and then: rounding cannot accumulate
                for w in range(LANES):
                    W[r, SIN, w] = np.sin(freq[b0 + w] * (step * dt))
                    W[r, COS, w] = np.cos(freq[b0 + w] * (step * dt))
            _zeta_step(W)
            # stage inputs y -> s1 -> s2 -> s1 -> y, so no stage overwrites what it reads
            _stage(kind, 0, W, YP, YV, Z0, S1P, S1V, h6, h2, indptr, indices, wts)
            _stage(kind, 1, W, S1P, S1V, ZM, S2P, S2V, h3, h2, indptr, indices, wts)
            _stage(kind, 1, W, S2P, S2V, ZM, S1P, S1V, h3, dt, indptr, indices, wts)
            _stage(kind, 2, W, S1P, S1V, Z1, YP, YV, h6, 0.0, indptr, indices, wts)
        for w in range(LANES):
            diverged[b0 + w] = bad[w]


class Threaded:
    """A block kernel (a nogil numba function whose first two arguments are a range of lane
    blocks, `_integrate_lanes` or an `unrolled` one) run over every block of a batch: called
    with the arguments after the range and `lead` (alpha first), it hands the blocks out one
    at a time to numba's thread count of threads, so a busy core slows one thread only.

    Threads rather than numba's parallel loop: numba compiles a parallel loop differently when
    fresh and when loaded from its cache (numba issue 10617), and the unrolled kernel then
    rounded differently in a process that compiled it and in one that loaded it; the parallel
    lanes kernel also took 52 s to compile, against 19 s for this one (same machine code for a
    block: equal bit for bit)."""

    def __init__(self, dispatcher: Any, lead: tuple = ()) -> None:
        self.dispatcher = dispatcher
        self.lead = lead

    def __call__(self, alpha: np.ndarray, *rest: Any) -> None:
        blocks = alpha.shape[1] // LANES
        args = (*self.lead, alpha, *rest)
        self.dispatcher(0, 0, *args)  # compiles (or loads) here, not in two threads at once
        threads = min(numba.get_num_threads(), blocks)
        if threads <= 1:
            self.dispatcher(0, blocks, *args)
            return
        with concurrent.futures.ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda b: self.dispatcher(b, b + 1, *args), range(blocks)))

    def inspect_asm(self) -> dict[Any, str]:
        return self.dispatcher.inspect_asm()
