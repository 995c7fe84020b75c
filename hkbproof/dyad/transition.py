"""The HKB transition (Haken, Kelso & Bunz 1985), computed two ways for two identical nodes.

**Averaged.** For weak coupling each node is near x = r cos(w t + theta), r^2 = 4 gamma /
(alpha + 3 beta w^2) (averaging the node's own damping), and a coupling acting on the
acceleration, u_1 = -psi_2(x_1 - x_2), moves the phases by theta_1' = -<u_1 cos psi_1> / (r w)
(variation of parameters, averaged over the fast phase psi_1 = w t + theta_1).  The relative
phase phi = theta_1 - theta_2 then obeys

    phi' = -a_H sin phi - 2 b_H sin 2 phi = -dV/dphi,   V(phi) = -a_H cos phi - b_H cos 2 phi,

with a_H, b_H read off the averaged right-hand side (`averaged`: the coupling's own edge
response on a grid of fast and relative phases, Fourier coefficients exact for its trigonometric
polynomial).  For HKB coupling, u_1 = c (a + b (x_1 - x_2)^2)(x_1' - x_2'), this gives
a_H = -c (a + b r^2 / 2), b_H = c b r^2 / 8 (HKB's a = -alpha - 2 beta r^2, b = beta r^2 / 2 in
their amplitude, half of r).  Anti-phase (phi = pi) is stable while 4 b_H > a_H, i.e.
b_H / a_H > 1/4 for a_H > 0: with HKB coupling while r^2 > -a / b, so as the frequency w grows
(and r falls) anti-phase is lost at

    w_c^2 = (-4 gamma b / a - alpha) / (3 beta).

**Full model.** Two identical nodes have the anti-phase orbit x_2 = -x_1 (the field is odd and
the nodes alike, so (y_1, y_2) -> (-y_2, -y_1) maps orbits to orbits and fixes that plane).
Its monodromy splits into the plane's block (the multiplier 1 and the amplitude's) and the
transverse block (perturbations with y_1 = y_2, the relative phase's); anti-phase is stable
while the transverse multipliers lie inside the unit circle.  `critical_frequency` brackets the
frequency at which the largest transverse multiplier reaches 1 on a grid and bisects it
(brentq): the 4-dimensional model's own transition, to compare with the averaged w_c.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from hkbproof.dyad.orbits import flow, period, settle, shoot
from hkbproof.errors import InputError
from hkbproof.model.couplings import Coupling
from hkbproof.model.network import Network

PHASES = 64  # grid of fast and relative phases: exact for trigonometric polynomials of degree < 32
SCAN = 8  # frequencies on the bracketing grid
SETTLE_PERIODS = 10  # from the averaged orbit, before Newton
SETTLE_LONG = 60  # ... and without Newton, should it fail


def averaged_amplitude(alpha: float, beta: float, gamma: float, omega: float) -> float:
    """r = sqrt(4 gamma / (alpha + 3 beta omega^2)), the uncoupled node's amplitude by averaging
    (0 where that is not positive: no limit cycle)."""
    r2 = 4 * gamma / (alpha + 3 * beta * omega**2) if alpha + 3 * beta * omega**2 != 0 else 0.0
    return math.sqrt(r2) if r2 > 0 else 0.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pair:
    """Two identical nodes of eq. hkbInternalDynamics and their coupling."""

    alpha: float
    beta: float
    gamma: float
    omega: float
    coupling: Coupling

    def amplitude(self) -> float:
        return averaged_amplitude(self.alpha, self.beta, self.gamma, self.omega)

    @classmethod
    def of(cls, network: Network) -> Pair | None:
        """The network as a Pair when it is two identical nodes, else None."""
        if network.N != 2 or any(np.ptp(getattr(network, k)) != 0 for k in ("alpha", "beta", "gamma", "omega")):
            return None
        return cls(alpha=float(network.alpha[0]), beta=float(network.beta[0]), gamma=float(network.gamma[0]),
                   omega=float(network.omega[0]), coupling=network.coupling)

    def at(self, omega: float) -> Pair:
        return dataclasses.replace(self, omega=omega)

    def network(self) -> Network:
        """The dyad as a network, started in anti-phase on the averaged amplitude."""
        r = self.amplitude()
        return Network(adjacency=np.array([[0.0, 1.0], [1.0, 0.0]]), alpha=np.full(2, self.alpha),
                       beta=np.full(2, self.beta), gamma=np.full(2, self.gamma), omega=np.full(2, self.omega),
                       x0=np.array([[r, 0.0], [-r, 0.0]]), coupling=self.coupling, name="dyad")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Averaged:
    """phi' = -a sin phi - 2 b sin 2 phi at one frequency; `rest` is the largest other Fourier
    coefficient of phi' (0 up to rounding for HKB coupling)."""

    a: float
    b: float
    rest: float
    r: float

    def potential(self, phi: np.ndarray) -> np.ndarray:
        return -self.a * np.cos(phi) - self.b * np.cos(2 * phi)

    @property
    def antiphase_stable(self) -> bool:
        return 4 * self.b > self.a


