"""The virtual system of a complete graph of HKB oscillators and its Jacobian (sympy).

Section "Contraction theory" of the paper: on the unweighted complete graph every node has
N - 1 neighbours, so with c_hat = c / (N - 1) the coupling of node i is

    -c_hat sum_j a_ij (x_i - x_j) = -c_hat (N x_i - sum_j x_j)

and replacing x_i by the virtual state z gives a system that has every node trajectory as a
particular solution *when the nodes are identical*.  With heterogeneous nodes the paper
averages the parameters (alpha~, beta~, gamma~, omega~); the node trajectories are then
solutions of the virtual system plus a bounded disturbance d_i = f_i - f~ (used by
`contraction.analysis.error_bound`).

The sums over the nodes enter as symbols (`sum_x1` = sum_j x_j1, ...), never as N-term
expressions, so N = 1000 costs no more than N = 2.  The j = i term of every sum vanishes at
z = x_i, which is why the sums may run over all j.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import sympy as sp

CouplingKind = Literal["fsc", "psc", "hkb"]
VIRTUAL_COUPLINGS: tuple[CouplingKind, ...] = ("fsc", "psc", "hkb")

# the averaged parameters and bounds, named as in the JSON contract; real, with no sign
# assumption: signs are stated separately (rdb09.SignAssumptions)
alpha_avg, beta_avg, gamma_avg, omega_avg = sp.symbols("alpha_avg beta_avg gamma_avg omega_avg", real=True)
z1_max, z2_max = sp.symbols("z1_max z2_max", nonnegative=True)
z1, z2 = sp.symbols("z1 z2", real=True)
c, c1, c2, a, b = sp.symbols("c c1 c2 a b", real=True)
N_sym = sp.Symbol("N", integer=True, positive=True)
# sums over the nodes: sum_j x_j1, sum_j x_j2, sum_j x_j1^2, sum_j x_j1 x_j2, sum_j x_j1^2 x_j2
sum_x1, sum_x2, sum_x1x1, sum_x1x2, sum_x1x1x2 = sp.symbols("sum_x1 sum_x2 sum_x1x1 sum_x1x2 sum_x1x1x2", real=True)
NODE_SUMS = (sum_x1, sum_x2, sum_x1x1, sum_x1x2, sum_x1x1x2)
SYMBOLS = (alpha_avg, beta_avg, gamma_avg, omega_avg, z1_max, z2_max, z1, z2, c, c1, c2, a, b, N_sym, *NODE_SUMS)

LATEX_NAMES: dict[sp.Symbol, str] = {
    alpha_avg: r"\tilde{\alpha}", beta_avg: r"\tilde{\beta}", gamma_avg: r"\tilde{\gamma}",
    omega_avg: r"\tilde{\omega}", z1_max: r"z_{1_{max}}", z2_max: r"z_{2_{max}}", z1: "z_1", z2: "z_2",
    c1: "c_1", c2: "c_2", sum_x1: r"{\textstyle\sum_j} x_{j_1}", sum_x2: r"{\textstyle\sum_j} x_{j_2}",
    sum_x1x1: r"{\textstyle\sum_j} x_{j_1}^2", sum_x1x2: r"{\textstyle\sum_j} x_{j_1}x_{j_2}",
    sum_x1x1x2: r"{\textstyle\sum_j} x_{j_1}^2 x_{j_2}",
}


def latex(expr: Any) -> str:
    """sympy.latex with the paper's notation (alpha~, z_{1_max}, sums over the nodes)."""
    return sp.latex(expr, symbol_names=LATEX_NAMES)


