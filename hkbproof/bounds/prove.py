"""Trajectory bounds proven: a forward-invariant set of network states, and the box (p_M, v_M)
it implies, so that no certificate has to read its box off a simulation.

`prove_bounds(network)` tries, in order,

1. the node-wise small gain (`bounds.node`, re-checked by `bounds.check`): an ellipse per
   node, robustly invariant for every input its neighbours can produce from their own
   ellipses; their product is forward invariant (THEOREM_NODEWISE);
2. for a linear coupling, a network function of sum type with node sets inside it
   (`bounds.network`, re-checked by `bounds.network_check`): needed when the coupling is so
   strong that each node follows its neighbours and the node-wise loop gain reaches 1
   (THEOREM_NETWORK);
3. for a coupling of the velocities alone (HKB with a, b <= 0) on a symmetric graph of up to
   six nodes, a network energy whose coupling only dissipates, inside the velocity strip, with
   a sum-of-squares certificate checked exactly (`bounds.energy`, `verified.sos`; THEOREM_ENERGY);
4. for full-state coupling on any graph, one ellipse for every node (`bounds.common`,
   THEOREM_COMMON): one interval check whatever the size, tried first above COMMON_FIRST_ABOVE
   nodes and alone above PROVE_MAX_NODES (where 1-2 would take hours);
5. for partial-state coupling (c1, c2 > 0) on any graph, one parallelogram for every node
   (`bounds.parallelogram`, THEOREM_PARALLELOGRAM): looser than 1 where 1 closes, but it holds
   at every strength on the coupling's ray, so the strong couplings where 1 fails keep a proof.

Beside them, for every coupling that aligns velocities (FSC, HKB with a, b <= 0), the velocity
strip of `bounds.strip` (THEOREM_STRIP): a proven v_M on any graph, without position bounds.
It tightens the box of a proven set (the intersection of forward-invariant sets is forward
invariant) and stands on its own where no set is proven (HKB on `paper-6`).

A box is returned only when every inequality the argument uses has been re-proven in
interval arithmetic; otherwise `proven` is False, `box` None and `reason` says why.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hkbproof.bounds.check import NodeCheck, box_upper, check_nodewise, inside_set, quadratic_ball
from hkbproof.bounds.common import METHOD as COMMON
from hkbproof.bounds.common import contains_all, prove_common
from hkbproof.bounds.energy_set import METHOD as ENERGY
from hkbproof.bounds.energy_set import EnergyCertificate, EnergySet
from hkbproof.bounds.node import search_nodewise
from hkbproof.bounds.parallelogram import METHOD as PARALLELOGRAM
from hkbproof.bounds.parallelogram import Parallelogram, prove_parallelogram
from hkbproof.bounds.sets import Ellipse, NetworkCertificate, NetworkQuadratic, is_hkb, node_data
from hkbproof.bounds.strip import VelocityStrip, prove_strip
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Box, Network
from hkbproof.verified.intervals import arb

NODEWISE = "node-wise small gain"
# above this the node-wise and network proofs are refused at once: their searches and interval
# re-checks run node by node (0.24 s of CPU per node measured at 300 nodes: 40 min for 10^4)
PROVE_MAX_NODES = 2000
COMMON_FIRST_ABOVE = 200  # nodes: above this the common ellipse (fsc) is tried before the node-wise sets
NETWORK = "network function with node sets"

THEOREM_NODEWISE = (
    "Let every node i have a set K_i = {W_i <= r_i} (W_i continuously differentiable) such that dW_i/dt < 0 at "
    "every point of {W_i = r_i} for every input that the neighbours can produce while x_j is in K_j for every "
    "neighbour j and |zeta| <= A. Then the product K = K_1 x ... x K_N is forward invariant. Proof (first exit): "
    "let x(0) be in K and suppose the trajectory leaves K; let t* = sup{t : x(s) in K for all s in [0, t]} (finite, "
    "and x(t*) is in K, K being closed). Some node i has W_i(x_i(t*)) = r_i and W_i(x_i(t)) > r_i at times t > t* "
    "arbitrarily close to t*. At t* every neighbour is in its set, so the input of node i is admissible and "
    "dW_i/dt < 0 at t*: W_i(x_i(t)) < r_i on some (t*, t* + h). The nodes whose W_j(x_j(t*)) < r_j stay below "
    "r_j on a neighbourhood of t* by continuity, so x stays in K on (t*, t* + h), contradicting the definition of "
    "t*. The strict inequality on the boundary is what the argument needs (a non-strict one lets a node graze its "
    "boundary while a neighbour leaves).")

THEOREM_NETWORK = (
    "Let K = {V <= R} and {W_i <= r_i for all i} with V = sum_i N_i x_i^T P x_i and W_i = x_i^T P x_i. If "
    "dV/dt < 0 at every point of K with V = R, and dW_i/dt < 0 at every point of K with W_i = r_i, then K is "
    "forward invariant. Proof: as for the product, at the first exit time t* every constraint that is active "
    "(V = R, or W_i = r_i) has a strictly negative derivative there, because the state is in K at t* (the "
    "hypotheses are only needed on K), and every inactive one stays satisfied by continuity; so the trajectory "
    "is in K on some (t*, t* + h), a contradiction. On {V = R} the derivative is bounded by a sum of node terms "
    "(the coupling enters as -2 x^T (L (x) M) x <= -2 lambda_2 sum_i N_i (x_i - xbar)^T M (x_i - xbar)); on "
    "{W_i = r_i} the neighbours' input is bounded using both their sets and what V <= R leaves them: "
    "sum_{j != i} N_j W_j <= R - N_i r_i.")


@dataclasses.dataclass(frozen=True, kw_only=True)
class NodeBound:
    """One node's part of the result: its set (None when only a network set bounds it), the
    box it implies (None when nothing is proven), the bound (|w1|, |w2|) of its neighbours'
    input, and the rigorous re-check of its boundary condition."""

    id: Any
    set: Ellipse | None
    box: Box | None
    input_bound: tuple[float, float] | None
    check: NodeCheck | None

    def to_dict(self) -> dict[str, Any]:
        box = self.box
        return {"id": self.id, "W": None if self.set is None else self.set.formula(),
                "level": None if self.set is None else self.set.level,
                "p_max": None if box is None else box.x1_max, "v_max": None if box is None else box.x2_max,
                "input_bound": None if self.input_bound is None else list(self.input_bound),
                "check": None if self.check is None else self.check.to_dict()}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProvenBounds:
    """A proven forward-invariant set of network states, or why there is none.

    The set is the product of the node sets (`nodes[i].set`), intersected with `network_set`
    when there is one and with the velocity strip `strip` when there is one.  `box` (p_M, v_M,
    the largest of the node boxes) bounds every trajectory that starts in the set, for all
    t >= 0; it is None unless `proven`.  `strip` may be proven when the box is not: then it
    bounds the velocities alone (`velocity_bound`)."""

    proven: bool
    method: str
    coupling: Coupling
    box: Box | None
    reason: str | None
    nodes: tuple[NodeBound, ...]
    network_set: NetworkQuadratic | EnergySet | Parallelogram | None = None
    certificate: NetworkCertificate | EnergyCertificate | None = None
    checks: tuple[tuple[str, bool, str], ...] = ()
    history: tuple[tuple[float, float], ...] = ()
    attempts: tuple[tuple[str, str], ...] = ()
    contains_x0: bool = False
    strip: VelocityStrip | None = None

    @property
    def velocity_bound(self) -> float | None:
        """A proven v_M: the box's, or the strip's when no box is proven."""
        return self.box.x2_max if self.box is not None else None if self.strip is None else self.strip.bound

    def __post_init__(self) -> None:
        if self.proven != (self.box is not None) or self.proven == (self.reason is not None):
            raise ValueError("ProvenBounds: a box exactly when proven, a reason exactly when not")

    def node_corners(self) -> np.ndarray:
        """(N, 2): each node's proven |x1|, |x2| bounds (only for a proven result)."""
        boxes = [nb.box for nb in self.nodes]
        if not self.proven or any(b is None for b in boxes):
            raise ValueError("ProvenBounds.node_corners: nothing is proven")
        return np.array([b.corner for b in boxes if b is not None])

    def node_ellipses(self) -> np.ndarray | None:
        """(N, 4): each node's proven ellipse (q11, q12, q22, level), or None unless every node
        has one (a proven result only).  The node's state lies in its ellipse and in its box
        (`node_corners`), which may cut the ellipse (a velocity strip)."""
        sets = [nb.set for nb in self.nodes]
        if not self.proven or any(s is None for s in sets):
            return None
        return np.array([[s.q11, s.q12, s.q22, s.level] for s in sets if s is not None])

    def contains(self, x: np.ndarray) -> bool:
        """Is the network state x (N, 2) in the proven invariant set?  False when nothing is proven."""
        x = np.asarray(x, dtype=float)
        return self.proven and x.shape == (len(self.nodes), 2) and self.level_ratio(x) <= 1.0

    def level_ratio(self, x: np.ndarray) -> float:
        """The largest value / level over the proven constraints (node sets, network set,
        strip) at the states x (..., N, 2): at most 1 exactly where every state of x lies in
        the proven set, or in the strip when only the strip is proven; nan when nothing is."""
        x = np.asarray(x, dtype=float)
        ratios = [float(np.max(nb.set.value(x[..., k, :]))) / nb.set.level
                  for k, nb in enumerate(self.nodes) if nb.set is not None]
        if self.network_set is not None:
            ratios.append(float(np.max(self.network_set.value(x))) / self.network_set.level)
        if self.strip is not None:
            ratios.append(float(np.max(np.abs(x[..., 1]))) / self.strip.bound)
        return max(ratios, default=float("nan"))

    def to_dict(self) -> dict[str, Any]:
        ns = self.network_set
        return {
            "proven": self.proven,
            "status": "proven" if self.proven else "none",
            "method": self.method,
            "coupling": self.coupling.to_dict(),
            "box": None if self.box is None else {"p_M": self.box.x1_max, "v_M": self.box.x2_max},
            "reason": self.reason,
            "set": " intersected with ".join([*(["product of the node sets"] if any(n.set for n in self.nodes) else []),
                                              *(["network_set"] if ns else []),
                                              *(["velocity_strip"] if self.strip else [])]) if self.proven else None,
            "nodes": [n.to_dict() for n in self.nodes],
            "network_set": None if ns is None else ns.to_dict(),
            "certificate": None if self.certificate is None else self.certificate.to_dict(),
            "checks": [{"claim": c, "passed": ok, "detail": d} for c, ok, d in self.checks],
            "iteration_boxes": [list(h) for h in self.history],
            "attempts": [{"method": m, "reason": r} for m, r in self.attempts],
            "contains_x0": self.contains_x0,
            "velocity_strip": None if self.strip is None else self.strip.to_dict(),
        }


