"""The metrics of `metrics.sync_metrics` for every member of a batch at once (sweeps).

The same conventions as `metrics` (eqs. r1-r3, entrIndexHKB; phases from the analytic signal
of mean-removed positions), computed in one numba pass per member after real FFTs, because
a sweep measures thousands of records; tests check it against `metrics.sync_metrics`.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.fft

from . import kernels


@numba.njit(cache=True, inline="always")
def _norm(a, b):
    # |a + jb| without hypot's overflow guard, which these unit-scale values never need
    return np.sqrt(a * a + b * b)


@numba.njit(cache=True, parallel=True)
def _phase_metrics(xr, xi, t, freq, want_e, rho_k, rg_mean, rg_std, rho_e):
    """Per member b (parallel, no fast-math so every member is computed the same way):
    unit phasors u = z/|z| of the analytic signal z = xr + j xi (B, N, M), cluster phasor
    q/|q|, e^{j phi_k} = u_k conj(q/|q|), rho_k = |<e^{j phi_k}>_t| (eq. r1), rho_g(t) =
    |(1/N) sum_k e^{j phi_k} conj(phibar_k)| (eq. r2) with its mean and std (eq. r3), and
    rho_E = mean_k |<u_k conj(e^{j theta_zeta})>_t| (eq. entrIndexHKB)."""
    nb, n, m = xr.shape
    for b in numba.prange(nb):
        er = np.empty((n, m))
        ei = np.empty((n, m))
        pr = np.zeros(n)
        pi_ = np.zeros(n)
        sr = np.zeros(n)
        si = np.zeros(n)
        for j in range(m):
            qr = 0.0
            qi = 0.0
            for k in range(n):
                a = _norm(xr[b, k, j], xi[b, k, j])
                er[k, j] = xr[b, k, j] / a
                ei[k, j] = xi[b, k, j] / a
                qr += er[k, j]
                qi += ei[k, j]
            qa = _norm(qr, qi)
            qr /= qa
            qi /= qa
            if want_e:
                ph = freq[b] * t[j] - np.pi / 2
                cz = np.cos(ph)
                sz = np.sin(ph)
            for k in range(n):
                ur = er[k, j]
                ui = ei[k, j]
                if want_e:
                    sr[k] += ur * cz + ui * sz
                    si[k] += ui * cz - ur * sz
                er[k, j] = ur * qr + ui * qi
                ei[k, j] = ui * qr - ur * qi
                pr[k] += er[k, j]
                pi_[k] += ei[k, j]
        tot = 0.0
        for k in range(n):
            a = _norm(pr[k], pi_[k])
            rho_k[b, k] = a / m
            pr[k] /= a
            pi_[k] /= a
            tot += _norm(sr[k], si[k]) / m
        rho_e[b] = tot / n
        rg = np.empty(m)
        acc = 0.0
        for j in range(m):
            gr = 0.0
            gi = 0.0
            for k in range(n):
                gr += er[k, j] * pr[k] + ei[k, j] * pi_[k]
                gi += ei[k, j] * pr[k] - er[k, j] * pi_[k]
            rg[j] = _norm(gr, gi) / n
            acc += rg[j]
        mean = acc / m
        var = 0.0
        for j in range(m):
            var += (rg[j] - mean) ** 2
        rg_mean[b] = mean
        rg_std[b] = np.sqrt(var / m)


def _metrics_padded(traj: kernels.BatchTrajectory, frequency: np.ndarray,
                    keep: tuple[str, ...]) -> dict[str, np.ndarray]:
    b = traj.x.shape[-1]
    # member-major (B, N, 2, M), time contiguous: the layout the kernel stores; padded to
    # whole lane blocks, as the kernel does, so the FFT treats every cell's rows alike
    # whatever the number of cells sharing its batch
    nb = -(-b // kernels.LANES) * kernels.LANES
    xb = np.ascontiguousarray(traj.x.transpose(3, 1, 2, 0))
    if nb > b:
        xb = np.concatenate([xb, np.repeat(xb[-1:], nb - b, axis=0)], axis=0)
        frequency = np.concatenate([frequency, np.repeat(frequency[-1:], nb - b)])
    pos = xb[:, :, 0, :]
    xc = pos - pos.mean(axis=-1, keepdims=True)
    m = xc.shape[-1]
    # analytic signal xc + j H[xc] as scipy.signal.hilbert builds it, from real transforms:
    # H[x] = irfft(-j X_k) on 0 < k < M/2, zero at k = 0 and at the Nyquist bin
    spec = scipy.fft.rfft(xc, axis=-1, workers=-1)
    spec[..., 0] = 0.0
    if m % 2 == 0:
        spec[..., -1] = 0.0
    xi = scipy.fft.irfft(-1j * spec, n=m, axis=-1, workers=-1)
    n = xc.shape[1]
    rho_k, rg_mean, rg_std, rho_e = np.empty((nb, n)), np.empty(nb), np.empty(nb), np.empty(nb)
    _phase_metrics(xc, xi, np.ascontiguousarray(traj.t), frequency, "rho_E" in keep, rho_k, rg_mean, rg_std, rho_e)
    out: dict[str, np.ndarray] = {}
    for name, arr in (("rho_k", rho_k), ("rho_g_mean", rg_mean), ("rho_g_std", rg_std), ("rho_E", rho_e)):
        if name in keep:
            out[name] = arr[:b].copy()
    if "eta_tail_max" in keep:
        e = xb - xb.mean(axis=1, keepdims=True)
        eta = np.sqrt((e**2).sum(axis=(1, 2)))
        out["eta_tail_max"] = eta[:, eta.shape[1] // 2:].max(axis=1)[:b]
    return out


def batch_metrics(traj: kernels.BatchTrajectory, frequency: np.ndarray, keep: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The metrics of `metrics.sync_metrics` for every member of a batch, on the decimated
    samples: phases from the analytic signal of the mean-removed positions (unit phasors
    z/|z| instead of exp(j angle z), equal up to rounding), rho_k eq. r1, rho_g(t) eq. r2 with
    its mean and standard deviation eq. r3, rho_E eq. entrIndexHKB with theta_zeta = w t - pi/2,
    eta_tail_max = max of eta (eq. gbseqdef) over the second half of the samples."""
    with np.errstate(invalid="ignore", divide="ignore"):  # diverged members are all NaN
        out = _metrics_padded(traj, frequency, keep)
    for arr in out.values():  # diverged members are NaN whatever the arithmetic gave
        arr[traj.diverged] = np.nan
    return out
