"""The vector field against a literal transcription of the paper's equations."""

from __future__ import annotations

import numpy as np
import pytest

from hkbproof import FullState, HKBCoupling, InputError, Network, NoCoupling, PartialState
from hkbproof.model.couplings import coupling_from_dict
from hkbproof.model.field import compiled_field
from hkbproof.model.graphs import csr_parts, random_weighted_graph
from hkbproof.model.network import Entrainment, vector_field


def _network(coupling, seed=1, n=5, entrainment=None):
    rng = np.random.default_rng(seed)
    a = random_weighted_graph(n, 0.7, 2.0, seed)
    a[0, 1] = a[1, 0] = 0.5  # no isolated node
    for i in range(n):
        if not a[i].any():
            a[i, (i + 1) % n] = a[(i + 1) % n, i] = 1.0
    return Network(adjacency=a, alpha=rng.uniform(0.1, 1, n), beta=rng.uniform(0.1, 2, n),
                   gamma=rng.uniform(0.5, 2, n), omega=rng.uniform(0.2, 1, n),
                   x0=rng.normal(size=(n, 2)), coupling=coupling, entrainment=entrainment)


def _literal_rhs(net, t, x):
    """eqs. hkbInternalDynamics, hkbExtSig, gsldc, gsipvc, gshkbc written out node by node."""
    n = net.N
    a = np.asarray(net.adjacency)
    out = np.zeros((n, 2))
    cp = net.coupling
    for i in range(n):
        ni = np.count_nonzero(a[i])
        zeta = net.entrainment.amplitude * np.sin(net.entrainment.frequency * t) if net.entrainment else 0.0
        f = np.array([x[i, 1], -(net.alpha[i] * x[i, 0] ** 2 + net.beta[i] * x[i, 1] ** 2 - net.gamma[i]) * x[i, 1]
                      - net.omega[i] ** 2 * x[i, 0] + zeta])
        u = np.zeros(2)
        for j in range(n):
            if isinstance(cp, FullState):
                u -= cp.c / ni * a[i, j] * np.array(cp.Gamma) * (x[i] - x[j])
            elif isinstance(cp, PartialState):
                u[1] -= a[i, j] / ni * (cp.c1 * (x[i, 0] - x[j, 0]) + cp.c2 * (x[i, 1] - x[j, 1]))
            elif isinstance(cp, HKBCoupling):
                u[1] += cp.c / ni * a[i, j] * (cp.a + cp.b * (x[i, 0] - x[j, 0]) ** 2) * (x[i, 1] - x[j, 1])
        out[i] = f + u
    return out


COUPLINGS = [NoCoupling(), FullState(c=0.7), FullState(c=0.3, Gamma=(0.5, 2.0)), PartialState(c1=0.2, c2=0.9),
             HKBCoupling(a=-1.0, b=-1.0, c=0.4), HKBCoupling(a=0.3, b=-2.0, c=1.1)]


