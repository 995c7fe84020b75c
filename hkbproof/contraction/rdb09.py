"""The RdB09 algorithm as printed in the paper (section "Contraction theory"), run by sympy.

1. statements S1: J(i,i) < 0, S2: J(i,i) = -rho_i with 0 < rho_i < inf constant,
   S3: J(i,j) != 0 => J(j,i) = 0, for every ordered pair i != j, each True, False or None
   (undecidable under the stated sign assumptions);
2. n_0i = number of identically zero entries in row i;
3. the conditions for synchronization (CFS) of the four cases; an undecided S1 adds
   "J(i,i) < 0" to the CFS (as the proof of Theorem ctheorythm does), a false S1 means the
   algorithm cannot certify anything.

The "or vice versa" of the non-S3 cases makes the CFS a disjunction: we expand it into
branches (conjunctions), replace every condition by its worst case over the box
|z1| <= z1_max, |z2| <= z2_max (monomial-wise bounds, as the proof does) and solve each branch
for the coupling strength c.  For fsc the branch the paper keeps gives eq. coupStrenCT2.

The CFS are claims to check, not proofs: `contraction` tests them against exact norms.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import sympy as sp

from hkbproof.contraction.virtual import VirtualSystem, alpha_avg, beta_avg, c, c1, c2, latex, z1, z1_max, z2, z2_max

_M = sp.Symbol("M_nonneg", integer=True, nonnegative=True)
_STATE = (z1, z2)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SignAssumptions:
    """What the user states about signs (defaults as the paper: alpha~, beta~ > 0, coupling
    strengths positive, c possibly time-varying so that S2 is false wherever c enters)."""

    alpha_beta_positive: bool = True
    c_time_varying: bool = True

    def substitutions(self, n: int | sp.Symbol) -> dict[sp.Symbol, sp.Expr]:
        subs: dict[sp.Symbol, sp.Expr] = {
            c: sp.Symbol("c_pos", positive=True), c1: sp.Symbol("c1_pos", positive=True),
            c2: sp.Symbol("c2_pos", positive=True),
            z1_max: sp.Symbol("z1m_pos", positive=True), z2_max: sp.Symbol("z2m_pos", positive=True),
        }
        if self.alpha_beta_positive:
            subs[alpha_avg] = sp.Symbol("alpha_pos", positive=True)
            subs[beta_avg] = sp.Symbol("beta_pos", positive=True)
        if isinstance(n, sp.Symbol):
            subs[n] = _M + 2  # N >= 2, so N - 1 > 0 is decidable
        return subs

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _decide(expr: sp.Expr, subs: dict[sp.Symbol, sp.Expr], want: str) -> bool | None:
    """True/False/None for 'negative', 'nonnegative', 'nonpositive', 'positive'."""
    e = sp.sympify(expr).subs(subs)
    # cheap normal forms first (sympy's sign inference works on their structure); full
    # factorisation only for small expressions without Max/Min/Abs, where it is always quick
    forms = [lambda: e, lambda: sp.factor_terms(sp.together(e))]
    if not e.has(sp.Max, sp.Min, sp.Abs) and sp.count_ops(e) < 60:
        forms.append(lambda: sp.factor(e))
    for form in forms:
        val = getattr(form(), f"is_{want}")
        if val is not None:
            return bool(val)
    return None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Statement:
    """S1-S3 for the ordered pair (i, j), 1-based as in the paper; None = undecidable."""

    i: int
    j: int
    S1: bool | None
    S2: bool | None
    S3: bool | None

    def to_dict(self) -> dict[str, Any]:
        return {"i": self.i, "j": self.j, "S1": self.S1, "S2": self.S2, "S3": self.S3}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Condition:
    """One CFS condition: |J(i,j)| op threshold(J(k,k)), or J(k,k) < 0 (kind 'S1')."""

    kind: str  # "S1" | "abs"
    entry: tuple[int, int]
    op: str  # "<" | ">"
    diag: tuple[int, int] | None = None
    divisor: int = 1

    def key(self) -> tuple[Any, ...]:
        return (self.kind, self.entry, self.op, self.diag, self.divisor)

    def label(self) -> str:
        if self.kind == "S1":
            return f"J({self.entry[0]},{self.entry[1]}) < 0"
        assert self.diag is not None
        div = "" if self.divisor == 1 else f"/{self.divisor}"
        return f"|J({self.entry[0]},{self.entry[1]})| {self.op} |J({self.diag[0]},{self.diag[1]})|{div}"

    def relation(self, jac: sp.Matrix) -> sp.Basic:
        e = jac[self.entry[0] - 1, self.entry[1] - 1]
        if self.kind == "S1":
            return sp.StrictLessThan(e, 0, evaluate=False)
        assert self.diag is not None
        rhs = sp.Abs(jac[self.diag[0] - 1, self.diag[1] - 1]) / self.divisor
        lhs = sp.Abs(e)
        return sp.StrictLessThan(lhs, rhs, evaluate=False) if self.op == "<" else \
            sp.StrictGreaterThan(lhs, rhs, evaluate=False)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Branch:
    """One conjunction of the CFS, its worst case over the box and the resulting c interval
    (c_lower < c < c_upper; None where a side is unbounded or could not be solved)."""

    conditions: tuple[Condition, ...]
    relations: tuple[sp.Basic, ...]
    worst_case: tuple[sp.Basic, ...]
    c_lower: sp.Expr | None
    c_upper: sp.Expr | None
    unsolved: tuple[sp.Basic, ...]
    paper: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "conditions": [cd.label() for cd in self.conditions],
            "cfs": str(sp.And(*self.relations, evaluate=False)) if self.relations else "True",
            "worst_case": [str(r) for r in self.worst_case],
            "c_lower": None if self.c_lower is None else str(self.c_lower),
            "c_upper": None if self.c_upper is None else str(self.c_upper),
            "unsolved": [str(r) for r in self.unsolved],
            "paper": self.paper,
        }


@dataclasses.dataclass(frozen=True, kw_only=True)
class RdB09Result:
    statements: tuple[Statement, ...]
    n0: tuple[int, ...]
    certifiable: bool
    reason: str
    branches: tuple[Branch, ...]
    assumptions: SignAssumptions

    @property
    def paper_branch(self) -> Branch | None:
        return next((br for br in self.branches if br.paper), None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "statements": [s.to_dict() for s in self.statements],
            "n0": list(self.n0),
            "certifiable": self.certifiable,
            "reason": self.reason,
            "branches": [br.to_dict() for br in self.branches],
            "assumptions": self.assumptions.to_dict(),
        }


def _is_zero(e: sp.Expr) -> bool:
    return sp.cancel(e) == 0


def statements(vs: VirtualSystem, assumptions: SignAssumptions) -> tuple[Statement, ...]:
    """S1-S3 for every ordered pair, step 2 of the algorithm."""
    jac, n = vs.jacobian, vs.jacobian.shape[0]
    subs = assumptions.substitutions(vs.N)
    out = []
    for i, j in itertools.permutations(range(n), 2):
        d = jac[i, i]
        neg = _decide(d, subs, "negative")
        s1 = True if neg else (False if _decide(d, subs, "nonnegative") else None)
        strengths_in = any(d.has(s) for s in vs.strengths)
        varying = d.free_symbols & (set(_STATE) | {s for s in d.free_symbols if s.name.startswith("sum_")})
        if s1 is False or varying or (strengths_in and assumptions.c_time_varying):
            s2: bool | None = False
        else:
            s2 = s1
        s3 = _is_zero(jac[i, j]) or _is_zero(jac[j, i])
        out.append(Statement(i=i + 1, j=j + 1, S1=s1, S2=s2, S3=s3))
    return tuple(out)


def _pair_alternatives(st: Statement, n: int, n0: tuple[int, ...]) -> list[list[Condition]]:
    """The CFS of one pair, step 3: a list of alternative conjunctions."""
    i, j = st.i, st.j
    di, dj = n - n0[i - 1] - 1, n - n0[j - 1] - 1
    base = [Condition(kind="S1", entry=(i, i), op="<")] if st.S1 is None else []
    if di <= 0:  # only the diagonal is non-zero in row i: no off-diagonal condition
        return [base]
    # S2 true gives rho_i = |J(i,i)|, so both S2 cases have the same form
    def cond(entry: tuple[int, int], op: str, diag: tuple[int, int], div: int) -> Condition:
        return Condition(kind="abs", entry=entry, op=op, diag=diag, divisor=div)

    if st.S3:
        return [[*base, cond((i, j), "<", (i, i), di)]]
    if dj <= 0:
        return [[*base, cond((i, j), ">", (i, i), di)]]
    return [
        [*base, cond((i, j), ">", (i, i), di), cond((j, i), "<", (j, j), dj)],
        [*base, cond((i, j), "<", (i, i), di), cond((j, i), ">", (j, j), dj)],
    ]


def _consistent(conds: list[Condition]) -> bool:
    ops: dict[tuple[Any, ...], str] = {}
    for cd in conds:
        k = (cd.kind, cd.entry, cd.diag, cd.divisor)
        if ops.setdefault(k, cd.op) != cd.op:
            return False
    return True


# ---- worst case over the box -------------------------------------------------------------

def box_range(expr: sp.Expr, subs: dict[sp.Symbol, sp.Expr]) -> tuple[sp.Expr, sp.Expr]:
    """[lo, hi] enclosing expr over |z1| <= z1_max, |z2| <= z2_max, monomial by monomial
    (exact for the entries of eq. jacVS, whose monomials reach their extremes together)."""
    poly = sp.Poly(sp.expand(expr), *_STATE)
    lo, hi = sp.Integer(0), sp.Integer(0)
    for (p, q), k in poly.terms():
        if p + q == 0:
            lo, hi = lo + k, hi + k
            continue
        m_hi = z1_max**p * z2_max**q
        m_lo = sp.Integer(0) if (p % 2 == 0 and q % 2 == 0) else -m_hi
        if _decide(k, subs, "nonnegative"):
            lo, hi = lo + k * m_lo, hi + k * m_hi
        elif _decide(k, subs, "nonpositive"):
            lo, hi = lo + k * m_hi, hi + k * m_lo
        else:
            lo, hi = lo - sp.Abs(k) * m_hi, hi + sp.Abs(k) * m_hi
    return sp.expand(lo), sp.expand(hi)


def _sup_abs(lo: sp.Expr, hi: sp.Expr, subs: dict[sp.Symbol, sp.Expr], negative: bool) -> sp.Expr:
    if negative or _decide(lo + hi, subs, "nonpositive"):
        return -lo
    if _decide(lo + hi, subs, "nonnegative"):
        return hi
    return sp.Max(-lo, hi)


def _inf_abs(lo: sp.Expr, hi: sp.Expr, subs: dict[sp.Symbol, sp.Expr], negative: bool) -> sp.Expr:
    if negative or _decide(hi, subs, "nonpositive"):
        return -hi
    if _decide(lo, subs, "nonnegative"):
        return lo
    parts = [sp.Integer(0)] + [e for e in (lo, -hi) if not _decide(e, subs, "nonpositive")]
    return sp.Max(*parts) if len(parts) > 1 else parts[0]


def _worst_case(cd: Condition, jac: sp.Matrix, subs: dict[sp.Symbol, sp.Expr],
                negative_diag: set[tuple[int, int]]) -> tuple[sp.Expr, sp.Expr]:
    """(big, small) such that the worst case of the condition is big > small."""
    e = jac[cd.entry[0] - 1, cd.entry[1] - 1]
    lo, hi = box_range(e, subs)
    if cd.kind == "S1":
        return sp.Integer(0), hi
    assert cd.diag is not None
    d = jac[cd.diag[0] - 1, cd.diag[1] - 1]
    dlo, dhi = box_range(d, subs)
    dneg = cd.diag in negative_diag
    eneg = cd.entry in negative_diag
    if cd.op == "<":  # sup |e| < inf |d| / divisor
        return _inf_abs(dlo, dhi, subs, dneg) / cd.divisor, _sup_abs(lo, hi, subs, eneg)
    return _inf_abs(lo, hi, subs, eneg), _sup_abs(dlo, dhi, subs, dneg) / cd.divisor


def _drop_dominated(bounds: list[sp.Expr], subs: dict[sp.Symbol, sp.Expr], keep_larger: bool) -> list[sp.Expr]:
    out: list[sp.Expr] = []
    for bd in bounds:
        if any(sp.cancel(bd - o) == 0 for o in out):
            continue
        test = "nonpositive" if keep_larger else "nonnegative"
        if any(_decide(bd - o, subs, test) for o in out):
            continue
        out = [o for o in out if not _decide(o - bd, subs, test)]
        out.append(bd)
    return out


def solve_for_c(worst: list[tuple[sp.Expr, sp.Expr]], subs: dict[sp.Symbol, sp.Expr],
                strength: sp.Symbol = c) -> tuple[sp.Expr | None, sp.Expr | None, list[sp.Basic], bool]:
    """Solve the worst-case conditions big > small for `strength` when they are affine in it
    with a coefficient of decidable sign.  Returns (lower, upper, unsolved, infeasible)."""
    lowers, uppers, unsolved = [], [], []
    infeasible = False
    for big, small in worst:
        f = sp.expand(big - small)
        if not f.has(strength):
            if _decide(f, subs, "nonpositive"):
                infeasible = True
            elif not _decide(f, subs, "positive"):
                unsolved.append(sp.StrictGreaterThan(big, small, evaluate=False))
            continue
        k = sp.diff(f, strength)
        non_affine = k.has(strength) or any(a.has(strength) for a in f.atoms(sp.Max, sp.Min, sp.Abs))
        if non_affine:
            unsolved.append(sp.StrictGreaterThan(big, small, evaluate=False))
            continue
        root = sp.cancel(-(f - k * strength) / k)
        root = sp.factor_terms(root) if root.has(sp.Max, sp.Min, sp.Abs) else sp.factor(root)
        if _decide(k, subs, "positive"):
            lowers.append(root)
        elif _decide(k, subs, "negative"):
            uppers.append(root)
        else:
            unsolved.append(sp.StrictGreaterThan(big, small, evaluate=False))
    lowers = _drop_dominated(lowers, subs, keep_larger=True)
    uppers = _drop_dominated(uppers, subs, keep_larger=False)
    lower = None if not lowers else (lowers[0] if len(lowers) == 1 else sp.Max(*lowers))
    upper = None if not uppers else (uppers[0] if len(uppers) == 1 else sp.Min(*uppers))
    return lower, upper, unsolved, infeasible


def run_rdb09(vs: VirtualSystem, assumptions: SignAssumptions | None = None) -> RdB09Result:
    """Steps 1-3 of the RdB09 algorithm on the virtual system's Jacobian, then the worst case
    over the box and the interval for c of every branch (eq. coupStrenCT for fsc)."""
    assumptions = assumptions or SignAssumptions()
    jac, n = vs.jacobian, vs.jacobian.shape[0]
    subs = assumptions.substitutions(vs.N)
    sts = statements(vs, assumptions)
    n0 = tuple(sum(1 for j in range(n) if _is_zero(jac[i, j])) for i in range(n))
    failed = [s for s in sts if s.S1 is False]
    if failed:
        k = failed[0].i
        reason = (f"S1 fails: J({k},{k}) = {jac[k - 1, k - 1]} is not negative, so the algorithm cannot certify "
                  "contraction (the paper: 'if S1 is not true, it is not possible for the virtual system to be "
                  "contracting'; this holds for diagonally weighted norms, whose measure is at least J(i,i))")
        return RdB09Result(statements=sts, n0=n0, certifiable=False, reason=reason, branches=(),
                           assumptions=assumptions)
    alternatives = [_pair_alternatives(s, n, n0) for s in sts]
    seen: set[tuple[Any, ...]] = set()
    branches = []
    for combo in itertools.product(*alternatives):
        conds = [cd for part in combo for cd in part]
        uniq = list({cd.key(): cd for cd in conds}.values())
        if not _consistent(uniq):
            continue
        key = tuple(sorted(cd.key() for cd in uniq))
        if key in seen:
            continue
        seen.add(key)
        uniq.sort(key=lambda cd: (cd.kind != "S1", cd.entry))
        negative = {cd.entry for cd in uniq if cd.kind == "S1"} | {(s.i, s.i) for s in sts if s.S1}
        worst = [_worst_case(cd, jac, subs, negative) for cd in uniq]
        strength = vs.strengths[0] if len(vs.strengths) == 1 else c
        lower, upper, unsolved, infeasible = solve_for_c(worst, subs, strength)
        if infeasible:
            continue
        # the paper keeps the branch in which row 1's off-diagonal entry dominates
        paper = any(cd.kind == "abs" and cd.entry == (1, 2) and cd.op == ">" for cd in uniq)
        branches.append(Branch(
            conditions=tuple(uniq), relations=tuple(cd.relation(jac) for cd in uniq),
            worst_case=tuple(sp.StrictGreaterThan(bg, sm, evaluate=False) for bg, sm in worst),
            c_lower=lower, c_upper=upper, unsolved=tuple(unsolved), paper=paper))
    undecided = [f"S1 of J({s.i},{s.i})" for s in sts if s.S1 is None]
    reason = "All S1 hold or are added to the CFS" + (f" ({', '.join(sorted(set(undecided)))} undecidable)"
                                                        if undecided else "")
    return RdB09Result(statements=sts, n0=n0, certifiable=bool(branches), reason=reason,
                       branches=tuple(branches), assumptions=assumptions)


__all__ = ["Branch", "Condition", "RdB09Result", "SignAssumptions", "Statement", "box_range", "latex",
           "run_rdb09", "solve_for_c", "statements"]
