"""A seeded soundness campaign: try to break the certificates on random networks.

Each QUAD case draws a connected graph of 3-12 nodes with weights log-uniform over three
decades (irregular, so L_N is far from normal), heterogeneous node parameters, a coupling
(fsc, psc or hkb) at a certified strength and a split (the default, or a random linear one
for fsc), takes the box from a run from x0 (enlarged by 30 %, given), certifies, and then
simulates from several random initial states inside the box: every run that stays in the box
must have eta(t) below the certificate's transient bound at every t, hence its tail below eps.
Each proven-QUAD case (`quad_proven`) takes the box and the node sets from `prove_bounds`
instead, M_i over each node's proven ellipse, and runs from random states of the proven set.
Each contraction case draws a complete graph, certifies the virtual system on a box, and
checks the weighted measure at random points of the box against the verified rate.
Each bounds case draws such a graph and nodes, a coupling (fsc, psc, or hkb with random b <= 0,
whose velocity strip alone is proven) at a random strength and sometimes a forcing, proves
bounds (`prove_bounds`), and simulates from random states inside the proven set, half of the
nodes on their set's boundary: every sample must stay in the set (`ProvenBounds.level_ratio`).

The large bounds cases (3000-6000 nodes, fsc) are proven by one ellipse for every node
(`bounds.common`) and checked by runs of the large RK4 kernel.
Each spectrum case draws a sparse graph (a torus, a random sparse graph with weights over six
decades, a random regular graph, or two clusters joined by one weak edge), perturbs its Lanczos
estimates of lambda_2 and lambda_N by a random factor (as a Lanczos run that missed an end would),
proves bounds by verified inertia (`verified.spectrum`; the large cases through the child process
that `quad` uses) and compares them with dense eigenvalues.

A violation is a bug in a proof or in its checks: `tests/test_soundness.py` runs a few
dozen cases in CI and asserts none; `benchmarks/soundness_campaign.py` runs a thousand and
writes reports/SOUNDNESS.md.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.bounds.prove import prove_bounds
from hkbproof.contraction import norms
from hkbproof.errors import SimulationDiverged, WorkBudgetExceeded
from hkbproof.model import graphs
from hkbproof.model.couplings import Coupling, FullState, HKBCoupling, PartialState
from hkbproof.model.network import Box, Entrainment, Network
from hkbproof.quad.splits import Split
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import eta_of, simulate, trajectory_bounds
from hkbproof.soundness.draws import (
    MAX_SCALE,
    MAX_STIFFNESS,
    STARTS,
    T_RUN,
    Case,
    NodeArrays,
    random_graph,
    random_inside,
    random_nodes,
)
from hkbproof.soundness.quad_proven import quad_proven_case


def _runs_inside(net: Network, box: Box, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(t, x, x0) of runs from random states inside the box (half its size)."""
    out = []
    for _ in range(STARTS):
        x0 = rng.uniform(-0.5, 0.5, (net.N, 2)) * box.corner
        try:
            traj = simulate(net.replace(x0=x0), T=T_RUN)
        except (SimulationDiverged, WorkBudgetExceeded):
            continue
        out.append((traj.t, traj.x, x0))
    return out


