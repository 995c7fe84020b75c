"""Reading networks (graph.json, presets), with named errors; the one atomic file write that
every report, figure and sweep chunk goes through (movement recordings: `data.recordings`).

graph.json is networkx node-link data (edges under "edges" or "links"), undirected, with node
attributes alpha, beta, gamma, omega and x0 = [position, velocity]; graph attributes may
carry defaults for `coupling`, `entrainment` and `T`.  The plain form
{"adjacency": [[...]], "nodes": [{...}], "graph": {...}} is accepted too (its nodes are
numbered 1..N unless they carry an "id").  Every key is checked: a typo is an error that
names the closest valid key, never a silent default.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import InputError, finite_number, unknown_key
from hkbproof.model import graphs
from hkbproof.model.couplings import coupling_from_dict
from hkbproof.model.network import PARAMETER_NAMES, Entrainment, Network, NodeId

PRESETS = ("paper-6", "paper-5")
NODE_KEYS = frozenset({"id", *PARAMETER_NAMES, "x0"})
EDGE_KEYS = frozenset({"source", "target", "weight"})
ENTRAINMENT_KEYS = ("amplitude", "frequency", "phase")
GRAPH_KEYS = frozenset({"name", "description", "coupling", "entrainment", "T"})
NODE_LINK_KEYS = frozenset({"directed", "multigraph", "graph", "nodes", "edges", "links", "name", "description"})
ADJACENCY_KEYS = frozenset({"adjacency", "nodes", "graph", "name", "description"})
MAX_T = 1e6  # longest simulated duration accepted, in s (the output grid must fit in memory)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise InputError(f"duplicate key {key!r} in a JSON object")
        out[key] = value
    return out


def _no_constants(name: str) -> None:
    raise InputError(f"{name} is not a number JSON allows")


def parse_json(text: str, label: str) -> Any:
    """JSON text -> data, strictly: duplicate keys, NaN/Infinity and absurd nesting are errors
    naming `label` (never a RecursionError or a silently dropped key)."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constants)
    except InputError as exc:
        raise InputError(f"{label}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{label}: malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise InputError(f"{label}: JSON nested too deeply") from None


def read_json(path: str | Path, what: str) -> Any:
    """Parse the JSON file at `path` (`what` names it in messages, e.g. "--split")."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise InputError(f"{what} {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} {p}: cannot read ({exc.__class__.__name__})") from None
    return parse_json(text, f"{what} {p.name}")


def check_keys(obj: dict[str, Any], allowed: frozenset[str], what: str, where: str) -> None:
    """InputError for the first key of `obj` not in `allowed` (naming the closest valid one)."""
    for key in obj:
        if key not in allowed:
            raise unknown_key(what, key, allowed, where)


def _node_id(value: Any, where: str) -> NodeId:
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise InputError(f"{where}: node ids must be integers or strings, got {str(value)[:40]!r}")
    return value


def _node_params(nodes: list[Any], ids: list[NodeId], where: str) -> dict[str, np.ndarray]:
    cols: dict[str, list[float]] = {p: [] for p in PARAMETER_NAMES}
    x0: list[list[float]] = []
    for node, nid in zip(nodes, ids, strict=True):
        label = f"{where} node {nid!r}"
        if not isinstance(node, dict):
            raise InputError(f"{label}: expected an object with alpha, beta, gamma, omega, x0")
        check_keys(node, NODE_KEYS, "node key", label)
        for p in PARAMETER_NAMES:
            if p not in node:
                raise InputError(f"{label}: missing parameter {p!r}")
            cols[p].append(finite_number(node[p], f"{label}: {p}"))
        if "x0" not in node:
            raise InputError(f"{label}: missing initial state 'x0' ([position, velocity])")
        v = node["x0"]
        if not isinstance(v, list) or len(v) != 2:
            raise InputError(f"{label}: x0 must be [position, velocity], got {str(v)[:40]}")
        x0.append([finite_number(v[0], f"{label}: x0[0]"), finite_number(v[1], f"{label}: x0[1]")])
    out = {p: np.array(cols[p]) for p in PARAMETER_NAMES}
    out["x0"] = np.array(x0)
    return out


def _nodes(data: dict[str, Any], where: str, default_ids: bool) -> tuple[list[Any], list[NodeId]]:
    nodes = data.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise InputError(f"{where}: 'nodes' must be a non-empty list")
    ids = []
    for k, node in enumerate(nodes):
        if isinstance(node, dict) and "id" in node:
            ids.append(_node_id(node["id"], f"{where} node {k + 1}"))
        elif default_ids:
            ids.append(k + 1)
        else:
            raise InputError(f"{where}: node {k + 1} has no 'id' (node-link data names every node)")
    if len(set(ids)) != len(ids) or len({(type(i), i) for i in ids}) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(f"{where}: duplicate node id {dup!r}")
    return nodes, ids


def _check_flags(data: dict[str, Any], where: str) -> None:
    """node-link's "directed" and "multigraph": both must be false here."""
    for flag in ("directed", "multigraph"):
        if not isinstance(data.get(flag, False), bool):
            raise InputError(f"{where}: '{flag}' must be true or false")
    if data.get("directed", False):
        raise InputError(f"{where}: directed graphs are not supported (\"directed\": true)")
    if data.get("multigraph", False):
        raise InputError(f"{where}: multigraphs are not supported")


def _adjacency_from_node_link(data: dict[str, Any], ids: list[NodeId], where: str) -> np.ndarray | sp.csr_array:
    """The weighted adjacency of node-link data: dense up to graphs.SPARSE_MIN_NODES nodes,
    sparse (CSR) above, so that no N x N array is ever built for a large graph."""
    if "edges" in data and "links" in data:
        raise InputError(f"{where}: give the edges under 'edges' or 'links', not both")
    edges = data.get("edges", data.get("links"))
    if not isinstance(edges, list):
        raise InputError(f"{where}: expected an 'edges' (or 'links') list")
    index = {(type(nid), nid): k for k, nid in enumerate(ids)}
    weights: dict[tuple[int, int], float] = {}
    for e in edges:
        if not isinstance(e, dict) or "source" not in e or "target" not in e:
            raise InputError(f"{where}: every edge needs 'source' and 'target', got {str(e)[:60]}")
        s, t = e["source"], e["target"]
        label = f"{where}: edge {s!r}-{t!r}"[:120]
        check_keys(e, EDGE_KEYS, "edge key", label)
        ends = []
        for end in (s, t):
            key = (type(end), end) if isinstance(end, (int, str)) and not isinstance(end, bool) else None
            if key not in index:
                raise InputError(f"{label} names unknown node {repr(end)[:40]}")
            ends.append(index[key])
        w = finite_number(e.get("weight", 1.0), f"{label} weight", positive=True)
        i, j = min(ends), max(ends)
        if i == j:
            raise InputError(f"{where}: node {s!r}: self-loop")
        if weights.setdefault((i, j), w) != w:
            raise InputError(f"{label} given twice with different weights")
    n = len(ids)
    rows = np.array([i for i, _ in weights], dtype=np.int64)
    cols = np.array([j for _, j in weights], dtype=np.int64)
    vals = np.array(list(weights.values()), dtype=float)
    a = sp.coo_array((np.r_[vals, vals], (np.r_[rows, cols], np.r_[cols, rows])), shape=(n, n)).tocsr()
    return a if n >= graphs.SPARSE_MIN_NODES else a.toarray()


def _adjacency_matrix(data: dict[str, Any], n: int, where: str) -> np.ndarray:
    adj = data["adjacency"]
    if not isinstance(adj, list) or not all(isinstance(r, list) for r in adj):
        raise InputError(f"{where}: 'adjacency' must be a list of rows")
    if len(adj) != n:
        raise InputError(f"{where}: 'nodes' must list {len(adj)} nodes (one per adjacency row), got {n}")
    if any(len(r) != n for r in adj):
        raise InputError(f"{where}: 'adjacency' must be square ({n} rows of {n})")
    return np.array([[finite_number(v, f"{where}: adjacency[{i}][{j}]", nonneg=True) for j, v in enumerate(row)]
                     for i, row in enumerate(adj)])


def _graph(data: Any, where: str) -> tuple[list[Any], list[NodeId], np.ndarray | sp.csr_array]:
    """(nodes, ids, adjacency) of graph.json data in either form, its top-level keys checked."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a JSON object")
    matrix_form = "adjacency" in data
    check_keys(data, ADJACENCY_KEYS if matrix_form else NODE_LINK_KEYS, "top-level key", where)
    if not matrix_form:
        _check_flags(data, where)
    nodes, ids = _nodes(data, where, default_ids=matrix_form)
    a = _adjacency_matrix(data, len(nodes), where) if matrix_form else _adjacency_from_node_link(data, ids, where)
    return nodes, ids, a


def network_from_dict(data: Any, where: str = "graph") -> Network:
    """Build and validate a Network from graph.json data (either form)."""
    nodes, ids, a = _graph(data, where)
    params = _node_params(nodes, ids, where)
    graph = graph_attributes(data, where)
    coupling = coupling_from_dict(graph.get("coupling", {"kind": "nc"}), f"{where}: coupling")
    ent = graph.get("entrainment")
    entrainment = None
    if ent is not None:
        if not isinstance(ent, dict) or not {"amplitude", "frequency"} <= set(ent) <= {*ENTRAINMENT_KEYS}:
            raise InputError(f"{where}: entrainment must be {{\"amplitude\": A, \"frequency\": w}} (and "
                             "optionally \"phase\": phi, in rad)")
        entrainment = Entrainment(amplitude=ent["amplitude"], frequency=ent["frequency"], phase=ent.get("phase", 0.0))
    name = data.get("name", graph.get("name", ""))
    if not isinstance(name, str):
        raise InputError(f"{where}: 'name' must be a string")
    return Network(adjacency=a, coupling=coupling, entrainment=entrainment, name=name, node_ids=tuple(ids), **params)


def graph_attributes(data: dict[str, Any], where: str) -> dict[str, Any]:
    """The graph-level attributes, checked: known keys only, and a valid duration T."""
    graph = data.get("graph", {})
    if graph is None:
        graph = {}
    if not isinstance(graph, dict):
        raise InputError(f"{where}: 'graph' must be an object")
    check_keys(graph, GRAPH_KEYS, "graph attribute", where)
    if "T" in graph:
        finite_number(graph["T"], f"{where}: graph.T", positive=True, limit=MAX_T)
    return graph


def graph_defaults(data: dict[str, Any]) -> dict[str, Any]:
    """Graph-level defaults other than the coupling (e.g. T)."""
    graph = data.get("graph") or {}
    return {k: float(v) for k, v in graph.items() if k in ("T",)}


def read_network_data(source: str | Path) -> tuple[dict[str, Any], str]:
    """The raw JSON of a preset name or a path, and a label for messages."""
    src = str(source)
    if src in PRESETS:
        text = resources.files("hkbproof.presets").joinpath(f"{src}.json").read_text()
        return parse_json(text, src), src
    path = Path(src)
    if not path.is_file():
        raise InputError(f"{src}: no such file or preset (presets: {', '.join(PRESETS)})")
    data = read_json(path, "network")
    return data, path.name


def load_network(source: str | Path) -> Network:
    """A Network from a preset name ('paper-6', 'paper-5') or a graph.json path."""
    return load_network_and_defaults(source)[0]


def load_network_and_defaults(source: str | Path) -> tuple[Network, dict[str, Any]]:
    """The Network and its graph-level defaults (see `graph_defaults`), from one read."""
    data, label = read_network_data(source)
    net = network_from_dict(data, label)
    return (net if net.name else net.replace(name=label)), graph_defaults(data)


# ---------------------------------------------------------------- writing

def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, content: str | bytes) -> None:
    """Write via a temporary file in the same folder and os.replace: readers see the old
    file or the new one, never a partial one.  The file gets the mode `open` would give it
    (0666 minus the umask), not mkstemp's 0600."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(content.encode() if isinstance(content, str) else content)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_writable_dir(path: Path, what: str = "--out") -> None:
    """Fail early (before any work) unless `path` is, or can become, a folder we can write
    into: no file in the way, no file above it, write permission where it will be created."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {p}: exists and is not a folder")
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{what} {p}: {probe} is a file, not a folder")
    if str(probe.resolve()).startswith(("/proc", "/sys")) or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{what} {p}: {probe} is not writable")
    try:
        mode = probe.stat().st_mode
    except OSError:
        raise InputError(f"{what} {p}: cannot inspect {probe}") from None
    if not stat.S_ISDIR(mode):
        raise InputError(f"{what} {p}: {probe} is not a folder")



def load_topology(source: str | Path) -> tuple[np.ndarray, list[NodeId], str]:
    """(adjacency, node ids, label) of a graph.json whose nodes may omit the HKB parameters
    (what `fit` needs: only who sees whom); checked like `network_from_dict`."""
    data, label = read_network_data(source)
    nodes, ids, a = _graph(data, label)
    for node, nid in zip(nodes, ids, strict=True):
        if isinstance(node, dict):
            check_keys(node, NODE_KEYS, "node key", f"{label} node {nid!r}")
    graphs.check_adjacency(a, ids)
    return (a.toarray() if graphs.is_sparse(a) else a), ids, label  # fit works on dense matrices
