"""Benchmark of the batched sweep kernel against a solve_ivp loop and against dgemm.

In one run:
  (a) the 50 x 50 entrainment heatmap of the paper (fig. rhoEplotFSC: omega_zeta in [0.1, 1],
      A_zeta in [0, 1], paper-6, FSC c = 0.15, T = 200, dt = 0.01), rho_E and rho_g for every
      cell, through `hkbproof.executors.run_sweep` (kernel + metrics + chunk store); the JIT
      compile time is measured apart (a private numba cache folder forces a real compile), the
      unrolled kernel's compile for paper-6 too;
  (b) what a competent user writes: solve_ivp RK45 at default tolerances, a numpy right-hand
      side vectorised over nodes, t_eval on the 0.01 grid, the same metrics through
      `hkbproof.simulation.metrics.sync_metrics`, on 50 random cells, extrapolated to 2500;
  (c) numpy's dgemm throughput (2000 x 2000 matmul, best of 5);
  (d) a plain batch-innermost numba RK4 loop (state arrays [N, batch], batch innermost and
      vectorised, fastmath, the sine in the stages) on the same 2500 cells, integration only,
      beside the kernel the sweep runs (`spec.kernel_for`: the unrolled one here) and the
      general lanes kernel;
  (e) the same sweep on a Dask LocalCluster with 2 worker processes, checked equal to serial
      bit for bit;
  (f) lambda_2 and lambda_N of L_N for the 316 x 316 torus (graphs.lambda_extremes).
Timings of a few seconds, (a), (b), the integration alone and the metrics alone, are the best
of REPEATS = 3 runs each (the machine is shared; one run can take twice as long as the next),
and the integration alone writes into memory it has touched before, as the sweep does
(`spec.compute_chunk`); the first touch of that memory, with np.empty and with
`kernels.sample_buffer`, is timed apart.
It prints (b)/(a), the integration's useful flop rate as a fraction of (c), the metrics'
share of (a) (timed alone, and timed with the store's writes inside the fastest run of (a)),
and times one network of N = 10^5 nodes (sparse random graph, mean degree 10, T = 200, float32
samples every 0.1 s) in a subprocess so that its peak memory is its own.

Useful flops are counted from the formulas, per member and RK4 step, with N nodes of degree
d_i: each right-hand side costs 10 per node for eq. hkbInternalDynamics + zeta
(alpha p^2: 2, beta v^2: 2, +, -gamma, *v, omega^2 p, -, +zeta) and, for FSC (eq. gsldc),
4 d_i + 10 per node (two components: 2 d_i for sum_j a_ij x_j, 2 for deg_i x_i - sum,
2 for the scaling by c/N_i, 1 to add it); RK4 combines stages with 14 flops per state
component; zeta(t) = A sin(w t) at three times costs 9 (w t, sin, A *: sin counted as ONE
flop, which undercounts).  So a step costs 4 sum_i (20 + 4 d_i) + 28 N + 9 flops; 1137 for
paper-6.  Divergence checks, the sine re-seeding and the phasor rotation are not counted.

Usage: python benchmarks/bench_sweep.py [--json] [--cells 50] [--use-cache] [--large-n 100000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

if __name__ == "__main__" and "--use-cache" not in sys.argv and "--large-only" not in sys.argv:
    # a fresh cache folder, so that the first call really compiles (the JIT time reported)
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="hkbproof-bench-numba-")

import numba
import numpy as np
from scipy.integrate import solve_ivp

from hkbproof import io
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState
from hkbproof.model.network import Entrainment, Network
from hkbproof.simulation import metrics
from hkbproof.simulation.integrate import record_times
from hkbproof.sweep import executors, kernels, kernels_large, metrics_batch
from hkbproof.sweep import spec as sweep

REPEATS = 3  # best of three for every timing of a few seconds (the machine is shared)
SPEC = {
    "network": "paper-6", "coupling": {"kind": "fsc", "c": 0.15},
    "sweep": {"omega_zeta": {"start": 0.1, "stop": 1.0, "num": 50}, "A_zeta": {"start": 0.0, "stop": 1.0, "num": 50}},
    "T": 200.0, "dt": 0.01, "sample_every": 5, "metrics": ["rho_E", "rho_g_mean", "rho_g_std"], "chunk_size": 512,
}


def flops_per_step(adjacency: object, n: int) -> int:
    deg = np.diff(kernels.sp.csr_array(adjacency).indptr)
    return int(4 * np.sum(20 + 4 * deg) + 28 * n + 9)


def dgemm_gflops(n: int = 2000, repeats: int = 5) -> float:
    rng = np.random.default_rng(0)
    a, b = rng.random((n, n)), rng.random((n, n))
    a @ b
    best = min(_timed(lambda: a @ b) for _ in range(repeats))
    return 2 * n**3 / best / 1e9


def vector_instructions(kernel: object) -> dict[str, int]:
    """Floating-point arithmetic instructions of a compiled batch kernel, packed (pd: across
    lanes, with their register widths) against scalar (sd), counted in numba's inspect_asm."""
    asm = "\n".join(kernel.inspect_asm().values())  # type: ignore[attr-defined]
    found = re.findall(r"\sv(?:fn?m(?:add|sub)\d{3}|mul|add|sub|div)(pd|sd)\s+[^\n]*?%([xyz]mm)", asm)
    out = {"asm_scalar_sd": sum(1 for kind, _ in found if kind == "sd")}
    for width in ("xmm", "ymm", "zmm"):
        out[f"asm_packed_pd_{width}"] = sum(1 for kind, reg in found if kind == "pd" and reg == width)
    return out


