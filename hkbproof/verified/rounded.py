"""Outward-rounded interval arithmetic on numpy arrays: a whole cover's cells in one pass.

`verified.intervals` decides cell by cell in arb, which is exact but costs a Python loop per
cell.  `Rounded` holds arrays lo <= hi and evaluates the same formulas (written with +, -, *,
a square and abs, as `bounds.node.own_rate`) on every cell at once.  It is rigorous because:

* numpy's +, - and * on float64 are IEEE operations rounded to nearest, so the float result
  lies within half an ulp of the exact one (also for subnormal results, whose spacing is
  2^-1074); `np.nextafter` one step towards -inf (lower ends) or +inf (upper ends) therefore
  encloses the exact end point.  On large arrays, where `np.nextafter` is slow, the end x
  moves by d = |x| 2^-52 + 2^-1074 instead (computed to nearest: d is at least the spacing
  of the floats at x, since |x| 2^-52 is, and rounding to nearest is monotone, so x - d
  rounds to at most the float below x, and x + d to at least the one above); an infinite
  end is treated as `np.nextafter` treats it.  Negation and taking a minimum or maximum are
  exact;
* the range of a product of intervals is spanned by the four end-point products, and a
  square's by the squares of its ends (and 0 when it contains 0);
* a NaN (inf - inf, 0 * inf) stays NaN through every later operation (numpy's minimum and
  maximum propagate it) and no comparison holds for it, so it proves nothing; an overflow to
  inf is still an upper end (rounding towards -inf from inf gives the largest float, below
  the exact value).

Evaluate inside `np.errstate(all="ignore")` (`quietly`): overflow and NaN are part of the
arithmetic here, not errors.

Constants enter exactly: floats as they are, arb balls through their end points rounded
outward (`of_arb`).  A comparison is True only for the whole interval (`certainly_below`).
What the fast path cannot decide, the caller re-decides in arb (the referee): a check that
fails here is not a counterexample."""

from __future__ import annotations

from typing import Any

import numpy as np
from flint import arb

_NEG, _POS = -np.inf, np.inf


_EPS, _TINY, _MAX = 2.0**-52, 2.0**-1074, float(np.finfo(float).max)
_WIDEN_FROM = 1024  # elements: from here on the widening below is faster than np.nextafter (5x at 16k)


def _widening(x: np.ndarray) -> np.ndarray:
    """|x| 2^-52 + 2^-1074: at least the spacing of the floats at every finite x."""
    d = np.abs(x)
    d *= _EPS
    d += _TINY
    return d


def _down(x: np.ndarray) -> np.ndarray:
    """A float at most the float below x (x itself for -inf and NaN)."""
    if np.size(x) < _WIDEN_FROM:
        return np.nextafter(x, _NEG)
    out = x - _widening(x)
    out[x == _POS] = _MAX  # inf - inf: the float below +inf
    return out


def _up(x: np.ndarray) -> np.ndarray:
    """A float at least the float above x (x itself for +inf and NaN)."""
    if np.size(x) < _WIDEN_FROM:
        return np.nextafter(x, _POS)
    out = x + _widening(x)
    out[x == _NEG] = -_MAX
    return out


def quietly() -> np.errstate:
    """The floating-point state for evaluating `Rounded` formulas (no warnings: see the module docstring)."""
    return np.errstate(all="ignore")


