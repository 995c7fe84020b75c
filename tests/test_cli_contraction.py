"""The installed `hkbproof contraction`, run as a user runs it: md, json, tex, bad input."""

from __future__ import annotations

import json

import pytest
import sympy as sp

from conftest import assert_one_line_error


def test_symbolic_markdown_for_N6(run_cli):
    res = run_cli("contraction", "--N", "6")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert out.startswith("# hkbproof contraction: N = 6, fsc")
    for frag in ("## Virtual system", "## Jacobian (eq. (27) [jacVS])", "S1: $J(i,i) < 0$",
                 "| (1, 2) | true | false | false |", "| (2, 1) | undecidable | false | false |",
                 "Branch 1: the branch the paper keeps", "$$",
                 r"\tilde{\alpha}", r"< c < \frac{5}{6}", "symbolic only"):
        assert frag in out, frag


def test_json_contract_symbolic(run_cli):
    d = run_cli("contraction", "--N", "6", "--format", "json").json()
    assert d["N"] == 6 and d["coupling"] == "fsc"
    names = {n: sp.Symbol(n) for n in ("alpha_avg", "beta_avg", "gamma_avg", "omega_avg", "z1_max", "z2_max",
                                       "N", "c", "z1", "z2")}
    J = [[sp.sympify(e, locals=names) for e in row] for row in d["jacobian"]]
    a, b, g, w, c, z1, z2 = (names[k] for k in ("alpha_avg", "beta_avg", "gamma_avg", "omega_avg", "c", "z1", "z2"))
    assert sp.simplify(J[1][0] + 2 * a * z1 * z2 + w**2) == 0
    assert sp.simplify(J[1][1] - (-a * z1**2 - 3 * b * z2**2 - 6 * c / 5 + g)) == 0
    assert [(s["i"], s["j"], s["S1"], s["S2"], s["S3"]) for s in d["statements"]] == [
        (1, 2, True, False, False), (2, 1, None, False, False)]
    assert len(d["cfs"]) == 2 and all(isinstance(x, str) for x in d["cfs"])
    th = d["theorem"]
    lo = sp.sympify(th["c_lower"], locals=names)
    assert sp.simplify(lo - sp.Rational(5, 6) * (2 * a * names["z1_max"] * names["z2_max"] + w**2 + g)) == 0
    assert sp.sympify(th["c_upper"]) == sp.Rational(5, 6)
    assert th["c_lower_value"] is None and th["interval_empty"] is None
    assert d["thresholds"] == [] and d["error_bound"] is None and d["simulation"] is None
    assert d["status"] == "none" and d["certified"] is False


def test_symbolic_N_1000_is_fast(run_cli):
    res = run_cli("contraction", "--N", "1000", "--format", "json", timeout=60)
    assert res.returncode == 0, res.stderr
    assert sp.sympify(res.json()["theorem"]["c_upper"]) == sp.Rational(999, 1000)


def test_psc_cannot_be_certified(run_cli):
    res = run_cli("contraction", "--N", "4", "--coupling", "psc")
    assert res.returncode == 0, res.stderr
    assert "cannot certify anything" in res.stdout and "J(1,1) = 0" in res.stdout


def test_paper6_report_tex_and_json_contract(run_cli, tmp_path):
    res = run_cli("contraction", "--params", "paper-6", "--zmax", "2.5,1.8", "--c", "2", "--T", "20",
                  "--format", "tex", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert res.stdout.lstrip().startswith(r"\documentclass")  # compiled in test_latex.py
    for name in ("contraction.md", "contraction.json", "contraction_thresholds.png", "contraction_eta.pdf",
                 "contraction_phase.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    d = json.loads((tmp_path / "contraction.json").read_text())
    assert d["N"] == 6 and d["theorem"]["interval_empty"] is True
    assert d["theorem"]["c_lower_value"] > d["theorem"]["c_upper_value"]
    assert [x["norm"] for x in d["thresholds"]] == ["inf-diag", "2-diag", "2-full"]
    assert all(x["verified"] is True and x["c_min"] > 0 for x in d["thresholds"])
    sim = d["simulation"]
    assert set(sim) >= {"c", "eta_tail_max", "inside_box"} and sim["c"] == 2.0 and sim["inside_box"] is True
    assert d["error_bound"]["eta_bound"] >= sim["eta_tail_max"]
    assert d["tightness"] == pytest.approx(d["error_bound"]["eta_bound"] / sim["eta_tail_max"])  # issue 30.3
    assert d["tightness"] >= 1
    # the box is given (--zmax) and the run stays inside it: conditional
    assert d["status"] == "conditional" and d["certified"] is True
    assert d["box"]["source"] == "given"


def test_require_certificate_exits_1_when_nothing_is_certified(run_cli):
    res = run_cli("contraction", "--params", "paper-6", "--zmax", "2,1.5", "--c", "0.15", "--T", "20",
                  "--format", "json", "--require-certificate")
    assert res.returncode == 1 and "no certificate (status none)" in res.stderr
    d = res.json()
    assert not any(r["verified"] for r in d["rates_at_c"]) and d["certified"] is False


@pytest.mark.parametrize(("args", "frag"), [
    (("--N", "1"), "N >= 2"),
    (("--N", "abc"), "--N"),
    (("--N", "6", "--params", "paper-6", "--zmax", "a,b"), "--zmax"),
    (("--params", "paper-6", "--zmax=-1,2"), "must be positive"),
    (("--params", "paper-6", "--zmax", "1"), "two numbers"),
    (("--N", "6", "--coupling", "xyz"), "--coupling"),
    (("--N", "5", "--params", "paper-6"), "does not match"),
    (("--N", "6", "--zmax", "1,1"), "--params"),
    ((), "--N or --params"),
])
def test_bad_input_one_line_exit_2(run_cli, args, frag):
    assert_one_line_error(run_cli("contraction", *args), frag)


def test_contradicted_box_prints_no_bound(run_cli):
    """The review's finding 3: the simulation leaves --zmax 0.1,0.1 at once; no bound is printed."""
    res = run_cli("contraction", "--N", "6", "--params", "paper-6", "--zmax", "0.1,0.1", "--c", "3", "--T", "20")
    assert res.returncode == 0, res.stderr
    assert "**Status: none**" in res.stdout and "box hypothesis FAILED" in res.stdout
    assert "lim sup η ≤" not in res.stdout and "bound on $\\lim\\sup\\eta$" not in res.stdout


def test_other_graphs_point_to_quad(run_cli):
    res = run_cli("contraction", "--params", "paper-5", "--zmax", "2.6,0.96", "--T", "10", "--format", "json")
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["certified"] is False and any("hkbproof quad paper-5" in f for f in d["findings"])
