"""Run the soundness campaign at scale and write reports/SOUNDNESS.md.

    python benchmarks/soundness_campaign.py     # 1000 QUAD, 100 contraction, 200 + 10 bounds, 200 + 10 spectrum cases
    python benchmarks/soundness_campaign.py --quad 200 --contraction 20 --bounds 40 --spectrum 40 --spectrum-large 2

Cases run in parallel processes (one per core); every case is seeded, so the counts are
reproducible.  See hkbproof/campaign.py for what a case does.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hkbproof.io import write_atomic
from hkbproof.soundness.campaign import (
    Case,
    Summary,
    bounds_case,
    contraction_case,
    exact_case,
    large_bounds_case,
    quad_case,
    spectrum_case,
)
from hkbproof.soundness.quad_proven import quad_proven_case

SEED = 1_000_000


def by_kind(cases: list[Case]) -> dict[str, dict[str, int]]:
    """Bounds cases counted by coupling kind (the detail's first word) and status."""
    out: dict[str, dict[str, int]] = {}
    for c in cases:
        if c.kind == "bounds":
            row = out.setdefault(c.detail.split()[0], {"proven": 0, "strip": 0, "none": 0})
            row[c.status] += 1
    return out


def _run(pool: ProcessPoolExecutor, case: Callable[[int], Case], seeds: range, what: str,
         chunksize: int = 1) -> list[Case]:
    """The cases of these seeds, in seed order; progress to stderr every ten cases."""
    out: list[Case] = []
    t0 = time.perf_counter()
    for k, result in enumerate(pool.map(case, seeds, chunksize=chunksize), start=1):
        out.append(result)
        if k % 10 == 0 or k == len(seeds):
            print(f"{what}: {k}/{len(seeds)} cases, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


AUDIT_MARKER = "<!-- the audit below is kept by benchmarks/soundness_campaign.py -->"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quad", type=int, default=1000)
    ap.add_argument("--contraction", type=int, default=100)
    ap.add_argument("--bounds", type=int, default=200)
    ap.add_argument("--bounds-large", type=int, default=10)
    ap.add_argument("--quad-proven", type=int, default=100)
    ap.add_argument("--spectrum", type=int, default=200)
    ap.add_argument("--spectrum-large", type=int, default=10)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "reports" / "SOUNDNESS.md")
    args = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip() or "unknown"
    t0 = time.perf_counter()
    with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
        cases = [exact_case(g) for g in (0.0, -0.3)]  # the exact constructions (soundness.exact)
        cases += _run(pool, quad_case, range(SEED, SEED + args.quad), "quad", chunksize=4)
        cases += _run(pool, quad_proven_case, range(SEED + 6 * 10**6, SEED + 6 * 10**6 + args.quad_proven),
                      "quad on proven sets")
        cases += _run(pool, contraction_case, range(SEED + 10**6, SEED + 10**6 + args.contraction), "contraction")
        cases += _run(pool, bounds_case, range(SEED + 2 * 10**6, SEED + 2 * 10**6 + args.bounds), "bounds")
        cases += _run(pool, spectrum_case, range(SEED + 3 * 10**6, SEED + 3 * 10**6 + args.spectrum), "spectrum")
    # the large cases run one at a time: each proof has a child process and the memory budget to itself
    cases += [spectrum_case(SEED + 4 * 10**6 + k, large=True) for k in range(args.spectrum_large)]
    cases += [large_bounds_case(SEED + 5 * 10**6 + k) for k in range(args.bounds_large)]
    seconds = time.perf_counter() - t0
    summary = Summary(cases=tuple(cases))
    counts = summary.counts()
    skipped = {}
    for c in cases:
        if not (c.runs_checked or c.runs_left_box) and c.kind in ("fsc", "psc", "hkb"):
            key = c.detail.split(" (")[0] if "skipped" in c.detail else c.detail
            key = "certified only at stiff strengths (skipped)" if "skipped" in c.detail else key
            skipped[key] = skipped.get(key, 0) + 1
    lines = [
        "# Soundness campaign",
        "",
        f"`python benchmarks/soundness_campaign.py --quad {args.quad} --contraction {args.contraction} "
        f"--bounds {args.bounds} --bounds-large {args.bounds_large} --quad-proven {args.quad_proven} "
        f"--spectrum {args.spectrum} "
        f"--spectrum-large {args.spectrum_large}` "
        f"({seconds:.0f} s on {os.cpu_count()} cores, {platform.processor() or platform.machine()}, seeds from "
        f"{SEED}, code of commit {commit}). What a case does: `hkbproof/campaign.py`.",
        "",
        "| quantity | count |",
        "|---|---|",
        f"| QUAD cases (random connected graphs of 3-12 nodes, weights over three decades) | {counts['quad_cases']} |",
        f"| ... certified (a re-checked certificate on the box) | {counts['quad_certified']} |",
        "| ... by coupling (fsc / psc / hkb) | " + " / ".join(str(counts["quad_by_coupling"][k])
                                                       for k in ("fsc", "psc", "hkb")) + " |",
        f"| runs from random states inside the box, checked against the transient bound at every t | "
        f"{counts['runs_checked']} |",
        f"| runs that left the box (hypothesis 4 fails: not a test of the bound) | {counts['runs_left_box']} |",
        f"| worst max_t eta(t) / bound(t) | {counts['worst_eta_over_bound']:.4g} |",
        f"| QUAD on proven sets (3-8 nodes, fsc or psc from max γ_i / λ2 to 8 times it; box and node sets from "
        f"`prove_bounds`, M_i over the node ellipses) | {counts['quad_proven_cases']} |",
        f"| ... certified / with M_i over the node ellipses | {counts['quad_proven_certified']} / "
        f"{counts['quad_proven_on_ellipses']} |",
        f"| ... worst max_t eta(t) / bound(t), runs from the proven set | {counts['worst_proven_eta_over_bound']} |",
        f"| contraction cases (complete graphs, random boxes) | {counts['contraction_cases']} |",
        f"| ... with a verified threshold | {counts['contraction_certified']} |",
        f"| worst max_z mu(J(z, c)) + rate on 20,000 random points | {counts['worst_measure_plus_rate']} |",
        f"| bounds cases (random graphs of 3-8 nodes; fsc, psc, hkb with b <= 0; 30 % forced; and "
        f"{args.bounds_large} fsc graphs of 3000-6000 nodes, one ellipse for every node) | {counts['bounds_cases']} |",
        f"| ... a set proven (node-wise or network) / the velocity strip alone | {counts['bounds_proven']} / "
        f"{counts['bounds_strip_only']} |",
        f"| runs from random states of the proven set (half the nodes on its boundary), every sample checked | "
        f"{counts['bounds_runs_checked']} |",
        f"| worst max_t value / level over the proven constraints (starts at 0.999) | "
        f"{counts['worst_level_ratio']} |",
        f"| spectrum cases (tori, weighted sparse, random regular, two clusters and a weak edge; 500-2500 nodes, "
        f"{args.spectrum_large} of 3200-4500; estimates off by x1/3-x3) | {counts['spectrum_cases']} |",
        f"| ... λ2 proven by verified inertia | {counts['spectrum_lambda2_proven']} |",
        f"| worst proven bound over the dense eigenvalue (λ2 lower, λN upper; ≤ 1 is sound) | "
        f"{counts['worst_spectrum_ratio']} |",
        f"| **violations** | **{counts['violations']}** |",
        "",
        "QUAD cases without a certificate, by reason:",
        "",
        *[f"- {k}: {v}" for k, v in sorted(skipped.items(), key=lambda kv: -kv[1])],
        "",
        "Bounds cases by coupling and outcome (set proven / strip alone / nothing):",
        "",
        *[f"- {k}: {' / '.join(str(v[s]) for s in ('proven', 'strip', 'none'))}" for k, v in by_kind(cases).items()],
        "",
        "```json",
        json.dumps(counts, indent=1),
        "```",
        "",
    ]
    # the audit of the re-checks below the marker is written by hand and kept across runs
    kept = args.out.read_text().split(AUDIT_MARKER, 1) if args.out.exists() else []
    audit = AUDIT_MARKER + kept[1] if len(kept) == 2 else ""
    write_atomic(args.out, "\n".join(lines) + ("\n" + audit if audit else ""))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
