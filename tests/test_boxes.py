"""The box of states a certificate assumes, proven where possible (issue 11.4): `quad --bounds
proven`, `contraction --zmax proven`, the `auto` default that falls back to the simulation
with the reason, and the report that shows the proven box beside the simulated sup."""

from __future__ import annotations

import pytest

from hkbproof.bounds import boxes
from hkbproof.contraction.analysis import analyse_contraction
from hkbproof.io import load_network
from hkbproof.model.couplings import FullState, HKBCoupling
from hkbproof.model.network import Box, Entrainment
from hkbproof.quad.study import quad_study


@pytest.mark.slow  # an arb proof of a box: 30-45 s
def test_quad_paper5_with_proven_bounds_is_proven_and_compared_with_the_papers_box(run_cli, tmp_path) -> None:
    res = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "proven", "--T", "60", "--scan-points", "0", "--extras",
                  "--format", "json", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["bounds_source"] == "proven" and d["box"]["source"] == "proven" and d["box"]["x0_inside"] is True
    assert d["status"] == "proven" and d["certified"] is True and d["epsilon"] is not None
    box, sim = d["box"], d["box"]["simulated"]
    assert sim["p_M"] <= box["p_M"] and sim["v_M"] <= box["v_M"]  # the run from x0 stays in the proven box
    assert d["simulation"]["inside_box"] is True
    pub = d["published_box"]
    assert (pub["p_M"], pub["v_M"]) == (2.6, 0.96) and pub["status"] == "conditional"
    # the proven box contains the paper's, but the M_i are taken over each node's proven ellipse inside it,
    # which misses the corner where every term of g_i peaks: eps is below the paper box's (measured 422 < 621)
    assert box["p_M"] > 2.6 and box["v_M"] > 0.96 and d["epsilon"] < pub["epsilon"]
    md = (tmp_path / "quad.md").read_text()
    assert "proven ellipse inside it" in md and "its proven ellipse within its own proven box" in md
    assert "The box of states" in md and "every initial condition in the proven forward-invariant set" in md
    assert "On the paper's box" in md and f"{pub['epsilon']:.5g}" in md


FORCED_HKB = dict(coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.15), entrainment=Entrainment(amplitude=0.3, frequency=0.5))


def test_auto_falls_back_to_the_simulation_and_says_why() -> None:
    net = load_network("paper-6").replace(**FORCED_HKB)  # the energy method does not take the entrainment
    st = quad_study(net, T=20.0, scan_points=0, region_points=0)
    assert st.box is not None and st.box.source == "estimated" and st.box.proof is None
    assert st.result.status in ("estimate", "none") and not st.result.certified
    assert st.box.proof_failed and "node-wise small gain" in st.box.proof_failed
    assert "entrainment" in st.box.proof_failed
    assert "no proven box" in st.result.box_detail
    d = st.to_dict()
    assert d["bounds_source"] == "estimated" and d["box"]["proof_failed"] == st.box.proof_failed


@pytest.mark.slow  # an arb proof of a box: 30-45 s
def test_auto_gives_way_to_the_run_box_when_the_proven_box_is_too_loose(monkeypatch) -> None:
    """A proven box on which QUAD fails (here a stand-in, 30x the run's) gives way to the run's
    box when that one certifies: an estimate, saying why."""
    from hkbproof.quad import study as validate
    from hkbproof.simulation.integrate import simulate

    real = validate.choose_box
    loose = boxes.BoxChoice(box=Box(x1_max=60.0, x2_max=20.0), source="proven", detail="a stand-in proof")
    monkeypatch.setattr(validate, "choose_box",
                        lambda net, mode, run: loose if mode == "auto" else real(net, mode, run))
    net = load_network("paper-5").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=2.0))
    traj = simulate(net, T=30.0)
    assert validate.certify_quad(net, box=loose).status == "none"
    st = validate.quad_study(net, bounds="auto", run=traj, extras=False, scan_points=0)
    choice, res = st.box, st.result
    assert choice.source == "estimated" and res.status == "estimate"
    assert "not certified on the proven box (60, 20)" in str(choice.proof_failed)
    choice = validate.quad_study(net, bounds="proven", run=traj, extras=False, scan_points=0).box  # no fallback
    assert choice is loose or choice.source == "proven"


