"""Certificates against simulation: what `hkbproof quad` runs.

`quad_study` picks the box of hypothesis 4 (`bounds.boxes.choose_box`: proven, given by the
user, or read off a simulation at the analysed coupling: an estimate, labelled so), certifies
with `quad.theorem.certify_quad` (the tool's own runs may contradict a given box: then nothing
is certified), and measures what the bound is about: the tail of eta at the analysed coupling (and at other couplings of
interest), eta(t) against the transient bound, the other splits for comparison, and a scan
of the measured eta tail against the coupling beside the certified eps(c).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from hkbproof import paper
from hkbproof.bounds.boxes import BoxChoice, BoxMode, choose_box
from hkbproof.errors import InputError, SimulationDiverged, WorkBudgetExceeded
from hkbproof.model import graphs
from hkbproof.model.couplings import PartialState
from hkbproof.model.network import Box, Network
from hkbproof.quad.recheck import DENSE_LIMIT
from hkbproof.quad.records import QuadResult
from hkbproof.quad.search import Region, certified_region, epsilon_curve
from hkbproof.quad.splits import (
    Split,
    averaged_linear_split,
    averaged_node_split,
    default_split,
    paper_split,
    zero_split,
)
from hkbproof.quad.theorem import certify_quad
from hkbproof.simulation.integrate import Trajectory, eta, eta_tail_max, simulate

# above this many nodes a study runs no simulation: the QUAD certificate is an estimate there
# anyway (certificate.DENSE_LIMIT), and one accurate run of the whole network would cost far
# more than the certificate (10^5 nodes: about 30 GB of samples at the default grid)
SIMULATED_MAX_NODES = DENSE_LIMIT
PUBLISHED_BOX = Box(x1_max=paper.QUAD_EXAMPLE["p_M"], x2_max=paper.QUAD_EXAMPLE["v_M"])


def at_scale(network: Network, s: float) -> Network:
    """The network with its coupling at scale s along the coupling's own ray (`Coupling.scale`)."""
    return network.replace(coupling=network.coupling.with_scale(s))


@functools.lru_cache(maxsize=64)
def _run(network: Network, T: float) -> Trajectory:
    """One accurate run from x0; a study asks for the box, the eta tail and a scan point of the
    same network, and one run serves all (Network hashes by identity)."""
    return simulate(network, T=T)


def eta_tail(network: Network, *, T: float) -> float:
    """max eta(t) over the last half of a run (the measured lim eta)."""
    return eta_tail_max(_run(network, T))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scan:
    """Measured eta tail on a grid of scales, and the certified eps on a finer grid."""

    c: tuple[float, ...]
    eta_tail: tuple[float, ...]
    c_eps: tuple[float, ...]
    epsilon: tuple[float | None, ...]
    T: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SplitRow:
    label: str
    split: dict[str, Any]
    threshold: str
    epsilon: float | None
    status: str
    reason: str | None

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class OtherRay:
    """QUAD along another coupling's ray, for a network whose file names no coupling: the
    certified scales on the box chosen at the paper's example strength, and the status there."""

    coupling: dict[str, Any]
    ray: dict[str, float]
    ranges: str
    certified_ranges: list[list[float | None]]
    status: str
    reason: str | None
    box: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class QuadStudy:
    result: QuadResult
    simulation: dict[str, Any] | None
    extra: tuple[tuple[float, float], ...]
    splits: tuple[SplitRow, ...]
    scan: Scan | None
    findings: dict[str, Any]
    T: float
    run: Trajectory | None = None
    region: Region | None = None  # psc: certificates on a (c1, c2) grid
    beyond: tuple[tuple[float, float], ...] = ()  # (scale, eta tail) beyond the upper end of a bounded range
    box: BoxChoice
    published_box: QuadResult | None = None  # the same certificate on the paper's box, beside a proven one
    others: tuple[OtherRay, ...] = ()  # an uncoupled network: the psc and hkb rays beside fsc
    validation: str | None = None  # why the validating run was not made (the certificate stands without it)
    question: str | None = None  # an uncoupled network: how the threshold question was answered

    @property
    def tightness(self) -> float | None:
        """epsilon over the simulated max of eta over the run's last half (None without either):
        how far the certified bound sits above what the tool's own run shows."""
        eps, sim = self.result.epsilon, self.simulation
        tail = None if sim is None else sim.get("eta_tail_max")
        return None if eps is None or tail is None or not tail > 0 else float(eps / tail)

    def to_dict(self) -> dict[str, Any]:
        out = self.result.to_dict()
        out["box"] = {**out["box"], **self.box.to_dict()}
        out["tightness"] = self.tightness
        pub = self.published_box
        out["published_box"] = None if pub is None else {
            "p_M": pub.box.x1_max, "v_M": pub.box.x2_max, "epsilon": pub.epsilon, "status": pub.status}
        return {**out, "simulation": self.simulation,
                "simulations": [{"c": c, "eta_tail_max": e} for c, e in self.extra],
                "splits": [s.to_dict() for s in self.splits], "scan": self.scan and self.scan.to_dict(),
                "region": self.region and self.region.to_dict(),
                "beyond_range": [{"scale": s, "eta_tail_max": e} for s, e in self.beyond],
                "findings": self.findings, "T": self.T, "threshold_question": self.question,
                "validation_not_run": self.validation,
                "other_couplings": [o.to_dict() for o in self.others]}


