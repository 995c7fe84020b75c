"""The metrics of `metrics.sync_metrics` for every member of a batch at once (sweeps).

The same conventions as `metrics` (eqs. r1-r3, entrIndexHKB; phases from the analytic signal
of mean-removed positions over the whole record), on the samples of the batched kernel.
`kernels.integrate_batch` samples on a 5-smooth number of points (`kernels.sample_grid`),
so every FFT here has a fast length and the analytic signal is exactly scipy.signal.hilbert's,
with no padding.

Cells go in groups of GROUP: one real FFT and one inverse along time for the group's
positions (a 5-smooth length), then one numba pass per group that reads each record once
and computes the unit phasors, the cluster phase and every metric, the group's cells in the
innermost, vectorised loop.  Groups run on a thread pool (the FFTs and the numba pass
release the GIL) and stay in cache; a cell's numbers never depend on its group or its
neighbours there (GROUP * N records make whole SIMD vectors for the FFT, and the numba
loops run over exactly GROUP lanes).  tests/test_metrics_batch.py pins the results against
`metrics.sync_metrics` on the same samples.
"""

from __future__ import annotations

import concurrent.futures
import os

import numba
import numpy as np
import scipy.fft

from . import kernels

GROUP = 8  # cells per FFT call and numba pass: 8 N records fill whole SIMD vectors in the FFT
RESEED = 32  # samples between exact evaluations of the entrainment phasor e^{j w t}


# fast-math for the sums over time (vectorised reductions); every cell runs the same code,
# so a cell's numbers still do not depend on its group
_FM = {"nsz", "arcp", "contract", "afn", "reassoc"}


@numba.njit(fastmath=_FM, cache=True, nogil=True)
def _cell_metrics(xc, xi, er, ei, zc, zs, want_e):
    """The phase metrics of one cell from its mean-removed positions xc and their Hilbert
    transform xi (N, M), time innermost: unit phasors u_k = z_k / |z_k| of the analytic
    signal z = xc + j xi (`metrics.phases` without the angle), cluster phasor q / |q| with
    q = sum_k u_k, e^{j phi_k} = u_k conj(q / |q|), rho_k = |<e^{j phi_k}>_t| (eq. r1),
    rho_g(t) = |(1/N) sum_k e^{j phi_k} conj(phibar_k)| (eq. r2) with its mean and population
    std (eq. r3), rho_E = mean_k |<u_k conj(zc + j zs)>_t| (eq. entrIndexHKB).
    Returns (rho_k, rho_g mean, rho_g std, rho_E)."""
    n, m = xc.shape
    for k in range(n):
        for j in range(m):
            r = np.sqrt(xc[k, j] * xc[k, j] + xi[k, j] * xi[k, j])
            er[k, j] = xc[k, j] / r
            ei[k, j] = xi[k, j] / r
    rho_e = 0.0
    if want_e:
        for k in range(n):
            sr = 0.0
            si = 0.0
            for j in range(m):
                sr += er[k, j] * zc[j] + ei[k, j] * zs[j]
                si += ei[k, j] * zc[j] - er[k, j] * zs[j]
            rho_e += np.sqrt(sr * sr + si * si) / m
        rho_e /= n
    qr = er[0].copy()
    qi = ei[0].copy()
    for k in range(1, n):
        for j in range(m):
            qr[j] += er[k, j]
            qi[j] += ei[k, j]
    for j in range(m):
        qa = np.sqrt(qr[j] * qr[j] + qi[j] * qi[j])
        qr[j] /= qa
        qi[j] /= qa
    rho_k = np.empty(n)
    pr = np.empty(n)
    pi_ = np.empty(n)
    for k in range(n):
        sr = 0.0
        si = 0.0
        for j in range(m):
            ur = er[k, j]
            ui = ei[k, j]
            er[k, j] = ur * qr[j] + ui * qi[j]
            ei[k, j] = ui * qr[j] - ur * qi[j]
            sr += er[k, j]
            si += ei[k, j]
        a = np.sqrt(sr * sr + si * si)
        rho_k[k] = a / m
        pr[k] = sr / a
        pi_[k] = si / a
    gr = np.zeros(m)
    gi = np.zeros(m)
    for k in range(n):
        for j in range(m):
            gr[j] += er[k, j] * pr[k] + ei[k, j] * pi_[k]
            gi[j] += ei[k, j] * pr[k] - er[k, j] * pi_[k]
    acc = 0.0
    for j in range(m):
        gr[j] = np.sqrt(gr[j] * gr[j] + gi[j] * gi[j]) / n
        acc += gr[j]
    mean = acc / m
    var = 0.0
    for j in range(m):
        var += (gr[j] - mean) ** 2
    return rho_k, mean, np.sqrt(var / m), rho_e


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
def _group_metrics(xc, xi, dt_sample, freq, want_e, rho_k, rg_mean, rg_std, rho_e):
    """`_cell_metrics` for each cell of a group, xc and xi (cells, N, M)."""
    g, n, m = xc.shape
    er = np.empty((n, m))
    ei = np.empty((n, m))
    zc = np.empty(m)
    zs = np.empty(m)
    for c in range(g):
        if want_e:
            _zeta_phasor(freq[c], dt_sample, zc, zs)
        rho_k[c], rg_mean[c], rg_std[c], rho_e[c] = _cell_metrics(xc[c], xi[c], er, ei, zc, zs, want_e)