def quad_case(seed: int) -> Case:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 13))
    kind = str(rng.choice(["fsc", "fsc", "fsc", "psc", "hkb"]))
    couplings: dict[str, Coupling] = {"fsc": FullState(c=1.0),
                                      "psc": PartialState(c1=float(rng.uniform(0.2, 1)), c2=1.0),
                                      "hkb": HKBCoupling(a=-1.0, b=-1.0, c=1.0)}
    coupling = couplings[kind]
    net = Network(adjacency=random_graph(rng, n), coupling=coupling, **random_nodes(rng, n))
    split = None
    if kind == "fsc" and rng.random() < 0.5:
        g = float(np.mean(net.gamma))
        split = Split(A=((0.0, float(rng.uniform(0, 1))), (float(-rng.uniform(0, 1)), g)), label="random user split")
    try:
        p, v = trajectory_bounds(simulate(net.replace(coupling=coupling.with_scale(2.0)), T=T_RUN))
    except (SimulationDiverged, WorkBudgetExceeded):
        return Case(seed=seed, kind=kind, N=n, detail="the first run diverged", status="none")
    box = Box(x1_max=1.3 * p, x2_max=1.3 * v)
    first = certify_quad(net, box=box, split=split)
    if first.threshold is None or not first.threshold.ranges:
        return Case(seed=seed, kind=kind, N=n, detail="no certified strength on the box", status="none")
    lo, hi = first.threshold.ranges[0]
    if lo * first.spectrum.lamN > MAX_STIFFNESS or lo > MAX_SCALE:
        return Case(seed=seed, kind=kind, N=n, detail=f"certified only from s = {lo:.3g} (skipped: stiff)",
                    status="none")
    s = min(lo * float(rng.uniform(1.02, 3.0)), 0.5 * (lo + hi) if np.isfinite(hi) else np.inf, MAX_SCALE,
            MAX_STIFFNESS / first.spectrum.lamN)
    net_s = net.replace(coupling=coupling.with_scale(s))
    try:
        own = simulate(net_s, T=T_RUN)
    except (SimulationDiverged, WorkBudgetExceeded):
        return Case(seed=seed, kind=kind, N=n, detail="the run at s diverged", status="none")
    r = certify_quad(net_s, box=box, split=split, runs=((own.t, own.x),))
    detail = f"{net_s.coupling.describe()}, split {r.split.label}"
    if r.certificate is None or r.check is None or not r.check.ok:
        return Case(seed=seed, kind=kind, N=n, detail=detail, status=r.status)
    checked = left = 0
    worst = 0.0
    for t, x, x0 in _runs_inside(net_s, box, rng):
        if box.first_exit(t, x) is not None:
            left += 1
            continue
        checked += 1
        e = eta_of(x)
        bound = r.certificate.eta_bound(t, x0, net_s.neighbour_counts.astype(float))
        worst = max(worst, float(np.max(e / bound)))
    return Case(seed=seed, kind=kind, N=n, detail=detail, status=r.status, runs_checked=checked, runs_left_box=left,
                worst_ratio=worst, violation=worst > 1.0 + 1e-9)


def bounds_case(seed: int) -> Case:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    kind = str(rng.choice(["fsc", "fsc", "psc", "hkb"]))

    def strength(lo: float, hi: float) -> float:
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    coupling: Coupling = (FullState(c=strength(0.02, 1.0)) if kind == "fsc"
                          else PartialState(c1=strength(0.02, 20.0), c2=strength(0.02, 20.0)) if kind == "psc"
                          else HKBCoupling(a=-1.0, b=-float(rng.uniform(0.0, 2.0)), c=strength(0.02, 2.0)))
    forcing = (Entrainment(amplitude=float(rng.uniform(0.0, 0.5)), frequency=float(rng.uniform(0.1, 1.5)))
               if rng.random() < 0.3 else None)
    net = Network(adjacency=random_graph(rng, n), coupling=coupling, entrainment=forcing, **random_nodes(rng, n))
    proof = prove_bounds(net)
    detail = f"{coupling.describe()}{', forced' if forcing else ''}: {proof.method}"
    if not proof.proven and proof.strip is None:
        return Case(seed=seed, kind="bounds", N=n, detail=f"{coupling.describe()}: nothing proven", status="none")
    worst, checked = 0.0, 0
    for _ in range(STARTS):
        try:
            traj = simulate(net.replace(x0=random_inside(proof, net, rng)), T=T_RUN)
        except WorkBudgetExceeded:  # stiff: not a test of the set
            continue
        except SimulationDiverged:  # a run from inside a proven bounded set cannot diverge
            worst = np.inf
            break
        checked += 1
        worst = max(worst, proof.level_ratio(traj.x))
    return Case(seed=seed, kind="bounds", N=n, detail=detail, status="proven" if proof.proven else "strip",
                runs_checked=checked, worst_ratio=worst, violation=worst > 1.0 + 1e-9)


