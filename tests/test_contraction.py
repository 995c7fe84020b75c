"""Theorem 1 evaluated, the verified thresholds (a cover of the box, interval-checked), the
rates and error bound, the simulation check, and the review's findings on wide boxes."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof.contraction import cells, norms, thresholds
from hkbproof.contraction.analysis import analyse_contraction
from hkbproof.contraction.errorbound import error_bound, mismatch_bounds
from hkbproof.contraction.theorem1 import affine_jacobian, evaluate_theorem
from hkbproof.contraction.virtual import derive_virtual_system
from hkbproof.errors import InputError
from hkbproof.io import load_network
from hkbproof.model.graphs import complete_graph
from hkbproof.model.network import Box, Network

PAPER6 = {"alpha": 0.39166666666666666, "beta": 1.0033333333333332, "gamma": 1.1433333333333335,
          "omega": 0.5133333333333333}
# a counter-example to the CFS: small beta makes the damping weak, so at z = (z1_max, -z2_max)
# the Jacobian is not Hurwitz although |J21| < |J22| everywhere and c lies in the paper's interval
COUNTER = {"alpha": 0.25, "beta": 0.001, "gamma": 0.0, "omega": 0.1}
# the review's wide box: an 11-node complete graph where sampling the box put c_min 10 % low
WIDE = {"alpha": 8.977, "beta": 0.3495, "gamma": -0.5566, "omega": 0.2255}
WIDE_BOX = Box(x1_max=58.17, x2_max=0.0379)


@pytest.fixture(scope="module")
def paper6():
    return load_network("paper-6")


@pytest.fixture(scope="module")
def paper6_default(paper6):
    """paper-6 at its own c = 0.15, box read off that simulation."""
    return analyse_contraction(network=paper6, zmax="simulated", T=100.0)


@pytest.fixture(scope="module")
def paper6_c2(paper6):
    return analyse_contraction(network=paper6, c=2.0, zmax="simulated", T=100.0)


def _aj(params, N=6):
    return affine_jacobian(derive_virtual_system(N), params)


def test_paper6_averages(paper6):
    avg = paper6.averaged()
    for k, v in {"alpha": 0.39167, "beta": 1.00333, "gamma": 1.14333, "omega": 0.51333}.items():
        assert avg[k] == pytest.approx(v, abs=5e-6)


def test_theorem_interval_is_empty_for_paper6_whatever_the_bounds():
    # with z_max = 0 the lower end is smallest: (5/6)(omega~^2 + gamma~) = 1.172 > 5/6
    res = analyse_contraction(N=6, params=PAPER6, zmax=(0.01, 0.01), c=1.0)
    th = evaluate_theorem(res.rdb09, PAPER6, (0.0, 0.0), 6, 1.0)
    assert th.c_lower_value == pytest.approx(5 / 6 * (PAPER6["omega"] ** 2 + PAPER6["gamma"]), rel=1e-12)
    assert th.c_lower_value == pytest.approx(1.1724, abs=1e-4)
    assert th.c_upper_value == pytest.approx(5 / 6)
    assert th.interval_empty is True and res.theorem.interval_empty
    assert any("EMPTY" in f for f in res.findings)


def test_paper6_default_run(paper6_default):
    res = paper6_default
    assert res.c == 0.15 and res.box_source == "estimated"
    assert res.theorem.interval_empty
    by = {x.norm: x for x in res.thresholds}
    assert all(x.verified for x in res.thresholds)
    # a full metric can only do better than a diagonal one; every verified value is above its sampled estimate
    assert by["2-full"].c_min <= by["2-diag"].c_min
    assert all(x.c_sampled <= x.c_min <= 1.03 * x.c_sampled for x in res.thresholds)
    # the interval-matrix bound more than doubles the inf-norm threshold on paper-6
    assert res.interval_matrix_c_min > 2 * by["inf-diag"].c_min
    # at the paper's c = 0.15 nothing contracts, so no error bound and no certificate
    assert not any(r.verified for r in res.rates) and res.error_bound is None
    assert res.status == "none" and not res.certified
    assert res.simulation.inside_box  # the box was read off this very simulation


def test_inf_threshold_matches_an_independent_ratio_computation():
    """inf-diag contraction of [[-s, 1], [J21, J22]] over the box iff J22 < 0 and
    sup |J21| / |J22| < s: bisection on s with that criterion, on a plain grid (a lower estimate:
    the verified threshold lies above it, within the 1 % check step)."""
    box = Box(x1_max=2.0, x2_max=1.5)
    th = thresholds.certify_threshold("inf-diag", _aj(PAPER6), box)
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
    assert hi * 5 / 6 <= th.c_min <= hi * 5 / 6 * 1.02


@pytest.mark.slow  # a wide box refines the cover far: 24 s
def test_wide_box_thresholds_are_sound():
    """The review's finding 4: on a wide box (58.17 x 0.0379, N = 11) sampling the box gave
    c_min below the true threshold (no diagonal weight contracts at 0.0858 or 0.09, where the
    old report claimed contraction from 0.08496).  The verified thresholds lie above what
    any weight achieves on a dense grid, and 2-full is never above 2-diag."""
    aj = _aj(WIDE, N=11)
    g1, g2 = np.meshgrid(np.linspace(-58.17, 58.17, 801), np.linspace(0, 0.0379, 21))
    dense = aj.at(0.0, norms._hull(norms.features(g1.ravel(), g2.ravel())))
    verified = {}
    for norm in ("inf-diag", "2-diag"):
        grid_c, _ = norms.least_c(norm, dense, aj.Ac, rtol=1e-4)
        assert grid_c > 0.09
        th = thresholds.certify_threshold(norm, aj, WIDE_BOX)
        assert th.c_min is not None and th.c_min > grid_c
        verified[norm] = th.c_min
    full = thresholds.certify_threshold("2-full", aj, WIDE_BOX)  # a full P includes every diagonal one
    assert full.c_min is not None and full.c_min <= verified["2-diag"] * (1 + 1e-6)


def test_verification_rejects_a_weight_below_its_threshold():
    """A weight that is verified at its threshold fails the interval check well below it."""
    box = Box(x1_max=2.0, x2_max=1.5)
    aj = _aj(PAPER6)
    th = thresholds.certify_threshold("2-full", aj, box)
    assert cells.verify_cells("2-full", th.weight, aj, th.cover, th.c_min, 0.0).all()
    assert not cells.verify_cells("2-full", th.weight, aj, th.cover, 0.9 * th.c_min, 0.0).all()
    tampered = th.weight * np.array([[1.0, 5.0], [5.0, 1.0]])  # not positive definite
    assert not cells.verify_cells("2-full", tampered, aj, th.cover, th.c_min, 0.0).any()


def test_verified_thresholds_hold_at_random_points():
    box = Box(x1_max=2.0, x2_max=1.5)
    aj = _aj(PAPER6)
    rng = np.random.default_rng(3)
    z = rng.uniform(-1, 1, size=(20000, 2)) * [2.0, 1.5]
    for norm in norms.NORMS:
        th = thresholds.certify_threshold(norm, aj, box)
        J = aj.at(th.c_min, norms.features(z[:, 0], z[:, 1]))
        assert norms.measure_on_points(norm, th.weight, J).max() <= 1e-12


def test_cfs_hold_but_no_norm_contracts():
    res = analyse_contraction(N=6, params=COUNTER, zmax=(0.5, 2.0), c=0.5)
    th = res.theorem
    assert th.c_lower_value < 0.5 < th.c_upper_value and th.holds_at_c and th.pointwise_at_c
    # not Hurwitz at a corner of the box: no norm at all can contract
    value, z1, z2 = res.spectral_abscissa
    assert value > 0 and abs(z1) == pytest.approx(0.5) and abs(z2) == pytest.approx(2.0) and z1 * z2 < 0
    J = _aj(COUNTER).at(0.5, norms.features(np.array(0.5), np.array(-2.0)))
    assert np.linalg.eigvals(J).real.max() > 0
    assert all(x.c_min > 0.5 for x in res.thresholds)
    assert not any(r.verified for r in res.rates) and res.status == "none"
    assert any("do not prove" in f for f in res.findings)


def test_c_above_the_paper_upper_limit_contracts(paper6_c2):
    res = paper6_c2
    assert res.c > (6 - 1) / 6
    assert res.theorem.holds_at_c is False
    assert all(r.verified for r in res.rates)
    assert any("CFS fail, yet contraction is certified" in f for f in res.findings)
    # the box is read off the simulation: the result is an estimate, not a certificate
    assert res.status == "estimate" and not res.certified and res.to_dict()["certified"] is False


def test_rate_at_c_is_at_least_the_shift(paper6_c2):
    by = {x.norm: x for x in paper6_c2.thresholds}
    for r in paper6_c2.rates:
        assert r.rate >= 6 / 5 * (2.0 - by[r.norm].c_min) * (1 - 1e-12)


def test_error_bound_holds_in_simulation(paper6_c2):
    res = paper6_c2
    eb, sim = res.error_bound, res.simulation
    assert eb is not None and sim.inside_box
    assert eb.rate > 0 and eb.eta_bound > 0
    assert sim.eta_tail_max <= eb.eta_bound


def test_mismatch_bound_is_sound_and_zero_for_identical_nodes(paper6):
    box = Box(x1_max=2.0, x2_max=1.5)
    params = {p: getattr(paper6, p) for p in ("alpha", "beta", "gamma", "omega")}
    D = mismatch_bounds(params, box)
    z1, z2 = np.meshgrid(np.linspace(-2, 2, 301), np.linspace(-1.5, 1.5, 301))
    avg = paper6.averaged()
    for i in range(paper6.N):
        d = (-((params["alpha"][i] - avg["alpha"]) * z1**2 + (params["beta"][i] - avg["beta"]) * z2**2
               - (params["gamma"][i] - avg["gamma"])) * z2 - (params["omega"][i] ** 2 - avg["omega"] ** 2) * z1)
        assert np.abs(d).max() <= D[i] <= 1.1 * np.abs(d).max()
    same = {p: np.full(4, 0.5) for p in params}
    assert np.all(mismatch_bounds(same, box) == 0)
    eb = error_bound("inf-diag", 1.0, 0.5, same, box)
    assert eb.eta_bound == 0


def test_a_box_too_small_certifies_nothing(paper6):
    """The review's finding 3: a given box that the run leaves must not print a bound."""
    res = analyse_contraction(network=paper6, c=3.0, zmax=(0.1, 0.1), T=20.0)
    assert res.simulation.inside_box is False and "left the box at t = 0 s" in res.simulation.exit
    assert res.status == "none" and not res.certified and res.error_bound is None
    assert any("FAILED" in f for f in res.findings)
    assert not any("lim sup η ≤" in f for f in res.findings)


