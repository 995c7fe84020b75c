"""Laplacians, lambda_2(L_N) and connectivity."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from hkbproof import InputError, load_network
from hkbproof.model.graphs import (
    check_adjacency,
    complete_graph,
    is_connected,
    lambda2,
    lambda_extremes,
    normalised_laplacian,
    random_sparse_graph,
    random_weighted_graph,
    spectrum_normalised,
    torus_graph,
)


def test_paper5_lambda2_matches_the_paper():
    # paper, sec. Numerical validation: lambda_2(L_N) = 0.4112 (4 decimals given)
    assert lambda2(load_network("paper-5").adjacency) == pytest.approx(0.4112, abs=5e-5)


def test_spectrum_of_LN_equals_its_symmetric_form():
    a = random_weighted_graph(8, 0.6, 2.0, seed=3) + 0.01 * complete_graph(8)
    direct = np.sort(np.linalg.eigvals(normalised_laplacian(a)).real)
    np.testing.assert_allclose(spectrum_normalised(a), direct, atol=1e-10)


def test_complete_graph_lambda2():
    # L_N of K_N is (N I - 1 1^T)/(N-1): eigenvalues 0 and N/(N-1)
    for n in (2, 3, 6, 11):
        assert lambda2(complete_graph(n)) == pytest.approx(n / (n - 1))


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 9), st.floats(0.05, 0.95), st.integers(0, 10_000))
def test_lambda2_positive_iff_connected(n, p, seed):
    a = random_weighted_graph(n, p, 2.0, seed)
    if (a > 0).sum(axis=1).min() == 0:
        return  # isolated nodes have no N_i, L_N undefined
    assert (lambda2(a) > 1e-9) == is_connected(a)


def test_sparse_lambda2_agrees_with_dense():
    a = random_sparse_graph(3000, 8, seed=1)
    dense = spectrum_normalised(a.toarray())
    assert lambda2(a) == pytest.approx(dense[1], rel=1e-9)
    assert lambda_extremes(a) == pytest.approx((dense[1], dense[-1]), rel=1e-9)


@pytest.mark.slow  # Lanczos on 10^5 nodes: 40 s
def test_sparse_extremes_of_torus_and_path_match_closed_forms():
    # 4-regular torus C_k x C_k: L_N = I - A/4, eigenvalues 1 - (cos(2 pi a/k) + cos(2 pi b/k))/2;
    # its lambda_2 is four-fold and its ends are clustered, where plain Lanczos stalls
    lam2, lam_n = lambda_extremes(torus_graph(316))
    assert lam2 == pytest.approx((1 - np.cos(2 * np.pi / 316)) / 2, rel=1e-8)
    assert lam_n == pytest.approx(2.0, abs=1e-9)
    # path P_n: the symmetric form's spectrum against dense eigvalsh
    n = 2500
    path = sp.csr_array(sp.diags_array([np.ones(n - 1), np.ones(n - 1)], offsets=[-1, 1]))
    dense = spectrum_normalised(path.toarray())
    assert lambda_extremes(path) == pytest.approx((dense[1], dense[-1]), rel=1e-7)


def test_sparse_eigenvalues_are_residual_checked(monkeypatch):
    from hkbproof.model import graphs

    monkeypatch.setattr(graphs, "RESIDUAL_TOL", 1e-30)  # no floating-point residual passes this
    with pytest.raises(ArithmeticError, match="residual"):
        lambda_extremes(random_sparse_graph(2500, 8, seed=2))


def test_disconnected_sparse_graph_has_lambda2_zero():
    a = sp.block_diag([random_sparse_graph(1500, 6, seed=0), random_sparse_graph(1500, 6, seed=1)], format="csr")
    lam2, lam_n = lambda_extremes(sp.csr_array(a))
    assert lam2 == 0.0 and 1.0 < lam_n <= 2.0


def test_disconnected_graph_has_lambda2_zero():
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 0] = a[2, 3] = a[3, 2] = 1.0
    assert lambda2(a) == 0.0
    assert lambda2(sp.csr_array(a)) == 0.0
    assert not is_connected(a)


@pytest.mark.parametrize(("adj", "fragment"), [
    ([[0, 1], [2, 0]], "undirected"),
    ([[1, 1], [1, 0]], "self-loop"),
    ([[0, -1], [-1, 0]], "non-negative"),
    ([[0, 1, 0], [1, 0, 0], [0, 0, 0]], "node 3: isolated"),
    ([[0, np.nan], [np.nan, 0]], "finite"),
    ([[0, 1, 1]], "square"),
])
def test_invalid_adjacency_is_named(adj, fragment):
    with pytest.raises(InputError, match=fragment):
        check_adjacency(np.array(adj, dtype=float))


def test_random_sparse_graph_has_no_isolated_node():
    for seed in range(5):
        a = random_sparse_graph(10_000, 10, seed=seed)
        check_adjacency(a)  # raises on isolated nodes, asymmetry, self-loops
        assert abs(a.nnz / 10_000 - 10) < 0.5