@numba.njit(cache=True, nogil=True)
def _eta_tail_max(pos, vel, eta_max):
    """max over the second half of the samples of eta(t) = |x(t) - 1 (x) xbar(t)| (eq. gbseqdef)."""
    m, n, _ = pos.shape
    for w in range(GROUP):
        eta_max[w] = -np.inf
    for j in range(m // 2, m):
        for w in range(GROUP):
            mp = 0.0
            mv = 0.0
            for k in range(n):
                mp += pos[j, k, w]
                mv += vel[j, k, w]
            mp /= n
            mv /= n
            e2 = 0.0
            for k in range(n):
                e2 += (pos[j, k, w] - mp) ** 2 + (vel[j, k, w] - mv) ** 2
            eta_max[w] = max(eta_max[w], np.sqrt(e2))


def hilbert_along_time(x: np.ndarray) -> np.ndarray:
    """H[x] along the last axis as scipy.signal.hilbert builds it (the imaginary part of the
    analytic signal): the real FFT, times -j on 0 < k < M/2, zero at k = 0 and at the Nyquist
    bin, transformed back.  Exact for any length; fast for the 5-smooth lengths of the kernel."""
    m = x.shape[-1]
    spec = scipy.fft.rfft(x, axis=-1, workers=1)
    spec[..., 0] = 0.0
    if m % 2 == 0:
        spec[..., -1] = 0.0
    spec *= -1j
    return scipy.fft.irfft(spec, n=m, axis=-1, workers=1, overwrite_x=True)


def _group(x: np.ndarray, start: int, freq: np.ndarray, dt_sample: float, keep: tuple[str, ...],
           out: dict[str, np.ndarray]) -> None:
    """The metrics of cells start .. start + GROUP - 1 of x (M, N, 2, B), into out[...][start:].

    The group's positions are read from the trajectory once, into a mean-removed copy that
    stays in cache for the FFTs and the numba pass."""
    b = x.shape[-1]
    cells = slice(start, min(start + GROUP, b))
    count = cells.stop - cells.start
    sel = x[..., cells]
    f = freq[cells]
    if count < GROUP:  # the last group is padded with copies of its last cell
        sel = np.concatenate([sel, np.repeat(sel[..., -1:], GROUP - count, axis=-1)], axis=-1)
        f = np.concatenate([f, np.repeat(f[-1:], GROUP - count)])
    pos = sel[:, :, 0, :]
    xc = np.ascontiguousarray(pos.transpose(2, 1, 0))  # (cells, N, M): time innermost
    xc -= xc.mean(axis=-1, keepdims=True)
    n = pos.shape[1]
    res = {"rho_k": np.empty((GROUP, n)), "rho_g_mean": np.empty(GROUP), "rho_g_std": np.empty(GROUP),
           "rho_E": np.empty(GROUP), "eta_tail_max": np.empty(GROUP)}
    if keep != ("eta_tail_max",):
        _group_metrics(xc, hilbert_along_time(xc), dt_sample, np.ascontiguousarray(f, dtype=float),
                       "rho_E" in keep, res["rho_k"], res["rho_g_mean"], res["rho_g_std"], res["rho_E"])
    if "eta_tail_max" in keep:
        _eta_tail_max(np.ascontiguousarray(pos), np.ascontiguousarray(sel[:, :, 1, :]), res["eta_tail_max"])
    for name in keep:
        out[name][cells] = res[name][:count]


def batch_metrics(traj: kernels.BatchTrajectory, frequency: np.ndarray, keep: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The metrics of `metrics.sync_metrics` for every member of a batch, on its samples
    (uniform over [0, T]): phases from the analytic signal of the mean-removed positions
    (unit phasors z/|z| instead of exp(j angle z), equal up to rounding), rho_k eq. r1,
    rho_g(t) eq. r2 with its mean and standard deviation eq. r3, rho_E eq. entrIndexHKB with
    theta_zeta = w t - pi/2, eta_tail_max = max of eta (eq. gbseqdef) over the second half of
    the samples.  Diverged members are NaN."""
    x = traj.x
    m, n, _, b = x.shape
    dt_sample = float(traj.t[-1] - traj.t[0]) / (m - 1)
    out = {name: np.empty((b, n) if name == "rho_k" else b) for name in keep}
    workers = max(1, min(numba.get_num_threads(), os.cpu_count() or 1, -(-b // GROUP)))
    with np.errstate(invalid="ignore", divide="ignore"):  # diverged members are all NaN
        if workers == 1:
            for start in range(0, b, GROUP):
                _group(x, start, frequency, dt_sample, keep, out)
        else:
            with concurrent.futures.ThreadPoolExecutor(workers) as pool:
                list(pool.map(lambda s: _group(x, s, frequency, dt_sample, keep, out), range(0, b, GROUP)))
    for arr in out.values():  # diverged members are NaN whatever the arithmetic gave
        arr[traj.diverged] = np.nan
    return out
