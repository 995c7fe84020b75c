"""Relative phase (issue 31, item 1) and the phase conventions (item 2), on signals whose answer
is known."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.simulation.metrics import centred, phases, sync_metrics
from hkbproof.simulation.relphase import circular_std_deg, histogram, mode, relative_phases, wrap_deg

T = np.arange(0.0, 200.0, 0.01)


def _signals(*lags_deg: float, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([np.sin(2 * np.pi * 0.5 * T - np.radians(lag)) + noise * rng.standard_normal(T.size)
                            for lag in lags_deg])


def test_in_phase_and_anti_phase_look_alike_to_rho_d_but_not_to_the_mean_relative_phase() -> None:
    m = sync_metrics(_signals(0.0, 180.0, 10.0, 90.0))
    assert m.rho_dyadic[0, 1] == pytest.approx(1.0, abs=1e-3) == pytest.approx(m.rho_dyadic[0, 2], abs=1e-3)
    rel = m.relative
    assert rel is not None
    pairs = {(p["a"], p["b"]): p for p in rel.pairs(("a", "b", "c", "d"))}
    assert pairs["a", "b"]["mean_deg"] == pytest.approx(180.0, abs=0.5) and pairs["a", "b"]["mode"] == "anti-phase"
    assert pairs["a", "c"]["mean_deg"] == pytest.approx(10.0, abs=0.5) and pairs["a", "c"]["mode"] == "in-phase"
    assert pairs["a", "d"]["mean_deg"] == pytest.approx(90.0, abs=0.5) and pairs["a", "d"]["mode"] == "neither"
    assert pairs["b", "c"]["mean_deg"] == pytest.approx(-170.0, abs=0.5)  # b lags a by 180, c by 10: (-180, 180]
    assert pairs["a", "b"]["histogram"][-1] == pytest.approx(1.0, abs=0.01)  # all of |phi| in 160-180
    assert pairs["a", "d"]["histogram"][4] == pytest.approx(1.0, abs=0.01)  # 80-100
    assert pairs["a", "c"]["circular_std_deg"] < 1.0


def test_the_spread_is_the_circular_standard_deviation() -> None:
    # von-Mises-like jitter of the relative phase with known R: sd = sqrt(-2 ln R)
    rng = np.random.default_rng(1)
    delta = rng.normal(0.0, np.radians(20.0), 200_000)  # wrapped normal: R = exp(-s^2/2)
    theta = np.column_stack([delta, np.zeros_like(delta)])
    rel = relative_phases(theta)
    assert rel.pair_r[0, 1] == pytest.approx(np.exp(-np.radians(20.0) ** 2 / 2), rel=1e-3)
    assert circular_std_deg(rel.pair_r[0, 1]) == pytest.approx(20.0, rel=0.01)  # exact for the wrapped normal
    h = histogram(delta)
    assert h.sum() == pytest.approx(1.0) and h[0] == pytest.approx(0.6827, abs=0.005)  # |N(0, 20)| <= 20: 68 %


def test_uniform_relative_phase_has_no_mode_and_a_flat_histogram() -> None:
    rng = np.random.default_rng(2)
    theta = rng.uniform(-np.pi, np.pi, (100_000, 2))
    (pair,) = relative_phases(theta).pairs(("p", "q"))
    assert pair["mode"] == "neither" and pair["R"] < 0.01
    assert np.allclose(pair["histogram"], 1 / 9, atol=0.01)


@pytest.mark.parametrize(("mean", "r", "expected"), [(0.0, 0.9, "in-phase"), (-30.0, 0.9, "in-phase"),
                                                     (31.0, 0.9, "neither"), (150.0, 0.9, "anti-phase"),
                                                     (-179.0, 0.9, "anti-phase"), (0.0, 0.4, "neither")])
def test_mode_boundaries(mean: float, r: float, expected: str) -> None:
    assert mode(mean, r) == expected


def test_angles_wrap_into_the_half_open_interval() -> None:
    assert wrap_deg(np.radians([-180.0, 180.0, 540.0, -190.0])).tolist() == pytest.approx([180.0, 180.0, 180.0, 170.0])


def test_each_person_against_the_cluster_phase_is_the_angle_of_rho_k() -> None:
    m = sync_metrics(_signals(0.0, 40.0, 80.0, noise=0.05))
    rel = m.relative
    assert rel is not None
    assert rel.group_r == pytest.approx(m.rho_k)
    assert [g["mean_deg"] for g in rel.group(("a", "b", "c"))] == pytest.approx([40.0, 0.0, -40.0], abs=1.0)


def _multisyncpy_kuramoto() -> np.ndarray:
    """The series of multiSyncPy's own test (tests/test_basic.py, get_basic_kuramoto_data:
    seed 42, K 0.5, alpha 0.5, dt 0.01, 1000 steps), generated here by the same recursion: the
    phases step by dt (omega + K r sin(psi - theta)) plus alpha sqrt(dt) noise, with their psi
    the arithmetic mean of the phases and their r the Frobenius norm of (cos, sin), i.e. sqrt(N)."""
    rng = np.random.RandomState(42)  # their np.random.seed(42) stream
    ph = np.array([0.0, 0.4, 0.8, 1.2, 1.6]) * np.pi
    omega = np.array([1.0, 1.5, 2.0, 2.5, 3.0])
    rows = []
    for _ in range(1000):
        rows.append(ph)
        ph = ph + 0.01 * (omega + 0.5 * np.sqrt(ph.size) * np.sin(ph.mean() - ph)) + 0.5 * rng.normal(0, 0.1, 5)
    return np.sin(np.array(rows))


def test_center_none_gives_multisyncpy_published_rho() -> None:
    x = _multisyncpy_kuramoto()
    assert sync_metrics(x, center="none").rho_g_mean == pytest.approx(0.8149785584909867, abs=1e-12)  # theirs
    assert sync_metrics(x).rho_g_mean == pytest.approx(0.8017, abs=1e-4)  # the paper's convention differs


def test_linear_centring_removes_a_drift_that_biases_the_phase() -> None:
    drift = _signals(0.0, 90.0) + np.linspace(0.0, 3.0, T.size)[:, None]
    assert np.allclose(centred(drift, "linear"), centred(_signals(0.0, 90.0), "linear"), atol=1e-9)
    clean = phases(_signals(0.0, 90.0))
    err_mean = np.abs(np.angle(np.exp(1j * (phases(drift) - clean)))).mean()
    err_linear = np.abs(np.angle(np.exp(1j * (phases(drift, center="linear") - clean)))).mean()
    assert err_linear < 0.05 < err_mean
    with pytest.raises(ValueError, match="center 'median'"):
        centred(drift, "median")


def test_a_large_group_keeps_the_group_phases_and_drops_the_pair_lists() -> None:
    from hkbproof.report.document import Table
    from hkbproof.report.relphase import relative_phase_blocks
    from hkbproof.simulation.relphase import PAIRS_UP_TO

    rng = np.random.default_rng(3)
    n = PAIRS_UP_TO + 1
    x = np.sin(2 * np.pi * 0.5 * T[:4000, None] * rng.uniform(0.95, 1.05, n)[None, :])
    m = sync_metrics(x, window=501, block=500, dt=0.01)
    names = tuple(f"p{k}" for k in range(n))
    assert m.relative is not None and m.windows is not None
    d = m.relative.to_dict(names)
    assert d["pairs"] is None and len(d["relative_to_group"]) == n
    assert m.windows.phi_deg is None and ",phi," not in m.windows.csv_text(names, 0.0, 0.01)
    blocks = relative_phase_blocks(m.relative, names, None)
    assert sum(isinstance(b, Table) for b in blocks) == 1  # the group table only
