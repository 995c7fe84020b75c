"""The QUAD theorem as convex programs: the corollary's closed form, the interval re-check (and
its rejection of tampered certificates), the status of every result, and the soundness
findings of the review (each reproduced here: they failed before the fix)."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hkbproof import paper
from hkbproof.bounds.boxes import BoxChoice
from hkbproof.errors import InputError
from hkbproof.io import load_network
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState
from hkbproof.model.network import Box, Network
from hkbproof.quad.paper_formulas import closed_form_c_bar, paper_m_bar
from hkbproof.quad.recheck import check_certificate, verified_spectrum
from hkbproof.quad.splits import Split, paper_split, split_from_dict, zero_split
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import eta_tail_max, simulate, trajectory_bounds
from hkbproof.soundness.exact import linear_eta, ulp_network
from hkbproof.verified.intervals import arb

DATA = Path(__file__).parent / "data"
PAPER_BOX = Box(x1_max=2.6, x2_max=0.96)


@pytest.fixture(scope="module")
def paper5() -> Network:
    return load_network("paper-5")


@pytest.fixture(scope="module")
def paper5_result(paper5: Network):
    return certify_quad(paper5, box=PAPER_BOX)


def _network(adj: np.ndarray, gamma: float = 0.58, Gamma: tuple[float, float] = (1.0, 1.0), c: float = 1.0) -> Network:
    n = adj.shape[0]
    rng = np.random.default_rng(n)
    return Network(adjacency=adj, alpha=rng.uniform(0.1, 0.8, n), beta=rng.uniform(0.3, 1.8, n),
                   gamma=np.full(n, gamma), omega=rng.uniform(0.1, 0.9, n), x0=rng.uniform(-1, 1, (n, 2)),
                   coupling=FullState(c=c, Gamma=Gamma))


def test_paper5_lambda2_and_c_bar_against_closed_form(paper5_result) -> None:
    r = paper5_result
    assert round(r.lambda2, 4) == paper.QUAD_EXAMPLE["lambda2"]
    assert r.threshold.closed_form == pytest.approx(0.58 / 0.41124, rel=1e-9)
    # the reported c-bar is a strength at which a certificate passed the interval re-check
    assert r.c_bar == pytest.approx(r.threshold.closed_form, rel=1e-6) and r.c_bar >= r.threshold.closed_form
    # the paper's 1.4211 is its rounded W22 = 0.045 (0.58 x 0.077 = 0.04466), not the infimum
    assert abs(r.c_bar - paper.QUAD_EXAMPLE["c_bar"]) > 1e-2
    assert 0.045 / (r.lambda2 * 0.077) == pytest.approx(paper.QUAD_EXAMPLE["c_bar"], abs=1e-4)
    assert r.certified and r.check.ok and r.status == "conditional"  # the box is given, not proven


def test_paper5_m_bar_and_epsilon(paper5, paper5_result) -> None:
    r = paper5_result
    # eq. boundM with alpha_M = 0.76, beta_M = 1.73, omega_M = 0.27
    expected = (1 + 0.76 * 2.6**2 + 1.73 * 0.96**2) * 0.96 + 0.27**2 * 2.6
    assert r.m_bar_paper == pytest.approx(expected, rel=1e-12)
    assert r.m_bar_paper == pytest.approx(paper.QUAD_EXAMPLE["M_bar"], abs=0.02)
    d = 1.45 * r.lambda2 - 0.58
    # the paper's formula at P = I (eq. enormQuad), and ours with per-node M_i and the N_i weights
    # (the certificate's rate is within 0.3 % of d: the search over delta stops short of its largest value)
    assert r.epsilon_paper == pytest.approx(math.sqrt(5) * expected / d, rel=5e-3)
    m = (1 + paper5.alpha * 2.6**2 + paper5.beta * 0.96**2) * 0.96 + paper5.omega**2 * 2.6
    n = paper5.neighbour_counts
    # P = I is optimal here; the bound in the P-norm takes |g_i1| <= v_M and |g_i2| <= M_i - v_M apart
    # (sqrt(m1^2 + m2^2) in place of m1 + m2): 621.5 at the largest rate, 741 in the cond-P form
    parts = np.c_[np.full(paper5.N, 0.96), m - 0.96]
    assert np.allclose(r.certificate.P, np.eye(2))
    assert r.epsilon == pytest.approx(math.sqrt(float(np.sum(n * (parts**2).sum(1))) / n.min()) / d, rel=5e-3)
    assert r.epsilon < 0.9 * math.sqrt(float(np.sum(n * m**2)) / n.min()) / d
    # per-node M_i make ours smaller than the paper's here, so the paper's formula does bound eta
    assert r.epsilon < r.epsilon_paper and r.epsilon_paper_note.startswith("a bound here")


@pytest.mark.parametrize("seed", [3, 11, 27])
def test_general_program_reproduces_the_closed_form(seed: int) -> None:
    n = 6 + seed % 5
    adj = graphs.random_weighted_graph(n, 0.5, 2.0, seed=seed)
    adj = adj + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)  # a path: connected
    Gamma = (1.0, 0.5 + seed / 20)
    net = _network(adj, gamma=0.3 + seed / 100, Gamma=Gamma)
    r = certify_quad(net, box=PAPER_BOX)
    lam2 = float(verified_spectrum(net).lam2)
    assert r.c_bar == pytest.approx(closed_form_c_bar(0.3 + seed / 100, Gamma, lam2), rel=1e-6)


def test_tampered_certificate_is_rejected(paper5, paper5_result) -> None:
    cert = paper5_result.certificate
    assert check_certificate(cert, paper5).ok
    tampered = {
        "hypothesis 1": dataclasses.replace(cert, W=cert.W * np.diag([1.0, 0.9])),  # W22 < gamma~ P22
        "lemma": dataclasses.replace(cert, S=cert.S * 1.01),
        "network": dataclasses.replace(cert, delta=cert.delta * 1.5),
        "ε recomputed": dataclasses.replace(cert, epsilon=0.5 * cert.epsilon),
        "spectrum": dataclasses.replace(cert, lam_lo=0.45),
        "M_i": dataclasses.replace(cert, M=cert.M * 0.5),
        "P ≻ 0": dataclasses.replace(cert, P=np.array([[1.0, 0.0], [0.0, -1.0]])),
    }
    for name, bad in tampered.items():
        res = check_certificate(bad, paper5)
        assert not res.ok and any(f.startswith(name) for f in res.failures), (name, res.failures)


def test_gamma_11_zero_gives_no_certificate() -> None:
    # sym(PA)_11 = 0 forces W11 >= 0, so without coupling of positions no rate is possible
    net = _network(graphs.complete_graph(4), Gamma=(0.0, 1.0))
    r = certify_quad(net, box=PAPER_BOX)
    assert not r.certified and r.c_bar is None and r.status == "none"


def test_disconnected_graph_has_no_certificate() -> None:
    block = graphs.complete_graph(3)
    adj = np.block([[block, np.zeros((3, 3))], [np.zeros((3, 3)), block]])
    r = certify_quad(_network(adj), box=PAPER_BOX)
    assert not r.certified and r.status == "none"
    assert r.reason == "no certificate: the graph is disconnected (λ2 = 0)"


def test_a_bridge_below_the_spectrum_slack_is_numerically_disconnected() -> None:
    """Two triangles joined by one edge of weight 1e-14: connected, but lambda_2 (~1e-14) lies
    within the enclosure's slack of 0 relative to lambda_N, so nothing is certified, and the
    reason says which numbers."""
    block = graphs.complete_graph(3)
    adj = np.block([[block, np.zeros((3, 3))], [np.zeros((3, 3)), block]])
    adj[2, 3] = adj[3, 2] = 1e-14
    r = certify_quad(_network(adj), box=PAPER_BOX)
    assert graphs.is_connected(adj) and not r.certified and r.status == "none"
    assert r.reason is not None and "numerically disconnected" in r.reason and "λN = 1.5" in r.reason


def test_tiny_weights_are_connected_and_margins_relative() -> None:
    # every weight 1e-4 and gamma = 1e-6: lambda_2 and gamma are tiny but the threshold is
    # gamma / lambda_2 to 1e-6, not inflated by an absolute hardening margin
    net = _network(1e-4 * graphs.complete_graph(5), gamma=1e-6)
    r = certify_quad(net, box=PAPER_BOX)
    assert r.spectrum.lam2 == pytest.approx(1.25e-4, rel=1e-9)
    assert r.c_bar == pytest.approx(1e-6 / r.spectrum.lam2, rel=1e-6)
    far = _network(1e-13 * graphs.complete_graph(4), gamma=0.5)
    rf = certify_quad(far, box=PAPER_BOX)
    assert "disconnected" not in (rf.reason or "")
    assert graphs.lambda2(far.adjacency) == pytest.approx(1e-13 * 4 / 3, rel=1e-6)  # not rounded to 0


def test_below_c_bar_gives_no_certificate(paper5) -> None:
    r = certify_quad(paper5.replace(coupling=FullState(c=1.0)), box=PAPER_BOX)
    assert r.epsilon is None and not r.certified and r.status == "none"
    assert "certified scales: [1.41" in r.reason


def test_heterogeneous_gamma_certificate_paper6() -> None:
    net = load_network("paper-6").replace(coupling=FullState(c=1.5))
    r = certify_quad(net, box=PAPER_BOX)
    gt = float(np.mean(net.gamma))
    assert r.c_bar == pytest.approx(gt / r.lambda2, rel=1e-6)
    assert r.certified
    # (gamma_i - gamma~) x_i2 is in g_i: M-bar grows by max |gamma_i - gamma~| v_M
    homogeneous = net.replace(gamma=np.full(net.N, gt))
    grow = paper_m_bar(net, paper_split(net), PAPER_BOX) - paper_m_bar(homogeneous, paper_split(net), PAPER_BOX)
    assert grow == pytest.approx(float(np.max(np.abs(net.gamma - gt))) * 0.96)
    # on the complete graph every N_i is equal and P = I at the optimum: the paper's formula is ours
    assert "a bound here" in r.epsilon_paper_note


def test_user_split_changes_c_bar(paper5) -> None:
    z = certify_quad(paper5, split=zero_split(), box=PAPER_BOX)
    assert z.c_bar < 1e-5 and z.certified  # all of f_i in the bounded part: any c > 0
    s = split_from_dict({"A": [[0, 1], [-0.05, 0.58]], "label": "x"})
    r = certify_quad(paper5.replace(coupling=FullState(c=3.0)), split=s, box=PAPER_BOX)
    # P = diag(1, 20) cancels the off-diagonal of sym(P A): the threshold is the paper split's again
    assert r.certified and r.c_bar == pytest.approx(0.58 / r.lambda2, rel=1e-5)
    with pytest.raises(InputError, match="2 x 2"):
        split_from_dict({"A": [[0, 1]]})
    with pytest.raises(InputError):
        Split(A=((0.0, float("nan")), (0.0, 0.0)), label="bad")


# ---------------------------------------------------------------- the review's soundness findings

def test_paper_epsilon_is_not_a_bound_on_a_non_normal_graph() -> None:
    """Finding 1: on an irregular weighted graph (L_N far from normal) with a user split, the
    paper's eps = sqrt(N) M-bar ||P|| / d is exceeded by the simulated eta tail; hkbproof used
    to certify with it.  Our N_i-weighted eps holds, and the paper's is labelled."""
    net = load_network(DATA / "nonnormal6.json")
    traj = simulate(net, T=60.0)
    p, v = trajectory_bounds(traj)
    tail = eta_tail_max(traj)
    split = Split(A=((0.0, 1.0), (-1.0, float(net.gamma[0]))), label="user")
    r = certify_quad(net, box=Box(x1_max=1.0005 * p, x2_max=1.0005 * v), split=split, runs=((traj.t, traj.x),))
    assert r.certified and r.status == "conditional"
    assert r.epsilon_paper is not None and tail > 1.03 * r.epsilon_paper  # the paper's formula fails here
    assert tail < r.epsilon  # ours holds
    assert r.epsilon_paper_note.startswith("not a bound here")


