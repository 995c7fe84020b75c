"""The cost of proofs on large sparse graphs (issue 32): `quad` with its spectrum proof, and
`quad --bounds proven`, against `hkbproof simulate` of the same graph for T = 20 in the same run.

Two families at 10^3, 10^4 and 10^5 nodes:
* random sparse graphs of mean degree 10 (`graphs.random_sparse_graph`): expanders, whose LDLᵀ
  factor fills in (about 0.1 N² nonzeros), so their spectrum proof is refused beyond its budget;
* tori (32², 100², 316²): small separators, the factor stays near N log N.

Each command runs as the installed console script; CPU time and peak RSS are those of the
process and the children it waited for (os.wait4), start-up included.

    python benchmarks/bench_large.py              # a table
    python benchmarks/bench_large.py --json       # last line: one JSON object
    python benchmarks/bench_large.py --sizes 1000 10000
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from bench_latency import _command  # the installed console script, as bench_latency runs it

from hkbproof.model import graphs
from hkbproof.simulation.integrate import MAX_OUTPUT_BYTES

NODE_PARAMS = {"alpha": 0.46, "beta": 1.16, "omega": 0.5}


_WRAPPER = ("import resource, subprocess, sys; p = subprocess.run(sys.argv[1:]); "
            "r = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(f'@usage {r.ru_utime + r.ru_stime} {r.ru_maxrss}', file=sys.stderr); sys.exit(p.returncode)")


def measure(args: list[str]) -> dict[str, object]:
    """CPU seconds, wall seconds, peak RSS (MB) and exit status of `hkbproof ARGS --format json`
    (a wrapper process reads the rusage of the command and of the children it waited for), with
    the status the JSON reports, or the last line of stderr."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _WRAPPER, *_command(), *args, "--format", "json"],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    usage = [line.split() for line in proc.stderr.splitlines() if line.startswith("@usage ")][-1]
    messages = [line for line in proc.stderr.splitlines() if not line.startswith("@usage ")]
    row: dict[str, object] = {"cpu_s": round(float(usage[1]), 2), "wall_s": round(wall, 2),
                              "peak_rss_mb": round(int(usage[2]) / 1024), "exit": proc.returncode}
    try:
        doc = json.loads(proc.stdout)
        row["status"] = doc.get("status")
        row["spectrum_verified"] = (doc.get("spectrum") or {}).get("verified")
    except json.JSONDecodeError:
        row["message"] = messages[-1] if messages else ""
    return row


def write_graph(path: Path, adjacency: sp.csr_array) -> None:
    """Node-link JSON with heterogeneous gamma (seed 0) and x0 on a small circle."""
    n = adjacency.shape[0]
    rng = np.random.default_rng(0)
    upper = sp.triu(adjacency, k=1).tocoo()
    nodes = [{"id": k, **NODE_PARAMS, "gamma": round(float(g), 4), "x0": [round(float(np.cos(k)), 4), 0.1]}
             for k, g in enumerate(rng.uniform(0.4, 0.7, n))]
    links = [{"source": int(i), "target": int(j), "weight": 1.0} for i, j in zip(upper.row, upper.col, strict=True)]
    path.write_text(json.dumps({"directed": False, "multigraph": False, "nodes": nodes, "edges": links}))


def output_step(n: int, T: float = 20.0) -> float:
    """The simulation's output step: 0.01 s, or the least multiple of it whose samples of n nodes fit
    in `simulate`'s output guard (MAX_OUTPUT_BYTES: at 10^5 nodes 0.02 s; DOP853 chooses its steps by
    its tolerances, the output step only sets where the dense output is read)."""
    k = 1
    while round(T / (0.01 * k)) * n * 2 * 8 > MAX_OUTPUT_BYTES:
        k += 1
    return 0.01 * k


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 10_000, 100_000])
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            k = round(np.sqrt(n))
            for family, adjacency in (("random, mean degree 10", graphs.random_sparse_graph(n, 10, seed=0)),
                                      (f"torus {k}x{k}", graphs.torus_graph(k))):
                path = Path(tmp) / "graph.json"
                write_graph(path, adjacency)
                coupling = ["--coupling", "fsc", "--c", "4"]
                dt = output_step(adjacency.shape[0])
                for name, cmd in (("simulate T=20", ["simulate", str(path), *coupling, "--T", "20", "--dt", str(dt)]),
                                  ("quad, given box", ["quad", str(path), *coupling, "--bounds", "3,2",
                                                       "--scan-points", "0"]),
                                  ("quad --bounds proven", ["quad", str(path), *coupling, "--bounds", "proven",
                                                            "--scan-points", "0"])):
                    row = measure(cmd)
                    row.update({"N": adjacency.shape[0], "family": family, "command": name})
                    rows.append(row)
                    if not args.json:
                        print(f"{family:24s} N={adjacency.shape[0]:6d} {name:22s} {row['cpu_s']:8.2f} s CPU "
                              f"{row['wall_s']:8.2f} s wall {row['peak_rss_mb']:6d} MB  status {row.get('status')}  "
                              "spectrum proven "
                              f"{row.get('spectrum_verified')}  exit {row['exit']} {row.get('message', '')}",
                              flush=True)
    print(json.dumps({"cores": os.cpu_count(), "rows": rows}) if args.json else "done")


if __name__ == "__main__":
    main()
