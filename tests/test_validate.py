"""Simulation checks of the QUAD certificate (short runs; the report uses T = 200)."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.io import load_network
from hkbproof.validate import findings, quad_study, simulated_bounds, with_coupling


@pytest.fixture(scope="module")
def study():
    net = load_network("paper-5")
    return quad_study(net, c=1.45, bounds=(2.6, 0.96), T=20.0, extra_c=(0.07,), scan_points=3, eps_points=4)


def test_simulated_eta_is_far_below_epsilon(study) -> None:
    r = study.result
    assert study.simulation["c"] == 1.45
    tail = study.simulation["eta_tail_max"]
    assert 0 < tail < r.epsilon / 100  # the theorem is conservative by orders of magnitude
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
    labels = [row.label for row in study.splits]
    assert labels[0].startswith("paper") and len(labels) == 3
    zero = study.splits[1]
    assert zero.c_bar < 1e-6 and zero.epsilon < study.result.epsilon


def test_findings_on_paper5(study) -> None:
    f = study.findings
    assert f["lambda2_literal"] == pytest.approx(0.0, abs=1e-12)  # (i): literal lambda_2 of the Kronecker product
    assert not f["L_N_symmetric"]
    assert f["mu2_unweighted"] < study.result.lambda2  # (ii): the unweighted V gets a smaller rate
    assert f["c_bar_unweighted"] > study.result.c_bar


def test_mu2_equals_lambda2_for_regular_graph() -> None:
    net = load_network("paper-6")  # complete graph: L_N symmetric
    r = quad_study(net, bounds=(2.6, 2.1), simulate_runs=False).result
    f = findings(net, r)
    assert f["L_N_symmetric"] and f["mu2_unweighted"] == pytest.approx(r.lambda2)
    assert f["count_factor"] == pytest.approx(1.0)


def test_simulated_bounds_are_labelled() -> None:
    net = load_network("paper-5")
    b = simulated_bounds(net, 1.45, T=10.0)
    assert b.source == "simulated" and b.p_M >= 1.8  # x0 of node 3 is -1.8
    assert with_coupling(net, 0.5).coupling.c == 0.5
