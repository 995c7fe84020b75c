"""Parameter sweeps: a JSON spec, its grid of cells, batched simulation and the metrics kept.

A spec names a base network (preset or graph.json), optionally a coupling and an
entrainment, the swept parameters (grids {"start", "stop", "num"} or lists) and the metrics
to keep.  Every cell is one network of eq. networkeq (nodes eq. hkbInternalDynamics,
coupling eq. gsldc / gsipvc / gshkbc, entrainment eq. hkbExtSig) integrated by
`kernels.integrate_batch`; its phase metrics follow eqs. r1-r3 and entrIndexHKB exactly as
`metrics.sync_metrics` computes them, on the decimated output.  Cells are grouped in chunks
of `chunk_size` in C order of the grid; a chunk's numbers depend on its cells only, so
results are identical whatever the executor or chunk size (see `executors`).

Output is kept every `sample_every` = 5 steps (0.05 s at dt = 0.01) by default: measured on
16 random cells of all four couplings, decimating to 0.1 s moves rho_g_mean, rho_k, rho_E
by at most 6.4e-4 but the standard deviation of rho_g(t) by 1.1e-3; at 0.05 s every metric
stays within 7.4e-4 of the accurate path (simulate at dt = 0.01 + metrics.sync_metrics).

Swept parameter names: c, c1, c2, a, b (of the coupling kind), A_zeta and omega_zeta (the
entrainment), alpha, beta, gamma, omega (every node) or alpha[k] ... (node k), x0_seed
(initial states uniform in [-P, P] x [-V, V], "x0_range": [P, V], default [2, 0.5]) and
graph_seed (a random weighted graph G(N, p) with weights in (0, w_max],
"random_graph": {"p": 0.6, "w_max": 2}).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from . import graphs, kernels
from .errors import InputError
from .io import finite_number, network_from_dict, read_network_data
from .metrics_batch import batch_metrics
from .model import Network, coupling_from_dict

METRICS = ("rho_g_mean", "rho_g_std", "rho_E", "rho_k", "eta_tail_max")
STATUS = {0: "ok", 1: "diverged", 2: "invalid graph"}
COUPLING_PARAMS = {"nc": (), "fsc": ("c",), "psc": ("c1", "c2"), "hkb": ("a", "b", "c")}
_NODE_PARAM = re.compile(r"^(alpha|beta|gamma|omega)(?:\[(\d+)\])?$")
_SPEC_KEYS = {"network", "coupling", "entrainment", "sweep", "T", "dt", "sample_every", "metrics",
              "chunk_size", "random_graph", "x0_range", "name"}


def _grid(name: str, g: Any) -> np.ndarray:
    """A grid {"start", "stop", "num"} (inclusive, like numpy.linspace) or an explicit list."""
    if isinstance(g, dict):
        if set(g) != {"start", "stop", "num"}:
            raise InputError(f"sweep.{name}: a grid needs exactly 'start', 'stop', 'num', got {sorted(g)}")
        num = g["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"sweep.{name}: 'num' must be a positive integer, got {num!r}")
        start = finite_number(g["start"], f"sweep.{name}.start")
        return np.linspace(start, finite_number(g["stop"], f"sweep.{name}.stop"), num)
    if isinstance(g, list):
        if not g:
            raise InputError(f"sweep.{name}: empty list of values")
        return np.array([finite_number(v, f"sweep.{name}[{k}]") for k, v in enumerate(g)])
    raise InputError(f"sweep.{name}: expected a grid {{start, stop, num}} or a list, got {g!r}")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SweepPlan:
    """A validated spec.  `spec` is its normalised JSON form (network data embedded, so
    workers on other machines need no files); `dims`/`coords` describe the grid."""

    spec: dict[str, Any]
    network: Network
    dims: tuple[str, ...]
    coords: dict[str, np.ndarray]
    metrics: tuple[str, ...]
    T: float
    dt: float
    sample_every: int
    chunk_size: int

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.coords[d].size for d in self.dims)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    @property
    def n_chunks(self) -> int:
        return -(-self.n_cells // self.chunk_size)

    @property
    def key(self) -> str:
        """A digest of the normalised spec: a store belongs to exactly one sweep."""
        return hashlib.sha256(json.dumps(self.spec, sort_keys=True).encode()).hexdigest()[:16]

    def cell_values(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """The swept values of cells start..stop-1 (C order over `dims`)."""
        idx = np.unravel_index(np.arange(start, stop), self.shape)
        return {d: self.coords[d][i] for d, i in zip(self.dims, idx, strict=True)}


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read a spec file; malformed JSON is an InputError naming line and column."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such spec file")
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{p.name}: malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    if not isinstance(data, dict):
        raise InputError(f"{p.name}: a sweep spec must be a JSON object")
    net = data.get("network")
    if isinstance(net, str) and not Path(net).is_absolute() and (p.parent / net).exists():
        data["network"] = str(p.parent / net)  # paths in a spec are relative to the spec
    return data


def plan_sweep(raw: dict[str, Any]) -> SweepPlan:
    """Validate a spec (see the module docstring) into a SweepPlan; errors name the field."""
    unknown = set(raw) - _SPEC_KEYS
    if unknown:
        raise InputError(f"spec: unknown field {sorted(unknown)[0]!r} "
                         f"(expected some of {', '.join(sorted(_SPEC_KEYS))})")
    if "network" not in raw:
        raise InputError("spec.network: missing (a preset name or a graph.json path)")
    net_data = raw["network"]
    if not isinstance(net_data, dict):
        if not isinstance(net_data, str):
            raise InputError(f"spec.network: expected a preset name, a path or an object, got {net_data!r}")
        net_data, _ = read_network_data(net_data)
    network = network_from_dict(net_data, "spec.network")
    if "coupling" in raw:
        network = network.replace(coupling=coupling_from_dict(raw["coupling"]))
    ent = raw.get("entrainment", network.entrainment.to_dict() if network.entrainment else None)
    if ent is not None and (not isinstance(ent, dict) or set(ent) != {"amplitude", "frequency"}):
        raise InputError('spec.entrainment: expected {"amplitude": A, "frequency": w}')
    sweep = raw.get("sweep")
    if not isinstance(sweep, dict) or not sweep:
        raise InputError("spec.sweep: expected an object naming at least one swept parameter")
    kind = network.coupling.kind
    coords: dict[str, np.ndarray] = {}
    for name, g in sweep.items():
        m = _NODE_PARAM.match(name)
        if m and m.group(2) is not None and int(m.group(2)) >= network.N:
            raise InputError(f"sweep.{name}: node {m.group(2)} does not exist (N = {network.N})")
        if not (m or name in ("A_zeta", "omega_zeta", "x0_seed", "graph_seed") or name in COUPLING_PARAMS[kind]):
            allowed = (*COUPLING_PARAMS[kind], "A_zeta", "omega_zeta", "alpha", "beta", "gamma", "omega",
                       "omega[k]", "x0_seed", "graph_seed")
            raise InputError(f"sweep.{name}: unknown parameter for coupling {kind!r} "
                             f"(expected one of {', '.join(allowed)})")
        values = _grid(name, g)
        if name in ("c", "c1", "c2", "A_zeta") and np.any(values < 0):
            raise InputError(f"sweep.{name}: must be non-negative, got {values.min()}")
        if name == "omega_zeta" and np.any(values <= 0):
            raise InputError(f"sweep.{name}: must be positive, got {values.min()}")
        if name.endswith("seed") and np.any(values != np.round(values)):
            raise InputError(f"sweep.{name}: seeds must be integers")
        coords[name] = values
    entrained = ent is not None or "A_zeta" in coords or "omega_zeta" in coords
    if entrained and ent is None and "omega_zeta" not in coords:
        raise InputError("sweep.A_zeta: needs an entrainment frequency (spec.entrainment or a swept omega_zeta)")
    if entrained:
        ent = {"amplitude": finite_number((ent or {}).get("amplitude", 0.0), "spec.entrainment.amplitude"),
               "frequency": finite_number((ent or {}).get("frequency", 1.0), "spec.entrainment.frequency")}
    T = finite_number(raw.get("T", 200.0), "spec.T")
    dt = finite_number(raw.get("dt", 0.01), "spec.dt")
    if T <= 0:
        raise InputError(f"spec.T: must be positive, got {T}")
    if dt <= 0 or dt > T / 10:
        raise InputError(f"spec.dt: must be positive and at most T/10, got {dt}")
    every = raw.get("sample_every", 5)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1 or round(T / dt) % every:
        raise InputError(f"spec.sample_every: must be a positive integer dividing T/dt = {round(T / dt)}, "
                         f"got {every!r}")
    default_metrics = ["rho_g_mean", "rho_g_std"] + (["rho_E"] if entrained else [])
    metrics = raw.get("metrics", default_metrics)
    if not isinstance(metrics, list) or not metrics:
        raise InputError(f"spec.metrics: expected a non-empty list of {', '.join(METRICS)}")
    for mname in metrics:
        if mname not in METRICS:
            raise InputError(f"spec.metrics: unknown metric {mname!r} (expected some of {', '.join(METRICS)})")
    if "rho_E" in metrics and not entrained:
        raise InputError("spec.metrics: rho_E needs an entrainment (spec.entrainment, A_zeta or omega_zeta)")
    chunk = raw.get("chunk_size", 256)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"spec.chunk_size: must be a positive integer, got {chunk!r}")
    rg = raw.get("random_graph", {"p": 0.6, "w_max": 2.0})
    if "graph_seed" in coords and (not isinstance(rg, dict) or set(rg) != {"p", "w_max"}):
        raise InputError('spec.random_graph: expected {"p": P, "w_max": W}')
    x0r = raw.get("x0_range", [2.0, 0.5])
    if not isinstance(x0r, list) or len(x0r) != 2:
        raise InputError("spec.x0_range: expected [P, V]")
    spec = {"name": str(raw.get("name", "")), "network": network.to_dict(), "entrainment": ent,
            "sweep": {d: coords[d].tolist() for d in coords}, "T": T, "dt": dt, "sample_every": every,
            "metrics": list(metrics), "chunk_size": chunk, "random_graph": rg,
            "x0_range": [finite_number(x0r[0], "spec.x0_range[0]"), finite_number(x0r[1], "spec.x0_range[1]")]}
    return SweepPlan(spec=spec, network=network, dims=tuple(coords), coords=coords, metrics=tuple(metrics),
                     T=T, dt=dt, sample_every=every, chunk_size=chunk)


def plan_from_normalised(spec: dict[str, Any]) -> SweepPlan:
    """Rebuild a plan in a worker from `SweepPlan.spec` (no file access)."""
    raw = {k: v for k, v in spec.items() if k != "entrainment" or v is not None}
    raw["sweep"] = dict(spec["sweep"])
    return plan_sweep(raw)


def _cells_batch(plan: SweepPlan, values: dict[str, np.ndarray], adjacency: Any) -> kernels.Batch:
    """The kernel inputs for some cells that share a graph."""
    net = plan.network
    b = next(iter(values.values())).size
    params = {p: np.repeat(getattr(net, p)[:, None], b, axis=1) for p in ("alpha", "beta", "gamma", "omega")}
    x0 = np.repeat(net.x0[:, :, None], b, axis=2)
    strengths = dict(net.coupling.strengths())
    ent = plan.spec["entrainment"] or {"amplitude": 0.0, "frequency": 1.0}
    s = {k: np.full(b, float(v)) for k, v in strengths.items() if k != "Gamma"}
    amp, freq = np.full(b, ent["amplitude"]), np.full(b, ent["frequency"])
    for name, vals in values.items():
        m = _NODE_PARAM.match(name)
        if m:
            rows = slice(None) if m.group(2) is None else int(m.group(2))
            params[m.group(1)][rows] = vals
        elif name == "A_zeta":
            amp = vals.copy()
        elif name == "omega_zeta":
            freq = vals.copy()
        elif name == "x0_seed":
            lim = np.array(plan.spec["x0_range"])
            for k, seed in enumerate(vals.astype(int)):
                x0[:, :, k] = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(net.N, 2)) * lim
        elif name in s:
            s[name] = vals.copy()
    kind = net.coupling.kind
    gam = strengths.get("Gamma", [1.0, 1.0])
    coef = {"nc": (np.zeros(b), np.zeros(b)), "fsc": (s.get("c", 0) * gam[0], s.get("c", 0) * gam[1]),
            "psc": (s.get("c1"), s.get("c2")), "hkb": (s.get("c", 0) * s.get("a", 0), s.get("c", 0) * s.get("b", 0))}
    c1, c2 = (np.asarray(v, dtype=float) * np.ones(b) for v in coef[kind])
    return kernels.Batch(adjacency=sp.csr_array(adjacency), kind=kind, **params, x0=x0, coef1=c1, coef2=c2,
                         amplitude=amp, frequency=freq)


def compute_chunk(spec: dict[str, Any], k: int) -> dict[str, np.ndarray]:
    """Simulate chunk k of a sweep and return {metric: (cells, ...) array, 'status': (cells,)}.

    A pure function of (spec, k): this is what every executor runs."""
    plan = plan_from_normalised(spec)
    start, stop = k * plan.chunk_size, min((k + 1) * plan.chunk_size, plan.n_cells)
    values = plan.cell_values(start, stop)
    n = stop - start
    out = {m: np.full((n, plan.network.N) if m == "rho_k" else n, np.nan) for m in plan.metrics}
    status = np.zeros(n, dtype=np.int8)
    groups = np.zeros(n, dtype=int) if "graph_seed" not in values else values["graph_seed"].astype(int)
    for g in np.unique(groups):
        sel = np.flatnonzero(groups == g)
        adjacency = plan.network.adjacency
        if "graph_seed" in values:
            rg = plan.spec["random_graph"]
            adjacency = graphs.random_weighted_graph(plan.network.N, rg["p"], rg["w_max"], int(g))
            try:
                graphs.check_adjacency(adjacency)
            except InputError:
                status[sel] = 2
                continue
        batch = _cells_batch(plan, {d: v[sel] for d, v in values.items()}, adjacency)
        traj = kernels.integrate_batch(batch, T=plan.T, dt=plan.dt, sample_every=plan.sample_every)
        for name, arr in batch_metrics(traj, batch.frequency, plan.metrics).items():
            out[name][sel] = arr
        status[sel] = np.where(traj.diverged, 1, 0)
    out["status"] = status
    return out