def input_bounds(network: Network, sets: tuple[Ellipse, ...]) -> list[tuple[float, float] | None]:
    """Per node, (max |w1|, max |w2|) of the neighbours' input w_i = (1/N_i) sum_j a_ij Gamma x_j
    (+ zeta) over the neighbours' sets: support functions (floats, for the report); for HKB
    the interval range of u_i2 over the node's box and its neighbours' boxes."""
    from hkbproof.bounds.node import split_at_zero
    from hkbproof.verified.rounded import Rounded

    gam = network.coupling.gamma()
    out: list[tuple[float, float] | None] = []
    for nd in node_data(network):
        if gam is not None:
            b = [sum(w * float(np.sqrt(sets[j].level * row @ np.linalg.solve(sets[j].Q, row)))
                     for j, w in zip(nd.neighbours, nd.weights, strict=True)) for row in gam]
            out.append((float(b[0]), float(b[1] + nd.amplitude)))
            continue
        p, v = sets[nd.index].box()
        u2 = Rounded.of(0.0)
        for j, w in zip(nd.neighbours, nd.weights, strict=True):
            pj, vj = sets[j].box()
            d2 = Rounded.between(-v - vj, v + vj)
            d1s = split_at_zero(Rounded.between(-p - pj, p + pj))
            pieces = [network.coupling.edge_response(d1, d2)[1] for d1 in d1s]
            u2 = u2 - w * Rounded.between(min(float(q.lo) for q in pieces), max(float(q.hi) for q in pieces))
        out.append((0.0, max(abs(float(u2.lo)), abs(float(u2.hi))) + nd.amplitude))
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class Failure:
    """Why one method proved nothing, and the boxes its iteration went through (if any)."""

    method: str
    reason: str
    history: tuple[tuple[float, float], ...] = ()


