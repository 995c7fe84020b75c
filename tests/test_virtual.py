"""The virtual system against eq. jacVS (symbolically) and against the model's vector field."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from hkbproof.contraction.virtual import (
    N_sym,
    alpha_avg,
    beta_avg,
    c,
    c1,
    c2,
    derive_virtual_system,
    gamma_avg,
    latex,
    omega_avg,
    sum_x1,
    sum_x1x1,
    sum_x1x1x2,
    sum_x1x2,
    sum_x2,
    z1,
    z2,
)
from hkbproof.contraction.virtual import a as a_sym
from hkbproof.contraction.virtual import b as b_sym
from hkbproof.model.couplings import FullState, HKBCoupling, PartialState
from hkbproof.model.graphs import complete_graph
from hkbproof.model.network import Network, vector_field


def jac_vs(N):
    """Eq. jacVS as printed, with c_hat = c / (N - 1)."""
    ch = c / (N - 1)
    return sp.Matrix([[-ch * N, 1],
                      [-(2 * alpha_avg * z2 * z1 + omega_avg**2),
                       -alpha_avg * z1**2 - 3 * beta_avg * z2**2 - ch * N + gamma_avg]])


@pytest.mark.parametrize("N", [*range(2, 11), None])
def test_fsc_jacobian_is_eq_jacVS(N):
    vs = derive_virtual_system(N, "fsc")
    expected = jac_vs(N_sym if N is None else N)
    for i in range(2):
        for j in range(2):
            assert sp.simplify(vs.jacobian[i, j] - expected[i, j]) == 0
    assert not vs.state_dependent


def test_a_wrong_jacobian_is_detected():
    vs = derive_virtual_system(6, "fsc")
    wrong = jac_vs(6)
    wrong[1, 1] += beta_avg * z2**2  # 2 beta instead of 3 beta
    assert sp.simplify(vs.jacobian[1, 1] - wrong[1, 1]) != 0


def _network(kind, N=4, seed=1):
    rng = np.random.default_rng(seed)
    cp = {"fsc": FullState(c=0.7), "psc": PartialState(c1=0.3, c2=0.9), "hkb": HKBCoupling(a=-1.0, b=-0.5, c=0.8)}[kind]
    # identical nodes: then every node trajectory is an exact solution of the virtual system
    return Network(adjacency=complete_graph(N), alpha=np.full(N, 0.4), beta=np.full(N, 1.1),
                   gamma=np.full(N, 0.9), omega=np.full(N, 0.6), x0=rng.normal(size=(N, 2)), coupling=cp), cp


@pytest.mark.parametrize("kind", ["fsc", "psc", "hkb"])
def test_virtual_rhs_at_a_node_is_the_node_dynamics(kind):
    net, _ = _network(kind)
    x = np.random.default_rng(7).normal(size=(net.N, 2))
    f = vector_field(net)(0.0, x.reshape(-1)).reshape(net.N, 2)
    vs = derive_virtual_system(net.N, kind)
    subs = {alpha_avg: 0.4, beta_avg: 1.1, gamma_avg: 0.9, omega_avg: 0.6,
            sum_x1: x[:, 0].sum(), sum_x2: x[:, 1].sum(), sum_x1x1: (x[:, 0] ** 2).sum(),
            sum_x1x2: (x[:, 0] * x[:, 1]).sum(), sum_x1x1x2: (x[:, 0] ** 2 * x[:, 1]).sum()}
    subs |= {"fsc": {c: 0.7}, "psc": {c1: 0.3, c2: 0.9}, "hkb": {a_sym: -1.0, b_sym: -0.5, c: 0.8}}[kind]
    for i in range(net.N):
        val = vs.rhs.subs(subs | {z1: x[i, 0], z2: x[i, 1]})
        np.testing.assert_allclose(np.array(val, dtype=float).ravel(), f[i], rtol=1e-12, atol=1e-12)


def test_psc_and_hkb_have_zero_J11_and_hkb_depends_on_node_states():
    psc, hkb = derive_virtual_system(None, "psc"), derive_virtual_system(None, "hkb")
    assert psc.jacobian[0, 0] == 0 and hkb.jacobian[0, 0] == 0
    assert not psc.state_dependent
    assert hkb.state_dependent and any("node states" in n for n in hkb.notes)


def test_large_N_builds_no_N_term_expression():
    vs = derive_virtual_system(1000, "hkb")  # the size of the expression, not a timing (speed: benchmarks/)
    assert sum(sp.count_ops(e) for e in vs.rhs) < 100


def test_latex_uses_the_paper_notation():
    s = latex(derive_virtual_system(6).jacobian)
    assert r"\tilde{\alpha}" in s and "z_1" in s


@pytest.mark.parametrize("bad", [1, 0, -3, 2.5, True])
def test_bad_N_is_rejected(bad):
    with pytest.raises(ValueError, match="N"):
        derive_virtual_system(bad)


def test_unknown_coupling_is_rejected():
    with pytest.raises(ValueError, match="coupling"):
        derive_virtual_system(3, "xyz")
