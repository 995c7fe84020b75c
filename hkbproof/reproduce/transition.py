"""Beyond the paper: the HKB transition (Haken, Kelso & Bunz 1985), the classic two-person
result the paper's model comes from, computed from the full 4-dimensional model and compared
with the averaged prediction (`dyad.transition`)."""

from __future__ import annotations

import math
from typing import Any

from hkbproof.dyad.transition import Pair, averaged, averaged_critical_frequency, critical_frequency
from hkbproof.model.couplings import HKBCoupling
from hkbproof.report.document import Figure, Paragraph, Table
from hkbproof.reproduce import Context, Section, Verdict, recipe

# HKB's signs: the linear term attracts (a < 0, in-phase), the cubic one favours anti-phase (b > 0)
A, B = -1.0, 10.0
GAMMAS = {True: (0.1, 0.5), False: (0.1, 0.3, 0.5)}  # --quick, full
STRENGTHS = {True: (0.001,), False: (0.001, 0.01)}
AGREE = 0.02  # the averaged frequency within 2 % of the full model's at gamma = 0.1


@recipe("hkbTransition")
def hkb_transition(ctx: Context) -> Section:
    from hkbproof.report.dyad import potential_figure

    rows: list[tuple[str, ...]] = []
    data: list[dict[str, Any]] = []
    for c in STRENGTHS[ctx.quick]:
        for g in GAMMAS[ctx.quick]:
            pair = Pair(alpha=1.0, beta=1.0, gamma=g, omega=1.0, coupling=HKBCoupling(a=A, b=B, c=c))
            w_avg = averaged_critical_frequency(pair)
            if w_avg is None:  # cannot happen: -4 gamma b / a > alpha for every gamma here
                raise RuntimeError(f"hkbTransition: no averaged transition at gamma = {g:g}")
            w_full = critical_frequency(pair, 0.7 * w_avg, 1.4 * w_avg)
            closed = math.sqrt((-4 * g * B / A - 1.0) / 3.0)
            diff = None if w_full is None else w_avg / w_full - 1
            rows.append((f"{g:g}", f"{c:g}", f"{closed:.5f}", f"{w_avg:.5f}",
                         "not found" if w_full is None else f"{w_full:.5f}",
                         "–" if diff is None else f"{100 * diff:+.2f} %"))
            data.append({"gamma": g, "c": c, "omega_c_closed_form": closed, "omega_c_averaged": w_avg,
                         "omega_c_floquet": w_full, "relative_difference": diff})
    g0, c0 = min(GAMMAS[ctx.quick]), min(STRENGTHS[ctx.quick])
    low = next(d for d in data if d["gamma"] == g0 and d["c"] == c0)
    ok = low["relative_difference"] is not None and abs(low["relative_difference"]) <= AGREE
    w_c = float(low["omega_c_averaged"])
    base = Pair(alpha=1.0, beta=1.0, gamma=g0, omega=w_c, coupling=HKBCoupling(a=A, b=B, c=c0))
    curves = {f"$\\omega = {f:g}\\,\\omega_c$ ({f * w_c:.3g})": averaged(base.at(f * w_c)) for f in (0.8, 1.2)}
    name = "hkb_transition_potential"
    potential_figure(curves)(ctx.figure(name))
    verdict = Verdict(
        item="HKB transition: anti-phase lost where b/a = 1/4 (two identical nodes, HKB coupling a = −1, b = 10)",
        paper="not in the paper (Haken, Kelso & Bunz 1985: by averaging)",
        ours=f"full model's Floquet multipliers: ω_c = {_fmt(low['omega_c_floquet'])} against the averaged "
             f"{w_c:.5f} at γ = {g0:g}, c = {c0:g} ("
             + ("–" if low["relative_difference"] is None else f"{100 * low['relative_difference']:+.2f} %") + ")",
        verdict="beyond the paper", reason="" if ok else f"the averaged prediction misses by more than {AGREE:.0%}")
    blocks = (
        Paragraph("Two identical nodes (α = β = 1) under HKB coupling with a = −1 (attracting, in-phase) and b = 10 "
                  "(favouring anti-phase). Averaging gives $\\dot\\phi = -a_H \\sin\\phi - 2 b_H \\sin 2\\phi$ with "
                  "$a_H = -c(a + b r^2/2)$, $b_H = c b r^2/8$ and $r^2 = 4\\gamma/(\\alpha + 3\\beta\\omega^2)$: "
                  "anti-phase is stable while $b_H/a_H > 1/4$, i.e. below $\\omega_c^2 = (-4\\gamma b/a - "
                  "\\alpha)/(3\\beta)$. The full model's anti-phase orbit $x_2 = -x_1$ is found at each frequency, "
                  "its monodromy split into the orbit's plane and the transverse block, and the frequency at which "
                  "the largest transverse multiplier reaches 1 bracketed on a grid and bisected. The difference "
                  "grows with γ (the orbit departs from a sine) and with c (the coupling changes the amplitude, "
                  "which averaging keeps at the uncoupled one)."),
        Table(("γ", "c", "ω_c closed form", "ω_c averaged (numerical)", "ω_c full model (Floquet)",
               "averaged − full, relative"), tuple(rows)),
        Figure(f"figures/{name}.png", "The averaged relative-phase potential V(φ) = −a cos φ − b cos 2φ below and "
                                      "above the transition: the minimum at 180° disappears"),
    )
    extra: dict[str, Any] = {"a": A, "b": B, "cases": data}
    return Section(name="hkbTransition", title="The HKB transition, computed (beyond the paper)", blocks=blocks,
                   verdicts=(verdict,), figures=(f"{name}.png",), data=extra)


def _fmt(x: float | None) -> str:
    return "not found" if x is None else f"{x:.5f}"
