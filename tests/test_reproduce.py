"""`hkbproof reproduce`: recipes write their artefacts, verdicts and a LaTeX report that compiles."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from conftest import assert_one_line_error
from hkbproof.reproduce import Context, Section, recipe_names, run


def test_recipes_cover_the_papers_tables_and_figures():
    names = set(recipe_names())
    for required in ("rhoKcomp", "dyadSynch", "syncLev6", "FSC5", "eta5", "rhoGzetaComp"):
        assert required in names


def test_a_recipe_returns_verdicts_and_writes_its_figures(tmp_path):
    ctx = Context(out_dir=tmp_path, quick=True)
    (section,) = run(ctx, ["syncLev6"])
    assert isinstance(section, Section) and section.verdicts
    for f in section.figures:
        assert (tmp_path / "figures" / f).stat().st_size > 0
        assert (tmp_path / "figures" / f).with_suffix(".pdf").exists()
    assert {v.verdict for v in section.verdicts} <= {"reproduced", "reproduced qualitatively", "not reproduced",
                                                      "paper is wrong", "beyond the paper"}


def test_cli_writes_every_artefact_it_lists(run_cli, tmp_path):
    res = run_cli("reproduce", "--only", "rhoKcomp", "syncLev6", "--out", str(tmp_path), "--format", "json")
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert [s["name"] for s in d["sections"]] == ["syncLev6", "rhoKcomp"]  # the paper's order
    for path in d["artefacts"]:
        assert (tmp_path / path.split(str(tmp_path) + "/")[-1]).exists(), path
    readme = (tmp_path / "README.md").read_text()
    assert "| Table 4 [rhoKcomp], FSC |" in readme and "(0.95)" in readme
    assert (tmp_path / "simulation.md").exists()
    if shutil.which("pdflatex"):
        proc = subprocess.run(["pdflatex", "-halt-on-error", "-interaction=nonstopmode", "reproduction.tex"],
                              cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stdout[-2000:]


@pytest.mark.parametrize(("args", "fragment"), [(("--only", "nosuch"), "unknown recipe")])
def test_bad_recipe_name(run_cli, tmp_path, args, fragment):
    assert_one_line_error(run_cli("reproduce", *args, "--out", str(tmp_path)), fragment)
