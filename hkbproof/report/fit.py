"""The report of `hkbproof fit`, and the identifiability study's table.

`fit_document(res, figs, extra=...)` builds the report; `extra` are further blocks (the QUAD
certificate of the fitted network, `certificate_blocks`) placed in the "Certificates for the
fitted network" section, which otherwise says how to get them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NotRequired, TypedDict

import numpy as np

from hkbproof import paper
from hkbproof.data import preprocess
from hkbproof.fit.estimate import RSE_IDENTIFIABLE, Estimate, FitResult
from hkbproof.fit.protocols import PROTOCOLS
from hkbproof.fit.selection import TIE
from hkbproof.fit.synthetic import Recovery
from hkbproof.model.network import PARAMETER_NAMES
from hkbproof.report.boxes import box_blocks
from hkbproof.report.document import Block, Bullets, Document, Figure, Heading, Paragraph, Table, fmt
from hkbproof.report.simulation import CENTRED, recording_table

if TYPE_CHECKING:
    from hkbproof.quad.study import QuadStudy

FIT_CONVENTIONS = (
    "Model: eq. networkeq with the node dynamics of eq. hkbInternalDynamics; each coupling normalised by "
    "$N_i$, the number of neighbours. The second row, $\\ddot x_{i1} = -(\\alpha_i x_{i1}^2 + \\beta_i x_{i2}^2 - "
    "\\gamma_i) x_{i2} - \\omega_i^2 x_{i1} + u_{i2}$, is linear in $(\\alpha_i, \\beta_i, \\gamma_i, \\omega_i^2)$ "
    "and, for NC, PSC (eq. gsipvc) and HKB (eq. gshkbc), in the coupling's coefficients, given position, "
    "velocity and acceleration. FSC (eq. gsldc) also acts on the position equation, so its velocity state "
    "$x_{i2} = \\dot x_{i1} + c (L_\\mathcal{N} x_1)_i$ is not the derivative of the position: its strength is "
    "found by profiling (for each $c$ the rest is linear). HKB's $a, b, c$ enter only as $ca$ and $cb$."
)


def _est(e: Estimate, digits: int = 3) -> str:
    if not e.identifiable:
        return "not identifiable" + (f" (± {e.stderr:.2g})" if e.stderr is not None else "")
    return f"{e.value:.{digits}g} ± {e.stderr:.2g}" if e.stderr is not None else f"{e.value:.{digits}g}"


def _protocol_rows(res: FitResult) -> tuple[tuple[str, ...], ...]:
    rows = []
    for p in res.protocols:
        cls = p.fit.protocol
        se = np.sqrt(np.maximum(np.diag(p.fit.coupling_cov()), 0))
        coefs = ", ".join(f"{n} = {v:.4g} ± {s:.2g}" for n, v, s in zip(cls.coefficients, p.fit.theta, se,
                                                                         strict=True)) or "–"
        strengths = ", ".join(f"{k} = {_est(e, 4)}" if e.identifiable or not e.note.startswith("set by")
                              else f"{k} = {e.value:g} (normalisation)" for k, e in p.strengths.items()) or "–"
        rows.append((cls.short + (" (chosen)" if p.kind == res.chosen else ""), coefs, strengths,
                     f"{p.fit.cv_error:.4f} ± {p.fit.cv_spread:.2g}",
                     f"{p.fit.cv_folds.min():.4f} to {p.fit.cv_folds.max():.4f}"))
    return tuple(rows)


def _node_rows(res: FitResult) -> tuple[tuple[str, ...], ...]:
    return tuple((n.id, *(_est(n.params[p]) for p in PARAMETER_NAMES), f"{n.residual:.3f}")
                 for n in res.result.nodes)


def _bias_rows(res: FitResult) -> tuple[tuple[str, ...], ...]:
    rows = []
    dt = res.recording.dt
    for name, f in zip(res.recording.names, res.frequencies, strict=True):
        period = 1.0 / f
        gains = [preprocess.savgol_gain(period / h, res.window, dt, d, res.settings.order)
                 for h in (1, 3) for d in (1, 2)]
        rows.append((name, f"{f:.4g}", f"{period:.3g}", *(f"{100 * (1 - g):.2g} %" for g in gains)))
    return tuple(rows)


def _comparison_rows(res: FitResult) -> tuple[tuple[str, ...], ...]:
    m = res.measured
    f = res.fitted.metrics if res.fitted is not None else None
    rows = [("mean $\\rho_g$", f"{m.rho_g_mean:.3f}", fmt(f.rho_g_mean if f else None, 3)),
            ("std $\\rho_g$", f"{m.rho_g_std:.3f}", fmt(f.rho_g_std if f else None, 3))]
    rows += [(f"$\\rho_k$ {name}", f"{m.rho_k[k]:.3f}", fmt(float(f.rho_k[k]) if f else None, 3))
             for k, name in enumerate(res.recording.names)]
    return tuple(rows)


def fit_document(res: FitResult, figs: Mapping[str, str], extra: Sequence[Block] = ()) -> Document:
    """The fit report; `extra` blocks go under "Certificates for the fitted network"."""
    rec, chosen = res.recording, res.result
    cls = PROTOCOLS[res.chosen]
    how = ("chosen by blocked cross-validation" if res.settings.coupling == "auto" else "forced by --coupling")
    fitted_rho = "not simulated" if res.fitted is None else f"{res.fitted.metrics.rho_g_mean:.3f}"
    summary = (f"**{cls.label} ({cls.short})**, {how}, on the {res.graph_source}: "
               f"{chosen.describe()}. Measured mean $\\rho_g$ = {res.measured.rho_g_mean:.3f}; the fitted "
               f"network, simulated from the record's first state, gives {fitted_rho}."
               + (f" {res.fitted_note}." if res.fitted_note else "")
               + (" The recording does not decide the protocol: its held-out errors cannot tell "
                  + ", ".join(PROTOCOLS[k].short for k in res.indistinguishable) + f" from {cls.short} (within the "
                  "folds' noise); both are in the JSON." if res.indistinguishable else "")
               + " With `--out DIR` the fitted network is `DIR/fitted.json` (node ids = the column names).")
    der = (f"Savitzky-Golay filter, order {res.settings.order}, window {res.window:.3g} s "
           f"({preprocess.window_samples(res.window, rec.dt, res.settings.order)} samples"
           + (f", {res.settings.period_fraction:.2g} of the shortest movement period" if res.settings.window is None
              else ", --sg-window")
           + f"); the {res.window / 2:.3g} s at each end, where the filter extrapolates, are not fitted"
           + (f"; {res.window_note}." if res.window_note else "."))
    filtered = any(h.startswith("band-pass") for h in rec.history)
    blocks: list[Block] = [
        Paragraph(summary),
        recording_table(rec),
        Heading("Model and method"),
        Paragraph(FIT_CONVENTIONS),
        Bullets((
            f"derivatives: {der}",
            "least squares weighted by each person's inverse residual variance (two steps); standard errors "
            "cluster-robust with time blocks of one derivative window (the residuals of smoothed derivatives "
            "are correlated in time); they measure the noise, not the bias of the derivatives",
            f"a number is shown only when it is identifiable: its relative standard error is at most "
            f"{RSE_IDENTIFIABLE:g} (95 % interval within ±50 %)",
            f"protocol: {res.settings.folds} contiguous blocks of time held out in turn (half a window left out on "
            "each side); the score is the held-out acceleration error over each person's acceleration variance, "
            "averaged over people; a protocol with fewer coefficients is preferred when within one standard error "
            f"(paired over blocks) or {100 * TIE:g} % of the best",
            *(("**the record was band-pass filtered**: the model is fitted to the filtered movement, whose harmonics "
               "(where α, β, γ and the HKB coupling act) and transients the filter changes; the parameters describe "
               "the filtered record, so fit the unfiltered one when you can",) if filtered else ()),
        )),
        Heading("Protocols"),
        Table(("protocol", "fitted coefficients", "strengths", "CV error (median ± spread)", "over blocks"),
              _protocol_rows(res),
              caption="Every protocol fitted to the record (strengths under the names `simulate` uses); the held-out "
                      "error is the median over the time blocks, its spread 1.4826 x their median absolute deviation, "
                      "so that one block (the start of the record, a transient) does not decide the protocol"),
    ]
    if cls.normalisation:
        blocks.append(Paragraph(f"{cls.short} normalisation: {cls.normalisation}."))
    blocks += [
        Heading("Parameters per person"),
        Table(("person", "$\\alpha$", "$\\beta$", "$\\gamma$", "$\\omega$ (rad/s)", "residual"), _node_rows(res),
              caption=f"{cls.short} fit; residual: rms acceleration residual over rms acceleration"),
        Paragraph("Derivative bias, measured on sinusoids at each person's movement frequency f and its third "
                  "harmonic (where the HKB damping terms show): the attenuation of the filter's velocity and "
                  "acceleration. The identifiability table of the synthetic study (`hkbproof reproduce --only "
                  "fitIdentifiability`) shows what it and the noise do to the parameters."),
        Table(("person", "f (Hz)", "period (s)", "velocity at f", "acceleration at f", "velocity at 3f",
               "acceleration at 3f"), _bias_rows(res), caption="Savitzky-Golay attenuation (0 % is unbiased)"),
        Heading("Measured and fitted"),
        Table(("metric", "measured", "fitted network"), _comparison_rows(res),
              caption="Metrics of the record and of the fitted network simulated over the same duration"),
        Paragraph(f"Phases of both from the Hilbert transform of each {CENTRED[res.measured.center]} position "
                  "over the whole record."),
    ]
    if res.measured.rho_g_p_value is not None:
        level = res.settings.metrics.level
        verdict = "above chance" if res.measured.rho_g_p_value <= level else "not above chance"
        blocks.append(Paragraph(f"Measured mean $\\rho_g$: p = {res.measured.rho_g_p_value:.3g} "
                                f"({res.measured.surrogates[0].rho_g.size} surrogates of each kind, the larger "
                                f"p-value of circular shifts and phase randomisation): {verdict} at level {level:g}."))
    captions = {"fit_positions": "Measured positions (grey) and the fitted network simulated from the record's "
                                 "first state (colour)",
                "fit_rho_g": "Group synchronization $\\rho_g(t)$ measured and of the fitted network",
                "fit_cv": "Cross-validation error per protocol (bars: median over blocks; dots: each block)"}
    blocks += [Figure(figs[k], v) for k, v in captions.items() if k in figs]
    dg = res.diagnostics
    blocks += [Heading("Does the model explain the recording?"),
               Paragraph(dg.verdict[0].upper() + dg.verdict[1:] + "."),
               Table(("person", "Ljung-Box p of the residual", "rho_k recording", "rho_k fitted network"), tuple(
                   (n, f"{p:.3g}", f"{r:.3f}", "–" if dg.rho_k_model is None else f"{dg.rho_k_model[k]:.3f}")
                   for k, (n, p, r) in enumerate(zip(dg.names, dg.ljung_box_p, dg.rho_k_recording, strict=True))),
                   caption="Whiteness of each person's acceleration residual under the chosen protocol (sampled once "
                           "per derivative window, 10 lags), and the group's synchronization in the fitted network "
                           "against the recording's"),
               Paragraph(_linearity_text(res))]
    blocks.append(Heading("Certificates for the fitted network"))
    blocks += list(extra) or [Paragraph("Not computed by `fit`. The fitted network is an ordinary graph.json: run "
                                        "`hkbproof quad DIR/fitted.json` (and `bounds`, `contraction`) on it.")]
    return Document(title=f"hkbproof fit: {rec.source or 'recording'}", blocks=tuple(blocks))


def _linearity_text(res: FitResult) -> str:
    lin = res.diagnostics.linearity
    if lin is None:
        found = "not tested (no coupling, or one that moves the position)"
    else:
        what = "the coupling is not the model's" if lin.rejects else "within what the model explains"
        found = f"the held-out error falls by {100 * lin.improvement:.2g} % ({what})"
    return ("Linearity of the coupling (RESET: the cube of the fitted coupling term as one more column): " + found
            + ". A coupling delay much shorter than the movement period is not tested: it is absorbed into the "
            "strengths (u(t − τ) ≈ u(t) − τ u′(t) raises c1 and lowers c2), which the record cannot tell apart.")


def fit_figures(res: FitResult) -> dict[str, Callable[[Path], None]]:
    from hkbproof.report import figures

    rec = res.recording
    t = rec.t - rec.t[0]

    def positions(stem: Path) -> None:
        import matplotlib.pyplot as plt

        n = rec.N
        fig, axes = plt.subplots(n, 1, figsize=(7.5, 1.1 * n + 0.8), sharex=True, layout="constrained")
        for k, ax in enumerate(np.atleast_1d(axes)):
            ax.plot(t, rec.positions[:, k], color="0.6", lw=1.6)
            if res.fitted is not None:
                ax.plot(res.fitted.trajectory.t, res.fitted.trajectory.positions[:, k], lw=0.9,
                        color=figures.NODE_COLOURS[k % 10])
            ax.set_ylabel(rec.names[k], rotation=0, ha="right", va="center")
        np.atleast_1d(axes)[-1].set_xlabel("time t (s)")
        figures.save(fig, stem)

    def rho_g(stem: Path) -> None:
        series = {"measured": res.measured.rho_g_t}
        if res.fitted is not None:
            series["fitted network"] = res.fitted.metrics.rho_g_t[:t.size]
        figures.plot_series(t[:min(s.size for s in series.values())],
                            {k: v[:min(s.size for s in series.values())] for k, v in series.items()}, stem,
                            ylabel="$\\rho_g(t)$", ylim=(0, 1.02))

    def cv(stem: Path) -> None:
        fig, ax = figures.new_figure(6.0, 3.4)
        for k, p in enumerate(res.protocols):
            ax.bar(k, p.fit.cv_error, color="C1" if p.kind == res.chosen else "C0", alpha=0.7)
            ax.plot(np.full(p.fit.cv_folds.size, k), p.fit.cv_folds, "k.", ms=5)
        ax.set_xticks(range(len(res.protocols)), [PROTOCOLS[p.kind].short for p in res.protocols])
        ax.set_ylabel("held-out error (fraction of variance)")
        figures.save(fig, stem)

    return {"fit_positions": positions, "fit_rho_g": rho_g, "fit_cv": cv}


# ---------------------------------------------------------------- identifiability study

def identifiability_table(rows: Sequence[Recovery]) -> Table:
    def pct(x: float | None) -> str:
        return "–" if x is None else f"{100 * x:.2g} %"

    windows = len({r.window_fraction for r in rows}) > 1
    body = tuple((PROTOCOLS[r.kind].short, f"{r.T:.0f}", f"{100 * r.noise:g} %",
                  *((f"{r.window_fraction:.2g}",) if windows else ()),
                  PROTOCOLS[r.chosen].short + ("" if r.chosen == r.kind else " ✗"), pct(r.omega_error),
                  pct(r.alpha_error), pct(r.beta_error), pct(r.gamma_error), pct(r.strength_error),
                  str(r.not_identifiable), f"{r.rho_g_measured:.3f}", fmt(r.rho_g_fitted, 3)) for r in rows)
    return Table(("true", "T (s)", "noise", *(("window / period",) if windows else ()), "chosen", "max ω error",
                  "α error", "β error", "γ error", "strength error", "not identifiable", "$\\rho_g$ measured",
                  "$\\rho_g$ fitted"), body,
                 caption="Recovery from synthetic recordings of paper-6 (errors relative; α, β, γ: median over "
                         "people; strengths: the largest relative error over those the data set, HKB's a being "
                         "fixed by |a| = 1)")


class IdentifiabilitySettings(TypedDict):
    """The protocol of the identifiability study (`identifiability_document`)."""

    network: str  # the preset recorded
    rate: float  # sampling rate (Hz)
    jitter: float  # timestamp jitter (s)
    seed: int
    lengths: NotRequired[list[float]]  # record lengths (s)
    noises: NotRequired[list[float]]  # noise fractions of each person's amplitude


def identifiability_document(rows: Sequence[Recovery], settings: IdentifiabilitySettings,
                             windows: Sequence[Recovery] = ()) -> Document:
    """The identifiability study (record length x noise; `windows`: the Savitzky-Golay window
    varied) as a report of its own."""
    intro = (f"What `hkbproof fit` recovers from synthetic recordings of {settings['network']} (Table 6nodesTable, "
             "complete graph) under each protocol with the paper's strengths (Table rhoKcomp: 0.15, HKB a = b = -1), "
             f"sampled at {settings['rate']:g} Hz at times jittered by ±{1e3 * float(settings['jitter']):g} ms "
             "(uniform), with white noise of the stated fraction of each person's amplitude (√2 × rms), seeded "
             f"(seed {settings['seed']}). Each record is resampled onto 100 Hz by cubic spline and fitted with the "
             "defaults: Savitzky-Golay order 4 over a quarter of the shortest period, every protocol, the choice "
             "by blocked cross-validation, then the fitted network simulated from the record's first state.")
    return Document(title="hkbproof fit: identifiability on synthetic recordings", blocks=(
        Paragraph(intro),
        identifiability_table(rows),
        Heading("Reading the table"),
        Bullets((
            "✗ marks a protocol chosen wrongly. Strength errors are shown only when the protocol is right.",
            "Noise 0 isolates the bias of the method: the Savitzky-Golay filter attenuates the harmonics through "
            "which α, β, γ (and HKB's b) act, by a few per cent; ω and the linear strengths are nearly unbiased.",
            "α, β, γ act only through departures from the limit cycle. Measurement noise enters the regressors "
            "and shrinks them towards 0 (errors in variables), the more so the less the coupling perturbs the "
            "people: the standard errors do not include this bias.",
            "'not identifiable' counts the node parameters and strengths whose relative standard error exceeds "
            f"{RSE_IDENTIFIABLE:g}; HKB's a is set by the normalisation |a| = 1 and is not counted.",
        )),
        *((Heading("The Savitzky-Golay window"),
           Paragraph("The same fit with the derivative window set to other fractions of the shortest movement period "
                     "(120 s records). A longer window lets less noise into the velocity, so α, β, γ shrink less, "
                     "but it attenuates the harmonics more: HKB's b (through $(x_{i1} - x_{j1})^2$) and FSC's ω "
                     "suffer first. A quarter of the period, the default, keeps every strength within 10 %."),
           identifiability_table(windows)) if windows else ()),
    ))


def certificate_dict(study: QuadStudy) -> dict[str, Any]:
    """The JSON of the fitted network's QUAD result, with its box as `hkbproof quad` gives it
    (and, for a fitted network without coupling, the threshold question's answer)."""
    out = study.result.to_dict()
    out["box"] = {**out["box"], **study.box.to_dict()}
    if study.question:
        out |= {"threshold_question": study.question, "other_couplings": [o.to_dict() for o in study.others]}
    return out


def certificate_blocks(study: QuadStudy) -> list[Block]:
    """The fitted network's QUAD result in the words of `hkbproof quad`: the status and why,
    the certified strengths along the coupling's ray on this box, epsilon, and the box.  A
    fitted network without coupling gets the answer to how strong one must be."""
    result = study.result
    coupling = result.coupling.describe()
    head = (f"for the fitted network under its fitted coupling, {coupling}" if not study.question
            else f"for the fitted network, which has no coupling: {study.question}; under {coupling}")
    lines = [f"QUAD ({paper.thm('qvflcthm')}) {head}: status "
             f"**{result.status}**" + (f" ({result.reason})" if result.reason else "") + "."]
    if result.reason is None and result.threshold is not None and result.threshold.ranges:
        lines.append(f"On this box the coupling's ray is certified at the scales {result.threshold.text()} "
                     f"(the {'fitted strength' if not study.question else 'strength shown'} is scale "
                     f"{result.coupling.scale:.4g}).")
    if result.epsilon is not None:
        lines.append(f"Synchronization error bound ε = {fmt(result.epsilon, 4)}.")
    lines += [f"Along the {o.coupling['kind']} ray: {o.ranges} (status {o.status})." for o in study.others]
    lines.append("`hkbproof quad DIR/fitted.json` gives the full certificate, its re-check and the simulations.")
    return [Paragraph(" ".join(lines)), *box_blocks(study.box)]
