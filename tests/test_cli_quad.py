"""`hkbproof quad` as installed: JSON contract, status, Markdown (the LaTeX is compiled in
test_latex.py), invalid input, the --split file, --require-certificate."""

from __future__ import annotations

import json

import pytest

from conftest import assert_one_line_error

FAST = ("--T", "10", "--scan-points", "0")


def test_json_contract(run_cli) -> None:
    res = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96", "--format", "json", *FAST)
    assert res.returncode == 0, res.stderr
    d = res.json()
    for key in ("lambda2", "lambdaN", "c_bar", "certified_range", "coupling", "Gamma", "P", "W", "S", "box", "M_bar",
                "c", "epsilon", "epsilon_paper", "status", "certified", "verified", "hypotheses", "simulation"):
        assert key in d, key
    assert round(d["lambda2"], 4) == 0.4112
    assert abs(d["c_bar"] - 0.58 / 0.41124) < 1e-4 and d["certified_range"][1] is None
    box = d["box"]
    assert {k: box[k] for k in ("p_M", "v_M", "source", "detail")} == {
        "p_M": 2.6, "v_M": 0.96, "source": "given", "detail": "given by the user"}
    assert box["proof_failed"] is None and box["method"] is None  # nothing was proven: the box was given
    sim = box["simulated"]  # the run's own sup, shown beside the given box; it lies inside it
    assert 1.5 < sim["p_M"] < 2.6 and 0.1 < sim["v_M"] < 0.96
    assert d["status"] == "conditional" and d["certified"] and d["verified"]
    assert d["coupling"] == {"kind": "fsc", "c": 1.45, "Gamma": [1.0, 1.0]}
    assert len(d["P"]) == 2 and len(d["P"][0]) == 2 and d["P"][0][1] == 0  # fsc: diagonal P as a 2 x 2 matrix
    assert 500 < d["epsilon"] < 1200 and d["epsilon_paper"] > d["epsilon"]
    assert d["simulation"]["c"] == 1.45 and d["simulation"]["eta_tail_max"] > 0
    assert d["tightness"] == pytest.approx(d["epsilon"] / d["simulation"]["eta_tail_max"])  # issue 30.3
    assert d["tightness"] > 100  # the certified bound sits orders of magnitude above the run's eta


def test_below_c_bar_and_simulated_bounds(run_cli, run_installed) -> None:
    res = run_cli("quad", "paper-5", "--c", "0.07", "--bounds", "simulated", "--format", "json", *FAST)
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["epsilon"] is None and not d["certified"] and d["status"] == "none"
    assert "certified scales" in d["reason"] and d["box"]["source"] == "estimated"
    req = run_installed("quad", "paper-5", "--c", "0.07", "--bounds", "simulated", "--require-certificate", *FAST)
    assert req.returncode == 1 and "no certificate (status none)" in req.stderr
    # above c-bar on a simulated box: an estimate, and --require-certificate still exits 1
    est = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "simulated", "--format", "json", *FAST).json()
    assert est["status"] == "estimate" and not est["certified"] and est["epsilon"] is not None
    req = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "simulated", "--require-certificate", *FAST)
    assert req.returncode == 1 and "no certificate (status estimate)" in req.stderr


def test_given_box_that_the_run_leaves(run_cli) -> None:
    d = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "1,1", "--format", "json", *FAST).json()
    assert d["status"] == "none" and not d["certified"]
    assert "node 1 left the box at t = 0 s" in d["reason"]