def findings(network: Network, result: QuadResult) -> dict[str, Any]:
    """Numbers behind the points where the paper is loose (small graphs only: dense algebra).

    * `lambda2_literal`: the second smallest eigenvalue of L_N (x) P Gamma taken literally
      (0 for n = 2: L_N's zero eigenvalue appears once per state component);
    * `mu2_unweighted`: min of e^T sym(L_N) e / e^T e over e perpendicular to 1, the rate that
      the paper's V = sum e_i^T P e_i actually gets (L_N is not symmetric for weighted graphs);
    * `count_factor`: sqrt(sum N_i / (N min N_i)), what going back from the N_i-weighted
      proof to the paper's eta costs at most."""
    if network.N > 400:
        return {}
    a = network.adjacency.toarray() if hasattr(network.adjacency, "toarray") else np.asarray(network.adjacency)
    ln = graphs.normalised_laplacian(a)
    out: dict[str, Any] = {"L_N": ln.tolist() if network.N <= 12 else None,
                           "spectrum": graphs.spectrum_normalised(a).tolist(),
                           "L_N_symmetric": bool(np.allclose(ln, ln.T))}
    g = network.coupling.gamma()
    if result.certificate is not None and g is not None:
        vals = np.sort(np.linalg.eigvals(np.kron(ln, result.certificate.P @ g)).real)
        out["lambda2_literal"] = float(vals[1])
    q, _ = np.linalg.qr(np.c_[np.ones(network.N), np.eye(network.N)[:, :-1]])
    basis = q[:, 1:]  # orthonormal basis of the complement of 1
    out["mu2_unweighted"] = float(np.linalg.eigvalsh(basis.T @ ((ln + ln.T) / 2) @ basis).min())
    counts = network.neighbour_counts.astype(float)
    out["count_factor"] = math.sqrt(counts.sum() / (network.N * counts.min()))
    return out


def _certify_on_box(network: Network, bounds: BoxMode, run: Trajectory | None,
                   split: Split | None = None) -> tuple[BoxChoice, QuadResult]:
    """The box `bounds.boxes.choose_box` gives for `bounds` (with `run`, the tool's run from x0 at the
    network's coupling), and QUAD on it; the run is also the check that a given box holds."""
    choice = choose_box(network, bounds, run)
    runs = ((run.t, run.x),) if run is not None else ()
    split = split or default_split(network)
    result = certify_quad(network, box=choice, split=split, runs=runs)
    if bounds != "auto" or choice.source != "proven" or result.status != "none" or run is None:
        return choice, result
    # auto: a proven box on which QUAD fails (a loose box has larger M_i) gives way to the run's box, if that
    # certifies (an estimate, labelled as one); otherwise the proven box's verdict stands
    pm, vm = choice.box.x1_max, choice.box.x2_max
    fallback = dataclasses.replace(choose_box(network, "simulated", run), proof_failed=(
        f"QUAD is not certified on the proven box ({pm:.4g}, {vm:.4g}); the run's box is used instead"))
    on_run = certify_quad(network, box=fallback, split=split, runs=runs)
    return (fallback, on_run) if on_run.status != "none" else (choice, result)


QUESTION_FACTOR = 2.0  # an uncoupled network's fsc certificate is shown at this multiple of c-bar


