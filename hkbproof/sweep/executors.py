"""Running a sweep: the chunk store on disk and the executors (serial, processes, Dask).

The store is a folder `OUT/chunks/` holding `spec.json` (the normalised spec and its key)
and one `chunk-NNNNN.npz` per finished chunk, each written atomically (temporary file + rename),
so a sweep that is killed leaves only whole chunks behind and a rerun computes just the
missing ones.  Workers only compute (`sweep.spec.compute_chunk` is a pure function of the spec
and the chunk index); the coordinating process writes every file, so Dask workers on other
machines need no shared file system.  The assembled result is `OUT/sweep.npz`: one array per
metric with dims = the swept parameters (plus `node` for rho_k), the coordinates, a status
array (0 ok, 1 diverged, 2 invalid graph) and the spec as JSON.
"""

from __future__ import annotations

import dataclasses
import io
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from hkbproof import progress
from hkbproof.errors import InputError
from hkbproof.io import write_atomic
from hkbproof.sweep.spec import STATUS, SweepPlan, compute_chunk, kernel_for

EXECUTORS = ("serial", "processes", "dask")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SweepResult:
    """A finished sweep: arrays shaped like the grid (rho_k adds a trailing node axis)."""

    plan: SweepPlan
    data: dict[str, np.ndarray]
    status: np.ndarray
    out_dir: Path
    executor: str
    kernel: str  # the batch kernel that ran (`spec.kernel_for`)
    seconds: float
    chunks_computed: int
    chunks_resumed: int

    @property
    def n_diverged(self) -> int:
        return int((self.status == 1).sum())

    def to_dict(self) -> dict[str, Any]:
        return {
            "dims": list(self.plan.dims),
            "shape": list(self.plan.shape),
            "coords": {d: self.plan.coords[d].tolist() for d in self.plan.dims},
            "metrics": list(self.plan.metrics),
            "T": self.plan.T, "dt": self.plan.dt, "sample_dt": self.plan.sample_dt, "samples": self.plan.samples,
            "n_cells": self.plan.n_cells,
            "status_counts": {STATUS[k]: int((self.status == k).sum()) for k in STATUS},
            "executor": self.executor,
            "kernel": self.kernel,
            "seconds": self.seconds,
            "chunks": {"total": self.plan.n_chunks, "computed": self.chunks_computed, "resumed": self.chunks_resumed},
            "chunks_dir": str(self.out_dir / "chunks"),
            "data_file": str(self.out_dir / "sweep.npz"),
        }


def _chunk_path(store: Path, k: int) -> Path:
    return store / f"chunk-{k:05d}.npz"


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # the stubs match **kwargs against allow_pickle
    return buf.getvalue()


def open_store(plan: SweepPlan, store: Path) -> list[int]:
    """Create or reopen a store for `plan`; return the chunks still to compute.

    A store made for a different spec is refused rather than mixed."""
    meta = store / "spec.json"
    if meta.exists():
        try:
            old = json.loads(meta.read_text()).get("key")
        except (json.JSONDecodeError, OSError):
            old = None
        if old != plan.key:
            raise InputError(f"{store}: holds a different sweep (spec key {old}, this spec {plan.key}); "
                             "use another --out folder")
    else:
        write_atomic(meta, json.dumps({"key": plan.key, "spec": plan.spec}, indent=1))
    missing = []
    for k in range(plan.n_chunks):
        path = _chunk_path(store, k)
        try:
            with np.load(path) as f:
                ok = "status" in f.files
        except (OSError, ValueError):
            ok = False
        if not ok:
            missing.append(k)
    return missing


