"""One rung of the threshold ladder (`ladder.study`): the record, the names of the proven rungs
that other modules ask for, and the observed criterion's level in a certificate's terms."""

from __future__ import annotations

import dataclasses
from typing import Any

from hkbproof.ladder.observed import ETA_LEVEL, NOTIONS
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Box, Network
from hkbproof.status import Status

ETA = NOTIONS["eta"]
LOCKING = NOTIONS["lock"]
EPS_RUNG = f"QUAD: ε ≤ {ETA_LEVEL:.0%} of the box"
SOS_RUNG = f"sum of squares: ε ≤ {ETA_LEVEL:.0%} of the box"
SOS_PROVEN_RUNG = f"sum of squares, proven set: ε ≤ {ETA_LEVEL:.0%} of the box"
PROVEN_STEP = 1.25  # the ratio of the scales tried, upwards, for a proven box


@dataclasses.dataclass(frozen=True, kw_only=True)
class Rung:
    """One threshold: `scale` along the ray (None: not reached; 0.0: every scale tried), the
    strengths there, its status, the notion of synchrony it measures, the box it used."""

    method: str
    status: Status
    scale: float | None
    strengths: dict[str, float] | None
    notion: str
    box: dict[str, float] | None
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def strengths_at(direction: Coupling, s: float | None) -> dict[str, float] | None:
    """The coupling's strengths at scale s along the direction (None when s is None or 0)."""
    if s is None or s == 0:
        return None
    return {k: float(v) for k, v in direction.with_scale(s).strengths().items() if isinstance(v, (int, float))}


def eps_level(network: Network, box: Box) -> float:
    """The observed eta criterion's level in a certificate's terms: ETA_LEVEL of the box's largest
    state norm sqrt(N (p_M^2 + v_M^2))."""
    return ETA_LEVEL * box.largest_norm(network.N)
