"""From a recording to an HKB network: per-person parameters, the coupling, the protocol.

`fit_recording` takes a `Recording` (uniform grid) and, on the given graph or the complete
graph, fits every protocol that positions alone can identify (`fit.protocols`):

* NC, PSC (eq. gsipvc) and HKB (eq. gshkbc) act on the acceleration only, so the velocity is
  the derivative of the position and eq. networkeq is linear in (alpha_i, beta_i, gamma_i,
  omega_i^2) and in the coupling's coefficients: weighted least squares;
* FSC (eq. gsldc) moves the position too: its velocity state is hidden, and its strength c
  is found by profiling (for each c the rest is linear), Gamma = (1, 1);
* HKB's a, b, c enter only as c a and c b: the fit normalises |a| = 1 and says that a is
  set by the normalisation, not by the data;
* "entrained, uncoupled" (`fit.drive`): no coupling and a common drive A sin(w t + phi)
  with A, w and phi fitted, so that people who follow one metronome are not called coupled.

Velocity and acceleration come from a Savitzky-Golay filter (`data.preprocess.derivatives`, order
4, window a quarter of the shortest movement period; the samples within half a window of
either end, where the filter extrapolates, are not fitted).  The protocol is chosen by
blocked cross-validation in time (`fit.selection.choose`); all are reported.

A parameter is *identifiable* when its 95 % interval is tighter than +-50 % of its value
(relative standard error <= 1/4: `RSE_IDENTIFIABLE`); one that is not is reported as such,
not as a number, though the fitted network needs a value and keeps the estimate.  The
fitted network is then simulated (DOP853) from the record's first state over the record's
duration and its metrics set beside the measured ones.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from hkbproof.data import preprocess
from hkbproof.data.recordings import Recording
from hkbproof.errors import InputError, SimulationDiverged, WorkBudgetExceeded
from hkbproof.fit import protocols as fp
from hkbproof.fit import selection
from hkbproof.fit.diagnostics import Diagnostics, Linearity, diagnose
from hkbproof.fit.drive import parameters as drive_parameters
from hkbproof.model.couplings import COUPLINGS, Coupling
from hkbproof.model.network import PARAMETER_NAMES, Network
from hkbproof.simulation.experiment import MetricSettings, SimulationResult, run_simulation
from hkbproof.simulation.metrics import SyncMetrics, sync_metrics

RSE_IDENTIFIABLE = 0.25

@dataclasses.dataclass(frozen=True, kw_only=True)
class FitSettings:
    """`coupling`: 'auto' (chosen by cross-validation) or a kind to use whatever the scores;
    `window` (s) and `order` of the Savitzky-Golay derivatives (None: `period_fraction`, a
    quarter, of the shortest period); `folds` of the blocked cross-validation; `metrics` for the measured and
    simulated metrics (surrogates, seed, level); `simulate` the fitted network or not."""

    coupling: str = "auto"
    window: float | None = None
    period_fraction: float = preprocess.SG_PERIOD_FRACTION
    order: int = preprocess.SG_ORDER
    folds: int = 5
    metrics: MetricSettings = dataclasses.field(default_factory=MetricSettings)
    simulate: bool = True

    def __post_init__(self) -> None:
        if self.coupling not in fp.FIT_KINDS:
            raise InputError(f"`coupling` {self.coupling!r}: expected one of {', '.join(fp.FIT_KINDS)}")
        if self.window is not None and not (np.isfinite(self.window) and self.window > 0):
            raise InputError(f"`window` {self.window!r}: expected a positive duration in s")
        if not 0 < self.period_fraction <= 1:
            raise InputError(f"period fraction {self.period_fraction!r}: expected a fraction in (0, 1]")
        if not 2 <= self.order <= 6:
            raise InputError(f"Savitzky-Golay order {self.order}: expected 2 to 6 (the acceleration needs >= 2)")
        if not 3 <= self.folds <= 20:
            raise InputError(f"`folds` {self.folds}: expected 3 to 20")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Estimate:
    """A fitted number with its standard error and whether the data identify it."""

    value: float
    stderr: float | None
    identifiable: bool
    note: str = ""


def _estimate(value: float, se: float | None, note: str = "", fixed: bool = False) -> Estimate:
    ok = (not fixed and se is not None and np.isfinite(se) and value != 0
          and se <= RSE_IDENTIFIABLE * abs(value))
    return Estimate(value=float(value), stderr=None if se is None or not np.isfinite(se) else float(se),
                    identifiable=bool(ok), note=note)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class NodeFit:
    """One person's parameters; `residual` is the rms acceleration residual over the rms
    acceleration (0 a perfect fit)."""

    id: str
    params: dict[str, Estimate]
    residual: float

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, **{k: e.value for k, e in self.params.items()},
                "stderr": {k: e.stderr for k, e in self.params.items()},
                "identifiable": {k: e.identifiable for k, e in self.params.items()},
                "notes": {k: e.note for k, e in self.params.items() if e.note},
                "residual": self.residual}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class ProtocolResult:
    """One protocol as fitted: its coupling (strengths, each an Estimate), nodes, CV score."""

    fit: fp.ProtocolFit
    strengths: dict[str, Estimate]
    nodes: tuple[NodeFit, ...]

    @property
    def kind(self) -> str:
        return self.fit.kind

    @property
    def coupling(self) -> Coupling:
        return self.fit.coupling

    def describe(self) -> str:
        """The coupling, and the drive of the entrained protocol."""
        ent = self.fit.entrainment
        if ent is None:
            return self.coupling.describe()
        return (f"no coupling; a common drive A sin(w t + phi) with A = {ent.amplitude:.4g}, w = {ent.frequency:.4g} "
                f"rad/s, phi = {ent.phase:.3g} rad")

    def to_dict(self) -> dict[str, Any]:
        protocol = self.fit.protocol
        se = np.sqrt(np.maximum(np.diag(self.fit.coupling_cov()), 0))
        return {"kind": self.kind, "cv_error": self.fit.cv_error, "cv_spread": self.fit.cv_spread,
                "cv_folds": self.fit.cv_folds.tolist(),
                **{k: e.value for k, e in self.strengths.items()},
                "stderr": {k: e.stderr for k, e in self.strengths.items()},
                "identifiable": {k: e.identifiable for k, e in self.strengths.items()},
                "coefficients": {name: {"value": float(v), "stderr": float(s)}
                                 for name, v, s in zip(protocol.coefficients, self.fit.theta, se, strict=True)},
                "normalisation": protocol.normalisation,
                "entrainment": None if self.fit.entrainment is None else self.fit.entrainment.to_dict()}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class FitResult:
    """Everything `hkbproof fit` reports."""

    recording: Recording
    adjacency: np.ndarray
    graph_source: str
    settings: FitSettings
    window: float  # s, of the derivatives
    window_note: str  # why the window is not the default one, if it is not
    frequencies: np.ndarray  # Hz, each person's movement frequency
    protocols: tuple[ProtocolResult, ...]
    chosen: str
    indistinguishable: tuple[str, ...]  # protocols the held-out errors cannot tell from the chosen one
    network: Network
    measured: SyncMetrics
    fitted: SimulationResult | None
    diagnostics: Diagnostics
    fitted_note: str = ""

    @property
    def result(self) -> ProtocolResult:
        return next(p for p in self.protocols if p.kind == self.chosen)

    def network_dict(self) -> dict[str, Any]:
        """The fitted graph.json: what `simulate`, `quad`, `bounds` and `contraction` load."""
        data = self.network.to_dict()
        data["graph"]["T"] = self.recording.duration
        data["graph"]["description"] = (f"fitted by hkbproof fit to {self.recording.source or 'a recording'} "
                                        f"({self.chosen} chosen; graph: {self.graph_source})")
        return data

    def to_dict(self) -> dict[str, Any]:
        res = self.result
        fitted = None
        if self.fitted is not None:
            fm = self.fitted.metrics
            fitted = {"rho_g_mean": fm.rho_g_mean, "rho_g_std": fm.rho_g_std, "rho_k": fm.rho_k.tolist()}
        return {
            "source": self.recording.source, "recording": self.recording.to_dict(),
            "graph": self.graph_source,
            "derivatives": {"method": "Savitzky-Golay", "order": self.settings.order, "window": self.window,
                            "window_note": self.window_note},
            "frequencies": self.frequencies.tolist(),
            "coupling": {"kind": self.chosen, **{k: e.value for k, e in res.strengths.items()}},
            "chosen_by": "cross-validation" if self.settings.coupling == "auto" else "--coupling",
            "indistinguishable_from_chosen": list(self.indistinguishable),
            "diagnostics": self.diagnostics.to_dict(),
            "nodes": [n.to_dict() for n in res.nodes],
            "protocols": [p.to_dict() for p in self.protocols],
            "measured": {"center": self.measured.center,
                         "rho_g_mean": self.measured.rho_g_mean, "rho_g_std": self.measured.rho_g_std,
                         "rho_k": self.measured.rho_k.tolist(), "rho_g_p_value": self.measured.rho_g_p_value,
                         "rho_k_p_value": None if self.measured.rho_k_p_value is None
                         else self.measured.rho_k_p_value.tolist()},
            "fitted": fitted, "fitted_note": self.fitted_note,
            "network": self.network_dict(),
        }


# ---------------------------------------------------------------- the fit

def _data(rec: Recording, adjacency: np.ndarray, der: preprocess.Derivatives, folds: int) -> fp.FitData:
    rows = slice(der.half, rec.t.size - der.half)
    m = rec.t.size - 2 * der.half
    if m < folds * (der.samples + 4):
        raise InputError(f"{rec.source or 'recording'}: {rec.duration:g} s is too short to fit with a derivative "
                         f"window of {der.window:g} s and {folds} folds (needs about "
                         f"{(folds + 1) * der.window:g} s)")
    idx = np.arange(m)
    return fp.FitData(t=rec.t[rows] - rec.t[0], p=der.position[rows], v=der.velocity[rows], a=der.acceleration[rows],
                      adjacency=adjacency,
                      blocks=idx // der.samples, folds=np.minimum(idx * folds // m, folds - 1), margin=der.half)


def _strengths(fit: fp.ProtocolFit) -> dict[str, Estimate]:
    """The coupling's strengths (or the drive's amplitude, frequency and phase) with standard
    errors by the delta method (numerical Jacobian of `from_coefficients`, or of
    `fit.drive.parameters`); strengths set by the normalisation are marked."""
    theta, cov = fit.theta, fit.coupling_cov()
    if fit.kind == fp.ENTRAINED:
        values, se = _delta(drive_parameters, theta, cov)
        return {name: _estimate(values[name], float(se[k])) for k, name in enumerate(values)}
    cls = COUPLINGS[fit.kind]
    if not cls.parameters:
        return {}
    base, se = _delta(lambda th: {n: cls.from_coefficients(th).strengths()[n] for n in cls.parameters}, theta, cov)
    out = {}
    for k, name in enumerate(base):
        fixed = name in cls.fixed
        note = f"set by the normalisation {cls.normalisation.split(':')[0]}" if fixed else ""
        if name in cls.nonneg and base[name] == 0.0 and theta.size:
            note = "at 0, the bound of its admissible range (the unconstrained fit is not positive)"
        out[name] = _estimate(base[name], None if fixed else float(se[k]), note, fixed=fixed)
    return out


def _delta(of: Callable[[np.ndarray], dict[str, float]], theta: np.ndarray,
           cov: np.ndarray) -> tuple[dict[str, float], np.ndarray]:
    """(of(theta), the standard errors of its values by the delta method): `of` maps the
    coefficients to named numbers; its Jacobian by central differences."""
    base = of(theta)
    names = list(base)
    jac = np.zeros((len(names), theta.size))
    for j in range(theta.size):
        h = 1e-6 * max(abs(theta[j]), 1e-3)
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        s_up, s_down = of(up), of(down)
        jac[:, j] = [(s_up[n] - s_down[n]) / (2 * h) for n in names]
    return base, np.sqrt(np.maximum(np.diag(jac @ cov @ jac.T), 0))


def _nodes(fit: fp.ProtocolFit, names: tuple[str, ...], scale: np.ndarray) -> tuple[NodeFit, ...]:
    se = fit.node_stderr()
    out = []
    for i, name in enumerate(names):
        alpha, beta, gamma, w2 = fit.nodes[i]
        params = {"alpha": _estimate(alpha, se[i, 0]), "beta": _estimate(beta, se[i, 1]),
                  "gamma": _estimate(gamma, se[i, 2])}
        if w2 > 0:
            omega = float(np.sqrt(w2))
            params["omega"] = _estimate(omega, se[i, 3] / (2 * omega))
        else:
            params["omega"] = Estimate(value=0.0, stderr=None, identifiable=False,
                                       note=f"omega^2 fitted as {w2:.3g} <= 0: no natural frequency")
        resid = float(np.sqrt((fit.residuals[:, i] ** 2).mean() / scale[i]))
        out.append(NodeFit(id=name, params=params, residual=resid))
    return tuple(out)


def complete_graph(n: int) -> np.ndarray:
    return np.ones((n, n)) - np.eye(n)


FIT_MAX_VALUES = 2_000_000  # samples x people a fit takes (about a minute on 2 cores); beyond: the budget


def fit_recording(recording: Recording, *, adjacency: np.ndarray | None = None, graph_source: str = "",
                  settings: FitSettings | None = None) -> FitResult:
    """Fit an HKB network to `recording` on `adjacency` (column order; default the complete
    graph): every protocol, the chosen one as a Network, and its simulation beside the record."""
    settings = settings or FitSettings()
    rec = recording
    if rec.positions.size > FIT_MAX_VALUES:
        raise WorkBudgetExceeded(f"{rec.t.size} samples of {rec.N} people ({rec.positions.size:.3g} values) exceed the "
                                 f"fit's work budget of {FIT_MAX_VALUES:.3g}: resample to a lower rate or fit a "
                                 "shorter stretch of the record")
    a = complete_graph(rec.N) if adjacency is None else np.asarray(adjacency, dtype=float)
    if a.shape != (rec.N, rec.N):
        raise InputError(f"graph: {a.shape[0]} nodes for {rec.N} people")
    freqs = preprocess.movement_frequencies(rec.positions, rec.dt)
    window = settings.window or preprocess.savgol_window(freqs, rec.dt, settings.order, settings.period_fraction)
    der, data, fits = _fit_all(rec, a, window, settings)
    drive = _faster_drive(fits, der, rec.dt, settings.order) if settings.window is None else None
    window_note = ""
    if drive is not None:  # the derivatives must resolve the drive too: again with its period in the window
        window = preprocess.savgol_window(np.append(freqs, drive), rec.dt, settings.order, settings.period_fraction)
        der, data, fits = _fit_all(rec, a, window, settings)
        window_note = (f"the window is set by the fitted drive's frequency, {drive:.3g} Hz: the first pass's window "
                       f"passed less than {DRIVE_GAIN:g} of the drive's acceleration")
    forced = (f for f in fits if f.kind == settings.coupling)
    chosen = selection.choose(fits) if settings.coupling == "auto" else next(forced)
    protocols = tuple(ProtocolResult(fit=f, strengths=_strengths(f), nodes=_nodes(f, rec.names, data.scale))
                      for f in fits)
    network = _network(rec, a, der, next(p for p in protocols if p.kind == chosen.kind))
    sm = settings.metrics
    measured = sync_metrics(rec.positions, n_surrogates=sm.n_surrogates, seed=sm.seed, center=sm.center)
    fitted, note = None, "not simulated"
    if settings.simulate:
        try:
            fitted = run_simulation(network, T=rec.duration, dt=rec.dt,
                                    settings=MetricSettings(seed=sm.seed, level=sm.level, center=sm.center))
            note = ""
        except SimulationDiverged as exc:
            note = f"the fitted network diverges: {exc}"
        except WorkBudgetExceeded as exc:  # the fit stands; only its simulation could not be made
            note = f"the fitted network could not be simulated: {exc}"
    best = next(p for p in protocols if p.kind == chosen.kind)
    diag = diagnose(rec.names, best.fit.residuals, der.samples, rho_g=measured.rho_g_mean, rho_k=measured.rho_k,
                    model_rho_g=None if fitted is None else fitted.metrics.rho_g_mean,
                    model_rho_k=None if fitted is None else fitted.metrics.rho_k,
                    linearity=_linearity(best.fit, data))
    return FitResult(diagnostics=diag, recording=rec, adjacency=a, graph_source=graph_source or "complete graph",
                     settings=settings, window=der.window, window_note=window_note, frequencies=freqs,
                     protocols=protocols, chosen=chosen.kind,
                     indistinguishable=selection.indistinguishable(fits, chosen), network=network,
                     measured=measured, fitted=fitted, fitted_note=note)


def _fit_all(rec: Recording, a: np.ndarray, window: float,
             settings: FitSettings) -> tuple[preprocess.Derivatives, fp.FitData, list[fp.ProtocolFit]]:
    """The derivatives with this window, the rows, and every protocol fitted to them."""
    der = preprocess.derivatives(rec.positions, rec.dt, window, settings.order)
    data = _data(rec, a, der, settings.folds)
    return der, data, [fp.fit_protocol(kind, data) for kind in fp.PROTOCOL_KINDS]


DRIVE_GAIN = 0.95  # the derivatives are made again when they pass less of the fitted drive than this


def _faster_drive(fits: list[fp.ProtocolFit], der: preprocess.Derivatives, dt: float, order: int) -> float | None:
    """The fitted drive's frequency (Hz) when the drive explains the record (`selection.
    drive_explains`) and the window's acceleration passes less than DRIVE_GAIN of it (a drive
    faster than the people's movement), else None."""
    drive = next(f for f in fits if f.kind == fp.ENTRAINED).entrainment
    assert drive is not None
    hz = drive.frequency / (2 * np.pi)
    passed = preprocess.savgol_gain(1.0 / hz, der.window, dt, 2, order)
    return hz if passed < DRIVE_GAIN and selection.drive_explains(fits) else None


def _linearity(fit: fp.ProtocolFit, data: fp.FitData) -> Linearity | None:
    """RESET on the chosen coupling (`fit.diagnostics.Linearity`), for a coupling acting on
    the acceleration only; None for no coupling, or one that moves the position."""
    if fit.kind not in COUPLINGS or fit.coupling.kind == "nc" or fit.coupling.moves_position:
        return None
    return Linearity(folds=tuple(float(v) for v in fit.cv_folds),
                     folds_with_cube=tuple(float(v) for v in fp.linearity_folds(fit, data)))


def _network(rec: Recording, a: np.ndarray, der: preprocess.Derivatives, res: ProtocolResult) -> Network:
    """The fitted network, started from the record's first smoothed state."""
    alpha, beta, gamma, omega = (np.array([n.params[name].value for n in res.nodes]) for name in PARAMETER_NAMES)
    p0, v0 = der.position[0], der.velocity[0]
    if res.fit.coupling.moves_position:  # x2 = x1' + Gamma_11 L_N x1 (FSC)
        from hkbproof.model.graphs import normalised_laplacian

        gam = res.fit.coupling.gamma()
        assert gam is not None
        v0 = v0 + gam[0, 0] * normalised_laplacian(a) @ p0
    return Network(adjacency=a, x0=np.column_stack([p0, v0]), coupling=res.coupling, entrainment=res.fit.entrainment,
                   name=f"fitted to {rec.source}" if rec.source else "fitted", node_ids=rec.names, alpha=alpha,
                   beta=beta, gamma=gamma, omega=omega)
