"""Laws the phase metrics obey (Hypothesis) and a few exact values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hkbproof.simulation.metrics import (
    cluster_phase,
    phases,
    rho_dyadic,
    rho_entrainment,
    rho_g,
    rho_g_chance,
    rho_g_independent,
    rho_k,
    sync_metrics,
)

phase_arrays = st.integers(2, 7).flatmap(
    lambda n: arrays(np.float64, (50, n), elements=st.floats(-np.pi, np.pi, allow_nan=False)))


@settings(max_examples=80, deadline=None)
@given(phase_arrays)
def test_values_lie_in_unit_interval(theta):
    for v in (rho_k(theta), rho_g(theta), rho_dyadic(theta)):
        assert np.all(v >= -1e-12) and np.all(v <= 1 + 1e-12)


@settings(max_examples=80, deadline=None)
@given(phase_arrays, st.floats(-10, 10))
def test_common_phase_shift_changes_nothing(theta, shift):
    # the cluster phase q(t) of eq. (15) is undefined where the mean phasor vanishes
    assume(np.abs(np.exp(1j * theta).mean(axis=1)).min() > 1e-6)
    for f in (rho_k, rho_g, rho_dyadic):
        np.testing.assert_allclose(f(theta + shift), f(theta), atol=1e-9)


@settings(max_examples=80, deadline=None)
@given(phase_arrays)
def test_dyadic_is_symmetric_with_unit_diagonal(theta):
    d = rho_dyadic(theta)
    np.testing.assert_allclose(d, d.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(d), 1.0)


@settings(max_examples=40, deadline=None)
@given(phase_arrays)
def test_constant_offsets_are_removed_by_rho_g(theta):
    # rho_g subtracts each node's mean relative phase: fixed offsets leave it at 1
    base = np.repeat(theta[:, :1], theta.shape[1], axis=1)
    offsets = np.linspace(0, 2, theta.shape[1])
    np.testing.assert_allclose(rho_g(base + offsets), 1.0, atol=1e-9)


def test_identical_signals_give_one():
    t = np.arange(0, 100, 0.01)
    x = np.repeat(np.sin(0.7 * t)[:, None], 4, axis=1)
    m = sync_metrics(x)
    np.testing.assert_allclose(m.rho_k, 1.0, atol=1e-9)
    np.testing.assert_allclose(m.rho_g_t, 1.0, atol=1e-9)
    np.testing.assert_allclose(m.rho_dyadic, 1.0, atol=1e-9)


def test_hilbert_phase_of_a_sine():
    t = np.arange(0, 200, 0.01)
    th = phases(np.sin(0.5 * t)[:, None])[:, 0]
    mid = slice(2000, -2000)  # away from the record's edges
    err = np.angle(np.exp(1j * (th[mid] - (0.5 * t[mid] - np.pi / 2))))
    assert np.max(np.abs(err)) < 1e-2


def test_cluster_phase_is_the_circular_mean():
    theta = np.array([[0.1, 0.3, -0.1]])
    assert cluster_phase(theta)[0] == pytest.approx(np.angle(np.exp(1j * theta).mean()))


def test_entrainment_index_of_a_locked_and_a_detuned_signal():
    t = np.arange(0, 200, 0.01)
    theta_zeta = 0.5 * t - np.pi / 2
    x = np.stack([np.sin(0.5 * t + 0.4), np.sin(0.9 * t)], axis=1)
    r = rho_entrainment(phases(x), theta_zeta)
    assert r[0] > 0.99 and r[1] < 0.1


def test_independent_phase_level():
    assert rho_g_independent(2) == pytest.approx(2 / np.pi, abs=3e-3)  # E|cos(u/2)| for two phases
    assert rho_g_independent(6) == pytest.approx(0.36, abs=0.01)      # the 'about 0.36'
    # large groups: the Rayleigh limit sqrt(pi / 4N) takes over where Monte Carlo agrees with it
    # (the Monte Carlo once held 200,000 x N phases at once: 8 GB at N = 1000)
    assert rho_g_independent(1000) == pytest.approx(np.sqrt(np.pi / 4000), rel=1e-3)
    assert rho_g_independent(10**6) == pytest.approx(np.sqrt(np.pi / 4e6), rel=1e-12)


def test_surrogates_are_seeded_and_near_the_independent_level_for_detuned_nodes():
    t = np.arange(0, 400, 0.05)
    rng = np.random.default_rng(0)
    x = np.sin(np.outer(t, rng.uniform(0.3, 1.2, 6)) + rng.uniform(0, 6, 6))
    theta = phases(x)
    a = rho_g_chance(theta, 30, seed=4)
    assert a == rho_g_chance(theta, 30, seed=4)
    assert a[0] == pytest.approx(rho_g_independent(6), abs=0.05)


def test_analytic_signal_matches_scipy():
    from scipy.signal import hilbert

    from hkbproof.simulation.metrics import analytic_signal

    x = np.random.default_rng(0).normal(size=(101, 3))
    for m in (101, 100):
        np.testing.assert_allclose(analytic_signal(x[:m]), hilbert(x[:m], axis=0), atol=1e-12)


def _common_drive(n: int, m: int, seed: int, independent: bool) -> np.ndarray:
    """Narrow-band signals around 0.5 Hz sampled at 20 Hz: one shared (plus a little own
    noise) or one per person."""
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(seed)
    sos = butter(2, [0.4, 0.6], btype="bandpass", fs=20.0, output="sos")
    own = sosfiltfilt(sos, rng.standard_normal((m, n)), axis=0)
    if independent:
        return own
    shared = sosfiltfilt(sos, rng.standard_normal(m))
    return shared[:, None] + 0.2 * own


def test_surrogate_p_values_separate_shared_from_independent_rhythms():
    from hkbproof.simulation.metrics import surrogate_test

    for independent, significant in ((False, True), (True, False)):
        x = _common_drive(5, 6000, seed=3, independent=independent)
        theta = phases(x)
        for method in ("shift", "phase"):
            test = surrogate_test(x, theta, 39, seed=1, method=method)
            assert (test.p_rho_g <= 0.05) is significant, (independent, method, test.p_rho_g)
            assert test.rho_g.shape == (39,) and test.rho_k.shape == (39, 5)
            if significant:
                assert test.p_rho_g == pytest.approx(1 / 40) and np.all(test.p_rho_k == 1 / 40)


def test_shift_surrogates_draw_the_chance_level_lags():
    x = _common_drive(4, 2000, seed=5, independent=True)
    m = sync_metrics(x, n_surrogates=25, seed=7)
    mean, p95 = rho_g_chance(phases(x), 25, seed=7)
    assert m.rho_g_chance == pytest.approx(mean) and m.rho_g_chance_p95 == pytest.approx(p95)
    d = m.to_dict()
    assert d["rho_g_p_value"] == max(s["rho_g_p_value"] for s in d["surrogate_tests"])
    assert [s["method"] for s in d["surrogate_tests"]] == ["shift", "phase"]
    assert sync_metrics(x).to_dict()["rho_g_p_value"] is None


def test_p_value_counts_ties_as_extreme():
    from hkbproof.simulation.metrics import p_value

    assert p_value(0.5, np.array([0.1, 0.5, 0.7])) == pytest.approx(3 / 4)
    assert p_value(0.9, np.array([0.1, 0.5, 0.7])) == pytest.approx(1 / 4)


def test_windowed_rho_g_forgives_a_slow_drift_of_relative_phase():
    from hkbproof.simulation.metrics import rho_g_windowed

    t = np.arange(0, 200, 0.05)
    theta = np.column_stack([0.6 * t, 0.6 * t + 2 * np.pi * t / 200, 0.6 * t - 1])
    whole = rho_g(theta).mean()
    assert rho_g_windowed(theta, 2 * t.size + 1) == pytest.approx(rho_g(theta))
    assert rho_g_windowed(theta, 201).mean() > 0.99 > whole + 0.2


@pytest.mark.slow  # 20 groups with 39 surrogates of each kind: 15-25 s
def test_p_values_are_calibrated_on_uncoupled_groups():
    """Issue 28: the calibration that held in the review, kept: over 20 groups of five people
    moving independently (no coupling, no common drive), the reported p-value of rho_g (the
    larger of the shift and the phase-randomisation tests) is below 0.05 in about 5 % of them at
    most: one group in 20, and one more for the binomial noise of 20 draws."""
    small = 0
    for seed in range(20):
        x = _common_drive(5, 4000, seed=100 + seed, independent=True)
        m = sync_metrics(x, n_surrogates=39, seed=seed)
        small += m.rho_g_p_value < 0.05
    assert small <= 2, small


def test_large_groups_skip_the_pair_matrices_and_say_so() -> None:
    """The N x N matrices are computed only up to the sizes that report them (rho_d up to
    DYADIC_UP_TO people, pair phases up to PAIRS_UP_TO): at 10^4 people they cost 7 GB, at 10^5 160 GB."""
    from hkbproof.simulation.metrics import DYADIC_UP_TO
    from hkbproof.simulation.relphase import PAIRS_UP_TO

    t = np.linspace(0, 60, 600)
    rng = np.random.default_rng(0)
    for n in (PAIRS_UP_TO + 50, DYADIC_UP_TO + 1):
        x = np.sin(t[:, None] * rng.uniform(0.9, 1.1, n) + rng.uniform(0, 6, n))
        m = sync_metrics(x)
        d = m.to_dict()
        names = tuple(str(k) for k in range(n))
        assert d["rho_dyadic"] is None and m.relative is not None and m.relative.pairs(names) == []
        assert m.rho_k.shape == (n,)
        if n <= DYADIC_UP_TO:
            assert m.rho_dyadic.shape == (n, n) and 0 < d["rho_dyadic_mean"] < 1
        else:
            assert m.rho_dyadic.size == 0 and d["rho_dyadic_mean"] is None