@pytest.mark.parametrize("make", [vector_field, compiled_field], ids=["numpy", "compiled"])
@pytest.mark.parametrize("coupling", COUPLINGS)
def test_the_field_matches_the_paper_equations(coupling, make):
    """The model's field (numpy) and the integrator's (compiled, `model.field`), on a weighted
    irregular graph with a drive, against the equations written out."""
    net = _network(coupling, entrainment=Entrainment(amplitude=0.3, frequency=0.5))
    rng = np.random.default_rng(7)
    for t in (0.0, 1.3, 17.0):
        x = rng.normal(size=(net.N, 2)) * 2
        got = make(net)(t, x.reshape(-1)).reshape(net.N, 2)
        np.testing.assert_allclose(got, _literal_rhs(net, t, x), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("make", [vector_field, compiled_field], ids=["numpy", "compiled"])
def test_sparse_adjacency_gives_the_same_field(make):
    import scipy.sparse as sp

    net = _network(HKBCoupling(a=-1.0, b=-1.0, c=0.4))
    sparse = sp.csr_array(net.adjacency)
    i, j = np.argwhere(net.adjacency == 0)[1]  # a pair of distinct nodes that are not neighbours
    assert i != j
    coo = sparse.tocoo()  # the same graph with an explicit zero stored for that pair: not an edge
    entries = (np.append(coo.data, [0.0, 0.0]), (np.append(coo.row, [i, j]), np.append(coo.col, [j, i])))
    explicit_zero = sp.csr_array(entries, shape=sparse.shape)
    assert explicit_zero.nnz == sparse.nnz + 2
    for got, want in zip(csr_parts(explicit_zero), csr_parts(sparse), strict=True):  # the stored zero is no edge
        np.testing.assert_array_equal(got, want)
    x = np.random.default_rng(3).normal(size=(net.N, 2))
    for cp in (FullState(c=0.5), PartialState(c1=0.1, c2=0.3), HKBCoupling(a=-1.0, b=0.5, c=0.4)):
        want = vector_field(net.replace(coupling=cp))(0.0, x.reshape(-1))
        for adjacency in (sparse, explicit_zero):
            np.testing.assert_allclose(make(net.replace(adjacency=adjacency, coupling=cp))(0.0, x.reshape(-1)),
                                       want, atol=1e-12)


def test_the_compiled_field_reports_the_largest_state_for_the_watch():
    """`into` writes the field and returns max |y|, NaN ignored (the integrator's blow-up event
    sees a NaN; its growth watch looks at the finite entries), inf kept."""
    net = _network(FullState(c=0.5))
    field = compiled_field(net)
    y = np.random.default_rng(5).normal(size=2 * net.N)
    out = np.empty_like(y)
    assert field.into(0.0, y, out) == np.abs(y).max()
    np.testing.assert_array_equal(out, field(0.0, y))
    y[3] = np.nan
    assert field.into(0.0, y, out) == np.nanmax(np.abs(y))
    y[4] = -np.inf
    assert field.into(0.0, y, out) == np.inf


@pytest.mark.parametrize(("change", "fragment"), [
    ({"alpha": [1.0, 2.0]}, "parameter alpha: expected shape (5,)"),
    ({"omega": [1.0, np.nan, 1, 1, 1]}, "node 2: parameter omega must be finite"),
    ({"x0": np.zeros((5, 3))}, "x0: expected shape (5, 2)"),
    ({"x0": np.full((5, 2), np.inf)}, "node 1: x0 must be finite"),
])
def test_invalid_network_fields_are_named(change, fragment):
    net = _network(NoCoupling())
    with pytest.raises(InputError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        net.replace(**change)


@pytest.mark.parametrize(("data", "fragment"), [
    ({"kind": "xyz"}, "unknown coupling 'xyz'"),
    ({"kind": "fsc"}, "coupling.c: missing"),
    ({"kind": "fsc", "c": -1.0}, "coupling.c: must be non-negative"),
    ({"kind": "psc", "c1": 0.1, "c2": 0.1, "c3": 1}, "unknown field 'c3'"),
    ({"kind": "hkb", "a": "x", "b": 1.0, "c": 1.0}, "coupling.a: expected a number"),
])
def test_invalid_couplings_are_named(data, fragment):
    with pytest.raises(InputError, match=fragment):
        coupling_from_dict(data)


def test_network_is_frozen_and_arrays_read_only():
    net = _network(NoCoupling())
    with pytest.raises(AttributeError):
        net.alpha = np.ones(5)  # type: ignore[misc]
    with pytest.raises(ValueError):
        net.alpha[0] = 3.0


def test_a_drive_with_a_phase_is_simulated_loaded_and_refused_by_the_sweep_kernels():
    """zeta = A sin(w t + phi) (a fitted drive): the field adds it, graph.json carries phi (and
    the paper's drive keeps its two keys), and the sweep kernels, which take the paper's
    A sin(w t), refuse a phase instead of dropping it."""
    from hkbproof.io import load_network, network_from_dict
    from hkbproof.sweep.kernels import batch_from_networks

    ent = Entrainment(amplitude=2.0, frequency=3.0, phase=0.5)
    assert ent.signal(1.0) == pytest.approx(2.0 * np.sin(3.5))
    net = load_network("paper-6").replace(entrainment=ent)
    x = np.zeros((6, 2))
    assert vector_field(net)(1.0, x.ravel()).reshape(6, 2)[:, 1] == pytest.approx(np.full(6, 2.0 * np.sin(3.5)))
    assert network_from_dict(net.to_dict()).entrainment == ent
    assert Entrainment(amplitude=1.0, frequency=2.0).to_dict() == {"amplitude": 1.0, "frequency": 2.0}
    with pytest.raises(InputError, match="a drive with a phase"):
        batch_from_networks([net])
    with pytest.raises(InputError, match=r"entrainment\.phase"):
        Entrainment(amplitude=1.0, frequency=1.0, phase=float("nan"))
