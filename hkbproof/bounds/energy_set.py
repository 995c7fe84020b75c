"""The network energy's set and certificate (`bounds.energy` proves them): what a proven box,
a report and the soundness campaign need of them, without loading sympy or cvxpy (they load
when a method needs them), so that commands that prove no energy start fast."""

from __future__ import annotations

import dataclasses
import functools
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import sympy as sp

    from hkbproof.verified import sos

METHOD = "network energy with a sum-of-squares certificate"
THEOREM_ENERGY = (
    "Let the strip S = {|v_i| <= B for all i} be forward invariant (THEOREM_STRIP) and let dV/dt < 0 at every "
    "point of S with V = R. Then K = {V <= R} intersected with S is forward invariant. Proof (first exit): at the "
    "first time t* the trajectory would leave K it is in K, and either V = R there, where dV/dt < 0, or some "
    "|v_i| = B, where the strip's own boundary condition is strict; every inactive constraint stays satisfied "
    "by continuity, so the trajectory is in K on some (t*, t* + h), a contradiction. The hypothesis dV/dt < 0 "
    "is proven by the identity -dV/dt = s (V - R) + sum_j sigma_j (B^2 - v_j^2) + sigma_0 with sigma_j and sigma_0 "
    "sums of squares with positive definite Gram matrices: on S with V = R the right-hand side is at least "
    "sigma_0 >= lambda_min > 0.")


def _q(x: float) -> sp.Rational:
    import sympy as sp

    return sp.Rational(Fraction(float(x)))


def symbols(n: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    """Positions x{i}_1 and velocities x{i}_2, as the JSON contract names them."""
    import sympy as sp

    return (tuple(sp.Symbol(f"x{i + 1}_1") for i in range(n)), tuple(sp.Symbol(f"x{i + 1}_2") for i in range(n)))


@dataclasses.dataclass(frozen=True, eq=False)
class EnergySet:
    """{x in R^{N x 2} : V(x) <= level}, V the network energy (a sympy expression in x{i}_1, x{i}_2)."""

    V: sp.Expr
    level: float
    lam: Fraction

    n: int

    @functools.cached_property
    def _function(self) -> Any:
        import sympy as sp

        p, v = symbols(self.n)
        return sp.lambdify([*p, *v], self.V, "numpy")

    def value(self, x: np.ndarray) -> np.ndarray:
        """V(x) for x of shape (..., N, 2)."""
        x = np.asarray(x, dtype=float)
        return np.asarray(self._function(*np.moveaxis(x[..., 0], -1, 0), *np.moveaxis(x[..., 1], -1, 0)), dtype=float)

    def contains_exactly(self, x: np.ndarray) -> bool:
        """V(x) <= level, decided in exact rational arithmetic from the floats of x (N, 2)."""
        p, v = symbols(x.shape[0])
        at = {s: _q(val) for s, val in zip((*p, *v), (*x[:, 0], *x[:, 1]), strict=True)}
        return bool(self.V.xreplace(at) <= _q(self.level))

    def scale_into(self, x: np.ndarray, fraction: float) -> np.ndarray:
        """t x with the largest t in [0, 1] (bisection) such that V(s x) <= fraction * level for
        every s in a fine grid of [0, t]: a state inside the set, on its level curve when it binds."""
        x = np.asarray(x, dtype=float)
        target = fraction * self.level
        ts = np.linspace(0.0, 1.0, 401)
        vals = self.value(ts[:, None, None] * x[None])
        bad = np.nonzero(vals > target)[0]
        if bad.size == 0:
            return x
        lo, hi = ts[bad[0] - 1], ts[bad[0]]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if float(self.value(mid * x)) <= target else (lo, mid)
        return lo * x

    def formula(self) -> str:
        return str(self.V)

    def to_dict(self) -> dict[str, Any]:
        return {"W": self.formula(), "level": self.level, "lambda": float(self.lam)}


@dataclasses.dataclass(frozen=True, eq=False)
class EnergyCertificate:
    """The certificate: the set, the strip bound it uses, the SOS problem (scaled variables
    x = scale * y) and the solver's proposal, with the estimate of the critical level."""

    set: EnergySet
    strip: float
    scale: tuple[float, float]
    problem: sos.SosProblem
    solution: sos.SosSolution
    estimated_level: float
    seconds: float
    check_detail: str = ""  # what `check` said when `prove_energy` proved it

    def check(self) -> tuple[bool, str]:
        from hkbproof.verified import sos

        return sos.check(self.problem, self.solution)

    def to_dict(self) -> dict[str, Any]:
        sol = self.solution
        return {"level": self.set.level, "lambda": float(self.set.lam), "strip_B": self.strip,
                "scale": {"position": self.scale[0], "velocity": self.scale[1]},
                "estimated_critical_level": self.estimated_level,
                "multiplier": {"basis": [list(m) for m in self.problem.free_basis], "coefficients": sol.free.tolist()},
                "gram_sizes": [len(b.basis) for b in self.problem.blocks], "margin": sol.margin,
                "solver_status": sol.status, "solver_seconds": sol.seconds, "seconds": self.seconds}
