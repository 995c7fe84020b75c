"""Resampling, detrending, zero-phase band-pass, Savitzky-Golay derivatives and their bias."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof import InputError
from hkbproof.data.preprocess import (
    Preprocessing,
    bandpass,
    derivatives,
    movement_frequencies,
    preprocess,
    resample,
    savgol_gain,
    savgol_window,
    suggest_band,
)
from hkbproof.data.recordings import Recording
from hkbproof.simulation.metrics import phases


def test_cubic_spline_resampling_is_exact_for_cubics():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 10, 200))
    x = np.column_stack([t**3 - 2 * t, 0.5 * t**2])
    grid = np.linspace(t[0], t[-1], 77)
    np.testing.assert_allclose(resample(t, x, grid), np.column_stack([grid**3 - 2 * grid, 0.5 * grid**2]),
                               rtol=1e-9, atol=1e-9)


def test_derivatives_of_a_sinusoid_and_the_stated_bias():
    dt, w = 0.01, 0.8
    t = np.arange(0, 60, dt)
    x = np.sin(w * t)[:, None]
    window = savgol_window(np.array([w / (2 * np.pi)]), dt)
    assert window == pytest.approx(0.25 * 2 * np.pi / w)
    d = derivatives(x, dt, window)
    mid = slice(d.half, -d.half)
    np.testing.assert_allclose(d.velocity[mid, 0], w * np.cos(w * t[mid]), atol=2e-3 * w)
    np.testing.assert_allclose(d.acceleration[mid, 0], -w * w * np.sin(w * t[mid]), atol=2e-3 * w * w)
    # the numbers the module docstring states: window a quarter of the period, order 4
    period = 2 * np.pi / w
    assert 1 - savgol_gain(period, period / 4, dt, 1) == pytest.approx(7e-4, rel=0.1)
    assert 1 - savgol_gain(period, period / 4, dt, 2) == pytest.approx(5e-4, rel=0.1)
    assert 1 - savgol_gain(period / 3, period / 4, dt, 1) == pytest.approx(0.05, rel=0.1)
    assert 1 - savgol_gain(period / 3, period / 4, dt, 2) == pytest.approx(0.033, rel=0.1)


def test_movement_frequencies_and_the_suggested_band():
    t = np.arange(0, 100, 0.02)
    x = np.column_stack([np.sin(2 * np.pi * 0.4 * t), np.sin(2 * np.pi * 1.1 * t + 1)])
    f = movement_frequencies(x, 0.02)
    np.testing.assert_allclose(f, [0.4, 1.1], rtol=2e-3)
    assert suggest_band(f) == pytest.approx((0.2, 2.2), rel=3e-3)


def test_bandpass_keeps_the_phase_and_removes_drift():
    rate = 50.0
    t = np.arange(0, 120, 1 / rate)
    inside = np.sin(2 * np.pi * 0.5 * t)
    x = (inside + 0.02 * t + 0.3 * np.sin(2 * np.pi * 8 * t))[:, None]
    y = bandpass(x, rate, (0.25, 1.0))
    mid = slice(t.size // 4, -t.size // 4)
    np.testing.assert_allclose(y[mid, 0], inside[mid], atol=0.03)
    lag = np.angle(np.exp(1j * (phases(y) - phases(inside[:, None]))))[mid]
    assert np.abs(lag).max() < 0.02  # zero phase
    with pytest.raises(InputError, match="Nyquist"):
        bandpass(x, rate, (0.25, 30.0))


def test_preprocess_says_what_it_did():
    t = np.arange(0, 60, 0.05)
    x = np.column_stack([np.sin(t) + 0.1 * t, np.cos(1.3 * t)])
    rec = Recording(t=t, positions=x, names=("a", "b"), history=("read",))
    assert preprocess(rec, Preprocessing()) is rec
    out = preprocess(rec, Preprocessing(detrend=True, band=(0.05, 1.0)))
    assert out.history[0] == "read" and "linear trend" in out.history[1] and "zero phase" in out.history[2]
    assert abs(np.polyfit(t, out.positions[:, 0], 1)[0]) < 5e-3
    with pytest.raises(InputError, match="0 < LO < HI"):
        Preprocessing(band=(1.0, 0.5))
