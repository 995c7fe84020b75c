"""The batched fixed-step integrator used by sweeps: many networks on one graph at once.

Each member of a batch is the network of eq. networkeq, node dynamics eq. hkbInternalDynamics
plus the entrainment zeta(t) = A sin(w t) of eq. hkbExtSig, with one of the couplings

* FSC, eq. gsldc:  u_i = -(c/N_i) sum_j a_ij Gamma (x_i - x_j)
* PSC, eq. gsipvc: u_i2 = -(1/N_i) sum_j a_ij (c1 (x_i1 - x_j1) + c2 (x_i2 - x_j2))
* HKB, eq. gshkbc: u_i2 = (c/N_i) sum_j a_ij (a + b (x_i1 - x_j1)^2)(x_i2 - x_j2)

integrated by the classical RK4 scheme with a fixed step.  All members share the graph
(in CSR form, so sparse graphs cost O(edges)); node parameters, coupling strengths and the
entrainment may differ per member.  The batch is the innermost, contiguous dimension:
members are processed in lanes of LANES, each lane block on its own thread, so the loop over
lanes has a compile-time trip count and vectorises.  A member's arithmetic never depends on
which lane block it lands in (blocks are padded to full width), so results are identical
whatever the batch size or chunking.  Output is decimated on the fly (one sample every
`sample_every` steps) so memory stays bounded, and written record-major (`sample_shape`).

The numba core, one lane block at a time, is `lanes`; `unrolled` is the same scheme with the
network's right-hand side generated for one small graph (what large sweeps run: about twice
as fast, one compile per graph); `kernels_large.integrate_large` is the same scheme node by
node, for one network with many nodes.
"""

from __future__ import annotations

import dataclasses
import mmap

import numpy as np
import scipy.sparse as sp

from hkbproof.errors import InputError
from hkbproof.model import graphs
from hkbproof.model.couplings import COUPLINGS
from hkbproof.model.network import PARAMETER_NAMES, Entrainment, Network
from hkbproof.simulation.integrate import record_length
from hkbproof.sweep import unrolled
from hkbproof.sweep.lanes import LANES, Threaded, _integrate_lanes

# the integer each coupling's kernel branch is selected by (the registry's kernel_code)
KIND_CODES = {kind: cls.kernel_code for kind, cls in COUPLINGS.items()}


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Batch:
    """Inputs of B members on one graph.  Node parameters are (N, B), x0 is (N, 2, B);
    `coef1`, `coef2` are (B,): FSC c*Gamma_1, c*Gamma_2; PSC c1, c2; HKB c*a, c*b; NC unused.
    `amplitude`, `frequency` (B,) give zeta = A sin(w t) (A = 0: no entrainment)."""

    adjacency: sp.csr_array
    kind: str
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    omega: np.ndarray
    x0: np.ndarray
    coef1: np.ndarray
    coef2: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in KIND_CODES:
            raise InputError(f"coupling kind: unknown {self.kind!r}")
        n, b = self.alpha.shape
        for name in PARAMETER_NAMES:
            if getattr(self, name).shape != (n, b):
                raise ValueError(f"Batch.{name}: expected shape {(n, b)}")
        if self.x0.shape != (n, 2, b):
            raise ValueError(f"Batch.x0: expected shape {(n, 2, b)}, got {self.x0.shape}")
        for name in ("coef1", "coef2", "amplitude", "frequency"):
            if getattr(self, name).shape != (b,):
                raise ValueError(f"Batch.{name}: expected shape {(b,)}")

    @property
    def size(self) -> int:
        return int(self.alpha.shape[1])

    @property
    def N(self) -> int:
        return int(self.alpha.shape[0])


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class BatchTrajectory:
    """t (M,) decimated; x (M, N, 2, B); diverged (B,) True where a state left the bound
    (those members' samples from then on are NaN).  From `integrate_batch`, x is a view of
    record-major memory (`records`, C-contiguous): each member's node and component is one
    contiguous row of samples, as the sweep's metrics read them."""

    t: np.ndarray
    x: np.ndarray
    diverged: np.ndarray

    @property
    def records(self) -> np.ndarray:
        """x as records (B, N, 2, M): a view, C-contiguous for `integrate_batch`'s output."""
        return self.x.transpose(3, 1, 2, 0)


