"""Parameter sweeps: a JSON spec, its grid of cells, batched simulation and the metrics kept.

A spec names a base network (preset or graph.json), optionally a coupling and an
entrainment, the swept parameters (grids {"start", "stop", "num"} or lists) and the metrics
to keep.  Every cell is one network of eq. networkeq (nodes eq. hkbInternalDynamics,
coupling eq. gsldc / gsipvc / gshkbc, entrainment eq. hkbExtSig) integrated by
`kernels.integrate_batch`; its phase metrics follow eqs. r1-r3 and entrIndexHKB exactly as
`simulation.metrics.sync_metrics` computes them, on the decimated output.  Cells are grouped in chunks
of `chunk_size` in C order of the grid; a chunk's numbers depend on its cells only, so
results are identical whatever the executor or chunk size (see `executors`).

Output is kept every `sample_every` = 5 steps (0.05 s at dt = 0.01) by default, on the
record of the paper's N_T = T / Delta T samples over [0, T) (`kernels.steps`; T = 200: 4000
samples).  Measured by benchmarks/bench_sampling.py on 64 cells of all four couplings (one
DOP853 solution at rtol 1e-12 read on each grid): against the accurate path's 0.01 s grid,
the 0.05 s record moves rho_g_mean and rho_E by at most 1.9e-4, rho_k by 6.2e-4 and the std
of rho_g(t) by 8.0e-4; a 0.1 s record moves that std by 3.3e-3.

Swept parameter names: c, c1, c2, a, b (of the coupling kind), A_zeta and omega_zeta (the
entrainment), alpha, beta, gamma, omega (every node) or alpha[ID] ... (the node with that id
in the graph file; the presets number their nodes 1..N as the paper does), x0_seed
(initial states uniform in [-P, P] x [-V, V], "x0_range": [P, V], default [2, 0.5]) and
graph_seed (a random weighted graph G(N, p) with weights in (0, w_max],
"random_graph": {"p": 0.6, "w_max": 2}).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import threading
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import InputError, finite_number, unknown_key
from hkbproof.io import MAX_T, network_from_dict, read_json, read_network_data
from hkbproof.model import graphs
from hkbproof.model.couplings import COUPLINGS, Coupling, coupling_from_dict
from hkbproof.model.network import PARAMETER_NAMES, Network
from hkbproof.sweep import kernels, unrolled
from hkbproof.sweep.metrics_batch import batch_metrics

METRICS = ("rho_g_mean", "rho_g_std", "rho_E", "rho_k", "eta_tail_max")

# `hkbproof sweep --example` prints this; every field is explained by SPEC_FORMAT
EXAMPLE_SPEC: dict[str, Any] = {
    "name": "entrainment heatmap (Fig. 7 [rhoEplotFSC])",
    "network": "paper-6",
    "coupling": {"kind": "fsc", "c": 0.15},
    "sweep": {"omega_zeta": {"start": 0.1, "stop": 1.0, "num": 10}, "A_zeta": [0.0, 0.25, 0.5, 1.0]},
    "T": 200.0,
    "metrics": ["rho_g_mean", "rho_g_std", "rho_E", "rho_k"],
}
SPEC_FORMAT = """\
A sweep spec is a JSON object:
  network       preset name (paper-6, paper-5), a graph.json path (relative to the spec) or a graph object
  coupling      {"kind": "nc|fsc|psc|hkb", strengths...}; a swept strength needs no value here
  entrainment   {"amplitude": A, "frequency": w} (optional)
  sweep         {name: grid}, grid = {"start": a, "stop": b, "num": n} (inclusive) or a list of values;
                names: the coupling's strengths (c; c1, c2; a, b, c), A_zeta, omega_zeta, alpha, beta,
                gamma, omega (every node) or omega[ID] (the node with that id: paper-6 numbers 1..6),
                x0_seed (random x0 in [-P, P] x [-V, V], "x0_range": [P, V]), graph_seed (a random graph,
                "random_graph": {"p": 0.6, "w_max": 2})
  metrics       any of rho_g_mean, rho_g_std, rho_E, rho_k, eta_tail_max (default: rho_g_mean, rho_g_std,
                and rho_E with an entrainment)
  T, dt         duration and RK4 step in s (defaults 200, 0.01); sample_every (default 5), chunk_size (256)
