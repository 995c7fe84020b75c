"""The accurate integrator and what is read off a run."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hkbproof import FullState, HKBCoupling, InputError, SimulationDiverged, eta, load_network
from hkbproof.model.network import vector_field
from hkbproof.simulation.integrate import average_trajectory, simulate, trajectory_bounds


@pytest.mark.parametrize("coupling", [FullState(c=0.15), HKBCoupling(a=-1.0, b=-1.0, c=0.15)])
def test_default_tolerances_agree_with_a_tighter_run(coupling):
    net = load_network("paper-6").replace(coupling=coupling)
    traj = simulate(net, T=50.0)
    ref = solve_ivp(vector_field(net), (0, 50), net.x0.reshape(-1), method="DOP853", rtol=1e-13, atol=1e-14,
                    t_eval=traj.t)
    err = np.abs(traj.x.reshape(traj.t.size, -1) - ref.y.T).max()
    assert err < 1e-7


def test_eta_is_the_euclidean_norm_of_the_stacked_error():
    traj = simulate(load_network("paper-5"), T=5.0)
    k = 123
    e = traj.x[k] - traj.x[k].mean(axis=0)
    assert eta(traj)[k] == pytest.approx(np.linalg.norm(e.reshape(-1)))
    np.testing.assert_allclose(average_trajectory(traj)[k], traj.x[k].mean(axis=0))
    p_m, v_m = trajectory_bounds(traj)
    assert p_m == pytest.approx(np.abs(traj.x[:, :, 0]).max())
    assert v_m == pytest.approx(np.abs(traj.x[:, :, 1]).max())


def test_uniform_output_grid():
    traj = simulate(load_network("paper-6"), T=2.0, dt=0.05)
    np.testing.assert_allclose(np.diff(traj.t), 0.05)
    # the paper's N_T = T / dt samples on [0, T)
    assert traj.t[-1] == pytest.approx(1.95) and traj.x.shape == (40, 6, 2) and traj.duration == pytest.approx(2.0)


def test_divergence_is_reported_not_returned():
    net = load_network("paper-6")
    bad = net.replace(beta=-np.ones(6), alpha=-np.ones(6))  # negative damping: finite-time blow-up
    with pytest.raises(SimulationDiverged, match="diverged at t"):
        simulate(bad, T=50.0)


def _two(coupling: dict, gamma: float, omegas: tuple[float, float]):  # type: ignore[no-untyped-def]
    from hkbproof.io import network_from_dict

    nodes = [{"id": "a", "alpha": 1, "beta": 1, "gamma": gamma, "omega": omegas[0], "x0": [0.3, 0.0]},
             {"id": "b", "alpha": 1, "beta": 1, "gamma": gamma, "omega": omegas[1], "x0": [-0.3, 0.05]}]
    return network_from_dict({"adjacency": [[0, 1], [1, 0]], "nodes": nodes, "graph": {"coupling": coupling}})


def test_finite_time_growth_is_diverged_not_too_stiff() -> None:
    """Issue 31 item 5: HKB coupling a = -1, b = 10, c = 0.05 on two nodes blows up near t = 39.8
    (LSODA reaches |x| = 1000 there); the explicit integrator's step collapses as |x| grows, which
    used to exhaust the work budget and be called too stiff, after minutes."""
    import time

    net = _two({"kind": "hkb", "a": -1, "b": 10, "c": 0.05}, 0.1, (0.8, 0.8))
    start = time.process_time()
    with pytest.raises(SimulationDiverged, match=r"diverged at t = 3\d\.\d+ s: \|x\| = [\d.e+]+ \(node [ab]\); "
                                                 r"the state runs away while the step size collapses"):
        simulate(net, T=200.0)
    assert time.process_time() - start < 10.0  # within seconds (0.8 s here), not minutes


@pytest.mark.slow  # runs to the work budget (about 10 s)
def test_stiff_but_bounded_is_still_too_stiff() -> None:
    from hkbproof.errors import WorkBudgetExceeded

    net = _two({"kind": "fsc", "c": 1e5}, 1.0, (1.0, 1.2))  # the disagreement decays at rate 2e5: stiff, bounded
    with pytest.raises(WorkBudgetExceeded, match="too stiff"):
        simulate(net, T=200.0)


@pytest.mark.parametrize(("kw", "fragment"), [({"T": -1.0}, "T: must be a positive"), ({"dt": 0.0}, "dt:"),
                                             ({"rtol": 2.0}, "rtol")])
def test_bad_settings(kw, fragment):
    with pytest.raises(InputError, match=fragment):
        simulate(load_network("paper-6"), **kw)