def assemble(plan: SweepPlan, store: Path, target: Path) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Concatenate the chunks into grid-shaped arrays and write `target` atomically."""
    parts: dict[str, list[np.ndarray]] = {}
    for k in range(plan.n_chunks):
        with np.load(_chunk_path(store, k)) as f:
            for name in f.files:
                parts.setdefault(name, []).append(f[name])
    data = {name: np.concatenate(v).reshape(plan.shape + v[0].shape[1:]) for name, v in parts.items()}
    status = data.pop("status")
    dims = {m: [*plan.dims, "node"] if m == "rho_k" else list(plan.dims) for m in plan.metrics}
    arrays = {**data, "status": status, "dims": np.array(json.dumps(dims)),
              "spec": np.array(json.dumps(plan.spec)), "status_codes": np.array(json.dumps(STATUS))}
    arrays.update({f"coord_{d}": plan.coords[d] for d in plan.dims})
    write_atomic(target, _npz_bytes(arrays))
    return data, status


def _init_worker() -> None:
    """Tie the worker's life to its parent (Linux: the kernel sends SIGKILL when the parent
    dies, so a killed sweep leaves no orphans holding the resource tracker open), and use one
    numba thread per process: the pool already fills the cores."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)
    import numba

    numba.set_num_threads(1)


def _dask_chunks(spec: dict[str, Any], missing: list[int], scheduler: str | None
                 ) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, dashboard_address=None)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        futures = [client.submit(compute_chunk, spec, k, key=f"hkbproof-chunk-{k}", pure=False) for k in missing]
        index = {f.key: k for f, k in zip(futures, missing, strict=True)}
        for fut in dask_completed(futures):
            yield index[fut.key], fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _chunks(spec: dict[str, Any], missing: list[int], executor: str, scheduler: str | None,
            workers: int | None) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """(k, arrays) for every missing chunk, in completion order."""
    if executor == "serial" or (executor == "processes" and len(missing) <= 1):
        for k in missing:
            yield k, compute_chunk(spec, k)
    elif executor == "processes":
        # spawn, not fork: forking after numba's thread pool has started is unsafe
        ctx = multiprocessing.get_context("spawn")
        n = min(workers or os.cpu_count() or 1, len(missing))
        with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_init_worker) as pool:
            futures = {pool.submit(compute_chunk, spec, k): k for k in missing}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
    elif executor == "dask":
        yield from _dask_chunks(spec, missing, scheduler)
    else:
        raise InputError(f"`executor`: unknown {executor!r} (expected one of {', '.join(EXECUTORS)})")


def run_sweep(plan: SweepPlan, out_dir: Path, *, executor: str = "processes", scheduler: str | None = None,
              workers: int | None = None) -> SweepResult:
    """Compute every chunk not yet in `out_dir/chunks` with the chosen executor, then write
    `out_dir/sweep.npz` (a `progress.step` after each chunk)."""
    if executor not in EXECUTORS:
        raise InputError(f"`executor`: unknown {executor!r} (expected one of {', '.join(EXECUTORS)})")
    if workers is not None and workers < 1:
        raise InputError(f"`workers`: must be at least 1, got {workers}")
    if scheduler is not None and executor != "dask":
        raise InputError("`scheduler`: only meaningful with `executor` = dask")
    t0 = time.perf_counter()
    store = out_dir / "chunks"
    missing = open_store(plan, store)
    done = plan.n_chunks - len(missing)
    progress.step("sweep: chunks done", done, plan.n_chunks)
    for k, arrays in _chunks(plan.spec, missing, executor, scheduler, workers):
        write_atomic(_chunk_path(store, k), _npz_bytes(arrays))
        done += 1
        progress.step("sweep: chunks done", done, plan.n_chunks)
    data, status = assemble(plan, store, out_dir / "sweep.npz")
    return SweepResult(plan=plan, data=data, status=status, out_dir=out_dir, executor=executor,
                       kernel=kernel_for(plan),
                       seconds=time.perf_counter() - t0, chunks_computed=len(missing),
                       chunks_resumed=plan.n_chunks - len(missing))


def load_result(path: Path) -> dict[str, Any]:
    """Read a sweep.npz back: {'dims': {...}, 'coords': {...}, metric arrays..., 'status'}."""
    with np.load(path) as f:
        out: dict[str, Any] = {"dims": json.loads(str(f["dims"])), "spec": json.loads(str(f["spec"]))}
        out["coords"] = {n[len("coord_"):]: f[n] for n in f.files if n.startswith("coord_")}
        for n in f.files:
            if n not in ("dims", "spec", "status_codes") and not n.startswith("coord_"):
                out[n] = f[n]
    return out
