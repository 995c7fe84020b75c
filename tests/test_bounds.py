"""prove_bounds and its re-checks: the paper's cases, random states inside the proven sets
simulated (they never leave), tampered certificates rejected, the unbounded case, the JSON
form, and the interval helpers the proofs rest on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy

from hkbproof.bounds.check import check_node, check_nodewise
from hkbproof.bounds.network_check import check_network, passed
from hkbproof.bounds.prove import NETWORK, NODEWISE, ProvenBounds, prove_bounds
from hkbproof.bounds.sets import Ellipse
from hkbproof.io import load_network
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.graphs import complete_graph
from hkbproof.model.network import Network
from hkbproof.simulation.integrate import simulate, trajectory_bounds
from hkbproof.soundness.draws import random_inside
from hkbproof.verified.intervals import (
    Cells,
    Interval,
    arb,
    ball,
    cholesky_2x2,
    ellipse_point,
    is_pos_definite,
    maximise,
    split_at_zero,
    sqr,
    upper,
)


@pytest.fixture(scope="module")
def fsc6() -> tuple[Network, ProvenBounds]:
    net = load_network("paper-6")  # its own coupling: FSC c = 0.15
    return net, prove_bounds(net)


def strong_three() -> Network:
    """Three nodes of paper-5 on a triangle under strong FSC: the node-wise loop gain is 1."""
    return Network(adjacency=complete_graph(3), alpha=[0.46, 0.37, 0.34], beta=[1.16, 1.2, 1.73], gamma=[0.58] * 3,
                   omega=[0.16, 0.26, 0.18], x0=[[-1.4, 0.3], [1.0, 0.2], [-1.8, -0.3]], coupling=FullState(c=1.0),
                   name="three")


@pytest.fixture(scope="module")
def strong3() -> tuple[Network, ProvenBounds]:
    net = strong_three()
    return net, prove_bounds(net, methods=(NETWORK,))


def assert_stays_inside(net: Network, proof: ProvenBounds, n_runs: int, T: float) -> None:
    """Runs from random states of the proven set (`campaign.random_inside`, half the nodes on
    their set's boundary) never leave it: every node set, the network set and the strip."""
    rng = np.random.default_rng(7)
    for _ in range(n_runs):
        x0 = random_inside(proof, net, rng)
        assert proof.contains(x0)
        traj = simulate(net.replace(x0=x0), T=T, dt=0.01, rtol=1e-10, atol=1e-12)
        assert proof.level_ratio(traj.x) <= 1 + 1e-9
        for k, nb in enumerate(proof.nodes):  # the same, node by node, with the node's name
            w = nb.set.value(traj.x[:, k])
            assert w.max() <= nb.set.level * (1 + 1e-9), (nb.id, w.max() / nb.set.level)


def test_paper6_fsc_proven_within_twice_the_simulation(fsc6) -> None:
    net, proof = fsc6
    assert proof.proven and proof.method == NODEWISE and proof.reason is None and proof.contains_x0
    assert all(ok for _, ok, _ in proof.checks) and sum("boundary condition" in c for c, _, _ in proof.checks) == net.N
    p_sim, v_sim = trajectory_bounds(simulate(net, T=100.0))
    p_m, v_m = proof.box.pair
    assert p_sim <= p_m <= 2 * p_sim and v_sim <= v_m <= 2 * v_sim
    assert proof.contains(net.x0) and not proof.contains(net.x0 * 10)


def test_random_states_inside_the_node_sets_never_leave(fsc6) -> None:
    net, proof = fsc6
    assert_stays_inside(net, proof, n_runs=6, T=40.0)


def test_tampered_nodewise_certificate_is_rejected(fsc6) -> None:
    net, proof = fsc6
    sets = [nb.set for nb in proof.nodes]
    assert all(c.ok for c in check_nodewise(net, sets))
    shrunk = list(sets)
    shrunk[3] = sets[3].with_level(sets[3].level * 0.8)  # node 4 below its limit cycle
    checks = check_nodewise(net, shrunk)
    assert not checks[3].ok and "not proven" in checks[3].detail
    grown = list(sets)
    grown[0] = sets[0].with_level(sets[0].level * 6.0)  # node 1 inflated: its neighbours' inputs grow
    assert check_node(net, 0, grown).ok and not check_node(net, 1, grown).ok


def test_strong_coupling_needs_the_network_function(strong3) -> None:
    net, proof = strong3
    assert proof.proven and proof.method == NETWORK and proof.network_set is not None
    assert passed(proof.checks)
    p_sim, v_sim = trajectory_bounds(simulate(net, T=100.0))
    assert p_sim <= proof.box.x1_max <= 2 * p_sim and v_sim <= proof.box.x2_max <= 2 * v_sim


def test_random_states_inside_the_network_set_never_leave(strong3) -> None:
    net, proof = strong3
    assert_stays_inside(net, proof, n_runs=4, T=40.0)


@pytest.mark.slow  # the network-function proof and its runs: 40 s
def test_paper5_at_c_145_random_states_inside_the_network_set_never_leave() -> None:
    """The case of issue 11 itself: paper-5 under FSC c = 1.45 (the paper's QUAD example), where
    only the network function closes; six random states inside its proven set {V <= R}, and
    inside every node set, are simulated with DOP853 at tight tolerances and never leave."""
    net = load_network("paper-5").replace(coupling=FullState(c=1.45))
    proof = prove_bounds(net)
    assert proof.proven and proof.method == NETWORK and proof.network_set is not None and proof.contains_x0
    p_sim, v_sim = trajectory_bounds(simulate(net, T=100.0))
    assert p_sim <= proof.box.x1_max <= 2 * p_sim and v_sim <= proof.box.x2_max <= 2 * v_sim
    assert_stays_inside(net, proof, n_runs=6, T=40.0)


def test_tampered_network_certificate_is_rejected(strong3) -> None:
    net, proof = strong3
    cert = proof.certificate
    lowered = tuple(tuple(t - 1.0 for t in row) if k == 0 else row for k, row in enumerate(cert.targets))
    rows = check_network(net, dataclasses.replace(cert, targets=lowered))
    assert not passed(rows) and any("targets" in c and not ok for c, ok, _ in rows)
    rows = check_network(net, dataclasses.replace(cert, lambda2=cert.lambda2 * 1.5))
    assert not passed(rows) and not rows[0][1]
    tighter = tuple(r * 0.7 for r in cert.node_levels)
    assert not passed(check_network(net, dataclasses.replace(cert, node_levels=tighter)))


def test_the_network_certificate_keeps_only_the_multipliers_its_cover_uses(strong3) -> None:
    """The search drops the multipliers that prove no box of means (each costs the re-check a
    cover per node); the re-check's own cover then uses every one that is left."""
    from hkbproof.bounds.network_check import metric_balls
    from hkbproof.bounds.network_cover import mean_cover
    from hkbproof.verified.intervals import arb

    net, proof = strong3
    cert = proof.certificate
    ns = cert.set.node_set
    p = (arb(ns.q11), arb(ns.q12), arb(ns.q22))
    m = metric_balls(net, p)
    used: set[int] = set()
    res, _ = mean_cover(net, cert, p, m, used=used)
    assert res.ok and used == set(range(len(cert.multipliers)))


def test_psc_proven_and_hkb_says_why_not() -> None:
    net = load_network("paper-6")
    psc_net = net.replace(coupling=PartialState(c1=0.15, c2=0.15))
    psc = prove_bounds(psc_net)
    assert psc.proven and psc.method == NODEWISE
    assert_stays_inside(psc_net, psc, n_runs=4, T=30.0)
    # without the energy method (test_bounds_energy proves this case): why the other two fail
    hkb = prove_bounds(net.replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.15)), methods=(NODEWISE, NETWORK))
    assert not hkb.proven and "node 1" in hkb.reason and "linear coupling" in hkb.reason