def first_touch(shape: tuple[int, ...]) -> dict[str, float]:
    """Seconds to allocate and first touch the samples of (a) (about 500 MB) with np.empty,
    which asks for transparent huge pages, and with `kernels.sample_buffer` (ordinary pages)."""
    def touch(alloc) -> None:  # type: ignore[no-untyped-def]
        alloc(shape).fill(0.0)
    return {"first_touch_np_empty_s": _timed(lambda: touch(np.empty)),
            "first_touch_sample_buffer_s": _timed(lambda: touch(kernels.sample_buffer))}


def slow_length_cost(traj: kernels.BatchTrajectory, freq: np.ndarray, keep: tuple[str, ...],
                     cells: int = 512) -> dict[str, float]:
    """What a record length without a fast FFT costs: the metrics of the first `cells` records
    at their length (4000 at T = 200, 5-smooth: FFTs of that length) against the same records
    with one sample more (4001, a prime: the exact embedded transform of `hilbert_along_time`,
    what the records of 4001 samples over [0, T] needed until 2026-12-22), alternated, best of
    REPEATS."""
    m = traj.t.size
    rec = traj.records[:cells]  # record-major, as the kernels write them
    longer = np.concatenate([rec, rec[..., -1:]], axis=-1)  # timing only: any sample does
    runs: dict[int, list[float]] = {m: [], m + 1: []}
    for _ in range(REPEATS):
        for length, arr in ((m, rec), (m + 1, longer)):
            one = kernels.BatchTrajectory(t=np.arange(length) * (traj.t[1] - traj.t[0]), x=arr.transpose(3, 1, 2, 0),
                                          diverged=traj.diverged[:cells])
            runs[length].append(_timed(lambda: metrics_batch.batch_metrics(one, freq[:cells], keep)))  # noqa: B023
    return {"slow_length_cells": cells, "record_length": m, "slow_length": m + 1,
            "metrics_record_length_s": min(runs[m]), "metrics_slow_length_s": min(runs[m + 1]),
            "slow_length_cost_ratio": min(runs[m + 1]) / min(runs[m])}


def _timed(f) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def sweep_in_parts(plan: sweep.SweepPlan) -> tuple[float, dict[str, float], executors.SweepResult]:
    """One serial `run_sweep` of `plan` into a temporary folder: (its time, the time it spent in
    its parts, the result).  The parts are timed inside that same run by wrapping, for its
    duration, the functions the sweep calls for them: "metrics" every `batch_metrics` call of
    `spec.compute_chunk`, "store" every file the store writes and the assembly of sweep.npz.
    Only the outermost call of a part counts (`assemble` writes through the other two)."""
    parts = {"metrics": 0.0, "store": 0.0}
    depth = {"metrics": 0, "store": 0}

    def timed(f: Any, part: str) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            depth[part] += 1
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                depth[part] -= 1
                if depth[part] == 0:
                    parts[part] += time.perf_counter() - t0
        return wrapper

    wrapped = [(sweep, "batch_metrics", "metrics"), (executors, "write_atomic", "store"),
               (executors, "_npz_bytes", "store"), (executors, "assemble", "store")]
    originals = [getattr(module, name) for module, name, _ in wrapped]
    try:
        for module, name, part in wrapped:
            setattr(module, name, timed(getattr(module, name), part))
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = executors.run_sweep(plan, Path(tmp), executor="serial")
            total = time.perf_counter() - t0
    finally:
        for (module, name, _), f in zip(wrapped, originals, strict=True):
            setattr(module, name, f)
    return total, parts, res