def test_inf_rate_uses_one_weight_for_all_matrices():
    # each matrix alone contracts with its own weight, but no single weight serves both
    m1 = np.array([[-1.0, 10.0], [0.0, -1.0]])
    m2 = np.array([[-1.0, 0.0], [10.0, -1.0]])
    assert norms.inf_rate(m1[None])[0] > 0 and norms.inf_rate(m2[None])[0] > 0
    assert norms.inf_rate(np.stack([m1, m2]))[0] < 0


def test_psc_and_hkb_say_why_no_rigorous_check():
    for kind in ("psc", "hkb"):
        res = analyse_contraction(N=6, coupling=kind)
        assert not res.thresholds and not res.rdb09.certifiable
        assert any("fsc only" in f for f in res.findings)


def test_non_complete_graph_points_to_quad():
    res = analyse_contraction(network=load_network("paper-5"), zmax=(2.6, 0.96), c=1.45, T=10.0)
    assert not res.thresholds and res.status == "none"
    assert any("complete graph" in f and "QUAD certificate holds for strengths [1.41" in f for f in res.findings)


def test_invalid_input():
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
    res = analyse_contraction(network=weighted, zmax=(1.0, 1.0), c=1.0, T=5.0)
    assert not res.thresholds and any("complete graph" in f for f in res.findings)


