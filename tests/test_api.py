"""The public API and the package's shape: every exported name resolves and is documented, the
import graph has no cycle (imports inside functions included), one package per capability."""

from __future__ import annotations

import ast
import importlib
import pathlib

import pytest

import hkbproof

ROOT = pathlib.Path(hkbproof.__file__).parent


def _module_name(path: pathlib.Path) -> str:
    parts = ["hkbproof", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    return "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(source: str, name: str, *, is_package: bool, modules: set[str]) -> set[str]:
    """The hkbproof modules that module `name` imports anywhere (functions too), TYPE_CHECKING
    blocks not."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_type_checking(node):
            node.body = []
    package = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in modules else base)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
    # a module's own packages are initialised before it by Python itself
    return {m for m in found & modules if m != name and not name.startswith(m + ".")}


def import_graph() -> dict[str, set[str]]:
    files = sorted(ROOT.rglob("*.py"))
    modules = {_module_name(f) for f in files}
    return {_module_name(f): _imports(f.read_text(), _module_name(f), is_package=f.name == "__init__.py",
                                      modules=modules) for f in files}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of `graph` as a path, or None (depth-first search with colours)."""
    colour = dict.fromkeys(graph, 0)
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        colour[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if colour[nxt] == 1:
                return [*stack[stack.index(nxt):], nxt]
            if colour[nxt] == 0 and (found := visit(nxt)):
                return found
        stack.pop()
        colour[node] = 2
        return None

    for node in sorted(graph):
        if colour[node] == 0 and (found := visit(node)):
            return found
    return None


def test_the_import_graph_has_no_cycle() -> None:
    graph = import_graph()
    assert "hkbproof.quad.records" in graph and graph["hkbproof.quad.theorem"] >= {"hkbproof.quad.search"}
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_imports_inside_functions_count_and_type_checking_blocks_do_not() -> None:
    modules = {"hkbproof.quad", "hkbproof.quad.records", "hkbproof.quad.search", "hkbproof.quad.splits",
               "hkbproof.model.network", "hkbproof.model"}
    source = ("from typing import TYPE_CHECKING\n"
              "from .splits import Split\n"
              "if TYPE_CHECKING:\n    from hkbproof.model.network import Box\n"
              "def f():\n    from hkbproof.quad import search\n")
    found = _imports(source, "hkbproof.quad.records", is_package=False, modules=modules)
    assert found == {"hkbproof.quad.search", "hkbproof.quad.splits"}


def test_no_flat_module_names_a_capability() -> None:
    flat = [p.stem for p in ROOT.glob("*.py")]
    assert not [m for m in flat if m.startswith(("bounds_", "quad_", "contraction_", "fit_"))]
    assert sorted(flat) == ["__init__", "conic", "errors", "io", "paper", "progress", "status"]


def test_cli_modules_import_only_the_shared_options() -> None:
    graph = import_graph()
    for module, deps in graph.items():
        if module.startswith("hkbproof.cli.") and module != "hkbproof.cli.common":
            others = {d for d in deps if d.startswith("hkbproof.cli.")} - {"hkbproof.cli.common"}
            assert not others, f"{module} imports {sorted(others)}"


def test_layers_point_down() -> None:
    """The model and the verified arithmetic import no analysis (only the leaf modules errors and
    progress); no analysis imports the CLI,
    the reports or reproduce."""
    graph = import_graph()
    bottom = ("hkbproof.model", "hkbproof.verified")
    top = ("hkbproof.cli", "hkbproof.report", "hkbproof.reproduce")
    for module, deps in graph.items():
        if module.startswith(bottom):
            leaves = {"hkbproof.errors", "hkbproof.progress"}
            assert all(d.startswith(bottom) or d in leaves for d in deps), (module, deps)
        if not module.startswith(top) and module != "hkbproof":
            assert not [d for d in deps if d.startswith(top)], (module, deps)


@pytest.mark.parametrize("name", hkbproof.__all__)
def test_every_exported_name_resolves_and_is_documented(name: str) -> None:
    obj = getattr(hkbproof, name)
    doc = getattr(obj, "__doc__", None) or ""
    own = obj.__dict__.get("__doc__") if isinstance(obj, type) else doc
    assert (own or "").strip(), f"hkbproof.{name} has no docstring of its own"
    assert name in dir(hkbproof)


def test_all_matches_the_lazy_table() -> None:
    table = hkbproof._API
    assert sorted(hkbproof.__all__) == sorted(["paper", *table])
    for name, module in table.items():
        assert getattr(importlib.import_module(module), name) is getattr(hkbproof, name)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        _ = hkbproof.nonexistent  # type: ignore[attr-defined]


def test_the_required_api_is_exported() -> None:
    required = {"load_network", "simulate", "sync_metrics", "read_recording", "analyse_contraction",
                "certify_quad", "quad_study", "prove_bounds", "trajectory_bounds", "choose_box", "Box",
                "fit_recording", "run_sweep"}
    assert required <= set(hkbproof.__all__)
