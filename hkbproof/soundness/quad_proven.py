"""QUAD on a proven box, tried against runs from the proven set itself.

The plain QUAD case (`campaign.quad_case`) takes its box from a run; here the box and each
node's set come from `bounds.prove_bounds`, and M_i from the node's proven ellipse inside its
box (`verified.regions`), the tightest claim the toolkit makes.  Each case draws a connected
graph of 3-8 nodes (weights over three decades) and heterogeneous nodes, fsc or psc at a
strength log-uniform from the corollary's closed form max gamma_i / lambda_2 to 8 times it
(capped where the runs would be stiff), proves the box, certifies, and simulates from random
states of the proven set, half of the nodes on their set's boundary: every run must stay in the
set and have eta(t) below the certificate's transient bound at every t."""

from __future__ import annotations

import numpy as np

from hkbproof.bounds.boxes import choose_box
from hkbproof.errors import BoundsNotProven, SimulationDiverged, WorkBudgetExceeded
from hkbproof.model import graphs
from hkbproof.model.couplings import Coupling, FullState, PartialState
from hkbproof.model.network import Network
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import eta_of, simulate
from hkbproof.soundness.draws import MAX_STIFFNESS, STARTS, T_RUN, Case, random_graph, random_inside, random_nodes


def quad_proven_case(seed: int) -> Case:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    kind = str(rng.choice(["fsc", "fsc", "psc"]))

    adjacency, nodes = random_graph(rng, n), random_nodes(rng, n)
    # about the corollary's closed form gamma~ / lambda_2 and up to 8 times it, where QUAD certifies
    base = float(np.max(nodes["gamma"])) / graphs.lambda2(adjacency)
    top = MAX_STIFFNESS / 4 / float(graphs.spectrum_normalised(adjacency)[-1])  # no stiff runs

    def strength() -> float:
        return min(base * float(np.exp(rng.uniform(np.log(1.0), np.log(8.0)))), top)

    coupling: Coupling = (FullState(c=strength()) if kind == "fsc"
                          else PartialState(c1=strength() * float(rng.uniform(0.2, 1.0)), c2=strength()))
    net = Network(adjacency=adjacency, coupling=coupling, **nodes)
    try:
        choice = choose_box(net, "proven", None)
    except BoundsNotProven:
        choice = None
    proof = None if choice is None else choice.proof
    if choice is None or choice.source != "proven" or proof is None:
        return Case(seed=seed, kind="quad-proven", N=n, detail=f"{coupling.describe()}: no proven box", status="none")
    r = certify_quad(net, box=choice)
    cert = r.certificate
    on = "ellipses" if cert is not None and cert.node_sets is not None else "boxes"
    detail = f"{coupling.describe()}: {proof.method}, M_i on the node {on}"
    if cert is None or r.check is None or not r.check.ok:
        return Case(seed=seed, kind="quad-proven", N=n, detail=detail, status=r.status)
    counts = net.neighbour_counts.astype(float)
    worst, checked, left = 0.0, 0, 0
    for _ in range(STARTS):
        x0 = random_inside(proof, net, rng)
        try:
            traj = simulate(net.replace(x0=x0), T=T_RUN)
        except WorkBudgetExceeded:  # stiff: not a test of the bound
            continue
        except SimulationDiverged:  # a run from a proven bounded set cannot diverge
            worst = np.inf
            break
        if proof.level_ratio(traj.x) > 1.0 + 1e-9:
            left += 1  # the set's own violation: counted, and it makes the case a violation
            worst = np.inf
            continue
        checked += 1
        worst = max(worst, float(np.max(eta_of(traj.x) / cert.eta_bound(traj.t, x0, counts))))
    return Case(seed=seed, kind="quad-proven", N=n, detail=detail, status=r.status, runs_checked=checked,
                runs_left_box=left, worst_ratio=worst, violation=worst > 1.0 + 1e-9)
