"""One parallelogram for every node (`bounds.parallelogram`): partial-state coupling is diffusive in
z = c1 x1 + c2 x2 and absent from x1', so a set with faces x1 = ±X and z = ±Z that every node's own
field enters is invariant at every strength on the ray and on every graph.  Issue 30's musts
(paper-6 at s = 2, paper-5 at s = 2.3, the ray from 1 to 4), and the adversarial cases: irregular
weighted graphs, c1 / c2 from 0.1 to 10, strong coupling and forcing, every node started on the
boundary; sets just below the proven one must fail the check."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.bounds.boxes import choose_box
from hkbproof.bounds.parallelogram import METHOD, Parallelogram, check, face_rate, prove_parallelogram
from hkbproof.bounds.prove import prove_bounds
from hkbproof.io import load_network
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.network import Entrainment, Network
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import simulate
from hkbproof.verified.intervals import Cells


def _psc(name: str, s: float, ratio: float = 1.0) -> Network:
    return load_network(name).replace(coupling=PartialState(c1=s * ratio, c2=s))


@pytest.mark.parametrize(("name", "s"), [("paper-6", 2.0), ("paper-5", 2.3)])
def test_the_strong_psc_examples_of_issue_30_get_a_proven_box_and_a_proven_quad(name: str, s: float) -> None:
    net = _psc(name, s)
    proof = prove_bounds(net)
    assert proof.proven and proof.method == METHOD and proof.contains_x0
    pi = proof.network_set
    assert isinstance(pi, Parallelogram)
    assert proof.box is not None and proof.box.pair == pi.node_box()
    res = certify_quad(net, box=choose_box(net, "proven", None))
    assert res.status == "proven" and res.box_source == "proven"


@pytest.mark.slow  # six node-wise searches (15 s)
def test_along_the_ray_from_1_to_4_every_strength_keeps_a_proof() -> None:
    """The node-wise sets hold at s = 1 and give out above; the parallelogram takes over, and it is
    the same set scaled (the face condition is homogeneous in (c1, c2, Z))."""
    zs = []
    for s in np.geomspace(1.0, 4.0, 6):
        proof = prove_bounds(_psc("paper-6", float(s)))
        assert proof.proven and proof.contains_x0, s
        found = prove_parallelogram(_psc("paper-6", float(s)))
        assert not isinstance(found, str)
        zs.append(found[0].Z / s)
    np.testing.assert_allclose(zs, zs[0], rtol=1e-9)


def _boundary_states(pi: Parallelogram, n: int, rng: np.random.Generator) -> np.ndarray:
    """Every node on the parallelogram's boundary: a corner, an x1 face or a z face."""
    out = np.empty((n, 2))
    for i in range(n):
        kind, sign = rng.integers(3), rng.choice([-1.0, 1.0])
        if kind == 0:
            x1, z = pi.X * sign, pi.Z * rng.choice([-1.0, 1.0])
        elif kind == 1:
            x1, z = pi.X * sign, rng.uniform(-pi.Z, pi.Z)
        else:
            x1, z = rng.uniform(-pi.X, pi.X), pi.Z * sign
        out[i] = (x1, (z - pi.c1 * x1) / pi.c2)
    return out * (1 - 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_runs_from_the_boundary_stay_inside(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8))
    spread = np.triu(np.exp(rng.uniform(-3.5, 3.5, (n, n))), 1)
    adj = (graphs.random_weighted_graph(n, 0.6, 1.0, seed=seed) > 0) * (spread + spread.T)  # weights over 3 decades
    s = float(np.exp(rng.uniform(np.log(0.05), np.log(20))))
    ratio = float(np.exp(rng.uniform(np.log(0.1), np.log(10))))
    forcing = Entrainment(amplitude=0.3, frequency=1.1) if seed % 2 else None
    net = Network(adjacency=adj, alpha=rng.uniform(0.2, 1.5, n), beta=rng.uniform(0.3, 2.0, n),
                  gamma=rng.uniform(0.1, 2.0, n), omega=rng.uniform(0.2, 2.0, n), x0=np.zeros((n, 2)),
                  coupling=PartialState(c1=s * ratio, c2=s), entrainment=forcing)
    found = prove_parallelogram(net)
    assert not isinstance(found, str), found
    pi = found[0]
    for k in range(2):
        run = simulate(net.replace(x0=_boundary_states(pi, n, rng)), T=15.0, dt=0.01, rtol=1e-9, atol=1e-11)
        assert float(pi.value(run.x).max()) <= 1.0 + 1e-7, (seed, k)


def test_a_smaller_set_fails_the_check_and_the_enclosure_contains_the_floats() -> None:
    net = _psc("paper-6", 2.0)
    found = prove_parallelogram(net)
    assert not isinstance(found, str)
    pi = found[0]
    for shrink in (0.5, 0.8, 0.9):
        smaller = Parallelogram(c1=pi.c1, c2=pi.c2, X=pi.X * shrink, Z=pi.Z * shrink, n=pi.n)
        assert not check(net, smaller)[0]
    flat = Parallelogram(c1=pi.c1, c2=pi.c2, X=pi.Z / pi.c1, Z=pi.Z, n=pi.n)  # c1 X = Z: the x1 faces are not strict
    assert not check(net, flat)[0]
    # the rigorous enclosure over cells contains the rate at float points of the face
    cells = Cells.grid([-pi.X], [pi.X], 50)
    for i in range(net.N):
        params = (net.alpha[i], net.beta[i], net.gamma[i], net.omega[i] ** 2)
        enc = face_rate(params, pi.c1, pi.c2, 0.0, pi.Z, cells)
        x1 = 0.5 * (cells.lo[:, 0] + cells.hi[:, 0])
        x2 = (pi.Z - pi.c1 * x1) / pi.c2
        rate = pi.c1 * x2 + pi.c2 * (-(params[0] * x1**2 + params[1] * x2**2 - params[2]) * x2 - params[3] * x1)
        assert np.all(enc.lo <= rate + 1e-12 * np.abs(rate)) and np.all(rate - 1e-12 * np.abs(rate) <= enc.hi)


def test_other_couplings_are_refused_with_the_reason() -> None:
    base = load_network("paper-6")
    for cp, words in ((FullState(c=1.0), "partial-state"), (HKBCoupling(a=-1, b=-1, c=1.0), "partial-state"),
                      (PartialState(c1=0.0, c2=1.0), "c1 > 0 and c2 > 0"),
                      (PartialState(c1=1.0, c2=0.0), "c1 > 0 and c2 > 0")):
        why = prove_parallelogram(base.replace(coupling=cp))
        assert isinstance(why, str) and words in why


def test_a_large_graph_is_proven_with_interval_parameters() -> None:
    """Above PER_NODE_UP_TO nodes one node with the parameters' [min, max] intervals: 3000 nodes,
    above the node-wise limit, in well under a second of proof."""
    rng = np.random.default_rng(4)
    n = 3000
    net = Network(adjacency=graphs.random_sparse_graph(n, 10, seed=4), alpha=rng.uniform(0.4, 0.8, n),
                  beta=rng.uniform(0.8, 1.3, n), gamma=rng.uniform(0.4, 0.7, n), omega=rng.uniform(0.4, 0.9, n),
                  x0=rng.uniform(-1, 1, (n, 2)), coupling=PartialState(c1=3.0, c2=3.0))
    proof = prove_bounds(net)
    assert proof.proven and proof.method == METHOD and proof.contains_x0
    assert "interval node" in proof.checks[0][2]