def large_bounds_case(seed: int) -> Case:
    """A bounds case beyond the node-wise limit: 3000-6000 nodes of a random sparse graph (weights over
    three decades), fsc at a random strength in [0.02, 20], 30 % forced, proven by one ellipse for
    every node (`bounds.common`); two runs of the large RK4 kernel for T = 20 from random states of
    the proven set (half the nodes on its boundary), every sample checked."""
    from hkbproof.sweep.kernels_large import integrate_large

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3000, 6000))
    base = sp.triu(graphs.random_sparse_graph(n, float(rng.uniform(3, 12)), int(rng.integers(10**6))), k=1)
    weighted = sp.csr_array(base * np.exp(rng.uniform(np.log(1e-3), 0.0, size=base.shape)))
    spread = float(rng.uniform(0.0, 0.3))
    nodes: NodeArrays = {"alpha": rng.uniform(0.3, 0.3 + spread, n), "beta": rng.uniform(0.8, 0.8 + spread, n),
                         "gamma": rng.uniform(0.3, 0.3 + spread, n), "omega": rng.uniform(0.5, 0.5 + spread, n),
                         "x0": rng.uniform(-0.5, 0.5, (n, 2))}
    forcing = (Entrainment(amplitude=float(rng.uniform(0.0, 0.5)), frequency=float(rng.uniform(0.1, 1.5)))
               if rng.random() < 0.3 else None)
    c = float(np.exp(rng.uniform(np.log(0.02), np.log(20.0))))
    net = Network(adjacency=sp.csr_array(weighted + weighted.T), coupling=FullState(c=c), entrainment=forcing, **nodes)
    proof = prove_bounds(net)
    detail = f"{net.coupling.describe()}{', forced' if forcing else ''}: {proof.method}"
    if not proof.proven:
        return Case(seed=seed, kind="bounds", N=n, detail=f"{detail}: {proof.reason}", status="none")
    worst, checked = 0.0, 0
    for _ in range(2):
        run = integrate_large(net.replace(x0=random_inside(proof, net, rng)), T=20.0, dt=min(0.01, 0.5 / (2 * c)),
                              sample_every=5)
        worst = max(worst, np.inf if run.diverged[0] else proof.level_ratio(run.x[..., 0]))
        checked += 1
    return Case(seed=seed, kind="bounds", N=n, detail=detail, status="proven", runs_checked=checked,
                worst_ratio=worst, violation=worst > 1.0 + 1e-9)


def contraction_case(seed: int) -> Case:
    from hkbproof.contraction.analysis import thresholds
    from hkbproof.contraction.theorem1 import affine_jacobian
    from hkbproof.contraction.virtual import derive_virtual_system

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 13))
    params = {"alpha": float(rng.uniform(0.05, 2)), "beta": float(rng.uniform(0.05, 2)),
              "gamma": float(rng.uniform(-0.5, 1.5)), "omega": float(rng.uniform(0.1, 1.5))}
    box = Box(x1_max=float(np.exp(rng.uniform(np.log(0.2), np.log(20)))),
              x2_max=float(np.exp(rng.uniform(np.log(0.05), np.log(5)))))
    aj = affine_jacobian(derive_virtual_system(n), params)
    ths = thresholds(aj, box, max_cells=600)
    z = rng.uniform(-1, 1, (20000, 2)) * box.corner
    feats = norms.features(z[:, 0], z[:, 1])
    worst, checked = -np.inf, 0
    for th in ths:
        if th.c_min is None:
            continue
        c = th.c_min * float(rng.uniform(1.0, 3.0))
        rate = (aj.shift or 0.0) * (c - th.c_min)
        mu = norms.measure_on_points(th.norm, th.weight, aj.at(c, feats))
        worst = max(worst, float(np.max(mu + rate)))
        checked += 1
    return Case(seed=seed, kind="contraction", N=n, detail=f"box {box.x1_max:.3g} x {box.x2_max:.3g}",
                status="proven" if checked else "none", runs_checked=checked, worst_ratio=float(worst),
                violation=checked > 0 and worst > 1e-9)