def baseline_cell(net: Network, amp: float, freq: float, T: float, dt: float) -> None:
    """One cell the way a careful numpy user would do it."""
    ln = np.asarray(net.coupling_matrix)
    c = net.coupling.c  # type: ignore[union-attr]
    al, be, ga, om2 = net.alpha, net.beta, net.gamma, net.omega**2
    n = net.N

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        p, v = y[:n], y[n:]
        dv = -(al * p * p + be * v * v - ga) * v - om2 * p + amp * np.sin(freq * t) - c * (ln @ v)
        return np.concatenate([v - c * (ln @ p), dv])

    t_eval = record_times(T, dt)
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([net.x0[:, 0], net.x0[:, 1]]), t_eval=t_eval)
    m = metrics.sync_metrics(sol.y[:n].T, theta_zeta=freq * t_eval - np.pi / 2)
    _ = (m.rho_g_mean, m.rho_g_std, m.rho_E)


@numba.njit(fastmath=True, parallel=True)
def _plain_rk4(ln, al, be, ga, om2, c, amp, freq, p0, v0, dt, n_steps):  # type: ignore[no-untyped-def]
    """(d): what a numba user writes first: [N, B] states, batch innermost, sine per stage."""
    n, b = p0.shape
    p, v = p0.copy(), v0.copy()
    kp = np.empty((4, n, b))
    kv = np.empty((4, n, b))
    for step in range(n_steps):
        t = step * dt
        for s in range(4):
            h = 0.0 if s == 0 else (dt / 2 if s < 3 else dt)
            ps = p if s == 0 else p + h * kp[s - 1]
            vs = v if s == 0 else v + h * kv[s - 1]
            for i in numba.prange(n):
                for w in range(b):
                    lp = 0.0
                    lv = 0.0
                    for j in range(n):
                        lp += ln[i, j] * ps[j, w]
                        lv += ln[i, j] * vs[j, w]
                    x, y = ps[i, w], vs[i, w]
                    kp[s, i, w] = y - c[w] * lp
                    kv[s, i, w] = (-(al[i, w] * x * x + be[i, w] * y * y - ga[i, w]) * y - om2[i, w] * x
                                   + amp[w] * np.sin(freq[w] * (t + h)) - c[w] * lv)
        p = p + dt / 6 * (kp[0] + 2 * kp[1] + 2 * kp[2] + kp[3])
        v = v + dt / 6 * (kv[0] + 2 * kv[1] + 2 * kv[2] + kv[3])
    return p, v


def plain_loop_s(batch: kernels.Batch, ln: np.ndarray, T: float, dt: float) -> float:
    """(d) on the batch: integration time (compiled on a short run first)."""
    args = (ln, batch.alpha, batch.beta, batch.gamma, batch.omega**2, batch.coef1, batch.amplitude, batch.frequency,
            np.ascontiguousarray(batch.x0[:, 0]), np.ascontiguousarray(batch.x0[:, 1]), dt)
    _plain_rk4(*args, 2)
    return _timed(lambda: _plain_rk4(*args, round(T / dt)))


def torus(k: int) -> kernels.sp.csr_array:
    """The k x k torus (4-regular; lambda_2 of L_N = (1 - cos(2 pi / k)) / 2)."""
    idx = np.arange(k * k).reshape(k, k)
    i = np.r_[idx.ravel(), idx.ravel()]
    j = np.r_[np.roll(idx, 1, 0).ravel(), np.roll(idx, 1, 1).ravel()]
    a = kernels.sp.coo_array((np.ones(i.size), (i, j)), shape=(k * k, k * k)).tocsr()
    return kernels.sp.csr_array(((a + a.T) > 0).astype(float))


def dask_run(plan: sweep.SweepPlan, serial: executors.SweepResult) -> dict[str, float]:
    """(e): the sweep on a LocalCluster of 2 worker processes, one thread each."""
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = executors.run_sweep(plan, Path(tmp), executor="dask", scheduler=cluster.scheduler_address)
        secs = time.perf_counter() - t0
    diff = max(float(np.nanmax(np.abs(res.data[k] - serial.data[k]))) for k in serial.data)
    same = all(np.array_equal(res.data[k], serial.data[k], equal_nan=True) for k in serial.data)
    return {"dask_s": secs, "dask_cells_per_s": plan.n_cells / secs, "dask_equals_serial": bool(same),
            "dask_max_abs_difference": diff}


