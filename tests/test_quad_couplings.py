"""QUAD certificates for the couplings that model people (psc, hkb): certified ranges along a
ray, their sanity, an independent bisection of the threshold, runs from random states inside
the box, and proven infeasibility (issue 12)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from hkbproof.io import load_network
from hkbproof.model import graphs
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.network import Box, Network
from hkbproof.quad.obstruction import position_obstruction
from hkbproof.quad.paper_formulas import closed_form_c_bar
from hkbproof.quad.recheck import check_obstruction, verified_spectrum
from hkbproof.quad.search import setting
from hkbproof.quad.splits import averaged_linear_split, averaged_node_split
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import simulate, trajectory_bounds
from hkbproof.verified.intervals import arb


def _box_for(net: Network, T: float = 100.0, margin: float = 1.2) -> Box:
    p, v = trajectory_bounds(simulate(net, T=T))
    return Box(x1_max=margin * p, x2_max=margin * v)


@pytest.mark.parametrize(("name", "coupling"), [
    ("paper-5", PartialState(c1=1.0, c2=1.0)), ("paper-6", PartialState(c1=1.0, c2=1.0)),
    ("paper-5", HKBCoupling(a=-1.0, b=-1.0, c=1.0)), ("paper-6", HKBCoupling(a=-1.0, b=-1.0, c=1.0)),
])
def test_people_couplings_are_certified_and_hold_in_runs_from_the_box(name: str, coupling) -> None:
    """Certify on a box from a run at scale 3, pick a strength inside the first certified range,
    re-certify on the box of a run at that strength, then start runs from perturbed states of
    that run (early, desynchronised ones included): every run that stays in the box obeys the
    certified bound on the distance from synchrony."""
    net0 = load_network(name).replace(coupling=coupling)
    first = certify_quad(net0, box=_box_for(net0.replace(coupling=coupling.with_scale(3.0))))
    lo, hi = first.threshold.ranges[0]
    s = float(np.sqrt(lo * min(hi, 4 * lo)))  # inside the first certified range
    net = net0.replace(coupling=coupling.with_scale(s))
    ref = simulate(net, T=100.0)
    box = _box_for(net, margin=1.5)
    r = certify_quad(net, box=box)
    assert r.certified and r.status == "conditional" and r.epsilon is not None
    rng = np.random.default_rng(7)
    checked = 0
    for k in rng.integers(0, len(ref.t) // 4, 6):
        x0 = np.clip(ref.x[k] + rng.normal(0.0, 0.05, ref.x[k].shape) * box.corner, -box.corner, box.corner)
        traj = simulate(net.replace(x0=x0), T=60.0)
        if box.first_exit(traj.t, traj.x) is not None:
            continue  # hypothesis 4 fails for this run: it tests nothing
        checked += 1
        e = np.sqrt(((traj.x - traj.x.mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2)))
        assert np.all(e <= r.certificate.eta_bound(traj.t, x0, net.neighbour_counts.astype(float)))
    assert checked >= 3


def test_ranges_are_sane_and_bounded_ranges_report_what_lies_beyond() -> None:
    net = load_network("paper-5").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=1.0))
    box = Box(x1_max=2.6, x2_max=0.96)
    t = certify_quad(net, box=box).threshold
    assert t.ranges and not t.monotone
    for lo, hi in t.ranges:
        mid = float(np.sqrt(lo * hi)) if np.isfinite(hi) else 2 * lo
        assert certify_quad(net.replace(coupling=net.coupling.with_scale(mid)), box=box).check.ok
    lo = t.ranges[0][0]
    assert certify_quad(net.replace(coupling=net.coupling.with_scale(0.5 * lo)), box=box).certificate is None
    assert np.isfinite(t.ranges[-1][1])  # bounded above: the true analogue of the paper's (N-1)/N
    from hkbproof.quad.study import quad_study

    st = quad_study(net.replace(coupling=net.coupling.with_scale(float(np.sqrt(lo * t.ranges[0][1])))),
                    bounds=(2.6, 0.96), T=20.0, scan_points=0)
    assert st.beyond and st.beyond[0][0] > t.ranges[-1][1]


@pytest.mark.parametrize("seed", [5, 17, 29])
def test_psc_threshold_agrees_with_an_independent_bisection(seed: int) -> None:
    """With the program's P at 1.05 times its threshold, an independent computation (the
    generalised eigenvalues of (W - lam S, P) by scipy.linalg.eigh, W = sym(PA), S = sym(P Gamma))
    bisected over the strength gives a threshold between the program's and 1.05 times it;
    and fsc on the same graph still gives gamma~ / lambda_2."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 13))
    adj = graphs.random_weighted_graph(n, 0.5, 2.0, seed=seed)
    adj = adj + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
    nodes = {"alpha": rng.uniform(0.1, 0.8, n), "beta": rng.uniform(0.3, 1.5, n), "gamma": rng.uniform(0.3, 0.9, n),
             "omega": rng.uniform(0.3, 0.9, n), "x0": rng.uniform(-1, 1, (n, 2))}
    box = Box(x1_max=2.0, x2_max=1.5)
    net = Network(adjacency=adj, coupling=PartialState(c1=0.5, c2=1.0), **nodes)
    split = averaged_linear_split(net)
    r = certify_quad(net, box=box, split=split)
    s_bar = r.threshold.scale_bar
    assert s_bar is not None
    at = certify_quad(net.replace(coupling=net.coupling.with_scale(1.05 * s_bar)), box=box, split=split)
    P, A = at.certificate.P, split.matrix
    W = (P @ A + A.T @ P) / 2
    spec = verified_spectrum(net)

    def works(s: float) -> bool:
        G = net.coupling.with_scale(s).gamma()
        S = (P @ G + G.T @ P) / 2
        return all(sla.eigh(W - lam * S, P, eigvals_only=True)[-1] < 0 for lam in (spec.lam2, spec.lamN))

    lo, hi = 0.0, 1.05 * s_bar
    assert works(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if works(mid) else (mid, hi)
    assert s_bar * (1 - 1e-6) <= hi <= 1.05 * s_bar
    fsc = certify_quad(net.replace(coupling=FullState(c=1.0)), box=box)
    assert fsc.c_bar == pytest.approx(closed_form_c_bar(float(np.mean(nodes["gamma"])), (1.0, 1.0), spec.lam2),
                                      rel=1e-6)


def test_hkb_with_the_nonlinearity_kept_in_h_is_proven_impossible() -> None:
    net = load_network("paper-6").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.15))
    box = Box(x1_max=3.6, x2_max=2.4)
    r = certify_quad(net, box=box, split=averaged_node_split())
    d = r.to_dict()
    assert d["infeasibility_verified"] is True and not r.certified
    assert "J21" in r.obstruction_where and "changes sign" in r.obstruction_where
    assert r.relief is not None and "ρ < 0.197" in r.relief
    # the same obstruction, tampered: a vertex pair with A21 of the same sign is rejected
    spec = verified_spectrum(net)
    progs = setting(net, averaged_node_split(), box, spec).progs
    ob = position_obstruction(progs.node_vertices, progs.secant_vertices)
    balls = averaged_node_split().vertices(net, box, balls=True)
    gains = net.coupling.with_scale(1.0).secant_vertices(2 * arb(box.x1_max))
    assert check_obstruction(ob, balls, gains).ok
    same_sign = dataclasses.replace(ob, vertices=(ob.vertices[1], ob.vertices[1]))
    assert not check_obstruction(same_sign, balls, gains).ok
    psc = PartialState(c1=0.15, c2=0.15).secant_vertices(2 * arb(box.x1_max))  # psc moves positions: G21 != 0
    assert not check_obstruction(ob, balls, psc).ok


