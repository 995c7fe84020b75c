"""`hkbproof simulate` and `hkbproof metrics` as a user runs them: in process (`run_cli`), and the
installed console script end to end where the script itself is the point (`run_installed`)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_one_line_error

SHORT = ("--T", "40")


def test_simulate_json_contract(run_installed):
    res = run_installed("simulate", "paper-6", "--coupling", "fsc", "--c", "0.15", "--surrogates", "5", *SHORT,
                  "--format", "json")
    assert res.returncode == 0, res.stderr
    d = res.json()
    for key in ("rho_k", "rho_g_mean", "rho_g_std", "rho_g_chance", "rho_dyadic", "rho_E", "rho_E_k",
                "eta_tail_max", "p_M", "v_M", "coupling", "T", "dt"):
        assert key in d, key
    assert len(d["rho_k"]) == 6 and np.allclose(np.diag(d["rho_dyadic"]), 1.0)
    assert d["coupling"] == {"kind": "fsc", "c": 0.15, "Gamma": [1.0, 1.0]}
    assert d["rho_E"] is None and d["rho_g_chance"] is not None and d["T"] == 40.0


def test_simulate_with_entrainment(run_cli):
    res = run_cli("simulate", "paper-6", "--entrain-amplitude", "0.3", "--entrain-frequency", "0.5", *SHORT,
                  "--format", "json")
    d = res.json()
    assert 0 <= d["rho_E"] <= 1 and len(d["rho_E_k"]) == 6 and d["rho_g_chance"] is None


def test_simulate_markdown_and_out(run_cli, tmp_path):
    res = run_cli("simulate", "paper-5", "--coupling", "hkb", *SHORT, "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("# hkbproof simulate: paper-5")
    for name in ("simulation.md", "simulation.tex", "simulation.json", "simulation_positions.png",
                 "simulation_rho_g.pdf", "simulation_eta.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "![Positions" in (tmp_path / "simulation.md").read_text()
    assert not list(tmp_path.glob(".*.tmp"))


def test_metrics_on_movement_data(run_cli, tmp_path):
    t = np.arange(0, 60, 0.02)
    cols = [np.sin(0.9 * t + k * 0.1) for k in range(3)] + [np.sin(1.7 * t)]
    path = tmp_path / "chairs.csv"
    path.write_text("t,anna,ben,cleo,dan\n" + "\n".join(",".join(f"{v:.6f}" for v in (ti, *row))
                                                       for ti, row in zip(t, np.array(cols).T, strict=True)))
    d = run_cli("metrics", str(path), "--format", "json").json()
    assert d["names"] == ["anna", "ben", "cleo", "dan"]
    assert min(d["rho_k"][:3]) > max(d["rho_k"][3:])
    md = run_cli("metrics", str(path)).stdout
    assert "Lowest $\\rho_k$: dan" in md


@pytest.mark.parametrize(("content", "fragment"), [
    ("{not json", "malformed JSON"),
    (json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1,
                                                          "x0": [0, 0]}, {"alpha": 1}]}), "missing parameter 'beta'"),
    (json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1,
                                                          "x0": [0, 0]}] * 2, "graph": {"coupling": {"kind": "x"}}}),
     "unknown coupling 'x'"),
    (json.dumps({"directed": True, "nodes": [], "edges": []}), "directed"),
    (json.dumps({"adjacency": [[1, 1], [1, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1,
                                                          "x0": [0, 0]}] * 2}), "self-loop"),
    (json.dumps({"adjacency": [[0, -1], [-1, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1,
                                                            "x0": [0, 0]}] * 2}), "non-negative"),
    (json.dumps({"adjacency": [[0, 1, 0], [1, 0, 0], [0, 0, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1,
                                                                         "omega": 1, "x0": [0, 0]}] * 3}),
     "node 3: isolated"),
    (json.dumps({"adjacency": [[0, 1], [2, 0]], "nodes": [{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1,
                                                          "x0": [0, 0]}] * 2}), "undirected"),
    ('{"adjacency": [[0, 1], [1, 0]], "nodes": [{"alpha": NaN, "beta": 1, "gamma": 1, "omega": 1, "x0": [0, 0]},'
     '{"alpha": 1, "beta": 1, "gamma": 1, "omega": 1, "x0": [0, 0]}]}', "NaN is not a number JSON allows"),
])
def test_invalid_graph_files_exit_2_with_one_line(run_cli, tmp_path, content, fragment):
    path = tmp_path / "graph.json"
    path.write_text(content)
    assert_one_line_error(run_cli("simulate", str(path), "--T", "5"), fragment)


@pytest.mark.parametrize(("args", "fragment"), [
    (("simulate", "nowhere.json"), "no such file or preset"),
    (("simulate", "paper-6", "--coupling", "spring"), "invalid choice"),
    (("simulate", "paper-6", "--T", "-3"), "--T: must be positive, got -3"),
    (("simulate", "paper-6", "--coupling", "psc", "--c", "0.2"), "--c: not a parameter of coupling 'psc'"),
    (("simulate", "paper-6", "--entrain-amplitude", "0.2"), "go together"),
    (("simulate", "paper-6", "--format", "pdf"), "invalid choice"),
    (("metrics", "missing.csv"), "no such file"),
    (("frobnicate",), "invalid choice"),
])
def test_bad_arguments_exit_2_with_one_line(run_cli, args, fragment):
    assert_one_line_error(run_cli(*args), fragment)


def test_the_installed_script_exits_2_with_one_line(run_installed):
    assert_one_line_error(run_installed("simulate", "paper-6", "--T", "-3"), "--T: must be positive, got -3")
    assert_one_line_error(run_installed("frobnicate"), "invalid choice")


def test_diverging_simulation_is_reported(run_installed, tmp_path):
    node = {"alpha": -1, "beta": -1, "gamma": 1, "omega": 1, "x0": [1, 1]}
    path = tmp_path / "blowup.json"
    path.write_text(json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [node, node]}))
    res = run_installed("simulate", str(path), "--T", "50")
    assert res.returncode == 1 and "diverged at t" in res.stderr and "Traceback" not in res.stderr


def test_simulate_saves_its_trajectory(run_cli, tmp_path):
    """Issue 10, item 14: --save FILE.npz / FILE.csv."""
    res = run_cli("simulate", "paper-6", "--T", "5", "--save", str(tmp_path / "run.npz"), "--format", "json")
    assert res.returncode == 0, res.stderr
    with np.load(tmp_path / "run.npz") as f:
        assert f["x"].shape == (500, 6, 2) and f["t"][-1] == pytest.approx(4.99)
        assert list(f["node_ids"]) == ["1", "2", "3", "4", "5", "6"]
    assert run_cli("simulate", "paper-6", "--T", "5", "--save", str(tmp_path / "run.csv")).returncode == 0
    lines = (tmp_path / "run.csv").read_text().splitlines()
    assert lines[0].startswith("t,x1_1,x2_1,x1_2") and len(lines) == 501
    assert_one_line_error(run_cli("simulate", "paper-6", "--save", str(tmp_path / "run.txt")), "--save", ".npz or .csv")


def test_top_level_help_lists_the_commands_and_what_each_takes(run_cli, run_installed):
    res = run_installed("--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    for command in ("simulate", "metrics", "fit", "contraction", "quad", "bounds", "sweep", "reproduce"):
        assert command in text
    assert "Every analysis command takes --format md|json|tex" in text and "reproduce: --format md|json" in text
    assert "--bounds proven (--zmax proven) found no proof" in text  # exit status 1, as the README says
    reproduce = run_cli("reproduce", "--help").stdout
    assert "{md,json}" in reproduce and "tex" not in reproduce.split("--format")[1].split("\n")[0]


def test_core_errors_name_parameters_and_the_cli_names_flags():
    """Core errors cite a parameter by its API name in backticks; the command line shows the
    flag instead (one table, cli.common.FLAGS); unknown names stay as they are."""
    from hkbproof.cli.common import in_cli_words

    assert in_cli_words("use `resample_hz` = HZ (e.g. `resample_hz` = 100)") == (
        "use --resample HZ (e.g. --resample 100)")
    assert in_cli_words("`scheduler`: only meaningful with `executor` = dask") == (
        "--scheduler: only meaningful with --executor dask")
    assert in_cli_words("`window` 0.0: expected") == "--sg-window 0.0: expected"
    assert in_cli_words("`box` stays") == "`box` stays"


def test_ctrl_c_ends_with_one_line_and_exit_130(run_installed, tmp_path):
    """Issue 28.8: Ctrl-C prints one line, exits 130 and leaves no half-written report."""
    import signal
    import sys
    import time

    beside = Path(sys.executable).parent / "hkbproof"
    cmd = [str(beside)] if beside.exists() else [sys.executable, "-m", "hkbproof.cli"]
    out = tmp_path / "out"
    # SIGINT as at a terminal: a shell that starts the tests in the background hands them SIGINT ignored,
    # and the child would inherit that
    proc = subprocess.Popen([*cmd, "simulate", "paper-6", "--T", "20000", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # well into the integration: 2.5 s of the child's own CPU time (its imports take about 1 s), read
    # from /proc, so that a loaded machine cannot make the signal arrive during the imports
    stat = Path(f"/proc/{proc.pid}/stat")
    waited = 0.0
    while waited < 60 and proc.poll() is None:
        fields = stat.read_text().rsplit(")", 1)[1].split() if stat.exists() else []
        if not fields or (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK") >= 2.5:
            break
        time.sleep(0.1)
        waited += 0.1
    if not stat.exists():
        time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_solver_warnings_become_notes_of_the_result(capsys):
    """A solver's "Solution may be inaccurate" is caught where it is called and lands in the
    result (JSON `solver_notes`, a report section), once with its count: never on stderr, and
    never an exception under the tests' warnings-as-errors."""
    import argparse
    import warnings

    from hkbproof.cli.common import CommandOutput, emit
    from hkbproof.errors import collect_notes, current_notes, solver_warnings
    from hkbproof.report.document import Document

    with solver_warnings("outside a command"):
        warnings.warn("dropped", UserWarning, stacklevel=1)
    assert current_notes() == []
    with collect_notes():
        for _ in range(2):
            with solver_warnings("cvxpy/Clarabel, a test"):
                warnings.warn("Solution may be inaccurate.", UserWarning, stacklevel=1)
        assert current_notes() == ["cvxpy/Clarabel, a test: Solution may be inaccurate. (x2)"]
        out = CommandOutput(stem="t", data={"status": "none"}, build=lambda figs: Document(title="t", blocks=()))
        assert emit(out, argparse.Namespace(out=None, format="json", command="t")) == 0
        printed = capsys.readouterr()
        assert json.loads(printed.out)["solver_notes"] == current_notes() and printed.err == ""
        emit(out, argparse.Namespace(out=None, format="md", command="t"))
        assert "## Solver notes" in capsys.readouterr().out
    assert current_notes() == []


def test_progress_goes_to_stderr_after_the_quiet_period_and_quiet_turns_it_off(run_cli, monkeypatch) -> None:
    from hkbproof import progress

    monkeypatch.setattr(progress, "QUIET_FOR", 0.0)  # as if the work had run past the quiet period
    args = ("quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96", "--T", "10", "--format", "json")
    shown = run_cli(*args)
    assert shown.returncode == 0 and shown.json()["status"] == "conditional"  # stdout stays the result alone
    lines = shown.stderr.strip().splitlines()
    assert any("simulating (5 nodes, T = 10 s, fsc)" in line for line in lines), shown.stderr
    assert any("QUAD: a certificate at scale" in line for line in lines), shown.stderr
    assert all(line.startswith("hkbproof quad: [") for line in lines) and not shown.messages
    quiet = run_cli(*args, "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.json() == shown.json()
    monkeypatch.setattr(progress, "QUIET_FOR", 1e9)  # a command that ends within the quiet period prints nothing
    assert run_cli(*args).stderr == ""
