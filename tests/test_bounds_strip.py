"""The velocity strip (bounds_strip): proven on the paper's networks, never left by runs from
hostile starts (the worst position of the proof, positions far apart, extreme damping
ratios), a bound below a node's threshold rejected, and the couplings it does not apply to."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hkbproof.bounds.prove import NETWORK, NODEWISE, prove_bounds
from hkbproof.bounds.strip import VelocityStrip, check_strip, margin, prove_strip, threshold
from hkbproof.io import load_network
from hkbproof.model.couplings import FullState, HKBCoupling, NoCoupling, PartialState
from hkbproof.model.graphs import complete_graph
from hkbproof.model.network import Entrainment, Network, vector_field
from hkbproof.simulation.integrate import simulate, trajectory_bounds

HKB = HKBCoupling(a=-1.0, b=-1.0, c=0.15)


def _strip(net: Network) -> VelocityStrip:
    found = prove_strip(net)
    assert isinstance(found, VelocityStrip), found
    return found


def _max_speed(net: Network, x0: np.ndarray, T: float) -> float:
    sol = solve_ivp(vector_field(net), (0.0, T), x0.reshape(-1), method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True)
    assert sol.status == 0
    x = sol.sol(np.linspace(0.0, T, 20_001)).T.reshape(-1, net.N, 2)
    return float(np.abs(x[..., 1]).max())


def test_paper6_hkb_velocity_strip_is_proven_and_tight() -> None:
    net = load_network("paper-6").replace(coupling=HKB)
    strip = _strip(net)
    sim = trajectory_bounds(simulate(net, T=200.0))[1]
    assert sim <= strip.bound <= 1.2 * sim  # 2.454 against the run's 2.232
    # the binding node is node 4 (alpha 0.17, beta 0.31, gamma 1.86): B^2 close to gamma / beta
    k = int(np.argmax(strip.thresholds))
    assert net.node_ids[k] == 4
    assert abs(strip.thresholds[k] ** 2 - net.gamma[k] / net.beta[k]) < 0.05
    assert all(ok for _, ok, _ in strip.checks)


def test_a_bound_below_a_threshold_is_rejected() -> None:
    net = load_network("paper-6").replace(coupling=HKB)
    strip = _strip(net)
    assert all(ok for _, ok, _ in check_strip(net, strip.bound))
    rows = check_strip(net, max(strip.thresholds) * (1 - 1e-6))  # tampered: just below node 4's root
    assert len(rows) == 2 and not rows[-1][1] and "node 4" in rows[-1][2]
    # each threshold is a root of the node's margin F_i
    for i, t in enumerate(strip.thresholds):
        f = margin(net.alpha[i], net.beta[i], net.gamma[i], net.omega[i], 0.0, t)
        assert abs(f) < 1e-10


@pytest.mark.parametrize("coupling", [HKB, HKBCoupling(a=-1.0, b=-1.0, c=2.0), FullState(c=1.0), NoCoupling()])
def test_runs_from_hostile_starts_never_leave_the_strip(coupling: object) -> None:
    """Starts on the strip's edge at the proof's worst position p = -omega^2 / (2 alpha B), others
    at random positions up to 6 apart and random velocities in the strip; strong HKB (c = 2)
    too, where the gain c (1 + D1^2) reaches 300."""
    net = load_network("paper-6").replace(coupling=coupling)
    strip = _strip(net)
    b = strip.bound
    rng = np.random.default_rng(11)
    for trial in range(4):
        x0 = np.c_[rng.uniform(-6, 6, net.N), rng.uniform(-b, b, net.N)]
        k = trial % net.N
        x0[k] = (-net.omega[k] ** 2 / (2 * net.alpha[k] * b), b)
        assert _max_speed(net, x0, 30.0) <= b * (1 + 1e-9)


@pytest.mark.slow  # extreme ratios: 20 s
def test_extreme_damping_ratios_and_entrainment() -> None:
    """alpha 100x smaller than beta (the worst position far out), a node near the Hopf point, a
    forcing: the strip still holds for runs from its edge."""
    net = Network(adjacency=complete_graph(3), alpha=np.array([0.005, 1.0, 0.3]), beta=np.array([2.0, 0.05, 1.0]),
                  gamma=np.array([0.5, 0.01, 3.0]), omega=np.array([1.5, 0.2, 0.9]),
                  x0=np.zeros((3, 2)), coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.5))
    net = net.replace(entrainment=Entrainment(amplitude=0.4, frequency=1.3))
    strip = _strip(net)
    b = strip.bound
    x0 = np.array([[-net.omega[0] ** 2 / (2 * net.alpha[0] * b), b], [3.0, -b], [-2.0, 0.0]])
    assert _max_speed(net, x0, 40.0) <= b * (1 + 1e-9)


def test_where_the_strip_does_not_apply() -> None:
    net = load_network("paper-6")
    assert "does not align" in str(prove_strip(net.replace(coupling=PartialState(c1=0.15, c2=0.15))))
    assert "does not align" in str(prove_strip(net.replace(coupling=HKBCoupling(a=1.0, b=-1.0, c=0.15))))
    assert isinstance(prove_strip(net.replace(coupling=PartialState(c1=0.0, c2=0.15))), VelocityStrip)
    flat = net.replace(alpha=np.r_[0.0, net.alpha[1:]], coupling=HKB)
    assert "alpha <= 0" in str(prove_strip(flat))
    assert threshold(0.0, 1.0, 1.0, 1.0, 0.0) is None and threshold(1.0, 0.0, 1.0, 1.0, 0.0) is None
    small = threshold(1.0, 1.0, -0.5, 0.0, 0.0)  # no oscillation, no forcing: F_i > 0 for every B > 0
    assert small is not None and small < 1e-11
    assert threshold(1.0, 1.0, 0.0, 0.0, 0.0) == pytest.approx(0.0, abs=1e-6)  # F_i = B^3


def test_prove_bounds_reports_the_strip() -> None:
    net = load_network("paper-6")
    hkb = prove_bounds(net.replace(coupling=HKB), methods=(NODEWISE, NETWORK))  # the strip alone
    assert not hkb.proven and hkb.strip is not None and hkb.velocity_bound == hkb.strip.bound
    d = hkb.to_dict()
    assert d["box"] is None and d["velocity_strip"]["v_M"] == hkb.strip.bound
    fsc = prove_bounds(net)  # FSC c = 0.15: node-wise sets, their v capped by the strip
    assert fsc.proven and fsc.strip is not None and fsc.box is not None and fsc.box.x2_max <= fsc.strip.bound
    assert fsc.contains(net.x0) and not fsc.contains(np.c_[net.x0[:, 0], np.full(net.N, 1.01 * fsc.strip.bound)])