def test_json_form_and_formulas(fsc6, strong3) -> None:
    net, proof = fsc6
    d = proof.to_dict()
    for key in ("proven", "method", "coupling", "nodes", "box", "reason", "network_set", "checks"):
        assert key in d
    assert d["coupling"] == net.coupling.to_dict() and d["box"]["p_M"] == proof.box.x1_max
    x1, x2 = sympy.symbols("x1 x2")
    for nd, nb in zip(d["nodes"], proof.nodes, strict=True):
        assert nd["id"] == nb.id and nd["level"] == nb.set.level
        w = sympy.sympify(nd["W"])
        assert float(w.subs({x1: 0.3, x2: -1.1})) == pytest.approx(float(nb.set.value(np.array([0.3, -1.1]))), 1e-14)
    _, proof3 = strong3
    ns = proof3.to_dict()["network_set"]
    x = np.array([[0.2, -0.1], [1.0, 0.4], [-0.5, 0.3]])
    subs = {sympy.Symbol(f"x{i + 1}_{k + 1}"): x[i, k] for i in range(3) for k in range(2)}
    assert float(sympy.sympify(ns["W"]).subs(subs)) == pytest.approx(float(proof3.network_set.value(x)), 1e-13)


def test_interval_helpers() -> None:
    lo, hi = (float(v) for v in (sqr(ball(-1.0, 2.0)).lower(), sqr(ball(-1.0, 2.0)).upper()))
    assert -1e-8 < lo <= 0.0 and 4.0 <= hi < 4.0 + 1e-7  # not [-2, 4] as x * x gives
    d = Interval(ball(1.0, 3.0))
    prod = (d * Interval(ball(-1.0, 2.0))).v
    assert float(prod.lower()) > -3.0 - 1e-7 and float(prod.upper()) < 6.0 + 1e-7
    assert float((d * d).v.lower()) > 1.0 - 1e-7
    halves = split_at_zero(ball(-2.0, 3.0))
    assert len(halves) == 2 and halves[0].upper() >= 0 and halves[1].lower() <= 0
    assert split_at_zero(ball(1.0, 2.0))[0].contains(1.5)
    chol = cholesky_2x2(0.4, 0.1, 1.0)
    for t in np.linspace(0.0, 6.3, 9):
        x1, x2 = ellipse_point(chol, arb(2.0), arb(t))
        q = 0.4 * x1 * x1 + 0.2 * x1 * x2 + x2 * x2
        assert q.contains(4.0)
    with pytest.raises(ValueError):
        cholesky_2x2(1.0, 2.0, 1.0)
    assert is_pos_definite(np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]]))
    assert not is_pos_definite(np.array([[1.0, 1.0], [1.0, 1.0]]))

    def up(cells: Cells) -> np.ndarray:  # f(x) = -(x - 0.3)^2 on [-1, 1], true max 0
        return np.array([upper(-sqr(ball(a, b) - 0.3)) for a, b in zip(cells.lo[:, 0], cells.hi[:, 0], strict=True)])

    res = maximise(Cells.grid([-1.0], [1.0], 8), up, lambda c: -(0.5 * (c.lo[:, 0] + c.hi[:, 0]) - 0.3) ** 2,
                   tol=1e-4)
    assert res.converged and 0.0 <= res.upper < 2e-4


