"""The metrics of `simulation.metrics.sync_metrics` for every member of a batch at once (sweeps).

The same conventions as `metrics` (eqs. r1-r3, entrIndexHKB; phases from the analytic signal
of mean-removed positions over the whole record), on the samples of the batched kernel, which
fall on every `sample_every`-th step: the record the rest of hkbproof analyses, the paper's
N_T = T / Delta T samples on [0, T) (`simulation.integrate.record_times`; T = 200, dt = 0.01, every fifth
step: 4000 samples).  The analytic signal is exactly scipy.signal.hilbert's on that record (to
rounding, 1e-14).  At a 5-smooth length such as 4000 the FFTs have the record's own length; at
any other (T = 201: 4020 = 2^2 3 5 67) the Hilbert transform, a circular convolution of length
M, is done exactly as a linear one through FFTs of a 5-smooth length L >= 2M - 1
(`hilbert_along_time`), which takes the metrics about three times as long (benchmarks/bench_sweep.py,
`slow_length_cost`).  Resampling a record to a fast length instead moves the metrics by more than
1e-4: on the old record of 4001 samples over [0, T], 4050 samples evenly over [0, T] moved
rho_k by up to 2.6e-4 and the std of rho_g(t) by 2.8e-4 (benchmarks/bench_sampling.py at
commit 766aa8c, 64 cells of all four couplings).

Cells go in blocks of BLOCK (one lane block of the kernel).  The kernels write their samples
record-major (`kernels.sample_shape`: each member's node and component one contiguous row of
samples), so a block's records are read where they lie: in groups of GROUP cells the Hilbert
transform along time (whose DC bins give the records' means), then one numba pass per cell
that removes the mean and computes the unit phasors, the cluster phase and every metric, time
in the innermost, vectorised loop.
(Until the kernels staged their samples, the records were first copied out of time-major
samples: 14 of the 54 us per record on two threads, read from main memory.)  Blocks run on a
thread pool (the FFTs and the numba passes release the GIL), each in a workspace of scratch
arrays kept between calls (`_workspace`), so that no group allocates.
A cell's numbers never depend on its block, its group or its neighbours there: DUCC0 gives a
record the same bits whatever records share its call (`_hilbert_fast`), the EMBED_ROWS records
of an embedded FFT call make whole SIMD vectors for scipy.fft, and the numba pass reads one
cell at a time.
tests/test_metrics_batch.py pins the results against `simulation.metrics.sync_metrics` on the same samples.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import functools
import os
import queue
from collections.abc import Iterator

import numba
import numpy as np
import scipy.fft
from rocket_fft import lowlevel as fft_lowlevel

from hkbproof.sweep import kernels

GROUP = 8  # cells per numba pass and per FFT call at a fast length
EMBED_ROWS = 8  # records per FFT call of the embedded transform (twice as long); measured on the
# benchmark's 2500 cells, 4 or 8 per call equally fast, 16 7 % and 48 25 % slower.  GROUP * N is a
# multiple of 8, so every call holds 8 records
BLOCK = kernels.LANES  # cells per thread-pool task: a sample of a block is one kernel lane block
RESEED = 32  # samples between exact evaluations of the entrainment phasor e^{j w t}


# fast-math for the sums over time (vectorised reductions); every cell runs the same code,
# so a cell's numbers still do not depend on its group.  error_model="numpy": a float division
# follows IEEE 754 (x / 0 is inf or NaN) instead of raising ZeroDivisionError, whose check
# kept every loop with a division scalar (the unit phasors took 4x longer)
_FM = {"nsz", "arcp", "contract", "afn", "reassoc"}
# `_cell_metrics` is inlined into `_group_metrics` (inline="always", in numba's own IR, so it is
# compiled with the caller's flags, fast-math too): as a callee compiled on its own it rounded
# its sums differently in the process that compiled it than in the processes that loaded it
# from numba's cache (1 ulp), so a process pool's sweep was not bit for bit the serial one.
# One function compiles to the same code in both.


@numba.njit(fastmath=_FM, cache=True, nogil=True, error_model="numpy", inline="always")
def _cell_metrics(x, xi, mean, er, ei, zc, zs, want_e):
    """The phase metrics of one cell from its records x (N, 2, M), positions x[:, 0], their
    means over the record `mean` (N,) and their Hilbert transform xi (N, M), time innermost:
    xc = x - mean, unit phasors u_k = z_k / |z_k| of the analytic signal z = xc + j xi
    (`simulation.metrics.phases` without the angle), cluster phasor qhat = q / |q| with q = sum_k u_k,
    e^{j phi_k} = u_k conj(qhat), rho_k = |<e^{j phi_k}>_t| (eq. r1) and
    phibar_k = <e^{j phi_k}>_t / rho_k, rho_g(t) = |(1/N) sum_k e^{j phi_k} conj(phibar_k)|
    (eq. r2) with its mean and population std (eq. r3), rho_E = mean_k |<u_k conj(zc + j zs)>_t|
    (eq. entrIndexHKB; zc, zs must be finite even when want_e is False, since the sums run in
    the same pass).  The rotated phasors are never stored: the sum in rho_g(t) is
    conj(qhat(t)) sum_k u_k conj(phibar_k), of the same modulus since |qhat| = 1.  A phasor of
    zero (a node at rest, a cancelling sum) has angle 0 as in np.angle, so its unit phasor is 1.
    Returns (rho_k, rho_g mean, rho_g std, rho_E)."""
    n, m = xi.shape
    qr = np.zeros(m)
    qi = np.zeros(m)
    rho_e = 0.0
    for k in range(n):  # one pass per node: unit phasors, cluster sum and rho_E together
        mk = mean[k]
        sr = 0.0
        si = 0.0
        for j in range(m):
            xc = x[k, 0, j] - mk
            r = np.sqrt(xc * xc + xi[k, j] * xi[k, j])
            ur = xc / r if r > 0.0 else 1.0
            ui = xi[k, j] / r if r > 0.0 else 0.0
            er[k, j] = ur
            ei[k, j] = ui
            qr[j] += ur
            qi[j] += ui
            sr += ur * zc[j] + ui * zs[j]
            si += ui * zc[j] - ur * zs[j]
        rho_e += np.sqrt(sr * sr + si * si) / m
    rho_e = rho_e / n if want_e else 0.0
    for j in range(m):
        qa = np.sqrt(qr[j] * qr[j] + qi[j] * qi[j])
        a = qr[j] / qa if qa > 0.0 else 1.0
        b = qi[j] / qa if qa > 0.0 else 0.0
        qr[j] = a
        qi[j] = b
    rho_k = np.empty(n)
    pr = np.empty(n)
    pi_ = np.empty(n)
    for k in range(n):  # sum_t e^{j phi_k} = sum_t u_k conj(qhat)
        sr = 0.0
        si = 0.0
        for j in range(m):
            sr += er[k, j] * qr[j] + ei[k, j] * qi[j]
            si += ei[k, j] * qr[j] - er[k, j] * qi[j]
        a = np.sqrt(sr * sr + si * si)
        rho_k[k] = a / m
        pr[k] = sr / a if a > 0.0 else 1.0
        pi_[k] = si / a if a > 0.0 else 0.0
    gr = np.zeros(m)
    gi = np.zeros(m)
    for k in range(n):  # sum_k u_k conj(phibar_k)
        for j in range(m):
            gr[j] += er[k, j] * pr[k] + ei[k, j] * pi_[k]
            gi[j] += ei[k, j] * pr[k] - er[k, j] * pi_[k]
    acc = 0.0
    for j in range(m):
        gr[j] = np.sqrt(gr[j] * gr[j] + gi[j] * gi[j]) / n
        acc += gr[j]
    mean_g = acc / m
    var = 0.0
    for j in range(m):
        var += (gr[j] - mean_g) ** 2
    return rho_k, mean_g, np.sqrt(var / m), rho_e


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _zeta_phasor(freq, dt_sample, zc, zs):
    """e^{j theta_zeta(t_j)} = sin(w t_j) - j cos(w t_j) (theta_zeta = w t - pi/2) on the
    samples t_j = j dt_sample, by rotation, re-seeded exactly every RESEED samples."""
    rc = np.cos(freq * dt_sample)
    rs = np.sin(freq * dt_sample)
    for j in range(zc.size):
        if j % RESEED == 0:
            zc[j] = np.sin(freq * (j * dt_sample))
            zs[j] = -np.cos(freq * (j * dt_sample))
        else:
            zc[j] = zc[j - 1] * rc - zs[j - 1] * rs
            zs[j] = zs[j - 1] * rc + zc[j - 1] * rs


@numba.njit(fastmath=_FM, cache=True, nogil=True, error_model="numpy")
def _group_metrics(x, xi, mean, dt_sample, freq, want_e, rho_k, rg_mean, rg_std, rho_e):
    """`_cell_metrics` for each cell of a group, records x (cells, N, 2, M), xi (cells, N, M),
    mean (cells, N).
    The entrainment phasor is built again only when a cell's frequency differs from the
    previous cell's (the phasor depends on nothing else, so a cell's numbers do not depend on
    its group)."""
    g, n, m = xi.shape
    er = np.empty((n, m))
    ei = np.empty((n, m))
    zc = np.zeros(m)  # finite when rho_E is not asked for (`_cell_metrics` sums it in its first pass)
    zs = np.zeros(m)
    for c in range(g):
        if want_e and (c == 0 or freq[c] != freq[c - 1]):
            _zeta_phasor(freq[c], dt_sample, zc, zs)
        rho_k[c], rg_mean[c], rg_std[c], rho_e[c] = _cell_metrics(x[c], xi[c], mean[c], er, ei, zc, zs, want_e)


@numba.njit(fastmath=_FM, cache=True, nogil=True, error_model="numpy")
def _eta_tail_max(x, eta_max):
    """max over the second half of the samples of eta(t) = |x(t) - 1 (x) xbar(t)| (eq. gbseqdef),
    for each cell of the records x (cells, N, 2, M)."""
    g, n, _, m = x.shape
    h = m // 2
    mp = np.empty(m - h)
    mv = np.empty(m - h)
    e2 = np.empty(m - h)
    for c in range(g):
        mp[:] = 0.0
        mv[:] = 0.0
        e2[:] = 0.0
        for k in range(n):
            for j in range(m - h):
                mp[j] += x[c, k, 0, h + j]
                mv[j] += x[c, k, 1, h + j]
        for k in range(n):
            for j in range(m - h):
                e2[j] += (x[c, k, 0, h + j] - mp[j] / n) ** 2 + (x[c, k, 1, h + j] - mv[j] / n) ** 2
        eta_max[c] = np.sqrt(e2.max())


def hilbert_along_time(x: np.ndarray, out: np.ndarray | None = None, spectrum: np.ndarray | None = None,
                       mean: np.ndarray | None = None) -> np.ndarray:
    """H[x] along the last axis, exactly as scipy.signal.hilbert builds it (the imaginary part
    of the analytic signal): the real FFT, times -j on 0 < k < M/2, zero at k = 0 and at the
    Nyquist bin, transformed back.  At a 5-smooth length M that is what runs (`_hilbert_fast`,
    DUCC0's transforms through rocket-fft) into `out` and `spectrum` when given (C-contiguous,
    x.shape and x.shape[:-1] + (M // 2 + 1,) complex), so that the sweep's metrics allocate
    nothing per group.  At any other length the same operator, a circular convolution with the
    response h to a unit impulse, is computed as a linear convolution in FFTs of the 5-smooth
    length L >= 2M - 1 and folded back (y[n] = (h * x)[n] + (h * x)[n + M]): no FFT of length M.
    `mean` (x.shape[:-1]), when given, receives each record's mean: at a 5-smooth length the DC
    bin over M, read before it is zeroed, which spares the metrics a pass over the positions."""
    m = x.shape[-1]
    out = np.empty(x.shape) if out is None else out
    if not all(a is None or a.flags.c_contiguous for a in (out, spectrum, mean)):  # written through reshaped views
        raise ValueError("hilbert_along_time: out, spectrum and mean must be C-contiguous")
    if scipy.fft.next_fast_len(m, real=True) == m:
        spec = np.empty((*x.shape[:-1], m // 2 + 1), np.complex128) if spectrum is None else spectrum
        means = np.empty(x.shape[:-1]) if mean is None else mean
        _hilbert_fast(np.asarray(x, dtype=np.float64), spec, out, spec.reshape(-1, spec.shape[-1]).view(np.float64),
                      means.reshape(-1))
        return out
    if mean is not None:
        np.mean(x, axis=-1, out=mean)
    big, kernel = _embedding(m)
    rows = x.reshape(-1, m)
    dst = out.reshape(-1, m)
    for r in range(0, rows.shape[0], EMBED_ROWS):
        spec = scipy.fft.rfft(rows[r:r + EMBED_ROWS], n=big, axis=-1, workers=1)
        spec *= kernel
        lin = scipy.fft.irfft(spec, n=big, axis=-1, workers=1, overwrite_x=True)
        dst[r:r + EMBED_ROWS] = lin[:, :m]
        dst[r:r + EMBED_ROWS, :m - 1] += lin[:, m:2 * m - 1]
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _hilbert_fast(x, spec, out, pairs, mean):
    """H[x] along the last axis at a 5-smooth length, without the GIL: DUCC0's real FFT of
    each record into spec, `_times_multiplier` on the same memory seen as rows of (real,
    imaginary) pairs (which also gives the means), and the inverse real FFT into out.
    DUCC0 runs four records at a time in AVX2 where the CPU has it (rocket_fft._native.SIMD)
    and gives a record the same bits whatever records share its call: tests/test_metrics_batch.py
    compares a cell alone with the same cell in a crowd, bit for bit.  On the benchmark machine
    the pair took 15.5 us per record of 4000 samples, against 22.9 us for numpy.fft's (SSE2)."""
    axis = np.array([x.ndim - 1])
    m = x.shape[-1]
    fft_lowlevel.r2c(x, spec, axis, True, 1.0, 1)
    _times_multiplier(pairs, m, mean)
    fft_lowlevel.c2r(spec, out, axis, False, 1.0 / m, 1)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _times_multiplier(spec, m, mean):
    """spec *= `_multiplier`(m) in place, spec the real FFTs of length m as rows of (real,
    imaginary) pairs: bin k becomes (Im, -Re) for 0 < k < m/2, zero at k = 0 and at the Nyquist
    bin.  A swap and a sign, equal to numpy's complex product and 2.7 times faster (0.65-0.7
    against 1.8 us per record of 4000 samples).  mean[r] = the DC bin of row r over m (the
    record's mean), read before it is zeroed."""
    rows, width = spec.shape
    last = width // 2 - (1 if m % 2 == 0 else 0)  # the Nyquist bin of an even length is zeroed
    for r in range(rows):
        mean[r] = spec[r, 0] / m
        spec[r, 0] = 0.0
        spec[r, 1] = 0.0
        for k in range(1, last):
            re = spec[r, 2 * k]
            spec[r, 2 * k] = spec[r, 2 * k + 1]
            spec[r, 2 * k + 1] = -re
        for k in range(last, width // 2):
            spec[r, 2 * k] = 0.0
            spec[r, 2 * k + 1] = 0.0


@functools.lru_cache(maxsize=8)
def _multiplier(m: int) -> np.ndarray:
    """The Hilbert transform on the real FFT's bins of length m: -j on 0 < k < m/2, zero at
    k = 0 and at the Nyquist bin (read-only: shared by every caller)."""
    mult = np.full(m // 2 + 1, -1j)
    mult[0] = 0.0
    if m % 2 == 0:
        mult[-1] = 0.0
    mult.setflags(write=False)
    return mult


@functools.lru_cache(maxsize=8)
def _embedding(m: int) -> tuple[int, np.ndarray]:
    """(L, the real FFT of length L of h), h the Hilbert transform of a unit impulse of length
    m (its DFT is 1, so h is the inverse transform of `_multiplier`; once per length)."""
    big = scipy.fft.next_fast_len(2 * m - 1, real=True)
    kernel = scipy.fft.rfft(scipy.fft.irfft(_multiplier(m), n=m), n=big)
    kernel.setflags(write=False)  # shared by every caller (lru_cache)
    return big, kernel


@dataclasses.dataclass(frozen=True)
class _Workspace:
    """The scratch arrays of one `_block` call, for records of N nodes and M samples: one
    group's spectrum, Hilbert transform and means, on ordinary pages (`kernels.sample_buffer`)."""

    spectrum: np.ndarray  # (GROUP, N, M // 2 + 1), complex
    hilbert: np.ndarray  # (GROUP, N, M)
    mean: np.ndarray  # (GROUP, N)

    @classmethod
    def new(cls, n: int, m: int) -> _Workspace:
        return cls(spectrum=kernels.sample_buffer((GROUP, n, m // 2 + 1), np.complex128),
                   hilbert=kernels.sample_buffer((GROUP, n, m)), mean=np.empty((GROUP, n)))


_IDLE: queue.SimpleQueue[_Workspace] = queue.SimpleQueue()  # workspaces between `_block` calls
KEEP_BYTES = 64 * 2**20  # a workspace is kept idle only if its Hilbert transforms take at most this
# (N <= 262 at M = 4000)


@contextlib.contextmanager
def _workspace(n: int, m: int) -> Iterator[_Workspace]:
    """An idle workspace of this shape (one of another shape is dropped), else a new one; idle
    again afterwards unless larger than KEEP_BYTES.  So the metrics allocate nothing in steady
    state, and as many workspaces are kept as blocks ever ran at once (one per thread, about
    3 MB each at N = 6, M = 4000).  Fresh multi-megabyte arrays per group, as scipy.fft returns
    them, cost page faults whenever the allocator had handed that memory back to the system: in
    a loop on one thread, 47 907 faults per 512 cells doubled the time (96 against 51 us per
    record, on this project's benchmark machine)."""
    try:
        ws = _IDLE.get_nowait()
    except queue.Empty:
        ws = None
    if ws is None or ws.hilbert.shape[1:] != (n, m):
        ws = _Workspace.new(n, m)
    try:
        yield ws
    finally:
        if ws.hilbert.nbytes <= KEEP_BYTES:
            _IDLE.put(ws)


def _block(rec: np.ndarray, start: int, freq: np.ndarray, dt_sample: float, keep: tuple[str, ...],
           out: dict[str, np.ndarray]) -> None:
    """The metrics of cells start .. start + BLOCK - 1 of the records rec (B, N, 2, M), into
    out[...][start:].

    The records are read where they lie when record-major (`kernels.integrate_batch`'s
    output); records of any other layout are copied into that one, a block at a time.  The
    FFT takes the positions as they are (the Hilbert transform drops the mean) and gives their
    means, which the numba pass subtracts as it reads them."""
    b, n, _, m = rec.shape
    count = min(BLOCK, b - start)
    blk = np.ascontiguousarray(rec[start:start + count], dtype=np.float64)
    f = freq[start:start + count]
    res = {"rho_k": np.empty((count, n)), "rho_g_mean": np.empty(count), "rho_g_std": np.empty(count),
           "rho_E": np.empty(count), "eta_tail_max": np.empty(count)}
    if keep != ("eta_tail_max",):
        with _workspace(n, m) as ws:
            for s in range(0, count, GROUP):
                g = slice(s, min(s + GROUP, count))
                size = g.stop - g.start
                xi = hilbert_along_time(blk[g, :, 0], out=ws.hilbert[:size], spectrum=ws.spectrum[:size],
                                        mean=ws.mean[:size])
                _group_metrics(blk[g], xi, ws.mean[:size], dt_sample, f[g], "rho_E" in keep,
                               res["rho_k"][g], res["rho_g_mean"][g], res["rho_g_std"][g], res["rho_E"][g])
    if "eta_tail_max" in keep:
        _eta_tail_max(blk, res["eta_tail_max"])
    for name in keep:
        out[name][start:start + count] = res[name]


def batch_metrics(traj: kernels.BatchTrajectory, frequency: np.ndarray, keep: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The metrics of `simulation.metrics.sync_metrics` for every member of a batch, on its samples
    (the record on [0, T)): phases from the analytic signal of the mean-removed positions
    (unit phasors z/|z| instead of exp(j angle z), equal up to rounding), rho_k eq. r1,
    rho_g(t) eq. r2 with its mean and standard deviation eq. r3, rho_E eq. entrIndexHKB with
    theta_zeta = w t - pi/2, eta_tail_max = max of eta (eq. gbseqdef) over the second half of
    the samples.  Diverged members are NaN."""
    rec = traj.records
    b, n, _, m = rec.shape
    dt_sample = float(traj.t[-1] - traj.t[0]) / (m - 1)
    out = {name: np.empty((b, n) if name == "rho_k" else b) for name in keep}
    workers = max(1, min(numba.get_num_threads(), os.cpu_count() or 1, -(-b // BLOCK)))
    with np.errstate(invalid="ignore", divide="ignore"):  # diverged members are all NaN
        if workers == 1:
            for start in range(0, b, BLOCK):
                _block(rec, start, frequency, dt_sample, keep, out)
        else:
            with concurrent.futures.ThreadPoolExecutor(workers) as pool:
                list(pool.map(lambda s: _block(rec, s, frequency, dt_sample, keep, out), range(0, b, BLOCK)))
    for arr in out.values():  # diverged members are NaN whatever the arithmetic gave
        arr[traj.diverged] = np.nan
    return out
