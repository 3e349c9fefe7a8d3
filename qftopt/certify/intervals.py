"""Vectorized interval arithmetic with outward rounding: real and rectangular complex intervals.

A :class:`Interval` holds two numpy arrays (or scalars) ``lo ≤ hi`` that broadcast together, so
one operation encloses the result for many boxes at once. Every basic operation rounds its
endpoints outward by one unit in the last place (``np.nextafter``): IEEE 754 rounds ``+ - * /``
correctly (subnormal results included), so the true result lies inside. ``exp``, ``log10``, ``cos`` and ``sin``
are not correctly rounded by numpy; their endpoints are widened by :data:`TRANSCENDENTAL_ULPS`
units in the last place (glibc's and numpy's double functions are accurate to a few units).
A result that is not a number (``0·∞``, ``∞ − ∞``) becomes the whole line on that side.

``tests/test_intervals.py`` checks every operation against mpmath's independent interval
arithmetic (``mpmath.iv``) on seeded random intervals, the subnormal and the largest floats
included.

A :class:`Complex` interval is a rectangle ``re + j·im`` of two real intervals; ``|z|²`` is
``re² + im²`` with exact squares of intervals (:func:`sqr`), never ``z·conj(z)``.
"""

from __future__ import annotations

import numpy as np

TRANSCENDENTAL_ULPS = 4
"""Widening of the endpoints of ``exp``, ``log10``, ``cos`` and ``sin``, units in the last place."""

_LN10 = np.log(10.0)


def down(x):
    """The next float below ``x`` (outward rounding of a lower end)."""
    return np.nextafter(x, -np.inf)


def up(x):
    """The next float above ``x`` (outward rounding of an upper end)."""
    return np.nextafter(x, np.inf)


def _lo(x):
    return np.where(np.isnan(x), -np.inf, x)


def _hi(x):
    return np.where(np.isnan(x), np.inf, x)


class Interval:
    """Real intervals ``[lo, hi]``, elementwise over numpy arrays.

    Parameters
    ----------
    lo, hi : array_like
        Lower and upper ends (broadcast together).
    """

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None):
        self.lo = lo
        self.hi = lo if hi is None else hi

    @classmethod
    def point(cls, x) -> "Interval":
        """The degenerate interval ``[x, x]`` (exact when ``x`` is a float)."""
        return cls(x, x)

    def __add__(self, other):
        other = _lift(other)
        return Interval(down(self.lo + other.lo), up(self.hi + other.hi))

    __radd__ = __add__

    def __sub__(self, other):
        other = _lift(other)
        return Interval(down(self.lo - other.hi), up(self.hi - other.lo))

    def __rsub__(self, other):
        return _lift(other) - self

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __mul__(self, other):
        other = _lift(other)
        p1, p2 = self.lo * other.lo, self.lo * other.hi
        p3, p4 = self.hi * other.lo, self.hi * other.hi
        lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
        hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
        return Interval(down(_lo(lo)), up(_hi(hi)))

    __rmul__ = __mul__

    def __truediv__(self, other):
        return self * reciprocal(_lift(other))

    def __rtruediv__(self, other):
        return _lift(other) * reciprocal(self)

    @property
    def mid(self):
        """Midpoints (not rounded: any point inside will do)."""
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def mag(self):
        """``max |x|`` over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def contains_zero(self):
        """Whether ``0`` lies in the interval (``True`` for a not-a-number end)."""
        return ~((self.lo > 0) | (self.hi < 0))

    def intersect(self, other: "Interval") -> "Interval":
        """The intersection with another enclosure of the same quantity."""
        return Interval(np.maximum(self.lo, other.lo), np.minimum(self.hi, other.hi))


def _lift(x) -> Interval:
    return x if isinstance(x, Interval) else Interval(x, x)


def reciprocal(a: Interval) -> Interval:
    """``1/a``; the whole line where ``a`` contains 0."""
    bad = a.contains_zero()
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lo = down(1.0 / a.hi)
        hi = up(1.0 / a.lo)
    return Interval(np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi))


def sqr(a: Interval) -> Interval:
    """``a²`` (tighter than ``a·a``: never below 0)."""
    l2, h2 = a.lo * a.lo, a.hi * a.hi
    lo = np.where(a.lo >= 0, l2, np.where(a.hi <= 0, h2, 0.0))
    hi = np.maximum(l2, h2)
    return Interval(np.maximum(down(lo), 0.0), up(_hi(hi)))


def _widen(r):
    w = np.where(np.isinf(r), 0.0, TRANSCENDENTAL_ULPS * np.abs(np.spacing(r)))  # ∞ has no spacing
    return down(r - w), up(r + w)


def exp(a: Interval) -> Interval:
    """``e^a``."""
    with np.errstate(over="ignore"):
        lo, _ = _widen(np.exp(a.lo))
        _, hi = _widen(np.exp(a.hi))
    return Interval(np.maximum(lo, 0.0), hi)


def log10(a: Interval) -> Interval:
    """``log10(a)``; ``-∞`` at the lower end where ``a`` reaches 0 or below."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, _ = _widen(np.log10(np.maximum(a.lo, 0.0)))
        _, hi = _widen(np.log10(np.maximum(a.hi, 0.0)))
    return Interval(_lo(lo), _hi(hi))


