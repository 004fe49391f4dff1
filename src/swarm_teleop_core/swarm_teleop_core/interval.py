"""Interval arithmetic with outward rounding, vectorised over numpy arrays.

An ``Interval`` holds arrays ``lo <= hi``; every operation rounds its result outward by one
ulp (``numpy.nextafter``) after the round-to-nearest float operation, so the true value of any
expression over the boxes is enclosed (IEEE 754 operations are correctly rounded: the exact
result lies within one ulp of the computed one). ``cos`` and ``sin`` use numpy's, which are
not correctly rounded; their endpoints are widened by ``TRIG_SLACK`` (far above libm's error
of a few ulps) and the extrema inside the interval are added. Used by ``safe_set`` to prove the
certificate's conditions over boxes of configurations (branch-and-bound).

Python floats and numpy scalars combine with an ``Interval`` on either side
(``__array_ufunc__ = None`` makes numpy defer to the reflected operators), so code written
with plain arithmetic operators (e.g. ``law._mismatch_gain``) evaluates in interval
arithmetic when handed an ``Interval``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TRIG_SLACK = 4e-16  # absolute widening of cos/sin endpoints (|error| of libm is < 1 ulp)


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


class Interval:
    """[lo, hi] elementwise (arrays broadcast like numpy's)."""

    __array_ufunc__ = None  # numpy scalars and arrays defer to our reflected operators

    def __init__(self, lo: Any, hi: Any | None = None) -> None:
        lo_a = np.asarray(lo, dtype=float)
        hi_a = lo_a if hi is None else np.asarray(hi, dtype=float)
        if np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)):
            raise ValueError('an interval bound is NaN')
        if np.any(lo_a > hi_a):
            raise ValueError('an interval has lo > hi')
        self.lo, self.hi = np.broadcast_arrays(lo_a, hi_a)

    # construction and inspection -------------------------------------------------------
    @staticmethod
    def of(value: Any) -> 'Interval':
        """``value`` as an interval (floats become degenerate intervals)."""
        return value if isinstance(value, Interval) else Interval(value)

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    @property
    def width(self) -> np.ndarray:
        return self.hi - self.lo

    def __getitem__(self, key: Any) -> 'Interval':
        return Interval(self.lo[key], self.hi[key])

    def __repr__(self) -> str:
        return f'Interval({self.lo!r}, {self.hi!r})'

    # arithmetic -------------------------------------------------------------------------
    def __neg__(self) -> 'Interval':
        return Interval(-self.hi, -self.lo)

    def __add__(self, other: Any) -> 'Interval':
        o = Interval.of(other)
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: Any) -> 'Interval':
        o = Interval.of(other)
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other: Any) -> 'Interval':
        return Interval.of(other) - self

    def __mul__(self, other: Any) -> 'Interval':
        o = Interval.of(other)
        products = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi,
                                                self.hi * o.lo, self.hi * o.hi))
        return Interval(_down(products.min(axis=0)), _up(products.max(axis=0)))

    __rmul__ = __mul__

    def reciprocal(self) -> 'Interval':
        """1 / self; the interval must not contain 0."""
        if np.any((self.lo <= 0.0) & (self.hi >= 0.0)):
            raise ZeroDivisionError('interval division by an interval containing 0')
        return Interval(_down(1.0 / self.hi), _up(1.0 / self.lo))

    def __truediv__(self, other: Any) -> 'Interval':
        o = Interval.of(other)
        if np.any((o.lo <= 0.0) & (o.hi >= 0.0)):
            raise ZeroDivisionError('interval division by an interval containing 0')
        quotients = np.stack(np.broadcast_arrays(self.lo / o.lo, self.lo / o.hi,
                                                 self.hi / o.lo, self.hi / o.hi))
        return Interval(_down(quotients.min(axis=0)), _up(quotients.max(axis=0)))

    def __rtruediv__(self, other: Any) -> 'Interval':
        return Interval.of(other) / self

    def __pow__(self, exponent: Any) -> 'Interval':
        if not (isinstance(exponent, (int, np.integer)) and exponent >= 0):
            raise TypeError('Interval ** supports non-negative integer exponents only')
        k = int(exponent)
        if k == 0:
            return Interval(np.ones_like(self.lo))
        if k == 1:
            return Interval(self.lo, self.hi)
        if k == 2:
            return self.square()
        half = self ** (k // 2)
        out = half.square()
        return out * self if k % 2 else out

    def square(self) -> 'Interval':
        """x^2 (tighter than x * x: the two factors are the same number)."""
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where((self.lo <= 0.0) & (self.hi >= 0.0), 0.0, np.minimum(a, b))
        return Interval(np.maximum(_down(lo), 0.0), _up(np.maximum(a, b)))

    def sqrt(self) -> 'Interval':
        """sqrt over the non-negative part (the interval must have hi >= 0)."""
        if np.any(self.hi < 0.0):
            raise ValueError('sqrt of a negative interval')
        return Interval(np.maximum(_down(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                        _up(np.sqrt(self.hi)))

    def cos(self) -> 'Interval':
        """cos with the maxima (2k pi) and minima ((2k+1) pi) inside the interval added."""
        c_lo, c_hi = np.cos(self.lo), np.cos(self.hi)
        lo = np.minimum(c_lo, c_hi) - TRIG_SLACK
        hi = np.maximum(c_lo, c_hi) + TRIG_SLACK
        # k pi inside [lo, hi] for some k: conservative (a nearby multiple counts as inside)
        k_first = np.ceil(self.lo / math.pi - 1e-9)
        k_last = np.floor(self.hi / math.pi + 1e-9)
        wide = self.width >= 2.0 * math.pi
        several = k_last - k_first >= 1
        one = k_last == k_first
        has_even = wide | several | (one & (np.mod(k_first, 2) == 0))
        has_odd = wide | several | (one & (np.mod(k_first, 2) == 1))
        hi = np.where(has_even, 1.0, np.minimum(hi, 1.0))
        lo = np.where(has_odd, -1.0, np.maximum(lo, -1.0))
        return Interval(lo, hi)

    def sin(self) -> 'Interval':
        """sin(x) = cos(x - pi/2) (pi/2's rounding is covered: cos is enclosed on a widened
        argument)."""
        shifted = self - math.pi / 2.0
        return Interval(shifted.lo - 1e-15, shifted.hi + 1e-15).cos()

    # comparisons (proven for every point of every box) -----------------------------------
    def certainly_le(self, other: Any) -> np.ndarray:
        """Elementwise: every value of self <= every value of other."""
        return self.hi <= Interval.of(other).lo

    def certainly_positive(self) -> np.ndarray:
        return self.lo > 0.0


def interval_sum(terms: list[Interval]) -> Interval:
    """The sum of a list of intervals (outward rounded at every step)."""
    out = terms[0]
    for term in terms[1:]:
        out = out + term
    return out


def hull(values: Any) -> Interval:
    """The degenerate interval of a float (or array): for exact inputs."""
    return Interval(values)
