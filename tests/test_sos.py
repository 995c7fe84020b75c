"""`sos`: the exact check of a sum-of-squares certificate accepts a true one and rejects
tampered ones (changed multiplier, level, Gram entry, target)."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np

from hkbproof.verified import sos


def _circle_problem(level: float) -> sos.SosProblem:
    """-(x^2 + y^2) + 2 > 0 on the circle x^2 + y^2 = level: true exactly when level < 2."""
    one, x2, y2 = sos.monomial(2), sos.monomial(2, 0, 0), sos.monomial(2, 1, 1)
    return sos.SosProblem(target={one: Fraction(2), x2: Fraction(-1), y2: Fraction(-1)}, free_basis=(one,),
                          free_weight={x2: Fraction(1), y2: Fraction(1), one: Fraction(-level)},
                          blocks=(sos.Block(basis=(one, sos.monomial(2, 0), sos.monomial(2, 1)),
                                            weight=sos.constant(2, 1)),))


def test_true_certificate_is_proven_and_tampered_ones_are_not() -> None:
    prob = _circle_problem(1.5)
    sol = sos.solve(prob)
    assert sol.margin > 0
    ok, detail = sos.check(prob, sol)
    assert ok, detail
    # the same certificate for another level, a changed multiplier, a changed Gram entry
    assert not sos.check(_circle_problem(1.9), sol)[0]
    assert not sos.check(prob, dataclasses.replace(sol, free=sol.free * 1.5))[0]
    g = sol.grams[0].copy()
    g[0, 0] -= 2 * sol.margin + 1.0
    assert not sos.check(prob, dataclasses.replace(sol, grams=(g,)))[0]


def test_false_claims_have_no_certificate() -> None:
    prob = _circle_problem(2.5)  # -(x^2 + y^2) + 2 = -0.5 on that circle
    sol = sos.solve(prob)
    assert sol.margin <= 0 or not sos.check(prob, sol)[0]


def test_a_residual_no_block_can_hold_is_rejected() -> None:
    prob = _circle_problem(1.5)
    sol = sos.solve(prob)
    target = dict(prob.target)
    target[sos.monomial(2, 0, 0, 0)] = Fraction(1, 10**6)  # x^3: outside the span of the basis {1, x, y}
    ok, detail = sos.check(dataclasses.replace(prob, target=target), sol)
    assert not ok and "no sum-of-squares block" in detail


def test_polynomial_helpers_are_exact() -> None:
    p = {sos.monomial(1, 0): Fraction(1, 3), sos.monomial(1): Fraction(1)}
    sq = sos.times(p, p)
    assert sq == {sos.monomial(1, 0, 0): Fraction(1, 9), sos.monomial(1, 0): Fraction(2, 3), sos.monomial(1): 1}
    assert sos.plus(sq, sq, scale=(1, -1)) == {m: 0 for m in sq}
    assert np.isclose(float(sum(sq.values())), 16 / 9)


def test_positivity_without_the_constant_monomial_is_not_strict() -> None:
    """x^2 + y^2 is a sum of squares over {x, y}, but zero at 0: no strict claim."""
    x2, y2 = sos.monomial(2, 0, 0), sos.monomial(2, 1, 1)
    prob = sos.SosProblem(target={x2: Fraction(1), y2: Fraction(1)}, free_basis=(), free_weight={},
                          blocks=(sos.Block(basis=(sos.monomial(2, 0), sos.monomial(2, 1)),
                                            weight=sos.constant(2, 1)),))
    sol = sos.solve(prob)
    ok, detail = sos.check(prob, sol)
    assert not ok and "monomial 1" in detail


def test_free_families_enter_the_identity_and_their_constraints_hold() -> None:
    """target = w1 e1 + w2 e2 + sigma with e the family (x^2, 1): the program picks w within
    `restrict`, the check uses them exactly, and a tampered w is rejected."""
    one, x, x2 = sos.monomial(1), sos.monomial(1, 0), sos.monomial(1, 0, 0)
    prob = sos.SosProblem(target={one: Fraction(2), x2: Fraction(1)}, free_basis=(), free_weight={},
                          blocks=(sos.Block(basis=(one, x), weight=sos.constant(1, 1)),),
                          extra=({x2: Fraction(1)}, {one: Fraction(1)}))
    # the most of x^2 + 2 that the family can take while 1 - w1 and 2 - w2 stay >= 1/4 in the Gram
    sol = sos.solve(prob, cost=[-1.0, -1.0], floor=0.25, restrict=lambda w: [w[0] <= 0.5])
    assert sol.status == "optimal" and sol.free[0] <= 0.5 + 1e-7
    assert sol.free[1] > 1.5  # the constant is taken as far as the floor allows
    ok, detail = sos.check(prob, sol)
    assert ok, detail
    assert not sos.check(prob, dataclasses.replace(sol, free=np.array([1.5, sol.free[1]])))[0]  # x^2 (1 - 1.5) < 0
