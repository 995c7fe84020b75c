"""The soundness campaign in CI (`hkbproof.soundness.campaign`): certify (or prove bounds) on random
irregular weighted graphs, then try to break each certificate with runs from random states
inside its box (or proven set).  A single violation is a false certificate.  The large run is
benchmarks/soundness_campaign.py (counts in reports/SOUNDNESS.md)."""

from __future__ import annotations

import pytest

from hkbproof.soundness.campaign import run_campaign

pytestmark = pytest.mark.slow  # the campaign: about 80 s


@pytest.fixture(scope="module")
def summary():
    # 118 s here beside other jobs (15 QUAD: 9 fsc, 5 psc, 1 hkb; 2 contraction; 3 bounds: node-wise fsc
    # twice, the hkb strip alone); the network-function sets are broken-tested in test_bounds, the large
    # run is the benchmark
    return run_campaign(15, 2, 3, seed=20261212, n_spectrum=8, n_spectrum_large=1, n_bounds_large=1, n_quad_proven=4)


def test_no_certificate_is_broken(summary) -> None:
    counts = summary.counts()
    bad = [c.to_dict() for c in summary.cases if c.violation]
    assert counts["violations"] == 0, bad
    assert counts["worst_eta_over_bound"] <= 1.0
    assert counts["worst_measure_plus_rate"] is None or counts["worst_measure_plus_rate"] <= 1e-9
    assert counts["worst_level_ratio"] is None or counts["worst_level_ratio"] <= 1 + 1e-9
    assert counts["worst_spectrum_ratio"] <= 1.0


def test_the_campaign_certifies_enough_to_mean_something(summary) -> None:
    counts = summary.counts()
    assert counts["quad_cases"] == 15 and counts["contraction_cases"] == 2
    assert counts["quad_certified"] >= 12 and counts["runs_checked"] >= 30
    assert counts["quad_by_coupling"]["fsc"] >= 6 and counts["quad_by_coupling"]["psc"] >= 3
    assert counts["contraction_certified"] == 2
    # the HKB case is proven since the network energy (a strip alone before): every case proves something
    # and the large case (thousands of nodes, one ellipse for every node) is proven and survives its runs
    assert counts["bounds_cases"] == 4 and counts["bounds_proven"] >= 3
    assert counts["bounds_proven"] + counts["bounds_strip_only"] == 4
    assert counts["bounds_runs_checked"] >= 8
    # the spectrum's estimates are off by up to 3x on purpose: those below the truth are proven
    assert counts["spectrum_cases"] == 9 and counts["spectrum_lambda2_proven"] >= 3
    assert counts["exact_cases"] == 2 and counts["worst_exact_eta_over_bound"] <= 1.0  # the ulp constructions
    # QUAD on proven sets, M_i over the node ellipses: runs from the sets themselves
    assert counts["quad_proven_cases"] == 4 and counts["quad_proven_on_ellipses"] >= 2
    assert counts["worst_proven_eta_over_bound"] <= 1.0
