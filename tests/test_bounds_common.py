"""One ellipse for every node (`bounds.common`): full-state diffusive coupling cannot push a node
out of a convex set its own field enters, so one interval check proves E^N invariant at any size.
The adversarial cases: strong coupling, wide parameter spreads, a node without an invariant set,
and runs of the large kernel from random states of the proven set (half on its boundary)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hkbproof.bounds.common import METHOD, prove_common
from hkbproof.bounds.prove import prove_bounds
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState, PartialState
from hkbproof.model.network import Entrainment, Network
from hkbproof.soundness.draws import random_inside
from hkbproof.sweep.kernels_large import integrate_large


def _network(n: int, c: float, *, omega: tuple[float, float] = (0.4, 0.6), seed: int = 0,
             forcing: Entrainment | None = None) -> Network:
    rng = np.random.default_rng(seed)
    return Network(adjacency=graphs.random_sparse_graph(n, 10, seed=seed), alpha=rng.uniform(0.4, 0.6, n),
                   beta=rng.uniform(1.0, 1.3, n), gamma=rng.uniform(0.4, 0.7, n), omega=rng.uniform(*omega, n),
                   x0=rng.uniform(-1, 1, (n, 2)), coupling=FullState(c=c), entrainment=forcing)


def test_a_graph_above_the_node_limit_is_proven_in_seconds() -> None:
    net = _network(3000, 0.1)
    start = time.process_time()
    proof = prove_bounds(net)
    assert time.process_time() - start < 20
    assert proof.proven and proof.method == METHOD and proof.contains_x0
    assert "not attempted for N = 3000 > 2000 nodes" in dict(proof.attempts)["node-wise small gain"]
    # every x0 inside, every node the same set: the box is the set's (velocity capped by the strip)
    assert proof.level_ratio(net.x0) <= 1.0
    assert proof.box is not None and proof.box.x1_max < 5 and proof.box.x2_max <= proof.strip.bound


def test_forcing_enters_the_own_field_and_a_node_without_a_set_is_refused() -> None:
    forced = prove_common(_network(500, 0.5, forcing=Entrainment(amplitude=0.3, frequency=0.5)))
    free = prove_common(_network(500, 0.5))
    assert not isinstance(forced, str) and not isinstance(free, str)
    assert forced[0].box()[0] > free[0].box()[0]  # the forcing widens the set
    net = _network(500, 0.5)
    alpha = net.alpha.copy()
    alpha[7] = 0.0  # no cubic damping in x1: an unstable linear oscillator has no invariant ellipse
    beta = net.beta.copy()
    beta[7] = 0.0
    assert isinstance(prove_common(net.replace(alpha=alpha, beta=beta)), str)
    psc = prove_common(net.replace(coupling=PartialState(c1=0.5, c2=0.2)))
    assert isinstance(psc, str) and "full-state coupling" in psc


@pytest.mark.slow  # 10^4 nodes: the proof in a second, four runs of the large kernel for T = 20
@pytest.mark.parametrize(("c", "omega"), [(0.1, (0.4, 0.6)), (4.0, (0.3, 0.7))])
def test_random_states_of_the_proven_set_stay_in_it(c: float, omega: tuple[float, float]) -> None:
    net = _network(10_000, c, omega=omega, seed=3)
    proof = prove_bounds(net)
    assert proof.proven and proof.method == METHOD and proof.contains_x0
    rng = np.random.default_rng(1)
    for _ in range(4):
        run = integrate_large(net.replace(x0=random_inside(proof, net, rng)), T=20.0, sample_every=5)
        assert not run.diverged[0]
        assert proof.level_ratio(run.x[..., 0]) <= 1.0 + 1e-9


def test_a_wide_frequency_spread_is_refused_not_proven_wrong() -> None:
    """omega from 0.2 to 1.5: one shape cannot serve nodes that rotate 7x faster than others, and the
    interval check (the node's parameters as one interval) says so."""
    proof = prove_bounds(_network(2500, 4.0, omega=(0.2, 1.5), seed=3))
    assert not proof.proven and f"{METHOD}: the rigorous re-check failed" in proof.reason