def test_inaccurate_solver_answers_count_as_infeasible_and_are_reported(monkeypatch):
    """An almost-solved LMI (Clarabel's `optimal_inaccurate`) is not a proof: it is treated as
    infeasible, and the threshold says how many answers were rejected (issue 9, finding 4)."""
    import clarabel

    class Inaccurate:
        def __init__(self, *args, **kwargs):
            pass

        def solve(self):
            class Answer:
                status = clarabel.SolverStatus.AlmostSolved
                x = (0.5, 0.0, 0.5, 1.0)
            return Answer()

    monkeypatch.setattr(clarabel, "DefaultSolver", Inaccurate)
    th = thresholds.certify_threshold("2-diag", _aj(PAPER6), Box(x1_max=2.0, x2_max=1.5))
    assert th.c_min is None and th.solver_statuses and th.solver_statuses[0].startswith("AlmostSolved ×")


def test_the_error_bounds_norm_constants_are_rounded_up_even_for_ill_conditioned_p():
    """Issue 28 audit: C = 1 / sqrt(lambda_min(P)) came from a float eigvalsh, whose relative
    error is about u cond P; now from the 2 x 2 closed form in arb, checked at 50 digits."""
    import mpmath as mp

    from hkbproof.contraction.errorbound import norm_constants

    for cond in (1.0, 1e6, 1e12):
        P = np.array([[1.0, 0.3], [0.3, 0.09 + 1.0 / cond]])
        e2, C = norm_constants("2-full", P)
        with mp.workdps(50):
            p11, p12, p22 = (mp.mpf(float(v)) for v in (P[0, 0], P[0, 1], P[1, 1]))
            lam = (p11 + p22 - mp.sqrt((p11 - p22) ** 2 + 4 * p12**2)) / 2
            assert mp.mpf(C) >= 1 / mp.sqrt(lam) and mp.mpf(e2) >= mp.sqrt(p22)
    assert norm_constants("inf-diag", 0.5)[1] >= float(np.sqrt(5.0))