def test_given_box_contradicted_by_the_tools_own_run(paper5) -> None:
    """Finding 2: a given box that the simulation leaves certifies nothing, and says where."""
    traj = simulate(paper5, T=20.0)
    r = certify_quad(paper5, box=Box(x1_max=1.0, x2_max=1.0), runs=((traj.t, traj.x),))
    assert not r.certified and r.status == "none"
    assert "node 1 left the box at t = 0 s (|x1| = 1.4 > 1)" in r.reason  # x0 of node 1 is -1.4
    with pytest.raises(InputError, match="must be positive"):
        Box(x1_max=0.0, x2_max=0.0)


def test_simulated_box_is_an_estimate(paper5) -> None:
    traj = simulate(paper5, T=20.0)
    p, v = trajectory_bounds(traj)
    r = certify_quad(paper5, box=BoxChoice(box=Box(x1_max=p, x2_max=v), source="estimated", detail="a run"),
                     runs=((traj.t, traj.x),))
    assert r.status == "estimate" and not r.certified and r.epsilon is not None
    assert r.to_dict()["status"] == "estimate" and r.to_dict()["certified"] is False


# ---------------------------------------------------------------- lambda_2

@settings(max_examples=30, deadline=None)
@given(n=st.integers(3, 9), p=st.floats(0.05, 0.9), seed=st.integers(0, 10_000))
def test_lambda2_positive_iff_connected(n: int, p: float, seed: int) -> None:
    adj = graphs.random_weighted_graph(n, p, 2.0, seed=seed)
    if (graphs.neighbour_counts(adj) == 0).any():
        return  # isolated nodes are invalid input (N_i = 0)
    assert (graphs.lambda2(adj) > 0) == graphs.is_connected(adj)