@dataclasses.dataclass(frozen=True, kw_only=True)
class VirtualSystem:
    """The virtual system z' = rhs(z) of the complete graph and its Jacobian wrt z.

    `state_dependent` is True when the Jacobian depends on the node states (through the
    node sums): then their bounds are parameters of any contraction argument."""

    N: int | sp.Symbol
    coupling: CouplingKind
    rhs: sp.Matrix
    jacobian: sp.Matrix
    strengths: tuple[sp.Symbol, ...]
    state_dependent: bool
    notes: tuple[str, ...]

    @property
    def c_hat(self) -> sp.Expr:
        return c / (self.N - 1)

    @staticmethod
    def latex(expr: Any) -> str:
        """`expr` (rhs, jacobian, a bound of the RdB09 conditions) in the paper's notation."""
        return latex(expr)

    @staticmethod
    def symbol(name: str) -> sp.Symbol:
        """The sympy symbol of the virtual system called `name` (alpha_avg, gamma_avg, omega_avg,
        z1_max, z2_max, z1, z2, c, c1, c2, a, b, sum_x1, ...)."""
        found = {s.name: s for s in SYMBOLS}.get(name)
        if found is None:
            raise KeyError(f"no symbol {name!r}; the symbols are {sorted(s.name for s in SYMBOLS)}")
        return found

    def to_dict(self) -> dict[str, Any]:
        return {
            "N": self.N if isinstance(self.N, int) else str(self.N),
            "coupling": self.coupling,
            "rhs": [str(e) for e in self.rhs],
            "jacobian": [[str(self.jacobian[i, j]) for j in range(2)] for i in range(2)],
            "jacobian_depends_on_node_states": self.state_dependent,
            "notes": list(self.notes),
        }


def _check_N(N: int | sp.Symbol | None) -> int | sp.Symbol:
    if N is None:
        return N_sym
    if isinstance(N, sp.Symbol):
        return N
    if isinstance(N, bool) or not isinstance(N, int) or N < 2:
        raise ValueError(f"N: expected an integer >= 2 (or a sympy symbol), got {N!r}")
    return N


def derive_virtual_system(N: int | sp.Symbol | None = None, coupling: CouplingKind = "fsc") -> VirtualSystem:
    """Virtual system of the proof of Theorem ctheorythm for `coupling` (fsc: eq. gsldc with
    Gamma = I; psc: eq. gsipvc; hkb: eq. gshkbc) on the complete graph of N nodes.

    N is an integer >= 2 or, when None, the positive integer symbol N.  For fsc the Jacobian
    is eq. jacVS."""
    n = _check_N(N)
    if coupling not in VIRTUAL_COUPLINGS:
        raise ValueError(f"coupling: expected one of {', '.join(VIRTUAL_COUPLINGS)}, got {coupling!r}")
    c_hat = c / (n - 1)
    f1 = z2
    f2 = -(alpha_avg * z1**2 + beta_avg * z2**2 - gamma_avg) * z2 - omega_avg**2 * z1
    notes: list[str] = [
        "Averaged parameters: node trajectories solve the virtual system only up to the "
        "disturbance d_i = f_i - f~ (heterogeneity)."
    ]
    if coupling == "fsc":
        u1 = -c_hat * (n * z1 - sum_x1)
        u2 = -c_hat * (n * z2 - sum_x2)
        strengths: tuple[sp.Symbol, ...] = (c,)
    elif coupling == "psc":
        u1 = sp.Integer(0)
        u2 = -(c1 * (n * z1 - sum_x1) + c2 * (n * z2 - sum_x2)) / (n - 1)
        strengths = (c1, c2)
    else:
        # sum_j (a + b (z1 - x_j1)^2)(z2 - x_j2), expanded into power sums of the node states
        s = (a * (n * z2 - sum_x2)
             + b * (z1**2 * (n * z2 - sum_x2) - 2 * z1 * (z2 * sum_x1 - sum_x1x2) + z2 * sum_x1x1 - sum_x1x1x2))
        u1 = sp.Integer(0)
        u2 = c_hat * s
        strengths = (a, b, c)
        notes.append(
            "HKB coupling: the Jacobian depends on the node states through sum_j x_j1, sum_j x_j1^2 and "
            "sum_j x_j1 x_j2; their bounds (|x_j| within the box) are parameters of any certificate."
        )
    rhs = sp.Matrix([f1 + u1, f2 + u2])
    jac = rhs.jacobian([z1, z2]).applyfunc(lambda e: sp.expand(e))
    dependent = any(jac.has(s) for s in NODE_SUMS)
    return VirtualSystem(N=n, coupling=coupling, rhs=rhs, jacobian=jac, strengths=strengths,
                         state_dependent=dependent, notes=tuple(notes))
