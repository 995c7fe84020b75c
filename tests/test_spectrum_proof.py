"""Proven λ2 and λN of L_N for large sparse graphs: verified inertia of a sparse LDLᵀ
(`verified.inertia`) and the pencil bounds built on it (`verified.spectrum`).  Every bound is
compared with dense eigenvalues or a closed form, including estimates that are wrong on purpose
(a proof must then fail, never bound the wrong eigenvalue)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from hkbproof.model import graphs
from hkbproof.verified import spectrum
from hkbproof.verified.inertia import gamma, ldl_inertia, product_terms


def _dense_spectrum(adjacency: sp.csr_array) -> np.ndarray:
    sym = graphs._symmetric_form(adjacency)
    return np.linalg.eigvalsh(sym.toarray() if sp.issparse(sym) else sym)


@pytest.mark.parametrize("seed", range(4))
def test_inertia_matches_the_dense_eigenvalues_of_random_indefinite_matrices(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 250
    b = sp.random(n, n, density=0.03, random_state=seed)
    shift = rng.normal(scale=3.0 * (seed + 1), size=n)  # extreme ratios: diagonals up to 12 sigma
    m = sp.csc_array(b + b.T + sp.diags_array(shift))
    found = ldl_inertia(m)
    ev = np.linalg.eigvalsh(m.toarray())
    r = found.residual
    assert 0 < r < 1e-6
    # at most `negative` eigenvalues below -r, at least `positive` above +r (Weyl + Sylvester)
    assert np.sum(ev < -r) <= found.negative <= np.sum(ev < r)
    assert np.sum(ev > r) <= found.positive <= np.sum(ev > -r)
    assert found.negative + found.positive == n


def test_the_residual_bound_covers_the_diagonal_error_and_the_rounding() -> None:
    m = sp.csc_array(graphs.torus_graph(12) + 5.0 * sp.identity(144))
    assert ldl_inertia(m, 0.25).residual >= 0.25 > ldl_inertia(m).residual
    # the float residual of the computed factors lies below the proven bound
    import qdldl

    lower, d, p = qdldl.Solver(m).factors()
    x = (sp.csc_array(lower) + sp.identity(144)).toarray()
    actual = np.linalg.norm(m.toarray()[np.ix_(p, p)] - x @ np.diag(d) @ x.T, 2)
    assert actual <= ldl_inertia(m).residual
    assert gamma(10) > 10 * 2.0**-53 and gamma(2**52) == float("inf")


def test_a_hub_eliminated_last_counts_its_full_row() -> None:
    """A star's hub is eliminated last: its row of X is full while every column holds two entries,
    so the hub's entry of X D X^T sums n terms, and the rounding allowance must be gamma_{n+1}
    times that row of |X||D||X|^T (counting columns gave gamma_3: not a bound)."""
    import qdldl

    n = 50
    a = np.zeros((n, n))
    a[-1, :-1] = a[:-1, -1] = 1.0
    m = sp.csc_array(a + np.diag(np.r_[np.full(n - 1, 3.0), 100.0]))
    lower, d, perm = qdldl.Solver(m).factors()
    x = sp.csc_array(lower) + sp.identity(n, format="csc")
    assert list(perm).index(n - 1) == n - 1 and np.diff(x.indptr).max() == 2
    assert product_terms(x) == n
    hub = float((abs(x) @ (np.abs(d) * abs(x).T.toarray()[:, -1]))[-1])  # (|X||D||X|^T)_{hub, hub}: n terms
    assert ldl_inertia(m).residual >= gamma(n + 1) * hub  # at most its row's sum; the old count failed this


def test_a_zero_pivot_is_refused() -> None:
    with pytest.raises(ArithmeticError, match="broke down"):
        ldl_inertia(sp.csc_array(np.ones((3, 3))))


@pytest.mark.parametrize("k", [20, 45])
def test_torus_bounds_against_the_closed_form(k: int) -> None:
    a = graphs.torus_graph(k)
    exact = (1 - np.cos(2 * np.pi / k)) / 2
    got = spectrum.prove_extremes(a, exact, 2.0)
    assert got.lo is not None and exact * (1 - 1.5e-3) <= got.lo <= exact
    assert 2.0 <= got.hi <= 2.0 * (1 + 1e-12)  # bipartite: Gershgorin is exact


@pytest.mark.parametrize("factor", [0.3, 0.999, 1.0005, 1.5, 3.0, 30.0])
def test_a_wrong_estimate_never_proves_a_wrong_bound(factor: float) -> None:
    """Estimates off by up to 30x (as a Lanczos run that missed the bottom would give): a bound is
    proven only where it holds, on irregular weighted graphs with extreme weight ratios."""
    rng = np.random.default_rng(7)
    base = graphs.random_sparse_graph(700, 4, seed=3)
    weights = sp.triu(base, k=1) * 10.0 ** rng.uniform(-3, 3, size=base.shape)
    a = sp.csr_array(weights + weights.T)
    ev = _dense_spectrum(a)
    got = spectrum.prove_extremes(a, factor * ev[1], ev[-1] / max(factor, 1.0))
    assert got.lo is None or got.lo <= ev[1]
    assert got.hi >= ev[-1]
    if factor <= 1.0005:  # an estimate at or below the truth is proven within the first margin
        assert got.lo is not None and got.lo >= factor * ev[1] * (1 - 1.5e-3)


def test_two_clusters_joined_by_one_weak_edge() -> None:
    """λ2 ~ 1e-9: proven to its own relative accuracy, below the truth."""
    blocks = sp.block_array([[graphs.random_regular_graph(800, 3, 1), None],
                             [None, graphs.random_regular_graph(800, 3, 2)]]).tolil()
    blocks[0, 800] = blocks[800, 0] = 1e-6
    a = sp.csr_array(blocks)
    ev = _dense_spectrum(a)
    assert ev[1] < 1e-8
    got = spectrum.prove_extremes(a, *graphs.lambda_extremes(a))
    assert got.lo is not None and ev[1] * (1 - 1.5e-3) <= got.lo <= ev[1]


def test_gershgorin_bounds_every_eigenvalue() -> None:
    for seed in range(5):
        a = graphs.random_sparse_graph(300, 3 + seed, seed=seed)
        counts = graphs.neighbour_counts(a).astype(float)
        assert spectrum.gershgorin_upper(a, counts) >= _dense_spectrum(a)[-1]


def test_the_budget_refuses_with_the_reason() -> None:
    a = graphs.random_regular_graph(20_000, 6, 1)
    slow = spectrum.prove_in_budget(a, 0.25, 1.75, seconds=1.0)
    assert isinstance(slow, str) and "did not finish within 1 s" in slow
    small = spectrum.prove_in_budget(a, 0.25, 1.75, memory=20 * 2**20)
    assert isinstance(small, str) and "does not fit in the memory budget" in small
    ok = spectrum.prove_in_budget(graphs.torus_graph(30), (1 - np.cos(2 * np.pi / 30)) / 2, 2.0)
    assert isinstance(ok, spectrum.Extremes) and ok.lo is not None


def test_random_regular_graphs_are_simple_and_regular() -> None:
    for n, d in [(1000, 6), (11, 4), (5000, 3)]:
        a = graphs.random_regular_graph(n, d, seed=n)
        assert a.diagonal().sum() == 0 and set(np.asarray(a.sum(axis=1)).ravel()) == {float(d)}
        assert abs(a - a.T).max() == 0


@pytest.mark.slow  # Lanczos and the proof on 10^5 nodes: about 2 x 30 s
def test_ten_to_the_five_nodes() -> None:
    """The issue's cases: the 316 x 316 torus is proven within 1 % of Lanczos (and of its closed
    form); a random 6-regular graph of 10^5 nodes fills its factor beyond the memory budget
    (about 0.1 n^2 nonzeros, measured at 10^3-8 x 10^3 nodes) and stays an estimate, saying so."""
    torus = graphs.torus_graph(316)
    lam2, lamN = graphs.lambda_extremes(torus)
    got = spectrum.prove_in_budget(torus, lam2, lamN)
    assert isinstance(got, spectrum.Extremes) and got.lo is not None
    assert got.lo >= 0.99 * lam2 and got.lo <= (1 - np.cos(2 * np.pi / 316)) / 2
    regular = graphs.random_regular_graph(100_000, 6, 1)
    refused = spectrum.prove_in_budget(regular, *graphs.lambda_extremes(regular))
    assert isinstance(refused, str) and "memory budget" in refused


def test_the_lower_bound_is_reported_before_the_upper_factorisation() -> None:
    """A budget that runs out during the λN factorisation keeps λ2's proof (the child prints it first)."""
    a = graphs.random_regular_graph(600, 5, 3)
    ev = _dense_spectrum(a)
    seen: list[spectrum.Extremes] = []
    final = spectrum.prove_extremes(a, ev[1], ev[-1], on_lower=seen.append)
    assert len(seen) == 1 and seen[0].lo == final.lo and seen[0].hi >= final.hi >= ev[-1]
    assert "Gershgorin" in seen[0].detail and "positive definite" in final.detail
    out = "noise\n" + __import__("json").dumps({"lo": 0.5, "hi": 2.0, "detail": "x"}) + "\n{broken"
    assert spectrum._last_result(out) == {"lo": 0.5, "hi": 2.0, "detail": "x"}
    failed = out.replace("{broken", '{"failure": "memory"}')
    assert spectrum._last_result(failed, proven=True) == {"lo": 0.5, "hi": 2.0, "detail": "x"}
    assert spectrum._last_result('{"failure": "memory"}', proven=True) is None