def test_sparse_lambda2_against_closed_form() -> None:
    # k x k torus: every node has 4 neighbours, lambda_2(L_N) = (2 - 2 cos(2 pi / k)) / 4
    k = 80
    lam = graphs.lambda2(graphs.torus_graph(k))
    assert lam == pytest.approx((2 - 2 * np.cos(2 * np.pi / k)) / 4, rel=1e-7)


def _large_network(adjacency: sp.csr_array, c: float) -> Network:
    n = adjacency.shape[0]
    rng = np.random.default_rng(0)
    return Network(adjacency=adjacency, alpha=np.full(n, 0.46), beta=np.full(n, 1.16), gamma=rng.uniform(0.4, 0.7, n),
                   omega=rng.uniform(0.4, 0.6, n), x0=np.zeros((n, 2)), coupling=FullState(c=c))


def test_large_sparse_graph_without_a_spectrum_proof_gives_an_estimate(monkeypatch):
    """Above DENSE_LIMIT nodes the spectrum comes from residual-checked Lanczos and is proven by
    verified inertia (`verified.spectrum`); where that proof cannot finish in its budget (here: no
    time at all) the enclosure is unproven, and the certificate re-checks everything else in arb
    and comes out as an estimate naming that hypothesis.  Heterogeneous gamma, FSC above c-bar."""
    from hkbproof.quad.recheck import DENSE_LIMIT
    from hkbproof.verified import spectrum

    monkeypatch.setattr(spectrum, "SECONDS", 1e-3)
    verified_spectrum.cache_clear()
    net = _large_network(graphs.random_sparse_graph(DENSE_LIMIT + 1000, 10, seed=0), 5.0)
    r = certify_quad(net, box=Box(x1_max=2.0, x2_max=1.0))
    verified_spectrum.cache_clear()
    assert r.check.ok and r.epsilon is not None and r.status == "estimate" and not r.certified
    assert "not interval-verified" in r.reason and "did not finish within 0.001 s" in r.reason
    assert {h.name: h.source for h in r.hypotheses}["network condition at λ2 and λN"] == "estimated"
    assert r.spectrum.lo <= graphs.lambda2(net.adjacency) <= r.spectrum.lamN <= r.spectrum.hi
    assert r.threshold is not None and 0 < r.threshold.scale_bar < 5.0  # c = 5 lies above the threshold
    # the scales rest on the same unproven spectrum: labelled estimates, never "certified"
    assert r.threshold.estimated and "estimates" in r.threshold.text() and r.to_dict()["threshold"]["estimated"]