Output, in --out DIR (default: SPEC-sweep next to where you run it): sweep.npz (one array per metric over the
grid, rho_k with a trailing node axis, the coordinates and a status array), sweep.md/.tex/.json and the
figures; DIR/chunks/ holds finished chunks, so an interrupted sweep resumes where it stopped."""
STATUS = {0: "ok", 1: "diverged", 2: "invalid graph"}
_NODE_PARAM = re.compile(r"^(alpha|beta|gamma|omega)(?:\[([^\[\]]+)\])?$")
_SPEC_KEYS = {"network", "coupling", "entrainment", "sweep", "T", "dt", "sample_every", "metrics",
              "chunk_size", "random_graph", "x0_range", "name"}
GLOBAL_PARAMS = ("A_zeta", "omega_zeta", "x0_seed", "graph_seed")
# Limits that keep a spec from asking for more than a machine can give: cells in one sweep,
# member-steps (cells x T/dt) and bytes of one chunk's decimated output.
MAX_CELLS = 10**7
MAX_MEMBER_STEPS = 10**12
MAX_CHUNK_BYTES = 4 * 2**30

# the version of the numbers a chunk holds, part of every store's key, so that a store
# written by a version that computed them differently is not resumed: 2 since the records
# are sampled on steps and no longer resampled to a fast FFT length (moved rho_k by 2.6e-4),
# 3 since the record is the paper's N_T = T / Delta T samples on [0, T), without t = T
NUMBERS = 3


def _grid(name: str, g: Any) -> np.ndarray:
    """A grid {"start", "stop", "num"} (inclusive, like numpy.linspace) or an explicit list."""
    if isinstance(g, dict):
        if set(g) != {"start", "stop", "num"}:
            raise InputError(f"sweep.{name}: a grid needs exactly 'start', 'stop', 'num', got {sorted(g)}")
        num = g["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_CELLS:
            raise InputError(f"sweep.{name}: 'num' must be an integer from 1 to {MAX_CELLS:g}, got {str(num)[:20]}")
        start = finite_number(g["start"], f"sweep.{name}.start")
        return np.linspace(start, finite_number(g["stop"], f"sweep.{name}.stop"), num)
    if isinstance(g, list):
        if not g or len(g) > MAX_CELLS:
            raise InputError(f"sweep.{name}: expected 1 to {MAX_CELLS:g} values, got {len(g)}")
        return np.array([finite_number(v, f"sweep.{name}[{k}]") for k, v in enumerate(g)])
    raise InputError(f"sweep.{name}: expected a grid {{start, stop, num}} or a list, got {str(g)[:40]}")


def node_parameter(network: Network, name: str) -> tuple[str, int | None] | None:
    """("omega", row) for "omega[5]" (node id 5 of the graph file: the paper's node 5 on the
    presets), ("omega", None) for "omega" (every node), None if `name` is no node parameter."""
    m = _NODE_PARAM.match(name)
    if m is None:
        return None
    if m.group(2) is None:
        return m.group(1), None
    key = m.group(2)
    for k, nid in enumerate(network.node_ids):
        if str(nid) == key:
            return m.group(1), k
    raise InputError(f"sweep.{name}: node {key} does not exist (node ids: "
                     f"{', '.join(str(i) for i in network.node_ids[:12])}{', ...' if network.N > 12 else ''})")


def _coupling(raw: Any, swept: dict[str, Any], network: Network) -> Coupling:
    """The spec's coupling; a strength that is swept needs no fixed value (the grid's first
    value stands in, every cell overrides it)."""
    if raw is None:
        return network.coupling
    if not isinstance(raw, dict) or not isinstance(raw.get("kind"), str) or raw["kind"] not in COUPLINGS:
        return coupling_from_dict(raw, "spec.coupling")  # raises with the right message
    cls = COUPLINGS[raw["kind"]]
    filled = dict(raw)
    for name in cls.parameters:
        if name not in filled and name in swept:
            filled[name] = float(_grid(name, swept[name])[0])
    return coupling_from_dict(filled, "spec.coupling")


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
    def samples(self) -> int:
        """M, the samples per record: every `sample_every`-th step over [0, T) (`kernels.steps`)."""
        return kernels.steps(self.T, self.dt, self.sample_every)[1]

    @property
    def sample_dt(self) -> float:
        """The sampling period of the record, dt * sample_every."""
        return self.dt * self.sample_every

    @property
    def n_chunks(self) -> int:
        return -(-self.n_cells // self.chunk_size)

    @property
    def key(self) -> str:
        """A digest of the normalised spec and of NUMBERS: a store belongs to exactly one sweep,
        computed the way this version computes it."""
        return hashlib.sha256(json.dumps([self.spec, NUMBERS], sort_keys=True).encode()).hexdigest()[:16]

    def cell_values(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """The swept values of cells start..stop-1 (C order over `dims`)."""
        idx = np.unravel_index(np.arange(start, stop), self.shape)
        return {d: self.coords[d][i] for d, i in zip(self.dims, idx, strict=True)}


def load_spec(path: str | Path) -> dict[str, Any]:
    """Read a spec file; malformed JSON is an InputError naming line and column."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such spec file")
    data = read_json(p, "spec")
    if not isinstance(data, dict):
        raise InputError(f"{p.name}: a sweep spec must be a JSON object")
    net = data.get("network")
    if isinstance(net, str) and not Path(net).is_absolute() and (p.parent / net).exists():
        data["network"] = str(p.parent / net)  # paths in a spec are relative to the spec
    return data