def coefficients(network: Network) -> tuple[str, float, float]:
    """(kind, coef1, coef2) of a network's coupling as the kernels take them (the coupling
    class's `kernel_coefficients`)."""
    c1, c2 = network.coupling.kernel_coefficients()
    return network.coupling.kind, float(c1[0]), float(c2[0])


def drive(entrainment: Entrainment | None) -> tuple[float, float]:
    """(A, w) of zeta = A sin(w t) as the kernels take it (A = 0: none).  A phase is refused:
    the kernels and the batch's rho_E take the paper's zeta, whose phase is 0."""
    if entrainment is None:
        return 0.0, 1.0
    if entrainment.phase:
        raise InputError("the sweep kernels take the paper's entrainment A sin(w t); a drive with a phase "
                         f"({entrainment.phase:g} rad) is simulated by `hkbproof simulate`, not swept")
    return entrainment.amplitude, entrainment.frequency


def batch_from_networks(networks: list[Network]) -> Batch:
    """Stack networks that share a graph and a coupling kind into one Batch."""
    first = networks[0]
    adj = sp.csr_array(first.adjacency)
    coefs = [coefficients(n) for n in networks]
    if len({k for k, _, _ in coefs}) != 1:
        raise InputError("a batch needs one coupling kind for all members")
    drives = [drive(n.entrainment) for n in networks]
    return Batch(
        adjacency=adj, kind=coefs[0][0],
        **{p: np.stack([getattr(n, p) for n in networks], axis=-1) for p in PARAMETER_NAMES},
        x0=np.stack([n.x0 for n in networks], axis=-1),
        coef1=np.array([c[1] for c in coefs]), coef2=np.array([c[2] for c in coefs]),
        amplitude=np.array([a for a, _ in drives]), frequency=np.array([w for _, w in drives]),
    )


