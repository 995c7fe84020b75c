"""The regression behind `fit`: coupling bases against the vector field, the hidden FSC
velocity, the weighted least squares, and the protocol choice."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof import FullState, HKBCoupling, Network, NoCoupling, PartialState
from hkbproof.fit import protocols as fp
from hkbproof.fit.selection import choose
from hkbproof.model.graphs import random_weighted_graph
from hkbproof.model.network import node_field, vector_field

N = 5


def _network(coupling) -> Network:
    rng = np.random.default_rng(4)
    return Network(adjacency=random_weighted_graph(N, 0.6, 2.0, seed=3), alpha=rng.uniform(0.2, 1, N),
                   beta=rng.uniform(0.2, 1, N), gamma=rng.uniform(0.5, 2, N), omega=rng.uniform(0.3, 1, N),
                   x0=rng.normal(size=(N, 2)), coupling=coupling)


def _field(net: Network, x: np.ndarray) -> np.ndarray:
    """(M, N, 2) derivative of states x (M, N, 2)."""
    rhs = vector_field(net)
    return np.array([rhs(0.0, xi.reshape(-1)).reshape(N, 2) for xi in x])


@pytest.mark.parametrize("coupling", [NoCoupling(), PartialState(c1=0.3, c2=0.7),
                                      HKBCoupling(a=-1.0, b=-0.5, c=0.4), HKBCoupling(a=2.0, b=1.5, c=0.1)])
def test_regression_basis_reproduces_the_coupling_of_the_vector_field(coupling):
    net = _network(coupling)
    x = np.random.default_rng(0).normal(size=(30, N, 2))
    u = _field(net, x) - np.array([node_field(net, 0.0, xi) for xi in x])
    F, names = type(coupling).regression_basis(net.adjacency, x)
    assert names == type(coupling).coefficients and F.shape == (30, N, len(names))
    theta = {"nc": [], "psc": [coupling.strengths().get("c1"), coupling.strengths().get("c2")],
             "hkb": [coupling.strengths().get("c", 0) * coupling.strengths().get("a", 0),
                     coupling.strengths().get("c", 0) * coupling.strengths().get("b", 0)]}[coupling.kind]
    np.testing.assert_allclose(u[..., 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(u[..., 1], F @ np.array(theta, dtype=float), atol=1e-10)


def test_from_coefficients_normalises_hkb_and_clips_psc():
    back = HKBCoupling.from_coefficients([-0.2, -0.1])
    assert (back.a, back.b, back.c) == pytest.approx((-1.0, -0.5, 0.2))
    assert HKBCoupling.from_coefficients([0.0, 0.3]).describe() == "HKB a = 0, b = 1, c = 0.3"
    assert HKBCoupling.fixed == {"a"} and "c a" in HKBCoupling.normalisation
    assert PartialState.from_coefficients([-0.01, 0.2]) == PartialState(c1=0.0, c2=0.2)
    assert FullState.moves_position and not PartialState.moves_position
    with pytest.raises(NotImplementedError, match="position equation"):
        FullState.regression_basis(np.ones((2, 2)) - np.eye(2), np.zeros((3, 2, 2)))


def test_fsc_design_recovers_the_hidden_velocity_exactly():
    net = _network(FullState(c=0.6))
    x = np.random.default_rng(1).normal(size=(40, N, 2))
    dx = _field(net, x)
    # position derivatives as a recording would give them: x1' from the field, x1'' by the chain rule
    eps = 1e-6
    x1dd = (_field(net, x + eps * dx)[..., 0] - _field(net, x - eps * dx)[..., 0]) / (2 * eps)
    data = fp.FitData(t=np.arange(40.0), p=x[..., 0], v=dx[..., 0], a=x1dd, adjacency=net.adjacency,
                      blocks=np.zeros(40, dtype=int), folds=np.zeros(40, dtype=int), margin=0)
    d = fp.position_design(FullState, data, 0.6)
    np.testing.assert_allclose(d.x2, x[..., 1], atol=1e-12)
    nodes = np.column_stack([net.alpha, net.beta, net.gamma, net.omega**2])
    np.testing.assert_allclose(fp.residuals(d, nodes, np.zeros(0)), 0.0, atol=1e-6)


def test_schur_solve_equals_the_dense_least_squares():
    rng = np.random.default_rng(2)
    m, k = 200, 2
    d = fp.Design(G=rng.normal(size=(m, N, 4)), F=rng.normal(size=(m, N, k)), y=rng.normal(size=(m, N)),
                  x2=np.zeros((m, N)))
    w = rng.uniform(0.5, 2, N)
    nodes, theta = fp.solve(d, np.ones(m, dtype=bool), w)
    dense = np.zeros((m * N, 4 * N + k))
    for i in range(N):
        dense[i * m:(i + 1) * m, 4 * i:4 * i + 4] = d.G[:, i]
        dense[i * m:(i + 1) * m, 4 * N:] = d.F[:, i]
    sw = np.repeat(np.sqrt(w), m)
    ref = np.linalg.lstsq(dense * sw[:, None], d.y.T.reshape(-1) * sw, rcond=None)[0]
    np.testing.assert_allclose(nodes.reshape(-1), ref[:4 * N], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(theta, ref[4 * N:], rtol=1e-8, atol=1e-10)


def _fake(kind: str, folds: list[float]) -> fp.ProtocolFit:
    k = {"nc": 0, "fsc": 1, "psc": 2, "hkb": 2}[kind]
    z = np.zeros((1, 1))
    return fp.ProtocolFit(kind=kind, coupling=NoCoupling(), theta=np.zeros(k), nodes=z, cov=z, residuals=z, x2=z,
                          cv_folds=np.array(folds))


def test_choice_prefers_fewer_coefficients_unless_clearly_worse():
    nc, psc = _fake("nc", [0.10, 0.11, 0.09, 0.10, 0.10]), _fake("psc", [0.05, 0.05, 0.04, 0.06, 0.05])
    assert choose([nc, psc]).kind == "psc"
    tie = _fake("psc", [0.0999, 0.1101, 0.0899, 0.0998, 0.1001])
    assert choose([nc, tie]).kind == "nc"
    hkb = _fake("hkb", [0.04, 0.04, 0.03, 0.05, 0.04])
    assert choose([nc, psc, hkb]).kind == "hkb"


class _Scored:
    """A protocol's held-out errors, as `choose` sees them."""

    def __init__(self, kind: str, folds: list[float], n_coefficients: int) -> None:
        self.kind, self.cv_folds, self.n_coefficients = kind, np.array(folds), n_coefficients

    cv_error = property(lambda self: float(np.median(self.cv_folds)))


def test_one_block_does_not_decide_the_protocol() -> None:
    """Issue 28.4: the first block carries the start of the record (12.4 against 0.054); the
    mean over blocks chose fsc for a psc network.  The median and a robust paired test do not."""
    from hkbproof.fit.selection import indistinguishable

    fsc = _Scored("fsc", [11.0, 0.09, 0.10, 0.095, 0.10], 1)
    psc = _Scored("psc", [12.4, 0.054, 0.050, 0.055, 0.052], 2)
    nc = _Scored("nc", [13.0, 0.9, 1.0, 0.95, 1.0], 0)
    assert np.mean(fsc.cv_folds) < np.mean(psc.cv_folds)  # the mean would have chosen fsc
    assert choose([nc, fsc, psc]).kind == "psc"
    assert indistinguishable([nc, fsc, psc], psc) == ()
    # two protocols the blocks cannot tell apart: both are named
    twin = _Scored("hkb", [12.0, 0.055, 0.049, 0.056, 0.051], 3)
    assert indistinguishable([nc, fsc, psc, twin], psc) == ("hkb",)