def test_hkb_lemma_bounds_the_coupling_below_on_every_edge_of_the_box() -> None:
    """The lemma of the report (QUAD for HKB coupling): psi(D) = G(D) D with G affine in D1^2,
    so S <= sym(P G) at the two ends of the gain a + b D1^2 over |D1| <= 2 p_M gives
    D^T P psi(D) >= D^T S D for every edge difference D of the box.  Checked on a certified
    hkb certificate at random differences, the corners of the edge box included."""
    net0 = load_network("paper-5").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=1.0))
    box = Box(x1_max=2.6, x2_max=0.96)
    lo, hi = certify_quad(net0, box=box).threshold.ranges[0]
    r = certify_quad(net0.replace(coupling=net0.coupling.with_scale(float(np.sqrt(lo * hi)))), box=box)
    cert = r.certificate
    assert r.check.ok and cert is not None
    rng = np.random.default_rng(11)
    d = rng.uniform(-1, 1, size=(20000, 2)) * [2 * box.x1_max, 2 * box.x2_max]
    corners = np.array([[sx * 2 * box.x1_max, sy * 2 * box.x2_max] for sx in (-1, 0, 1) for sy in (-1, 1)])
    d = np.vstack([d, corners])
    psi = np.stack(cert.coupling.edge_response(d[:, 0], d[:, 1]), axis=-1)
    lhs = np.einsum("ki,ij,kj->k", d, cert.P, psi)
    rhs = np.einsum("ki,ij,kj->k", d, cert.S, d)
    assert np.all(lhs >= rhs - 1e-9 * np.maximum(1.0, np.abs(rhs)))
    # and the check can fail: hkb acts on velocities only, so at D = (D1, 0) the left side is 0
    # and any S with S11 > 0 is refuted
    tampered = cert.S + (abs(cert.S[0, 0]) + 0.1) * np.eye(2)
    assert not np.all(lhs >= np.einsum("ki,ij,kj->k", d, tampered, d) - 1e-9)
