"""The sum-of-squares bound of the disagreement (`quad.sos_bound`, beyond QUAD): its derivative
is the network's own field under every coupling, its certificate is checked exactly (a lowered
mu is rejected), runs that stay in the box end within its eps, and on paper-5 it reaches the
5 % level far below QUAD's scale (issue 30)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from hkbproof.bounds.energy_set import symbols
from hkbproof.bounds.parallelogram import Parallelogram
from hkbproof.bounds.prove import prove_bounds
from hkbproof.io import load_network, network_from_dict
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.network import Box, vector_field
from hkbproof.quad import sos_bound
from hkbproof.simulation.integrate import eta_of, simulate
from hkbproof.verified import sos


@pytest.mark.parametrize("coupling", [FullState(c=1.3), PartialState(c1=0.7, c2=0.4),
                                      HKBCoupling(a=-1.0, b=-0.5, c=0.9)], ids=lambda c: c.kind)
@pytest.mark.parametrize("graph", ["paper-5", "weighted path"])
def test_the_derivative_is_the_network_field(coupling, graph) -> None:  # type: ignore[no-untyped-def]
    net = (load_network("paper-5") if graph == "paper-5" else _trio(1.0)).replace(coupling=coupling)
    metric = (Fraction(3, 2), Fraction(-1, 3), Fraction(5, 4))
    V, dV = sos_bound.polynomials(net, metric)
    p, v = symbols(net.N)
    grad = sp.lambdify([*p, *v], [sp.diff(V, g) for g in (*p, *v)], "numpy")
    rate = sp.lambdify([*p, *v], dV, "numpy")
    value = sp.lambdify([*p, *v], V, "numpy")
    rhs = vector_field(net)
    rng = np.random.default_rng(30)
    for _ in range(5):
        x = rng.normal(size=(net.N, 2)) * (2.0, 1.0)
        f = rhs(0.0, x.reshape(-1)).reshape(net.N, 2)
        g = np.asarray(grad(*x[:, 0], *x[:, 1]))
        assert rate(*x[:, 0], *x[:, 1]) == pytest.approx(float(g[:net.N] @ f[:, 0] + g[net.N:] @ f[:, 1]), rel=1e-10)
        counts = net.neighbour_counts
        e = x - counts @ x / counts.sum()  # V is the degree-weighted spread about the weighted mean, in Q
        q = np.array(metric, dtype=float)
        spread = q[0] * e[:, 0] ** 2 + 2 * q[1] * e[:, 0] * e[:, 1] + q[2] * e[:, 1] ** 2
        assert value(*x[:, 0], *x[:, 1]) == pytest.approx(float(counts @ spread), rel=1e-10)


def _trio(c: float):  # type: ignore[no-untyped-def]
    """Three detuned nodes on a weighted path (an irregular graph: N_i = 1, 2, 1... weighted)."""
    nodes = [{"id": k, "alpha": a, "beta": b, "gamma": g, "omega": w, "x0": x0}
             for k, (a, b, g, w, x0) in enumerate([(0.5, 1.0, 0.4, 0.6, [1.0, 0.0]), (0.3, 1.4, 0.6, 0.8, [-0.5, 0.3]),
                                                   (0.8, 0.7, 0.5, 0.7, [0.2, -0.4])])]
    adjacency = [[0, 1.5, 0], [1.5, 0, 0.5], [0, 0.5, 0]]
    return network_from_dict({"adjacency": adjacency, "nodes": nodes,
                              "graph": {"coupling": {"kind": "fsc", "c": c}}})


def test_the_bound_is_checked_exactly_and_holds_in_runs() -> None:
    net = _trio(4.0)
    box = Box(x1_max=2.5, x2_max=2.5)
    bound = sos_bound.sos_epsilon(net, box)
    assert bound.epsilon is not None and "checked exactly" in bound.detail, bound.detail
    rng = np.random.default_rng(7)
    for k in range(4):  # runs from x0 and random states of half the box: those that stay in the box obey eps
        start = net.x0 if k == 0 else rng.uniform(-1.0, 1.0, (net.N, 2)) * 1.25
        traj = simulate(net.replace(x0=start), T=80.0)
        assert np.abs(traj.x[..., 0]).max() <= box.x1_max and np.abs(traj.x[..., 1]).max() <= box.x2_max
        tail = eta_of(traj.x[traj.t >= 60.0]).max()
        assert tail <= bound.epsilon
    # a mu below the one found leaves an identity that no positive definite Gram matrices satisfy
    assert bound.lam is not None and bound.mu is not None and bound.q is not None
    V, dV = sos_bound.polynomials(net, tuple(Fraction(x).limit_denominator(10**6) for x in bound.q))
    prob = sos_bound.problem(net, V, dV, Fraction(bound.lam).limit_denominator(1000), sos_bound.box_region(3, box))
    m = 2 * net.N
    low = sos.SosProblem(target=sos.plus(prob.target, sos.constant(m, Fraction(bound.mu) / 4)), free_basis=(),
                         free_weight={sos.monomial(m): Fraction(1)}, blocks=prob.blocks)
    assert not sos.check(low, sos.solve(low))[0]


@pytest.mark.parametrize("coupling", [PartialState(c1=0.5, c2=3.0), PartialState(c1=4.0, c2=0.8),
                                      HKBCoupling(a=-0.5, b=-2.0, c=2.0)], ids=["psc c1<c2", "psc c1>c2", "hkb"])
def test_every_coupling_bound_is_checked_and_holds_in_runs(coupling) -> None:  # type: ignore[no-untyped-def]
    """Unequal psc strengths and HKB coupling on the irregular weighted path: Q and lam are the
    program's, the identity is checked exactly, and runs that stay in the box end within eps."""
    net = _trio(1.0).replace(coupling=coupling)
    box = Box(x1_max=2.5, x2_max=2.5)
    bound = sos_bound.sos_epsilon(net, box)
    assert bound.epsilon is not None and "checked exactly" in bound.detail, bound.detail
    assert bound.q is not None and np.linalg.eigvalsh([[bound.q[0], bound.q[1]], [bound.q[1], bound.q[2]]]).min() > 0.99
    rng = np.random.default_rng(11)
    for k in range(3):
        start = net.x0 if k == 0 else rng.uniform(-1.0, 1.0, (net.N, 2)) * 1.25
        traj = simulate(net.replace(x0=start), T=80.0)
        assert np.abs(traj.x[..., 0]).max() <= box.x1_max and np.abs(traj.x[..., 1]).max() <= box.x2_max
        assert eta_of(traj.x[traj.t >= 60.0]).max() <= bound.epsilon