def _threshold_question(network: Network, *, bounds: BoxMode, split: Split | None, T: float,
                        run: Trajectory | None, **options: Any) -> QuadStudy:
    """How strong must the coupling be?  For a network whose file names no coupling: the
    corollary's c-bar (fsc; for a linear split it does not depend on the box, so it is found on
    a unit box), the full study at QUESTION_FACTOR c-bar (every c > 0: at c = 1), and the psc
    and hkb rays in the paper's directions (`paper.default_coupling`), each on the box chosen
    at the paper's example strength, with its status."""
    if run is not None:
        raise ValueError("quad_study: an uncoupled network's run is not one of the couplings analysed")
    fsc = network.replace(coupling=paper.default_coupling("fsc"))
    probe_split = split or default_split(fsc)
    probe = certify_quad(fsc, box=Box(x1_max=1.0, x2_max=1.0), split=probe_split) if probe_split.kind == "linear" \
        else None
    t = None if probe is None else probe.threshold
    if t is not None and t.every_scale:
        c_show, how = 1.0, "certified at every c > 0 (the node part is dissipative); shown at c = 1"
    elif t is not None and t.scale_bar is not None:
        c_show = float(f"{QUESTION_FACTOR * t.scale_bar:.2g}")
        how = (f"c̄ = {t.scale_bar:.6g} for the corollary's fsc coupling (a box does not change it: the split "
               f"is linear); the certificate and ε are shown at c = {c_show:g}, about {QUESTION_FACTOR:g} c̄")
    else:
        c_show = fsc.coupling.scale
        why = "the split is nonlinear: c̄ depends on the box" if t is None else t.method
        how = f"no fsc threshold was found ({why}); shown at the paper's c = {c_show:g}"
    study = quad_study(fsc.replace(coupling=fsc.coupling.with_scale(c_show)), bounds=bounds, split=split, T=T,
                       **options)
    others = []
    for kind in ("psc", "hkb"):
        other = quad_study(network.replace(coupling=paper.default_coupling(kind)), bounds=bounds, T=T, extras=False,
                           scan_points=0, simulate_runs=options.get("simulate_runs"))
        r = other.result
        rng = r.threshold.to_dict()["ranges"] if r.threshold is not None else []
        others.append(OtherRay(coupling=r.coupling.to_dict(), ray=r.coupling.ray(),
                               ranges=r.threshold.text(most=99) if r.threshold is not None else "none",
                               certified_ranges=rng, status=r.status, reason=r.reason,
                               box={"p_M": other.box.box.x1_max, "v_M": other.box.box.x2_max,
                                    "source": other.box.source}))
    return dataclasses.replace(study, others=tuple(others),
                               question=f"The network names no coupling, so QUAD answers how strong it must be: {how}")


