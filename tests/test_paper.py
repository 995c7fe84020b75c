"""The paper's simulation tables as oracles (Tables rhoKcomp and dyadSynch, Fig. syncLev6a).

Tolerances are what our reproduction honestly supports (see reports/simulation.md):
* phase-locked nodes: the paper gives two digits; we agree within 0.03 (FSC, HKB) and 0.08
  (PSC node 6: 0.97 against 0.90);
* uncoupled nodes: within 0.05 (their phases drift freely, so rho_k depends on the exact
  record and on unstated conventions);
* node 5, which slips in phase against the group under every coupling: within 0.1 for rho_5,
  and its dyads only qualitatively (ours 0.23-0.27, the paper's 0.38-0.43; velocity-based
  phases give 0.32-0.36): the lowest of the table by far.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from hkbproof import load_network, paper
from hkbproof.paper import COUPLINGS, RHO_DYADIC_FSC, RHO_G_MEAN_STATED, RHO_K
from hkbproof.simulation.experiment import run_simulation

NODE5 = 4  # 0-based


@pytest.fixture(scope="module")
def runs():
    net = load_network("paper-6")
    return {name: run_simulation(net.replace(coupling=cp)).metrics for name, cp in COUPLINGS.items()}


@pytest.mark.parametrize(("name", "tol_locked"), [("FSC", 0.03), ("PSC", 0.08), ("HKB", 0.03)])
def test_table_rhoKcomp_coupled(runs, name, tol_locked):
    ours, paper = runs[name].rho_k, np.array(RHO_K[name])
    locked = np.arange(6) != NODE5
    np.testing.assert_allclose(ours[locked], paper[locked], atol=tol_locked)
    assert ours[NODE5] == pytest.approx(paper[NODE5], abs=0.1)


def test_table_rhoKcomp_uncoupled(runs):
    np.testing.assert_allclose(runs["NC"].rho_k, RHO_K["NC"], atol=0.05)


def test_table_dyadSynch_fsc(runs):
    ours = runs["FSC"].rho_dyadic
    iu = np.triu_indices(6, 1)
    with5 = (iu[0] == NODE5) | (iu[1] == NODE5)
    np.testing.assert_allclose(ours[iu][~with5], RHO_DYADIC_FSC[iu][~with5], atol=0.03)
    # node 5's dyads: the lowest of the table, as in the paper, but lower in value
    assert ours[iu][with5].max() < 0.5 < 0.85 < ours[iu][~with5].min()
    np.testing.assert_allclose(ours[iu][with5], RHO_DYADIC_FSC[iu][with5], atol=0.2)


def test_rho_g_about_04_uncoupled_and_09_coupled(runs):
    # Fig. syncLev6a text: "approximately 0.4" without coupling, "approximately 0.9" with any
    assert runs["NC"].rho_g_mean == pytest.approx(RHO_G_MEAN_STATED["NC"], abs=0.05)
    for name in ("FSC", "PSC", "HKB"):
        assert runs[name].rho_g_mean == pytest.approx(RHO_G_MEAN_STATED[name], abs=0.1)
        assert runs[name].rho_g_mean > 2 * runs["NC"].rho_g_mean
    # and the oscillation of rho_g(t) is wider uncoupled than coupled (Fig. syncLev6b)
    assert runs["NC"].rho_g_std > runs["FSC"].rho_g_std


def test_node5_has_the_lowest_rho_k_under_every_coupling(runs):
    for name in ("FSC", "PSC", "HKB"):
        assert int(np.argmin(runs[name].rho_k)) == NODE5


SEED = Path(__file__).resolve().parents[2] / "shared" / "seeds" / "000_106fb58537300bf5.txt"


@pytest.mark.skipif(not SEED.exists(), reason="the paper's LaTeX source is not beside the checkout")
def test_numbering_is_counted_from_the_latex_source():
    """Equations, tables, figures and theorems as the published paper numbers them: counted
    from the order of the environments (equation*, unnumbered, excluded; one counter per
    theorem style), each label taking the number of the environment it sits in."""
    body = SEED.read_text().split("\\begin{document}", 1)[1]
    envs = ("equation", "table", "figure", "thm", "cor", "dfn", "rem")
    counters = dict.fromkeys(envs, 0)
    stack: list[tuple[str, int]] = []
    found: dict[str, tuple[str, int]] = {}
    for m in re.finditer(r"\\begin\{(\w+\*?)\}|\\end\{(\w+\*?)\}|\\label\{([^}]*)\}", body):
        if m.group(1) in envs:
            counters[m.group(1)] += 1
            stack.append((m.group(1), counters[m.group(1)]))
        elif m.group(1) == "equation*":
            stack.append(("equation*", 0))
        elif m.group(2) in (*envs, "equation*"):
            stack.pop()
        elif m.group(3) and stack:
            found[m.group(3).split(":", 1)[-1].split(".", 1)[-1]] = stack[-1]
    tables = {k: n for k, (env, n) in found.items() if env == "table"}
    figures = {k: n for k, (env, n) in found.items() if env == "figure"}
    eqs = {k: n for k, (env, n) in found.items() if env == "equation"}
    assert tables == paper.TABLES
    assert figures == paper.FIGURES
    assert eqs == paper.EQUATIONS
    assert {k: n for k, (env, n) in found.items() if env == "thm"} == {
        k: v[1] for k, v in paper.THEOREMS.items() if v[0] == "Theorem"}
    assert counters["cor"] == 1 and counters["equation"] == max(paper.EQUATIONS.values())


def test_cite_numbers_labels_in_report_text():
    assert paper.cite("eq. QUADthMinc") == "eq. (37) [QUADthMinc]"
    assert paper.cite("Fig. syncLev6a and Table rhoKcomp") == "Fig. 2a [syncLev6] and Table 4 [rhoKcomp]"
    assert paper.cite("eqs. (r1), (r2), (r4)") == "eqs. (16) [r1], (17) [r2], (19) [r4]"
    assert paper.cite("(eq. gbseqdef).") == "(eq. (11) [gbseqdef])."
    assert paper.cite("Theorem ctheorythm") == "Theorem 1 [ctheorythm]"
    # labels that start with a digit (the tables of node parameters)
    assert paper.cite("Tables 6nodesTable and 5nodesTable") == "Tables 3 [6nodesTable] and 6 [5nodesTable]"
    assert paper.cite("Table 3 [6nodesTable] and Fig. 10 [FSC]") == "Table 3 [6nodesTable] and Fig. 10 [FSC]"
    assert paper.cite("the Table of contents, eq. (37) [QUADthMinc]") == "the Table of contents, eq. (37) [QUADthMinc]"
