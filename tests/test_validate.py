"""Simulation checks of the QUAD certificate (short runs; the report uses T = 200)."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.io import load_network
from hkbproof.quad.study import at_scale, findings, quad_study


@pytest.fixture(scope="module")
def study():
    net = load_network("paper-5")
    return quad_study(net, scale=1.45, bounds=(2.6, 0.96), T=20.0, extra_scales=(0.07,), scan_points=3, eps_points=3)


def test_simulated_eta_is_far_below_epsilon(study) -> None:
    r = study.result
    assert study.simulation["c"] == 1.45 and study.simulation["inside_box"]
    tail = study.simulation["eta_tail_max"]
    assert 0 < tail < r.epsilon / 100  # the theorem is conservative by orders of magnitude
    assert 0 < study.simulation["max_eta_over_bound"] < 1  # eta(t) below the transient bound at every t
    assert dict(study.extra)[0.07] > tail  # weaker coupling, larger disagreement


def test_scan_has_measured_tails_and_epsilon_curve(study) -> None:
    s = study.scan
    assert s.c[0] == 0.0 and max(s.c) > study.result.c_bar
    assert 1.45 in s.c and 0.07 in s.c
    assert all(np.isfinite(s.eta_tail))
    eps = [e for e in s.epsilon if e is not None]
    assert len(eps) == len(s.c_eps) and all(c > study.result.c_bar for c in s.c_eps)
    assert eps == sorted(eps, reverse=True)  # epsilon(c) decreases with c


def test_split_comparison_rows(study) -> None:
    rows = {row.label: row for row in study.splits}
    assert next(iter(rows)).startswith("paper")
    zero = rows["A = 0 (all of f_i bounded)"]
    assert zero.threshold == "every scale > 0" and zero.epsilon < study.result.epsilon


def test_findings_on_paper5(study) -> None:
    f = study.findings
    assert f["lambda2_literal"] == pytest.approx(0.0, abs=1e-12)  # (i): literal lambda_2 of the Kronecker product
    assert not f["L_N_symmetric"]
    assert f["mu2_unweighted"] < study.result.lambda2  # (ii): the unweighted V gets a smaller rate


def test_mu2_equals_lambda2_for_regular_graph() -> None:
    net = load_network("paper-6")  # complete graph: L_N symmetric
    r = quad_study(net, scale=1.5, bounds=(2.6, 2.1), simulate_runs=False).result
    f = findings(net, r)
    assert f["L_N_symmetric"] and f["mu2_unweighted"] == pytest.approx(r.lambda2)
    assert f["count_factor"] == pytest.approx(1.0)


def test_simulated_box_is_labelled_an_estimate() -> None:
    net = load_network("paper-5")
    st = quad_study(net, scale=1.45, bounds="simulated", T=10.0, scan_points=0)
    r = st.result
    assert r.box_source == "estimated" and r.box.x1_max >= 1.8  # x0 of node 3 is -1.8
    assert r.status == "estimate" and not r.certified and "estimate" in r.reason
    assert at_scale(net, 0.5).coupling.c == 0.5


def test_a_validation_that_cannot_run_keeps_the_certificate(monkeypatch) -> None:
    """Issue 28.8: the validating run hitting its work budget threw the certificate away; now
    the certificate stands, and the study says what the missing run leaves unchecked."""
    from hkbproof.errors import WorkBudgetExceeded
    from hkbproof.quad import study as study_module

    def stiff(network, T):
        raise WorkBudgetExceeded("integration stopped at t = 3 s (the work budget)")

    monkeypatch.setattr(study_module, "_run", stiff)
    net = load_network("paper-5")
    st = quad_study(net, scale=1.45, bounds=(2.6, 0.96), scan_points=0, extras=False)
    assert st.result.status == "conditional" and st.result.epsilon is not None and st.run is None
    assert "not made" in st.validation and "hypothesis 4" in st.validation
    assert st.to_dict()["validation_not_run"] == st.validation
    with pytest.raises(WorkBudgetExceeded):  # a box read off the run cannot be had without it
        quad_study(net, scale=1.45, bounds="simulated", scan_points=0, extras=False)