def _box(nodes: tuple[NodeBound, ...]) -> Box:
    boxes = [n.box for n in nodes if n.box is not None]
    return Box(x1_max=max(b.x1_max for b in boxes), x2_max=max(b.x2_max for b in boxes))


def _set_box(s: Ellipse) -> Box:
    """The box of a proven node set: its half-widths sqrt(level (Q^-1)_kk) in arb, rounded up
    (`Ellipse.box` rounds to nearest, and det Q cancels for elongated ellipses)."""
    p, v = box_upper(s)
    return Box(x1_max=p, x2_max=v)


def _nodewise(network: Network, contain_x0: bool) -> ProvenBounds | Failure:
    found = search_nodewise(network, contain_x0=contain_x0)
    if found.sets is None:
        return Failure(method=NODEWISE, reason=str(found.reason), history=found.history)
    checks = check_nodewise(network, found.sets)
    inputs = input_bounds(network, found.sets)
    nodes = tuple(NodeBound(id=network.node_ids[k], set=s, box=_set_box(s), input_bound=inputs[k], check=checks[k])
                  for k, s in enumerate(found.sets))
    rows = tuple((f"node {c.node!r} boundary condition", c.ok, f"{c.detail} ({c.cells} cells)") for c in checks)
    failed = [c for c in checks if not c.ok]
    if failed:
        return Failure(method=NODEWISE, reason=f"the rigorous re-check failed for node {failed[0].node!r}: "
                                               f"{failed[0].detail}", history=found.history)
    inside = all(inside_set(s, network.x0[k]) for k, s in enumerate(found.sets))
    return ProvenBounds(proven=True, method=NODEWISE, coupling=network.coupling, box=_box(nodes), reason=None,
                        nodes=nodes, checks=rows, history=found.history, contains_x0=inside)