def test_refusals_say_why() -> None:
    node = {"alpha": 1, "beta": 1, "gamma": 0.5, "omega": 1, "x0": [1, 0]}
    ring = [[1.0 if abs(i - j) in (1, 6) else 0.0 for j in range(7)] for i in range(7)]
    seven = network_from_dict({"adjacency": ring, "nodes": [node] * 7, "graph": {"coupling": {"kind": "fsc", "c": 1}}})
    assert "up to 6 nodes" in str(sos_bound.applies(seven))
    uncoupled = network_from_dict({"adjacency": [[0, 1], [1, 0]], "nodes": [node, node]})
    assert "needs a coupling" in str(sos_bound.applies(uncoupled))


def test_a_weak_coupling_bounds_little() -> None:
    """At c = 0.01 the nodes' own expansion wins: the bound is still valid on the box, and far
    above the strong coupling's, and a bound at the region's own size is called vacuous."""
    box = Box(x1_max=2.5, x2_max=2.5)
    weak, strong = (sos_bound.sos_epsilon(_trio(c), box) for c in (0.01, 4.0))
    assert weak.epsilon is not None and strong.epsilon is not None and weak.epsilon > 5 * strong.epsilon
    region = sos_bound.box_region(3, box)
    assert ("vacuous" in weak.detail) == (weak.epsilon >= region.largest_norm)


@pytest.mark.slow  # one bound: about eight programs of 10 variables, 30 s
def test_paper5_reaches_the_five_percent_level_far_below_quad() -> None:
    """At a third of QUAD's least scale for the level the bound is already there: more than halves
    the conservativeness (QUAD 30.5x over the observed 1.58; the ladder's walk finds 9.5)."""
    net = load_network("paper-5")
    box = Box(x1_max=2.966, x2_max=1.104)  # the limit cycles' box of the threshold ladder
    level = 0.05 * math.sqrt(net.N * (box.x1_max**2 + box.x2_max**2))
    quad_scale = 48.12  # QUAD's least scale with eps at the level (reports/thresholds_paper-5_fsc.md)
    bound = sos_bound.sos_epsilon(net.replace(coupling=FullState(c=quad_scale / 3.2)), box)
    assert bound.epsilon is not None and bound.epsilon <= level, bound.detail


