"""The proven obstruction of QUAD's conditions: a Farkas certificate, supported on the position
coordinate, that no certificate of the corollary's form exists on a box at any strength
(`position_obstruction`); `quad.recheck.check_obstruction` re-verifies it in arb, and
`quad.search.obstructed` reports it."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np


@dataclasses.dataclass(frozen=True, kw_only=True)
class Obstruction:
    """A Farkas certificate, supported on the position coordinate, that the three conditions
    have no solution at any scale s >= 0 (see `position_obstruction`): the node vertices it
    uses (one with A21 = 0, or two with A21 of opposite signs; A11 = 0 at each) and a secant
    vertex with G11 <= 0 and G21 = 0."""

    vertices: tuple[int, ...]
    secant: int


def position_obstruction(node_vertices: Sequence[np.ndarray], secant_vertices: Sequence[np.ndarray]
                         ) -> Obstruction | None:
    """The certificate of `Obstruction` if one exists among the (float) vertices.

    Why it proves infeasibility.  Take weights z_v >= 0 (sum 1) on the chosen node vertices with
    sum z_v A_v21 = 0 (possible: A21 = 0 at one vertex, or of opposite signs at two), and the
    multipliers Z_v = z_v E11, Y_k = lam_lo E11 at the chosen secant vertex, X_lo = E11, X_hi = 0
    (E11 = e1 e1^T).  Pairing each condition with its multiplier and adding, W and S cancel
    (sum Z = X_lo + X_hi, sum Y = lam_lo X_lo + lam_hi X_hi) and <P, C(s)> remains, with
    sym(M E11) = [[M11, M21/2], [M21/2, 0]]: C(s) = diag(-sum z_v A_v11 + s lam_lo G_k11, 0)
    <= 0 for every s >= 0 when A11 = 0 and G11 <= 0, G21 = 0; a feasible point would make the
    sum positive (the network condition is strict, X_lo != 0) while P > 0 makes <P, C> <= 0.
    In words: the coupling does not act on the position difference (HKB; psc with c1 = 0), so
    the node part alone must contract positions, which it cannot where J21 = -2 alpha~ x1 x2 -
    omega~^2 changes sign over the box, or where h has no position dynamics at all (the paper's
    split)."""
    ks = [k for k, g in enumerate(secant_vertices) if g[1, 0] == 0 and g[0, 0] <= 0]
    if not ks:
        return None
    a21 = [float(a[1, 0]) for a in node_vertices]
    zero11 = [float(a[0, 0]) == 0 for a in node_vertices]
    for i, v in enumerate(a21):
        if v == 0 and zero11[i]:
            return Obstruction(vertices=(i,), secant=ks[0])
    pos = [i for i, v in enumerate(a21) if v > 0 and zero11[i]]
    neg = [i for i, v in enumerate(a21) if v < 0 and zero11[i]]
    if pos and neg:
        return Obstruction(vertices=(pos[0], neg[0]), secant=ks[0])
    return None
