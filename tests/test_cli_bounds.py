"""`hkbproof bounds` as installed: the JSON contract, the Markdown and LaTeX reports with the
figures (the LaTeX is compiled in test_latex.py), a network that cannot be bounded, bad input."""

from __future__ import annotations

import json
from importlib.resources import files

import numpy as np
import pytest

from conftest import assert_one_line_error


def test_paper6_json_markdown_tex_and_figures(run_cli, tmp_path) -> None:
    res = run_cli("bounds", "paper-6", "--T", "60", "--format", "json", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["proven"] is True and d["status"] == "proven" and d["reason"] is None
    assert d["method"] == "node-wise small gain"
    assert d["coupling"] == {"kind": "fsc", "c": 0.15, "Gamma": [1.0, 1.0]}
    assert len(d["nodes"]) == 6 and [n["id"] for n in d["nodes"]] == [1, 2, 3, 4, 5, 6]
    for node in d["nodes"]:
        assert {"id", "W", "level", "p_max", "v_max", "input_bound"} <= set(node) and "x1" in node["W"]
    box, sim = d["box"], d["simulated"]
    assert box["p_M"] == max(n["p_max"] for n in d["nodes"]) and box["v_M"] == max(n["v_max"] for n in d["nodes"])
    assert sim["p_M"] <= box["p_M"] <= 2 * sim["p_M"] and sim["v_M"] <= box["v_M"] <= 2 * sim["v_M"]
    assert d["run_stayed_inside"] is True and d["network_set"] is None
    md = (tmp_path / "bounds.md").read_text()
    for text in ("Status: **proven", "first exit", "bounds_node_4.png", "node-wise small gain", "eq. (5) [gsldc]"):
        assert text in md, text
    assert (tmp_path / "bounds_node_1.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "bounds.json").read_text())["proven"] is True
    tex = (tmp_path / "bounds.tex").read_text()
    assert tex.lstrip().startswith(r"\documentclass") and "proven" in tex  # compiled in test_latex.py


@pytest.mark.slow  # every method tried to its end: 17 s
def test_unbounded_network_is_not_proven_and_exits_0(run_cli, tmp_path) -> None:
    net = json.loads(json.dumps({"adjacency": np.ones((3, 3)) - np.eye(3)}, default=lambda a: a.tolist()))
    node = {"alpha": 0.46, "beta": 1.16, "gamma": 0.58, "omega": 0.31, "x0": [0.5, 0.1]}
    net["nodes"] = [node, {**node, "alpha": 0.0, "beta": 0.0, "gamma": 1.0, "x0": [0.1, 0.0]}, node]
    net["graph"] = {"coupling": {"kind": "fsc", "c": 0.01}}
    path = tmp_path / "unstable.json"
    path.write_text(json.dumps(net))
    res = run_cli("bounds", str(path), "--T", "60", "--format", "json", "--out", str(tmp_path / "report"))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["proven"] is False and d["status"] == "none" and d["box"] is None and d["method"] == "none"
    assert "node 2" in d["reason"] and "network function" in d["reason"]
    assert d["simulated"] is None and "left |x|" in d["simulation_diverged"]
    md = (tmp_path / "report" / "bounds.md").read_text()
    assert "Status: **none" in md and "Not proven" in md and not list((tmp_path / "report").glob("*.png"))


def test_hkb_proves_positions_by_the_network_energy(run_cli, tmp_path) -> None:
    """HKB on paper-6's first four nodes (the complete graph on them; paper-6 itself is proven in
    tests/test_bounds_energy.py, in three times the time): no product of node sets works; the
    network energy (an SOS certificate) proves the positions, the velocity strip the velocities;
    the JSON carries the network set."""
    data = json.loads((files("hkbproof") / "presets" / "paper-6.json").read_text())
    data["nodes"] = [n for n in data["nodes"] if n["id"] <= 4]
    data["edges"] = [e for e in data["edges"] if e["source"] <= 4 and e["target"] <= 4]
    graph = tmp_path / "four.json"
    graph.write_text(json.dumps(data))
    res = run_cli("bounds", str(graph), "--coupling", "hkb", "--T", "60", "--format", "json",
                  "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["proven"] is True and d["reason"] is None and "sum-of-squares" in d["method"]
    strip = d["velocity_strip"]
    assert strip is not None and all(c["passed"] for c in strip["checks"]) and "first exit" in strip["theorem"]
    assert d["box"]["v_M"] == strip["v_M"] and d["simulated"]["v_M"] <= strip["v_M"] <= 1.2 * d["simulated"]["v_M"]
    assert d["simulated"]["p_M"] < d["box"]["p_M"] and all(n["W"] is None for n in d["nodes"])
    assert d["network_set"]["W"].count("x4_2") > 0 and d["network_set"]["level"] > 0
    assert d["certificate"]["margin"] > 0 and all(c["passed"] for c in d["checks"])
    md = (tmp_path / "out" / "bounds.md").read_text()
    assert "sum of squares" in md and "only dissipates" in md and "bounds_node_1.png" in md
    assert (tmp_path / "out" / "bounds_velocity_strip.png").stat().st_size > 10_000


def test_bad_input_exits_2(run_cli, tmp_path) -> None:
    assert_one_line_error(run_cli("bounds", "nope.json"), "nope.json")
    assert_one_line_error(run_cli("bounds", "paper-6", "--coupling", "psc", "--c", "0.2"), "--c")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [{"alpha": 1}] * 2}))
    assert_one_line_error(run_cli("bounds", str(bad)), "bad.json")