def test_the_region_constraints_are_the_sets() -> None:
    """Each multiplier's weight is 1 - form(x_i) / r in the scaled variables: for the box and for
    the proven parallelogram, at random points."""
    net = _trio(1.0).replace(coupling=PartialState(c1=6.0, c2=6.0))
    proof = prove_bounds(net)
    assert proof.proven and isinstance(proof.network_set, Parallelogram)
    region = sos_bound.proven_region(3, proof)
    pi, sc = proof.network_set, np.array(sos_bound._scale(region), dtype=float)
    weights = [b.weight for b in sos_bound._blocks(region) if not b.plain and len(b.basis) == 1]
    assert len(weights) == 3 * 3  # p, v and the slanted face of every node
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(size=(3, 2)) * 2.0
        y = np.r_[x[:, 0], x[:, 1]] / sc
        values = [sum(float(c) * np.prod(y ** np.array(m)) for m, c in w.items()) for w in weights]
        z = pi.c1 * x[:, 0] + pi.c2 * x[:, 1]
        want = [1 - x[i, 0] ** 2 / proof.box.x1_max**2 for i in range(3)] + \
            [1 - x[i, 1] ** 2 / proof.box.x2_max**2 for i in range(3)] + [1 - z[i] ** 2 / pi.Z**2 for i in range(3)]
        assert sorted(values) == pytest.approx(sorted(want), rel=1e-9, abs=1e-9)


def test_on_the_proven_parallelogram_the_bound_is_proven_tighter_and_holds() -> None:
    """psc at s = 6 on the weighted path: on the proven set (nothing assumed) eps is below the one
    on its box, and runs from the set's boundary end within it."""
    net = _trio(1.0).replace(coupling=PartialState(c1=6.0, c2=6.0))
    proof = prove_bounds(net)
    region = sos_bound.proven_region(3, proof)
    on_set, on_box = sos_bound.sos_epsilon(net, region), sos_bound.sos_epsilon(net, proof.box)
    assert on_set.epsilon is not None and on_box.epsilon is not None and on_set.epsilon < on_box.epsilon
    assert "parallelogram" in on_set.detail and "checked exactly" in on_set.detail
    rng = np.random.default_rng(5)
    for k in range(3):
        start = net.x0 if k == 0 else proof.network_set.scale_into(rng.normal(size=(3, 2)), 1.0)
        traj = simulate(net.replace(x0=start), T=60.0)
        assert eta_of(traj.x[traj.t >= 40.0]).max() <= on_set.epsilon


@pytest.mark.slow  # about eight programs of 10 variables: 20 s
def test_psc_reaches_the_level_that_no_fixed_metric_reached() -> None:
    """paper-5 psc at s = 100 on the ladder's box: eps below 5 % of the box (the rank-one metric
    in which the coupling damps gave 4-6 at every scale, QUAD never reaches it), with q11 >> q22."""
    net = load_network("paper-5").replace(coupling=PartialState(c1=100.0, c2=100.0))
    box = Box(x1_max=2.966, x2_max=1.104)
    level = 0.05 * math.sqrt(net.N * (box.x1_max**2 + box.x2_max**2))
    bound = sos_bound.sos_epsilon(net, box)
    assert bound.epsilon is not None and bound.epsilon <= level and bound.q is not None, bound.detail
    assert bound.q[0] > 5 * bound.q[2]


def test_the_walk_brackets_the_least_scale_from_either_side() -> None:
    """`least_sos_scale` from above (walking down) and from below (walking up) ends at a scale that
    holds, and the two ends agree within the walk's coarser factor."""
    net, box, level = _trio(1.0), Box(x1_max=2.5, x2_max=2.5), 1.0
    down = sos_bound.least_sos_scale(net, FullState(c=1.0), box, level, start=8.0, refine=1)
    up = sos_bound.least_sos_scale(net, FullState(c=1.0), box, level, start=0.3, refine=1)
    for s, bound, how in (down, up):
        assert s is not None and bound is not None and bound.epsilon is not None and bound.epsilon <= level, how
        assert "fails at" in how
    assert 1 / 3 <= down[0] / up[0] <= 3, (down[2], up[2])
