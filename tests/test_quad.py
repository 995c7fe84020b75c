"""The QUAD theorem as convex programs: optimiser against the corollary's closed form, the
independent re-check (and its rejection of tampered certificates), hypothesis 3, lambda_2."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hkbproof import graphs
from hkbproof.certificate import Certificate, certify_quad, check_certificate
from hkbproof.couplings import FullState
from hkbproof.io import load_network
from hkbproof.model import Network
from hkbproof.quad import (
    Bounds,
    Split,
    closed_form_c_bar,
    m_bar,
    paper_split,
    solve_c_bar,
    split_from_dict,
    theorem_c_bar,
    zero_split,
)

PAPER_BOUNDS = Bounds(p_M=2.6, v_M=0.96, source="given")


@pytest.fixture(scope="module")
def paper5() -> Network:
    return load_network("paper-5")


@pytest.fixture(scope="module")
def paper5_result(paper5: Network):
    return certify_quad(paper5, c=1.45, bounds=PAPER_BOUNDS)


def _network(adj: np.ndarray, gamma: float = 0.58, Gamma: tuple[float, float] = (1.0, 1.0)) -> Network:
    n = adj.shape[0]
    rng = np.random.default_rng(n)
    return Network(adjacency=adj, alpha=rng.uniform(0.1, 0.8, n), beta=rng.uniform(0.3, 1.8, n),
                   gamma=np.full(n, gamma), omega=rng.uniform(0.1, 0.9, n), x0=rng.uniform(-1, 1, (n, 2)),
                   coupling=FullState(c=1.0, Gamma=Gamma))


def test_paper5_lambda2_and_c_bar_against_closed_form(paper5_result) -> None:
    r = paper5_result
    assert round(r.lambda2, 4) == 0.4112
    assert r.c_bar == pytest.approx(0.58 / r.lambda2, abs=1e-4)
    assert r.c_bar_closed_form == pytest.approx(0.58 / 0.41124, rel=1e-9)
    # the paper's 1.4211 is its rounded W22 = 0.045 (0.58 x 0.077 = 0.04466), not the infimum
    assert abs(r.c_bar - 1.4211) > 1e-2
    assert 0.045 / (r.lambda2 * 0.077) == pytest.approx(1.4211, abs=1e-4)
    assert r.certified and r.verified and r.solver_status == "optimal"


def test_paper5_m_bar_and_epsilon(paper5, paper5_result) -> None:
    r = paper5_result
    # eq. boundM with alpha_M = 0.76, beta_M = 1.73, omega_M = 0.27
    expected = (1 + 0.76 * 2.6**2 + 1.73 * 0.96**2) * 0.96 + 0.27**2 * 2.6
    assert r.m_bar == pytest.approx(expected, rel=1e-12)
    assert r.m_bar == pytest.approx(7.61, abs=0.01)
    # closed form of eq. enormQuad for Gamma = I: P11 = P22 and W11 -> 0
    assert r.epsilon == pytest.approx(math.sqrt(5) * expected / (1.45 * r.lambda2 - 0.58), rel=1e-5)
    # our sound bound pays sqrt(sum N_i / (N min N_i)) on top (cond P = 1 at the optimum)
    counts = paper5.neighbour_counts
    factor = math.sqrt(counts.sum() / (paper5.N * counts.min()))
    assert r.epsilon_sound == pytest.approx(r.epsilon * factor, rel=1e-4)


@pytest.mark.parametrize("seed", [3, 11, 27, 40])
def test_optimiser_matches_closed_form_on_random_graphs(seed: int) -> None:
    n = 6 + seed % 5
    adj = graphs.random_weighted_graph(n, 0.5, 2.0, seed=seed)
    if not graphs.is_connected(adj) or (graphs.neighbour_counts(adj) == 0).any():
        adj = adj + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)  # add a path: connected
    Gamma = (1.0, 0.5 + seed / 20)
    net = _network(adj, gamma=0.3 + seed / 100, Gamma=Gamma)
    lam2 = graphs.lambda2(adj)
    sol = solve_c_bar(paper_split(net), Gamma, lam2)
    assert sol.ok
    assert sol.value == pytest.approx(closed_form_c_bar(0.3 + seed / 100, Gamma, lam2), rel=1e-6)
    # the witness keeps P11 Gamma11 >= P22 Gamma22, as the corollary says
    assert sol.P[0] * Gamma[0] >= sol.P[1] * Gamma[1] * (1 - 1e-6)


def test_tampered_certificate_is_rejected(paper5, paper5_result) -> None:
    sol = paper5_result.epsilon_solution
    c_bar = theorem_c_bar(np.array(sol.P), np.array(sol.W), np.ones(2), paper5_result.lambda2)
    good = Certificate(P=sol.P, W=sol.W, split=paper5_result.split, Gamma=(1.0, 1.0), lam2=paper5_result.lambda2,
                       c_bar=c_bar, bounds=PAPER_BOUNDS, m_bar=paper5_result.m_bar, c=1.45,
                       epsilon=paper5_result.epsilon)
    assert check_certificate(good, paper5).ok
    # W22 below gamma~ P22: h is no longer QUAD(P, W)
    bad_w = dataclasses.replace(good, W=(sol.W[0], 0.9 * sol.W[1]))
    res = check_certificate(bad_w, paper5)
    assert not res.ok and any("QUAD" in f for f in res.failures)
    # a claimed epsilon that (P, W) does not give
    assert not check_certificate(dataclasses.replace(good, epsilon=0.5 * paper5_result.epsilon), paper5).ok
    # a claimed c-bar that (P, W) does not give
    assert not check_certificate(dataclasses.replace(good, c_bar=1.0), paper5).ok
    # a claimed lambda_2 that the graph does not have
    assert not check_certificate(dataclasses.replace(good, lam2=0.5), paper5).ok
    # an M-bar below what g_i reaches on the box
    assert not check_certificate(dataclasses.replace(good, m_bar=1.0), paper5).ok


def test_hypothesis_3_needs_gamma_on_l() -> None:
    # W11 >= 0 is forced for the paper's split (sym(PA)_11 = 0), so Gamma11 = 0 breaks hypothesis 3
    net = _network(graphs.complete_graph(4), Gamma=(0.0, 1.0))
    r = certify_quad(net, bounds=PAPER_BOUNDS)
    assert not r.certified and r.c_bar is None
    assert "failed" in (r.reason or "")


def test_disconnected_graph_has_no_certificate() -> None:
    block = graphs.complete_graph(3)
    adj = np.block([[block, np.zeros((3, 3))], [np.zeros((3, 3)), block]])
    r = certify_quad(_network(adj), bounds=PAPER_BOUNDS)
    assert r.lambda2 == 0 and not r.certified
    assert r.reason == "no certificate: the graph is disconnected (λ2 = 0)"


def test_c_at_or_below_c_bar_gives_no_epsilon(paper5) -> None:
    r = certify_quad(paper5, c=1.0, bounds=PAPER_BOUNDS)
    assert r.epsilon is None and not r.certified and r.verified
    assert "c̄" in r.reason and "c > c̄" in r.reason
    default = certify_quad(paper5, bounds=PAPER_BOUNDS)
    assert default.c == pytest.approx(1.02 * default.c_bar)
    assert default.certified and default.epsilon > 0


def test_heterogeneous_gamma_certificate_paper6() -> None:
    net = load_network("paper-6")
    r = certify_quad(net, bounds=PAPER_BOUNDS)
    gt = float(np.mean(net.gamma))
    assert r.c_bar == pytest.approx(gt / r.lambda2, rel=1e-6)
    assert r.certified and r.verified
    # (gamma_i - gamma~) x_i2 is in g_i: M-bar grows by max |gamma_i - gamma~| v_M
    homogeneous = net.replace(gamma=np.full(net.N, gt))
    grow = m_bar(net, paper_split(net), PAPER_BOUNDS) - m_bar(homogeneous, paper_split(net), PAPER_BOUNDS)
    assert grow == pytest.approx(float(np.max(np.abs(net.gamma - gt))) * 0.96)


def test_user_split_changes_c_bar(paper5) -> None:
    z = certify_quad(paper5, split=zero_split(), c=1.45, bounds=PAPER_BOUNDS)
    assert z.c_bar < 1e-6 and z.certified  # all of f_i in the bounded part: any c > 0
    s = split_from_dict({"A": [[0, 1], [-0.05, 0.58]], "label": "x"})
    r = certify_quad(paper5, split=s, c=3.0, bounds=PAPER_BOUNDS)
    assert r.verified and r.c_bar > 1.4104  # the off-diagonal term costs coupling
    with pytest.raises(ValueError, match="2 x 2"):
        split_from_dict({"A": [[0, 1]]})
    with pytest.raises(ValueError):
        Split(A=((0.0, float("nan")), (0.0, 0.0)), label="bad")


@settings(max_examples=30, deadline=None)
@given(n=st.integers(3, 9), p=st.floats(0.05, 0.9), seed=st.integers(0, 10_000))
def test_lambda2_positive_iff_connected(n: int, p: float, seed: int) -> None:
    adj = graphs.random_weighted_graph(n, p, 2.0, seed=seed)
    if (graphs.neighbour_counts(adj) == 0).any():
        return  # isolated nodes are invalid input (N_i = 0)
    assert (graphs.lambda2(adj) > 1e-10) == graphs.is_connected(adj)


def _torus(k: int) -> sp.csr_array:
    i = np.arange(k * k)
    r, c = i // k, i % k
    rows = np.r_[i, i]
    cols = np.r_[r * k + (c + 1) % k, ((r + 1) % k) * k + c]
    t = sp.coo_array((np.ones(rows.size), (rows, cols)), shape=(k * k, k * k)).tocsr()
    return sp.csr_array(((t + t.T) > 0).astype(float))


def test_sparse_lambda2_against_closed_form() -> None:
    # k x k torus: every node has 4 neighbours, lambda_2(L_N) = (2 - 2 cos(2 pi / k)) / 4
    k = 80
    t0 = time.perf_counter()
    lam = graphs.lambda2(_torus(k))
    assert lam == pytest.approx((2 - 2 * np.cos(2 * np.pi / k)) / 4, rel=1e-7)
    assert time.perf_counter() - t0 < 10