def plan_sweep(raw: dict[str, Any]) -> SweepPlan:
    """Validate a spec (see the module docstring) into a SweepPlan; errors name the field."""
    for key in raw:
        if key not in _SPEC_KEYS:
            raise unknown_key("field", key, _SPEC_KEYS, "spec")
    if "network" not in raw:
        raise InputError("spec.network: missing (a preset name or a graph.json path)")
    net_data = raw["network"]
    if not isinstance(net_data, dict):
        if not isinstance(net_data, str):
            raise InputError(f"spec.network: expected a preset name, a path or an object, got {net_data!r}")
        net_data, _ = read_network_data(net_data)
    network = network_from_dict(net_data, "spec.network")
    sweep = raw.get("sweep")
    if not isinstance(sweep, dict) or not sweep:
        raise InputError("spec.sweep: expected an object naming at least one swept parameter")
    network = network.replace(coupling=_coupling(raw.get("coupling"), sweep, network))
    ent = raw.get("entrainment", network.entrainment.to_dict() if network.entrainment else None)
    if ent is not None and (not isinstance(ent, dict) or set(ent) != {"amplitude", "frequency"}):
        raise InputError('spec.entrainment: expected {"amplitude": A, "frequency": w}')
    kind = network.coupling.kind
    strengths = type(network.coupling).parameters
    coords: dict[str, np.ndarray] = {}
    for name, g in sweep.items():
        if node_parameter(network, name) is None and name not in GLOBAL_PARAMS and name not in strengths:
            allowed = (*strengths, *GLOBAL_PARAMS, *PARAMETER_NAMES, "omega[ID]")
            raise unknown_key("parameter", name, allowed, f"sweep.{name}", of=f"coupling {kind!r}")
        values = _grid(name, g)
        if name in (*type(network.coupling).nonneg, "A_zeta") and np.any(values < 0):
            raise InputError(f"sweep.{name}: must be non-negative, got {values.min()}")
        if name == "omega_zeta" and np.any(values <= 0):
            raise InputError(f"sweep.{name}: must be positive, got {values.min()}")
        if name.endswith("seed") and np.any(values != np.round(values)):
            raise InputError(f"sweep.{name}: seeds must be integers")
        coords[name] = values
    n_cells = int(np.prod([float(v.size) for v in coords.values()]))
    if n_cells > MAX_CELLS:
        raise InputError(f"spec.sweep: {n_cells:.3g} cells exceed the limit of {MAX_CELLS:g}; split the sweep")
    entrained = ent is not None or "A_zeta" in coords or "omega_zeta" in coords
    if entrained and ent is None and "omega_zeta" not in coords:
        raise InputError("sweep.A_zeta: needs an entrainment frequency (spec.entrainment or a swept omega_zeta)")
    if entrained:
        ent = {"amplitude": finite_number((ent or {}).get("amplitude", 0.0), "spec.entrainment.amplitude"),
               "frequency": finite_number((ent or {}).get("frequency", 1.0), "spec.entrainment.frequency")}
    T = finite_number(raw.get("T", 200.0), "spec.T", positive=True, limit=MAX_T)
    dt = finite_number(raw.get("dt", 0.01), "spec.dt", positive=True)
    if dt > T / 10:
        raise InputError(f"spec.dt: must be at most T/10, got {dt}")
    steps = round(T / dt)
    if n_cells * steps > MAX_MEMBER_STEPS:
        raise InputError(f"spec: {n_cells:.3g} cells x {steps:.3g} steps exceed the work limit of "
                         f"{MAX_MEMBER_STEPS:g} member-steps; shorten T or coarsen the grid")
    every = raw.get("sample_every", 5)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1 or steps % every:
        raise InputError(f"spec.sample_every: must be a positive integer dividing T/dt = {steps}, "
                         f"got {str(every)[:20]}")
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
    if isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= MAX_CELLS:
        raise InputError(f"spec.chunk_size: must be a positive integer, got {str(chunk)[:20]}")
    chunk_bytes = min(chunk, n_cells) * network.N * 2 * 8 * (steps // every + 1)
    if chunk_bytes > MAX_CHUNK_BYTES:
        raise InputError(f"spec.chunk_size: one chunk's output would take {chunk_bytes / 2**30:.3g} GB "
                         f"(limit {MAX_CHUNK_BYTES / 2**30:g}); lower chunk_size or raise sample_every")
    rg = raw.get("random_graph", {"p": 0.6, "w_max": 2.0})
    if not isinstance(rg, dict) or set(rg) != {"p", "w_max"}:
        raise InputError('spec.random_graph: expected {"p": P, "w_max": W}')
    p_edge = finite_number(rg["p"], "spec.random_graph.p", positive=True)
    if p_edge > 1:
        raise InputError(f"spec.random_graph.p: an edge probability must be at most 1, got {p_edge:g}")
    rg = {"p": p_edge, "w_max": finite_number(rg["w_max"], "spec.random_graph.w_max", positive=True)}
    x0r = raw.get("x0_range", [2.0, 0.5])
    if not isinstance(x0r, list) or len(x0r) != 2:
        raise InputError("spec.x0_range: expected [P, V]")
    x0r = [finite_number(x0r[0], "spec.x0_range[0]", nonneg=True), finite_number(x0r[1], "spec.x0_range[1]",
                                                                                   nonneg=True)]
    name = raw.get("name", "")
    if not isinstance(name, str):
        raise InputError("spec.name: expected a string")
    spec = {"name": name, "network": network.to_dict(), "entrainment": ent,
            "sweep": {d: coords[d].tolist() for d in coords}, "T": T, "dt": dt, "sample_every": every,
            "metrics": list(metrics), "chunk_size": chunk, "random_graph": rg, "x0_range": x0r}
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
    params = {p: np.repeat(getattr(net, p)[:, None], b, axis=1) for p in PARAMETER_NAMES}
    x0 = np.repeat(net.x0[:, :, None], b, axis=2)
    ent = plan.spec["entrainment"] or {"amplitude": 0.0, "frequency": 1.0}
    amp, freq = np.full(b, ent["amplitude"]), np.full(b, ent["frequency"])
    strengths = {k: np.full(b, float(getattr(net.coupling, k))) for k in type(net.coupling).parameters}
    for name, vals in values.items():
        node = node_parameter(net, name)
        if node is not None:
            params[node[0]][slice(None) if node[1] is None else node[1]] = vals
        elif name == "A_zeta":
            amp = vals.copy()
        elif name == "omega_zeta":
            freq = vals.copy()
        elif name == "x0_seed":
            lim = np.array(plan.spec["x0_range"])
            for k, seed in enumerate(vals.astype(int)):
                x0[:, :, k] = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(net.N, 2)) * lim
        elif name in strengths:
            strengths[name] = vals.copy()
    c1, c2 = net.coupling.kernel_coefficients(**strengths)
    return kernels.Batch(adjacency=sp.csr_array(adjacency), kind=net.coupling.kind, **params, x0=x0,
                         coef1=np.array(c1, dtype=float), coef2=np.array(c2, dtype=float), amplitude=amp,
                         frequency=freq)


