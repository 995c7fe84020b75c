"""The vectorised outward-rounded intervals (`verified.rounded`) against exact rationals and arb:
every result encloses the exact range, on random boxes of every scale, and a check that must
fail (a target below a value the function attains) fails."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np
import pytest

from hkbproof import paper
from hkbproof.bounds import network_check as nc
from hkbproof.bounds.network_cover import bounding_cells
from hkbproof.bounds.node import own_rate
from hkbproof.bounds.sets import Ellipse, NetworkQuadratic
from hkbproof.io import load_network
from hkbproof.verified.intervals import Cells, arb, sqr
from hkbproof.verified.rounded import Rounded, certainly_above, certainly_below, of_arb, quietly, square


def _random_intervals(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """End points over 600 binades, with zero-straddling, point and subnormal intervals."""
    scale = 10.0 ** rng.uniform(-300, 300, n)
    a, b = rng.standard_normal(n) * scale, rng.standard_normal(n) * scale
    a[:20], b[:20] = 5e-324 * rng.integers(-5, 5, 20), 5e-324 * rng.integers(-5, 5, 20)  # subnormal
    b[20:40] = a[20:40]  # points
    return np.minimum(a, b), np.maximum(a, b)


def _exact_range(op: str, x: tuple[float, float], y: tuple[float, float]) -> tuple[Fraction, Fraction]:
    fx, fy = [Fraction(v) for v in x], [Fraction(v) for v in y]
    if op == "+":
        return fx[0] + fy[0], fx[1] + fy[1]
    if op == "-":
        return fx[0] - fy[1], fx[1] - fy[0]
    if op == "*":
        prods = [a * b for a in fx for b in fy]
        return min(prods), max(prods)
    sq = [a * a for a in fx]
    return (Fraction(0) if fx[0] <= 0 <= fx[1] else min(sq)), max(sq)


@pytest.mark.parametrize("n", [400, 3000])  # below and above the size where the widening replaces np.nextafter
@pytest.mark.parametrize("op", ["+", "-", "*", "sq"])
def test_every_operation_encloses_the_exact_range(op: str, n: int) -> None:
    rng = np.random.default_rng({"+": 1, "-": 2, "*": 3, "sq": 4}[op] + n)
    xl, xh = _random_intervals(rng, n)
    yl, yh = _random_intervals(rng, n)
    x, y = Rounded.between(xl, xh), Rounded.between(yl, yh)
    with quietly():
        r = {"+": lambda: x + y, "-": lambda: x - y, "*": lambda: x * y, "sq": lambda: square(x)}[op]()
    for k in range(n):
        lo, hi = _exact_range(op, (xl[k], xh[k]), (yl[k], yh[k]))
        assert (r.lo[k] == -np.inf or Fraction(r.lo[k]) <= lo) and (r.hi[k] == np.inf or Fraction(r.hi[k]) >= hi), k
        assert r.lo[k] <= r.hi[k]


def test_the_widening_of_large_arrays_steps_at_least_one_float_and_at_most_two() -> None:
    """On large arrays the ends move by |x| 2^-52 + 2^-1074 instead of np.nextafter: never less
    than one float outward (or the proof would not be one), never more than two (or it would be
    needlessly loose), at every scale, at zero, subnormals, powers of two and the extremes."""
    from hkbproof.verified.rounded import _WIDEN_FROM, _down, _up

    rng = np.random.default_rng(52)
    big = np.finfo(float).max
    special = np.array([0.0, -0.0, 5e-324, -5e-324, 1e-310, 2.0**-1022, 1.0, -1.0, 2.0**600, -(2.0**-900), big, -big,
                        np.inf, -np.inf])
    x = np.concatenate([special, rng.standard_normal(4000) * 10.0 ** rng.uniform(-320, 308, 4000)])
    assert x.size >= _WIDEN_FROM
    with quietly():
        lo, hi = _down(x), _up(x)
    finite = np.isfinite(x)
    for moved, toward in ((lo, -np.inf), (hi, np.inf)):
        with quietly():  # the float beyond the largest is inf
            one = np.nextafter(x, toward)
            two = np.nextafter(one, toward)
        outward = np.greater_equal if toward < 0 else np.less_equal  # outward(a, b): b is at a or beyond it
        assert outward(one[finite], moved[finite]).all()  # at least one float outward
        assert outward(moved[finite], two[finite]).all()  # at most two
        assert np.array_equal(moved[~finite], one[~finite])  # an infinite end as np.nextafter treats it
    with quietly():
        nan = _down(np.full(_WIDEN_FROM, np.nan))
    assert np.isnan(nan).all()


def test_scalar_and_point_paths_round_outward() -> None:
    x = Rounded.between(np.array([0.1, -3.0]), np.array([0.3, 7.0]))
    third = Rounded.of(1.0 / 3.0)  # an exact float: a point, lo is hi
    assert third.lo is third.hi
    with quietly():
        for r, f in ((x * 3, Fraction(3)), (x * third, Fraction(1.0 / 3.0)), (third * x, Fraction(1.0 / 3.0))):
            for k in range(2):
                ends = sorted(Fraction(float(v)) * f for v in (x.lo[k], x.hi[k]))
                assert Fraction(r.lo[k]) <= ends[0] and Fraction(r.hi[k]) >= ends[1]
    rng = np.random.default_rng(9)  # a float added or multiplied on the scalar path is rounded too
    lo = rng.standard_normal(300) * 10.0 ** rng.uniform(-5, 5, 300)
    y = Rounded.between(lo, lo + np.abs(lo) * rng.random(300))
    for k_const in rng.standard_normal(5) * 10.0 ** rng.uniform(-5, 5, 5):
        with quietly():
            added, scaled = y + float(k_const), y * float(k_const)
        for k in range(300):
            a, b = Fraction(float(y.lo[k])), Fraction(float(y.hi[k]))
            c = Fraction(float(k_const))
            assert Fraction(added.lo[k]) <= a + c and Fraction(added.hi[k]) >= b + c
            assert Fraction(scaled.lo[k]) <= min(a * c, b * c) and Fraction(scaled.hi[k]) >= max(a * c, b * c)
    ball = of_arb(arb(1) / 3)  # an arb ball: its float enclosure contains it
    assert bool(arb(float(ball.lo)) <= arb(1) / 3) and bool(arb(float(ball.hi)) >= arb(1) / 3)
    assert float(ball.lo) < float(ball.hi)


def test_nan_and_infinity_prove_nothing() -> None:
    inf = Rounded.between(np.array([np.inf]), np.array([np.inf]))
    with quietly():
        nan = inf - inf
        zero_times_inf = Rounded.between(np.array([0.0]), np.array([0.0])) * Rounded.between(np.array([1.0]),
                                                                                             np.array([np.inf]))
    for r in (nan, zero_times_inf * 2 + 1):
        assert not certainly_below(r, 1e300).any() and not certainly_above(r, -1e300).any()
    huge = Rounded.between(np.array([1e308]), np.array([1e308]))
    with quietly():
        over = huge + huge
    assert over.hi[0] == np.inf and over.lo[0] <= 1.8e308  # the lower end stays below the exact 2e308


def test_the_node_formula_encloses_arb_at_every_point_of_random_boxes() -> None:
    """own_rate (the HKB field's energy rate) on 300 random boxes: the fast enclosure contains
    arb's value at sampled points of each box (arb at a point: a ball of the exact value)."""
    rng = np.random.default_rng(7)
    nd = (0.641, 1.2, 0.71, 0.933, 0.1, -0.2, 0.05, 0.3)
    q = (0.9, 0.12, 1.0)
    centre = rng.uniform(-3, 3, (300, 2))
    half = 10.0 ** rng.uniform(-6, 0.5, (300, 2))
    lo, hi = centre - half, centre + half
    x1, x2 = Rounded.between(lo[:, 0], hi[:, 0]), Rounded.between(lo[:, 1], hi[:, 1])
    with quietly():
        fast = own_rate(tuple(Rounded.of(v) for v in q), tuple(Rounded.of(v) for v in nd), x1, x2, square)[0]
    for k in rng.choice(300, 40, replace=False):
        for u in rng.random((5, 2)):
            p = lo[k] + u * (hi[k] - lo[k])
            exact = own_rate(tuple(arb(v) for v in q), tuple(arb(v) for v in nd), arb(float(p[0])), arb(float(p[1])),
                             sqr)[0]
            assert bool(arb(float(fast.lo[k])) <= exact) and bool(arb(float(fast.hi[k])) >= exact)


def _paper5_claim3() -> tuple[Any, NetworkQuadratic, Any, Any]:
    """paper-5 under fsc 1.45 with a network set, P and M as balls: claim 3's inputs."""
    net = load_network("paper-5").replace(coupling=paper.default_coupling("fsc").with_scale(1.45))
    ell = Ellipse(q11=0.3, q12=0.05, q22=1.0, level=20.0)
    cset = NetworkQuadratic(node_set=ell, counts=tuple(int(c) for c in net.neighbour_counts))
    p = (arb(ell.q11), arb(ell.q12), arb(ell.q22))
    m = nc.metric_balls(net, p)
    assert m is not None
    return net, cset, p, m


@pytest.fixture(scope="module")
def node_bound() -> tuple[nc.NodeBound, Cells]:
    net, cset, p, m = _paper5_claim3()
    return nc.node_bound(net, 0, cset, 0.5, p, m, (0.1, -0.2, 0.3)), bounding_cells(cset.node_set.shape, arb(20.0) / 2)


def test_fast_node_bound_against_arb_on_random_boxes(node_bound: tuple[nc.NodeBound, Cells]) -> None:
    """Claim 3's bound of h_i: fast and arb agree on which boxes hold no state, and both bound the
    values h_i takes at sampled points of each box (random sub-boxes of the region, of every width)."""
    nb, region = node_bound
    rng = np.random.default_rng(11)
    a = region.lo[0] + rng.random((200, 2)) * (region.hi[0] - region.lo[0]).max()
    a = np.clip(a, region.lo.min(axis=0), region.hi.max(axis=0))
    width = 10.0 ** rng.uniform(-4, 0, (200, 1)) * (region.hi.max(axis=0) - region.lo.min(axis=0))
    cells = Cells(lo=a, hi=a + width)
    fast, exact = nb.fast(cells), nb.exact(cells)
    assert np.array_equal(fast == -np.inf, exact == -np.inf)  # the same boxes certainly outside
    inside = np.flatnonzero(fast > -np.inf)
    assert inside.size > 30
    for k in inside:
        u = rng.random((200, 2))
        pts = cells.lo[k] + u * (cells.hi[k] - cells.lo[k])
        sampled = nb.centre(Cells(lo=pts, hi=pts))
        top = sampled[np.isfinite(sampled)].max(initial=-np.inf)
        assert top <= fast[k] and top <= exact[k], k


def test_a_target_below_an_attained_value_is_never_proven(node_bound: tuple[nc.NodeBound, Cells]) -> None:
    """Must fail: for each box, a target just below the largest value h_i attains at a sampled
    point of it (in the region) is refused by the fast path and by the referee."""
    nb, region = node_bound
    cells = region
    rng = np.random.default_rng(5)
    refused = 0
    for k in range(len(cells)):
        u = rng.random((64, 2))
        pts = cells.lo[k] + u * (cells.hi[k] - cells.lo[k])
        sampled = nb.centre(Cells(lo=pts, hi=pts))
        if not np.isfinite(sampled).any():
            continue
        target = float(sampled[np.isfinite(sampled)].max()) - 1e-9
        one = cells.select(np.arange(len(cells)) == k)
        assert not nb.below(one, target)[0], k
        refused += 1
    assert refused > 50
    # and a generous target is proven on every box, fast (no referee needed)
    assert nb.below(cells, float(np.max(nb.fast(cells))) + 1.0).all()


def test_many_multipliers_at_once_give_each_one_s_own_maximum_and_cover() -> None:
    """`node_maxima` and `targets_hold` run one branch and bound per multiplier in one pass
    (`verified.branch`): each result must be the one the single-problem `maximise` and
    `cover` return for that multiplier alone, bit for bit (bound, cells, depth, failed cell),
    with targets that hold and targets just below the maximum that must not."""
    from hkbproof.verified.intervals import cover, maximise

    net, cset, p, m = _paper5_claim3()
    rng = np.random.default_rng(2)
    mults = [tuple(float(v) for v in rng.normal(size=3) * (3.0, 3.0, 0.5)) for _ in range(5)]
    tols = [float(t) for t in rng.uniform(1e-3, 1e-1, 5)]
    for i in (0, 3):
        many = nc.node_maxima(net, i, cset, 0.5, p, m, mults, tols)
        targets = [r.upper + (0.3 if k % 2 else -0.05 * abs(r.upper) - 1e-3) for k, r in enumerate(many)]
        held = nc.targets_hold(net, i, cset, 0.5, p, m, mults, targets)
        region = nc._region(cset, i)
        for k, mu in enumerate(mults):
            nb = nc.node_bound(net, i, cset, 0.5, p, m, mu)
            alone = maximise(region, nb.upper_of, nb.centre, tol=tols[k], max_depth=9, max_cells=20_000)
            assert many[k] == alone
            assert held[k] == cover(region, lambda cells, nb=nb, goal=targets[k]: nb.below(cells, goal),
                                    max_depth=9, max_cells=40_000)
            assert held[k].ok == (k % 2 == 1)  # above the proven maximum: holds; below it: refused


def test_unrounded_keeps_the_formulas_but_not_the_widening() -> None:
    """The search's float intervals: the same formula as Rounded's within rounding, never wider
    than it, and the kind survives every operation (so a search never mixes the two)."""
    from hkbproof.verified.rounded import Unrounded

    rng = np.random.default_rng(8)
    lo = rng.uniform(-2, 1, 500)
    hi = lo + rng.uniform(0, 2, 500)

    def formula(x: Rounded) -> Rounded:
        return -0.7 * (0.3 + 1.9 * square(x)) * x - x * x + abs(x) - 2

    out, ref = formula(Unrounded.between(lo, hi)), formula(Rounded.between(lo, hi))
    assert type(out) is Unrounded and type(ref) is Rounded
    assert np.all(out.lo >= ref.lo) and np.all(out.hi <= ref.hi)
    assert (out.hi < ref.hi).all() and np.all(ref.hi - out.hi <= 1e-14 * (1 + np.abs(ref.hi)))
