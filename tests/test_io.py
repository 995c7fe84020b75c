"""graph.json (node-link and adjacency forms), presets and movement CSV files."""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from hkbproof import FullState, InputError, load_network
from hkbproof.data.recordings import read_recording
from hkbproof.io import network_from_dict
from hkbproof.model.graphs import lambda2

NODE = {"alpha": 0.4, "beta": 1.0, "gamma": 0.6, "omega": 0.5, "x0": [0.1, 0.0]}


def test_presets_match_the_paper_tables():
    six = load_network("paper-6")
    assert six.N == 6 and np.all(six.adjacency == 1 - np.eye(6))
    np.testing.assert_allclose(six.omega, [0.31, 0.52, 0.37, 0.41, 0.85, 0.62])
    np.testing.assert_allclose(six.gamma, [0.58, 1.84, 0.62, 1.86, 1.40, 0.56])
    np.testing.assert_allclose(six.x0[4], [1.5, 0.1])
    five = load_network("paper-5")
    assert five.N == 5 and np.all(five.gamma == 0.58)
    np.testing.assert_allclose(five.omega, [0.16, 0.26, 0.18, 0.21, 0.27])
    assert lambda2(five.adjacency) == pytest.approx(0.41124, abs=1e-5)


def test_preset_matches_shared_reference():
    ref = Path(__file__).parents[2] / "shared" / "reference" / "graph5.json"
    if not ref.exists():
        pytest.skip("shared/reference is not beside the repository")
    np.testing.assert_allclose(load_network("paper-5").adjacency, json.loads(ref.read_text())["adjacency"])


def test_networkx_node_link_round_trip(tmp_path):
    g = nx.cycle_graph(4)
    for i in g.nodes:
        g.nodes[i].update(NODE)
    nx.set_edge_attributes(g, 0.5, "weight")
    g.graph["coupling"] = {"kind": "fsc", "c": 1.45}
    data = nx.node_link_data(g, edges="edges")
    path = tmp_path / "g.json"
    path.write_text(json.dumps(data))
    net = load_network(path)
    assert net.N == 4 and net.coupling == FullState(c=1.45)
    assert net.adjacency[0, 1] == 0.5 and net.adjacency[0, 2] == 0.0
    again = network_from_dict(net.to_dict())
    np.testing.assert_allclose(again.adjacency, net.adjacency)
    np.testing.assert_allclose(again.x0, net.x0)


def test_links_key_is_accepted():
    data = {"nodes": [{"id": "a", **NODE}, {"id": "b", **NODE}], "links": [{"source": "a", "target": "b"}]}
    assert network_from_dict(data).adjacency[0, 1] == 1.0


def _two_nodes(**node_changes):
    node = {**NODE, **node_changes}
    return {"nodes": [{"id": 0, **node}, {"id": 1, **NODE}], "edges": [{"source": 0, "target": 1}]}


@pytest.mark.parametrize(("data", "fragment"), [
    ({**_two_nodes(), "directed": True}, "directed graphs are not supported"),
    (_two_nodes(alpha=None), "node 0: alpha: expected a number"),
    ({"nodes": [{"id": 0, "beta": 1, "gamma": 1, "omega": 1, "x0": [0, 0]}, {"id": 1, **NODE}],
      "edges": [{"source": 0, "target": 1}]}, "node 0: missing parameter 'alpha'"),
    (_two_nodes(x0=[1.0]), "node 0: x0 must be [position, velocity]"),
    ({"nodes": [{"id": 0, **NODE}, {"id": 1, **NODE}], "edges": [{"source": 0, "target": 0}]}, "self-loop"),
    ({"nodes": [{"id": 0, **NODE}, {"id": 1, **NODE}], "edges": [{"source": 0, "target": 1, "weight": -2}]},
     "weight: must be positive"),
    ({"nodes": [{"id": 0, **NODE}, {"id": 1, **NODE}, {"id": 2, **NODE}], "edges": [{"source": 0, "target": 1}]},
     "node 2: isolated"),
    ({**_two_nodes(), "graph": {"coupling": {"kind": "spring"}}}, "unknown coupling 'spring'"),
    ({"adjacency": [[0, 1], [0.5, 0]], "nodes": [NODE, NODE]}, "undirected"),
    ({"adjacency": [[0, 1], [1, 0]], "nodes": [NODE]}, "'nodes' must list 2 nodes"),
    ({"nodes": [{"id": 0, **NODE}], "edges": [{"source": 0, "target": 9}]}, "unknown node 9"),
])
def test_invalid_graphs_are_named(data, fragment):
    with pytest.raises(InputError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        network_from_dict(data)


def test_malformed_json_and_missing_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"nodes": [1, 2,')
    with pytest.raises(InputError, match="malformed JSON at line 1"):
        load_network(bad)
    with pytest.raises(InputError, match="no such file or preset"):
        load_network(tmp_path / "absent.json")


def test_movement_csv(tmp_path):
    t = np.arange(0, 10, 0.1)
    rows = ["time,p1,p2"] + [f"{a:.1f},{np.sin(a):.6f},{np.cos(a):.6f}" for a in t]
    path = tmp_path / "m.csv"
    path.write_text("\n".join(rows))
    rec = read_recording(path)
    assert rec.names == ("p1", "p2") and rec.positions.shape == (100, 2)
    path.write_text("\n".join([*rows[:5], "0.5,abc,1", *rows[6:]]))
    with pytest.raises(InputError, match="line 6, column 'p1': 'abc' is not a number"):
        read_recording(path)


def test_written_files_respect_the_umask(tmp_path):
    """Issue 10, item 8: mkstemp's 0600 is not what `open` would give."""
    import os
    import stat

    from hkbproof.io import write_atomic

    old = os.umask(0o022)
    try:
        write_atomic(tmp_path / "a.md", "text")
        os.umask(0o077)
        write_atomic(tmp_path / "b.md", b"bytes")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.md").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.md").stat().st_mode) == 0o600
    assert not list(tmp_path.glob(".*.tmp"))
