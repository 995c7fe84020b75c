"""`hkbproof fit` and `hkbproof metrics` on recordings, run as a user runs them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import assert_one_line_error
from hkbproof.fit.synthetic import csv_text, person_names, synthetic_samples, true_network
from hkbproof.io import load_network
from hkbproof.model.couplings import NoCoupling
from hkbproof.model.network import Entrainment


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A jittered, noisy 60 s recording of paper-6 under PSC, as a wide CSV."""
    net = true_network("psc")
    t, x = synthetic_samples(net, T=60.0, noise=0.02, jitter=1e-3, seed=3)
    path = tmp_path_factory.mktemp("rec") / "chairs.csv"
    path.write_text(csv_text(t, x, person_names(net)))
    return path


def test_fit_json_contract_then_quad_runs_on_the_fitted_network(run_cli, recording, tmp_path):
    out = tmp_path / "fit"
    res = run_cli("fit", str(recording), "--resample", "100", "--bounds", "simulated", "--out", str(out),
                  "--format", "json")
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["coupling"]["kind"] == "psc" and set(d["coupling"]) == {"kind", "c1", "c2"}
    assert [n["id"] for n in d["nodes"]] == ["p1", "p2", "p3", "p4", "p5", "p6"]
    for node in d["nodes"]:
        for key in ("alpha", "beta", "gamma", "omega"):
            assert isinstance(node[key], float) and key in node["stderr"]
            assert isinstance(node["identifiable"][key], bool)
    assert [p["kind"] for p in d["protocols"]] == ["nc", "fsc", "psc", "hkb", "entrained"]
    strengths = {"nc": set(), "fsc": {"c"}, "psc": {"c1", "c2"}, "hkb": {"a", "b", "c"},
                 "entrained": {"amplitude", "frequency", "phase"}}
    for p in d["protocols"]:
        assert p["cv_error"] > 0 and strengths[p["kind"]] <= set(p)
    for side in ("measured", "fitted"):
        assert 0 <= d[side]["rho_g_mean"] <= 1 and len(d[side]["rho_k"]) == 6
    assert d["network"]["graph"]["coupling"] == {"kind": "psc", **{k: d["coupling"][k] for k in ("c1", "c2")}}
    assert json.loads((out / "fitted.json").read_text()) == d["network"]
    cert = d["certificate"]  # QUAD on the fitted network, as `hkbproof quad` reports it
    assert cert["coupling"]["kind"] == "psc" and cert["status"] in ("proven", "estimate", "none")
    assert cert["box"]["source"] in ("proven", "estimated") and cert["box"]["simulated"]["p_M"] > 0
    if cert["status"] == "none":  # the fitted c1, c2 ~ 0.15 lie below paper-6's first certified scale (~0.9)
        assert not cert["certified"] and "certified scales" in cert["reason"]
    for name in ("fit.md", "fit.tex", "fit.json", "fit_positions.png", "fit_rho_g.pdf", "fit_cv.png"):
        assert (out / name).stat().st_size > 0, name
    net = load_network(out / "fitted.json")
    assert net.node_ids == ("p1", "p2", "p3", "p4", "p5", "p6") and net.coupling.kind == "psc"
    quad = run_cli("quad", str(out / "fitted.json"), "--bounds", "simulated", "--scan-points", "0",
                   "--T", "50")
    assert quad.returncode == 0, quad.stderr
    ladder = d["thresholds"]  # the threshold ladder of the fitted network, along its own ray
    assert ladder["coupling"] == "psc" and ladder["own_scale"] == pytest.approx(max(d["coupling"]["c1"],
                                                                                    d["coupling"]["c2"]))
    rungs = {r["method"]: r for r in ladder["rungs"]}
    assert rungs["QUAD"]["scale"] > ladder["own_scale"]  # the fitted strength lies below the first certified one
    assert (out / "ladder.png").stat().st_size > 10_000
    assert "The network's own coupling sits at s = " in (out / "fit.md").read_text()


