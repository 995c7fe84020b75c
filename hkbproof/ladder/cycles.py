"""The uncoupled node's limit cycle and what the linear and phase rungs read off it.

A node of eq. hkbInternalDynamics, x1' = x2, x2' = -(alpha x1^2 + beta x2^2 - gamma) x2 -
omega^2 x1, has for gamma > 0 (alpha, beta > 0) one attracting limit cycle.  `limit_cycle`
finds it (a long transient, then one period between two crossings of x2 = 0 downwards, where
x1 is largest: phase 0), with

* its period T and frequency 2 pi / T (not omega: the nonlinear damping shifts it);
* the orbit sampled on a uniform grid of phases theta = 2 pi t / T;
* the monodromy of the variational equation xi' = (J(x(t)) - G) xi for a constant 2 x 2 matrix
  G (`floquet_exponents`: the master stability function's integrand, `ladder.msf`);
* the phase response curve Z(theta) by the adjoint method (Malkin; Ermentrout & Terman 2010,
  ch. 8): the periodic solution of Z' = -J(x(t))^T Z normalised by Z . F(x) = 2 pi / T, found
  as the left eigenvector of the monodromy for the multiplier 1 and then integrated backwards
  in time (the adjoint is stable backwards), so that theta' = 2 pi / T + Z(theta) . u for a
  weak input u.  `check` is max |Z . F - 2 pi / T| relative, which the rungs report.

Everything here is an estimate (floating point, tight tolerances), labelled so by its users.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools

import numpy as np
from scipy.integrate import solve_ivp

from hkbproof.errors import InputError
from hkbproof.model.network import Network

GRID = 256  # phases per cycle on which the orbit and the PRC are sampled
RTOL, ATOL = 1e-10, 1e-12
TRANSIENT_PERIODS = 30  # how long the start runs before the period is taken (times 2 pi / omega)
SEGMENTS = 8  # propagators the monodromy is multiplied from (`floquet_exponents`)
DECAY_PER_SEGMENT = 10.0
SETTLE_RTOL = 1e-8  # the transient's tolerance (only its end matters, and it is attracted)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Node:
    """The parameters of one node of eq. hkbInternalDynamics."""

    alpha: float
    beta: float
    gamma: float
    omega: float

    def field(self, x: np.ndarray) -> np.ndarray:
        """F(x) for states x (..., 2)."""
        p, v = x[..., 0], x[..., 1]
        return np.stack([v, -(self.alpha * p * p + self.beta * v * v - self.gamma) * v - self.omega**2 * p], axis=-1)

    @classmethod
    def of(cls, network: Network, i: int | None = None) -> Node:
        """Node i of the network, or (i None) the mean node: the averaged parameters."""
        if i is None:
            return cls(**network.averaged())
        return cls(**{k: float(getattr(network, k)[i]) for k in ("alpha", "beta", "gamma", "omega")})


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class LimitCycle:
    """The cycle of `node`: period, the orbit x (GRID, 2) and the PRC Z (GRID, 2) at the phases
    theta_k = 2 pi k / GRID, and `check` (see the module docstring)."""

    node: Node
    period: float
    orbit: np.ndarray
    prc: np.ndarray
    check: float

    @property
    def frequency(self) -> float:
        """2 pi / T in rad/s (the frequency the node moves at alone)."""
        return 2 * np.pi / self.period

    @property
    def amplitude(self) -> tuple[float, float]:
        """(max |x1|, max |x2|) on the cycle."""
        return float(np.abs(self.orbit[:, 0]).max()), float(np.abs(self.orbit[:, 1]).max())


def _crossing(t: float, y: np.ndarray) -> float:  # x2 = 0 downwards: x1 at its largest
    return float(y[1])


_crossing.direction = -1  # type: ignore[attr-defined]


def _field(node: Node):
    """The node's field alone, in scalar arithmetic (the transient needs no fundamental matrix)."""
    a, b, g, w2 = node.alpha, node.beta, node.gamma, node.omega**2

    def rhs(t: float, y: np.ndarray) -> list[float]:
        p, v = y
        return [v, -(a * p * p + b * v * v - g) * v - w2 * p]
    return rhs


def _adjoint(node: Node, orbit):
    a, b, g, w2 = node.alpha, node.beta, node.gamma, node.omega**2

    def rhs(t: float, z: np.ndarray) -> list[float]:
        p, v = orbit(t)[:2]
        return [(2 * a * p * v + w2) * z[1], -z[0] - (g - a * p * p - 3 * b * v * v) * z[1]]
    return rhs