def _common(network: Network, contain_x0: bool) -> ProvenBounds | Failure:
    found = prove_common(network, contain_x0)
    if isinstance(found, str):
        return Failure(method=COMMON, reason=found)
    ell, check = found
    box = _set_box(ell)
    nodes = tuple(NodeBound(id=i, set=ell, box=box, input_bound=None, check=None) for i in network.node_ids)
    rows = ((f"one ellipse {ell.formula()} <= {ell.level:.6g} for all {network.N} nodes: the own field (parameters "
             "as intervals over the nodes) has dW/dt < 0 on its level curve", check.ok,
             f"{check.detail} ({check.cells} cells)"),
            ("the coupling cannot raise W_i at the boundary (Gamma = c I, E convex: THEOREM_COMMON)", True,
             network.coupling.describe()))
    return ProvenBounds(proven=True, method=COMMON, coupling=network.coupling, box=box, reason=None, nodes=nodes,
                        checks=rows, contains_x0=contains_all(ell, np.asarray(network.x0, dtype=float)))


def _parallelogram(network: Network, contain_x0: bool) -> ProvenBounds | Failure:
    found = prove_parallelogram(network, contain_x0)
    if isinstance(found, str):
        return Failure(method=PARALLELOGRAM, reason=found)
    pi, detail, cells = found
    p, v = pi.node_box()
    box = Box(x1_max=p, x2_max=v)
    nodes = tuple(NodeBound(id=i, set=None, box=box, input_bound=None, check=None) for i in network.node_ids)
    rows = ((f"one parallelogram {pi.formula()} <= 1 for all {network.N} nodes: the own field points into it on "
             "its faces z = c1 x1 + c2 x2 = ±Z", True, f"{detail} ({cells} cells)"),
            ("the coupling cannot push a node out (diffusive in z, absent from x1': THEOREM_PARALLELOGRAM)", True,
             network.coupling.describe()))
    return ProvenBounds(proven=True, method=PARALLELOGRAM, coupling=network.coupling, box=box, reason=None,
                        nodes=nodes, network_set=pi, checks=rows,
                        contains_x0=pi.contains_exactly(np.asarray(network.x0, dtype=float)))