def test_large_sparse_graphs_get_a_proven_spectrum_and_a_conditional_certificate():
    """The same network with the inertia proof in its budget: λ2 and λN proven (within 0.1 % of
    Lanczos), so with a given box QUAD is conditional (only the box is assumed).  The torus's
    λ2 is known in closed form and four-fold."""
    from hkbproof.quad.recheck import DENSE_LIMIT

    net = _large_network(graphs.random_sparse_graph(DENSE_LIMIT + 100, 6, seed=0), 5.0)  # degree 10 fills 5x longer
    r = certify_quad(net, box=Box(x1_max=2.0, x2_max=1.0))
    assert r.spectrum.verified and "verified inertia" in r.spectrum.method
    assert r.spectrum.lam2 * (1 - 2e-3) <= r.spectrum.lo <= r.spectrum.lam2 <= r.spectrum.lamN <= r.spectrum.hi
    assert r.status == "conditional" and r.certified
    assert {h.name: h.source for h in r.hypotheses}["network condition at λ2 and λN"] == "proven"
    k = 100
    torus = certify_quad(_large_network(graphs.torus_graph(k), 600.0), box=Box(x1_max=2.0, x2_max=1.0))
    exact = (1 - np.cos(2 * np.pi / k)) / 2
    assert torus.spectrum.verified and exact * (1 - 2e-3) <= torus.spectrum.lo <= exact
    assert torus.spectrum.hi >= 2.0 and torus.status == "conditional"


