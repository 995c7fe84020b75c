"""`fit_recording` on synthetic recordings of known networks (the issue's required cases:
6 people, 100 Hz, 120 s, noise 2 % of the amplitude, +-1 ms timestamp jitter, seeded)."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof import InputError, PartialState
from hkbproof.fit.estimate import FitSettings, fit_recording
from hkbproof.fit.synthetic import synthetic_recording, true_network
from hkbproof.io import load_network, network_from_dict
from hkbproof.model.couplings import NoCoupling
from hkbproof.model.network import Entrainment
from hkbproof.simulation.experiment import MetricSettings

REQUIRED = {"T": 120.0, "rate": 100.0, "noise": 0.02, "jitter": 1e-3}


@pytest.fixture(scope="module")
def fitted():
    """kind -> (truth, FitResult) for recordings of paper-6 under that coupling, fitted once."""
    cache = {}

    def get(kind: str, **settings):
        if kind not in cache:
            truth = true_network(kind)
            rec = synthetic_recording(truth, seed=11, **REQUIRED)
            cache[kind] = truth, fit_recording(rec, settings=FitSettings(**settings))
        return cache[kind]

    return get


@pytest.mark.parametrize("kind", ["psc", "hkb", "fsc"])
def test_known_networks_are_recovered(fitted, kind):
    truth, res = fitted(kind)
    assert res.chosen == kind
    omega = np.array([n.params["omega"].value for n in res.result.nodes])
    np.testing.assert_allclose(omega, truth.omega, rtol=0.03)
    true_strengths = truth.coupling.strengths()
    for name, est in res.result.strengths.items():
        assert est.value == pytest.approx(true_strengths[name], rel=0.2), name
    assert res.fitted is not None
    assert abs(res.fitted.metrics.rho_g_mean - res.measured.rho_g_mean) < 0.05


@pytest.mark.parametrize("preset, phase", [("paper-5", 0.0), ("paper-6", 0.7)])
def test_people_following_a_metronome_are_fitted_as_entrained_not_coupled(preset, phase):
    """The classic confound (issue 28, item 5): uncoupled people driven by one metronome
    (amplitude 3, 5.5 rad/s) move together.  The drive explains it: "entrained" is chosen, its
    amplitude, frequency and phase are recovered, and the fitted network has no coupling.  On
    paper-5 the people move about 30 times slower than the drive, so the first window filters
    the drive out and the fit is made again with the drive's period (`window_note`)."""
    truth = load_network(preset).replace(coupling=NoCoupling(),
                                         entrainment=Entrainment(amplitude=3.0, frequency=5.5, phase=phase))
    res = fit_recording(synthetic_recording(truth, T=60.0, seed=2), settings=FitSettings(simulate=False))
    assert res.chosen == "entrained" and res.indistinguishable == ()
    s = res.result.strengths
    assert s["amplitude"].value == pytest.approx(3.0, rel=0.05) and s["amplitude"].identifiable
    assert s["frequency"].value == pytest.approx(5.5, rel=1e-3) and s["frequency"].identifiable
    assert s["phase"].value == pytest.approx(phase, abs=0.1)
    assert res.network.coupling == NoCoupling() and res.network.entrainment == res.result.fit.entrainment
    assert bool(res.window_note) == (preset == "paper-5")
    couplings = [p for p in res.protocols if p.kind in ("fsc", "psc", "hkb")]
    assert min(p.fit.cv_error for p in couplings) > 1.1 * res.result.fit.cv_error
    again = network_from_dict(res.network_dict())
    assert again.entrainment == res.network.entrainment


def test_hkb_is_identified_up_to_its_normalisation(fitted):
    _, res = fitted("hkb")
    s = res.result.strengths
    assert s["c"].identifiable and s["b"].identifiable
    assert not s["a"].identifiable and s["a"].value == -1.0 and s["a"].note.startswith("set by the normalisation")
    d = res.to_dict()
    hkb = next(p for p in d["protocols"] if p["kind"] == "hkb")
    assert set(hkb["coefficients"]) == {"c*a", "c*b"} and hkb["identifiable"]["a"] is False


def test_independent_people_are_fitted_as_nc_and_not_above_chance():
    truth = true_network("nc")
    rec = synthetic_recording(truth, seed=11, **REQUIRED)
    res = fit_recording(rec, settings=FitSettings(metrics=MetricSettings(n_surrogates=99, seed=5)))
    assert res.chosen == "nc" and res.result.strengths == {}
    assert res.measured.rho_g_p_value > 0.05
    np.testing.assert_allclose([n.params["omega"].value for n in res.result.nodes], truth.omega, rtol=0.03)


def test_noise_free_records_show_only_the_derivative_bias():
    """Without noise or jitter what is left is the Savitzky-Golay bias: 3 % on alpha, beta,
    gamma (the damping shows in the harmonics the filter attenuates), 0.2 % on omega."""
    truth = true_network("psc")
    res = fit_recording(synthetic_recording(truth, T=60.0, noise=0.0, jitter=0.0), settings=FitSettings(simulate=False))
    assert res.chosen == "psc" and res.fitted is None
    for p, rtol in (("alpha", 0.04), ("beta", 0.04), ("gamma", 0.04), ("omega", 0.004)):
        np.testing.assert_allclose([n.params[p].value for n in res.result.nodes], getattr(truth, p), rtol=rtol)
    for name, est in res.result.strengths.items():
        assert est.value == pytest.approx(0.15, rel=0.01) and est.identifiable, name