class Rounded:
    """The intervals [lo, hi] (arrays of one shape, or scalars), every operation rounded outward
    (a plain class with slots: a formula makes hundreds of them per cover)."""

    __slots__ = ("hi", "lo")

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = lo, hi

    def __repr__(self) -> str:
        return f"Rounded(lo={self.lo!r}, hi={self.hi!r})"

    @classmethod
    def of(cls, value: Any) -> Rounded:
        """A float, int, array (exact, a point: lo is hi), arb ball (outward) or Rounded as a Rounded.
        Constants of a formula enter through here, never as bare floats, so that no product of two
        constants is rounded to nearest unnoticed."""
        if isinstance(value, Rounded):
            return value
        if isinstance(value, arb):
            return of_arb(value)
        v = np.asarray(value, dtype=float)
        return cls(v, v)  # a point: lo is hi

    @classmethod
    def between(cls, lo: Any, hi: Any) -> Rounded:
        """The intervals [lo, hi] of float arrays (exact end points)."""
        return cls(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))

    def _out(self, lo: np.ndarray, hi: np.ndarray) -> Rounded:
        """[lo, hi] computed to nearest, widened by one step outward."""
        return Rounded(_down(lo), _up(hi))

    def __add__(self, other: Any) -> Rounded:
        if isinstance(other, (int, float)):
            return self._out(self.lo + other, self.hi + other)
        o = Rounded.of(other)
        return self._out(self.lo + o.lo, self.hi + o.hi)

    __radd__ = __add__

    def __neg__(self) -> Rounded:
        return type(self)(-self.hi, -self.lo)

    def __sub__(self, other: Any) -> Rounded:
        return self + (-Rounded.of(other))

    def __rsub__(self, other: Any) -> Rounded:
        return Rounded.of(other) + (-self)

    def __mul__(self, other: Any) -> Rounded:
        if other is self:
            return square(self)
        if isinstance(other, (int, float)):  # an exact constant: two products (a NaN from 0 * inf stays NaN)
            a, b = self.lo * other, self.hi * other
            return self._out(np.minimum(a, b), np.maximum(a, b))
        o = Rounded.of(other)
        if o.lo is o.hi or self.lo is self.hi:  # a point: two products
            point, x = (o, self) if o.lo is o.hi else (self, o)
            a, b = x.lo * point.lo, x.hi * point.lo
            return self._out(np.minimum(a, b), np.maximum(a, b))
        a, b, c, d = self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi
        lo = np.minimum(np.minimum(a, b), np.minimum(c, d))
        hi = np.maximum(np.maximum(a, b), np.maximum(c, d))
        return self._out(lo, hi)

    __rmul__ = __mul__

    def __abs__(self) -> Rounded:
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(np.abs(self.lo), np.abs(self.hi)))
        return type(self)(lo, np.maximum(np.abs(self.lo), np.abs(self.hi)))

    def midpoint(self) -> np.ndarray:
        """A float inside each interval (the rounded midpoint lies between the end points)."""
        m = 0.5 * self.lo + 0.5 * self.hi
        return np.clip(np.where(np.isfinite(m), m, 0.0), self.lo, self.hi)


def square(x: Rounded) -> Rounded:
    """{t^2 : t in x}: never below 0 (x * x of the end points would reach below when x holds 0)."""
    a, b = np.abs(x.lo), np.abs(x.hi)
    lo = np.where((x.lo <= 0) & (x.hi >= 0), 0.0, np.minimum(a, b) ** 2)
    out = x._out(lo, np.maximum(a, b) ** 2)
    return type(x)(np.maximum(out.lo, 0.0), out.hi)


class Unrounded(Rounded):
    """The same interval formulas with every operation rounded to nearest and not widened: ranges
    for a search (e.g. the worst neighbour input of the node-wise sets) at half the cost.  Never a
    proof; what a search finds with it is re-proven in `Rounded` or arb."""

    __slots__ = ()

    def _out(self, lo: np.ndarray, hi: np.ndarray) -> Rounded:
        return Unrounded(lo, hi)


def of_arb(x: arb) -> Rounded:
    """The arb ball x as a float interval that contains it (end points rounded outward); an exact
    float as a point (lo is hi: products by it take the two-product path)."""
    lo, hi = x.lower(), x.upper()
    flo, fhi = float(lo), float(hi)
    if not bool(arb(flo) <= lo):
        flo = float(np.nextafter(flo, -np.inf))
    if not bool(arb(fhi) >= hi):
        fhi = float(np.nextafter(fhi, np.inf))
    point = np.asarray(flo)
    return Rounded(point, point) if flo == fhi else Rounded(point, np.asarray(fhi))


def certainly_below(x: Rounded, bound: Any) -> np.ndarray:
    """True where every point of x is < every point of bound."""
    return np.asarray(x.hi < Rounded.of(bound).lo)


def certainly_above(x: Rounded, bound: Any) -> np.ndarray:
    """True where every point of x is > every point of bound."""
    return np.asarray(x.lo > Rounded.of(bound).hi)