def _network(network: Network, contain_x0: bool) -> ProvenBounds | Failure:
    from hkbproof.bounds.network import search_network
    from hkbproof.bounds.network_check import check_network, passed

    found = search_network(network, contain_x0=contain_x0)
    cert = found.certificate
    if cert is None:
        return Failure(method=NETWORK, reason=str(found.reason))
    rows = check_network(network, cert)
    if not passed(rows):
        bad = next(r for r in rows if not r[1])
        return Failure(method=NETWORK, reason=f"the rigorous re-check failed: {bad[0]} ({bad[2]})")
    sets = cert.node_sets()
    inputs = input_bounds(network, sets)
    nodes = tuple(NodeBound(id=network.node_ids[k], set=s, box=_set_box(s), input_bound=inputs[k], check=None)
                  for k, s in enumerate(sets))
    x = network.x0
    ns = cert.set
    network_value = sum((arb(float(n)) * quadratic_ball(ns.node_set, x[k]) for k, n in enumerate(ns.counts)), arb(0))
    inside = bool(network_value <= arb(ns.level)) and all(inside_set(s, x[k]) for k, s in enumerate(sets))
    return ProvenBounds(proven=True, method=NETWORK, coupling=network.coupling, box=_box(nodes), reason=None,
                        nodes=nodes, network_set=cert.set, certificate=cert, checks=rows, contains_x0=inside)


def _energy(network: Network, strip: VelocityStrip | None, contain_x0: bool) -> ProvenBounds | Failure:
    if strip is None:
        return Failure(method=ENERGY,
                       reason="needs the velocity strip (a coupling that aligns velocities, alpha_i > 0)")
    from hkbproof.bounds.energy import position_bounds
    from hkbproof.bounds.energy_search import prove_energy

    cert = prove_energy(network, strip.bound, contain_x0=contain_x0)
    if isinstance(cert, str):
        return Failure(method=ENERGY, reason=cert)
    detail = cert.check_detail  # prove_energy returns only certificates that sos.check proved
    pmax = position_bounds(network, cert.set.V, cert.set.level, strip.bound, cert.set.lam)
    nodes = tuple(NodeBound(id=network.node_ids[k], set=None, box=Box(x1_max=pmax[k], x2_max=strip.bound),
                            input_bound=None, check=None) for k in range(network.N))
    rows = ((f"dV/dt < 0 on {{V = R}} within the strip, R = {cert.set.level:.6g} (sum of squares, exact residual)",
             True, detail),
            ("position bounds on the set (quartic per node in arb; the largest by SOS, exact check)", True,
             f"p_max = {max(pmax):.6g}"))
    inside = cert.set.contains_exactly(np.asarray(network.x0, dtype=float))
    return ProvenBounds(proven=True, method=ENERGY, coupling=network.coupling, box=_box(nodes), reason=None,
                        nodes=nodes, network_set=cert.set, certificate=cert, checks=rows, contains_x0=inside)


