"""How much the phase metrics depend on the sampling of the record (issue 14, item 2).

Cells of every coupling (paper-6, node frequencies jittered by up to 10 %, entrainment with
A in [0, 1], w in [0.1, 1]) are each solved once by DOP853 at rtol 1e-12 (dense output),
and that one solution is read on several grids:

* the accurate grid, every 0.01 s over [0, T) (`simulate.record_times`, as `simulate`);
* the sweeps' record, every fifth step of dt = 0.01 (0.05 s over [0, T); T = 200: 4000
  samples, the paper's N_T = T / Delta T);
* every 0.1 s over [0, T);
* the record with the sample at t = T added, [0, T] (N_T + 1 samples: hkbproof's record
  until 2026-12-22);
* the other reading of the paper's N_T samples, (0, T]: the record shifted by one sample.

The metrics of `metrics.sync_metrics` (phases from the analytic signal of the whole record)
are computed on each grid; the table gives the largest difference over the cells, against
the accurate grid and against the record.  The integration error is far below these
differences (rtol 1e-12), so they are the sampling's alone.

Usage: python benchmarks/bench_sampling.py [--json] [--per-coupling 16] [--T 200]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from hkbproof import io
from hkbproof.model.couplings import FullState, HKBCoupling, NoCoupling, PartialState
from hkbproof.model.network import Entrainment, Network, vector_field
from hkbproof.simulation import metrics
from hkbproof.simulation.integrate import record_times

METRICS = ("rho_g_mean", "rho_g_std", "rho_k", "rho_E")
COUPLINGS = (NoCoupling(), FullState(c=0.15), PartialState(c1=0.3, c2=0.15), HKBCoupling(a=-1.0, b=-1.0, c=0.3))


def cells(per_coupling: int) -> list[Network]:
    base = io.load_network("paper-6")
    rng = np.random.default_rng(2026)
    return [base.replace(coupling=cp, omega=base.omega * rng.uniform(0.9, 1.1, base.N),
                         entrainment=Entrainment(amplitude=float(rng.uniform(0, 1)),
                                                 frequency=float(rng.uniform(0.1, 1))))
            for cp in COUPLINGS for _ in range(per_coupling)]


def grids(T: float) -> dict[str, np.ndarray]:
    record = record_times(T, 0.05)
    return {"accurate (0.01 s)": record_times(T, 0.01), "record (0.05 s)": record, "0.1 s": record_times(T, 0.1),
            "record on [0, T]": np.append(record, record.size * 0.05), "record on (0, T]": record + 0.05}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--per-coupling", type=int, default=16)
    ap.add_argument("--T", type=float, default=200.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    g = grids(args.T)
    worst = {ref: {name: dict.fromkeys(METRICS, 0.0) for name in g if name != ref}
             for ref in ("accurate (0.01 s)", "record (0.05 s)")}
    nets = cells(args.per_coupling)
    for net in nets:
        assert net.entrainment is not None
        sol = solve_ivp(vector_field(net), (0.0, args.T), net.x0.reshape(-1), method="DOP853", dense_output=True,
                        rtol=1e-12, atol=1e-14)
        got = {}
        for name, t in g.items():
            pos = sol.sol(t).T.reshape(t.size, net.N, 2)[:, :, 0]
            got[name] = metrics.sync_metrics(pos, theta_zeta=net.entrainment.frequency * t - np.pi / 2)
        for ref, table in worst.items():
            for name, row in table.items():
                for k in METRICS:
                    d = float(np.max(np.abs(np.asarray(getattr(got[name], k)) - np.asarray(getattr(got[ref], k)))))
                    row[k] = max(row[k], d)
    out = {"cells": len(nets), "T": args.T, "seconds": time.perf_counter() - t0,
           "samples": {name: int(t.size) for name, t in g.items()}, "max_abs_difference": worst}
    for ref, table in worst.items():
        print(f"\nagainst the {ref} grid, worst of {len(nets)} cells (four couplings), T = {args.T:g}:")
        print("| grid | samples | " + " | ".join(METRICS) + " |")
        print("|---|---|" + "---|" * len(METRICS))
        for name, row in table.items():
            print(f"| {name} | {g[name].size} | " + " | ".join(f"{row[k]:.1e}" for k in METRICS) + " |")
    print(f"\n{out['seconds']:.0f} s")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