def averaged(pair: Pair) -> Averaged:
    """a_H, b_H of the module docstring from the coupling's edge response."""
    r, w = pair.amplitude(), pair.omega
    if not r > 0:
        raise InputError("dyad: the nodes have no limit cycle to average over (4 gamma / (alpha + 3 beta omega^2) "
                         "is not positive)")
    psi = 2 * np.pi * np.arange(PHASES) / PHASES
    fast, rel = np.meshgrid(psi, psi, indexing="ij")  # psi_1 on axis 0, phi on axis 1
    x1, v1 = r * np.cos(fast), -r * w * np.sin(fast)
    x2, v2 = r * np.cos(fast - rel), -r * w * np.sin(fast - rel)
    pos, vel = pair.coupling.edge_response(x1 - x2, v1 - v2)
    if np.max(np.abs(pos)) > 0:
        raise InputError(f"dyad: the averaged relative-phase equation here is for couplings acting on the "
                         f"acceleration only ({pair.coupling.short} moves the positions too)")
    u1 = -vel  # u_1 = -psi_2(x_1 - x_2) (`model.couplings`)
    theta1 = -(u1 * np.cos(fast)).mean(axis=0) / (r * w)  # variation of parameters, averaged over psi_1
    phidot = theta1 - np.roll(theta1[::-1], 1)  # theta_2'(phi) = theta_1'(-phi)
    coef = -2 * np.fft.rfft(phidot).imag / PHASES  # phi' = sum_k coef_k sin(k phi)
    return Averaged(a=float(-coef[1]), b=float(-coef[2] / 2), rest=float(np.max(np.abs(coef[3:]), initial=0.0)),
                    r=r)


def averaged_critical_frequency(pair: Pair, hi: float = 100.0) -> float | None:
    """The frequency at which the averaged anti-phase state loses stability (4 b_H = a_H), by
    brentq on (0, hi]; None if it does not change over that range."""
    def g(w: float) -> float:
        h = averaged(pair.at(w))
        return 4 * h.b - h.a

    grid = np.geomspace(1e-3, hi, 200)
    vals = [g(w) for w in grid]
    for k in range(grid.size - 1):
        if vals[k] * vals[k + 1] < 0:
            return float(brentq(g, grid[k], grid[k + 1], xtol=1e-12, rtol=1e-12))
    return None


@dataclasses.dataclass(frozen=True, kw_only=True)
class AntiPhase:
    """The anti-phase orbit of the full model at one frequency: its period, the multipliers of
    the plane x_2 = -x_1 (one of them 1) and the transverse ones."""

    omega: float
    period: float
    closure: float  # |y(T) - y(0)| / |y(0)|: how well the orbit closed
    in_plane: np.ndarray
    transverse: np.ndarray

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.transverse)) < 1)


_SYM = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]) / math.sqrt(2)  # y_1 = y_2
_ANTI = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]) / math.sqrt(2)  # y_1 = -y_2


def antiphase(pair: Pair) -> AntiPhase:
    """The anti-phase orbit at the pair's frequency: SETTLE_PERIODS from the averaged orbit (it
    attracts within the plane), then Newton's method on the return to the section with the
    state kept in the plane (`orbits.shoot`: regular even where the transverse multiplier is 1);
    should Newton fail, the orbit settled over SETTLE_LONG periods as it is."""
    net = pair.network()
    guess = 2 * math.pi / pair.omega
    y = settle(net, net.x0.reshape(-1), SETTLE_PERIODS * guess)
    y = np.concatenate([y[:2], -y[:2]])  # back onto the plane exactly
    T, y_sec, _ = period(net, y, guess)
    orbit = shoot(net, y_sec, T, basis=_ANTI)
    if orbit is None:
        y = settle(net, y, SETTLE_LONG * guess)
        y = np.concatenate([y[:2], -y[:2]])
        T, y_sec, closure = period(net, y, guess)
        _, m = flow(net, y_sec, T)
    else:
        y_sec, T, m, closure = orbit
    return AntiPhase(omega=pair.omega, period=T, closure=closure, in_plane=np.linalg.eigvals(_ANTI.T @ m @ _ANTI),
                     transverse=np.linalg.eigvals(_SYM.T @ m @ _SYM))


def critical_frequency(pair: Pair, lo: float, hi: float) -> float | None:
    """The frequency in [lo, hi] at which the full model's anti-phase orbit loses stability (its
    largest transverse multiplier reaches 1): a grid of SCAN frequencies, then brentq."""
    def g(w: float) -> float:
        return math.log(float(np.max(np.abs(antiphase(pair.at(w)).transverse))))

    grid = np.geomspace(lo, hi, SCAN)
    vals = [g(w) for w in grid]
    for k in range(grid.size - 1):
        if vals[k] * vals[k + 1] < 0:
            return float(brentq(g, grid[k], grid[k + 1], xtol=1e-6, rtol=1e-6))
    return None
