"""Sweep specs, the chunk store and the executors: the same arrays whatever runs them, bit for
bit, statuses included.  (A worker process that loads the metrics from numba's cache once
rounded them 1 ulp away from the process that compiled them, which CI saw as 2.2e-16 in
rho_g_mean; see the note above `_cell_metrics` in hkbproof/sweep/metrics_batch.py.)"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hkbproof import progress
from hkbproof.errors import InputError
from hkbproof.sweep import executors
from hkbproof.sweep import spec as sweep


def _spec(**changes: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "network": "paper-6", "coupling": {"kind": "fsc", "c": 0.15},
        "sweep": {"omega_zeta": {"start": 0.3, "stop": 0.9, "num": 3}, "A_zeta": [0.0, 0.8]},
        "T": 20.0, "dt": 0.01, "chunk_size": 4,
        "metrics": ["rho_g_mean", "rho_g_std", "rho_E", "rho_k", "eta_tail_max"],
    }
    spec.update(changes)
    return spec


def _same(a: executors.SweepResult, b: executors.SweepResult) -> None:
    assert a.data.keys() == b.data.keys()
    for name in a.data:
        assert np.array_equal(np.isnan(a.data[name]), np.isnan(b.data[name])), name
        assert np.array_equal(a.data[name], b.data[name], equal_nan=True), (
            name, float(np.nanmax(np.abs(a.data[name] - b.data[name]))), a.data[name], b.data[name])
    assert np.array_equal(a.status, b.status)


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> executors.SweepResult:
    return executors.run_sweep(sweep.plan_sweep(_spec()), tmp_path_factory.mktemp("serial"), executor="serial")


def test_grid_shape_and_values(serial: executors.SweepResult) -> None:
    assert serial.plan.dims == ("omega_zeta", "A_zeta")
    assert serial.data["rho_g_mean"].shape == (3, 2)
    assert serial.data["rho_k"].shape == (3, 2, 6)
    for name in ("rho_g_mean", "rho_E", "rho_k"):
        assert np.all((serial.data[name] >= 0) & (serial.data[name] <= 1 + 1e-12))
    # the entrainment index rises with the amplitude at every frequency (paper fig. rhoEplotFSC)
    assert np.all(serial.data["rho_E"][:, 1] > serial.data["rho_E"][:, 0])
    saved = executors.load_result(serial.out_dir / "sweep.npz")
    assert saved["dims"]["rho_k"] == ["omega_zeta", "A_zeta", "node"]
    assert np.allclose(saved["coords"]["omega_zeta"], [0.3, 0.6, 0.9], rtol=0, atol=1e-15)
    assert np.array_equal(saved["rho_E"], serial.data["rho_E"])


def test_chunk_size_does_not_change_numbers(serial: executors.SweepResult, tmp_path: Path) -> None:
    for size in (1, 5, 100):
        other = executors.run_sweep(sweep.plan_sweep(_spec(chunk_size=size)), tmp_path / str(size), executor="serial")
        _same(serial, other)


def test_process_pool_matches_serial(serial: executors.SweepResult, tmp_path: Path) -> None:
    res = executors.run_sweep(sweep.plan_sweep(_spec(chunk_size=3)), tmp_path, executor="processes", workers=2)
    assert res.chunks_computed == 2
    _same(serial, res)


@pytest.mark.filterwarnings("ignore:Port 8787 is already in use:UserWarning")
def test_dask_matches_serial(serial: executors.SweepResult, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        res = executors.run_sweep(sweep.plan_sweep(_spec(chunk_size=2)), tmp_path, executor="dask",
                                  scheduler=cluster.scheduler_address)
    assert res.chunks_computed == 3
    _same(serial, res)


def test_resume_computes_only_missing_chunks(serial: executors.SweepResult, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    plan = sweep.plan_sweep(_spec())
    first = executors.run_sweep(plan, tmp_path, executor="serial")
    (tmp_path / "chunks" / "chunk-00001.npz").unlink()
    (tmp_path / "chunks" / "chunk-00000.npz").write_bytes(b"truncated")  # a torn file is recomputed
    seen = io.StringIO()
    with monkeypatch.context() as m:
        m.setattr(progress, "QUIET_FOR", 0.0)
        m.setattr(progress, "EVERY", 0.0)
        with progress.reporting("test", seen):
            again = executors.run_sweep(plan, tmp_path, executor="serial")
    assert (again.chunks_computed, again.chunks_resumed) == (2, 0)
    assert seen.getvalue().splitlines()[-1].endswith("sweep: chunks done 2/2")
    _same(first, again)
    third = executors.run_sweep(plan, tmp_path, executor="serial")
    assert third.chunks_computed == 0
    with pytest.raises(InputError, match="different sweep"):
        executors.run_sweep(sweep.plan_sweep(_spec(T=30.0)), tmp_path, executor="serial")


def test_seeds_and_divergence_are_flagged(tmp_path: Path) -> None:
    spec = _spec(sweep={"graph_seed": [0, 1, 2], "beta": [-1.0, 1.0]}, random_graph={"p": 0.5, "w_max": 2.0},
                 metrics=["rho_g_mean"], chunk_size=3)
    spec.pop("coupling")
    res = executors.run_sweep(sweep.plan_sweep(spec), tmp_path, executor="serial")
    st = res.status
    assert set(np.unique(st)) <= {0, 1, 2}
    assert np.all(st[:, 0] != 0)  # beta = -1 on every node blows up (or the graph is invalid)
    assert np.all(np.isnan(res.data["rho_g_mean"][st != 0]))
    assert np.all(np.isfinite(res.data["rho_g_mean"][st == 0]))
    # G(6, 0.5) leaves a node isolated for seed 0, not for seeds 1, 2
    assert st[0].tolist() == [2, 2] and (st[1:, 1] == 0).all()
    x0 = _spec(sweep={"x0_seed": [1, 2]}, metrics=["rho_g_mean"])
    a = executors.run_sweep(sweep.plan_sweep(x0), tmp_path / "x0", executor="serial")
    assert a.data["rho_g_mean"][0] != a.data["rho_g_mean"][1]


@pytest.mark.parametrize(("changes", "fragment"), [
    ({"sweep": {"kappa": [1.0]}}, "sweep.kappa: unknown parameter"),
    ({"sweep": {"c1": [1.0]}}, "sweep.c1: unknown parameter 'c1' of coupling 'fsc' (did you mean 'c'?)"),
    ({"sweep": {"c": []}}, "sweep.c: expected 1 to"),
    ({"sweep": {"c": {"start": 0, "stop": 1, "num": 0}}}, "'num' must be an integer from 1"),
    ({"sweep": {}}, "spec.sweep"),
    ({"T": -5.0}, "spec.T: must be positive"),
    ({"dt": 0.0}, "spec.dt"),
    ({"metrics": ["rho_x"]}, "unknown metric 'rho_x'"),
    ({"sweep": {"c": [0.1]}, "metrics": ["rho_E"]}, "rho_E needs an entrainment"),
    ({"sweep": {"omega[7]": [0.5]}}, "node 7 does not exist"),
    ({"sweep": {"c": [-0.1]}}, "must be non-negative"),
    ({"colour": "red"}, "unknown field 'colour'"),
    ({"network": "no-such-network"}, "no such file or preset"),
])
def test_bad_specs_name_the_fault(changes: dict[str, Any], fragment: str) -> None:
    with pytest.raises(InputError, match=None) as info:
        sweep.plan_sweep(_spec(**changes))
    assert fragment in str(info.value)


def test_node_parameters_are_named_by_the_graph_files_ids(tmp_path: Path) -> None:
    """Issue 10, item 6: "omega[5]" on paper-6 is the node the paper calls 5 (row 4), the report
    says node 5, and "omega[6]" exists."""
    from hkbproof.report import render
    from hkbproof.report.sweep import sweep_document

    plan = sweep.plan_sweep(_spec(sweep={"omega[5]": [0.2, 0.9]}, metrics=["rho_g_mean", "rho_k"]))
    batch = sweep._cells_batch(plan, plan.cell_values(0, 2), plan.network.adjacency)
    changed = np.flatnonzero(np.any(batch.omega != plan.network.omega[:, None], axis=1))
    assert changed.tolist() == [4] and plan.network.node_ids[4] == 5
    res = executors.run_sweep(plan, tmp_path, executor="serial")
    md = render(sweep_document(res, {}), res.to_dict(), "md")
    assert "$\\omega$ of node 5" in md and "| node 5 |" in md and "| node 6 |" in md
    assert sweep.plan_sweep(_spec(sweep={"omega[6]": [0.5]}, metrics=["rho_g_mean"])).dims == ("omega[6]",)
