"""Where a certificate's box of states comes from: the one place that decides it for every
engine (QUAD's hypothesis 4, the contraction analysis's z1max, z2max).

`choose_box(network, mode, run)` with `mode`

* `(p_M, v_M)`: given by the user (status conditional at best);
* `"proven"`: `bounds.prove.prove_bounds`, a forward-invariant set whose box holds for every
  initial condition in the set (status proven when x0 lies inside); `BoundsNotProven` if
  no method proves one;
* `"simulated"`: the sup over nodes and time of one run from x0 (status estimate);
* `"auto"` (the default): proven if a proof is found (tried for up to AUTO_PROVE_MAX_NODES
  nodes), else simulated, saying why the proof was not used.  (QUAD's `quad.study.quad_study`
  also falls back to the run's box when the proven box is too loose for a certificate and the
  run's box gives one: an estimate, labelled as one.)

The choice records the simulated sup beside the proven box, so that reports can show how
tight the proof is."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, Literal

from hkbproof.errors import BoundsNotProven, InputError
from hkbproof.model.network import Box, Network
from hkbproof.simulation.integrate import Trajectory, trajectory_bounds
from hkbproof.status import Source

if TYPE_CHECKING:
    from hkbproof.bounds.prove import ProvenBounds

BoxMode = Literal["auto", "proven", "simulated"] | tuple[float, float]
MODES = ("auto", "proven", "simulated")
AUTO_PROVE_MAX_NODES = 200  # above this `auto` does not try the proof (minutes per attempt)


@dataclasses.dataclass(frozen=True, kw_only=True)
class BoxChoice:
    """The box, how it was obtained (`source`, `detail` for the report), the proof when there
    is one, the sup of the run from x0 (`simulated`, None without a run), and when `auto` fell
    back to the simulation the reason the proof was not used (`proof_failed`)."""

    box: Box
    source: Source
    detail: str
    proof: ProvenBounds | None = None
    simulated: tuple[float, float] | None = None
    proof_failed: str | None = None

    @classmethod
    def given(cls, box: Box, detail: str = "given by the user") -> BoxChoice:
        """A box the user states: a certificate on it is conditional at best."""
        return cls(box=box, source="given", detail=detail)

    @property
    def x0_inside(self) -> bool | None:
        """Does the proven set contain the network's x0 (None without a proof)?"""
        return None if self.proof is None else self.proof.contains_x0

    def to_dict(self) -> dict[str, Any]:
        sim = None if self.simulated is None else {"p_M": self.simulated[0], "v_M": self.simulated[1]}
        return {"p_M": self.box.x1_max, "v_M": self.box.x2_max, "source": self.source, "detail": self.detail,
                "simulated": sim, "x0_inside": self.x0_inside, "proof_failed": self.proof_failed,
                "method": None if self.proof is None else self.proof.method}


def _proof_detail(proof: ProvenBounds, network: Network) -> str:
    inside = "x0 lies inside it" if proof.contains_x0 else "x0 does NOT lie inside it"
    return (f"{proof.method}, re-checked in interval arithmetic: every trajectory from the forward-invariant set "
            f"of `hkbproof bounds` at {network.coupling.describe()} stays in the box; {inside}")


def choose_box(network: Network | None, mode: BoxMode, run: Trajectory | None) -> BoxChoice:
    """The box for `network` under its own coupling (see the module docstring); `run` is the
    tool's run from x0 at that coupling (None: no simulation, then the mode must not need one;
    `network` may be None only for a given box)."""
    simulated = None if run is None else trajectory_bounds(run)
    if isinstance(mode, tuple):
        return dataclasses.replace(BoxChoice.given(Box(x1_max=mode[0], x2_max=mode[1])), simulated=simulated)
    if mode not in MODES:
        raise InputError(f"bounds: expected one of {', '.join(MODES)} or (p_M, v_M), got {mode!r}")
    if network is None:
        raise ValueError("choose_box: only a given box needs no network")
    failed = None
    from hkbproof.bounds import common, parallelogram
    from hkbproof.bounds.prove import PROVE_MAX_NODES

    shared = common.applies(network) or parallelogram.applies(network) is None
    if mode == "proven" and network.N > PROVE_MAX_NODES and not shared:
        raise InputError(f"bounds proven: the proof runs node by node (about 0.25 s of CPU per node) and is "
                         f"attempted up to {PROVE_MAX_NODES} nodes, this network has {network.N} (beyond that only "
                         "full-state coupling and partial-state coupling with c1, c2 > 0 have a proof, one set for "
                         "every node); give --bounds P,V")
    if mode == "proven" or (mode == "auto" and network.N <= AUTO_PROVE_MAX_NODES):
        from hkbproof.bounds.prove import prove_bounds

        proof = prove_bounds(network)
        if proof.proven and proof.box is not None and proof.contains_x0:
            return BoxChoice(box=proof.box, source="proven",
                             detail=_proof_detail(proof, network), proof=proof, simulated=simulated)
        failed = proof.reason or "the proven set does not contain x0"
        if mode == "proven":
            raise BoundsNotProven(f"no trajectory bounds could be proven ({failed}); give --bounds P,V or simulated")
    elif mode == "auto":
        failed = f"not attempted for N = {network.N} > {AUTO_PROVE_MAX_NODES} nodes (ask for it with proven)"
    if simulated is None:
        raise ValueError("choose_box: a simulated box needs the run from x0")
    assert run is not None  # simulated is None exactly when run is
    detail = (f"read off one simulation from x0 at {network.coupling.describe()} over [0, {run.duration:g}) s "
              "(max |x_i1|, max |x_i2| over nodes and time): an estimate")
    if failed:
        detail += f"; no proven box ({failed})"
    return BoxChoice(box=Box(x1_max=simulated[0], x2_max=simulated[1]), source="estimated", detail=detail,
                     simulated=simulated, proof_failed=failed)