def test_a_dissipative_split_is_certified_for_every_scale_without_a_runaway_bisection(paper5, monkeypatch) -> None:
    """h = 0: W = 0 serves every strength, so the answer is 'every scale > 0', found in a few
    programs (the bisection towards 0 used to run to 1e-309, 1,051 solver calls)."""
    from hkbproof.quad import programs

    calls = []
    real = programs.Programs.candidate
    monkeypatch.setattr(programs.Programs, "candidate", lambda self, s: calls.append(s) or real(self, s))
    r = certify_quad(paper5, box=PAPER_BOX, split=zero_split())
    t = r.threshold
    assert t.every_scale and t.scale_bar == 0.0 and t.ranges == ((0.0, math.inf),)
    assert t.text() == "every scale > 0" and r.to_dict()["threshold"]["every_scale"] is True
    assert len(calls) < 10 and min(calls) > 1e-12


def test_the_paper_split_bisects_to_the_closed_form_with_a_floor(paper5_result) -> None:
    t = paper5_result.threshold
    assert not t.every_scale and t.scale_bar == pytest.approx(t.closed_form, rel=1e-6)
    assert t.text().startswith("[") and "e-3" not in t.text()


@pytest.mark.parametrize(("lo", "hi", "text"), [
    (1.421140001, math.inf, "[1.422, ∞)"),  # a lower end rounds up
    (0.5, 2.99999, "[0.5, 2.999)"),  # an upper end rounds down
    (1e-6, 123456.0, "[1e-06, 1.234e+05)"),
])
def test_printed_ranges_lie_inside_the_proven_ones(lo: float, hi: float, text: str) -> None:
    from hkbproof.quad.records import interval_text

    assert interval_text(lo, hi) == text


# ---------------------------------------------------------------- round three: nothing in a proof is a float

def _exact_sup_g(net: Network, split: Split, box: Box) -> list[Fraction]:
    """sup_box of the triangle bound on ||g_i|| for a linear split, in exact rational arithmetic."""
    (a11, a12), (a21, a22) = ((Fraction(x) for x in row) for row in split.A)
    p, v = Fraction(box.x1_max), Fraction(box.x2_max)
    return [abs(a11) * p + abs(1 - a12) * v + (abs(Fraction(al)) * p * p + abs(Fraction(be)) * v * v) * v
            + abs(Fraction(ga) - a22) * v + abs(Fraction(om) ** 2 + a21) * p
            for al, be, ga, om in zip(net.alpha, net.beta, net.gamma, net.omega, strict=True)]


