"""Reading networks (graph.json, presets) and movement data (CSV), with named errors.

graph.json is networkx node-link data (edges under "edges" or "links"), undirected, with node
attributes alpha, beta, gamma, omega and x0 = [position, velocity]; graph attributes may
carry defaults for `coupling`, `entrainment` and `T`.  The plain form
{"adjacency": [[...]], "nodes": [{...}], "graph": {...}} is accepted too.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .model import PARAMETER_NAMES, Entrainment, Network, coupling_from_dict

PRESETS = ("paper-6", "paper-5")


def finite_number(value: Any, where: str) -> float:
    """A JSON value that must be a finite number (not a bool); InputError naming `where`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _node_params(nodes: list[Any], where: str) -> dict[str, np.ndarray]:
    cols: dict[str, list[float]] = {p: [] for p in (*PARAMETER_NAMES, "x0")}
    x0: list[list[float]] = []
    for k, node in enumerate(nodes):
        label = f"{where} node {node.get('id', k) if isinstance(node, dict) else k}"
        if not isinstance(node, dict):
            raise InputError(f"{label}: expected an object with alpha, beta, gamma, omega, x0")
        for p in PARAMETER_NAMES:
            if p not in node:
                raise InputError(f"{label}: missing parameter {p!r}")
            cols[p].append(finite_number(node[p], f"{label}: {p}"))
        if "x0" not in node:
            raise InputError(f"{label}: missing initial state 'x0' ([position, velocity])")
        v = node["x0"]
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise InputError(f"{label}: x0 must be [position, velocity], got {v!r}")
        x0.append([finite_number(v[0], f"{label}: x0[0]"), finite_number(v[1], f"{label}: x0[1]")])
    out = {p: np.array(cols[p]) for p in PARAMETER_NAMES}
    out["x0"] = np.array(x0)
    return out


def _adjacency_from_node_link(data: dict[str, Any], where: str) -> tuple[np.ndarray, list[Any]]:
    if data.get("directed", False):
        raise InputError(f"{where}: directed graphs are not supported (\"directed\": true)")
    if data.get("multigraph", False):
        raise InputError(f"{where}: multigraphs are not supported")
    nodes = data.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise InputError(f"{where}: 'nodes' must be a non-empty list")
    ids = [n.get("id", k) if isinstance(n, dict) else k for k, n in enumerate(nodes)]
    index = {nid: k for k, nid in enumerate(ids)}
    if len(index) != len(ids):
        raise InputError(f"{where}: duplicate node ids")
    edges = data.get("edges", data.get("links"))
    if not isinstance(edges, list):
        raise InputError(f"{where}: expected an 'edges' (or 'links') list")
    a = np.zeros((len(ids), len(ids)))
    for e in edges:
        if not isinstance(e, dict) or "source" not in e or "target" not in e:
            raise InputError(f"{where}: every edge needs 'source' and 'target', got {e!r}")
        s, t = e["source"], e["target"]
        for end in (s, t):
            if end not in index:
                raise InputError(f"{where}: edge {s!r}-{t!r} names unknown node {end!r}")
        w = finite_number(e.get("weight", 1.0), f"{where}: edge {s!r}-{t!r} weight")
        if w <= 0:
            raise InputError(f"{where}: edge {s!r}-{t!r} weight must be positive, got {w}")
        i, j = index[s], index[t]
        if i == j:
            raise InputError(f"{where}: node {s!r}: self-loop")
        if a[i, j] and a[i, j] != w:
            raise InputError(f"{where}: edge {s!r}-{t!r} given twice with different weights")
        a[i, j] = a[j, i] = w
    return a, nodes