def test_fit_markdown_names_the_choice_and_certifies_the_fitted_network(run_cli, recording):
    res = run_cli("fit", str(recording), "--resample", "100", "--coupling", "hkb", "--bounds", "simulated")
    assert res.returncode == 0, res.stderr
    md = res.stdout
    assert md.startswith("# hkbproof fit: chairs.csv")
    assert "**HKB coupling (HKB)**, forced by --coupling" in md and "PSC | c1 = " in md
    assert "## Certificates for the fitted network" in md and "hkbproof quad DIR/fitted.json" in md
    assert "for the fitted network under its fitted coupling, HKB" in md and "## The box of states" in md
    skipped = run_cli("fit", str(recording), "--resample", "100", "--coupling", "hkb", "--no-certify",
                      "--format", "json")
    assert skipped.returncode == 0 and skipped.json()["certificate"] is None and skipped.json()["thresholds"] is None
    no_ladder = run_cli("fit", str(recording), "--resample", "100", "--no-thresholds", "--bounds", "simulated",
                        "--format", "json")
    assert no_ladder.returncode == 0 and no_ladder.json()["thresholds"] is None
    assert no_ladder.json()["certificate"] is not None and no_ladder.json()["thresholds_not_computed"] is None


def test_an_uncoupled_fit_answers_how_strong_a_coupling_must_be(run_cli, tmp_path):
    """A fitted network without coupling (people following a metronome) still gets its QUAD
    answer: the threshold question, as `hkbproof quad` gives it for a file without coupling
    (this ended in a traceback: the fitted run was passed as a run of the fsc study)."""
    net = load_network("paper-6").replace(coupling=NoCoupling(), entrainment=Entrainment(amplitude=3.0, frequency=5.5))
    t, x = synthetic_samples(net, T=40.0, noise=0.02, jitter=0.0, seed=4)
    path = tmp_path / "metronome.csv"
    path.write_text(csv_text(t, x, person_names(net)))
    res = run_cli("fit", str(path), "--bounds", "4,3", "--format", "json", "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr
    d = res.json()
    assert d["coupling"]["kind"] == "entrained" and d["network"]["graph"]["coupling"] == {"kind": "nc"}
    assert d["network"]["graph"]["entrainment"]["frequency"] == pytest.approx(5.5, rel=1e-3)
    cert = d["certificate"]
    assert cert["coupling"]["kind"] == "fsc" and "how strong" in cert["threshold_question"]
    assert [o["coupling"]["kind"] for o in cert["other_couplings"]] == ["psc", "hkb"]
    assert d["thresholds"] is None and "entrained by a common drive" in d["thresholds_not_computed"]
    fitted = load_network(tmp_path / "out" / "fitted.json")
    assert fitted.entrainment == Entrainment(**d["network"]["graph"]["entrainment"])


def test_a_missing_sample_without_resampling_names_the_line_and_the_option(run_cli, recording, tmp_path):
    lines = recording.read_text().splitlines()
    holed = tmp_path / "holed.csv"
    holed.write_text("\n".join([*lines[:500], *lines[501:]]) + "\n")  # the sample of line 501 lost
    res = run_cli("fit", str(holed), "--no-certify")
    assert_one_line_error(res, "line 501, column 'time': a sample is missing", "--resample HZ", "--resample 100")
    assert run_cli("metrics", str(recording), "--format", "json").json()["history"][-1].startswith(
        "time stamps dejittered")  # the +-1 ms jitter itself passes


def _lines() -> list[str]:
    t = np.arange(0, 30, 0.05)
    return ["time,anna,ben,cleo"] + [f"{v:.2f},{np.sin(v):.4f},{np.cos(0.9 * v):.4f},{np.sin(1.1 * v):.4f}"
                                     for v in t]


BAD = [
    ("one person", lambda ls: [",".join(ln.split(",")[:2]) for ln in ls], "only one person (column 'anna')"),
    ("text cell", lambda ls: [*ls[:20], "0.95,0.1,oops,0.2", *ls[21:]], "line 21, column 'ben': 'oops'"),
    ("gap", lambda ls: [*ls[:20], *ls[40:]], "line 21, column 'time': gap of 1.05 s"),
    ("constant column", lambda ls: [ls[0], *(ln.rsplit(",", 1)[0] + ",0.3" for ln in ls[1:])],
     "column 'cleo' is constant"),
    ("decreasing time", lambda ls: [*ls[:20], "0.90,0.1,0.1,0.1", *ls[21:]], "line 21, column 'time': t = 0.9"),
]


@pytest.mark.parametrize("command", ["fit", "metrics"])
@pytest.mark.parametrize(("case", "edit", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_recordings_exit_2_with_one_line(run_cli, tmp_path, command, case, edit, fragment):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(edit(_lines())) + "\n")
    assert_one_line_error(run_cli(command, str(path)), fragment)


def test_graph_nodes_must_be_the_columns(run_cli, recording, tmp_path):
    graph = tmp_path / "g.json"
    nodes = [{"id": f"p{k}"} for k in range(1, 6)] + [{"id": "zoe"}]
    edges = [{"source": nodes[k]["id"], "target": nodes[(k + 1) % 6]["id"]} for k in range(6)]
    graph.write_text(json.dumps({"nodes": nodes, "edges": edges}))
    res = run_cli("fit", str(recording), "--resample", "100", "--graph", str(graph))
    assert_one_line_error(res, "node 'zoe' is not a column of chairs.csv")


def test_metrics_json_has_p_values_only_with_surrogates(run_cli, recording):
    plain = run_cli("metrics", str(recording), "--resample", "100", "--format", "json").json()
    assert plain["rho_g_p_value"] is None and plain["rho_k_p_value"] is None
    d = run_cli("metrics", str(recording), "--resample", "100", "--surrogates", "19", "--phase", "velocity",
                "--window", "20", "--format", "json").json()
    assert 1 / 20 <= d["rho_g_p_value"] <= 1 and len(d["rho_k_p_value"]) == 6
    assert d["phase"] == "velocity" and d["rho_g_window"] == pytest.approx(20.0, abs=0.02)
    assert any("cubic spline" in h for h in d["history"])


def test_metrics_reports_relative_phase_by_name_and_the_centring(run_cli, recording, tmp_path):
    d = run_cli("metrics", str(recording), "--resample", "100", "--center", "none", "--out", str(tmp_path),
                "--format", "json").json()
    assert d["center"] == "none"
    assert [(p["a"], p["b"]) for p in d["pairs"][:2]] == [("p1", "p2"), ("p1", "p3")]  # the file's column names
    assert len(d["pairs"]) == 15 and [g["person"] for g in d["relative_to_group"]] == [f"p{k}" for k in range(1, 7)]
    for p in d["pairs"]:
        assert -180 < p["mean_deg"] <= 180 and p["mode"] in ("in-phase", "anti-phase", "neither")
        assert sum(p["histogram"]) == pytest.approx(1.0) and len(p["histogram"]) == 9
        assert p["R"] == pytest.approx(d["rho_dyadic"][int(p["a"][1]) - 1][int(p["b"][1]) - 1])
    md = (tmp_path / "metrics.md").read_text()
    assert "uncentred (--center none, as multiSyncPy) position" in md and "## Relative phase" in md
    assert (tmp_path / "relative_phase.png").stat().st_size > 10_000


@pytest.mark.parametrize("command", ["metrics", "fit"])
def test_a_misspelled_centring_is_one_line(run_cli, recording, command):
    assert_one_line_error(run_cli(command, str(recording), "--resample", "100", "--center", "meen"), "--center")


def test_metrics_writes_the_windows_as_a_tidy_csv(run_cli, recording, tmp_path):
    import csv

    res = run_cli("metrics", str(recording), "--resample", "100", "--window", "10", "--discard", "5",
                  "--out", str(tmp_path), "--format", "json")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((tmp_path / "metrics_windows.csv").read_text().splitlines()))
    assert set(rows[0]) == {"window_start", "window_end", "quantity", "a", "b", "value"}
    windows = sorted({(float(r["window_start"]), float(r["window_end"])) for r in rows})
    assert len(windows) == 5  # 60 s, 5 s discarded: five whole windows of 10 s
    assert windows[0][0] == pytest.approx(5.0, abs=0.011) and all(b - a == pytest.approx(10.0) for a, b in windows)
    first = [r for r in rows if float(r["window_start"]) == windows[0][0]]
    assert [r["quantity"] for r in first].count("rho_k") == 6 and [r["quantity"] for r in first].count("phi") == 15
    assert {(r["a"], r["b"]) for r in first if r["quantity"] == "phi"} >= {("p1", "p2"), ("p5", "p6")}
    for r in rows:
        v = float(r["value"])
        assert (-180 < v <= 180) if r["quantity"] == "phi" else (0 <= v <= 1.0 + 1e-12)