@pytest.mark.parametrize("gamma", [0.0, -0.3], ids=["undamped", "damped"])
def test_ulp_different_omegas_get_m_from_exact_arithmetic_and_a_sound_epsilon(gamma: float) -> None:
    """Issue 28.1: M_i was |omega_i^2 + a21| p_M in floats, 0 for nodes whose omega_i^2 rounds to
    -a21, and the re-check recomputed it with the same float function.  Now M_i covers the
    exact supremum (rational arithmetic here), and the exact solution stays below eps."""
    from hkbproof.quad.splits import averaged_linear_split

    net = ulp_network(gamma)
    split, box = averaged_linear_split(net), Box(x1_max=1.5, x2_max=1.5)
    r = certify_quad(net, box=box, split=split)
    assert r.status == "conditional" and r.certificate is not None and r.check.ok
    exact = _exact_sup_g(net, split, box)
    assert min(exact) > 0  # no node is exactly the split's: every M_i must be positive
    assert all(Fraction(float(m)) >= e for m, e in zip(r.certificate.M, exact, strict=True))
    eta = linear_eta(net, [0.5, 2.0, 6.0, 12.0, 30.0])
    bound = r.certificate.eta_bound(np.array([0.5, 2.0, 6.0, 12.0, 30.0]), net.x0, net.neighbour_counts.astype(float))
    assert max(eta) > 0 and all(e <= b for e, b in zip(eta, bound, strict=True))
    # a claimed M below the exact supremum is refused by the re-check (one node set to its float value)
    low = r.certificate.M.copy()
    k = int(np.argmin(exact))
    low[k] = float(np.nextafter(float(exact[k]), 0.0))
    assert not check_certificate(dataclasses.replace(r.certificate, M=low), net).ok


def test_a_run_that_contradicts_the_bound_turns_the_status_to_none(paper5, monkeypatch) -> None:
    """Issue 28.3: an engine that under-estimates M_i (stood in for by zero bounds in both the
    search and the re-check) passes its own re-check; the tool's run then exceeds the bound, and
    the certificate is withdrawn with the reason instead of being claimed."""
    from hkbproof.quad import recheck
    from hkbproof.quad.splits import Split as SplitClass

    # from a synchronised state the transient bound is eps itself, so the run's eta meets it at once
    net = paper5.replace(coupling=FullState(c=1.45), x0=np.tile([1.0, 0.0], (paper5.N, 1)))
    traj = simulate(net, T=20.0)
    runs = ((traj.t, traj.x),)
    honest = certify_quad(net, box=PAPER_BOX, runs=runs)
    assert honest.status == "conditional" and honest.reason is None
    monkeypatch.setattr(SplitClass, "g_parts",
                        lambda self, network, box, corners=None, sets=None: np.zeros((network.N, 2)))
    monkeypatch.setattr(recheck, "g_bound_balls",
                        lambda split, network, box, corners=None, sets=None: [(arb(0), arb(0))] * network.N)
    broken = certify_quad(net, box=PAPER_BOX, runs=runs)
    assert broken.check.ok and broken.status == "none" and not broken.certified
    assert "contradicts the bound" in broken.reason and "integration" in broken.reason
    assert certify_quad(net, box=PAPER_BOX).status == "conditional"  # without a run nothing contradicts it


def test_printed_range_ends_are_rounded_in_exact_decimal_arithmetic() -> None:
    """A float just above 862.8 must not print as the lower end 862.8 (below it), nor the float
    1.849 (just below the decimal 1.849) as an upper end 1.849."""
    from decimal import Decimal

    from hkbproof.quad.records import interval_text

    lo, hi = 862.8000000000001, 1.849
    assert Decimal(lo) > Decimal("862.8") and Decimal(hi) < Decimal("1.849")
    text = interval_text(lo, 1e6)
    assert text.startswith("[862.9,") and Decimal(text[1:].split(",")[0]) >= Decimal(lo)
    assert interval_text(1.0, hi) == "[1, 1.848)"  # the float lies below 1.849: the printed end must too
    for x in np.random.default_rng(1).uniform(1e-3, 1e3, 200):
        low, high = interval_text(float(x), float(x) * 2)[1:-1].split(", ")
        assert Decimal(low) >= Decimal(float(x)) and Decimal(high) <= Decimal(float(x) * 2)