_SCRATCH = threading.local()  # per thread: the sample memory of its last chunk


def _sample_memory(count: int) -> np.ndarray:
    """Float64 memory of at least `count` elements for `kernels.integrate_batch` to write its
    samples into, kept per thread and grown when too small.  compute_chunk drops every
    trajectory before it returns, so reusing the memory of the previous chunk is safe, and it
    spares a first touch of about 100 MB per chunk (on the benchmark machine that first touch
    cost as much as the integration itself)."""
    mem = getattr(_SCRATCH, "memory", None)
    if mem is None or mem.size < count:
        _SCRATCH.memory = mem = None  # release the old memory before mapping the new
        _SCRATCH.memory = mem = kernels.sample_buffer((count,))
    return mem


def kernel_for(plan: SweepPlan) -> str:
    """The batch kernel a sweep runs: `unrolled` for one small graph and enough work, else
    `lanes`.  A function of the plan alone, so every chunk and executor runs the same one."""
    if "graph_seed" in plan.coords:  # a graph per cell: one compile each would not pay back
        return "lanes"
    steps = round(plan.T / plan.dt)
    return "unrolled" if unrolled.worthwhile(sp.csr_array(plan.network.adjacency), plan.n_cells * steps) else "lanes"


def compute_chunk(spec: dict[str, Any], k: int) -> dict[str, np.ndarray]:
    """Simulate chunk k of a sweep and return {metric: (cells, ...) array, 'status': (cells,)}.

    A pure function of (spec, k): this is what every executor runs.  The samples go to memory
    reused between the chunks a thread computes (`_sample_memory`); nothing of it is returned."""
    plan = plan_from_normalised(spec)
    start, stop = k * plan.chunk_size, min((k + 1) * plan.chunk_size, plan.n_cells)
    values = plan.cell_values(start, stop)
    n = stop - start
    out = {m: np.full((n, plan.network.N) if m == "rho_k" else n, np.nan) for m in plan.metrics}
    status = np.zeros(n, dtype=np.int8)
    groups = np.zeros(n, dtype=int) if "graph_seed" not in values else values["graph_seed"].astype(int)
    kernel = kernel_for(plan)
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
        shape = kernels.sample_shape(batch, T=plan.T, dt=plan.dt, sample_every=plan.sample_every)
        traj = kernels.integrate_batch(batch, T=plan.T, dt=plan.dt, sample_every=plan.sample_every,
                                       buffer=_sample_memory(int(np.prod(shape))), kernel=kernel)
        for name, arr in batch_metrics(traj, batch.frequency, plan.metrics).items():
            out[name][sel] = arr
        status[sel] = np.where(traj.diverged, 1, 0)
        del traj
    out["status"] = status
    return out