def network_from_dict(data: Any, where: str = "graph") -> Network:
    """Build and validate a Network from graph.json data (either form)."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a JSON object")
    if "adjacency" in data:
        adj = data["adjacency"]
        if not isinstance(adj, list) or not all(isinstance(r, list) for r in adj):
            raise InputError(f"{where}: 'adjacency' must be a list of rows")
        n = len(adj)
        if any(len(r) != n for r in adj):
            raise InputError(f"{where}: 'adjacency' must be square ({n} rows of {n})")
        a = np.array([[finite_number(v, f"{where}: adjacency[{i}][{j}]") for j, v in enumerate(row)]
                      for i, row in enumerate(adj)])
        nodes = data.get("nodes")
        if not isinstance(nodes, list) or len(nodes) != n:
            raise InputError(f"{where}: 'nodes' must list {n} nodes (one per adjacency row)")
    else:
        a, nodes = _adjacency_from_node_link(data, where)
    params = _node_params(nodes, where)
    graph = data.get("graph", {}) or {}
    if not isinstance(graph, dict):
        raise InputError(f"{where}: 'graph' must be an object")
    coupling = coupling_from_dict(graph["coupling"]) if "coupling" in graph else coupling_from_dict({"kind": "nc"})
    ent = graph.get("entrainment")
    entrainment = None
    if ent is not None:
        if not isinstance(ent, dict) or set(ent) != {"amplitude", "frequency"}:
            raise InputError(f"{where}: entrainment must be {{\"amplitude\": A, \"frequency\": w}}")
        entrainment = Entrainment(amplitude=finite_number(ent["amplitude"], "entrainment.amplitude"),
                                  frequency=finite_number(ent["frequency"], "entrainment.frequency"))
    name = str(data.get("name", graph.get("name", "")))
    return Network(adjacency=a, coupling=coupling, entrainment=entrainment, name=name, **params)


def graph_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """Graph-level defaults other than the coupling (e.g. T)."""
    graph = data.get("graph", {}) or {}
    return {k: v for k, v in graph.items() if k in ("T",)}


def read_network_data(source: str | Path) -> tuple[dict[str, Any], str]:
    """The raw JSON of a preset name or a path, and a label for messages."""
    src = str(source)
    if src in PRESETS:
        text = resources.files("hkbproof.presets").joinpath(f"{src}.json").read_text()
        return json.loads(text), src
    path = Path(src)
    if not path.exists():
        raise InputError(f"{src}: no such file or preset (presets: {', '.join(PRESETS)})")
    try:
        return json.loads(path.read_text()), path.name
    except json.JSONDecodeError as exc:
        raise InputError(f"{path.name}: malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{src}: cannot read ({exc.__class__.__name__})") from None


def load_network(source: str | Path) -> Network:
    """A Network from a preset name ('paper-6', 'paper-5') or a graph.json path."""
    return load_network_and_defaults(source)[0]


def load_network_and_defaults(source: str | Path) -> tuple[Network, dict[str, Any]]:
    """The Network and its graph-level defaults (see `graph_defaults`), from one read."""
    data, label = read_network_data(source)
    net = network_from_dict(data, label)
    return (net if net.name else net.replace(name=label)), graph_defaults(data)


def read_movement_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Measured movement data: a header row, a time column then one column per person.

    Returns (t (M,), positions (M, N), names).  Times must increase uniformly."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file")
    lines = [ln for ln in p.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 5:
        raise InputError(f"{p.name}: expected a header row and at least 4 data rows")
    header = [h.strip() for h in lines[0].split(",")]
    if len(header) < 3:
        raise InputError(f"{p.name}: expected a time column and at least two people, got {len(header)} column(s)")
    rows = []
    for k, ln in enumerate(lines[1:], start=2):
        cells = ln.split(",")
        if len(cells) != len(header):
            raise InputError(f"{p.name} line {k}: {len(cells)} cells, header has {len(header)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise InputError(f"{p.name} line {k}: non-numeric cell in {ln.strip()!r}") from None
    data = np.array(rows)
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise InputError(f"{p.name} line {r + 2}: column {header[c]!r} is not finite")
    t = data[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0) or np.ptp(steps) > 1e-6 * max(1.0, abs(float(steps.mean()))) + 1e-9:
        raise InputError(f"{p.name}: column {header[0]!r} must increase with a uniform step")
    return t, data[:, 1:], header[1:]
