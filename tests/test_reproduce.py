"""`hkbproof reproduce`: recipes write their artefacts, verdicts and a LaTeX report that compiles."""

from __future__ import annotations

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


@pytest.mark.slow  # reproduce recipes run whole
def test_cli_writes_every_artefact_it_lists(run_cli, tmp_path):
    res = run_cli("reproduce", "--only", "rhoKcomp", "syncLev6", "--out", str(tmp_path), "--format", "json")
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert [s["name"] for s in d["sections"]] == ["syncLev6", "rhoKcomp"]  # the paper's order
    for path in d["artefacts"]:
        assert (tmp_path / path.split(str(tmp_path) + "/")[-1]).exists(), path
    readme = (tmp_path / "README.md").read_text()
    assert "| Table 4 [rhoKcomp], FSC |" in readme and "(0.95)" in readme
    # the verdicts are defined, in numbers, above the summary table (issue 10, item 12)
    summary = readme.split("## Summary")[1].split("| item |")[0]
    assert "**reproduced**: a printed number agrees within 0.05" in summary
    assert "**reproduced qualitatively**" in summary and "**paper is wrong**" in summary
    assert (tmp_path / "simulation.md").exists() and (tmp_path / "reproduction.tex").exists()


@pytest.mark.parametrize(("args", "fragment"), [(("--only", "nosuch"), "unknown recipe")])
def test_bad_recipe_name(run_cli, tmp_path, args, fragment):
    assert_one_line_error(run_cli("reproduce", *args, "--out", str(tmp_path)), fragment)


@pytest.mark.slow  # reproduce recipes run whole
def test_beyond_the_paper_recipes_report_what_they_prove(tmp_path, monkeypatch):
    """provenBounds and peopleCouplings on one case each: the proven box contains the run's sup,
    and the certificate inside the first certified range sits inside that range, with its status
    and box source stated (never 'proven' on a box read off a run)."""
    from hkbproof.model.couplings import FullState, HKBCoupling
    from hkbproof.reproduce import beyond

    monkeypatch.setattr(beyond, "BOUNDS_CASES", (("paper-6", FullState(c=0.15)),))
    monkeypatch.setattr(beyond, "PEOPLE_CASES", (("paper-5", HKBCoupling(a=-1.0, b=-1.0, c=0.1), "Fig. eta"),))
    bounds, people = run(Context(out_dir=tmp_path, quick=True), ["provenBounds", "peopleCouplings"])
    (case,) = bounds.data["cases"]
    assert case["proven"] and case["x0_inside"]
    assert case["box"][0] >= case["simulated"][0] and case["box"][1] >= case["simulated"][1]
    assert "proven for 1 of 1 cases" in bounds.verdicts[0].ours
    assert case["simulated"][1] <= case["velocity_strip"] <= 1.1 * case["simulated"][1]  # 2.454 against 2.315
    (case,) = people.data["cases"]
    assert case["status_at_paper_strength"] == "none"  # c = 0.1 lies below the first certified range
    lo, hi = case["ranges_on_run_box"][0]
    inside = case["inside_first_range"]
    assert lo < inside["scale"] < hi and inside["status"] in ("proven", "estimate")
    assert (inside["status"] == "proven") == (inside["box_source"] == "proven")
    assert inside["epsilon"] > inside["eta"]  # the certified bound holds on the run it was tested on


def test_the_threshold_ladder_recipe_writes_each_case_and_its_ratio(tmp_path, monkeypatch):
    """One case of the recipe (paper-5 along psc, the paper's 0.1): its own thresholds report and
    figure beside the reproduction, and a verdict whose reach is first certified over observed lock."""
    from hkbproof.model.couplings import PartialState
    from hkbproof.reproduce import ladders

    monkeypatch.setattr(ladders, "LADDER_CASES", (("paper-5", PartialState(c1=0.1, c2=0.1), "Fig. eta"),))
    (section,) = run(Context(out_dir=tmp_path, quick=True), ["thresholdLadder"])
    (case,) = section.data["cases"]
    assert case["paper_scale"] == pytest.approx(0.1) and case["coupling"] == "psc"
    assert case["paper_coupling"]["c1"] == 0.1
    rungs = {r["method"]: r for r in case["rungs"]}
    lock, quad = rungs["observed: lock"]["scale"], rungs["QUAD"]["scale"]
    assert 0.1 < lock < 0.2 < 2.0 < quad  # locks near 0.159; QUAD certifies from 2.22 on the limit cycles' box
    assert case["reach"] == pytest.approx(quad / lock)
    (verdict,) = section.verdicts
    assert verdict.verdict == "beyond the paper" and f"reach {quad / lock:.3g}×" in verdict.ours
    # --quick leaves out the proofs of the box per scale, and says so
    assert "QUAD, proven box" not in rungs and "first proven not run (--quick)" in verdict.ours
    for name in ("thresholds_paper-5_psc.md", "thresholds_paper-5_psc.tex", "ladder_paper-5_psc.png"):
        assert name in section.files and (tmp_path / name).stat().st_size > 1000
    assert "ladder_paper-5_psc.png" in (tmp_path / "thresholds_paper-5_psc.md").read_text()


@pytest.mark.slow  # reproduce recipes run whole
def test_the_hkb_transition_recipe_agrees_with_averaging_at_small_gamma(tmp_path):
    (section,) = run(Context(out_dir=tmp_path, quick=True), ["hkbTransition"])
    cases = {c["gamma"]: c for c in section.data["cases"]}
    assert cases[0.1]["omega_c_averaged"] == pytest.approx(cases[0.1]["omega_c_closed_form"], rel=1e-9) == 1.0
    assert abs(cases[0.1]["relative_difference"]) < 0.02  # HKB's prediction holds within 2 % at gamma 0.1
    assert abs(cases[0.5]["relative_difference"]) > abs(cases[0.1]["relative_difference"])  # and less as gamma grows
    (verdict,) = section.verdicts
    assert verdict.verdict == "beyond the paper" and not verdict.reason
    assert (tmp_path / "figures" / "hkb_transition_potential.png").stat().st_size > 10_000
