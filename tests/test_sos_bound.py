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
    V, dV = sos_bound.polynomials(net)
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
        q = np.array(sos_bound.metric(net), dtype=float)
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
    V, dV = sos_bound.polynomials(net)
    assert bound.lam is not None and bound.mu is not None
    prob = sos_bound.problem(net, V, dV, Fraction(bound.lam).limit_denominator(1000), box)
    m = 2 * net.N
    low = sos.SosProblem(target=sos.plus(prob.target, sos.constant(m, Fraction(bound.mu) / 4)), free_basis=(),
                         free_weight={sos.monomial(m): Fraction(1)}, blocks=prob.blocks)
    assert not sos.check(low, sos.solve(low))[0]


def test_refusals_say_why() -> None:
    node = {"alpha": 1, "beta": 1, "gamma": 0.5, "omega": 1, "x0": [1, 0]}
    ring = [[1.0 if abs(i - j) in (1, 6) else 0.0 for j in range(7)] for i in range(7)]
    seven = network_from_dict({"adjacency": ring, "nodes": [node] * 7, "graph": {"coupling": {"kind": "fsc", "c": 1}}})
    assert "up to 6 nodes" in str(sos_bound.applies(seven))
    uncoupled = network_from_dict({"adjacency": [[0, 1], [1, 0]], "nodes": [node, node]})
    assert "needs a coupling" in str(sos_bound.applies(uncoupled))
    weak = sos_bound.sos_epsilon(_trio(0.01), Box(x1_max=2.5, x2_max=2.5))
    assert weak.epsilon is None and "does not make V decay" in weak.detail  # the nodes' own expansion wins


@pytest.mark.slow  # two to four sum-of-squares programs of 10 variables: about a minute
def test_paper5_reaches_the_five_percent_level_far_below_quad() -> None:
    net = load_network("paper-5")
    box = Box(x1_max=2.966, x2_max=1.104)  # the limit cycles' box of the threshold ladder
    level = 0.05 * math.sqrt(net.N * (box.x1_max**2 + box.x2_max**2))
    quad_scale = 48.12  # QUAD's least scale with eps at the level (reports/thresholds_paper-5_fsc.md)
    s, bound, how = sos_bound.least_sos_scale(net, FullState(c=1.0), box, level, quad_scale)
    assert s is not None and bound is not None and bound.epsilon is not None and bound.epsilon <= level, how
    assert s < quad_scale / 3  # more than halves the conservativeness (QUAD 30.5x over the observed 1.58)


@pytest.mark.parametrize("c1,c2", [(0.1, 0.1), (0.0, 0.3), (2.0, 0.5), (0.3, 4.0)])
def test_the_psc_metric_is_one_the_coupling_damps_in(c1: float, c2: float) -> None:
    net = load_network("paper-5").replace(coupling=PartialState(c1=c1, c2=c2))
    q11, q12, q22 = (float(x) for x in sos_bound.metric(net))
    Q = np.array([[q11, q12], [q12, q22]])
    gamma = np.array([[0.0, 0.0], [c1, c2]])
    assert np.linalg.eigvalsh(Q).min() > 0 and np.linalg.eigvalsh(Q @ gamma + gamma.T @ Q).min() > -1e-12
    ball = sos_bound._lambda_min(sos_bound.metric(net))
    assert float(ball.mid()) == pytest.approx(np.linalg.eigvalsh(Q).min(), rel=1e-12)  # the eps divides by it