def quad_study(network: Network, *, scale: float | None = None, bounds: BoxMode = "auto",
               split: Split | None = None, T: float = 200.0, run: Trajectory | None = None,
               extras: bool = True, extra_scales: tuple[float, ...] = (), scan_points: int = 17, eps_points: int = 12,
               simulate_runs: bool | None = None, region_points: int = 12) -> QuadStudy:
    """QUAD for a network as `hkbproof quad` and `hkbproof fit` report it: the one entry point
    that picks the box (`bounds.boxes.choose_box`), certifies on it (`theorem.certify_quad`) and checks
    the certificate against the tool's own run (see the module docstring).

    `scale` moves the network's coupling along its ray (`Coupling.scale`; default: its own); `bounds` is a
    `bounds.boxes.BoxMode`; `run` is a run from x0 at that coupling that the caller already has (else
    one of duration T is made); `simulate_runs = False` makes none (then bounds must be given or
    proven), None (default) simulates networks of at most SIMULATED_MAX_NODES nodes.
    `scan_points = 0` skips the validation scan of eta against the strength.  `extras` (default
    on, as in the CLI and the reports): the other splits for comparison, the certified eps along
    the ray, for psc the certified region on a `region_points` x `region_points` grid of (c1, c2),
    eta beyond a bounded range, and beside a proven box the paper's example on the paper's box."""
    if network.coupling.kind == "nc":
        return _threshold_question(network, bounds=bounds, split=split, T=T, run=run, extras=extras,
                                   scan_points=scan_points, eps_points=eps_points, simulate_runs=simulate_runs,
                                   region_points=region_points)
    net = at_scale(network, scale) if scale is not None else network
    split = split or default_split(net)
    if run is not None:
        if scale is not None:
            raise ValueError("quad_study: a given run is at the network's own scale; give scale or run, not both")
        simulate_runs = True
    elif simulate_runs is None:
        simulate_runs = net.N <= SIMULATED_MAX_NODES
        if not simulate_runs and not isinstance(bounds, tuple) and bounds != "proven":
            raise InputError(f"bounds: networks of more than {SIMULATED_MAX_NODES} nodes are not simulated "
                             f"(N = {net.N}), so no box can be read off a run; give it, `bounds` = P,V, or ask "
                             "for `bounds` = proven")
    validation = None
    if run is None and simulate_runs:
        try:
            run = _run(net, T)
        except (WorkBudgetExceeded, SimulationDiverged) as exc:
            if not (isinstance(bounds, tuple) or bounds == "proven"):
                raise  # the box itself was to come from the run
            validation = (f"the validating run was not made ({exc}); the certificate does not need it, but "
                          "hypothesis 4 and the bound were not checked against a run")
    choice, result = _certify_on_box(net, bounds, run, split)
    box, source = choice.box, choice.source
    runs = ((run.t, run.x),) if run is not None else ()
    simulation = None
    if run is not None:
        simulation = {"c": net.coupling.scale, "coupling": net.coupling.to_dict(),
                      "eta_tail_max": eta_tail_max(run), "inside_box": box.first_exit(run.t, run.x) is None}
        if result.certificate is not None:
            bound = result.certificate.eta_bound(run.t, net.x0, net.neighbour_counts.astype(float))
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(bound > 0, eta(run) / bound, np.where(eta(run) > 0, np.inf, 0.0))
            simulation["max_eta_over_bound"] = float(np.max(ratio))
    extra = tuple((float(x), eta_tail(at_scale(net, float(x)), T=T)) for x in extra_scales) if run is not None else ()
    rows = []
    candidates = [default_split(net), paper_split(net), zero_split(), averaged_linear_split(net),
                  averaged_node_split()] if extras else []
    seen: list[dict[str, Any]] = []
    for s in [split, *candidates]:
        if s.to_dict() in seen:
            continue
        seen.append(s.to_dict())
        r = result if s is split else certify_quad(net, box=choice, split=s, runs=runs)
        text = r.threshold.text(most=99) if r.threshold is not None else "none"
        rows.append(SplitRow(label=s.label, split=s.to_dict(), threshold=text, epsilon=r.epsilon,
                             status=r.status, reason=r.reason))
    scan = None
    if run is not None and scan_points > 0 and result.threshold is not None:
        s0 = net.coupling.scale
        lo = result.threshold.scale_bar or 0.0
        top = max(1.5 * lo, 1.1 * s0, 0.1)
        grid = np.unique(np.r_[np.linspace(0.0, top, scan_points), s0, extra_scales])
        tails = tuple(eta_tail(at_scale(net, float(x)), T=T) for x in grid)
        c_eps = tuple(float(x) for x in lo + (top - lo) * np.geomspace(1e-3, 1.0, eps_points))
        eps = epsilon_curve(net, c_eps, box=box, split=split) if extras else [None] * len(c_eps)
        scan = Scan(c=tuple(float(x) for x in grid), eta_tail=tails, c_eps=c_eps, epsilon=tuple(eps), T=T)
    region = None
    if extras and isinstance(net.coupling, PartialState) and region_points > 0:
        lowest = (result.threshold.scale_bar or 0.0) if result.threshold is not None else 0.0
        top = 2.0 * max(net.coupling.c1, net.coupling.c2, lowest)
        grid = np.linspace(0.0, top, region_points)
        region = certified_region(net, grid, grid, box=box, split=split)
    beyond: tuple[tuple[float, float], ...] = ()
    if extras and run is not None and result.threshold is not None:
        ends = [hi for _, hi in result.threshold.ranges if np.isfinite(hi)]
        beyond = tuple((1.5 * hi, eta_tail(at_scale(net, 1.5 * hi), T=T))
                       for hi in ends[-1:] if 1.5 * hi <= 1e4)
    published = None
    if extras and source == "proven" and net.name == paper.QUAD_NETWORK:
        published = certify_quad(net, box=BoxChoice.given(PUBLISHED_BOX, "the paper's p_M, v_M"), split=split,
                                 runs=runs)
    return QuadStudy(validation=validation, result=result, simulation=simulation, extra=extra, splits=tuple(rows),
                     scan=scan,
                     findings=findings(net, result), T=T, run=run, region=region, beyond=beyond, box=choice,
                     published_box=published)