def _coupling_csr(adjacency: sp.csr_array, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSR matrix the stage loops run over: the Laplacian L = diag(sum_j a_ij) - A with its
    diagonal for the linear couplings (so (L x)_i is one sum), A itself for HKB."""
    a = sp.csr_array(adjacency, dtype=float)
    if kind in ("fsc", "psc"):
        a = sp.csr_array(sp.diags_array(np.asarray(a.sum(axis=1)).ravel()) - a)
    a.sort_indices()
    return a.indptr.astype(np.int64), a.indices.astype(np.int64), a.data.astype(float)


def steps(T: float, dt: float, sample_every: int) -> tuple[int, int]:
    """(steps of dt to integrate, samples), the inputs checked: the record of `simulate`'s grid
    (`simulation.integrate.record_length`) at sampling period dt * sample_every, N_T = T / (dt
    sample_every) samples on [0, T), so the kernels stop at the last sample, step T / dt -
    sample_every."""
    n_steps = record_length(T, dt)
    if not (isinstance(sample_every, int) and 1 <= sample_every <= n_steps // 2 and n_steps % sample_every == 0):
        raise InputError(f"sample_every: must be a positive integer dividing T/dt = {n_steps}, at most half of it, "
                         f"got {sample_every}")
    return n_steps - sample_every, n_steps // sample_every


def sample_times(n_samples: int, dt: float, sample_every: int) -> np.ndarray:
    """The times of the samples, step m * sample_every at (m * sample_every) * dt: the kernels'
    own time of that step."""
    return (np.arange(n_samples) * sample_every) * dt


def sample_buffer(shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """An uninitialised array like np.empty, on ordinary pages of an anonymous mapping.

    np.empty asks the kernel for transparent huge pages on large arrays (MADV_HUGEPAGE).
    Where THP defrag is "madvise" (the common default), each first touch of such a page may
    compact memory on the spot: on this project's benchmark machine, first-touching a 500 MB
    np.empty took 3.4-3.8 s against 0.36 s on ordinary pages, and that dominated the sweep
    kernel's time.  The mapping is released when the last view of the array goes."""
    count = int(np.prod(shape))
    size = np.dtype(dtype).itemsize
    return np.frombuffer(mmap.mmap(-1, max(size * count, size)), dtype=dtype, count=count).reshape(shape)


def _pad(a: np.ndarray, nb: int) -> np.ndarray:
    """Pad the last axis to nb by repeating the last member (padding lanes are discarded)."""
    extra = nb - a.shape[-1]
    if extra == 0:
        return np.ascontiguousarray(a, dtype=float)
    return np.ascontiguousarray(np.concatenate([a, np.repeat(a[..., -1:], extra, axis=-1)], axis=-1), dtype=float)


def sample_shape(batch: Batch, *, T: float, dt: float = 0.01, sample_every: int = 5) -> tuple[int, int, int, int]:
    """The array `integrate_batch` writes its samples into: (B', N, 2, M), B' = B rounded up to
    a multiple of LANES, M = T / (dt sample_every) samples (`steps`); record-major, so that
    the metrics read every record as it lies (the kernels stage a few samples and write each
    record a cache line at a time: `lanes._emit`)."""
    return -(-batch.size // LANES) * LANES, batch.N, 2, steps(T, dt, sample_every)[1]


def compiled_kernel(adjacency: sp.csr_array, kind: str, kernel: str = "lanes") -> Threaded:
    """The integrator `integrate_batch` runs, over every lane block on a thread pool
    (`lanes.Threaded`), taking the members' inputs: `lanes._integrate_lanes` with the graph in
    CSR form, or the `unrolled` kernel generated for this graph (which needs none)."""
    if kernel not in ("lanes", "unrolled"):
        raise ValueError(f"kernel: expected 'lanes' or 'unrolled', got {kernel!r}")
    indptr, indices, wts = _coupling_csr(adjacency, kind)
    invn = 1.0 / graphs.neighbour_counts(adjacency)
    if kernel == "lanes":
        return Threaded(_integrate_lanes, (KIND_CODES[kind], indptr, indices, wts, invn))
    if not unrolled.applies(invn.size, indices.size):
        raise ValueError(f"kernel 'unrolled': the graph is too large ({invn.size} nodes, {indices.size} entries)")
    return unrolled.compiled(KIND_CODES[kind], indptr, indices, wts, invn)


def integrate_batch(batch: Batch, *, T: float, dt: float = 0.01, sample_every: int = 5,
                    buffer: np.ndarray | None = None, kernel: str = "lanes") -> BatchTrajectory:
    """RK4 with step dt for every member, sampled every `sample_every`-th step on [0, T)
    (`steps`: default 5, 0.05 s at dt = 0.01, which keeps the phase metrics within 1e-3 of
    the accurate path; T = 200: 4000 samples, the paper's N_T = T / Delta T).  The record is
    never resampled: `metrics_batch` computes the analytic signal of any length exactly.

    A member whose state leaves |x| < 1e6 (or becomes non-finite) is flagged in `diverged`
    and its samples are NaN from the first sample where that is seen.

    `buffer`: contiguous float64 memory of at least prod(`sample_shape`) elements to write
    the samples into, for callers that integrate batch after
    batch and drop each trajectory before the next (`spec.compute_chunk`): first touches of
    new memory cost more than the arithmetic on some machines (see `sample_buffer`).  The
    returned x is a view of it.

    `kernel`: "lanes" (`lanes._integrate_lanes`, any graph) or "unrolled" (`unrolled`: the
    network's right-hand side generated for this graph, about twice as fast on small graphs,
    compiled once per graph and machine); the same scheme, equal to rounding."""
    n_steps, n_samples = steps(T, dt, sample_every)
    b = batch.size
    nb = -(-b // LANES) * LANES
    shape = sample_shape(batch, T=T, dt=dt, sample_every=sample_every)
    count = int(np.prod(shape))
    if buffer is None:
        out = sample_buffer(shape)
    elif buffer.dtype != np.float64 or buffer.size < count or not buffer.flags.c_contiguous:
        raise ValueError(f"buffer: need a contiguous float64 array of at least {count} elements")
    else:
        out = buffer.reshape(-1)[:count].reshape(shape)
    diverged = np.zeros(nb, dtype=np.bool_)
    members = [_pad(getattr(batch, p), nb)
               for p in (*PARAMETER_NAMES, "x0", "coef1", "coef2", "amplitude", "frequency")]
    run = compiled_kernel(batch.adjacency, batch.kind, kernel)
    run(*members, float(dt), n_steps, sample_every, out, diverged)
    return BatchTrajectory(t=sample_times(n_samples, dt, sample_every), x=out[:b].transpose(3, 1, 2, 0),
                           diverged=diverged[:b])
