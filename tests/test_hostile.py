"""Hostile input (the review's finding 5): every document and every argument ends in exit 0,
exit 2 with one line naming the field, or exit 1 with one line for a divergence or a work
budget exceeded, within seconds.  Never a traceback, never a partial output.  The CLI runs in
process here (`cli.main`), so a traceback would fail the test as an exception."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hkbproof import cli
from hkbproof.errors import InputError
from hkbproof.io import network_from_dict, parse_json
from hkbproof.model.couplings import coupling_from_dict
from hkbproof.quad.splits import split_from_dict
from hkbproof.sweep.spec import plan_sweep

NODE = {"alpha": 0.4, "beta": 1.0, "gamma": 0.6, "omega": 0.5, "x0": [0.1, 0.0]}


def _graph(**changes: Any) -> dict[str, Any]:
    g: dict[str, Any] = {"nodes": [{"id": 1, **NODE}, {"id": 2, **NODE}], "edges": [{"source": 1, "target": 2}],
                         "graph": {"coupling": {"kind": "fsc", "c": 0.15}}}
    g.update(changes)
    return g


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = cli.main(list(argv))
    err = capsys.readouterr().err
    return code, err


def _expect_one_line(code: int, err: str, status: int, *fragments: str) -> None:
    lines = err.strip().splitlines()
    assert code == status, (code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])


GRAPH_CASES = [
    (_graph(nodes=[{"id": [1], **NODE}, {"id": 2, **NODE}]), "node ids must be integers or strings"),
    (_graph(nodes=[{"id": True, **NODE}, {"id": 2, **NODE}]), "node ids must be integers or strings"),
    (_graph(edges=[{"source": [1], "target": 2}]), "unknown node"),
    (_graph(edges=[{"source": True, "target": 2}]), "unknown node"),
    (_graph(graph={"coupling": {"kind": ["fsc"]}}), "coupling.kind: unknown coupling"),
    (_graph(graph={"coupling": {"kind": "fsc", "c": "x"}}), "coupling.c: expected a number"),
    (_graph(graph={"coupling": {"kind": "fsc", "c": 0.1, "Gamma": "ab"}}), "coupling.Gamma"),
    (_graph(graph={"coupling": {"kind": "fsc", "c": 0.1, "Gamma": [1, "x"]}}), "coupling.Gamma[1]"),
    (_graph(graph={"coupling": "fsc"}), "expected an object with a 'kind' field"),
    (_graph(graph={"T": "abc"}), "graph.T: expected a number"),
    (_graph(graph={"T": 1e12}), "graph.T"),
    (_graph(graph={"colour": 1}), "unknown graph attribute 'colour'"),
    (_graph(nodes=[{"id": 1, **NODE, "alpha": 10**400}, {"id": 2, **NODE}]), "too large for a float"),
    (_graph(nodes=[{"id": 1, **NODE, "omega": 1e200}, {"id": 2, **NODE}]), "exceeds"),
    (_graph(nodes=[{"id": 1, **NODE, "x0": [1e7, 0]}, {"id": 2, **NODE}]), "exceeds"),
    (_graph(edges=[{"source": 1, "target": 2, "weight": 1e308}]), "exceeds"),
    (_graph(edges=[{"source": 1, "target": 2, "wieght": 1}]), "unknown edge key 'wieght' (did you mean 'weight'?)"),
    (_graph(nodes=[{"id": 1, **NODE, "omgea": 1}, {"id": 2, **NODE}]), "did you mean 'omega'?"),
    (_graph(directed="yes"), "'directed' must be true or false"),
    ({"nodes": "x"}, "'nodes' must be a non-empty list"),
    ([], "expected a JSON object"),
]


@pytest.mark.parametrize(("doc", "fragment"), GRAPH_CASES)
def test_hostile_graph_files(capsys, tmp_path: Path, doc: Any, fragment: str) -> None:
    path = tmp_path / "g.json"
    path.write_text(json.dumps(doc))
    _expect_one_line(*run(capsys, "simulate", str(path), "--T", "5"), 2, fragment)


@pytest.mark.parametrize(("text", "fragment"), [
    ('{"a": 1, "a": 2}', "duplicate key 'a'"),
    ('{"nodes": [' * 100_000 + ']' * 100_000 + '}', "nested too deeply"),
    ('{"adjacency": [[0, NaN], [NaN, 0]], "nodes": []}', "NaN is not a number JSON allows"),
    ("", "malformed JSON"),
    ("\x00\x01binary", "malformed JSON"),
])
def test_hostile_json_text(capsys, tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "g.json"
    path.write_text(text)
    _expect_one_line(*run(capsys, "quad", str(path)), 2, fragment)


@pytest.mark.parametrize(("args", "fragment"), [
    (("contraction", "--params", "paper-6", "--zmax", "1e300,1"), "--zmax"),
    (("quad", "paper-5", "--bounds", "1e200,1e200"), "--bounds"),
    (("quad", "paper-5", "--c", "1e300"), "--c"),
    (("simulate", "paper-6", "--T", "1e12"), "--T"),
    (("simulate", "paper-6", "--T", "1e6", "--dt", "0.0001"), "GB"),
    (("simulate", "paper-6", "--c", "-1"), "--c"),
    (("simulate", "paper-6", "--coupling", "psc", "--c", "1"), "not a parameter of coupling 'psc'"),
])
def test_hostile_arguments(capsys, args: tuple[str, ...], fragment: str) -> None:
    try:
        code, err = run(capsys, *args)
    except SystemExit as exc:  # argparse errors exit from inside parse_args
        code, err = int(exc.code or 0), capsys.readouterr().err
    _expect_one_line(code, err, 2, fragment)


def test_out_that_cannot_be_written(capsys, tmp_path: Path) -> None:
    afile = tmp_path / "file"
    afile.write_text("mine")
    cases = ((afile, "is not a folder"), (afile / "below", "is a file"), (Path("/proc/hk"), "not writable"))
    for out, fragment in cases:
        t0 = time.monotonic()
        _expect_one_line(*run(capsys, "quad", "paper-5", "--out", str(out)), 2, "--out", fragment)
        assert time.monotonic() - t0 < 10  # refused before the work, not after it
    assert afile.read_text() == "mine"


@pytest.mark.parametrize(("changes", "fragment"), [
    ({"sweep": {"c": {"start": 0, "stop": 1, "num": 10**6}, "A_zeta": {"start": 0, "stop": 1, "num": 10**6}}},
     "cells exceed the limit"),
    ({"sweep": {"c": {"start": 0, "stop": 1, "num": 10**12}}}, "'num' must be an integer from 1"),
    ({"T": 1e12}, "spec.T"),
    ({"T": 1e6, "sweep": {"c": {"start": 0, "stop": 1, "num": 10**6}}}, "work limit"),
    ({"sweep": {"graph_seed": [1, 2]}, "random_graph": {"p": 2, "w_max": 1}}, "at most 1"),
    ({"sweep": {"graph_seed": [1, 2]}, "random_graph": {"p": 0.5, "w_max": -1}}, "must be positive"),
    ({"x0_range": [-1, 2]}, "x0_range[0]"),
    ({"name": ["x"]}, "spec.name"),
])
def test_hostile_sweep_specs(capsys, tmp_path: Path, changes: dict[str, Any], fragment: str) -> None:
    spec = {"network": "paper-6", "coupling": {"kind": "fsc", "c": 0.15}, "sweep": {"c": [0.1]}, "T": 10.0}
    spec.update(changes)
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    t0 = time.monotonic()
    _expect_one_line(*run(capsys, "sweep", str(path), "--out", str(tmp_path / "o")), 2, fragment)
    assert time.monotonic() - t0 < 10 and not (tmp_path / "o" / "sweep.npz").exists()


@pytest.mark.slow  # each waits out the integration's work budget (about 20 s)
@pytest.mark.parametrize("node", [{**NODE, "alpha": 1e6, "x0": [1.0, 1.0]}, {**NODE, "omega": 1e3, "x0": [1.0, 1.0]}])
def test_stiff_extreme_inputs_stop_within_seconds(capsys, tmp_path: Path, node: dict[str, Any]) -> None:
    path = tmp_path / "stiff.json"
    path.write_text(json.dumps(_graph(nodes=[{"id": 1, **node}, {"id": 2, **NODE}])))
    t0 = time.monotonic()
    code, err = run(capsys, "simulate", str(path), "--T", "200")
    assert time.monotonic() - t0 < 60
    _expect_one_line(code, err, 1, "work budget")


@pytest.mark.slow  # waits out the integration's work budget (about 20 s)
def test_strong_coupling_of_a_million_stops_within_seconds(capsys) -> None:
    t0 = time.monotonic()
    code, err = run(capsys, "simulate", "paper-6", "--c", "1e6", "--T", "200")
    assert time.monotonic() - t0 < 60
    _expect_one_line(code, err, 1, "work budget")


# ---------------------------------------------------------------- fuzzing the readers

KEYS = ["nodes", "edges", "links", "graph", "adjacency", "id", "source", "target", "weight", "alpha", "beta",
        "gamma", "omega", "x0", "coupling", "kind", "c", "c1", "c2", "a", "b", "Gamma", "T", "entrainment",
        "amplitude", "frequency", "directed", "multigraph", "name", "A", "label", "sweep", "network", "metrics"]
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
                    st.sampled_from(["fsc", "psc", "hkb", "nc", "paper-6", "x", ""]))
documents = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(KEYS), inner, max_size=6)), max_leaves=30)


def _reads_or_input_error(read: Any, doc: Any) -> None:
    try:
        read(doc)
    except InputError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_fuzzed_documents_are_read_or_refused_in_one_line(doc: Any) -> None:
    for read in (network_from_dict, coupling_from_dict, split_from_dict):
        _reads_or_input_error(read, doc)
    if isinstance(doc, dict):
        _reads_or_input_error(plan_sweep, doc)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_fuzzed_json_text_is_parsed_or_refused(text: str) -> None:
    _reads_or_input_error(lambda t: parse_json(t, "doc"), text)


@pytest.mark.slow  # the proof attempts and the run's work budget: about a minute
@pytest.mark.parametrize("coupling", ["fsc", "hkb"])
def test_bounds_on_an_extreme_network_ends_and_says_why(capsys, tmp_path: Path, coupling: str) -> None:
    """Issue 28.8: `bounds` on alpha = 1e6 ran past 200 s (its run from x0 had no work budget)
    and leaked cvxpy's warning; now the proof says why it fails, the run is reported as not made,
    and nothing but the result is printed (with --quiet: no progress lines either)."""
    path = tmp_path / "stiff.json"
    path.write_text(json.dumps(_graph(nodes=[{"id": 1, **NODE, "alpha": 1e6, "x0": [1.0, 1.0]}, {"id": 2, **NODE}])))
    t0 = time.monotonic()
    code = cli.main(["bounds", str(path), "--coupling", coupling, "--format", "json", "--quiet"])
    out = capsys.readouterr()
    assert time.monotonic() - t0 < 180 and code == 0 and out.err == ""  # --quiet: no progress, and no warning leaks
    d = json.loads(out.out)
    assert d["proven"] is False and d["attempts"] and "not made" in d["simulation_diverged"]
