"""The unrolled kernel (`sweep.unrolled`) against the lanes kernel: one scheme, equal to rounding,
on an irregular weighted graph, every coupling, members that differ in every input, two lane
blocks with padding, and a member that diverges."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from hkbproof.model.couplings import FullState, HKBCoupling, NoCoupling, PartialState
from hkbproof.model.network import Entrainment, Network
from hkbproof.sweep import executors, kernels, unrolled
from hkbproof.sweep import spec as sweep

# five nodes, degrees 1 to 3, weights from 0.3 to 2 (L_N not normal)
EDGES = [(0, 1, 0.5), (1, 2, 2.0), (2, 3, 1.0), (0, 3, 1.5), (1, 3, 0.3), (3, 4, 0.8)]
COUPLINGS = {"nc": NoCoupling(), "fsc": FullState(c=0.3, Gamma=(1.0, 0.6)), "psc": PartialState(c1=0.4, c2=0.2),
             "hkb": HKBCoupling(a=-1.0, b=-0.7, c=0.5)}


def _graph() -> np.ndarray:
    a = np.zeros((5, 5))
    for i, j, w in EDGES:
        a[i, j] = a[j, i] = w
    return a


def _members(kind: str, count: int = 70) -> list[Network]:
    """count members with random node parameters, initial states, strengths and entrainment;
    the last one diverges (negative damping of v^3)."""
    rng = np.random.default_rng(7)
    nets = []
    for _ in range(count):
        coupling = COUPLINGS[kind]
        if kind != "nc":  # the strengths scaled per member (HKB's a, b kept)
            scale = rng.uniform(0.5, 2.0)
            strengths = [p for p in type(coupling).parameters if p not in ("a", "b", "Gamma")]
            coupling = dataclasses.replace(coupling, **{p: getattr(coupling, p) * scale for p in strengths})
        nets.append(Network(adjacency=_graph(), alpha=rng.uniform(0.2, 0.8, 5), beta=rng.uniform(0.3, 1.7, 5),
                            gamma=rng.uniform(0.5, 1.9, 5), omega=rng.uniform(0.3, 0.9, 5),
                            x0=rng.uniform(-1.5, 1.5, (5, 2)), coupling=coupling,
                            entrainment=Entrainment(amplitude=rng.uniform(0, 1), frequency=rng.uniform(0.2, 1))))
    nets[-1] = nets[-1].replace(beta=-nets[-1].beta, x0=nets[-1].x0 * 3)
    return nets


@pytest.mark.parametrize("kind", list(COUPLINGS))
def test_unrolled_equals_lanes_to_rounding(kind: str) -> None:
    nets = _members(kind)
    batch = kernels.batch_from_networks(nets)
    # T = 5: the sample grid has interior samples (M = 108 for 101 steps' worth), the dense output runs
    lanes = kernels.integrate_batch(batch, T=5.0, dt=0.01)
    fast = kernels.integrate_batch(batch, T=5.0, dt=0.01, kernel="unrolled")
    assert np.array_equal(lanes.diverged, fast.diverged) and lanes.diverged.tolist() == [False] * 69 + [True]
    assert np.array_equal(np.isnan(lanes.x), np.isnan(fast.x))  # the same samples flagged
    scale = np.nanmax(np.abs(lanes.x))
    assert np.nanmax(np.abs(lanes.x - fast.x)) <= 1e-12 * scale
    # a member's numbers do not depend on the batch around it
    alone = kernels.integrate_batch(kernels.batch_from_networks(nets[66:67]), T=5.0, dt=0.01, kernel="unrolled")
    assert np.array_equal(alone.x[..., 0], fast.x[..., 66])


def test_generated_code_is_cached_per_graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    nets = _members("fsc", 2)
    indptr, indices, wts = kernels._coupling_csr(sp.csr_array(_graph()), "fsc")
    invn = 1.0 / np.array([2, 3, 2, 4, 1])
    text = unrolled.source(1, indptr, indices, wts, invn)
    assert "1.5" in text and "0.3" in text  # the graph's weights are literals in the code
    assert unrolled.source(1, indptr, indices, wts * 2, invn) != text
    monkeypatch.setenv("HKBPROOF_CACHE_DIR", str(tmp_path))
    assert unrolled.cache_dir() == tmp_path / "unrolled"
    first = unrolled.compiled(1, indptr, indices, wts, invn)
    assert unrolled.compiled(1, indptr, indices, wts, invn) is first
    assert kernels.integrate_batch(kernels.batch_from_networks(nets), T=1.0, dt=0.01, kernel="unrolled").x.shape[1:3] \
        == (5, 2)


def test_which_kernel_runs() -> None:
    big = sp.csr_array(np.ones((20, 20)) - np.eye(20))
    assert not unrolled.applies(20, 400) and not unrolled.worthwhile(big, 1e12)
    small = sp.csr_array(_graph())
    assert unrolled.worthwhile(small, 1e8) and not unrolled.worthwhile(small, 1e6)
    crowd = Network(adjacency=big.toarray(), alpha=np.full(20, 0.5), beta=np.ones(20), gamma=np.ones(20),
                    omega=np.full(20, 0.5), x0=np.zeros((20, 2)), coupling=FullState(c=0.1))
    with pytest.raises(ValueError, match="too large"):
        kernels.integrate_batch(kernels.batch_from_networks([crowd]), T=1.0, dt=0.01, kernel="unrolled")
    with pytest.raises(ValueError, match="kernel"):
        kernels.integrate_batch(kernels.batch_from_networks(_members("fsc", 1)), T=1.0, dt=0.01, kernel="fast")


def test_a_large_sweep_runs_unrolled_with_the_lanes_numbers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = {"network": {"directed": False, "multigraph": False, "graph": {},
                        "nodes": [{"id": k + 1, "alpha": 0.4 + 0.05 * k, "beta": 1.0, "gamma": 0.6 + 0.2 * k,
                                   "omega": 0.3 + 0.1 * k, "x0": [0.5 - 0.3 * k, 0.1]} for k in range(5)],
                        "edges": [{"source": i + 1, "target": j + 1, "weight": w} for i, j, w in EDGES]},
            "coupling": {"kind": "fsc", "c": 0.2}, "sweep": {"A_zeta": [0.0, 0.6], "omega_zeta": [0.4, 0.8]},
            "T": 20.0, "metrics": ["rho_g_mean", "rho_E", "rho_k"], "chunk_size": 3}
    plan = sweep.plan_sweep(spec)
    assert sweep.kernel_for(plan) == "lanes"  # 4 cells: not worth a compile
    lanes = executors.run_sweep(plan, tmp_path / "lanes", executor="serial")
    monkeypatch.setattr(unrolled, "MIN_MEMBER_STEPS", 0)
    assert sweep.kernel_for(plan) == "unrolled"
    fast = executors.run_sweep(plan, tmp_path / "fast", executor="serial")
    assert fast.to_dict()["kernel"] == "unrolled" and lanes.to_dict()["kernel"] == "lanes"
    assert np.array_equal(lanes.status, fast.status)
    for name in lanes.data:
        assert np.allclose(lanes.data[name], fast.data[name], rtol=1e-10, atol=1e-12), name
    with_seeds = sweep.plan_sweep({**spec, "sweep": {"graph_seed": [1, 2]}, "metrics": ["rho_g_mean"]})
    assert sweep.kernel_for(with_seeds) == "lanes"  # a graph per cell