def test_ellipse_rejects_indefinite_forms() -> None:
    with pytest.raises(ValueError):
        Ellipse(q11=1.0, q12=2.0, q22=1.0, level=1.0)
    e = Ellipse(q11=0.25, q12=0.0, q22=1.0, level=4.0)
    assert e.box() == pytest.approx((4.0, 2.0)) and e.value(e.boundary(np.array(1.0))) == pytest.approx(4.0)


def test_the_box_of_a_proven_set_is_rounded_up() -> None:
    """Issue 28 audit: Ellipse.box rounds to nearest (about half the time below the exact extent,
    worse where det Q cancels); the proven box comes from arb, rounded up."""
    from fractions import Fraction

    from hkbproof.bounds.check import box_upper

    rng = np.random.default_rng(5)
    for _ in range(300):
        q11, q22 = rng.uniform(0.1, 10, 2)
        q12 = float(np.sqrt(q11 * q22)) * rng.choice([0.5, 0.999999, 1 - 1e-9])
        ell = Ellipse(q11=float(q11), q12=q12, q22=float(q22), level=float(rng.uniform(0.1, 5)))
        p, v = box_upper(ell)
        q11f, q12f, q22f, rf = (Fraction(x) for x in (ell.q11, ell.q12, ell.q22, ell.level))
        det = q11f * q22f - q12f * q12f
        assert Fraction(p) ** 2 >= rf * q22f / det and Fraction(v) ** 2 >= rf * q11f / det


def test_the_lambda2_claim_is_decided_on_the_exact_weights():
    """Claim 1 of the network function, x^T L x >= l sum_i N_i (x_i - xbar)^2, decided on the
    matrix assembled in arb from the weights (0.1, 0.7: no float is exact in decimal): it holds
    just below the generalised eigenvalue and fails just above it."""
    from scipy.linalg import eigh

    from hkbproof.bounds.network_check import check_lambda2
    from hkbproof.model import graphs

    a = np.array([[0, 0.1, 0.7, 0], [0.1, 0, 0.3, 0.9], [0.7, 0.3, 0, 0.1], [0, 0.9, 0.1, 0]])
    net = load_network("paper-6").replace(adjacency=a, alpha=np.full(4, 0.4), beta=np.full(4, 1.0),
                                          gamma=np.full(4, 0.6), omega=np.full(4, 0.5), x0=np.zeros((4, 2)),
                                          node_ids=(1, 2, 3, 4))
    d = graphs.neighbour_counts(a).astype(float)
    lam = sorted(eigh(graphs.laplacian(a), np.diag(d), eigvals_only=True))[1]
    assert check_lambda2(net, lam * (1 - 1e-9)) and not check_lambda2(net, lam * (1 + 1e-9))
    assert not check_lambda2(net, -0.1)