def test_the_affine_jacobian_carries_the_rounding_of_its_exact_coefficients():
    """-N/(N - 1) = -7/6 is no float: the coefficient is stored with a radius that covers the
    gap to the exact rational, and the arb Jacobian contains -7/6 (the audit's open row)."""
    from fractions import Fraction

    from hkbproof.contraction.cells import _jacobian_arb
    from hkbproof.verified.intervals import arb

    aj = affine_jacobian(derive_virtual_system(7), {"alpha": 0.3, "beta": 0.7, "gamma": 0.58, "omega": 0.35})
    gap = abs(Fraction(-7, 6) - Fraction(float(aj.Ac[0, 0])))
    assert 0 < gap <= Fraction(float(aj.radius[1, 0, 0]))
    assert aj.radius[4, 1, 1] > 0  # the z2^2 coefficient -3 beta = -2.1 (from the float 0.7) rounds too
    j = _jacobian_arb(aj, 1.0, [arb(0), arb(0), arb(0)])

    def inside(x: Fraction, ball: arb) -> bool:
        return abs(x - Fraction(float(ball.mid()))) <= Fraction(float(ball.rad()))

    assert inside(Fraction(-7, 6), j[0][0]) and inside(-Fraction(0.35) ** 2, j[1][0])


@pytest.mark.parametrize("norm", ["inf-diag", "2-full"])
@pytest.mark.parametrize("taylor", [False, True])
def test_fast_cell_check_against_arb_and_where_it_must_fail(norm, taylor):
    """The outward-rounded cover check (`cells.fast_cells`) against the arb referee on a verified
    cover: it proves (nearly) every cell arb proves at the threshold, and on cells where the
    measure at a sampled point exceeds -k (below the threshold) neither proves anything.  Both
    corner sets are exercised (`choose_taylor` picks the box corners on this cover; the Taylor
    corners are forced)."""
    box = Box(x1_max=2.0, x2_max=1.5)
    aj = _aj(PAPER6)
    th = thresholds.certify_threshold(norm, aj, box)
    cover = th.cover
    use = np.ones(len(cover), dtype=bool) if taylor else norms.choose_taylor(cover, aj)
    fast = cells.fast_cells(norm, th.weight, aj, cover, th.c_min, 0.0, use)
    exact = np.array([cells.arb_cell(norm, th.weight, aj, cover.lo[n], cover.hi[n], th.c_min, 0.0, bool(use[n]))
                      for n in range(len(cover))])
    assert np.all(exact | ~fast)  # nothing the fast path proves is refuted by arb
    assert (exact.all() and fast.mean() > 0.95) if not taylor else fast.sum() >= 0.95 * exact.sum()
    rng = np.random.default_rng(3)
    low = 0.8 * th.c_min
    fast_low = cells.fast_cells(norm, th.weight, aj, cover, low, 0.0, use)
    violated = 0
    for n in range(len(cover)):
        z = cover.lo[n] + rng.random((64, 2)) * (cover.hi[n] - cover.lo[n])
        mu = norms.measure_on_points(norm, th.weight, aj.at(low, norms.features(z[:, 0], z[:, 1])))
        if mu.max() > 1e-9:  # a point of the cell does not contract: the cell must not pass
            violated += 1
            assert not fast_low[n]
            assert not cells.arb_cell(norm, th.weight, aj, cover.lo[n], cover.hi[n], low, 0.0, bool(use[n]))
    assert violated > 0


