"""The RK4 scheme of `kernels.integrate_batch` for one network with many nodes (N = 10^4 and
more): node by node with CSR coupling, so memory is O(N + edges) plus the decimated output.

Same equations, step and decimation as the batched kernel (see `kernels`); tests check that
both paths agree.
"""

from __future__ import annotations

import numba
import numpy as np

from hkbproof.errors import DIVERGENCE_BOUND
from hkbproof.model import graphs
from hkbproof.model.network import Network
from hkbproof.sweep.kernels import (
    KIND_CODES,
    BatchTrajectory,
    coefficients,
    drive,
    sample_buffer,
    sample_times,
    steps,
)
from hkbproof.sweep.lanes import _FM


def _stage_nodes(kind, mode, inp, z, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                 y, acc, out, h_acc, h_next):
    """One fused RK4 stage for a single network, node by node (modes as in `_stage`).
    States are (N, 2) so that a neighbour's position and velocity share a cache line: the
    gathers over neighbours, not the flops, bound this loop."""
    for i in numba.prange(inp.shape[0]):
        p = inp[i, 0]
        v = inp[i, 1]
        kp = v
        kv = -(al[i] * p * p + be[i] * v * v - ga[i]) * v - om2[i] * p + z
        s1 = 0.0
        s2 = 0.0
        if kind == 3:
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                d1 = p - inp[j, 0]
                a = 1.0 if unit else wts[e]
                s2 += a * (c1 + c2 * d1 * d1) * (v - inp[j, 1])
            kv += invn[i] * s2
        elif kind != 0:
            for e in range(indptr[i], indptr[i + 1]):
                j = indices[e]
                a = 1.0 if unit else wts[e]
                s1 += a * inp[j, 0]
                s2 += a * inp[j, 1]
            lp = deg[i] * p - s1
            lv = deg[i] * v - s2
            if kind == 1:
                kp -= c1 * invn[i] * lp
                kv -= c2 * invn[i] * lv
            else:
                kv -= invn[i] * (c1 * lp + c2 * lv)
        if mode == 0:
            acc[i, 0] = y[i, 0] + h_acc * kp
            acc[i, 1] = y[i, 1] + h_acc * kv
            out[i, 0] = y[i, 0] + h_next * kp
            out[i, 1] = y[i, 1] + h_next * kv
        elif mode == 1:
            acc[i, 0] += h_acc * kp
            acc[i, 1] += h_acc * kv
            out[i, 0] = y[i, 0] + h_next * kp
            out[i, 1] = y[i, 1] + h_next * kv
        else:
            out[i, 0] = acc[i, 0] + h_acc * kp
            out[i, 1] = acc[i, 1] + h_acc * kv


# the same stage compiled twice: split over the cores (one parallel region per stage) or on
# one thread, the default: at N = 10^4 on 2 cores both take the same time (measured 2.2 s
# for T = 20), and the serial one does not stall when another process holds a core
_stage_nodes_parallel = numba.njit(fastmath=_FM, cache=True, parallel=True)(_stage_nodes)
_stage_nodes_serial = numba.njit(fastmath=_FM, cache=True)(_stage_nodes)


@numba.njit(cache=True)
def _stage_any(par, kind, mode, inp, z, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
               y, acc, out, h_acc, h_next):
    if par:
        _stage_nodes_parallel(kind, mode, inp, z, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                              y, acc, out, h_acc, h_next)
    else:
        _stage_nodes_serial(kind, mode, inp, z, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                            y, acc, out, h_acc, h_next)


@numba.njit(cache=True)
def _integrate_nodes(par, kind, indptr, indices, wts, unit, deg, invn, al, be, ga, om2, y,
                     c1, c2, amp, freq, dt, n_steps, every, out):
    n = y.shape[0]
    acc = np.empty((n, 2))
    s1 = np.empty((n, 2))
    s2 = np.empty((n, 2))
    for step in range(n_steps + 1):
        if step % every == 0:
            if not np.max(np.abs(y)) < DIVERGENCE_BOUND:
                return step // every
            out[step // every] = y
        if step == n_steps:
            break
        t = step * dt
        z0 = amp * np.sin(freq * t)
        zm = amp * np.sin(freq * (t + dt / 2))
        z1 = amp * np.sin(freq * (t + dt))
        _stage_any(par, kind, 0, y, z0, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                   y, acc, s1, dt / 6, dt / 2)
        _stage_any(par, kind, 1, s1, zm, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                   y, acc, s2, dt / 3, dt / 2)
        _stage_any(par, kind, 1, s2, zm, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                   y, acc, s1, dt / 3, dt)
        _stage_any(par, kind, 2, s1, z1, al, be, ga, om2, c1, c2, indptr, indices, wts, unit, deg, invn,
                   acc, acc, y, dt / 6, 0.0)
    return -1


def integrate_large(network: Network, *, T: float, dt: float = 0.01, sample_every: int = 10,
                    parallel: bool = False, dtype: type = np.float64) -> BatchTrajectory:
    """The RK4 scheme of `integrate_batch` for one network with many nodes, node by node
    with CSR coupling (memory O(N + edges) plus the decimated output); `parallel` splits
    every stage over the cores.  Samples fall on every `sample_every`-th step, as in
    `integrate_batch`.  `dtype` is that of the stored
    samples only (the integration is in float64): np.float32 halves the output, which is
    most of the memory at N = 10^5 (2001 x 10^5 x 2 samples: 1.6 GB instead of 3.2 GB),
    at a relative rounding of 6e-8 per sample.

    Returns a BatchTrajectory with B = 1: x of shape (M, N, 2, 1).  The states of a
    diverged network are NaN from the first sample where that is seen."""
    n_steps, n_samples = steps(T, dt, sample_every)
    kind, c1, c2 = coefficients(network)
    indptr, indices, wts, deg, invn = graphs.csr_parts(network.adjacency)
    # int32 neighbour indices, and no weight loads on an unweighted graph: at N = 10^5 every
    # stage streams these arrays once (16 MB, now 4 MB), and the working set then fits in L3
    unit = bool(np.all(wts == 1.0))
    indices = indices.astype(np.int32) if network.N < 2**31 else indices
    amp, freq = drive(network.entrainment)
    out = sample_buffer((n_samples, network.N, 2), dtype)
    y = np.array(network.x0, dtype=float)
    # numba issue 8578: a cached function that calls a parallel one, loaded from the cache,
    # runs without numba's threading layer and segfaults, in the serial path too; asking for
    # the thread count starts the layer first
    numba.get_num_threads()
    bad_at = _integrate_nodes(bool(parallel), KIND_CODES[kind], indptr, indices, wts, unit, deg, invn,  # type: ignore[call-arg]
                              *(np.ascontiguousarray(getattr(network, p), dtype=float)
                                for p in ("alpha", "beta", "gamma")),
                              np.ascontiguousarray(network.omega, dtype=float) ** 2, y,
                              float(c1), float(c2), float(amp), float(freq), float(dt), n_steps, sample_every, out)
    if bad_at >= 0:
        out[bad_at:] = np.nan  # the samples the run never reached, too
    return BatchTrajectory(t=sample_times(n_samples, dt, sample_every), x=out[..., None],
                           diverged=np.array([bad_at >= 0]))