def test_auto_skips_the_proof_on_large_networks(monkeypatch) -> None:
    monkeypatch.setattr(boxes, "AUTO_PROVE_MAX_NODES", 3)
    st = quad_study(load_network("paper-5"), scale=1.45, T=10.0, scan_points=0)
    assert st.box is not None and st.box.source == "estimated" and "not attempted for N = 5" in st.box.proof_failed


def test_proven_bounds_are_refused_beyond_the_node_limit(monkeypatch) -> None:
    from hkbproof.bounds import prove
    from hkbproof.errors import InputError
    from hkbproof.model.couplings import HKBCoupling

    monkeypatch.setattr(prove, "PROVE_MAX_NODES", 4)
    hkb = load_network("paper-5").replace(coupling=HKBCoupling(a=-1.0, b=-1.0, c=1.0))
    with pytest.raises(InputError, match="attempted up to 4 nodes, this network has 5"):
        boxes.choose_box(hkb, "proven", None)


def test_a_graph_too_large_for_the_proof_is_refused_at_once() -> None:
    """`bounds` on 10^4 nodes (the issue: 15 minutes of CPU without an answer) returns at once.  Under
    HKB coupling no set shared by the nodes applies: the node-wise and network proofs say why they
    were not attempted, the shared sets why they do not apply.  (Full-state coupling is proven there by
    one ellipse, partial-state coupling by one parallelogram: tests/test_bounds_common.py,
    tests/test_bounds_parallelogram.py.)"""
    import time

    import numpy as np

    from hkbproof.bounds.prove import prove_bounds
    from hkbproof.model import graphs
    from hkbproof.model.couplings import HKBCoupling
    from hkbproof.model.network import Network

    n = 10_000
    rng = np.random.default_rng(0)
    net = Network(adjacency=graphs.random_sparse_graph(n, 10, seed=0), alpha=np.full(n, 0.46), beta=np.full(n, 1.16),
                  gamma=rng.uniform(0.4, 0.7, n), omega=rng.uniform(0.4, 0.6, n), x0=rng.uniform(-1, 1, (n, 2)),
                  coupling=HKBCoupling(a=-1.0, b=-1.0, c=0.1))
    start = time.process_time()
    proof = prove_bounds(net)
    assert time.process_time() - start < 30  # seconds, not the node-by-node hour
    assert not proof.proven and proof.strip is not None  # the velocities alone: the strip
    assert "not attempted for N = 10000 > 2000 nodes" in proof.reason and "full-state coupling" in proof.reason
    assert [m for m, _ in proof.attempts] == ["node-wise small gain", "network function with node sets",
                                              "one ellipse for every node (diffusive full-state coupling)",
                                              "one parallelogram for every node (partial-state coupling)"]


def test_proven_bounds_that_cannot_be_proven_exit_1_with_one_line(run_cli) -> None:
    res = run_cli("quad", "paper-6", "--coupling", "hkb", "--entrain-amplitude", "0.3", "--entrain-frequency", "0.5",
                  "--bounds", "proven", "--T", "10", "--scan-points", "0")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    lines = res.messages
    assert len(lines) == 1 and "no trajectory bounds could be proven" in lines[0] and "--bounds" in lines[0]


@pytest.mark.slow  # an arb proof of a box: 30-45 s
def test_contraction_takes_the_proven_box_of_the_network_at_c() -> None:
    net = load_network("paper-6")
    res = analyse_contraction(network=net, c=0.5, zmax="proven", T=30.0)
    assert res.box_choice is not None and res.box_choice.x0_inside
    proof = res.box_choice.proof
    assert res.box_source == "proven" and proof is not None and proof.box is not None
    assert proof.coupling == FullState(c=0.5)  # proven for the network at c, not at its preset c = 0.15
    assert (res.box.x1_max, res.box.x2_max) == pytest.approx(proof.box.pair)
    assert all(h.source == "proven" for h in res.hypotheses)
    assert res.simulation is not None and res.simulation.inside_box
    d = res.to_dict()["box"]
    assert d["source"] == "proven" and d["z1_max"] == res.box.x1_max and d["simulated"]["p_M"] <= d["z1_max"]


def test_contraction_proven_box_needs_a_network() -> None:
    from hkbproof.errors import InputError

    with pytest.raises(InputError, match="zmax"):
        analyse_contraction(N=6, zmax="proven")
