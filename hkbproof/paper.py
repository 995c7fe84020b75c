"""The numbers Alderisio, Bardy & di Bernardo publish, transcribed once, with their labels,
and the paper's own numbering of its equations, tables, figures and theorems.

Used as test oracles (tests/test_paper.py) and printed beside ours in the reports.  Node and
participant indices are 1-based as in the paper; dyadic tables hold the upper triangle.
Reports cite the paper as a reader of the published PDF sees it, "eq. (37) [QUADthMinc]":
`eq`, `table`, `fig` and `thm` give that text from the LaTeX label.  The numbers below were
counted from the order of the environments in the paper's LaTeX source (equation, table and
figure counters, and one counter per theorem style); tests/test_paper.py recounts them."""

from __future__ import annotations

import re

import numpy as np

from hkbproof.model.couplings import Coupling, FullState, HKBCoupling, NoCoupling, PartialState

# Table rhoKcomp: rho_k on paper-6 (complete graph, T = 200 s), per coupling.
RHO_K = {
    "NC": (0.42, 0.38, 0.45, 0.41, 0.33, 0.36),
    "FSC": (0.95, 0.92, 0.98, 0.98, 0.33, 0.98),
    "PSC": (0.93, 0.94, 0.95, 0.96, 0.33, 0.97),
    "HKB": (0.97, 0.96, 0.97, 0.98, 0.49, 0.98),
}

# The couplings of Table rhoKcomp and Fig. syncLev6.
COUPLINGS: dict[str, Coupling] = {
    "NC": NoCoupling(),
    "FSC": FullState(c=0.15),
    "PSC": PartialState(c1=0.15, c2=0.15),
    "HKB": HKBCoupling(a=-1.0, b=-1.0, c=0.15),
}


EQUATIONS = {
    "hkbInternalDynamics": 4, "gsldc": 5, "gsipvc": 6, "gshkbc": 7, "networkeq": 8, "gbseqdef": 11, "r1": 16,
    "r2": 17, "r3": 18, "r4": 19, "hkbExtSig": 21, "entrIndexHKB": 22, "ContrDef": 23, "coupStrenCT2": 24,
    "jacVS": 27, "coupStrenCT": 30, "coupStrenCT3": 31, "qvflc": 33, "QUADthMinc": 37, "QUADthErrBound": 38,
    "cbarQuad": 39, "enormQuad": 40, "hquadineq": 42, "qvfgf": 44, "boundM": 46,
}
TABLES = {"rhoKcompRC": 1, "dyadSynchRC": 2, "6nodesTable": 3, "rhoKcomp": 4, "dyadSynch": 5, "5nodesTable": 6}
FIGURES = {
    "rockChSim": 1, "syncLev6": 2, "rhoG_coupStr_FSC": 3, "rhoG_coupStr_PSC": 4, "rhoG_coupStr_HKB": 5,
    "rhoG_coupStr_PSC_HKB": 6, "rhoEplotFSC": 7, "rhoGzetaComp": 8, "topology": 9, "FSC": 10, "eta": 11,
    "gsCompNum": 12,
}
THEOREMS = {"ctheorythm": ("Theorem", 1), "qvflcthm": ("Theorem", 2), "corollary": ("Corollary", 1)}


def eq(label: str) -> str:
    """'eq. (37) [QUADthMinc]'."""
    return f"eq. ({EQUATIONS[label]}) [{label}]"


def table(label: str) -> str:
    return f"Table {TABLES[label]} [{label}]"


def fig(label: str, panel: str = "") -> str:
    """'Fig. 2a [syncLev6]' (panel 'a')."""
    return f"Fig. {FIGURES[label]}{panel} [{label}]"


def thm(label: str) -> str:
    kind, number = THEOREMS[label]
    return f"{kind} {number}" + ("" if label == "corollary" else f" [{label}]")


_KINDS = r"eqs?\.|Tables?|Figs?\.|Theorem"
_LIST = r"\(?[A-Za-z0-9][\w.]*\)?(?:(?:, | and | or |/)(?!(?:" + _KINDS + r")\b)\(?[A-Za-z0-9][\w.]*\)?)*"
_CITE = re.compile(r"\b(" + _KINDS + ") (" + _LIST + ")")