def test_a_given_graph_is_used_and_the_network_round_trips(fitted):
    ring = np.roll(np.eye(6), 1, axis=1) + np.roll(np.eye(6), -1, axis=1)
    truth = true_network("psc").replace(adjacency=ring, coupling=PartialState(c1=0.3, c2=0.2))
    rec = synthetic_recording(truth, T=80.0, seed=2)
    res = fit_recording(rec, adjacency=ring, graph_source="ring.json", settings=FitSettings(simulate=False))
    assert res.chosen == "psc" and res.graph_source == "ring.json"
    assert res.result.strengths["c1"].value == pytest.approx(0.3, rel=0.2)
    assert res.result.strengths["c2"].value == pytest.approx(0.2, rel=0.2)
    net = network_from_dict(res.network_dict())
    assert net.node_ids == rec.names and net.coupling == res.network.coupling
    np.testing.assert_array_equal(net.adjacency, ring)
    np.testing.assert_allclose(net.omega, res.network.omega)
    assert res.network_dict()["graph"]["T"] == pytest.approx(rec.duration)


def test_settings_and_short_records_are_checked():
    with pytest.raises(InputError, match="`coupling` 'spring'"):
        FitSettings(coupling="spring")
    rec = synthetic_recording(true_network("nc"), T=6.0, noise=0.0, jitter=0.0)
    with pytest.raises(InputError, match="too short to fit"):
        fit_recording(rec)


def test_identifiability_study_tabulates_recovery():
    from hkbproof.fit.synthetic import identifiability_study
    from hkbproof.report import render
    from hkbproof.report.fit import identifiability_document
    from hkbproof.reproduce import recipe_names

    (row,) = identifiability_study(kinds=("psc",), lengths=(30.0,), noises=(0.02,))
    assert (row.kind, row.chosen, row.noise, row.window_fraction) == ("psc", "psc", 0.02, 0.25)
    assert row.T == pytest.approx(30.0, abs=0.02) and 0 < row.omega_error < 0.03 and row.strength_error < 0.2
    md = render(identifiability_document([row], {"network": "paper-6", "rate": 100.0, "jitter": 1e-3, "seed": 0}),
                {}, "md")
    assert "| PSC | 30 | 2 % | PSC |" in md and "window / period" not in md
    assert "fitIdentifiability" in recipe_names()


def test_hostile_recordings_end_with_one_clear_error(tmp_path) -> None:
    """Issue 28.8: values near 1e300 ended in LinAlgError; a record too large for the fit ran for
    minutes.  Now: refused by name (values), a work budget that says what to change (size)."""
    from hkbproof import InputError
    from hkbproof.data.recordings import from_samples
    from hkbproof.errors import WorkBudgetExceeded
    from hkbproof.fit.estimate import FIT_MAX_VALUES

    t = np.arange(0, 30, 0.01)
    with pytest.raises(InputError, match=r"column 'a' holds values up to 1e.300"):
        from_samples(t, np.column_stack([1e300 * np.sin(t), 1e300 * np.cos(t)]), ("a", "b"))
    n = FIT_MAX_VALUES // 4 + 10
    tt = np.arange(n) / 100.0
    rng = np.random.default_rng(0)
    big = from_samples(tt, rng.standard_normal((n, 4)), ("a", "b", "c", "d"))
    with pytest.raises(WorkBudgetExceeded, match=r"exceed the fit's work budget.*resample to a lower rate"):
        fit_recording(big)


def test_a_fit_whose_simulation_hits_the_budget_is_kept(monkeypatch) -> None:
    """Issue 28.5: the fitted network's run hit the work budget and `fit` exited 1 with no
    output; now the fit is returned with the reason its simulation is missing."""
    from hkbproof.errors import WorkBudgetExceeded
    from hkbproof.fit import estimate

    def stiff(*args, **kwargs):
        raise WorkBudgetExceeded("integration stopped at t = 2 s (the work budget)")

    monkeypatch.setattr(estimate, "run_simulation", stiff)
    rec = synthetic_recording(true_network("fsc"), T=40.0, seed=2)
    res = fit_recording(rec, settings=FitSettings())
    assert res.fitted is None and "could not be simulated" in res.fitted_note and res.network is not None


def test_the_fit_says_whether_the_model_explains_the_recording() -> None:
    """Issue 28.6: a recording from the model is explained (white residuals, rho_g and rho_k
    reproduced); chirped rhythms whose amplitude drifts, which no HKB network makes, are not,
    with the numbers."""
    from hkbproof.data.recordings import from_samples

    res = fit_recording(synthetic_recording(true_network("psc"), T=90.0, seed=1))
    d = res.diagnostics
    assert d.explains and d.verdict.startswith("the model explains") and "estimate" in d.verdict
    assert sum(p > 0.01 for p in d.ljung_box_p) > len(d.ljung_box_p) / 2
    assert res.to_dict()["diagnostics"]["status"] == "estimate"
    t = np.arange(0, 90, 0.01)
    rng = np.random.default_rng(0)
    x = np.column_stack([np.sin(2 * np.pi * (0.3 + 0.002 * k) * t + 0.004 * t**2 * (1 + 0.3 * k) + k)
                         * (1 + 0.5 * np.sin(0.05 * t)) + 0.02 * rng.standard_normal(t.size) for k in range(5)])
    bad = fit_recording(from_samples(t, x, tuple("abcde"))).diagnostics
    assert not bad.explains and "not white" in bad.verdict and all(p < 0.01 for p in bad.ljung_box_p)