def test_the_certificate_is_for_the_network_coupling_to_the_last_bit(paper5) -> None:
    """Issue 28 audit: at the network's own scale the certificate carries the network's coupling
    itself (s (c_k / s) may differ in the last bit: psc c1 = 1.838 became 1.8380000000000003),
    and the re-check refuses a certificate for any other coupling."""
    from hkbproof.model.couplings import PartialState

    own = PartialState(c1=1.838, c2=3.304)
    assert own.with_scale(own.scale) != own  # the rounding this guards against
    net = paper5.replace(coupling=own)
    r = certify_quad(net, box=PAPER_BOX)
    assert r.status == "conditional" and r.certificate is not None and r.certificate.coupling == own
    shifted = dataclasses.replace(r.certificate, coupling=own.with_scale(own.scale))
    assert not check_certificate(shifted, net).ok
    assert "coupling is the network's" in check_certificate(shifted, net).failures[0]


def test_hkb_secant_vertices_are_balls_from_exact_products() -> None:
    """Issue 28 audit: -c (a + b 0) at D1 = 0 was a float product rounded to nearest."""
    from hkbproof.model.couplings import HKBCoupling

    cp = HKBCoupling(a=-0.3, b=-1.0, c=0.7)
    vertex = cp.secant_vertices(2 * arb(2.0))[0][1, 1]
    exact = -Fraction(0.7) * Fraction(-0.3)
    assert isinstance(vertex, arb) and Fraction(float(vertex.lower())) <= exact <= Fraction(float(vertex.upper()))
    assert Fraction(float(-0.7 * -0.3)) != exact  # the float product is not the exact one


def test_the_adjacency_is_exactly_symmetric() -> None:
    """Issue 28 audit: weights that differ by less than the tolerance one way and the other are
    averaged into one exactly symmetric matrix, so the network simulated is the network proven."""
    import scipy.sparse as sp_

    a = np.array([[0, 1.0, 0.3], [1.0 + 1e-13, 0, 0.5], [0.3, 0.5, 0]])
    kw = dict(alpha=np.ones(3), beta=np.ones(3), gamma=np.ones(3), omega=np.ones(3), x0=np.zeros((3, 2)))
    dense = Network(adjacency=a, **kw).adjacency
    assert np.array_equal(dense, dense.T) and dense[0, 1] == (1.0 + (1.0 + 1e-13)) / 2
    sparse = Network(adjacency=sp_.csr_array(a), **kw).adjacency
    assert abs(sparse - sparse.T).max() == 0


def test_m_over_the_proven_ellipses_is_smaller_and_the_recheck_holds_the_claim_to_them(paper5) -> None:
    """With a proven box, M_i is taken over each node's proven ellipse inside its box (the box's
    corner, where every term of g_i peaks at once, is not in it): paper-5 fsc c = 1.45, eps 860
    on the node boxes, 422 on the ellipses.  The re-check recomputes the bound over the sets the
    certificate names: without them (the boxes alone) the same claim fails, as does a claim 1 %
    under it."""
    from hkbproof.bounds.boxes import choose_box

    net = paper5.replace(coupling=FullState(c=1.45))
    choice = choose_box(net, "proven", None)
    assert choice.source == "proven" and choice.proof is not None and choice.proof.node_ellipses() is not None
    r = certify_quad(net, box=choice)
    cert = r.certificate
    assert r.status == "proven" and cert is not None and cert.node_sets is not None and r.check.ok
    boxes_only = paper_split(net).g_parts(net, choice.box, choice.proof.node_corners())
    assert np.all(cert.M_parts <= boxes_only) and cert.M_parts[:, 1].sum() < 0.6 * boxes_only[:, 1].sum()
    assert not check_certificate(dataclasses.replace(cert, node_sets=None), net).ok
    lowered = dataclasses.replace(cert, M_parts=cert.M_parts * 0.99, M=cert.M * 0.99)
    assert not check_certificate(lowered, net).ok