def test_markdown_and_figures(run_cli, tmp_path) -> None:
    res = run_cli("quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96", "--T", "10", "--scan-points", "3",
                  "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    md = res.stdout
    for text in ("**Status: conditional**", "0.4112", "1.4211", "1.41037", "synchronization is achieved",
                 "interval re-check", "hypothesis 4", "*Proof.*", "eq. (38) [QUADthErrBound]", "quad_validation.png"):
        assert text in md, text
    assert (tmp_path / "quad_validation.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "quad.json").read_text())["certified"]


def test_disconnected_graph(run_cli, tmp_path) -> None:
    node = {"alpha": 0.4, "beta": 1.0, "gamma": 0.58, "omega": 0.3, "x0": [0.1, 0.0]}
    adj = [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]
    path = tmp_path / "two.json"
    path.write_text(json.dumps({"adjacency": adj, "nodes": [node] * 4, "graph": {"coupling": {"kind": "fsc",
                                                                                            "c": 1.0}}}))
    res = run_cli("quad", str(path), "--bounds", "2,1", "--format", "json", *FAST)
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert not d["certified"] and d["status"] == "none"
    assert d["reason"] == "no certificate: the graph is disconnected (λ2 = 0)"
    md = run_cli("quad", str(path), "--bounds", "2,1", *FAST).stdout
    assert "No split certifies anything here: no certificate: the graph is disconnected" in md
    assert "is certified at the price" not in md and "the certificate is conditional on them" not in md


def test_invalid_inputs_exit_2(run_cli, tmp_path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"adjacency": [[0, -1], [-1, 0]], "nodes": [{}] * 2}))
    assert_one_line_error(run_cli("quad", str(bad)), "bad.json")
    assert_one_line_error(run_cli("quad", "nope.json"), "nope.json")
    assert_one_line_error(run_cli("quad", "paper-5", "--bounds", "2.6"), "--bounds")
    assert_one_line_error(run_cli("quad", "paper-5", "--bounds", "0,0"), "--bounds", "must be positive")
    assert_one_line_error(run_cli("quad", "paper-5", "--bounds", "1e200,1e200"), "--bounds", "exceeds")
    assert_one_line_error(run_cli("quad", "paper-5", "--c", "1e300"), "--c", "exceeds")
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"A": [[0, 1]]}))
    assert_one_line_error(run_cli("quad", "paper-5", "--split", str(split), *FAST), "split.json")


def test_split_file(run_cli, tmp_path) -> None:
    split = tmp_path / "zero.json"
    split.write_text(json.dumps({"A": [[0, 0], [0, 0]], "label": "all bounded"}))
    res = run_cli("quad", "paper-5", "--split", str(split), "--c", "1.45", "--bounds", "2.6,0.96",
                  "--format", "json", *FAST)
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["split"]["label"] == "all bounded" and d["c_bar"] < 1e-5 and d["certified"]
    assert d["epsilon"] < 100  # far smaller than with the paper's split (about 741)


