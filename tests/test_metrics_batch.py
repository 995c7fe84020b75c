"""The batched metrics against `metrics.sync_metrics` on the same samples, and the Hilbert
transform against scipy.signal.hilbert (the paper's convention)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.signal

from hkbproof import io
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.network import Entrainment, Network
from hkbproof.simulation import metrics
from hkbproof.sweep import kernels, metrics_batch
from hkbproof.sweep.metrics_batch import GROUP, batch_metrics, hilbert_along_time


@pytest.mark.parametrize("m", [4050, 4001, 4000, 4006, 1201, 97, 81, 2])  # 5-smooth lengths and others (embedded)
def test_hilbert_is_scipy_signal_hilbert(m: int) -> None:
    """The imaginary part of scipy.signal.hilbert's analytic signal, which does not depend on
    the record's mean (the sweep transforms the raw positions), and that mean as a by-product."""
    x = np.random.default_rng(m).standard_normal((3, 5, m)) + np.arange(5)[:, None] - 1.7
    ref = scipy.signal.hilbert(x, axis=-1).imag
    np.testing.assert_allclose(hilbert_along_time(x), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hilbert_along_time(x - x.mean(axis=-1, keepdims=True)), ref, rtol=0, atol=1e-12)
    out = np.full_like(x, np.nan)
    spectrum = np.full((*x.shape[:-1], m // 2 + 1), np.nan, dtype=complex)  # what the sweep passes
    mean = np.full(x.shape[:-1], np.nan)
    assert hilbert_along_time(x, out=out, spectrum=spectrum, mean=mean) is out
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mean, x.mean(axis=-1), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="C-contiguous"):  # written through reshaped views, so never a strided one
        hilbert_along_time(x, out=np.empty((*x.shape[:-1], 2 * m))[..., ::2])


def _cells() -> list[Network]:
    """Cells of all couplings, with and without entrainment, paper-6 parameters jittered."""
    base = io.load_network("paper-6")
    rng = np.random.default_rng(7)
    out = []
    for k, cp in enumerate([FullState(c=0.15), PartialState(c1=0.3, c2=0.15), HKBCoupling(a=-1.0, b=-1.0, c=0.3)] * 4):
        ent = Entrainment(amplitude=float(rng.uniform(0, 1)), frequency=float(rng.uniform(0.1, 1)))
        out.append(base.replace(coupling=cp, omega=base.omega * rng.uniform(0.9, 1.1, 6),
                                entrainment=ent if k % 2 else None))
    return out


@pytest.fixture(scope="module")
def by_kind() -> list[tuple[kernels.BatchTrajectory, np.ndarray, list[Network]]]:
    runs = []
    nets = _cells()
    for kind in ("fsc", "psc", "hkb"):
        group = [n for n in nets if n.coupling.kind == kind]
        batch = kernels.batch_from_networks(group)
        runs.append((kernels.integrate_batch(batch, T=60.0, dt=0.01, sample_every=5), batch.frequency, group))
    return runs


def test_batched_metrics_equal_sync_metrics_on_the_same_samples(by_kind) -> None:  # type: ignore[no-untyped-def]
    keep = ("rho_g_mean", "rho_g_std", "rho_k", "rho_E", "eta_tail_max")
    for traj, freq, group in by_kind:
        got = batch_metrics(traj, freq, keep)
        for b in range(len(group)):
            pos = traj.x[:, :, 0, b]
            ref = metrics.sync_metrics(pos, theta_zeta=freq[b] * traj.t - np.pi / 2)
            assert abs(got["rho_g_mean"][b] - ref.rho_g_mean) <= 1e-12
            assert abs(got["rho_g_std"][b] - ref.rho_g_std) <= 1e-12
            assert abs(got["rho_E"][b] - ref.rho_E) <= 1e-12
            assert np.abs(got["rho_k"][b] - ref.rho_k).max() <= 1e-12
            e = traj.x[:, :, :, b] - traj.x[:, :, :, b].mean(axis=1, keepdims=True)
            eta = np.sqrt((e**2).sum(axis=(1, 2)))
            assert abs(got["eta_tail_max"][b] - eta[eta.size // 2:].max()) <= 1e-12


def test_a_cell_does_not_depend_on_its_group(by_kind) -> None:  # type: ignore[no-untyped-def]
    traj, freq, _ = by_kind[0]
    keep = ("rho_g_mean", "rho_g_std", "rho_E")
    alone = batch_metrics(kernels.BatchTrajectory(t=traj.t, x=traj.x[..., 1:2], diverged=traj.diverged[1:2]),
                          freq[1:2], keep)
    shifted = np.concatenate([traj.x[..., :1]] * (GROUP + 3) + [traj.x[..., 1:2]], axis=-1)
    crowd = batch_metrics(kernels.BatchTrajectory(t=traj.t, x=shifted, diverged=np.zeros(GROUP + 4, bool)),
                          np.r_[[freq[0]] * (GROUP + 3), freq[1]], keep)
    first = batch_metrics(kernels.BatchTrajectory(t=traj.t, x=traj.x[..., :1], diverged=traj.diverged[:1]),
                          freq[:1], keep)
    for name in keep:
        assert alone[name][0] == crowd[name][-1], name
        # cells after the first of a group reuse its entrainment phasor (same frequency): equal bit for bit
        assert np.all(crowd[name][:-1] == first[name][0]), name


def test_a_node_at_rest_has_phase_zero_as_in_sync_metrics() -> None:
    """A record of exact zeros (a node at rest at the origin) has the analytic signal 0, whose
    angle np.angle takes as 0: the batched metrics give sync_metrics' numbers, where the first
    version raised ZeroDivisionError (numba's Python error model), so no sweep could hold such a cell."""
    t = np.arange(450) * 0.05
    x = np.zeros((t.size, 3, 2, 2))
    x[:, 0, 0, :] = np.sin(t)[:, None]
    x[:, 1, 0, :] = np.cos(1.3 * t + 0.4)[:, None]
    keep = ("rho_g_mean", "rho_g_std", "rho_k", "rho_E")
    got = batch_metrics(kernels.BatchTrajectory(t=t, x=x, diverged=np.zeros(2, bool)), np.array([0.5, 0.5]), keep)
    ref = metrics.sync_metrics(x[:, :, 0, 0], theta_zeta=0.5 * t - np.pi / 2)
    assert abs(got["rho_g_mean"][0] - ref.rho_g_mean) <= 1e-12 and abs(got["rho_g_std"][0] - ref.rho_g_std) <= 1e-12
    assert abs(got["rho_E"][0] - ref.rho_E) <= 1e-12 and np.abs(got["rho_k"][0] - ref.rho_k).max() <= 1e-12


def test_workspaces_are_reused_and_bounded(by_kind) -> None:  # type: ignore[no-untyped-def]
    """The scratch arrays outlive a call (no page faults per group), their number stays at
    most the blocks that ran at once, those of another shape are replaced, not added, and
    workspaces larger than KEEP_BYTES are not kept; the numbers do not change."""
    traj, freq, _ = by_kind[0]
    keep = ("rho_g_mean", "rho_g_std", "rho_E", "rho_k")
    first = batch_metrics(traj, freq, keep)
    idle = metrics_batch._IDLE.qsize()
    assert 1 <= idle <= (os.cpu_count() or 1)
    for _ in range(3):
        again = batch_metrics(traj, freq, keep)
        assert metrics_batch._IDLE.qsize() == idle
        for name in keep:
            assert np.array_equal(again[name], first[name]), name
    short = kernels.BatchTrajectory(t=traj.t[:300], x=np.ascontiguousarray(traj.x[:300]), diverged=traj.diverged)
    batch_metrics(short, freq, keep)
    assert metrics_batch._IDLE.qsize() == idle
    big = metrics_batch.KEEP_BYTES // (8 * metrics_batch.GROUP * 3) + 1  # Hilbert transforms of 3 nodes > KEEP_BYTES
    t = np.arange(big) * 0.05
    x = np.broadcast_to(np.sin(t)[:, None, None, None], (big, 3, 2, 1)).copy()
    batch_metrics(kernels.BatchTrajectory(t=t, x=x, diverged=np.zeros(1, bool)), np.array([0.5]), ("rho_g_mean",))
    assert metrics_batch._IDLE.qsize() == idle - 1  # the one taken was of another shape, the new one too big to keep


_FRESH_OR_CACHED = """
import sys
import numpy as np
from hkbproof.sweep import kernels, metrics_batch
rng = np.random.default_rng(3)
t = np.arange(800) * 0.05
w = rng.uniform(0.8, 1.2, (1, 4, 1, 16))
x = np.sin(w * t[:, None, None, None] + rng.uniform(0, 6, (1, 4, 2, 16))) + 0.1 * rng.standard_normal((800, 4, 2, 16))
traj = kernels.BatchTrajectory(t=t, x=x, diverged=np.zeros(16, bool))
got = metrics_batch.batch_metrics(traj, rng.uniform(0.1, 1, 16), ("rho_k", "rho_g_mean", "rho_g_std", "rho_E"))
np.savez(sys.argv[1], **got)
"""


@pytest.mark.slow  # fresh processes compile the metrics: 10 s
def test_a_fresh_compile_gives_the_cached_numbers(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The process that compiles the metrics (an empty numba cache) and one that loads them from
    the cache give the same numbers bit for bit, so that a sweep split over processes equals
    the serial one.  (With `_cell_metrics` a separate callee, they differed by 1 ulp.)"""
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    for name in ("fresh", "cached"):
        subprocess.run([sys.executable, "-c", _FRESH_OR_CACHED, str(tmp_path / name)], env=env, check=True, timeout=600)
    fresh, cached = np.load(tmp_path / "fresh.npz"), np.load(tmp_path / "cached.npz")
    for key in fresh.files:
        assert np.array_equal(fresh[key], cached[key]), (key, np.abs(fresh[key] - cached[key]).max())
