"""Proven bounds on lambda_2(L_N) and lambda_N(L_N) for large sparse graphs.

L_N = D^-1 L (D = diag(N_i)) has the eigenvalues of the pencil (L, D): L x = lambda D x.  By
Sylvester's law of inertia, L - sigma D (congruent to D^-1/2 L D^-1/2 - sigma I) has as many
negative eigenvalues as L_N has eigenvalues below sigma.  Both bounds below rest on that and on
the verified inertia of `verified.inertia.ldl_inertia` (residual r):

* lambda_2 >= sigma - r / min N_i, if the LDL^T of M = L - sigma D has one negative pivot and
  n - 1 positive ones: then lambda_2(M + r I) > 0, and L - (sigma - r / min N_i) D >= M + r I (in
  the Loewner order) has at most one eigenvalue <= 0;
* lambda_N <= tau + r / min N_i, if the LDL^T of tau D - L has only positive pivots (the same
  argument); and always lambda_N <= max_i 2 w_i / N_i (Gershgorin on the rows of L_N, w_i the
  weighted degree), which is exact for every bipartite unweighted regular graph.

sigma and tau are placed just inside the Lanczos estimates (`model.graphs.lambda_extremes`),
0.1 % first; a failed inertia count (Lanczos missed an eigenvalue, or the residual swamped the
margin) retries further inside.  The matrices are formed from the graph's own numbers: the
off-diagonal entries are the weights (exact) and the diagonal's rounding enters as a proven error.

The factorisation runs in a child process within a memory and time budget (`prove_in_budget`):
expanders fill their factor (a random 6-regular graph: about 0.1 n^2 nonzeros), so a large one
is refused with the reason, and the spectrum stays an estimate.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from flint import arb

from hkbproof import progress
from hkbproof.model import graphs
from hkbproof.verified.inertia import gamma, ldl_inertia
from hkbproof.verified.intervals import UNIT_ROUNDOFF

MARGINS = (1e-3, 1e-2, 0.1, 0.5)  # relative distances inside the estimate at which a bound is tried
SECONDS = 60.0  # time budget of one proof (both ends): a factor that takes longer is an expander's
MEMORY_SHARE = 0.6  # of the memory available when the proof starts, at most MEMORY_MAX
MEMORY_MAX = 8 * 2**30


@dataclasses.dataclass(frozen=True, kw_only=True)
class Extremes:
    """Proven lo <= lambda_2(L_N) and lambda_N(L_N) <= hi (`lo` None where no lower bound was
    proven), with how each was obtained."""

    lo: float | None
    hi: float
    detail: str


def _weighted_degrees(adjacency: sp.csr_array) -> tuple[np.ndarray, int]:
    """The float row sums w_i of the weights and the largest number of terms in one of them."""
    return np.asarray(adjacency.sum(axis=1)).ravel(), int(np.diff(adjacency.indptr).max(initial=0))


def _pencil(adjacency: sp.csr_array, counts: np.ndarray, shift: float, sign: float) -> tuple[sp.csc_array, np.ndarray]:
    """sign * (L - shift D) as a float matrix whose off-diagonal entries are exact, and the proven
    bound on the rounding of its diagonal (fl(w_i) errs by gamma_{k-1} w_i, the product and the
    difference by u each: 2 gamma_{k+3} (w_i + |shift| N_i) covers them)."""
    w, k = _weighted_degrees(adjacency)
    diag = sign * (w - shift * counts)
    error = np.nextafter(2.0 * gamma(k + 3) * (w + abs(shift) * counts), np.inf)
    matrix = sp.csc_array(sp.diags_array(diag) - sign * adjacency)
    return matrix, error


def gershgorin_upper(adjacency: sp.csr_array, counts: np.ndarray) -> float:
    """max_i 2 w_i / N_i, rounded up: every eigenvalue of L_N lies in a Gershgorin disc of its rows."""
    w, k = _weighted_degrees(adjacency)
    w_up = w * (1.0 + 2.0 * gamma(k + 1))
    return float(np.nextafter(np.max(2.0 * w_up / counts) * (1.0 + 4.0 * UNIT_ROUNDOFF), np.inf))


def _lower_end(sigma: float, residual: float, n_min: float) -> float:
    """sigma - residual / n_min, rounded down (in arb)."""
    return float((arb(sigma) - arb(residual) / arb(n_min)).lower())


def _upper_end(tau: float, residual: float, n_min: float) -> float:
    return float((arb(tau) + arb(residual) / arb(n_min)).upper())


def prove_extremes(adjacency: sp.csr_array, lam2: float, lamN: float,
                   on_lower: Callable[[Extremes], None] | None = None) -> Extremes:
    """Proven bounds near the estimates lam2, lamN of a connected graph (see the module docstring).
    `on_lower` receives the bounds once lambda_2's is settled (with Gershgorin's lambda_N), before the
    factorisation for lambda_N: a budget that runs out there keeps them."""
    a = sp.csr_array(adjacency, dtype=float)
    counts = graphs.neighbour_counts(a).astype(float)
    n, n_min = a.shape[0], float(counts.min())
    notes = [] if lam2 > 0 else [f"no lower bound tried: the estimate λ2 = {lam2:.3g} is not positive"]
    lo = None
    for margin in MARGINS if lam2 > 0 else ():
        sigma = lam2 * (1.0 - margin)
        matrix, error = _pencil(a, counts, sigma, 1.0)
        try:
            inertia = ldl_inertia(matrix, error)
        except ArithmeticError as err:
            notes.append(f"σ = {sigma:.6g}: {err}")
            continue
        if inertia.negative == 1 and inertia.positive == n - 1:
            lo = _lower_end(sigma, inertia.residual, n_min)
            notes.append(f"λ2 ≥ {lo:.10g}: LDLᵀ of L − σD (σ = {sigma:.10g}) has 1 negative pivot, "
                         f"residual ≤ {inertia.residual:.3g}, {inertia.fill} nonzeros in the factor")
            break
        notes.append(f"σ = {sigma:.6g}: {inertia.negative} negative pivots")
    hi = gershgorin_upper(a, counts)
    how = f"λN ≤ {hi:.10g} (Gershgorin)"
    if on_lower is not None:
        on_lower(Extremes(lo=lo, hi=hi, detail="; ".join([*notes[-1:], how])))
    if hi > lamN * (1.0 + MARGINS[0]):
        for margin in MARGINS[:2]:
            tau = lamN * (1.0 + margin)
            matrix, error = _pencil(a, counts, tau, -1.0)
            try:
                inertia = ldl_inertia(matrix, error)
            except ArithmeticError:
                continue
            if inertia.negative == 0 and inertia.positive == n:
                bound = _upper_end(tau, inertia.residual, n_min)
                if bound < hi:
                    hi, how = bound, f"λN ≤ {bound:.10g}: LDLᵀ of τD − L (τ = {tau:.10g}) is positive definite"
                break
    return Extremes(lo=lo, hi=hi, detail="; ".join([*notes[-1:], how]))


def _memory_budget() -> int:
    """MEMORY_SHARE of MemAvailable (Linux), at most MEMORY_MAX; MEMORY_MAX / 2 where unknown."""
    try:
        with open("/proc/meminfo") as f:
            avail = next(int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable"))
    except (OSError, StopIteration, ValueError):
        return MEMORY_MAX // 2
    return int(min(MEMORY_MAX, MEMORY_SHARE * avail))


def _worker(path: str, lam2: float, lamN: float, memory: int) -> dict[str, object]:
    """The child's side of `prove_in_budget`: cap the address space at its current size plus
    `memory` (Linux), then prove."""
    try:
        import resource

        with open("/proc/self/statm") as f:
            current = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        resource.setrlimit(resource.RLIMIT_AS, (current + memory, current + memory))
    except (ImportError, OSError, ValueError):
        pass  # no cap where the platform has none: the time budget still holds

    def partial(found: Extremes) -> None:
        print(json.dumps(dataclasses.asdict(found)), flush=True)

    try:
        found = prove_extremes(sp.csr_array(sp.load_npz(path)), lam2, lamN, on_lower=partial)
    except MemoryError:
        return {"failure": "memory"}
    return dataclasses.asdict(found)


def _last_result(out: str, *, proven: bool = False) -> dict[str, Any] | None:
    """The last complete JSON line the child printed (None if none); with `proven`, the last one
    that holds a proven lambda_2."""
    for line in reversed(out.strip().splitlines()):
        try:
            found = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(found, dict) and (not proven or ("failure" not in found and found.get("lo") is not None)):
            return found
    return None


def prove_in_budget(adjacency: sp.csr_array, lam2: float, lamN: float, *, seconds: float | None = None,
                    memory: int | None = None) -> Extremes | str:
    """`prove_extremes` in a child process (`python -m hkbproof.verified.spectrum`: no state of the
    caller's is shared, and a factor that exhausts its memory takes only the child down), or the
    reason it could not finish: the factor does not fit in `memory` bytes (default
    `_memory_budget()`), or the proof takes longer than `seconds` (default SECONDS)."""
    memory = _memory_budget() if memory is None else memory
    seconds = SECONDS if seconds is None else seconds
    gib = memory / 2**30
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}  # the caller's hkbproof
    with tempfile.TemporaryDirectory(prefix="hkbproof-spectrum-") as tmp:
        path = os.path.join(tmp, "graph.npz")
        sp.save_npz(path, sp.csr_array(adjacency, dtype=float))
        cmd = [sys.executable, "-m", "hkbproof.verified.spectrum", path, repr(float(lam2)), repr(float(lamN)),
               str(memory)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        start = time.monotonic()
        while True:
            try:
                out, err = proc.communicate(timeout=min(1.0, seconds))
                break
            except subprocess.TimeoutExpired:
                waited = time.monotonic() - start
                if waited >= seconds:
                    proc.kill()
                    out, err = proc.communicate()
                    late = f"did not finish within {seconds:g} s (the factor fills in: a well-connected graph)"
                    kept = _last_result(out, proven=True)
                    if kept is not None:
                        return Extremes(lo=kept["lo"], hi=kept["hi"],
                                        detail=f"{kept['detail']}; the LDLᵀ of τD − L {late}")
                    return f"the LDLᵀ proof {late}"
                progress.step("spectrum of L_N: verified LDLᵀ", int(waited), int(seconds), detail="seconds")
    found = _last_result(out) or {"failure": "memory"}
    if "failure" not in found:
        return Extremes(**found)
    kept = _last_result(out, proven=True)  # lambda_2's bound, printed before the lambda_N factorisation failed
    if kept is not None:
        return Extremes(lo=kept["lo"], hi=kept["hi"], detail=f"{kept['detail']}; the LDLᵀ of τD − L failed")
    lines = err.strip().splitlines()
    if found["failure"] == "memory" or "MemoryError" in err or "bad_alloc" in err or proc.returncode < 0:
        return f"the LDLᵀ factor does not fit in the memory budget ({gib:.3g} GiB; a well-connected graph fills it in)"
    return f"the LDLᵀ proof failed ({lines[-1] if lines else f'exit status {proc.returncode}'})"


if __name__ == "__main__":
    print(json.dumps(_worker(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]))))