def prove_bounds(network: Network, *, contain_x0: bool = True,
                 methods: tuple[str, ...] = (NODEWISE, NETWORK, ENERGY, COMMON, PARALLELOGRAM)) -> ProvenBounds:
    """A proven forward-invariant set for `network` under `network.coupling` (and its
    entrainment, as a bounded input), containing network.x0 when `contain_x0`, and its box;
    or proven=False with the reason of every method tried.  Pure: no simulation, no I/O."""
    attempts: list[tuple[str, str]] = []
    history: tuple[tuple[float, float], ...] = ()
    found_strip = prove_strip(network, contain_x0=contain_x0)
    strip = None if isinstance(found_strip, str) else found_strip
    if network.N > PROVE_MAX_NODES:
        methods = tuple(m for m in methods if m in (COMMON, PARALLELOGRAM))
        attempts = [(m, f"not attempted for N = {network.N} > {PROVE_MAX_NODES} nodes (the search and its interval "
                        "re-check run node by node, about 0.25 s of CPU per node)") for m in (NODEWISE, NETWORK)]

    def linear(net: Network, x0: bool) -> ProvenBounds | Failure:
        gam = net.coupling.gamma()
        if gam is None or not gam.any():
            return Failure(method=NETWORK, reason="needs a linear coupling (the HKB coupling has no Gamma)"
                           if is_hkb(net) else "nothing to gain without coupling")
        return _network(net, x0)

    steps = {NODEWISE: _nodewise, NETWORK: linear, ENERGY: lambda net, x0: _energy(net, strip, x0), COMMON: _common,
             PARALLELOGRAM: _parallelogram}
    # one set for every node (ellipse, parallelogram) costs one check at any size; the node-wise sets are
    # tighter (each node's uses the coupling's help) but cost 0.25 s per node: first on small networks, after
    # the shared sets on large ones
    small = (NODEWISE, NETWORK, ENERGY, COMMON, PARALLELOGRAM)
    order = (COMMON, PARALLELOGRAM, *small[:3]) if network.N > COMMON_FIRST_ABOVE else small
    for method in (m for m in order if m in methods):
        res = steps[method](network, contain_x0)
        if isinstance(res, ProvenBounds):
            return _with_strip(dataclasses.replace(res, history=res.history or history), strip, network, attempts)
        attempts.append((res.method, res.reason))
        history = history or res.history
    reason = "; ".join(f"{m}: {r}" for m, r in attempts) or "no method was tried"
    nodes = tuple(NodeBound(id=i, set=None, box=None, input_bound=None, check=None) for i in network.node_ids)
    return ProvenBounds(proven=False, method="none", coupling=network.coupling, box=None, reason=reason, nodes=nodes,
                        history=history, attempts=tuple(attempts), strip=strip)


def _with_strip(res: ProvenBounds, strip: VelocityStrip | None, network: Network,
                attempts: list[tuple[str, str]]) -> ProvenBounds:
    """The proven set intersected with the strip: velocities capped at its bound."""
    if strip is None:
        return dataclasses.replace(res, attempts=tuple(attempts))
    nodes = tuple(dataclasses.replace(n, box=Box(x1_max=n.box.x1_max, x2_max=min(n.box.x2_max, strip.bound)))
                  if n.box is not None else n for n in res.nodes)
    return dataclasses.replace(res, nodes=nodes, box=_box(nodes), strip=strip, attempts=tuple(attempts),
                               checks=res.checks + strip.checks,
                               contains_x0=res.contains_x0 and strip.contains(network.x0))
