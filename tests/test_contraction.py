"""Theorem 1 evaluated, the rigorous thresholds, their independent re-checks, the error bound
and the simulation check."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.contraction import affine_jacobian, analyse_contraction, check_certificate
from hkbproof.errorbound import error_bound, mismatch_bounds
from hkbproof.errors import InputError
from hkbproof.graphs import complete_graph
from hkbproof.io import load_network
from hkbproof.model import Network
from hkbproof.norms import (
    Box,
    Problem,
    features,
    grid_features,
    inf_rate,
    interval_check,
    measure_on_points,
)
from hkbproof.virtual import derive_virtual_system

PAPER6 = {"alpha": 0.39166666666666666, "beta": 1.0033333333333332, "gamma": 1.1433333333333335,
          "omega": 0.5133333333333333}
# a counter-example to the CFS: small beta makes the damping weak, so at z = (z1_max, -z2_max)
# the Jacobian is not Hurwitz although |J21| < |J22| everywhere and c lies in the paper's interval
COUNTER = {"alpha": 0.25, "beta": 0.001, "gamma": 0.0, "omega": 0.1}


@pytest.fixture(scope="module")
def paper6():
    return load_network("paper-6")


@pytest.fixture(scope="module")
def paper6_default(paper6):
    """paper-6 at its own c = 0.15, box read off that simulation."""
    return analyse_contraction(network=paper6)


@pytest.fixture(scope="module")
def paper6_c2(paper6):
    return analyse_contraction(network=paper6, c=2.0)


def _problem(params, box, N=6):
    return Problem.build(affine_jacobian(derive_virtual_system(N), params), box)


def test_paper6_averages(paper6):
    avg = paper6.averaged()
    for k, v in {"alpha": 0.39167, "beta": 1.00333, "gamma": 1.14333, "omega": 0.51333}.items():
        assert avg[k] == pytest.approx(v, abs=5e-6)


def test_theorem_interval_is_empty_for_paper6_whatever_the_bounds():
    # with z_max = 0 the lower end is smallest: (5/6)(omega~^2 + gamma~) = 1.172 > 5/6
    res = analyse_contraction(N=6, params=PAPER6, zmax=(0.0, 0.0), c=1.0)
    th = res.theorem
    assert th.c_lower_value == pytest.approx(5 / 6 * (PAPER6["omega"] ** 2 + PAPER6["gamma"]), rel=1e-12)
    assert th.c_lower_value == pytest.approx(1.1724, abs=1e-4)
    assert th.c_upper_value == pytest.approx(5 / 6)
    assert th.interval_empty is True
    assert any("EMPTY" in f for f in res.findings)


def test_paper6_default_run(paper6_default):
    res = paper6_default
    assert res.c == 0.15 and "simulation at c = 0.15" in res.box_source
    assert res.theorem.interval_empty
    by = {x.norm: x for x in res.certificates}
    assert all(x.verified for x in res.certificates)
    # a full metric can only do better than a diagonal one
    assert by["2-full"].c_min <= by["2-diag"].c_min + 1e-4
    # the issue: the interval-matrix bound more than doubles the inf-norm threshold on paper-6
    assert res.interval_matrix_c_min > 2 * by["inf-diag"].c_min
    # at the paper's c = 0.15 nothing contracts, so no error bound
    assert not any(r.verified for r in res.rates_at_c) and res.error_bound is None
    assert res.simulation.inside_box  # the box was read off this very simulation


def test_inf_threshold_matches_an_independent_ratio_computation():
    """inf-diag contraction of [[-s, 1], [J21, J22]] over the box iff J22 < 0 and
    sup |J21| / |J22| < s: bisection on s with that criterion, on a plain grid."""
    box = Box(z1_max=2.0, z2_max=1.5)
    prob = _problem(PAPER6, box)
    from hkbproof.contraction import thresholds

    certs, _ = thresholds(prob)
    inf = next(x for x in certs if x.norm == "inf-diag")
    z1, z2 = np.meshgrid(np.linspace(-2, 2, 801), np.linspace(-1.5, 1.5, 601))
    a, b, g, w = (PAPER6[k] for k in ("alpha", "beta", "gamma", "omega"))
    j21 = -(2 * a * z1 * z2 + w**2)

    def ok(s):
        j22 = -a * z1**2 - 3 * b * z2**2 - s + g
        return bool(np.all(j22 < 0) and np.max(np.abs(j21) / np.abs(j22)) < s)

    lo, hi = 0.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    assert inf.c_min == pytest.approx(hi * 5 / 6, rel=1e-4)


def test_rate_shifts_with_c_for_fsc():
    """For fsc J(c) = J(0) - (cN/(N-1)) I, so every measure drops by cN/(N-1): the rate at c
    is (c - c_min) N / (N - 1) in each norm."""
    box = Box(z1_max=2.0, z2_max=1.5)
    prob = _problem(PAPER6, box)
    from hkbproof.norms import bisect_threshold

    for norm in ("inf-diag", "2-full"):
        c_min = bisect_threshold(lambda cv, nm=norm: prob.contracting(nm, cv))
        k, _ = prob.rate(norm, 1.7)
        assert k == pytest.approx((1.7 - c_min) * 6 / 5, rel=1e-3)


def test_interval_check_can_fail():
    """A weight that works at c does not work below the threshold: the sound check says no,
    and so does the grid."""
    box = Box(z1_max=2.0, z2_max=1.5)
    prob = _problem(PAPER6, box)
    good = check_certificate(prob, "2-full", 1.5)
    assert good.verified
    ok, _ = interval_check("2-full", good.weight, prob.aj, box, 0.8, 0.0)
    assert not ok
    J = prob.aj.at(0.8, grid_features(box))
    assert measure_on_points("2-full", good.weight, J).max() > 0


def test_verified_certificates_hold_at_random_points():
    box = Box(z1_max=2.0, z2_max=1.5)
    prob = _problem(PAPER6, box)
    rng = np.random.default_rng(3)
    z = rng.uniform(-1, 1, size=(20000, 2)) * [2.0, 1.5]
    J = prob.aj.at(1.3, features(z[:, 0], z[:, 1]))
    for norm in ("inf-diag", "2-diag", "2-full"):
        cert = check_certificate(prob, norm, 1.3)
        assert cert.verified
        assert measure_on_points(norm, cert.weight, J).max() <= -cert.rate_claimed


def test_cfs_hold_but_no_norm_contracts():
    res = analyse_contraction(N=6, params=COUNTER, zmax=(0.5, 2.0), c=0.5)
    th = res.theorem
    assert th.c_lower_value < 0.5 < th.c_upper_value and th.holds_at_c and th.pointwise_at_c
    # not Hurwitz at a corner of the box: no norm at all can contract
    value, z1, z2 = res.spectral_abscissa
    assert value > 0 and abs(z1) == pytest.approx(0.5) and abs(z2) == pytest.approx(2.0) and z1 * z2 < 0
    J = affine_jacobian(res.virtual, COUNTER).at(0.5, features(np.array(0.5), np.array(-2.0)))
    assert np.linalg.eigvals(J).real.max() > 0
    assert all(x.c_min > 0.5 for x in res.certificates)
    assert not any(r.verified for r in res.rates_at_c)
    assert any("do not prove" in f for f in res.findings)


def test_c_above_the_paper_upper_limit_contracts(paper6_c2):
    res = paper6_c2
    assert res.c > (6 - 1) / 6
    assert res.theorem.holds_at_c is False
    assert all(r.verified for r in res.rates_at_c)
    assert any("CFS fail, yet contraction is certified" in f for f in res.findings)


def test_error_bound_holds_in_simulation(paper6_c2):
    res = paper6_c2
    eb, sim = res.error_bound, res.simulation
    assert eb is not None and sim.inside_box
    assert eb.rate > 0 and eb.eta_bound > 0
    assert sim.eta_tail_max <= eb.eta_bound


def test_mismatch_bound_is_sound_and_zero_for_identical_nodes(paper6):
    box = Box(z1_max=2.0, z2_max=1.5)
    params = {p: getattr(paper6, p) for p in ("alpha", "beta", "gamma", "omega")}
    D = mismatch_bounds(params, box)
    z1, z2 = np.meshgrid(np.linspace(-2, 2, 301), np.linspace(-1.5, 1.5, 301))
    avg = paper6.averaged()
    for i in range(paper6.N):
        d = (-((params["alpha"][i] - avg["alpha"]) * z1**2 + (params["beta"][i] - avg["beta"]) * z2**2
               - (params["gamma"][i] - avg["gamma"])) * z2 - (params["omega"][i] ** 2 - avg["omega"] ** 2) * z1)
        assert np.abs(d).max() <= D[i] <= 1.05 * np.abs(d).max()
    same = {p: np.full(4, 0.5) for p in params}
    assert np.all(mismatch_bounds(same, box) == 0)
    eb = error_bound("inf-diag", 1.0, 0.5, same, box)
    assert eb.eta_bound == 0


def test_a_box_too_small_is_reported_loudly(paper6):
    res = analyse_contraction(network=paper6, c=2.0, zmax=(1.0, 1.0), T=20.0)
    assert res.simulation.inside_box is False
    assert any("FAILED" in f for f in res.findings)


def test_inf_rate_uses_one_weight_for_all_matrices():
    # each matrix alone contracts with its own weight, but no single weight serves both
    m1 = np.array([[-1.0, 10.0], [0.0, -1.0]])
    m2 = np.array([[-1.0, 0.0], [10.0, -1.0]])
    assert inf_rate(m1[None])[0] > 0 and inf_rate(m2[None])[0] > 0
    assert inf_rate(np.stack([m1, m2]))[0] < 0


def test_psc_and_hkb_say_why_no_rigorous_check():
    for kind in ("psc", "hkb"):
        res = analyse_contraction(N=6, coupling=kind)
        assert not res.certificates and not res.rdb09.certifiable
        assert any("fsc only" in f for f in res.findings)


def test_invalid_input():
    net = load_network("paper-5")
    with pytest.raises(InputError, match="complete graph"):
        analyse_contraction(network=net)
    with pytest.raises(InputError, match="does not match"):
        analyse_contraction(N=5, network=load_network("paper-6"))
    with pytest.raises(InputError, match="N"):
        analyse_contraction(N=1)
    with pytest.raises(InputError, match="params"):
        analyse_contraction(N=6, zmax=(1.0, 1.0))
    with pytest.raises(InputError, match="coupling"):
        analyse_contraction(N=6, coupling="xyz")
    weighted = Network(adjacency=2 * complete_graph(3), alpha=np.ones(3), beta=np.ones(3), gamma=np.ones(3),
                       omega=np.ones(3), x0=np.zeros((3, 2)))
    with pytest.raises(InputError, match="complete graph"):
        analyse_contraction(network=weighted)
