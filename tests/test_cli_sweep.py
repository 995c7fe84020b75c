"""`hkbproof sweep` as installed: outputs, bad specs, and a killed sweep that resumes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import _command, assert_one_line_error


def _write(path: Path, spec: dict[str, Any]) -> Path:
    path.write_text(json.dumps(spec))
    return path


SMALL = {"network": "paper-6", "coupling": {"kind": "fsc", "c": 0.15}, "T": 20.0, "chunk_size": 4,
         "sweep": {"omega_zeta": [0.4, 0.6], "A_zeta": {"start": 0.0, "stop": 1.0, "num": 3}}}


def test_heatmap_sweep_writes_data_figure_and_report(run_cli, tmp_path: Path) -> None:
    spec = _write(tmp_path / "spec.json", SMALL)
    res = run_cli("sweep", str(spec), "--executor", "serial", "--out", str(tmp_path / "out"), "--format", "json")
    assert res.returncode == 0, res.stderr
    out = res.json()
    assert out["shape"] == [2, 3] and out["dims"] == ["omega_zeta", "A_zeta"]
    assert out["timing"]["seconds"] > 0
    for path in (out["files"]["data"], *out["files"]["reports"].values(), *out["files"]["figures"].values()):
        assert Path(path).is_file(), path
    assert set(out["files"]["figures"]) == {"sweep_rho_g_mean", "sweep_rho_g_std", "sweep_rho_E"}
    md = (tmp_path / "out" / "sweep.md").read_text()
    assert "| rho_E |" in md and "sweep_rho_E.png" in md
    tex = run_cli("sweep", str(spec), "--executor", "serial", "--out", str(tmp_path / "out"), "--format", "tex")
    assert tex.returncode == 0 and "\\begin{longtable}" in tex.stdout
    assert "0 chunk(s) computed" in (tmp_path / "out" / "sweep.md").read_text()  # resumed, nothing recomputed


def test_line_sweep_in_markdown(run_cli, tmp_path: Path) -> None:
    spec = _write(tmp_path / "line.json",
                  {**SMALL, "sweep": {"c": [0.0, 0.2, 0.4]}, "metrics": ["rho_g_mean", "rho_g_std"]})
    res = run_cli("sweep", str(spec), "--out", str(tmp_path / "o"))  # default executor: processes
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("# Parameter sweep") and "mean ± standard deviation" in res.stdout
    assert (tmp_path / "o" / "sweep_rho_g_mean.png").is_file()
    assert not (tmp_path / "o" / "sweep_rho_g_std.png").exists()


@pytest.mark.parametrize(("spec", "fragment"), [
    ({**SMALL, "sweep": {"zeta": [1.0]}}, "unknown parameter"),
    ({**SMALL, "sweep": {"c": []}}, "sweep.c: expected 1 to"),
    ({**SMALL, "T": -1}, "spec.T"),
    (None, "malformed JSON"),
])
def test_bad_spec_exits_2_with_one_line(run_cli, tmp_path: Path, spec: dict[str, Any] | None, fragment: str) -> None:
    path = tmp_path / "bad.json"
    if spec is None:
        path.write_text('{"network": "paper-6", "sweep": {')
    else:
        _write(path, spec)
    assert_one_line_error(run_cli("sweep", str(path), "--out", str(tmp_path / "o")), fragment)


def test_killed_sweep_resumes_to_the_same_result(run_cli, tmp_path: Path) -> None:
    spec = _write(tmp_path / "kill.json", {**SMALL, "T": 100.0, "chunk_size": 1,
                                           "sweep": {"c": {"start": 0.0, "stop": 0.5, "num": 8}},
                                           "metrics": ["rho_g_mean", "rho_k"]})
    out = tmp_path / "killed"
    chunks = out / "chunks"
    proc = subprocess.Popen([*_command(), "sweep", str(spec), "--executor", "serial", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not list(chunks.glob("chunk-*.npz")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    written = len(list(chunks.glob("chunk-*.npz")))
    assert 1 <= written < 8, written
    assert not (out / "sweep.npz").exists()
    again = run_cli("sweep", str(spec), "--executor", "serial", "--out", str(out), "--format", "json")
    assert again.returncode == 0, again.stderr
    assert again.json()["chunks"]["resumed"] >= written
    whole = run_cli("sweep", str(spec), "--executor", "serial", "--out", str(tmp_path / "whole"), "--format", "json")
    assert whole.returncode == 0
    with np.load(out / "sweep.npz") as a, np.load(tmp_path / "whole" / "sweep.npz") as b:
        for name in ("rho_g_mean", "rho_k", "status"):
            assert np.array_equal(a[name], b[name]), name
    assert sys.platform != "win32"  # SIGKILL semantics assumed above


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        kids |= {int(k) for k in text.split()}
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_killed_process_sweep_leaves_no_workers(tmp_path: Path) -> None:
    """The review's finding 6: after SIGKILL of a `--executor processes` sweep its workers and
    the resource tracker lived on; they are tied to the parent now."""
    spec = _write(tmp_path / "kill.json", {**SMALL, "T": 200.0, "chunk_size": 1,
                                           "sweep": {"c": {"start": 0.0, "stop": 0.5, "num": 6}},
                                           "metrics": ["rho_g_mean"]})
    proc = subprocess.Popen([*_command(), "sweep", str(spec), "--executor", "processes", "--workers", "2",
                             "--out", str(tmp_path / "o")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    kids: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None and len(kids) < 3:
        kids |= _children(proc.pid)
        time.sleep(0.1)
    assert kids, "the sweep started no worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)]


def test_example_spec_is_valid_and_help_documents_the_format(run_cli, tmp_path: Path) -> None:
    from hkbproof.sweep.spec import plan_sweep

    res = run_cli("sweep", "--example")
    assert res.returncode == 0
    spec = json.loads(res.stdout)
    assert plan_sweep(spec).shape == (10, 4)
    helptext = run_cli("sweep", "--help").stdout
    for frag in ("omega[ID]", "sweep.npz", "resumes", "a swept strength needs no value"):
        assert frag in helptext, frag
    assert_one_line_error(run_cli("sweep"), "--example")
