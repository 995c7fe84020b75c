"""Beyond the paper, its stated next step: fitting the model to recordings.  How well does
`hkbproof fit` recover known networks from recordings like the rocking-chair ones, as a
function of record length and measurement noise?"""

from __future__ import annotations

from hkbproof.fit.synthetic import Recovery, identifiability_study
from hkbproof.model.couplings import COUPLINGS
from hkbproof.report.document import Bullets, Paragraph
from hkbproof.report.fit import IdentifiabilitySettings, identifiability_document, identifiability_table
from hkbproof.reproduce import Context, Section, Verdict, recipe

REQUIRED = (120.0, 0.02)  # the case: 120 s at 100 Hz, noise 2 % of the amplitude, +-1 ms jitter
WINDOWS = (0.25, 0.33, 0.4)  # Savitzky-Golay windows compared, as fractions of the shortest period


def _grid(quick: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return ((60.0, 120.0), (0.02,)) if quick else ((30.0, 60.0, 120.0), (0.0, 0.02, 0.05))


def _verdicts(rows: tuple[Recovery, ...]) -> tuple[Verdict, ...]:
    req = [r for r in rows if abs(r.T - REQUIRED[0]) < 0.5 and r.noise == REQUIRED[1]]
    if not req:
        return ()
    chosen = sum(r.chosen == r.kind for r in req)
    omega = max(r.omega_error for r in req)
    strengths = [r.strength_error for r in req if r.strength_error is not None]
    drho = max(abs(r.rho_g_fitted - r.rho_g_measured) for r in req if r.rho_g_fitted is not None)
    cases = ", ".join(f"{COUPLINGS[r.kind].short} -> {COUPLINGS[r.chosen].short}" for r in req)
    return (
        Verdict(item="protocol recovered from 120 s at 100 Hz, 2 % noise, ±1 ms jitter", paper="(next step, not done)",
                ours=f"{chosen} of {len(req)} ({cases})", verdict="beyond the paper"),
        Verdict(item="ω recovered (same records)", paper="–", ours=f"largest error {100 * omega:.2g} %",
                verdict="beyond the paper"),
        Verdict(item="coupling strengths recovered (same records)", paper="–",
                ours=f"largest error {100 * max(strengths, default=float('nan')):.2g} %", verdict="beyond the paper"),
        Verdict(item="mean ρ_g of the fitted network against the record's", paper="–",
                ours=f"largest difference {drho:.3f}", verdict="beyond the paper"),
    )


@recipe("fitIdentifiability")
def fit_identifiability(ctx: Context) -> Section:
    lengths, noises = _grid(ctx.quick)
    rows = identifiability_study(lengths=lengths, noises=noises)
    windows = () if ctx.quick else identifiability_study(lengths=(120.0,), noises=(0.0, 0.02), fractions=WINDOWS)
    settings: IdentifiabilitySettings = {"network": "paper-6", "rate": 100.0, "jitter": 1e-3, "lengths": list(lengths),
                                         "noises": list(noises), "seed": 0}
    data = {**settings, "rows": [r.to_dict() for r in rows], "windows": [r.to_dict() for r in windows]}
    files = ctx.publish("fit_identifiability", lambda figs: identifiability_document(rows, settings, windows), data,
                        {})
    blocks = (
        Paragraph("Synthetic recordings of `paper-6` (Table 6nodesTable) under each protocol with the paper's "
                  "strengths (Table rhoKcomp: 0.15; HKB a = b = -1), sampled at 100 Hz with ±1 ms timestamp jitter "
                  "and white noise of the stated fraction of each person's amplitude, are fitted by `hkbproof fit` "
                  "(resampled by cubic spline, Savitzky-Golay derivatives, protocol by blocked cross-validation). "
                  "Full report: `fit_identifiability.md`."),
        identifiability_table(rows),
        Bullets((
            "noise 0: what remains is the bias of the Savitzky-Golay derivatives (and of resampling the jitter)",
            "α, β, γ are the least well determined: on a limit cycle they act only through departures from it, and "
            "measurement noise in the regressors shrinks them (errors in variables), more for uncoupled people",
            "HKB's a is fixed by the normalisation |a| = 1 and never counted as identified",
        )),
    )
    return Section(name="fitIdentifiability", title="Beyond the paper: fitting recordings, what is identifiable",
                   blocks=blocks, verdicts=_verdicts(rows), files=files, data=data)
