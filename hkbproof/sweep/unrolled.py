"""RK4 for many members on one small graph with the network unrolled: what large sweeps run.

`lanes` streams a lane block's state through memory node by node: a stage does about one
useful flop per double it loads, so loads bound it.  Here the right-hand side of the whole
network, for one member, is generated as straight-line code for the graph at hand (the
coupling matrix's entries as literals, eq. networkeq with eq. hkbInternalDynamics, the
entrainment eq. hkbExtSig and the coupling eq. gsldc / gsipvc / gshkbc).  The loop over the
LANES members of a block is then the only loop of a step; it vectorises, and the 2N states,
the four stages and the node parameters stay in registers through the step: the block's
work array is read and written once per step.

The price is a compile per graph (about 10 s at N = 6).  The generated module is written to
a cache folder (`cache_dir`) and numba caches its machine code beside it, so a graph
compiles once per machine.  Lane blocks run on a thread pool (`lanes.Threaded`).
`kernels.integrate_batch(kernel="unrolled")` runs it; sweeps choose it by `worthwhile`.
Same scheme, step, samples, entrainment phasor and divergence handling as
`lanes` (tests check that both agree to rounding).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import DIVERGENCE_BOUND
from hkbproof.io import write_atomic
from hkbproof.sweep.lanes import _FM, LANES, RESEED, STAGE, Threaded

MAX_NODES = 16  # graphs it is generated for: the code grows with the coupling matrix's entries,
MAX_ENTRIES = 160  # and so does the compile (paper-6, 36 entries: about 10 s)
MIN_MEMBER_STEPS = 2 * 10**7  # sweeps below this (1000 cells at T = 200, dt = 0.01) stay on `lanes`


def applies(n_nodes: int, entries: int) -> bool:
    """Whether a graph of n_nodes whose coupling matrix has `entries` stored entries is small
    enough to unroll."""
    return n_nodes <= MAX_NODES and entries <= MAX_ENTRIES


def worthwhile(adjacency: sp.csr_array, member_steps: float) -> bool:
    """The sweeps' choice: unroll a small graph when the work (members x steps) is large
    enough that a once-per-machine compile pays back (about 0.5 ms saved per member at
    20000 steps on paper-6).  The coupling matrix has at most nnz(A) + N entries."""
    n = adjacency.shape[0]
    return applies(n, adjacency.nnz + n) and member_steps >= MIN_MEMBER_STEPS


class _Rows:
    """The row layout of a block's work array W (rows of LANES doubles, flattened so that
    every access is at an offset the compiler knows: no run-time overlap checks)."""

    def __init__(self, n: int) -> None:
        names = [f"{q}{i}" for i in range(n) for q in ("al", "be", "ga", "om2")]
        names += ["c1", "c2", "amp", "rotc", "rots", "sin", "cos"]
        names += [f"y{x}{i}" for i in range(n) for x in "pv"]  # the state
        self.index = {name: k for k, name in enumerate(names)}

    def __len__(self) -> int:
        return len(self.index)

    def at(self, name: str) -> str:
        return f"W[{self.index[name] * LANES} + w]"


def _literal(x: float) -> str:
    return repr(float(x))


def _rhs(kind: int, csr: tuple[np.ndarray, np.ndarray, np.ndarray], invn: np.ndarray,
         p: list[str], v: list[str], z: str, out: str) -> list[str]:
    """Lines setting {out}p{i}, {out}v{i} = f(t, x) at positions p, velocities v and zeta z.
    The coupling matrix in csr is L (with its diagonal) for FSC and PSC, A for HKB, as in
    `kernels._coupling_csr`."""
    indptr, indices, wts = csr
    lines = []
    for i in range(len(invn)):
        entries = [(int(indices[e]), float(wts[e])) for e in range(indptr[i], indptr[i + 1]) if wts[e] != 0.0]
        kp = v[i]
        kv = f"-(al{i} * {p[i]} * {p[i]} + be{i} * {v[i]} * {v[i]} - ga{i}) * {v[i]} - om2{i} * {p[i]} + {z}"
        if entries and kind in (1, 2):
            lp = " + ".join(f"{_literal(a)} * {p[j]}" for j, a in entries)  # (L p)_i
            lv = " + ".join(f"{_literal(a)} * {v[j]}" for j, a in entries)  # (L v)_i
            g = _literal(invn[i])
            if kind == 1:  # FSC, eq. gsldc: -(c Gamma_k / N_i) (L x_k)_i on both components
                kp += f" - c1 * {g} * ({lp})"
                kv += f" - c2 * {g} * ({lv})"
            else:  # PSC, eq. gsipvc: -(1/N_i) (c1 (L p)_i + c2 (L v)_i) on the velocity
                kv += f" - {g} * (c1 * ({lp}) + c2 * ({lv}))"
        elif entries and kind == 3:  # HKB, eq. gshkbc: (1/N_i) sum_j a_ij (c a + c b d1^2) d2
            terms = " + ".join(f"{_literal(a)} * (c1 + c2 * ({p[i]} - {p[j]}) ** 2) * ({v[i]} - {v[j]})"
                               for j, a in entries)
            kv += f" + {_literal(invn[i])} * ({terms})"
        lines += [f"{out}p{i} = {kp}", f"{out}v{i} = {kv}"]
    return lines


def _step_body(kind: int, csr: tuple[np.ndarray, np.ndarray, np.ndarray], invn: np.ndarray, rows: _Rows) -> list[str]:
    """One RK4 step of one member (lane w): load, rotate the entrainment phasor (as
    `lanes._zeta_step`), four stages, store y_{n+1}."""
    n = len(invn)
    at = rows.at
    lines = [f"c1 = {at('c1')}", f"c2 = {at('c2')}"]
    for i in range(n):
        lines += [f"{q}{i} = {at(q + str(i))}" for q in ("al", "be", "ga", "om2")]
        lines += [f"p{i} = {at(f'yp{i}')}", f"v{i} = {at(f'yv{i}')}"]
    lines += [f"s = {at('sin')}", f"co = {at('cos')}", f"rc = {at('rotc')}", f"rs = {at('rots')}",
              f"za = {at('amp')}", "z0 = za * s", "sm = s * rc + co * rs", "cm = co * rc - s * rs",
              "zm = za * sm", "s = sm * rc + cm * rs", f"{at('sin')} = s", f"{at('cos')} = cm * rc - sm * rs",
              "z1 = za * s"]
    p = [f"p{i}" for i in range(n)]
    v = [f"v{i}" for i in range(n)]
    lines += _rhs(kind, csr, invn, p, v, "z0", "k1")
    for stage, (h, z) in enumerate((("h2", "zm"), ("h2", "zm"), ("dt", "z1")), start=2):
        lines += [f"u{stage}{x}{i} = {x}{i} + {h} * k{stage - 1}{x}{i}" for i in range(n) for x in "pv"]
        lines += _rhs(kind, csr, invn, [f"u{stage}p{i}" for i in range(n)], [f"u{stage}v{i}" for i in range(n)],
                      z, f"k{stage}")
    lines += [f"{at(f'y{x}{i}')} = {x}{i} + h6 * (k1{x}{i} + 2.0 * (k2{x}{i} + k3{x}{i}) + k4{x}{i})"
              for i in range(n) for x in "pv"]
    return lines


# The module generated for one graph.  Every access to W is at a literal offset, so that the
# compiler sees which rows each loop reads and writes.
_TEMPLATE = '''\
"""Generated by hkbproof.sweep.unrolled for one graph: do not edit (see that module)."""
import numba
import numpy as np


@numba.njit(fastmath={fm}, cache=True, nogil=True)
def integrate(first, last, alpha, beta, gamma, omega, x0, coef1, coef2, amp, freq, dt, n_steps, every, out,
              diverged):
    h2, h6 = dt / 2, dt / 6
    for blk in range(first, last):
        b0 = blk * {lanes}
        W = np.zeros({size})
        bad = np.zeros({lanes}, dtype=np.bool_)
        staged = np.empty(({lanes}, {n2}, {stage}))
        for w in range({lanes}):
            b = b0 + w
{init}
            W[{c1} + w] = coef1[b]
            W[{c2} + w] = coef2[b]
            W[{amp} + w] = amp[b]
            W[{rotc} + w] = np.cos(freq[b] * h2)
            W[{rots} + w] = np.sin(freq[b] * h2)
        for step in range(n_steps + 1):
            if step % every == 0:  # flag and park diverging lanes (lanes._check_and_park), then the sample
                for w in range({lanes}):
                    ok = 0
{check}
                    if ok < {n2} or bad[w]:
                        bad[w] = True
{park}
                m = step // every  # staged, then a cache line per record (lanes._emit, lanes._flush)
                ms = m % {stage}
                for w in range({lanes}):
{emit}
                if ms == {stage} - 1 or m == out.shape[3] - 1:
                    for w in range({lanes}):
                        for q in range({n2}):
                            for jr in range(ms + 1):
                                out[b0 + w, q // 2, q % 2, m - ms + jr] = staged[w, q, jr]
            if step == n_steps:
                break
            if step % {reseed} == 0:  # exact (sin, cos) of w t now and then, as lanes does
                for w in range({lanes}):
                    W[{sin} + w] = np.sin(freq[b0 + w] * (step * dt))
                    W[{cos} + w] = np.cos(freq[b0 + w] * (step * dt))
            for w in range({lanes}):
{body}
        for w in range({lanes}):
            diverged[b0 + w] = bad[w]
'''


def source(kind: int, indptr: np.ndarray, indices: np.ndarray, wts: np.ndarray, invn: np.ndarray) -> str:
    """The generated module for one coupling kind (the `kernel_code`) and coupling matrix
    (CSR, see `_rhs`); invn[i] = 1/N_i."""
    n = len(invn)
    rows = _Rows(n)
    at = rows.at
    body = _step_body(kind, (indptr, indices, wts), invn, rows)
    off = {name: k * LANES for name, k in rows.index.items()}
    fastmath = "{" + ", ".join(repr(f) for f in sorted(_FM)) + "}"
    states = [(i, c, x) for i in range(n) for c, x in enumerate("pv")]

    def block(lines: list[str], depth: int) -> str:
        return "\n".join(" " * depth + line for line in lines)

    init = [f"{at(q + str(i))} = {arr}[{i}, b]" for i in range(n)
            for q, arr in (("al", "alpha"), ("be", "beta"), ("ga", "gamma"))]
    init += [f"{at(f'om2{i}')} = omega[{i}, b] ** 2" for i in range(n)]
    init += [f"{at(f'y{x}{i}')} = x0[{i}, {c}, b]" for i, c, x in states]
    return _TEMPLATE.format(
        fm=fastmath, lanes=LANES, stage=STAGE, size=len(rows) * LANES, n2=2 * n, reseed=RESEED,
        **{k: off[k] for k in ("c1", "c2", "amp", "rotc", "rots", "sin", "cos")},
        init=block(init, 12),
        check=block([f"ok += abs({at(f'y{x}{i}')}) < {_literal(DIVERGENCE_BOUND)}" for i, c, x in states], 20),
        park=block([f"{at(f'y{x}{i}')} = 0.0" for i, c, x in states], 24),
        emit=block([f"staged[w, {2 * i + c}, ms] = np.nan if bad[w] else {at(f'y{x}{i}')}"
                    for i, c, x in states], 20),
        body=block(body, 16))


def cache_dir() -> Path:
    """Where generated modules (and numba's cache of them) live: $HKBPROOF_CACHE_DIR, else
    $XDG_CACHE_HOME/hkbproof/unrolled (~/.cache by default); a temporary folder for this
    process when that cannot be written."""
    env = os.environ.get("HKBPROOF_CACHE_DIR")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hkbproof"
    folder = base / "unrolled"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    return Path(tempfile.mkdtemp(prefix="hkbproof-unrolled-"))


@functools.lru_cache(maxsize=64)
def _load(text: str) -> Threaded:
    digest = hashlib.sha256(text.encode()).hexdigest()[:20]
    path = cache_dir() / f"rk4_{digest}.py"
    if not path.is_file() or path.read_text() != text:
        write_atomic(path, text)
    spec = importlib.util.spec_from_file_location(f"hkbproof_unrolled_{digest}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # numba's cache finds a function's globals by its module's name
    spec.loader.exec_module(module)
    return Threaded(module.integrate)


def compiled(kind: int, indptr: np.ndarray, indices: np.ndarray, wts: np.ndarray,
             invn: np.ndarray) -> Threaded:
    """The generated integrator for this kind and coupling matrix (compiled on first call,
    from numba's cache when this graph ran before).  It takes the arguments of
    `lanes._integrate_lanes` after invn."""
    return _load(source(kind, indptr, indices, wts, invn))
