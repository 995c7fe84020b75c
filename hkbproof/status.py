"""How strong a result is, in the same four words for every certificate hkbproof issues.

* `proven`: the conclusion follows from a theorem whose every hypothesis is proven here
  (exact or interval-arithmetic checks, never a sample, a simulation or a solver's status);
* `conditional`: it follows from hypotheses the user stated (e.g. given trajectory bounds),
  none of which the tool's own runs contradict;
* `estimate`: some hypothesis was estimated, not proven (a box read off one run, a spectrum
  of a large graph from residual-checked Lanczos), so the "bound" is an estimate of what a
  proof would give;
* `none`: nothing is certified (the program failed, a re-check failed, or a hypothesis was
  contradicted by the tool's own simulation).

A result is `certified` exactly when its status is proven or conditional; the Markdown, LaTeX
and JSON reports all print `status` and `certified` from here, and `--require-certificate`
exits 0 only then.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any, Literal

Status = Literal["proven", "conditional", "estimate", "none"]
Source = Literal["proven", "given", "estimated"]

MEANING: dict[Status, str] = {
    "proven": "every hypothesis is proven (theorem plus exact or interval-arithmetic checks)",
    "conditional": "valid under hypotheses the user stated, none contradicted by the tool's own runs",
    "estimate": "some hypothesis was estimated (a simulation, an unverified spectrum), not proven: an estimate, "
                "not a proof",
    "none": "nothing is certified",
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hypothesis:
    """One hypothesis of a certificate: how it is established (`source`) and, if the tool's
    own runs contradict it, how (`contradicted`, e.g. "node 3 left the box at t = 12.4 s")."""

    name: str
    source: Source
    detail: str
    contradicted: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def status_of(holds: bool, hypotheses: Iterable[Hypothesis]) -> Status:
    """The status of a conclusion that `holds` (its checks passed) under `hypotheses`."""
    hyps = list(hypotheses)
    if not holds or any(h.contradicted for h in hyps):
        return "none"
    sources = {h.source for h in hyps}
    if "estimated" in sources:
        return "estimate"
    if "given" in sources:
        return "conditional"
    return "proven"


def is_certified(status: Status) -> bool:
    return status in ("proven", "conditional")


def describe(status: Status) -> str:
    """'proven (every hypothesis is proven ...)' for reports."""
    return f"{status} ({MEANING[status]})"