def test_cut_lp_matches_a_fresh_linprog_as_cuts_are_added() -> None:
    """The network search's incremental HiGHS model against scipy's linprog of the same cuts
    rebuilt each round: the same optimum at every round (the epigraph LP of sum_i max_k)."""
    from scipy.optimize import linprog

    from hkbproof.bounds.cut_lp import CutLP

    rng = np.random.default_rng(3)
    n, limit = 4, 50.0
    lp = CutLP(n, limit)
    consts, coefs = [], []
    for _ in range(5):
        const, coef = rng.normal(size=(n, 7)), rng.normal(size=(n, 7, 3))
        lp.add(const, coef)
        consts.append(const)
        coefs.append(coef)
        got = lp.solve()
        c_all, a_all = np.concatenate(consts, axis=1), np.concatenate(coefs, axis=1)
        k = c_all.shape[1]
        rows = np.zeros((n * k, 3 + n))
        rows[:, :3] = a_all.reshape(-1, 3)
        rows[np.arange(n * k), 3 + np.repeat(np.arange(n), k)] = -1.0
        ref = linprog(np.r_[np.zeros(3), np.ones(n)], A_ub=rows, b_ub=-c_all.ravel(),
                      bounds=[(-limit, limit)] * 3 + [(None, None)] * n, method="highs")
        assert got is not None and ref.status == 0
        assert got[0] == pytest.approx(ref.fun, rel=1e-9, abs=1e-9)
        # the multiplier attains the optimum: sum_i max_k of the cuts at it
        attained = (c_all + np.einsum("nkj,j->nk", a_all, got[1])).max(axis=1).sum()
        assert attained == pytest.approx(got[0], rel=1e-7, abs=1e-7)


def test_the_fast_mean_cover_never_proves_what_arb_does_not(strong3) -> None:
    """Claim 4's boxes decided in outward-rounded numpy against the arb referee, on random boxes of
    the means (inside, straddling and outside the set) of a genuine certificate and of one whose
    targets are raised until the claim fails: every box the fast path proves, arb proves, and the
    two disagree only on a few boxes; the raised certificate's cover fails."""
    from hkbproof.bounds.network_check import metric_balls
    from hkbproof.bounds.network_cover import bounding_cells, mean_cover, mean_deciders
    from hkbproof.verified.intervals import Cells, arb

    net, proof = strong3
    cert = proof.certificate
    ns = cert.set.node_set
    p = (arb(ns.q11), arb(ns.q12), arb(ns.q22))
    m = metric_balls(net, p)
    share = arb(cert.set.level) / arb(int(net.neighbour_counts.sum()))
    grid = bounding_cells(ns.shape, share)
    half = float(grid.hi.max())
    rng = np.random.default_rng(5)
    raise_by = 0.3 * cert.set.level / net.N
    raised = dataclasses.replace(cert, targets=tuple(tuple(t + raise_by for t in row) for row in cert.targets))
    for c in (cert, raised):
        fast, exact = mean_deciders(net, c, p, m)
        centres = rng.uniform(-1.3 * half, 1.3 * half, (400, 2))
        widths = half * 10.0 ** rng.uniform(-4, -0.5, (400, 2))
        cells = Cells(lo=centres - widths, hi=centres + widths)
        f_ok, _, _ = fast(cells)
        e_ok, _, _ = exact(cells)
        assert not (f_ok & ~e_ok).any()
        assert (e_ok & ~f_ok).sum() <= 4
        assert f_ok.any() and (~e_ok).any()
    assert mean_cover(net, cert, p, m)[0].ok
    assert not mean_cover(net, raised, p, m)[0].ok


def test_the_budget_dual_is_minimised_exactly() -> None:
    """budget_mu's closed form against a fine grid of mu: never above the grid's minimum."""
    from hkbproof.bounds.budget import budget_dual, budget_mu

    rng = np.random.default_rng(3)
    grid = np.exp(np.linspace(-12.0, 8.0, 2001))
    for _ in range(300):
        k = int(rng.integers(1, 7))
        w = rng.uniform(0, 2, k) * (rng.random(k) > 0.1)
        r, n = rng.uniform(0.01, 5, k), rng.integers(1, 6, k).astype(float)
        budget = float(n @ r) * rng.uniform(0.05, 1.2)
        best = min(min(budget_dual(float(mu), w, r, n, budget) for mu in grid), budget_dual(0.0, w, r, n, budget))
        assert budget_dual(budget_mu(w, r, n, budget), w, r, n, budget) <= best * (1 + 1e-12) + 1e-12


def test_least_passing_finds_what_trying_in_turn_finds() -> None:
    """For every place a monotone attempt starts to pass (or none), the same item as trying them
    in turn, with at most half (rounded up) plus one attempts."""
    from hkbproof.bounds.network import least_passing

    for n in range(1, 8):
        for first in range(n + 1):  # passes from `first` on; first == n: never
            tried: list[int] = []

            def attempt(k: int, tried: list[int] = tried, first: int = first) -> int | None:
                tried.append(k)
                return k if k >= first else None

            assert least_passing(list(range(n)), attempt) == (first if first < n else None)
            assert len(tried) <= (n + 1) // 2 + 1
