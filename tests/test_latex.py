"""Every command's LaTeX report compiles with pdflatex (slow lane): the report a user pastes into
a paper must build.  Skipped where pdflatex is missing, except in CI (CI=true), where a missing
pdflatex is a failure: `.ci/run` installs it."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from hkbproof.fit.synthetic import csv_text, person_names, synthetic_samples, true_network

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def pdflatex() -> str:
    found = shutil.which("pdflatex")
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("pdflatex is not installed in CI (.ci/run installs texlive)")
        pytest.skip("pdflatex not installed")
    return found


def _compiles(pdflatex: str, folder: Path, stem: str) -> None:
    proc = subprocess.run([pdflatex, "-halt-on-error", "-interaction=nonstopmode", f"{stem}.tex"], cwd=folder,
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert (folder / f"{stem}.pdf").stat().st_size > 10_000


@pytest.mark.parametrize(("stem", "args"), [
    ("simulation", ("simulate", "paper-6", "--coupling", "psc", "--T", "40")),
    ("bounds", ("bounds", "paper-6", "--T", "60")),
    ("contraction", ("contraction", "--params", "paper-6", "--zmax", "2.5,1.8", "--c", "2", "--T", "60")),
    ("quad", ("quad", "paper-5", "--c", "1.45", "--bounds", "2.6,0.96", "--T", "10", "--scan-points", "3")),
    ("reproduction", ("reproduce", "--quick", "--only", "syncLev6", "rhoKcomp")),
    ("thresholds", ("thresholds", "paper-6", "--members", "2", "--T", "200")),
], ids=lambda v: v if isinstance(v, str) else "")
def test_the_latex_report_compiles(run_cli, pdflatex: str, tmp_path: Path, stem: str, args: tuple[str, ...]) -> None:
    res = run_cli(*args, "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    _compiles(pdflatex, tmp_path, stem)


def test_the_fit_report_compiles(run_cli, pdflatex: str, tmp_path: Path) -> None:
    truth = true_network("psc")
    t, x = synthetic_samples(truth, T=60.0, rate=100.0, noise=0.02, jitter=0.0, seed=3)
    path = tmp_path / "rec.csv"
    path.write_text(csv_text(t, x, person_names(truth)))
    res = run_cli("fit", str(path), "--no-certify", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    _compiles(pdflatex, tmp_path / "out", "fit")


def test_the_dyad_report_compiles(run_cli, pdflatex: str, tmp_path: Path) -> None:
    import json

    node = {"alpha": 1, "beta": 1, "gamma": 0.1, "omega": 0.8, "x0": [0.3, 0.0]}
    path = tmp_path / "pair.json"
    path.write_text(json.dumps({"adjacency": [[0, 1], [1, 0]], "nodes": [{"id": "a", **node}, {"id": "b", **node}],
                                "graph": {"coupling": {"kind": "hkb", "a": -1, "b": 10, "c": 0.01}}}))
    res = run_cli("dyad", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    _compiles(pdflatex, tmp_path / "out", "dyad")
