"""HKB positions on paper-6 (issue 11): the network energy, its derivation, its certificate
(exactly checked, tampered versions rejected) and runs from random states of the proven set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from hkbproof.bounds import energy as bounds_energy
from hkbproof.bounds import energy_set
from hkbproof.bounds.prove import ENERGY, prove_bounds
from hkbproof.io import load_network
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.graphs import complete_graph
from hkbproof.model.network import Entrainment, Network, vector_field
from hkbproof.simulation.integrate import simulate, trajectory_bounds
from hkbproof.soundness.draws import random_inside
from hkbproof.verified import sos

HKB = HKBCoupling(a=-1.0, b=-1.0, c=0.15)


@pytest.fixture(scope="module")
def hkb6():
    net = load_network("paper-6").replace(coupling=HKB)
    return net, prove_bounds(net)


def test_energy_derivative_is_the_field_and_its_coupling_only_dissipates() -> None:
    net = load_network("paper-6").replace(coupling=HKB)
    V, dV = bounds_energy.energy(net)
    p, v = energy_set.symbols(net.N)
    # against the model's own vector field at random states
    rhs = vector_field(net)
    grad = sp.lambdify([*p, *v], [sp.diff(V, g) for g in (*p, *v)], "numpy")
    rate = sp.lambdify([*p, *v], dV, "numpy")
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=(net.N, 2)) * (3.0, 1.5)
        f = rhs(0.0, x.reshape(-1)).reshape(net.N, 2)
        g = np.asarray(grad(*x[:, 0], *x[:, 1]))
        expected = float(g[: net.N] @ f[:, 0] + g[net.N:] @ f[:, 1])
        assert rate(*x[:, 0], *x[:, 1]) == pytest.approx(expected, rel=1e-10, abs=1e-10)
    # the structure the method rests on: node terms, and -(1/2) sum a_ij kappa_ij (v_i - v_j)^2
    lam = sp.Rational(bounds_energy.LAMBDA)
    q = energy_set._q
    node = sum(int(net.neighbour_counts[i]) * (
        -lam * q(net.omega[i]) ** 2 * p[i] ** 2
        - (q(net.alpha[i]) * p[i] ** 2 + q(net.beta[i]) * v[i] ** 2 - q(net.gamma[i]) - lam) * v[i] ** 2
        - lam * q(net.beta[i]) * p[i] * v[i] ** 3) for i in range(net.N))
    kappa = [[-q(HKB.c) * (q(HKB.a) + q(HKB.b) * (p[i] - p[j]) ** 2) for j in range(net.N)] for i in range(net.N)]
    edges = sum(kappa[i][j] * (v[i] - v[j]) ** 2 for i in range(net.N) for j in range(net.N) if i != j)
    assert sp.expand(dV - (node - edges / 2)) == 0


@pytest.mark.slow  # the SOS proof of paper-6 under hkb: 90 s
def test_paper6_hkb_positions_proven(hkb6) -> None:
    net, proof = hkb6
    assert proof.proven and proof.method == ENERGY and proof.contains_x0, proof.reason
    assert all(ok for _, ok, _ in proof.checks)
    sim = trajectory_bounds(simulate(net, T=200.0))
    assert proof.box is not None and proof.strip is not None
    assert sim[0] < proof.box.x1_max < 2.7 * sim[0]  # 9.53 against 3.74: loose in the positions (see RESULTS.md)
    assert sim[1] < proof.box.x2_max == proof.strip.bound < 1.2 * sim[1]
    assert all(nb.set is None for nb in proof.nodes) and proof.network_set is not None
    assert proof.network_set.level > float(proof.network_set.value(net.x0))
    d = proof.to_dict()
    assert d["network_set"]["W"] and d["nodes"][0]["W"] is None
    p, v = energy_set.symbols(net.N)
    parsed = sp.sympify(d["network_set"]["W"], locals={str(s): s for s in (*p, *v)})
    assert sp.expand(parsed - proof.network_set.V) == 0


@pytest.mark.slow  # the SOS proof of paper-6 under hkb: 90 s
def test_tampered_energy_certificates_are_rejected(hkb6) -> None:
    net, proof = hkb6
    cert = proof.certificate
    assert isinstance(cert, energy_set.EnergyCertificate) and cert.check()[0]
    V, dV = bounds_energy.energy(net)
    lower = bounds_energy.sos_problem(V, dV, net.N, 0.5 * cert.set.level, cert.strip, cert.scale)
    assert not sos.check(lower, cert.solution)[0]  # the same certificate claimed for a lower level
    wider = bounds_energy.sos_problem(V, dV, net.N, cert.set.level, 1.5 * cert.strip, cert.scale)
    assert not sos.check(wider, cert.solution)[0]  # ... for a wider strip
    free = cert.solution.free.copy()
    free[0] *= 1.01
    assert not sos.check(cert.problem, dataclasses.replace(cert.solution, free=free))[0]
    weak = load_network("paper-6").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.05))
    V2, dV2 = bounds_energy.energy(weak)  # another network's field
    other = bounds_energy.sos_problem(V2, dV2, net.N, cert.set.level, cert.strip, cert.scale)
    assert not sos.check(other, cert.solution)[0]


@pytest.mark.slow  # the SOS proof of paper-6 under hkb: 90 s
def test_position_bounds_are_proven_and_hold_on_the_set(hkb6) -> None:
    net, proof = hkb6
    ns = proof.network_set
    assert isinstance(ns, energy_set.EnergySet) and proof.box is not None and proof.strip is not None
    quartic = bounds_energy.node_position_bounds(net, ns.level)
    k = int(np.argmax(quartic))
    assert proof.box.x1_max == proof.nodes[k].box.x1_max < quartic[k]  # the SOS bound tightened the largest one
    assert all(nb.box.x1_max <= q for nb, q in zip(proof.nodes, quartic, strict=True))
    # states of the set, pushed out to its boundary along random rays, stay inside every node's bound
    rng = np.random.default_rng(5)
    box = proof.node_corners()
    for _ in range(300):
        x = ns.scale_into(rng.uniform(-1, 1, (net.N, 2)) * box, 1.0)
        assert np.all(np.abs(x[:, 0]) <= box[:, 0])
    # the same certificate with a 10 % lower bound is rejected
    scale = (bounds_energy.pow2_scale(max(quartic)), bounds_energy.pow2_scale(proof.strip.bound))
    prob = bounds_energy.position_problem(ns.V, net.N, k, ns.level, proof.strip.bound, scale)
    sol = sos.solve(prob, cost=[1.0])
    assert sos.check(prob, dataclasses.replace(sol, free=sol.free * (1 + 1e-6) + 1e-9))[0]
    assert not sos.check(prob, dataclasses.replace(sol, free=sol.free * 0.81))[0]


@pytest.mark.slow  # the SOS proof of paper-6 under hkb: 90 s
def test_runs_from_the_proven_set_stay_inside(hkb6) -> None:
    net, proof = hkb6
    rng = np.random.default_rng(11)
    on_boundary = 0
    for _ in range(6):
        x0 = random_inside(proof, net, rng)
        assert proof.contains(x0)
        on_boundary += proof.level_ratio(x0) > 0.99
        traj = simulate(net.replace(x0=x0), T=40.0, dt=0.01, rtol=1e-10, atol=1e-12)
        assert proof.level_ratio(traj.x) <= 1 + 1e-9


def test_where_the_method_does_not_apply_it_says_why() -> None:
    net = load_network("paper-6")
    assert "velocities alone" in str(bounds_energy.applies(net.replace(coupling=FullState(c=0.15))))
    assert "velocities alone" in str(bounds_energy.applies(net.replace(coupling=PartialState(c1=0.1, c2=0.1))))
    assert bounds_energy.applies(net.replace(coupling=PartialState(c1=0.0, c2=0.1))) is None
    forced = net.replace(coupling=HKB, entrainment=Entrainment(amplitude=0.2, frequency=1.0))
    assert "entrainment" in str(bounds_energy.applies(forced))
    big = load_network("paper-5")
    assert bounds_energy.applies(big.replace(coupling=HKB)) is None
    seven = Network(adjacency=complete_graph(7), alpha=np.ones(7), beta=np.ones(7), gamma=np.ones(7),
                    omega=np.ones(7), x0=np.zeros((7, 2)), coupling=HKB)
    assert "up to 6 nodes" in str(bounds_energy.applies(seven))