def test_large_node_link_graph_is_read_sparse_and_not_simulated(run_cli, tmp_path) -> None:
    """A node-link graph above graphs.SPARSE_MIN_NODES is read into a sparse matrix (a dense
    one of 10^5 nodes would need 75 GB; the reader built it and died with a traceback), and
    `quad` above validate.SIMULATED_MAX_NODES runs no simulation: without a box it says so in
    one line, with a box it answers (an estimate: the spectrum is not interval-verified) and
    its report says that no run checked the box."""
    import numpy as np

    from hkbproof.model import graphs
    from hkbproof.quad.study import SIMULATED_MAX_NODES

    n = SIMULATED_MAX_NODES + 500
    rng = np.random.default_rng(2)
    adj = graphs.random_sparse_graph(n, 6, seed=1).tocoo()
    nodes = [{"id": f"p{i}", "alpha": 0.46, "beta": 1.16, "gamma": float(g), "omega": 0.5, "x0": [0.1, 0.0]}
             for i, g in enumerate(rng.uniform(0.4, 0.7, n))]
    edges = [{"source": f"p{i}", "target": f"p{j}"} for i, j in zip(adj.row, adj.col, strict=True) if i < j]
    path = tmp_path / "large.json"
    doc = {"directed": False, "multigraph": False, "graph": {"coupling": {"kind": "fsc", "c": 5.0}}}
    path.write_text(json.dumps({**doc, "nodes": nodes, "edges": edges}))
    from hkbproof import io

    assert graphs.is_sparse(io.network_from_dict(json.loads(path.read_text())).adjacency)
    res = run_cli("quad", str(path), "--scan-points", "0")
    assert_one_line_error(res, "not simulated")
    assert "--bounds P,V" in res.stderr
    res = run_cli("quad", str(path), "--bounds", "2,1", "--scan-points", "0", "--format", "json",
                  "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    d = res.json()
    # the spectrum is proven by verified inertia (a sparse LDLᵀ), so with a given box QUAD is conditional
    assert d["N"] == n and d["status"] == "conditional" and d["simulation"] is None and d["epsilon"] is not None
    assert d["spectrum"]["verified"] and "verified inertia" in d["spectrum"]["method"]
    md = (tmp_path / "out" / "quad.md").read_text()  # the same run's report
    assert "are not simulated by this command" in md and f"over the {n} nodes" in md


def _uncoupled_graph(path) -> None:
    """A 7-node weighted graph whose file names no coupling (so the network is uncoupled)."""
    adj = [[0, 1.2, 0, 0.5, 0, 0.9, 0], [1.2, 0, 0.4, 0.6, 0.8, 0, 0], [0, 0.4, 0, 1.1, 0, 0.5, 0],
           [0.5, 0.6, 1.1, 0, 0.3, 0, 1.4], [0, 0.8, 0, 0.3, 0, 0.7, 0.6], [0.9, 0, 0.5, 0, 0.7, 0, 0.4],
           [0, 0, 0, 1.4, 0.6, 0.4, 0]]
    nodes = [{"alpha": 0.2 + 0.08 * k, "beta": 0.4 + 0.2 * k, "gamma": 0.58, "omega": 0.25 + 0.07 * k,
              "x0": [1.2 - 0.35 * k, 0.1 * (-1) ** k]} for k in range(7)]
    path.write_text(json.dumps({"adjacency": adj, "nodes": nodes}))


def test_a_graph_without_coupling_answers_how_strong_the_coupling_must_be(run_cli, tmp_path) -> None:
    """Issue 29: the design card's headline command on a file that names no coupling gives c-bar
    with its proof (fsc, the corollary), the certificate at a stated strength above it, and the
    psc and hkb rays with their statuses."""
    path = tmp_path / "G.json"
    _uncoupled_graph(path)
    d = run_cli("quad", str(path), "--bounds", "4,2", "--format", "json", *FAST).json()
    assert d["coupling"]["kind"] == "fsc" and d["c_bar"] is not None and d["c_bar"] > 0
    assert d["c"] > d["c_bar"] and d["status"] == "conditional" and d["epsilon"] is not None
    assert "names no coupling" in d["threshold_question"] and f"c = {d['c']:g}" in d["threshold_question"]
    others = {o["coupling"]["kind"]: o for o in d["other_couplings"]}
    assert set(others) == {"psc", "hkb"}
    for o in others.values():
        assert o["status"] in ("proven", "conditional", "estimate", "none") and o["box"]["source"] == "given"
        assert isinstance(o["certified_ranges"], list) and o["ranges"]
    md = run_cli("quad", str(path), "--bounds", "4,2", *FAST).stdout
    assert "## How strong must the coupling be?" in md and "| psc along c1 : 1, c2 : 1 |" in md
    # --c alone on such a file means fsc at that strength, and says so
    at = run_cli("quad", str(path), "--c", "2.5", "--bounds", "4,2", "--format", "json", *FAST).json()
    assert at["coupling"] == {"kind": "fsc", "c": 2.5, "Gamma": [1.0, 1.0]} and at["threshold_question"] is None
    assert any("--c 2.5 taken as FSC" in n for n in at["notes"]) and at["c_bar"] == pytest.approx(d["c_bar"])


def test_the_extras_are_asked_for_not_the_default(run_cli) -> None:
    """`quad` does the asked work (the certificate, its re-check, the run); the comparisons of
    the reproduce report (other splits, epsilon along the ray) only with --extras."""
    args = ("quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96", "--format", "json", *FAST)
    plain, extra = run_cli(*args).json(), run_cli(*args, "--extras").json()
    assert len(plain["splits"]) <= 1 < len(extra["splits"])
    assert plain["c_bar"] == extra["c_bar"] and plain["status"] == extra["status"] == "conditional"
