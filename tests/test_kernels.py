"""The batched RK4 kernel against tight DOP853 and the accurate metrics path."""

from __future__ import annotations

import importlib
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hkbproof import io
from hkbproof.errors import InputError
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState, HKBCoupling, NoCoupling, PartialState
from hkbproof.model.network import Entrainment, Network, vector_field
from hkbproof.simulation import metrics
from hkbproof.sweep import kernels, kernels_large
from hkbproof.sweep.metrics_batch import batch_metrics

simulate = importlib.import_module("hkbproof.simulation.integrate")

COUPLINGS = {
    "nc": NoCoupling(),
    "fsc": FullState(c=0.15),
    "psc": PartialState(c1=0.3, c2=0.15),
    "hkb": HKBCoupling(a=-1.0, b=-1.0, c=0.3),
}


def _members(kind: str) -> list[Network]:
    """Two members per kind that differ in every per-member input the kernel takes."""
    base = io.load_network("paper-6").replace(coupling=COUPLINGS[kind])
    other = base.replace(omega=base.omega * 1.1, gamma=base.gamma[::-1].copy(),
                         entrainment=Entrainment(amplitude=0.7, frequency=0.45))
    if kind == "fsc":
        other = other.replace(coupling=FullState(c=0.4, Gamma=(1.0, 0.5)))
    return [base, other]


def _dop853(net: Network, t: np.ndarray) -> np.ndarray:
    """Tight DOP853 states at the times t, (M, N, 2)."""
    sol = solve_ivp(vector_field(net), (0.0, float(t[-1])), net.x0.reshape(-1), method="DOP853", t_eval=t,
                    rtol=1e-12, atol=1e-14)
    return sol.y.T.reshape(t.size, net.N, 2)


@pytest.mark.parametrize("kind", list(COUPLINGS))
def test_rk4_matches_dop853_and_accurate_metrics(kind: str) -> None:
    nets = _members(kind)
    traj = kernels.integrate_batch(kernels.batch_from_networks(nets), T=200.0, dt=0.01, sample_every=5)
    assert not traj.diverged.any()
    assert traj.t.size == 4000 and traj.t[-1] == pytest.approx(199.95)  # every fifth step, over [0, T): N_T = T / 0.05
    keep = ("rho_g_mean", "rho_g_std", "rho_k", "rho_E")
    got = batch_metrics(traj, kernels.batch_from_networks(nets).frequency, keep)
    for b, net in enumerate(nets):
        ref = simulate.simulate(net, T=200.0, dt=0.01, rtol=1e-12, atol=1e-14)
        # state error on the samples (RK4 against tight DOP853: about 1e-8, benchmarks/RESULTS.md)
        err = np.abs(traj.x[:, :, :, b] - _dop853(net, traj.t)).max()
        assert err <= 1e-6, err
        # metrics from the 0.05 s samples against the accurate path on the 0.01 s grid
        freq = net.entrainment.frequency if net.entrainment else 1.0
        m = metrics.sync_metrics(ref.positions, theta_zeta=freq * ref.t - np.pi / 2)
        assert abs(got["rho_g_mean"][b] - m.rho_g_mean) <= 1e-3
        assert abs(got["rho_g_std"][b] - m.rho_g_std) <= 1e-3
        assert np.abs(got["rho_k"][b] - m.rho_k).max() <= 1e-3
        assert abs(got["rho_E"][b] - m.rho_E) <= 1e-3


def test_member_results_do_not_depend_on_the_batch() -> None:
    nets = _members("hkb")
    alone = kernels.integrate_batch(kernels.batch_from_networks(nets[1:]), T=5.0, dt=0.01)
    crowd = [nets[0]] * 70 + [nets[1]]  # the member lands in the second lane block
    batched = kernels.integrate_batch(kernels.batch_from_networks(crowd), T=5.0, dt=0.01)
    assert np.array_equal(alone.x[..., 0], batched.x[..., -1])


@pytest.mark.parametrize("kernel", ["lanes", "unrolled"])
@pytest.mark.parametrize("T", [0.4, 0.45, 0.75])  # 8, 9 and 15 samples: a full, a one-sample and a 7-sample last stage
def test_samples_are_written_record_major_up_to_the_last(kernel: str, T: float) -> None:
    """Each member's node and component is one contiguous record (`records`, what the metrics
    read), every sample of it written, the last STAGE-full too: the samples into memory full of
    NaN equal the step-by-step RK4 of `simulate` (the same scheme, one network at a time)."""
    nets = _members("psc")
    batch = kernels.batch_from_networks(nets)
    memory = kernels.sample_buffer(kernels.sample_shape(batch, T=T, dt=0.01))
    memory.fill(np.nan)
    traj = kernels.integrate_batch(batch, T=T, dt=0.01, buffer=memory, kernel=kernel)
    assert traj.records.flags.c_contiguous and np.shares_memory(traj.records, memory)
    assert traj.records.shape == (2, 6, 2, round(T / 0.05)) and not np.isnan(traj.records).any()
    for b, net in enumerate(nets):
        assert np.abs(traj.x[..., b] - _dop853(net, traj.t)).max() <= 1e-9


