"""Timing of `hkbproof bounds` (issue 11): the proven invariant sets of the paper's cases and
of a random 50-node graph, in process, each proof on its own (both cores available).

Cases: paper-6 under FSC c = 0.15, PSC c1 = c2 = 0.15 and HKB a = b = -1, c = 0.15 (the
paper's Table 4 couplings), paper-5 under FSC c = 1.45 (the QUAD example), paper-6 under the
strong FSC of the contraction analysis (c = 1, 1.5, 2, 3), and a random
50-node graph (graphs.random_sparse_graph(50, 6, seed=5), weights uniform in (0.2, 2),
node parameters uniform in alpha [0.2, 0.8], beta [0.5, 1.5], gamma [0.4, 1.2],
omega [0.4, 0.9]) under FSC c = 0.15, PSC c1 = c2 = 0.15 and FSC c = 0.5.  For each: the
seconds of `bounds.prove_bounds`, whether it proved a set, the method, the proven box and
the sup of one DOP853 run from x0 (T = 200) beside it, and the velocity strip's bound where
the coupling aligns velocities (FSC, HKB).

Usage: python benchmarks/bench_bounds.py [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.sparse as sp

from hkbproof.bounds.prove import prove_bounds
from hkbproof.io import load_network
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.network import Network
from hkbproof.simulation.integrate import simulate, trajectory_bounds


def random_fifty(seed: int = 5) -> Network:
    rng = np.random.default_rng(seed)
    adj = sp.csr_array(graphs.random_sparse_graph(50, 6, seed=seed), dtype=float)
    upper = sp.triu(adj, k=1).tocoo()
    w = rng.uniform(0.2, 2.0, upper.nnz)
    weighted = sp.coo_array((np.r_[w, w], (np.r_[upper.row, upper.col], np.r_[upper.col, upper.row])), shape=adj.shape)
    return Network(adjacency=weighted.toarray(), alpha=rng.uniform(0.2, 0.8, 50), beta=rng.uniform(0.5, 1.5, 50),
                   gamma=rng.uniform(0.4, 1.2, 50), omega=rng.uniform(0.4, 0.9, 50),
                   x0=np.c_[rng.uniform(-1, 1, 50), rng.uniform(-0.5, 0.5, 50)], coupling=FullState(c=0.15),
                   name="random-50")


def cases() -> list[tuple[str, Network]]:
    six, five, fifty = load_network("paper-6"), load_network("paper-5"), random_fifty()
    return [("paper-6 fsc c = 0.15", six.replace(coupling=FullState(c=0.15))),
            ("paper-6 psc c1 = c2 = 0.15", six.replace(coupling=PartialState(c1=0.15, c2=0.15))),
            ("paper-6 hkb a = b = -1, c = 0.15", six.replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.15))),
            ("paper-5 fsc c = 1.45", five.replace(coupling=FullState(c=1.45))),
            *((f"paper-6 fsc c = {c:g} (strong)", six.replace(coupling=FullState(c=c))) for c in (1.0, 1.5, 2.0, 3.0)),
            ("random-50 fsc c = 0.15", fifty),
            ("random-50 psc c1 = c2 = 0.15", fifty.replace(coupling=PartialState(c1=0.15, c2=0.15))),
            ("random-50 fsc c = 0.5", fifty.replace(coupling=FullState(c=0.5)))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="end with one JSON line of the figures")
    args = ap.parse_args()
    rows = []
    for label, net in cases():
        t0 = time.perf_counter()
        proof = prove_bounds(net)
        secs = time.perf_counter() - t0
        sim = trajectory_bounds(simulate(net, T=200.0))
        rows.append({"case": label, "N": net.N, "seconds": secs, "proven": proof.proven, "method": proof.method,
                     "box": list(proof.box) if proof.box is not None else None, "simulated": list(sim),
                     "reason": proof.reason, "velocity_strip": None if proof.strip is None else proof.strip.bound})
        box = "no box" if proof.box is None else f"box ({proof.box[0]:.3f}, {proof.box[1]:.3f})"
        if proof.strip is not None:
            box += f", velocity strip {proof.strip.bound:.3f}"
        print(f"{label} (N = {net.N}): {secs:.1f} s, proven {proof.proven} ({proof.method}), {box} "
              f"against the run's ({sim[0]:.3f}, {sim[1]:.3f}){'' if proof.proven else ': ' + str(proof.reason)}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
