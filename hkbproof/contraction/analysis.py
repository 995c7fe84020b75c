"""Theorem 1 [ctheorythm] evaluated, and its conclusion checked rigorously.

`analyse_contraction` runs the chain in four steps, each a function below:

1. `_inputs`: the virtual system and its Jacobian (virtual.py, eq. (27) [jacVS] for fsc), the RdB09
   algorithm and its interval for c (rdb09.py; eq. (24) [coupStrenCT2] for fsc);
2. `_box`: the box |z1| <= z1_max, |z2| <= z2_max (given, or read off a simulation at the
   chosen c: an estimate, labelled so);
3. `_rigorous`: the least c for which the virtual system provably contracts over the box in
   a diagonally weighted inf-norm, a diagonally weighted 2-norm and a full-metric 2-norm
   (norms.py: a cover of the box by cells, interval-checked; every larger c contracts too),
   the rate at the chosen c and the explicit error bound (errorbound.py);
4. `_simulation_check`: a simulation at c; if it leaves the box, the box hypothesis is
   contradicted and nothing is certified (no bound is printed as a bound).

Rigorous checks need a Jacobian affine in c and free of node states: fsc on the complete
graph.  For psc and hkb J(1,1) = 0, so no diagonally weighted norm can contract; for those
couplings and for other graphs the result points to the QUAD certificate (`quad`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp

from hkbproof import paper
from hkbproof.bounds.boxes import BoxChoice, BoxMode, choose_box
from hkbproof.contraction import norms
from hkbproof.contraction.cells import verify_cells
from hkbproof.contraction.errorbound import ErrorBound, error_bound
from hkbproof.contraction.rdb09 import RdB09Result, SignAssumptions, run_rdb09
from hkbproof.contraction.theorem1 import TheoremCheck, affine_jacobian, evaluate_theorem, spectral_abscissa
from hkbproof.contraction.thresholds import certify_threshold, sample_points
from hkbproof.contraction.virtual import VIRTUAL_COUPLINGS, CouplingKind, VirtualSystem, derive_virtual_system
from hkbproof.errors import InputError
from hkbproof.model.network import PARAMETER_NAMES, Box, Network
from hkbproof.simulation.integrate import Trajectory, eta, eta_tail_max, simulate, trajectory_bounds
from hkbproof.status import Hypothesis, Source, Status, is_certified, status_of


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class NormThreshold:
    """One norm's verified threshold over the box: every c > c_min contracts (`c_min` None
    when the interval check never passed); `c_candidate` is the solver's proposal on the
    cover, `c_sampled` the threshold on a sampled grid of the box (a LOWER estimate, no
    proof): the true threshold lies in [c_sampled, c_min]."""

    norm: norms.Norm
    c_min: float | None
    c_candidate: float | None
    c_sampled: float | None
    weight: Any
    cells: int
    cover: Any = None  # the intervals.Cells the check passed on (for the rate at c)
    solver_statuses: tuple[str, ...] = ()  # solver answers other than optimal, counted as infeasible

    @property
    def verified(self) -> bool:
        return self.c_min is not None

    def to_dict(self) -> dict[str, Any]:
        w = self.weight
        return {"norm": self.norm, "c_min": self.c_min, "c_candidate": self.c_candidate,
                "c_sampled": self.c_sampled, "weight": None if w is None else np.asarray(w).tolist(),
                "cells": self.cells, "verified": self.verified, "solver_statuses": list(self.solver_statuses)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class NormRate:
    """A verified contraction rate at the chosen c (None when nothing is proven there)."""

    norm: norms.Norm
    c: float
    rate: float | None
    weight: Any

    @property
    def verified(self) -> bool:
        return self.rate is not None and self.rate > 0

    def to_dict(self) -> dict[str, Any]:
        w = self.weight
        return {"norm": self.norm, "c": self.c, "rate": self.rate,
                "weight": None if w is None else np.asarray(w).tolist(), "verified": self.verified}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SimulationCheck:
    """The network simulated at c; t, eta(t) and x(t) are kept for the figures only."""

    c: float
    T: float
    eta_tail_max: float
    bounds: tuple[float, float]
    exit: str | None  # where the run first left the box, None if it stayed inside
    node_ids: tuple[Any, ...]
    t: np.ndarray
    eta: np.ndarray
    x: np.ndarray

    @property
    def inside_box(self) -> bool:
        return self.exit is None

    def to_dict(self) -> dict[str, Any]:
        return {"c": self.c, "T": self.T, "eta_tail_max": self.eta_tail_max, "bounds": list(self.bounds),
                "inside_box": self.inside_box, "left_box": self.exit}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class ContractionResult:
    N: int | sp.Symbol
    coupling: CouplingKind
    virtual: VirtualSystem
    rdb09: RdB09Result
    params: dict[str, float] | None
    network_name: str | None
    box_choice: BoxChoice | None  # the box z1max, z2max and where it comes from
    c: float | None
    theorem: TheoremCheck
    thresholds: tuple[NormThreshold, ...]
    interval_matrix_c_min: float | None
    rates: tuple[NormRate, ...]
    error_bound: ErrorBound | None
    simulation: SimulationCheck | None
    spectral_abscissa: tuple[float, float, float] | None
    hypotheses: tuple[Hypothesis, ...]
    status: Status
    findings: tuple[str, ...]

    @property
    def certified(self) -> bool:
        return is_certified(self.status)

    @property
    def box(self) -> Box | None:
        return None if self.box_choice is None else self.box_choice.box

    def abscissa_at(self, c: float, n: int = 41) -> float:
        """max Re lambda(J(z, c)) of the virtual Jacobian on an n x n grid of the box (fsc, a
        network given): a positive value means no norm at all contracts at c (a sampled
        estimate, `contraction.theorem1.spectral_abscissa`)."""
        if self.params is None or self.box is None:
            raise ValueError("abscissa_at: needs the network's parameters and a box")
        return spectral_abscissa(affine_jacobian(self.virtual, self.params), self.box, float(c), n=n)[0]

    @property
    def box_source(self) -> Source | None:
        return None if self.box_choice is None else self.box_choice.source

    @property
    def box_detail(self) -> str | None:
        return None if self.box_choice is None else self.box_choice.detail

    @property
    def tightness(self) -> float | None:
        """The error bound over the simulated max of eta over the run's last half (None without
        either): how far the certified bound sits above what the run shows."""
        eb, sim = self.error_bound, self.simulation
        if eb is None or sim is None or not sim.eta_tail_max > 0:
            return None
        return float(eb.eta_bound / sim.eta_tail_max)

    def to_dict(self) -> dict[str, Any]:
        jac = self.virtual.jacobian
        box = None
        if self.box_choice is not None:
            b = self.box_choice.to_dict()
            box = {"z1_max": b.pop("p_M"), "z2_max": b.pop("v_M"), **b}
        return {
            "N": self.N if isinstance(self.N, int) else str(self.N), "coupling": self.coupling,
            "jacobian": [[str(jac[i, j]) for j in range(2)] for i in range(2)],
            "jacobian_depends_on_node_states": self.virtual.state_dependent,
            "statements": [s.to_dict() for s in self.rdb09.statements], "n0": list(self.rdb09.n0),
            "cfs": [br.to_dict()["cfs"] for br in self.rdb09.branches], "rdb09": self.rdb09.to_dict(),
            "params": self.params, "network": self.network_name, "box": box, "c": self.c,
            "theorem": self.theorem.to_dict(), "thresholds": [x.to_dict() for x in self.thresholds],
            "interval_matrix_inf_c_min": self.interval_matrix_c_min, "rates_at_c": [x.to_dict() for x in self.rates],
            "error_bound": None if self.error_bound is None else self.error_bound.to_dict(),
            "tightness": self.tightness,
            "simulation": None if self.simulation is None else self.simulation.to_dict(),
            "spectral_abscissa_at_c": None if self.spectral_abscissa is None else dict(
                zip(("value", "z1", "z2"), self.spectral_abscissa, strict=True)),
            "status": self.status, "certified": self.certified,
            "hypotheses": [h.to_dict() for h in self.hypotheses], "findings": list(self.findings),
        }


def is_complete_unweighted(network: Network) -> bool:
    a = network.adjacency
    dense = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    return bool(np.array_equal(dense, np.ones_like(dense) - np.eye(len(dense))))


# ---------------------------------------------------------------- step 1: inputs

def _inputs(N: int | None, coupling: CouplingKind, network: Network | None, zmax: BoxMode,
            c: float | None, params: dict[str, float] | None) -> tuple[int | sp.Symbol, dict[str, float] | None]:
    """(N, averaged parameters), validated; errors name the parameter at fault."""
    if coupling not in VIRTUAL_COUPLINGS:
        raise InputError(f"coupling: unknown coupling {coupling!r} (expected one of {', '.join(VIRTUAL_COUPLINGS)})")
    if network is not None:
        if N is not None and N != network.N:
            raise InputError(f"N = {N} does not match the {network.N} nodes of {network.name or 'the network'}")
        N, params = network.N, network.averaged()
    if N is None or isinstance(N, bool) or N < 2:
        raise InputError(f"N: expected an integer >= 2, got {N}")
    if params is None and (zmax != "auto" or c is not None):
        raise InputError("zmax and c need the averaged parameters (params, or a network)")
    if c is not None and not (np.isfinite(c) and c >= 0):
        raise InputError(f"c: expected a finite non-negative coupling strength, got {c}")
    return N, params


# ---------------------------------------------------------------- step 2: the box

def _box(network: Network | None, zmax: BoxMode, c_val: float | None, coupling: CouplingKind,
         T: float) -> tuple[BoxChoice | None, Trajectory | None]:
    """The box and where it comes from (`bounds.boxes.choose_box` for the network under the coupling
    at c), and the run at c (None without a network and c)."""
    if network is None or c_val is None:
        if zmax == "proven":
            raise InputError("zmax: a proven box needs a network and a coupling strength c")
        return (choose_box(None, zmax, None) if isinstance(zmax, tuple) else None), None
    at_c = network.replace(coupling=paper.default_coupling(coupling).with_scale(c_val))
    traj = simulate(at_c, T=T)
    return choose_box(at_c, zmax, traj), traj


# ---------------------------------------------------------------- step 3: rigorous checks

def sampled_threshold(norm: norms.Norm, aj: norms.AffineJacobian, cover: Any,
                      guess: float | None = None) -> float | None:
    """The threshold on the attained points of the cover (corners and centres of its cells,
    dense where the bound binds): only a LOWER estimate of the true threshold (`guess`: the
    verified one, above it, to bracket the bisection)."""
    if cover is None:
        return None
    return norms.least_c(norm, aj.at(0.0, norms._hull(sample_points(cover))), aj.Ac, rtol=1e-4, guess=guess)[0]


def thresholds(aj: norms.AffineJacobian, box: Box, *, max_cells: int = 4000) -> tuple[NormThreshold, ...]:
    """The verified threshold of every norm; a diagonal P is a full P, so 2-full is never
    reported above 2-diag."""
    out: dict[str, NormThreshold] = {}
    for norm in norms.NORMS:
        th = certify_threshold(norm, aj, box, max_cells=max_cells)
        sampled = sampled_threshold(norm, aj, th.cover, guess=th.c_candidate)
        out[norm] = NormThreshold(norm=norm, c_min=th.c_min, c_candidate=th.c_candidate, c_sampled=sampled,
                                  weight=th.weight, cells=th.cells, cover=th.cover, solver_statuses=th.solver_statuses)
    diag, full = out["2-diag"], out["2-full"]
    if diag.c_min is not None and (full.c_min is None or full.c_min > diag.c_min):
        out["2-full"] = dataclasses.replace(full, c_min=diag.c_min, weight=diag.weight, cover=diag.cover)
    return tuple(out.values())


def rate_at(th: NormThreshold, aj: norms.AffineJacobian, c_val: float) -> NormRate:
    """The verified rate at c: s (c - c_min) with the threshold's weight (the shift argument),
    or a better one found at c and interval-checked on the same cover."""
    s = aj.shift
    if th.c_min is None or s is None or c_val <= th.c_min:
        return NormRate(norm=th.norm, c=c_val, rate=None, weight=None)
    shifted = s * (c_val - th.c_min)
    best = NormRate(norm=th.norm, c=c_val, rate=shifted, weight=th.weight)
    cover = th.cover
    if cover is not None:
        corners = np.concatenate(norms.corner_features(cover, aj))
        k, w = norms.best_weight(th.norm, aj.at(0.0, norms._hull(corners)), aj.Ac, c_val)
        claim = norms.RATE_FRACTION * k
        if w is not None and claim > shifted and verify_cells(th.norm, w, aj, cover, c_val, claim).all():
            best = NormRate(norm=th.norm, c=c_val, rate=claim, weight=w)
    return best


def _rigorous(vs: VirtualSystem, params: dict[str, float], box: Box, c_val: float | None, network: Network | None
              ) -> tuple[tuple[NormThreshold, ...], float | None, tuple[NormRate, ...], ErrorBound | None,
                         tuple[float, float, float] | None]:
    aj = affine_jacobian(vs, params)
    ths = thresholds(aj, box)
    im = norms.least_c("inf-diag", norms.interval_matrix_majorant(aj, box, 0.0), aj.Ac)[0]
    if c_val is None:
        return ths, im, (), None, None
    rates = tuple(rate_at(x, aj, c_val) for x in ths)
    eb = None
    if network is not None:
        node_params = {p: getattr(network, p) for p in PARAMETER_NAMES}
        bounds = [error_bound(r.norm, r.weight, r.rate, node_params, box) for r in rates if r.verified
                  and r.rate is not None]
        eb = min(bounds, key=lambda b: b.eta_bound) if bounds else None
    return ths, im, rates, eb, spectral_abscissa(aj, box, c_val)


# ---------------------------------------------------------------- step 4: the simulation check

def _simulation_check(traj: Trajectory | None, network: Network | None, box: Box | None, c_val: float | None,
                      T: float) -> SimulationCheck | None:
    if traj is None or box is None or c_val is None or network is None:
        return None
    hit = box.first_exit(traj.t, traj.x)
    where = None
    if hit is not None:
        when, row, coord = hit
        where = f"node {network.node_ids[row]!r} left the box at t = {when:.4g} s (coordinate x{coord + 1})"
    return SimulationCheck(c=c_val, T=T, eta_tail_max=eta_tail_max(traj), bounds=trajectory_bounds(traj), exit=where,
                           node_ids=network.node_ids, t=traj.t, eta=eta(traj), x=traj.x)


def analyse_contraction(*, N: int | None = None, coupling: CouplingKind = "fsc", network: Network | None = None,
                        zmax: BoxMode = "auto", c: float | None = None, T: float = 200.0,
                        assumptions: SignAssumptions | None = None,
                        params: dict[str, float] | None = None) -> ContractionResult:
    """The whole analysis (see the module docstring).  `network` (an unweighted complete graph)
    supplies the averaged parameters and the simulation; `params` (averaged alpha, beta, gamma,
    omega) may replace it when no simulation is wanted.  Raises InputError for bad input."""
    from hkbproof.contraction.findings import findings_for

    N, params = _inputs(N, coupling, network, zmax, c, params)
    vs = derive_virtual_system(N, coupling)
    rd = run_rdb09(vs, assumptions)
    own = None if network is None or not network.coupling.scale else network.coupling.scale
    c_val = c if c is not None else own
    complete = network is None or is_complete_unweighted(network)
    choice, traj = _box(network, zmax, c_val, coupling, T)
    box, source, detail = (None, None, None) if choice is None else (choice.box, choice.source, choice.detail)
    theorem = evaluate_theorem(rd, params, None if box is None else (box.x1_max, box.x2_max), N, c_val)
    ths: tuple[NormThreshold, ...] = ()
    rates: tuple[NormRate, ...] = ()
    im = eb = spec = None
    if params is not None and box is not None and coupling == "fsc" and complete:
        ths, im, rates, eb, spec = _rigorous(vs, params, box, c_val, network)
    sim = _simulation_check(traj, network, box, c_val, T)
    hyps: tuple[Hypothesis, ...] = ()
    if box is not None and source is not None and rates:
        hyps = (Hypothesis(name="the virtual system contracts on the box at c", source="proven",
                           detail="interval-checked on a cover of the box"),
                Hypothesis(name="the virtual and node states stay in the box", source=source,
                           detail=detail or "", contradicted=None if sim is None else sim.exit))
    status = status_of(any(r.verified for r in rates), hyps) if rates else "none"
    found = findings_for(theorem=theorem, thresholds=ths, rates=rates, im=im, sim=sim, c_val=c_val, N=N,
                         network=network, spec=spec, error=eb, complete=complete, coupling=coupling, box=box)
    return ContractionResult(
        N=N, coupling=coupling, virtual=vs, rdb09=rd, params=params,
        network_name=None if network is None else network.name, box_choice=choice,
        c=c_val, theorem=theorem, thresholds=ths, interval_matrix_c_min=im, rates=rates,
        error_bound=eb if status != "none" else None, simulation=sim, spectral_abscissa=spec, hypotheses=hyps,
        status=status, findings=tuple(found))