def test_reused_sample_memory_gives_the_same_samples() -> None:
    """A buffer that held another batch's samples (NaN where a member diverged) is overwritten
    completely; one that is too small, or of another dtype, is refused."""
    nets = _members("fsc")
    batch = kernels.batch_from_networks(nets)
    fresh = kernels.integrate_batch(batch, T=5.0, dt=0.01)
    memory = kernels.sample_buffer((2 * int(np.prod(kernels.sample_shape(batch, T=5.0))),))
    memory.fill(np.nan)
    wild = nets[0].replace(gamma=np.full(nets[0].N, 50.0), x0=np.full((nets[0].N, 2), 30.0))
    wild_run = kernels.integrate_batch(kernels.batch_from_networks([wild] * 3), T=5.0, dt=0.01, buffer=memory)
    assert wild_run.diverged.all()
    del wild_run
    again = kernels.integrate_batch(batch, T=5.0, dt=0.01, buffer=memory)
    assert np.array_equal(fresh.x, again.x) and np.shares_memory(again.x, memory)
    for bad in (memory[:10], memory.astype(np.float32)):
        with pytest.raises(ValueError, match="buffer"):
            kernels.integrate_batch(batch, T=5.0, dt=0.01, buffer=bad)


@pytest.mark.slow  # 10^4 nodes: 10-20 s each
@pytest.mark.parametrize("weighted", [False, True])  # unit weights take a path of their own
def test_sparse_node_parallel_path_agrees_with_batch_kernel(weighted: bool) -> None:
    adj = graphs.random_sparse_graph(40, 6, seed=3)
    if weighted:
        w = np.random.default_rng(5).uniform(0.2, 2.0, (40, 40))
        adj = type(adj)(adj.multiply(w + w.T))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    assert deg.min() > 0
    rng = np.random.default_rng(0)
    net = Network(adjacency=adj, alpha=rng.uniform(0.2, 0.8, 40), beta=rng.uniform(0.3, 1.7, 40),
                  gamma=rng.uniform(0.5, 1.9, 40), omega=rng.uniform(0.3, 0.9, 40),
                  x0=rng.uniform(-1, 1, (40, 2)), coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.2),
                  entrainment=Entrainment(amplitude=0.3, frequency=0.5))
    # 80 samples (every tenth step over [0, T)): both paths sample the same steps
    big = kernels_large.integrate_large(net, T=8.0, dt=0.01, sample_every=10)
    small = kernels.integrate_batch(kernels.batch_from_networks([net]), T=8.0, dt=0.01, sample_every=10)
    assert big.x.shape == small.x.shape == (80, 40, 2, 1)
    assert np.abs(big.x - small.x).max() < 1e-10
    ref = simulate.simulate(net, T=8.0, dt=0.1, rtol=1e-12, atol=1e-14)
    assert np.abs(big.x[..., 0] - ref.x).max() < 1e-6
    single = kernels_large.integrate_large(net, T=8.0, dt=0.01, sample_every=10, dtype=np.float32)
    assert single.x.dtype == np.float32 and np.abs(single.x - big.x).max() < 1e-6


@pytest.mark.slow  # a fresh interpreter compiles or loads the kernels: 10-25 s
def test_large_path_runs_from_numbas_cache_in_a_fresh_process() -> None:
    """A fresh interpreter whose first numba call is `integrate_large`, run twice so that the
    second loads the compiled code from the cache: both exit cleanly (before the fix each one
    that found the cache segfaulted, numba issue 8578)."""
    code = ("import sys; from hkbproof import io; from hkbproof.sweep import kernels_large; "
            "tr = kernels_large.integrate_large(io.load_network('paper-6'), T=1.0, parallel=sys.argv[1] == 'p'); "
            "print(tr.x.shape)")
    for mode in ("s", "p", "s", "p"):
        run = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, timeout=600)
        assert run.returncode == 0 and run.stdout.strip() == "(10, 6, 2, 1)", (mode, run.returncode, run.stderr[-500:])


def test_diverging_member_is_flagged_and_isolated() -> None:
    good = io.load_network("paper-6").replace(coupling=FullState(c=0.15))
    bad = good.replace(beta=-np.abs(good.beta))  # negative damping of v^3: finite-time blow-up
    both = kernels.integrate_batch(kernels.batch_from_networks([good, bad, good]), T=50.0, dt=0.01)
    assert both.diverged.tolist() == [False, True, False]
    assert np.isnan(both.x[-1, :, :, 1]).all()
    alone = kernels.integrate_batch(kernels.batch_from_networks([good]), T=50.0, dt=0.01)
    assert np.array_equal(both.x[..., 0], alone.x[..., 0])
    m = batch_metrics(both, np.ones(3), ("rho_g_mean",))
    assert np.isnan(m["rho_g_mean"][1]) and np.isfinite(m["rho_g_mean"][[0, 2]]).all()


@pytest.mark.parametrize(("T", "dt", "every"), [(-1.0, 0.01, 10), (10.0, 0.0, 10), (10.0, 0.01, 7)])
def test_bad_integration_settings(T: float, dt: float, every: int) -> None:
    batch = kernels.batch_from_networks([io.load_network("paper-6")])
    with pytest.raises(InputError):
        kernels.integrate_batch(batch, T=T, dt=dt, sample_every=every)
