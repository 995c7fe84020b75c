"""Benchmark of the batched sweep kernel against a solve_ivp loop and against dgemm.

In one run:
  (a) the 50 x 50 entrainment heatmap of the paper (fig. rhoEplotFSC: omega_zeta in [0.1, 1],
      A_zeta in [0, 1], paper-6, FSC c = 0.15, T = 200, dt = 0.01), rho_E and rho_g for every
      cell, through `hkbproof.executors.run_sweep` (kernel + metrics + chunk store); the JIT
      compile time is measured apart (a private numba cache folder forces a real compile);
  (b) what a competent user writes: solve_ivp RK45 at default tolerances, a numpy right-hand
      side vectorised over nodes, t_eval on the 0.01 grid, the same metrics through
      `hkbproof.metrics.sync_metrics`, on 50 random cells, extrapolated to 2500;
  (c) numpy's dgemm throughput (2000 x 2000 matmul, best of 5).
It prints (b)/(a) and the kernel's useful flop rate as a fraction of (c), and times one
network of N = 10^4 nodes (sparse random graph, mean degree 10, T = 200) in a subprocess so
that its peak memory is its own.

Useful flops are counted from the formulas, per member and RK4 step, with N nodes of degree
d_i: each right-hand side costs 10 per node for eq. hkbInternalDynamics + zeta
(alpha p^2: 2, beta v^2: 2, +, -gamma, *v, omega^2 p, -, +zeta) and, for FSC (eq. gsldc),
4 d_i + 10 per node (two components: 2 d_i for sum_j a_ij x_j, 2 for deg_i x_i - sum,
2 for the scaling by c/N_i, 1 to add it); RK4 combines stages with 14 flops per state
component; zeta(t) = A sin(w t) at three times costs 9 (w t, sin, A *: sin counted as ONE
flop, which undercounts).  So a step costs 4 sum_i (20 + 4 d_i) + 28 N + 9 flops; 1137 for
paper-6.  Divergence checks, the sine re-seeding and the phasor rotation are not counted.

Usage: python benchmarks/bench_sweep.py [--json] [--cells 50] [--use-cache]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __name__ == "__main__" and "--use-cache" not in sys.argv and "--large-only" not in sys.argv:
    # a fresh cache folder, so that the first call really compiles (the JIT time reported)
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="hkbproof-bench-numba-")

import numba
import numpy as np
from scipy.integrate import solve_ivp

from hkbproof import executors, graphs, io, kernels, kernels_large, metrics, metrics_batch, sweep
from hkbproof.couplings import FullState
from hkbproof.model import Entrainment, Network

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


def _timed(f) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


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

    t_eval = np.arange(round(T / dt) + 1) * dt
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([net.x0[:, 0], net.x0[:, 1]]), t_eval=t_eval)
    m = metrics.sync_metrics(sol.y[:n].T, theta_zeta=freq * t_eval - np.pi / 2)
    _ = (m.rho_g_mean, m.rho_g_std, m.rho_E)


def large_run() -> dict[str, float]:
    """N = 10^4, mean degree 10, FSC c = 0.15, T = 200, output every 0.1 s (own process)."""
    n = 10_000
    seed = 0
    adj = graphs.random_sparse_graph(n, 10, seed=seed)  # every node has a neighbour (N_i > 0)
    rng = np.random.default_rng(1)
    net = Network(adjacency=adj, alpha=rng.uniform(0.17, 0.76, n), beta=rng.uniform(0.31, 1.73, n),
                  gamma=rng.uniform(0.56, 1.86, n), omega=rng.uniform(0.31, 0.85, n),
                  x0=rng.uniform(-1.5, 1.5, (n, 2)), coupling=FullState(c=0.15),
                  entrainment=Entrainment(amplitude=0.2, frequency=0.5))
    t0 = time.perf_counter()
    kernels_large.integrate_large(net, T=1.0, dt=0.01)
    jit = time.perf_counter() - t0
    t0 = time.perf_counter()
    traj = kernels_large.integrate_large(net, T=200.0, dt=0.01, sample_every=10)
    secs = time.perf_counter() - t0
    flops = flops_per_step(adj, n) * 20_000
    return {"large_N": n, "large_graph_seed": seed, "large_edges": int(adj.nnz // 2), "large_s": secs,
            "large_jit_s": jit, "large_gflops": flops / secs / 1e9, "large_diverged": bool(traj.diverged[0]),
            "large_output_mb": traj.x.nbytes / 2**20,
            "large_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    ap.add_argument("--cells", type=int, default=50, help="baseline sample size (default 50)")
    ap.add_argument("--use-cache", action="store_true", help="use the package's numba cache (JIT time = load time)")
    ap.add_argument("--large-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.large_only:
        print(json.dumps(large_run()))
        return
    out: dict[str, object] = {}
    plan = sweep.plan_sweep(SPEC)
    base = io.load_network("paper-6").replace(coupling=FullState(c=0.15))

    # JIT: compile the kernel and the metrics on a tiny batch (a private cache folder unless --use-cache)
    tiny = kernels.batch_from_networks([base.replace(entrainment=Entrainment(amplitude=0.5, frequency=0.5))])
    out["jit_s"] = _timed(lambda: metrics_batch.batch_metrics(kernels.integrate_batch(tiny, T=1.0, dt=0.01),
                                                      tiny.frequency, ("rho_E", "rho_g_mean")))

    # (a) the heatmap end to end, then the kernel alone for the flop rate
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = executors.run_sweep(plan, Path(tmp), executor="serial")
        out["kernel_s"] = time.perf_counter() - t0
    assert res.status.sum() == 0 and np.isfinite(res.data["rho_E"]).all()
    vals = plan.cell_values(0, plan.n_cells)
    nets = [base.replace(entrainment=Entrainment(amplitude=a, frequency=w))
            for w, a in zip(vals["omega_zeta"], vals["A_zeta"], strict=True)]
    batch = kernels.batch_from_networks(nets)
    out["integration_only_s"] = _timed(lambda: kernels.integrate_batch(batch, T=200.0, dt=0.01, sample_every=5))
    out["metrics_and_store_s"] = out["kernel_s"] - out["integration_only_s"]  # type: ignore[operator]
    fps = flops_per_step(base.adjacency, base.N)
    out["flops_per_member_step"] = fps
    out["kernel_gflops"] = fps * 20_000 * plan.n_cells / out["integration_only_s"] / 1e9  # type: ignore[operator]

    # (b) the solve_ivp loop on a random sample of cells
    rng = np.random.default_rng(0)
    sample = rng.choice(plan.n_cells, size=args.cells, replace=False)
    t0 = time.perf_counter()
    for k in sample:
        baseline_cell(base, float(vals["A_zeta"][k]), float(vals["omega_zeta"][k]), 200.0, 0.01)
    out["baseline_sample_s"] = time.perf_counter() - t0
    out["baseline_cells"] = args.cells
    out["baseline_extrapolated_s"] = out["baseline_sample_s"] * plan.n_cells / args.cells  # type: ignore[operator]

    # (c) dgemm
    out["dgemm_gflops"] = dgemm_gflops()
    out["ratio_vs_solve_ivp"] = out["baseline_extrapolated_s"] / out["kernel_s"]  # type: ignore[operator]
    out["fraction_of_dgemm"] = out["kernel_gflops"] / out["dgemm_gflops"]  # type: ignore[operator]

    # N = 10^4 in its own process (peak memory of that run alone)
    child = subprocess.run([sys.executable, __file__, "--large-only"], capture_output=True, text=True, check=True,
                           env={**os.environ})
    out.update(json.loads(child.stdout.strip().splitlines()[-1]))
    out["machine"] = {"cpu": _cpu_model(), "cores": os.cpu_count(), "numba": numba.__version__,
                      "numpy": np.__version__, "python": platform.python_version(),
                      "numba_threads": numba.get_num_threads(), "load_avg_1min": os.getloadavg()[0]}

    print(f"JIT compile (first call{'' if not args.use_cache else ', cache'}): {out['jit_s']:.1f} s")
    print(f"(a) kernel heatmap 50x50, T = 200, dt = 0.01, rho_E + rho_g: {out['kernel_s']:.2f} s "
          f"(integration {out['integration_only_s']:.2f} s, metrics + store {out['metrics_and_store_s']:.2f} s)")
    print(f"(b) solve_ivp RK45 loop: {out['baseline_sample_s']:.2f} s for {args.cells} cells -> "
          f"{out['baseline_extrapolated_s']:.1f} s for 2500")
    print(f"(c) dgemm 2000x2000: {out['dgemm_gflops']:.1f} GFLOP/s")
    print(f"ratio (b)/(a): {out['ratio_vs_solve_ivp']:.1f}   (target >= 40)")
    print(f"kernel useful rate: {out['kernel_gflops']:.2f} GFLOP/s ({fps} flops per member-step) = "
          f"{100 * out['fraction_of_dgemm']:.0f} % of dgemm   (target >= 25 %)")  # type: ignore[operator]
    print(f"N = 10^4 ({out['large_edges']} edges), T = 200: {out['large_s']:.1f} s, "
          f"{out['large_gflops']:.2f} GFLOP/s, peak RSS {out['large_peak_rss_mb']:.0f} MB")
    if args.json:
        print(json.dumps(out))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    main()
