"""Latency of the certificate commands against a simulation of the same network (issue 29).

Each command runs as the installed console script in a subprocess, as a user runs it; its cost
is the CPU time of the whole process (user + system of the child, start-up included), and the
yardstick is `hkbproof simulate` of the same network at T = 200 measured in the same run, so
the ratios do not depend on the machine's speed that day.

    python benchmarks/bench_latency.py            # a table
    python benchmarks/bench_latency.py --json     # last line: one JSON object
    python benchmarks/bench_latency.py --only quad-paper5-given
    python benchmarks/bench_latency.py --repeat 5  # each row the median of 5 runs (default 3)

The targets are issue 29's; a row says whether it is met.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _command() -> list[str]:
    beside = Path(sys.executable).parent / "hkbproof"
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "hkbproof.cli"]


def cpu_of(args: list[str]) -> tuple[float, float, int]:
    """(CPU seconds of the child, wall seconds, exit status) of `hkbproof ARGS`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([*_command(), *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, proc.returncode


def seven_node_graph(path: Path) -> None:
    """A 7-node weighted graph whose file names no coupling (issue 29's `quad G.json`)."""
    rng = np.random.default_rng(29)
    n = 7
    adj = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or rng.random() < 0.4:
                adj[i, j] = adj[j, i] = round(float(rng.uniform(0.3, 1.5)), 2)
    nodes = [{"alpha": round(float(rng.uniform(0.2, 0.8)), 2), "beta": round(float(rng.uniform(0.3, 1.7)), 2),
              "gamma": 0.58, "omega": round(float(rng.uniform(0.2, 0.8)), 2),
              "x0": [round(float(rng.uniform(-1.5, 1.5)), 2), round(float(rng.uniform(-0.3, 0.3)), 2)]}
             for _ in range(n)]
    path.write_text(json.dumps({"adjacency": adj.tolist(), "nodes": nodes}))


def cases(graph: Path) -> list[dict[str, object]]:
    """(name, command, the network its yardstick simulates, target ratio or absolute seconds)."""
    return [
        {"name": "quad-paper5-given", "args": ["quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96"],
         "base": ["paper-5", "--c", "1.45"], "target_ratio": 2.0},
        {"name": "quad-G-no-coupling", "args": ["quad", str(graph), "--bounds", "4,2"],
         "base": [str(graph), "--coupling", "fsc", "--c", "1"], "target_ratio": 3.0},
        {"name": "quad-paper5-auto", "args": ["quad", "paper-5"], "base": ["paper-5"], "target_ratio": 4.0},
        {"name": "bounds-paper6-fsc", "args": ["bounds", "paper-6", "--coupling", "fsc", "--c", "0.15"],
         "base": ["paper-6", "--coupling", "fsc", "--c", "0.15"], "target_ratio": 2.0},
        {"name": "bounds-paper5-fsc", "args": ["bounds", "paper-5", "--coupling", "fsc", "--c", "1.45"],
         "base": ["paper-5", "--coupling", "fsc", "--c", "1.45"], "target_ratio": 2.0},
        {"name": "contraction-paper6", "args": ["contraction", "--N", "6", "--params", "paper-6", "--zmax",
                                                "3.577,2.315"],
         "base": ["paper-6"], "target_ratio": 3.0},
        {"name": "contraction-N1000", "args": ["contraction", "--N", "1000"], "base": None, "target_seconds": 5.0},
    ]


def measure(case: dict[str, object], repeat: int) -> dict[str, object]:
    """The case's CPU time and its ratio to the yardstick, each the median of `repeat` runs made
    in turns with the yardstick (the machine's speed drifts by 10-40 % within minutes; a ratio of
    two runs made one after the other drifts much less)."""
    cpus, ratios, bases, walls, codes = [], [], [], [], []
    for _ in range(repeat):
        cpu, wall, code = cpu_of([*case["args"], "--format", "json"])  # type: ignore[list-item]
        cpus.append(cpu)
        walls.append(wall)
        codes.append(code)
        if case.get("base") is not None:
            bases.append(cpu_of(["simulate", *case["base"], "--T", "200", "--format", "json"])[0])  # type: ignore[list-item]
            ratios.append(cpu / bases[-1])
    row: dict[str, object] = {"name": case["name"], "cpu_s": float(np.median(cpus)), "wall_s": float(np.median(walls)),
                              "exit": max(codes), "runs": repeat}
    if ratios:
        row |= {"simulate_cpu_s": float(np.median(bases)), "ratio": float(np.median(ratios)),
                "ratios": ratios, "target": case["target_ratio"]}
        row["met"] = row["ratio"] <= case["target_ratio"]  # type: ignore[operator]
    else:
        row |= {"target": case["target_seconds"]}
        row["met"] = row["cpu_s"] <= case["target_seconds"]  # type: ignore[operator]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--repeat", type=int, default=3, help="runs per case, in turns with its yardstick (median)")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        graph = Path(tmp) / "G.json"
        seven_node_graph(graph)
        for case in cases(graph):
            if args.only and case["name"] not in args.only:
                continue
            row = measure(case, args.repeat)
            rows.append(row)
            if not args.json:
                spread = (f" [{min(row['ratios']):.2f}-{max(row['ratios']):.2f}]"  # type: ignore[arg-type]
                          if "ratio" in row and args.repeat > 1 else "")
                what = (f"{row['ratio']:.2f}x{spread} simulate ({row['simulate_cpu_s']:.2f} s)" if "ratio" in row
                        else f"{row['cpu_s']:.2f} s")
                print(f"{case['name']:22s} {row['cpu_s']:7.2f} s CPU  {what:40s} target {row['target']}  "
                      f"{'met' if row['met'] else 'NOT met'}  (exit {row['exit']})", flush=True)
    summary = {"cores": os.cpu_count(), "rows": rows}
    print(json.dumps(summary) if args.json else f"{sum(bool(r['met']) for r in rows)} of {len(rows)} targets met")


if __name__ == "__main__":
    main()