def large_run(n: int) -> dict[str, float]:
    """N nodes, mean degree 10, FSC c = 0.15, T = 200, float32 output every 0.1 s, the
    node-parallel stages (own process)."""
    seed = 0
    adj = graphs.random_sparse_graph(n, 10, seed=seed)  # every node has a neighbour (N_i > 0)
    rng = np.random.default_rng(1)
    net = Network(adjacency=adj, alpha=rng.uniform(0.17, 0.76, n), beta=rng.uniform(0.31, 1.73, n),
                  gamma=rng.uniform(0.56, 1.86, n), omega=rng.uniform(0.31, 0.85, n),
                  x0=rng.uniform(-1.5, 1.5, (n, 2)), coupling=FullState(c=0.15),
                  entrainment=Entrainment(amplitude=0.2, frequency=0.5))
    t0 = time.perf_counter()
    kernels_large.integrate_large(net, T=1.0, dt=0.01, parallel=True, dtype=np.float32)
    jit = time.perf_counter() - t0
    t0 = time.perf_counter()
    traj = kernels_large.integrate_large(net, T=200.0, dt=0.01, sample_every=10, parallel=True, dtype=np.float32)
    secs = time.perf_counter() - t0
    flops = flops_per_step(adj, n) * kernels.steps(200.0, 0.01, 10)[0]
    return {"large_N": n, "large_graph_seed": seed, "large_edges": int(adj.nnz // 2), "large_s": secs,
            "large_jit_s": jit, "large_gflops": flops / secs / 1e9, "large_diverged": bool(traj.diverged[0]),
            "large_output_mb": traj.x.nbytes / 2**20,
            "large_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    ap.add_argument("--cells", type=int, default=50, help="baseline sample size (default 50)")
    ap.add_argument("--use-cache", action="store_true", help="use the package's numba cache (JIT time = load time)")
    ap.add_argument("--large-n", type=int, default=100_000, help="nodes of the large network (default 10^5)")
    ap.add_argument("--large-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.large_only:
        print(json.dumps(large_run(args.large_n)))
        return
    out: dict[str, object] = {}
    load_at_start = os.getloadavg()[0]
    plan = sweep.plan_sweep(SPEC)
    base = io.load_network("paper-6").replace(coupling=FullState(c=0.15))

    # JIT: compile the kernels and the metrics on a tiny batch (a private cache folder unless --use-cache)
    tiny = kernels.batch_from_networks([base.replace(entrainment=Entrainment(amplitude=0.5, frequency=0.5))])
    out["jit_s"] = _timed(lambda: metrics_batch.batch_metrics(kernels.integrate_batch(tiny, T=1.0, dt=0.01),
                                                      tiny.frequency, ("rho_E", "rho_g_mean")))
    kernel = sweep.kernel_for(plan)  # the kernel the sweep runs: unrolled for this graph and work
    out["sweep_kernel"] = kernel
    out["jit_unrolled_s"] = _timed(lambda: kernels.integrate_batch(tiny, T=1.0, dt=0.01, kernel="unrolled"))

    if not args.use_cache:  # inspection needs code compiled in this process
        out.update(vector_instructions(kernels.compiled_kernel(tiny.adjacency, tiny.kind, kernel)))

    # (a) the heatmap end to end, then the kernel alone for the flop rate; every short timing is
    # the best of REPEATS runs (the machine is shared: one run can be twice as slow as the next)
    sweeps = [sweep_in_parts(plan) for _ in range(REPEATS)]
    res = sweeps[-1][2]
    fastest = min(sweeps, key=lambda run: run[0])
    out["kernel_s"], out["kernel_runs_s"] = fastest[0], [run[0] for run in sweeps]
    out["metrics_in_sweep_s"], out["store_in_sweep_s"] = fastest[1]["metrics"], fastest[1]["store"]
    out["metrics_and_store_share_in_sweep"] = (fastest[1]["metrics"] + fastest[1]["store"]) / fastest[0]
    out["serial_cells_per_s"] = plan.n_cells / out["kernel_s"]  # type: ignore[operator]
    assert res.status.sum() == 0 and np.isfinite(res.data["rho_E"]).all()
    vals = plan.cell_values(0, plan.n_cells)
    nets = [base.replace(entrainment=Entrainment(amplitude=a, frequency=w))
            for w, a in zip(vals["omega_zeta"], vals["A_zeta"], strict=True)]
    batch = kernels.batch_from_networks(nets)
    grid: dict[str, Any] = {"T": plan.T, "dt": plan.dt, "sample_every": plan.sample_every}  # the record of SPEC
    memory = kernels.sample_buffer(kernels.sample_shape(batch, **grid))
    runs = [_timed(lambda: kernels.integrate_batch(batch, **grid, buffer=memory, kernel=kernel))
            for _ in range(REPEATS)]  # the first run also first-touches the memory; the sweep reuses its memory
    out["integration_only_s"], out["integration_runs_s"] = min(runs), runs
    traj = kernels.integrate_batch(batch, **grid, buffer=memory, kernel=kernel)
    lanes_runs = [_timed(lambda: kernels.integrate_batch(batch, **grid, buffer=memory))
                  for _ in range(REPEATS)]
    out["integration_lanes_s"], out["integration_lanes_runs_s"] = min(lanes_runs), lanes_runs
    # the metrics timed on their own (a difference of two runs of the integration is noise)
    keep = tuple(SPEC["metrics"])  # type: ignore[arg-type]
    out["metrics_only_s"] = min(_timed(lambda: metrics_batch.batch_metrics(traj, batch.frequency, keep))
                                for _ in range(REPEATS))
    out.update(slow_length_cost(traj, batch.frequency, keep))
    out.update(first_touch(kernels.sample_shape(batch, **grid)))
    out["metrics_and_store_s"] = out["kernel_s"] - out["integration_only_s"]  # type: ignore[operator]
    fps = flops_per_step(base.adjacency, base.N)
    out["flops_per_member_step"] = fps
    out["kernel_gflops"] = fps * kernels.steps(**grid)[0] * plan.n_cells / out["integration_only_s"] / 1e9  # type: ignore[operator]
    out["integration_gflops"] = out["kernel_gflops"]  # the same figure, under the name it is read by
    out["metrics_share"] = out["metrics_only_s"] / out["kernel_s"]  # type: ignore[operator]
    out["plain_loop_s"] = plain_loop_s(batch, np.asarray(base.coupling_matrix), plan.T, plan.dt)

    # (b) the solve_ivp loop on a random sample of cells
    rng = np.random.default_rng(0)
    sample = rng.choice(plan.n_cells, size=args.cells, replace=False)
    def loop() -> None:
        for k in sample:
            baseline_cell(base, float(vals["A_zeta"][k]), float(vals["omega_zeta"][k]), plan.T, plan.dt)
    out["baseline_sample_s"] = min(_timed(loop) for _ in range(REPEATS))
    out["baseline_cells"] = args.cells
    out["baseline_extrapolated_s"] = out["baseline_sample_s"] * plan.n_cells / args.cells  # type: ignore[operator]

    # (c) dgemm
    out["dgemm_gflops"] = dgemm_gflops()
    out["ratio_vs_solve_ivp"] = out["baseline_extrapolated_s"] / out["kernel_s"]  # type: ignore[operator]
    out["fraction_of_dgemm"] = out["kernel_gflops"] / out["dgemm_gflops"]  # type: ignore[operator]
    out["fraction_of_dgemm_integration"] = out["fraction_of_dgemm"]
    out.update(dask_run(plan, res))
    t0 = time.perf_counter()
    lam2, lam_n = graphs.lambda_extremes(torus(316))
    out["torus316_lambda_s"] = time.perf_counter() - t0
    out["torus316_lambda2"], out["torus316_lambdaN"] = lam2, lam_n

    # the large network in its own process (peak memory of that run alone)
    child = subprocess.run([sys.executable, __file__, "--large-only", "--large-n", str(args.large_n)],
                           capture_output=True, text=True, check=True, env={**os.environ})
    out.update(json.loads(child.stdout.strip().splitlines()[-1]))
    out["machine"] = {"cpu": _cpu_model(), "llvm_cpu": _llvm_cpu(), "avx512f": "avx512f" in _cpuinfo("flags").split(),
                      "cores": os.cpu_count(), "numba": numba.__version__,
                      "numpy": np.__version__, "python": platform.python_version(),
                      "numba_threads": numba.get_num_threads(), "load_avg_1min": os.getloadavg()[0],
                      "load_avg_at_start": load_at_start, "fft": _fft_build()}

    print(f"JIT compile (first call{'' if not args.use_cache else ', cache'}): {out['jit_s']:.1f} s, "
          f"the unrolled kernel for paper-6 {out['jit_unrolled_s']:.1f} s; the sweep runs {kernel}")
    print(f"(a) kernel heatmap 50x50, T = 200, dt = 0.01, rho_E + rho_g: {out['kernel_s']:.2f} s "
          f"(integration alone {out['integration_only_s']:.2f} s, metrics alone {out['metrics_only_s']:.2f} s)")
    print(f"(b) solve_ivp RK45 loop: {out['baseline_sample_s']:.2f} s for {args.cells} cells -> "
          f"{out['baseline_extrapolated_s']:.1f} s for 2500")
    print(f"(c) dgemm 2000x2000: {out['dgemm_gflops']:.1f} GFLOP/s on {out['machine']['cpu']} "
          f"({out['machine']['llvm_cpu']}, AVX-512 {'yes' if out['machine']['avx512f'] else 'no'}); "
          f"FFTs: {out['machine']['fft']}")
    if "asm_scalar_sd" in out:
        print(f"kernel asm: packed double arithmetic xmm {out['asm_packed_pd_xmm']}, ymm {out['asm_packed_pd_ymm']}, "
              f"zmm {out['asm_packed_pd_zmm']}; scalar {out['asm_scalar_sd']}")
    print(f"first touch of the {kernels.sample_shape(batch, **grid)} samples: np.empty "
          f"{out['first_touch_np_empty_s']:.2f} s, kernels.sample_buffer {out['first_touch_sample_buffer_s']:.2f} s")
    print(f"(d) plain batch-innermost numba loop, integration only: {out['plain_loop_s']:.2f} s "
          f"(the kernel: {out['integration_only_s']:.2f} s; the lanes kernel: {out['integration_lanes_s']:.2f} s)")
    print(f"(e) Dask LocalCluster, 2 workers: {out['dask_s']:.2f} s = {out['dask_cells_per_s']:.0f} cells/s "
          f"(serial {out['serial_cells_per_s']:.0f} cells/s), equal to serial bit for bit: {out['dask_equals_serial']} "
          f"(max difference {out['dask_max_abs_difference']:.2g})")
    print(f"(f) 316 x 316 torus: lambda_2 = {out['torus316_lambda2']:.10g}, lambda_N = {out['torus316_lambdaN']:.10g} "
          f"in {out['torus316_lambda_s']:.1f} s")
    print(f"ratio (b)/(a): {out['ratio_vs_solve_ivp']:.1f}   (target >= 80)")
    print(f"integration useful rate: {out['integration_gflops']:.2f} GFLOP/s ({fps} flops per member-step) = "
          f"{100 * out['fraction_of_dgemm_integration']:.0f} % of dgemm   (target >= 30 %)")  # type: ignore[operator]
    print(f"metrics (timed alone): {100 * out['metrics_share']:.0f} % of (a)   (target <= 25 %)")  # type: ignore[operator]
    print(f"metrics and store inside (a): {out['metrics_in_sweep_s']:.3f} s + {out['store_in_sweep_s']:.3f} s = "
          f"{100 * out['metrics_and_store_share_in_sweep']:.1f} % of (a)   (target <= 25 %)")  # type: ignore[operator]
    print(f"metrics of {out['slow_length_cells']} cells: {out['metrics_record_length_s']:.3f} s on their "
          f"{out['record_length']} samples, {out['metrics_slow_length_s']:.3f} s on {out['slow_length']} "
          f"({out['slow_length_cost_ratio']:.2f}x)")
    print(f"N = {out['large_N']} ({out['large_edges']} edges), T = 200: {out['large_s']:.1f} s, "
          f"{out['large_gflops']:.2f} GFLOP/s, peak RSS {out['large_peak_rss_mb']:.0f} MB")
    if args.json:
        print(json.dumps(out))


def _cpuinfo(field: str) -> str:
    """The first value of `field` in /proc/cpuinfo ("" where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(field):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _cpu_model() -> str:
    return _cpuinfo("model name") or platform.processor()


def _fft_build() -> str:
    """The FFT build the metrics run: rocket-fft's version and its native library (avx2 or generic)."""
    import importlib.metadata

    from rocket_fft import _native  # the build it loaded is named only there

    return f"rocket-fft {importlib.metadata.version('rocket-fft')} {_native.SIMD}"


def _llvm_cpu() -> str:
    """The CPU generation numba compiles for (the model name of a VM often says only "AMD EPYC")."""
    import llvmlite.binding

    return str(llvmlite.binding.get_host_cpu_name())


if __name__ == "__main__":
    main()