_TWO_PI = 2 * np.pi
_TRIG_SLACK = 1e-12


def _contains_multiple(a: Interval, offset: float) -> np.ndarray:
    """Whether ``[lo, hi]`` may contain ``offset + 2πk`` for a whole ``k`` (slack: errs to yes)."""
    k = np.ceil((a.lo - offset) / _TWO_PI - _TRIG_SLACK)
    return offset + k * _TWO_PI <= a.hi + _TRIG_SLACK * (1 + np.abs(a.hi))


def cos(a: Interval) -> Interval:
    """``cos(a)``, with the extremes ±1 where the interval reaches them."""
    c1, c2 = np.cos(a.lo), np.cos(a.hi)
    lo, _ = _widen(np.minimum(c1, c2))
    _, hi = _widen(np.maximum(c1, c2))
    wide = (a.hi - a.lo) >= _TWO_PI
    hi = np.where(wide | _contains_multiple(a, 0.0), 1.0, np.minimum(hi, 1.0))
    lo = np.where(wide | _contains_multiple(a, np.pi), -1.0, np.maximum(lo, -1.0))
    return Interval(lo - 1e-15, hi + 1e-15)


def sin(a: Interval) -> Interval:
    """``sin(a)``, with the extremes ±1 where the interval may reach ``π/2 + 2πk`` or ``−π/2 + 2πk``
    (as :func:`cos` does for its extremes)."""
    s1, s2 = np.sin(a.lo), np.sin(a.hi)
    lo, _ = _widen(np.minimum(s1, s2))
    _, hi = _widen(np.maximum(s1, s2))
    wide = (a.hi - a.lo) >= _TWO_PI
    hi = np.where(wide | _contains_multiple(a, np.pi / 2), 1.0, np.minimum(hi, 1.0))
    lo = np.where(wide | _contains_multiple(a, -np.pi / 2), -1.0, np.maximum(lo, -1.0))
    return Interval(lo - 1e-15, hi + 1e-15)


class Complex:
    """Rectangular complex intervals ``re + j·im``.

    Parameters
    ----------
    re, im : Interval
    """

    __slots__ = ("re", "im")

    def __init__(self, re: Interval, im: Interval):
        self.re = re
        self.im = im

    @classmethod
    def point(cls, x: float) -> "Complex":
        """A real constant."""
        return cls(Interval.point(np.float64(x)), Interval.point(np.float64(0.0)))

    def __add__(self, other):
        return Complex(self.re + other.re, self.im + other.im)

    def __sub__(self, other):
        return Complex(self.re - other.re, self.im - other.im)

    def __neg__(self):
        return Complex(-self.re, -self.im)

    def __mul__(self, other):
        a, b, c, d = self.re, self.im, other.re, other.im
        return Complex(a * c - b * d, a * d + b * c)

    def __truediv__(self, other):
        a, b, c, d = self.re, self.im, other.re, other.im
        den = sqr(c) + sqr(d)
        return Complex((a * c + b * d) / den, (b * c - a * d) / den)

    def scale(self, x: Interval) -> "Complex":
        """Multiplied by a real interval."""
        return Complex(self.re * x, self.im * x)

    def square(self) -> "Complex":
        """``z²`` with exact squares of the parts."""
        return Complex(sqr(self.re) - sqr(self.im), (self.re * self.im) * 2.0)

    def abs2(self) -> Interval:
        """``|z|²``."""
        return sqr(self.re) + sqr(self.im)

    def excludes_zero(self) -> np.ndarray:
        """Whether ``0`` is outside the rectangle."""
        return ~(self.re.contains_zero() & self.im.contains_zero())


def cexp(z: Complex) -> Complex:
    """``e^z = e^re·(cos im + j·sin im)``."""
    r = exp(z.re)
    return Complex(r * cos(z.im), r * sin(z.im))


def cpow(z: Complex, n: int) -> Complex:
    """``z**n`` for a whole ``n ≥ 1`` by repeated squaring."""
    result = None
    base = z
    while n:
        if n & 1:
            result = base if result is None else result * base
        n >>= 1
        if n:
            base = base.square()
    return result


DB_PER_LN = Interval(down(10.0 / _LN10), up(10.0 / _LN10))
"""``10/ln 10``: the derivative of ``10·log10 x`` is ``DB_PER_LN/x`` (an enclosure of the constant)."""