SPECTRUM_GRAPHS = ("torus", "sparse", "regular", "clusters")


def _spectrum_graph(rng: np.random.Generator, kind: str, n: int) -> sp.csr_array:
    if kind == "torus":
        return graphs.torus_graph(int(np.sqrt(n)))
    if kind == "regular":
        return graphs.random_regular_graph(n - n % 2, int(rng.integers(3, 8)), int(rng.integers(10**6)))
    if kind == "sparse":  # a random path through every node keeps it connected
        order = rng.permutation(n)
        path = sp.coo_array((np.ones(n - 1), (order[:-1], order[1:])), shape=(n, n))
        base = sp.triu(graphs.random_sparse_graph(n, float(rng.uniform(2, 10)), int(rng.integers(10**6)))
                       + path + path.T, k=1) > 0
        weighted = sp.csr_array(base * 10.0 ** rng.uniform(-3, 3, size=base.shape))
        return sp.csr_array(weighted + weighted.T)
    half = n // 2
    blocks = sp.block_array([[graphs.random_regular_graph(half - half % 2, 3, int(rng.integers(10**6))), None],
                             [None, graphs.random_regular_graph(half - half % 2, 3, int(rng.integers(10**6)))]]).tolil()
    blocks[0, half - half % 2] = blocks[half - half % 2, 0] = 10.0 ** rng.uniform(-8, -2)
    return sp.csr_array(blocks)


def spectrum_case(seed: int, large: bool = False) -> Case:
    """One spectrum case (see the module docstring): 500-2500 nodes, or 3200-4500 when `large`.
    A violation is a proven bound beyond the dense eigenvalue by more than the referee's own
    rounding (64 n u lambda_N)."""
    from hkbproof.verified import spectrum

    rng = np.random.default_rng(seed)
    kind = str(rng.choice(SPECTRUM_GRAPHS))
    a = _spectrum_graph(rng, kind, int(rng.integers(3200, 4500) if large else rng.integers(500, 2500)))
    n = a.shape[0]
    ev = graphs.spectrum_normalised(a.toarray())
    lam2, lamN = (float(v) * float(np.exp(rng.uniform(np.log(1 / 3), np.log(3)))) for v in (ev[1], ev[-1]))
    found = spectrum.prove_in_budget(a, lam2, lamN) if large else spectrum.prove_extremes(a, lam2, lamN)
    detail = f"{kind}, estimates x{lam2 / ev[1]:.3g}, x{lamN / ev[-1]:.3g}"
    if isinstance(found, str):
        return Case(seed=seed, kind="spectrum", N=n, detail=f"{detail}: {found}", status="none")
    tol = 64 * n * 2.0**-53 * float(ev[-1])
    ratio = max(found.lo / ev[1] if found.lo is not None else 0.0, float(ev[-1]) / found.hi)
    bad = (found.lo is not None and found.lo > ev[1] + tol) or found.hi < ev[-1] - tol
    return Case(seed=seed, kind="spectrum", N=n, detail=f"{detail}: {found.detail}",
                status="proven" if found.lo is not None else "none", runs_checked=1, worst_ratio=ratio,
                violation=bool(bad))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Summary:
    cases: tuple[Case, ...]

    def counts(self) -> dict[str, Any]:
        quad = [c for c in self.cases if c.kind in ("fsc", "psc", "hkb")]
        con = [c for c in self.cases if c.kind == "contraction"]
        bounds = [c for c in self.cases if c.kind == "bounds"]
        proven = [c for c in self.cases if c.kind == "quad-proven"]
        certified = [c for c in quad if c.runs_checked or c.runs_left_box]
        return {"quad_cases": len(quad), "quad_certified": len(certified),
                "quad_by_coupling": {k: sum(c.kind == k for c in certified) for k in ("fsc", "psc", "hkb")},
                "runs_checked": sum(c.runs_checked for c in quad), "runs_left_box": sum(c.runs_left_box for c in quad),
                "worst_eta_over_bound": max((c.worst_ratio for c in quad), default=0.0),
                "contraction_cases": len(con), "contraction_certified": sum(c.runs_checked > 0 for c in con),
                "worst_measure_plus_rate": max((c.worst_ratio for c in con if c.runs_checked), default=None),
                "bounds_cases": len(bounds), "bounds_proven": sum(c.status == "proven" for c in bounds),
                "bounds_strip_only": sum(c.status == "strip" for c in bounds),
                "bounds_runs_checked": sum(c.runs_checked for c in bounds),
                "worst_level_ratio": max((c.worst_ratio for c in bounds if c.runs_checked), default=None),
                "spectrum_cases": sum(c.kind == "spectrum" for c in self.cases),
                "spectrum_lambda2_proven": sum(c.kind == "spectrum" and c.status == "proven" for c in self.cases),
                "worst_spectrum_ratio": max((c.worst_ratio for c in self.cases if c.kind == "spectrum"), default=None),
                "quad_proven_cases": len(proven), "quad_proven_certified": sum(c.runs_checked > 0 for c in proven),
                "quad_proven_on_ellipses": sum(c.runs_checked > 0 and "ellipses" in c.detail for c in proven),
                "worst_proven_eta_over_bound": max((c.worst_ratio for c in proven), default=None),
                "exact_cases": sum(c.kind == "exact" for c in self.cases),
                "worst_exact_eta_over_bound": max((c.worst_ratio for c in self.cases if c.kind == "exact"),
                                                  default=None),
                "violations": sum(c.violation for c in self.cases)}


