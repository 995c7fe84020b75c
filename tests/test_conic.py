"""`conic`: the 2 x 2 semidefinite programs in Clarabel's standard form are the programs the
docstrings state.  The cone rows against eigenvalues, and the QUAD programs' optima against the
same programs written in cvxpy (the modelling layer they replaced, kept here as the referee)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from hkbproof import conic
from hkbproof.contraction.norms import LMI
from hkbproof.io import load_network
from hkbproof.model.couplings import FullState, PartialState
from hkbproof.model.network import Box
from hkbproof.quad.programs import KAPPA_MAX, Programs
from hkbproof.quad.splits import paper_split


def test_a_cone_row_holds_exactly_when_the_matrix_is_psd() -> None:
    rng = np.random.default_rng(0)
    m = rng.normal(size=(4000, 2, 2))
    m[:, 1, 0] = m[:, 0, 1]
    a, b = conic.psd_rows(m, np.zeros((4000, 1, 2, 2)))
    s = (b - a @ np.zeros(1)).reshape(-1, 3)
    in_cone = s[:, 0] >= np.hypot(s[:, 1], s[:, 2])
    assert np.array_equal(in_cone, np.linalg.eigvalsh(m)[:, 0] >= 0) and 0 < in_cone.sum() < 4000
    # affine in x: b - A x is (m11 + m22, m12 + m21, m11 - m22) of M(x) = const + sum_i x_i coef_i
    const, coef, x = rng.normal(size=(3, 2, 2)), rng.normal(size=(3, 2, 2, 2)), rng.normal(size=2)
    a, b = conic.psd_rows(const, coef)
    mx = const + np.einsum("i,jikl->jkl", x, coef)
    rows = np.stack([mx[:, 0, 0] + mx[:, 1, 1], mx[:, 0, 1] + mx[:, 1, 0], mx[:, 0, 0] - mx[:, 1, 1]], 1)
    assert np.allclose(b - a @ x, rows.reshape(-1), rtol=1e-14, atol=1e-14)


def test_a_status_other_than_solved_is_returned_as_its_name() -> None:
    # min x s.t. x >= 1 and x <= 0: infeasible
    prog = conic.Program(c=np.ones(1), eq_a=np.zeros((0, 1)), eq_b=np.zeros(0), le_a=np.array([[-1.0], [1.0]]),
                         le_b=np.array([-1.0, 0.0]), psd_a=np.zeros((0, 1)), psd_b=np.zeros(0))
    assert prog.solve("a test") == "PrimalInfeasible"
    bad = conic.Program(c=np.array([np.nan]), eq_a=np.zeros((0, 1)), eq_b=np.zeros(0), le_a=np.zeros((0, 1)),
                        le_b=np.zeros(0), psd_a=np.zeros((0, 1)), psd_b=np.zeros(0))
    assert bad.solve("a test") == "non-finite data"


def _cvxpy_margin(progs: Programs, kappa: float, kappa_s: float) -> float:
    p = cp.Variable((2, 2), symmetric=True)
    w = cp.Variable((2, 2), symmetric=True)
    s = cp.Variable((2, 2), symmetric=True)
    t = cp.Variable()
    cons = [p[0, 1] == 0, w[0, 1] == 0] if progs.diagonal else []
    cons += [w - kappa * (p @ a + a.T @ p) / 2 >> 0 for a in progs.node_vertices]
    cons += [kappa_s * (p @ g + g.T @ p) / 2 - s >> 0 for g in progs.secant_vertices]
    cons += [cp.trace(p) == 2, p >> 0, t <= 1] + [-(w - lam * s) - t * np.eye(2) >> 0 for lam in progs.lams]
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL
    return float(t.value)


def _cvxpy_conditioning(progs: Programs, kappa: float, kappa_s: float, delta: float) -> float:
    p = cp.Variable((2, 2), symmetric=True)
    w = cp.Variable((2, 2), symmetric=True)
    s = cp.Variable((2, 2), symmetric=True)
    t = cp.Variable()
    eye = np.eye(2)
    cons = [p[0, 1] == 0, w[0, 1] == 0] if progs.diagonal else []
    cons += [w - kappa * (p @ a + a.T @ p) / 2 >> 0 for a in progs.node_vertices]
    cons += [kappa_s * (p @ g + g.T @ p) / 2 - s >> 0 for g in progs.secant_vertices]
    cons += [p >> eye, KAPPA_MAX * eye - p >> 0, p[0, 1] <= t, -t <= p[0, 1]]
    cons += [-(w - lam * s + delta * p) >> 0 for lam in progs.lams]
    w11, w12, w22 = progs.weights
    prob = cp.Problem(cp.Minimize(w11 * p[0, 0] + 2 * w12 * t + w22 * p[1, 1] + 1e-6 * cp.trace(p)), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL
    return float(prob.value)


@pytest.mark.parametrize(("coupling", "diagonal"), [(FullState(c=1.0), True), (FullState(c=1.0), False),
                                                    (PartialState(c1=1.0, c2=1.0), False)])
def test_the_quad_programs_have_the_optima_of_the_same_programs_in_cvxpy(coupling, diagonal) -> None:
    box = Box(x1_max=2.6, x2_max=0.96)
    net = load_network("paper-5").replace(coupling=coupling)
    split = paper_split(net)
    progs = Programs(split.vertices(net, box), coupling.secant_vertices(2 * box.x1_max), 0.41, 1.94,
                     diagonal=diagonal, weights=(2.0, 0.3, 1.0))
    for s in (0.8, 1.45, 6.0):
        kappa = progs._scale(s)
        ours = progs._solve(progs._program(kappa, kappa * s, None))
        assert ours is not None
        assert float(ours[3]) == pytest.approx(_cvxpy_margin(progs, kappa, kappa * s), rel=1e-5, abs=1e-7)
        if ours[3] > 0:
            delta = 0.5 * float(ours[3])
            got = progs._solve(progs._program(kappa, kappa * s, delta))
            assert got is not None
            w11, w12, w22 = progs.weights
            p = got[0]
            value = w11 * p[0, 0] + 2 * w12 * abs(p[0, 1]) + w22 * p[1, 1] + 1e-6 * np.trace(p)
            assert value == pytest.approx(_cvxpy_conditioning(progs, kappa, kappa * s, delta), rel=1e-5)
            if diagonal:
                assert got[0][0, 1] == 0 and got[1][0, 1] == 0


def test_the_contraction_lmi_has_the_optimum_of_the_same_program_in_cvxpy() -> None:
    rng = np.random.default_rng(4)
    j0 = rng.normal(size=(12, 2, 2)) - 2 * np.eye(2)
    ac = -np.eye(2)[None].repeat(12, 0)
    for diagonal in (True, False):
        t_ours, p_ours = LMI(j0, ac, diagonal).margin(0.5, 0.1)
        assert t_ours is not None and p_ours is not None
        p = cp.Variable((2, 2), symmetric=True)
        t = cp.Variable()
        j = j0 + 0.5 * ac
        cons = [cp.trace(p) == 1, p >> 0] + ([p[0, 1] == 0] if diagonal else [])
        cons += [-(p @ m + m.T @ p) - 0.2 * p - t * np.eye(2) >> 0 for m in j]
        prob = cp.Problem(cp.Maximize(t), cons)
        prob.solve(solver=cp.CLARABEL)
        assert t_ours == pytest.approx(float(t.value), rel=1e-5, abs=1e-7)
        assert np.trace(p_ours) == pytest.approx(1.0) and (p_ours[0, 1] == 0) == diagonal