def _one(kind: str, label: str) -> str | None:
    """The numbered citation of one label, or None if it is not one of the paper's labels."""
    bare = label.strip("()")
    if kind.startswith("eq"):
        return f"({EQUATIONS[bare]}) [{bare}]" if bare in EQUATIONS else None
    if kind.startswith("Table"):
        return f"{TABLES[bare]} [{bare}]" if bare in TABLES else None
    if kind.startswith("Fig"):
        if bare in FIGURES:
            return f"{FIGURES[bare]} [{bare}]"
        if bare[-1:] in ("a", "b") and bare[:-1] in FIGURES:
            return f"{FIGURES[bare[:-1]]}{bare[-1]} [{bare[:-1]}]"
        return None
    return f"{THEOREMS[bare][1]} [{bare}]" if bare in THEOREMS and bare != "corollary" else None


def cite(text: str) -> str:
    """Rewrite citations by LaTeX label into the published numbering: "eq. QUADthMinc" ->
    "eq. (37) [QUADthMinc]", "Fig. syncLev6a" -> "Fig. 2a [syncLev6]", "Table rhoKcomp" ->
    "Table 4 [rhoKcomp]", also in lists ("eqs. r1, r2 and r3").  Text already numbered, and
    words that are not the paper's labels, are left alone.  The renderers apply it to every
    report, so a label is numbered the same way everywhere."""
    def repl(m: re.Match[str]) -> str:
        kind, body = m.group(1), m.group(2)
        parts = re.split(r"(, | and | or |/)", body)
        out = []
        for k, part in enumerate(parts):
            if k % 2:
                out.append(part)
                continue
            core = part.rstrip(".")
            if core.endswith(")") and not core.startswith("("):  # the close of an outer parenthesis
                core = core[:-1]
            numbered = _one(kind, core)
            out.append(part if numbered is None else numbered + part[len(core):])
        return f"{kind} " + "".join(out)

    return _CITE.sub(repl, text)


def default_coupling(kind: str) -> Coupling:
    """The paper's coupling of this kind (Table rhoKcomp): what a command uses when the user
    names a kind but no strength."""
    return next(c for c in COUPLINGS.values() if c.kind == kind)


# Fig. syncLev6a, in the text: "approximately 0.4" uncoupled, "approximately 0.9" coupled.
RHO_G_MEAN_STATED = {"NC": 0.4, "FSC": 0.9, "PSC": 0.9, "HKB": 0.9}


def _upper(rows: list[list[float]]) -> np.ndarray:
    """A 6x6 symmetric matrix with unit diagonal from the paper's upper-triangle rows."""
    n = len(rows) + 1
    m = np.eye(n)
    for i, row in enumerate(rows):
        m[i, i + 1:] = row
    return np.triu(m) + np.triu(m, 1).T


# Table dyadSynch: rho_d on paper-6 with FSC c = 0.15.
RHO_DYADIC_FSC = _upper([
    [0.91, 0.98, 0.94, 0.38, 0.98],
    [0.92, 0.96, 0.43, 0.93],
    [0.97, 0.39, 0.99],
    [0.40, 0.98],
    [0.41],
])

# Tables rhoKcompRC and dyadSynchRC: rocking-chair experiments of Richardson et al. (2012),
# experimental data the paper shows beside its simulations (participant 6 struggles).
RHO_K_ROCKING = {"EC": (0.36, 0.34, 0.30, 0.35, 0.34, 0.40), "EO": (0.95, 0.92, 0.95, 0.88, 0.67, 0.37)}
RHO_G_ROCKING = {"EC": 0.36, "EO": 0.80}
RHO_DYADIC_ROCKING_EO = _upper([
    [0.87, 0.86, 0.81, 0.63, 0.19],
    [0.85, 0.78, 0.59, 0.21],
    [0.82, 0.61, 0.21],
    [0.50, 0.18],
    [0.14],
])

# Sec. Numerical validation (paper-5).
QUAD_NETWORK = "paper-5"  # the preset of that section's network (Table 6)
QUAD_EXAMPLE = {
    "lambda2": 0.4112, "p_M": 2.6, "v_M": 0.96, "M_bar": 7.6, "P11": 0.077, "P22": 0.077,
    "W11": 0.001, "W22": 0.045, "c_bar": 1.4211, "c_sync": 1.45, "c_small": 0.07, "eps_small": 2.0,
}

# Fig. rhoGzetaComp: the three entrainment signals (omega_zeta, A_zeta).
ENTRAINMENT_SIGNALS = ((0.1, 0.1), (0.3, 0.2), (0.5, 0.3))