EXACT_TIMES = (0.5, 2.0, 6.0, 12.0, 30.0)


def exact_case(gamma: float) -> Case:
    """The ulp construction (`soundness.exact.ulp_network`): certified on a given box, its
    transient bound against the exact solution (50-digit matrix exponentials) at EXACT_TIMES."""
    from hkbproof.quad.splits import averaged_linear_split
    from hkbproof.soundness.exact import linear_eta, ulp_network

    net = ulp_network(gamma)
    r = certify_quad(net, box=Box(x1_max=1.5, x2_max=1.5), split=averaged_linear_split(net))
    if r.certificate is None or r.check is None or not r.check.ok:
        return Case(seed=-1, kind="exact", N=net.N, detail=f"{net.name}: {r.reason}", status=r.status)
    eta = np.array(linear_eta(net, EXACT_TIMES), dtype=float)
    bound = r.certificate.eta_bound(np.array(EXACT_TIMES), net.x0, net.neighbour_counts.astype(float))
    worst = float(np.max(eta / bound))
    return Case(seed=-1, kind="exact", N=net.N, detail=net.name, status=r.status, runs_checked=1,
                worst_ratio=worst, violation=worst > 1.0)


def run_campaign(n_quad: int, n_contraction: int, n_bounds: int = 0, seed: int = 0, n_spectrum: int = 0,
                 n_spectrum_large: int = 0, n_bounds_large: int = 0, n_quad_proven: int = 0) -> Summary:
    """Random QUAD (on run boxes and on proven sets), contraction, bounds and spectrum cases from
    `seed`, and the exact constructions."""
    cases = [exact_case(g) for g in (0.0, -0.3)]
    cases += [quad_case(seed + k) for k in range(n_quad)]
    cases += [quad_proven_case(seed + 50_000 + k) for k in range(n_quad_proven)]
    cases += [contraction_case(seed + 100_000 + k) for k in range(n_contraction)]
    cases += [bounds_case(seed + 200_000 + k) for k in range(n_bounds)]
    cases += [large_bounds_case(seed + 250_000 + k) for k in range(n_bounds_large)]
    cases += [spectrum_case(seed + 300_000 + k) for k in range(n_spectrum)]
    cases += [spectrum_case(seed + 400_000 + k, large=True) for k in range(n_spectrum_large)]
    return Summary(cases=tuple(cases))