@functools.lru_cache(maxsize=256)
def limit_cycle(node: Node) -> LimitCycle:
    """The node's limit cycle (module docstring).  InputError when the node has none (gamma <= 0:
    the origin attracts; alpha or beta < 0: trajectories may escape)."""
    if not (node.gamma > 0 and node.alpha >= 0 and node.beta >= 0 and node.alpha + node.beta > 0 and node.omega > 0):
        raise InputError(f"node (alpha={node.alpha:g}, beta={node.beta:g}, gamma={node.gamma:g}, omega={node.omega:g}) "
                         "has no attracting limit cycle (needs gamma > 0, alpha, beta >= 0, omega > 0)")
    r0 = 2 * np.sqrt(node.gamma / (node.alpha + 3 * node.beta * node.omega**2))  # averaging's amplitude
    settle = TRANSIENT_PERIODS * 2 * np.pi / node.omega
    run = solve_ivp(_field(node), (0.0, settle), [r0, 0.0], method="DOP853", rtol=SETTLE_RTOL, atol=SETTLE_RTOL,
                    events=_crossing)
    hits = run.t_events[0]
    if hits.size < 3:
        raise InputError("the node's orbit does not cross x2 = 0 repeatedly: no limit cycle found")
    start = run.y_events[0][-1][:2]
    start[1] = 0.0
    span = 2.5 * float(hits[-1] - hits[-2])
    one = solve_ivp(_variational_many(node, np.zeros((1, 2, 2))), (0.0, span), [*start, 1.0, 0.0, 0.0, 1.0, 0.0],
                    method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True, events=_crossing)
    period = float(next(t for t in one.t_events[0] if t > 0.5 * (hits[-1] - hits[-2])))
    theta_t = np.arange(GRID) * period / GRID
    states = one.sol(theta_t).T
    orbit = states[:, :2]
    monodromy = one.sol(period)[2:6].reshape(2, 2)
    # the adjoint's periodic solution: Z(0) a left eigenvector of the monodromy for multiplier 1
    vals, vecs = np.linalg.eig(monodromy.T)
    z0 = np.real(vecs[:, int(np.argmin(np.abs(vals - 1.0)))])
    z0 = z0 * (2 * np.pi / period) / float(z0 @ node.field(start))
    back = solve_ivp(_adjoint(node, one.sol), (period, 0.0), z0, method="DOP853",
                     rtol=RTOL, atol=ATOL, dense_output=True)
    prc = back.sol(theta_t).T
    drift = np.abs(np.einsum("ij,ij->i", prc, node.field(orbit)) * period / (2 * np.pi) - 1.0)
    return LimitCycle(node=node, period=period, orbit=orbit, prc=prc, check=float(drift.max()))


def floquet_exponents(cycle: LimitCycle, gain: np.ndarray) -> np.ndarray:
    """The two Floquet exponents (real parts, descending) of xi' = (J(x(t)) - gain) xi along the
    cycle: log |mu| / T for the multipliers mu of the monodromy over one period; for a stack of
    gains (M, 2, 2), an (M, 2) array, all integrated together along one copy of the orbit.

    The monodromy is the product of SEGMENTS propagators (more for large gains: at most about
    e^-DECAY_PER_SEGMENT of decay in each), each integrated from the identity and
    the running product kept normalised (its log-norm summed apart), so that strong damping
    (large gains: |mu| ~ e^(-K T)) neither underflows nor drowns in the absolute tolerance.  The
    larger exponent comes from the normalised product; the smaller from Liouville's formula
    log |mu1 mu2| = the integral of tr(J - gain) over the period, which needs no product at all.
    The tolerances are divided by the square root of the number of components, since the
    integrator's error norm is their root mean square."""
    gains = np.asarray(gain, dtype=float)
    single = gains.ndim == 2
    gains = gains.reshape(-1, 2, 2)
    m = len(gains)
    rhs = _variational_many(cycle.node, gains)
    pieces = max(SEGMENTS, int(np.ceil(np.abs(gains).sum(axis=(1, 2)).max() * cycle.period / DECAY_PER_SEGMENT)))
    edges = np.linspace(0.0, cycle.period, pieces + 1)
    shrink = np.sqrt(2 + 5 * m)
    start = np.concatenate([np.tile([1.0, 0.0, 0.0, 1.0], m), np.zeros(m)])
    x = cycle.orbit[0]
    product, log_scale, trace = np.tile(np.eye(2), (m, 1, 1)), np.zeros(m), np.zeros(m)
    for t0, t1 in itertools.pairwise(edges):
        run = solve_ivp(rhs, (t0, t1), np.concatenate([x, start]), method="DOP853", rtol=RTOL / shrink,
                        atol=ATOL / shrink)
        end = run.y[:, -1]
        x, trace = end[:2], trace + end[2 + 4 * m:]
        product = end[2:2 + 4 * m].reshape(m, 2, 2) @ product
        norm = np.abs(product).max(axis=(1, 2))
        product, log_scale = product / norm[:, None, None], log_scale + np.log(norm)
    top = log_scale + np.log(np.abs(np.linalg.eigvals(product)).max(axis=1))
    out = np.sort(np.stack([top, trace - top], axis=1), axis=1)[:, ::-1] / cycle.period
    return out[0] if single else out


def _variational_many(node: Node, gains: np.ndarray):
    """The state, the fundamental matrices Phi_k' = (J(x) - gain_k) Phi_k of M gains (M, 2, 2) and
    the integrals of their traces, on the flat vector (x, Phi_1, ..., Phi_M, tr_1, ..., tr_M)."""
    a, b, g, w2 = node.alpha, node.beta, node.gamma, node.omega**2
    m = len(gains)
    m11, m12 = -gains[:, 0, 0], 1.0 - gains[:, 0, 1]
    g21, g22, gtr = gains[:, 1, 0], gains[:, 1, 1], gains[:, 0, 0] + gains[:, 1, 1]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        p, v = y[0], y[1]
        f = y[2:2 + 4 * m].reshape(m, 4)
        j21, j22 = -2 * a * p * v - w2, g - a * p * p - 3 * b * v * v
        m21, m22 = j21 - g21, j22 - g22
        out = np.empty_like(y)
        out[0], out[1] = v, -(a * p * p + b * v * v - g) * v - w2 * p
        d = out[2:2 + 4 * m].reshape(m, 4)
        d[:, 0] = m11 * f[:, 0] + m12 * f[:, 2]
        d[:, 1] = m11 * f[:, 1] + m12 * f[:, 3]
        d[:, 2] = m21 * f[:, 0] + m22 * f[:, 2]
        d[:, 3] = m21 * f[:, 1] + m22 * f[:, 3]
        out[2 + 4 * m:] = j22 - gtr
        return out
    return rhs
