"""The RdB09 algorithm: truth table, CFS and the interval of eq. coupStrenCT2."""

from __future__ import annotations

import pytest
import sympy as sp

from hkbproof.contraction.rdb09 import SignAssumptions, box_range, run_rdb09, statements
from hkbproof.contraction.virtual import (
    N_sym,
    VirtualSystem,
    alpha_avg,
    beta_avg,
    c,
    derive_virtual_system,
    gamma_avg,
    omega_avg,
    z1,
    z1_max,
    z2,
    z2_max,
)


def coupStrenCT2(N):
    """Eq. coupStrenCT2 as printed in the paper."""
    k = (N - 1) / N
    return k * (2 * alpha_avg * z1_max * z2_max + omega_avg**2 + gamma_avg), k


@pytest.mark.parametrize("N", [*range(2, 11), None])
def test_paper_branch_reproduces_eq_coupStrenCT2(N):
    rd = run_rdb09(derive_virtual_system(N))
    br = rd.paper_branch
    lo, hi = coupStrenCT2(N_sym if N is None else N)
    assert sp.simplify(br.c_lower - lo) == 0
    assert sp.simplify(br.c_upper - hi) == 0
    assert not br.unsolved


def test_fsc_truth_table_as_the_proof_states():
    rd = run_rdb09(derive_virtual_system(None))
    table = {(s.i, s.j): (s.S1, s.S2, s.S3) for s in rd.statements}
    # (1,2): S1 true, S2 and S3 false (c may vary in time); (2,1): S1 depends on the signs
    assert table == {(1, 2): (True, False, False), (2, 1): (None, False, False)}
    assert rd.n0 == (0, 0)
    assert rd.certifiable
    labels = {tuple(cd.label() for cd in br.conditions) for br in rd.branches}
    assert ("J(2,2) < 0", "|J(1,2)| > |J(1,1)|", "|J(2,1)| < |J(2,2)|") in labels
    # the "or vice versa" branch is generated too, and is not the paper's
    assert len(rd.branches) == 2 and sum(br.paper for br in rd.branches) == 1


def test_constant_c_makes_S2_true_for_J11():
    sts = statements(derive_virtual_system(6), SignAssumptions(c_time_varying=False))
    assert sts[0].S2 is True and sts[1].S2 is False


def test_without_the_sign_assumption_the_interval_changes():
    br = run_rdb09(derive_virtual_system(6), SignAssumptions(alpha_beta_positive=False)).paper_branch
    assert sp.simplify(br.c_lower - coupStrenCT2(6)[0]) != 0
    assert br.c_lower.has(sp.Abs)


@pytest.mark.parametrize("kind", ["psc", "hkb"])
def test_S1_fails_for_psc_and_hkb_so_nothing_is_certified(kind):
    rd = run_rdb09(derive_virtual_system(None, kind))
    assert rd.statements[0].S1 is False
    assert not rd.certifiable and not rd.branches
    assert "S1 fails" in rd.reason and "J(1,1) = 0" in rd.reason


def test_worst_case_range_of_J22():
    vs = derive_virtual_system(None)
    subs = SignAssumptions().substitutions(vs.N)
    lo, hi = box_range(vs.jacobian[1, 1], subs)
    s = N_sym * c / (N_sym - 1)
    assert sp.simplify(hi - (gamma_avg - s)) == 0
    assert sp.simplify(lo - (gamma_avg - s - alpha_avg * z1_max**2 - 3 * beta_avg * z2_max**2)) == 0


def test_case_S1_S2_S3_with_a_zero_entry():
    """A triangular Jacobian: row 1 has one zero (n_01 = 1), J(2,2) constant (S2), S3 true."""
    jac = sp.Matrix([[-2, 0], [z1 + z2, -3]])
    vs = VirtualSystem(N=2, coupling="fsc", rhs=sp.Matrix([0, 0]), jacobian=jac, strengths=(c,),
                       state_dependent=False, notes=())
    rd = run_rdb09(vs)
    assert [(s.S1, s.S2, s.S3) for s in rd.statements] == [(True, True, True), (True, True, True)]
    assert rd.n0 == (1, 0)
    (br,) = rd.branches
    assert [cd.label() for cd in br.conditions] == ["|J(2,1)| < |J(2,2)|"]
    # worst case: z1_max + z2_max < 3, free of c: left unsolved, not silently dropped
    assert br.c_lower is None and br.c_upper is None and len(br.unsolved) == 1