@pytest.mark.parametrize("diagonal", [True, False])
def test_constraint_generation_decides_as_the_whole_program(diagonal: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """ActiveLMI (working set + closed-form check on all matrices) against LMI over all of them,
    on non-normal matrices whose worst cases at P = I are not the binding ones (working sets
    from 4, so it must add violators): the same least strength, and the weight it returns
    holds at every matrix."""
    monkeypatch.setattr(norms, "ACTIVE_START", 4)
    rng = np.random.default_rng(7)
    th = rng.uniform(-0.6, 0.6, 900)
    rot = np.stack([np.stack([np.cos(th), -np.sin(th)], -1), np.stack([np.sin(th), np.cos(th)], -1)], -2)
    j0 = rot @ np.array([[0.3, 6.0], [0.0, 0.2]]) @ np.swapaxes(rot, -1, -2) + 0.3 * rng.normal(size=(900, 2, 2))
    ac = -1.5 * np.eye(2)
    whole = norms._bisect_c(norms.LMI(j0, ac, diagonal), j0, ac, 1e6, 1e-6, None)
    active = norms.ActiveLMI(j0, ac, diagonal)
    c_act, p = norms._bisect_c(active, j0, ac, 1e6, 1e-6, None)
    assert whole[0] is not None and c_act is not None
    assert c_act == pytest.approx(whole[0], rel=1e-5)
    assert norms.lmi_margins(p, j0 + c_act * ac, 0.0).min() > norms.LMI_TOL
    assert 4 < active.active.sum() < len(j0) / 3  # it added violators, and did not need every matrix
    t, _ = active.margin(0.9 * c_act, 0.0)  # below the least strength: infeasible, as over all
    assert t is None or t <= norms.LMI_TOL
    assert isinstance(norms.make_lmi(j0[:10], ac, diagonal), norms.LMI)
