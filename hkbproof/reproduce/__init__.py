"""The paper's tables, figures and stated numbers as named recipes (`hkbproof reproduce`).

A recipe takes a `Context` (output folder, quick or full settings, a cache of simulations
shared between recipes) and returns a `Section`: report blocks, the figures it wrote, its
data, and one `Verdict` per statement of the paper it checks.  `run` executes recipes in
order and `reproduction_document` assembles them with a summary table of every verdict.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

from hkbproof import progress
from hkbproof.errors import InputError
from hkbproof.io import load_network
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Entrainment
from hkbproof.report import FORMATS, publish
from hkbproof.report.document import Block, Document, Heading, Paragraph, Table
from hkbproof.simulation.experiment import SimulationResult, run_simulation

VerdictKind = Literal["reproduced", "reproduced qualitatively", "not reproduced", "paper is wrong", "beyond the paper"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Verdict:
    """One stated result of the paper against ours."""

    item: str
    paper: str
    ours: str
    verdict: VerdictKind
    reason: str = ""

    def to_dict(self) -> dict[str, str]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Section:
    name: str
    title: str
    blocks: tuple[Block, ...]
    verdicts: tuple[Verdict, ...] = ()
    figures: tuple[str, ...] = ()  # file names written into figures/ (PNG; PDF beside)
    files: tuple[str, ...] = ()  # other files written, relative to the output folder
    data: dict[str, Any] = dataclasses.field(default_factory=dict)
    cpu_s: float | None = None  # the recipe's CPU time (simulations it shares with earlier recipes: theirs)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "title": self.title, "figures": list(self.figures), "files": list(self.files),
                "verdicts": [v.to_dict() for v in self.verdicts], "data": self.data, "cpu_s": self.cpu_s}


@dataclasses.dataclass(kw_only=True)
class Context:
    """What recipes share: where to write, how thorough to be, and simulations already run."""

    out_dir: Path
    quick: bool = False
    _cache: dict[tuple[Any, ...], SimulationResult] = dataclasses.field(default_factory=dict)

    @property
    def T(self) -> float:
        return 200.0  # the paper's duration everywhere; --quick coarsens grids, not records

    def simulate(self, preset: str, coupling: Coupling, entrainment: Entrainment | None = None) -> SimulationResult:
        key = (preset, coupling, entrainment)
        if key not in self._cache:
            net = load_network(preset).replace(coupling=coupling, entrainment=entrainment)
            self._cache[key] = run_simulation(net, T=self.T)
        return self._cache[key]

    def publish(self, stem: str, build: Callable[[Mapping[str, str]], Document], data: dict[str, Any],
                figures: Mapping[str, Callable[[Path], None]]) -> tuple[str, ...]:
        """Write a command's full report beside the reproduction; returns the files written."""
        publish(build, data, figures, self.out_dir, stem)
        return (*(f"{stem}.{ext}" for ext in FORMATS), *(f"{n}.{ext}" for n in figures for ext in ("png", "pdf")))

    def figure(self, name: str) -> Path:
        """Path stem for a figure; the drawing function adds .png and .pdf."""
        return self.out_dir / "figures" / name


def verdict_for(flags: Iterable[bool]) -> VerdictKind:
    """'reproduced' if every case agrees with the paper, 'qualitatively' if some do."""
    f = list(flags)
    return "reproduced" if all(f) else ("reproduced qualitatively" if any(f) else "not reproduced")


Recipe = Callable[[Context], Section]
RECIPES: dict[str, Recipe] = {}

# the paper's order: modelling results, entrainment, convergence analysis, numerical validation
ORDER = ("syncLev6", "rhoKcomp", "dyadSynch", "node5_scan", "rhoG_coupStr_FSC", "rhoG_coupStr_PSC",
         "rhoG_coupStr_HKB", "rhoG_coupStr_PSC_HKB", "rhoEplotFSC", "rhoGzetaComp", "theorem1", "corollary",
         "FSC5", "eta5", "provenBounds", "peopleCouplings", "thresholdLadder", "hkbTransition", "fitIdentifiability")


def recipe(name: str) -> Callable[[Recipe], Recipe]:
    def register(fn: Recipe) -> Recipe:
        RECIPES[name] = fn
        return fn

    return register


def _load_recipes() -> None:
    # importing the modules registers their recipes, in the paper's order
    from hkbproof.reproduce import (  # noqa: F401
        analysis,
        beyond,
        fitting,
        ladders,
        simulations,
        sweeps,
        transition,
        validation,
    )


def recipe_names() -> list[str]:
    _load_recipes()
    return sorted(RECIPES, key=lambda n: ORDER.index(n) if n in ORDER else len(ORDER))


def run(ctx: Context, only: Iterable[str] | None = None) -> list[Section]:
    """Run the chosen recipes (all by default) in registry order (each a `progress.step`)."""
    names = recipe_names()
    chosen = list(only) if only else names
    unknown = [n for n in chosen if n not in RECIPES]
    if unknown:
        raise InputError(f"`only` {unknown[0]}: unknown recipe (known: {', '.join(names)})")
    sections = []
    for k, name in enumerate(n for n in names if n in chosen):
        progress.step(f"recipe {name}", k + 1, len(chosen))
        start = time.process_time()
        section = RECIPES[name](ctx)
        sections.append(dataclasses.replace(section, cpu_s=time.process_time() - start))
    return sections


def verdict_table(verdicts: Iterable[Verdict]) -> Table:
    rows = tuple((v.item, v.paper, v.ours, v.verdict + (f": {v.reason}" if v.reason else "")) for v in verdicts)
    return Table(("item", "paper", "ours", "verdict"), rows)


VERDICTS_DEFINED = (
    "Verdicts. **reproduced**: a printed number agrees within 0.05 (the paper prints ρ to two digits and leaves "
    "its phase conventions unstated) or to its last printed digit for a constant ($\\lambda_2$, $\\bar M$); a "
    "trend holds in every case tested (at least 90 % of steps, 0.02 allowed for noise); an \"≈ x\" claim falls "
    "in the band the row names (≈ 0.9: at least 0.85; ≈ 2: at most 2.5). **reproduced qualitatively**: the "
    "direction or ordering holds but a number misses that tolerance, or the claim holds in some cases only. "
    "**not reproduced**: our computation contradicts the claim. **paper is wrong**: a proof, an exact "
    "computation or a counter-example shows the statement false. **beyond the paper**: a result the paper does "
    "not state. Every threshold names the box it was computed on."
)


def reproduction_document(title: str, intro: str, sections: list[Section]) -> Document:
    """Summary of every verdict, then each section in full."""
    all_verdicts = [v for s in sections for v in s.verdicts]
    counts: dict[str, int] = {}
    for v in all_verdicts:
        counts[v.verdict] = counts.get(v.verdict, 0) + 1
    blocks: list[Block] = [Paragraph(intro)]
    if all_verdicts:
        blocks += [Heading("Summary"),
                   Paragraph("; ".join(f"{n} {k}" for k, n in counts.items()) + "."),
                   Paragraph(VERDICTS_DEFINED),
                   verdict_table(all_verdicts)]
    for s in sections:
        blocks += [Heading(s.title), *s.blocks]
    return Document(title=title, blocks=tuple(blocks))
