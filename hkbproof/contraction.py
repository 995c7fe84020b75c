"""Theorem ctheorythm evaluated, and its conclusion checked rigorously.

`analyse_contraction` runs the whole chain of the issue:

1. the virtual system and its Jacobian (virtual.py, eq. jacVS for fsc);
2. the RdB09 algorithm and its interval for c (rdb09.py; eq. coupStrenCT2 for fsc);
3. with numeric averaged parameters and a box |z1| <= z1_max, |z2| <= z2_max (given, or
   read off a simulation at the chosen c): both ends of the interval and whether it is empty;
4. the smallest c for which the virtual system really is contracting over the box in a
   diagonally weighted inf-norm, a diagonally weighted 2-norm and a full-metric 2-norm,
   each certificate re-checked on a grid and soundly by interval arithmetic (norms.py), plus
   the (labelled, cruder) interval-matrix threshold of the inf-norm;
5. the contraction rate at the chosen c and the explicit error bound (errorbound.py);
6. a simulation at c: measured eta tail against the bound, and whether the trajectories
   stayed inside the box the certificate assumed.

Rigorous checks need a Jacobian affine in c and free of node states: fsc.  For psc and hkb
J(1,1) = 0, so no diagonally weighted norm can contract; the result says so.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp

from . import norms, paper
from .errorbound import ErrorBound, error_bound
from .errors import InputError
from .model import Network
from .rdb09 import RdB09Result, SignAssumptions, run_rdb09
from .simulate import eta, eta_tail_max, simulate, trajectory_bounds
from .virtual import (
    VIRTUAL_COUPLINGS,
    CouplingKind,
    N_sym,
    VirtualSystem,
    alpha_avg,
    beta_avg,
    c,
    derive_virtual_system,
    gamma_avg,
    omega_avg,
    z1,
    z1_max,
    z2,
    z2_max,
)

CHECK_STEP = 0.01  # certificates are re-checked at c = c_min (1 + CHECK_STEP): a margin


@dataclasses.dataclass(frozen=True, kw_only=True)
class TheoremCheck:
    """Eq. coupStrenCT2 (the RdB09 branch the paper keeps), symbolic and evaluated."""

    c_lower: sp.Expr | None
    c_upper: sp.Expr | None
    c_lower_value: float | None
    c_upper_value: float | None
    interval_empty: bool | None
    holds_at_c: bool | None  # the worst-case CFS hold at the chosen c
    pointwise_at_c: bool | None  # the CFS before the worst case, on a grid of the box

    def to_dict(self) -> dict[str, Any]:
        return {
            "c_lower": None if self.c_lower is None else str(self.c_lower),
            "c_upper": None if self.c_upper is None else str(self.c_upper),
            "c_lower_value": self.c_lower_value, "c_upper_value": self.c_upper_value,
            "interval_empty": self.interval_empty, "cfs_hold_at_c": self.holds_at_c,
            "cfs_hold_pointwise_at_c": self.pointwise_at_c,
        }


@dataclasses.dataclass(frozen=True, kw_only=True)
class Certificate:
    """Smallest c contracting in `norm` over the box, and the re-check of the certificate at
    c_checked with rate_claimed (a fraction of the solver's rate): on a grid (grid_max is
    the largest measure found) and soundly (interval_ok).  verified = both pass."""

    norm: norms.Norm
    c_min: float | None
    c_checked: float | None
    weight: Any
    rate_claimed: float | None
    grid_max: float | None
    interval_ok: bool
    verified: bool

    def to_dict(self) -> dict[str, Any]:
        w = self.weight
        return {"norm": self.norm, "c_min": self.c_min, "c_checked": self.c_checked,
                "weight": None if w is None else (np.asarray(w).tolist()),
                "rate_claimed": self.rate_claimed, "grid_max_measure": self.grid_max,
                "interval_ok": self.interval_ok, "verified": self.verified}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SimulationCheck:
    """The network simulated at c; t, eta(t) and x(t) are kept for the figures only."""

    c: float
    T: float
    eta_tail_max: float
    bounds: tuple[float, float]
    inside_box: bool
    eta_bound: float | None
    t: np.ndarray
    eta: np.ndarray
    x: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"c": self.c, "T": self.T, "eta_tail_max": self.eta_tail_max, "bounds": list(self.bounds),
                "inside_box": self.inside_box, "eta_bound": self.eta_bound}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ContractionResult:
    N: int | sp.Symbol
    coupling: CouplingKind
    virtual: VirtualSystem
    rdb09: RdB09Result
    params: dict[str, float] | None
    network_name: str | None
    box: norms.Box | None
    box_source: str | None
    c: float | None
    theorem: TheoremCheck
    certificates: tuple[Certificate, ...]
    interval_matrix_c_min: float | None
    rates_at_c: tuple[Certificate, ...]
    error_bound: ErrorBound | None
    simulation: SimulationCheck | None
    spectral_abscissa: tuple[float, float, float] | None  # (max Re lambda(J) on a grid at c, z1, z2)
    findings: tuple[str, ...]

    @property
    def certified(self) -> bool:
        return any(r.verified for r in self.rates_at_c)

    def to_dict(self) -> dict[str, Any]:
        jac = self.virtual.jacobian
        return {
            "N": self.N if isinstance(self.N, int) else str(self.N),
            "coupling": self.coupling,
            "jacobian": [[str(jac[i, j]) for j in range(2)] for i in range(2)],
            "jacobian_depends_on_node_states": self.virtual.state_dependent,
            "statements": [s.to_dict() for s in self.rdb09.statements],
            "n0": list(self.rdb09.n0),
            "cfs": [br.to_dict()["cfs"] for br in self.rdb09.branches],
            "rdb09": self.rdb09.to_dict(),
            "params": self.params, "network": self.network_name,
            "box": None if self.box is None else {"z1_max": self.box.z1_max, "z2_max": self.box.z2_max,
                                                  "source": self.box_source},
            "c": self.c,
            "theorem": self.theorem.to_dict(),
            "certificates": [x.to_dict() for x in self.certificates],
            "interval_matrix_inf_c_min": self.interval_matrix_c_min,
            "rates_at_c": [x.to_dict() for x in self.rates_at_c],
            "error_bound": None if self.error_bound is None else self.error_bound.to_dict(),
            "simulation": None if self.simulation is None else self.simulation.to_dict(),
            "spectral_abscissa_at_c": None if self.spectral_abscissa is None else dict(
                zip(("value", "z1", "z2"), self.spectral_abscissa, strict=True)),
            "findings": list(self.findings),
        }


def _numeric_subs(params: dict[str, float], N: int) -> dict[sp.Symbol, Any]:
    return {alpha_avg: params["alpha"], beta_avg: params["beta"], gamma_avg: params["gamma"],
            omega_avg: params["omega"], N_sym: N}


def affine_jacobian(vs: VirtualSystem, params: dict[str, float]) -> norms.AffineJacobian:
    """Numeric A0, Ac, A_k of J = A0 + c Ac + z1 z2 A_0 + z1^2 A_1 + z2^2 A_2 (fsc only)."""
    if vs.coupling != "fsc" or not isinstance(vs.N, int):
        raise ValueError("affine_jacobian: rigorous checks need fsc and an integer N")
    jac = vs.jacobian.subs(_numeric_subs(params, vs.N))
    A0, Ac, A = np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((3, 2, 2))
    monos = {(1, 1): 0, (2, 0): 1, (0, 2): 2}
    for i in range(2):
        for j in range(2):
            e = sp.expand(jac[i, j])
            Ac[i, j] = float(sp.diff(e, c))
            for (p, q), k in sp.Poly(e.subs(c, 0), z1, z2).terms():
                if (p, q) == (0, 0):
                    A0[i, j] = float(k)
                elif (p, q) in monos:
                    A[monos[(p, q)], i, j] = float(k)
                else:
                    raise ValueError(f"J({i + 1},{j + 1}) has the monomial z1^{p} z2^{q}: not affine in the features")
    return norms.AffineJacobian(A0=A0, Ac=Ac, A=A)


def _theorem(rd: RdB09Result, params: dict[str, float] | None, box: norms.Box | None, N: int | sp.Symbol,
             c_val: float | None) -> TheoremCheck:
    br = rd.paper_branch
    lower = None if br is None else br.c_lower
    upper = None if br is None else br.c_upper
    if params is None or box is None or br is None or not isinstance(N, int):
        return TheoremCheck(c_lower=lower, c_upper=upper, c_lower_value=None, c_upper_value=None,
                            interval_empty=None, holds_at_c=None, pointwise_at_c=None)
    subs = _numeric_subs(params, N) | {z1_max: box.z1_max, z2_max: box.z2_max}
    lo = float(lower.subs(subs)) if lower is not None else -np.inf
    hi = float(upper.subs(subs)) if upper is not None else np.inf
    holds = pointwise = None
    if c_val is not None:
        holds = bool(lo < c_val < hi)
        g1, g2 = np.meshgrid(np.linspace(-box.z1_max, box.z1_max, 161), np.linspace(-box.z2_max, box.z2_max, 161))
        ok = np.ones(g1.shape, dtype=bool)
        for rel in br.relations:
            f = sp.lambdify((z1, z2), rel.subs(subs | {c: c_val}), "numpy")
            ok &= np.broadcast_to(np.asarray(f(g1, g2), dtype=bool), g1.shape)
        pointwise = bool(ok.all())
    return TheoremCheck(c_lower=lower, c_upper=upper, c_lower_value=lo, c_upper_value=hi,
                        interval_empty=bool(lo >= hi), holds_at_c=holds, pointwise_at_c=pointwise)


def check_certificate(prob: norms.Problem, norm: norms.Norm, c_val: float, *, c_min: float | None = None,
                      grid_n: int = 401) -> Certificate:
    """Solve for the best weight at c_val and re-check it independently with a margin."""
    k, weight = prob.rate(norm, c_val)
    if not (k > 0 and weight is not None):
        return Certificate(norm=norm, c_min=c_min, c_checked=c_val, weight=None, rate_claimed=None,
                           grid_max=None, interval_ok=False, verified=False)
    claim = norms.RATE_FRACTION * k
    J = prob.aj.at(c_val, norms.grid_features(prob.box, grid_n))
    gmax = float(norms.measure_on_points(norm, weight, J).max())
    ok, _ = norms.interval_check(norm, weight, prob.aj, prob.box, c_val, claim)
    return Certificate(norm=norm, c_min=c_min, c_checked=c_val, weight=weight, rate_claimed=claim,
                       grid_max=gmax, interval_ok=ok, verified=bool(ok and gmax <= -claim))


def thresholds(prob: norms.Problem) -> tuple[tuple[Certificate, ...], float | None]:
    """The three rigorous thresholds (bisection on c) with their re-checked certificates, and
    the interval-matrix threshold of the inf-norm."""
    certs = []
    for norm in norms.NORMS:
        c_min = norms.bisect_threshold(lambda cv, nm=norm: prob.contracting(nm, cv))
        if c_min is None:
            certs.append(Certificate(norm=norm, c_min=None, c_checked=None, weight=None, rate_claimed=None,
                                     grid_max=None, interval_ok=False, verified=False))
            continue
        c_chk = c_min * (1 + CHECK_STEP) + 1e-6
        certs.append(check_certificate(prob, norm, c_chk, c_min=c_min))
    im = norms.bisect_threshold(lambda cv: norms.inf_rate(norms.interval_matrix_majorant(prob.aj, prob.box, cv))[0]
                                > 1e-9)
    return tuple(certs), im


def _default_c(network: Network | None) -> float | None:
    if network is None:
        return None
    cp = network.coupling
    return float(getattr(cp, "c", getattr(cp, "c1", 0.0)))


def _is_complete_unweighted(network: Network) -> bool:
    a = network.adjacency
    dense = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    return bool(np.array_equal(dense, np.ones_like(dense) - np.eye(len(dense))))


def analyse_contraction(*, N: int | None = None, coupling: CouplingKind = "fsc", network: Network | None = None,
                        zmax: tuple[float, float] | None = None, c: float | None = None, T: float = 200.0,
                        assumptions: SignAssumptions | None = None,
                        params: dict[str, float] | None = None) -> ContractionResult:
    """The whole analysis (see module docstring).  `network` supplies the averaged parameters
    and the simulation; `params` (averaged alpha, beta, gamma, omega) may replace it when no
    simulation is wanted.  Raises InputError for inconsistent input."""
    if coupling not in VIRTUAL_COUPLINGS:
        raise InputError(f"--coupling: unknown coupling {coupling!r} (expected one of {', '.join(VIRTUAL_COUPLINGS)})")
    if network is not None:
        if N is not None and N != network.N:
            raise InputError(f"--N {N} does not match the {network.N} nodes of {network.name or 'the network'}")
        if not _is_complete_unweighted(network):
            raise InputError(f"{network.name or 'network'}: Theorem ctheorythm needs an unweighted complete graph")
        N, params = network.N, network.averaged()
    if N is None or isinstance(N, bool) or N < 2:
        raise InputError(f"--N: expected an integer >= 2, got {N}")
    if zmax is not None and (len(zmax) != 2 or not all(np.isfinite(v) and v >= 0 for v in zmax)):
        raise InputError(f"--zmax: expected two finite non-negative bounds, got {zmax}")
    if params is None and (zmax is not None or c is not None):
        raise InputError("--zmax and --c need --params NETWORK (the averaged parameters)")
    if c is not None and not (np.isfinite(c) and c >= 0):
        raise InputError(f"--c: expected a finite non-negative coupling strength, got {c}")
    vs = derive_virtual_system(N, coupling)
    rd = run_rdb09(vs, assumptions)
    c_val = c if c is not None else _default_c(network)
    findings: list[str] = []
    traj = None
    box = box_source = None
    if zmax is not None:
        box, box_source = norms.Box(z1_max=float(zmax[0]), z2_max=float(zmax[1])), "given (--zmax)"
    if network is not None and c_val is not None:
        traj = simulate(network.replace(coupling=paper.default_coupling(coupling).at_strength(c_val)), T=T)
        if box is None:
            pm, vm = trajectory_bounds(traj)
            box = norms.Box(z1_max=pm, z2_max=vm)
            box_source = f"estimated from a simulation at c = {c_val:g} (max |x_i1|, max |x_i2| over nodes and time)"
    theorem = _theorem(rd, params, box, N, c_val)
    certs: tuple[Certificate, ...] = ()
    rates: tuple[Certificate, ...] = ()
    im = None
    eb = None
    spec = None
    if params is not None and box is not None and coupling == "fsc":
        prob = norms.Problem.build(affine_jacobian(vs, params), box)
        certs, im = thresholds(prob)
        if c_val is not None:
            spec = spectral_abscissa(prob.aj, box, c_val)
            rates = tuple(check_certificate(prob, x.norm, c_val, c_min=x.c_min) for x in certs)
            if network is not None:
                node_params = {p: getattr(network, p) for p in ("alpha", "beta", "gamma", "omega")}
                bounds = [error_bound(r.norm, r.weight, r.rate_claimed, node_params, box)
                          for r in rates if r.verified and r.rate_claimed]
                eb = min(bounds, key=lambda b: b.eta_bound) if bounds else None
    elif coupling != "fsc":
        findings.append(f"Rigorous checks are implemented for fsc only: for {coupling} J(1,1) = 0, so no diagonally "
                        "weighted norm can contract (row 1 of the measure is at least J(1,1) = 0)"
                        + ("; the Jacobian also depends on the node states" if vs.state_dependent else "") + ".")
    sim = None
    if traj is not None and box is not None and c_val is not None:
        pm, vm = trajectory_bounds(traj)
        inside = bool(pm <= box.z1_max * (1 + 1e-9) and vm <= box.z2_max * (1 + 1e-9))
        sim = SimulationCheck(c=c_val, T=T, eta_tail_max=eta_tail_max(traj), bounds=(pm, vm), inside_box=inside,
                              eta_bound=None if eb is None else eb.eta_bound, t=traj.t, eta=eta(traj), x=traj.x)
    findings += _findings(theorem, certs, rates, im, sim, c_val, N, network, spec)
    return ContractionResult(
        N=N, coupling=coupling, virtual=vs, rdb09=rd, params=params,
        network_name=None if network is None else network.name, box=box, box_source=box_source, c=c_val,
        theorem=theorem, certificates=certs, interval_matrix_c_min=im, rates_at_c=rates, error_bound=eb,
        simulation=sim, spectral_abscissa=spec, findings=tuple(findings))


def spectral_abscissa(aj: norms.AffineJacobian, box: norms.Box, c_val: float,
                      n: int = 201) -> tuple[float, float, float]:
    """max Re lambda(J(z, c)) on a grid of the box and where: every matrix measure is at least
    the spectral abscissa, so a positive value means no norm at all contracts."""
    g1, g2 = np.meshgrid(np.linspace(-box.z1_max, box.z1_max, n), np.linspace(-box.z2_max, box.z2_max, n))
    z = np.stack([g1.ravel(), g2.ravel()], 1)
    ev = np.linalg.eigvals(aj.at(c_val, norms.features(z[:, 0], z[:, 1]))).real.max(axis=1)
    k = int(np.argmax(ev))
    return float(ev[k]), float(z[k, 0]), float(z[k, 1])


def _findings(th: TheoremCheck, certs: tuple[Certificate, ...], rates: tuple[Certificate, ...], im: float | None,
              sim: SimulationCheck | None, c_val: float | None, N: int, network: Network | None,
              spec: tuple[float, float, float] | None) -> list[str]:
    """Plain statements of where the paper's CFS and the rigorous checks agree or not."""
    out = []
    name = network.name if network is not None else "these parameters"
    if th.interval_empty:
        out.append(f"The interval of Theorem 1 is EMPTY for {name}: c_lower = {th.c_lower_value:.4g} >= c_upper = "
                   f"{th.c_upper_value:.4g}; the theorem certifies nothing here.")
    best = [x for x in certs if x.c_min is not None]
    if best:
        top = min(best, key=lambda x: x.c_min)
        out.append(f"Rigorously, the virtual system contracts over the box for c > {top.c_min:.4g} ({top.norm}).")
        own = _default_c(network)
        if own is not None and c_val != own and own < top.c_min:
            out.append(f"The network's own coupling c = {own:g} lies below every rigorous threshold over this box: "
                       "no norm certifies contraction there.")
        upper = (N - 1) / N
        if top.c_min >= upper:
            out.append(f"Every contracting c exceeds the paper's upper limit (N-1)/N = {upper:.4g}: that limit "
                       "(from |J12| > |J11|) is not needed for contraction and here excludes it.")
        if im is not None and im > top.c_min:
            inf = next(x for x in certs if x.norm == "inf-diag")
            if inf.c_min:
                out.append(f"Bounding each entry separately (interval matrix) would need c > {im:.4g} for the "
                           f"inf-norm, {im / inf.c_min:.2f} times the exact {inf.c_min:.4g}.")
    if th.holds_at_c and rates and not any(r.verified for r in rates):
        out.append(f"At c = {c_val:g} the paper's CFS hold but no norm certifies contraction: the CFS do not "
                   "prove it.")
    if spec is not None and spec[0] > 0:
        out.append(f"At c = {c_val:g} the Jacobian is not Hurwitz at z = ({spec[1]:.3g}, {spec[2]:.3g}) "
                   f"(eigenvalue real part {spec[0]:.3g} > 0): no norm whatsoever contracts.")
    if rates and any(r.verified for r in rates) and th.holds_at_c is False:
        out.append(f"At c = {c_val:g} the paper's CFS fail, yet contraction is certified.")
    if sim is not None and sim.eta_bound is not None and network is not None:
        box = 2 * float(np.sqrt(N * (sim.bounds[0] ** 2 + sim.bounds[1] ** 2)))
        out.append(f"Error bound at c = {sim.c:g}: lim sup eta <= {sim.eta_bound:.4g}; measured {sim.eta_tail_max:.4g}"
                   + (f" (valid but loose: any states in the box give eta <= {box:.4g}; the bound shrinks like 1/k)."
                      if sim.eta_bound > box else "."))
    if sim is not None and not sim.inside_box:
        out.append(f"WARNING: the simulated trajectories at c = {sim.c:g} left the assumed box (max |x1| = "
                   f"{sim.bounds[0]:.4g}, max |x2| = {sim.bounds[1]:.4g}): the certificate's assumption FAILED.")
    return out
