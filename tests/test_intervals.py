"""The interval arithmetic of the certifier (qftopt/certify/intervals.py) against an independent
one, mpmath's ``iv`` context (outward-rounded interval arithmetic at 113 bits, installed with
sympy), on seeded random intervals.

Every operation's result must contain mpmath's enclosure of the same operation on the same
intervals. Where each argument occurs once in the formula (``+ − × /``, ``x²``, ``e^x``,
``log10``, ``cos``, ``sin``, the rectangle's ``+ − ×``, ``|z|²``, ``z²``, ``e^z``), mpmath's
enclosure at 113 bits is the exact range widened by about 1e-34 relative, so this is the
claim "the true range lies inside" up to that width. Complex division and ``z^n`` (``n ≥ 3``)
repeat their arguments, so an interval evaluation overestimates their range: those are checked
on exact rational values at random points of the rectangles instead.

The endpoints mix moderate numbers, every scale from the subnormal range (below 2.2e-308) to
the largest floats, exact zeros, infinite ends, and points near multiples of π/2 (where
``cos`` and ``sin`` have extremes). The default run draws 10 000 cases per operation; ``-m
slow`` draws 100 000 with another seed.
"""

import contextlib
from fractions import Fraction

import numpy as np
import pytest
from mpmath import iv
from mpmath.libmp import from_float, mpf_le

from qftopt.certify import intervals as I

CASES = 10_000
SLOW_CASES = 100_000
PRECISION = 113


@contextlib.contextmanager
def _precision():
    """mpmath's ``iv`` context at :data:`PRECISION` bits (it has no ``workprec``)."""
    old = iv.prec
    iv.prec = PRECISION
    try:
        yield
    finally:
        iv.prec = old


def _endpoints(rng, n):
    """Signed floats from every range the certifier may meet."""
    kind = rng.integers(0, 6, n)
    mag = np.select(
        [kind == 0, kind == 1, kind == 2, kind == 3, kind == 4],
        [rng.uniform(0.0, 10.0, n),                                        # moderate
         10.0 ** rng.uniform(-323.3, 308.25, n),                           # every scale
         rng.uniform(0.0, 2.3e-308, n),                                    # subnormal (and the smallest normals)
         10.0 ** rng.uniform(290.0, 308.25, n),                            # huge
         rng.integers(0, 5, n) * (np.pi / 2) * (1 + rng.normal(0, 1e-12, n))],  # near multiples of π/2
        default=0.0)                                                       # exact zero
    return np.where(rng.random(n) < 0.5, -mag, mag)


def random_intervals(rng, n, positive=False):
    """``n`` intervals ``[lo, hi]``: a fifth degenerate, a fifth narrow, a few with infinite ends."""
    a, b = _endpoints(rng, n), _endpoints(rng, n)
    if positive:
        a, b = np.abs(a), np.abs(b)
    shape = rng.random(n)
    b = np.where(shape < 0.2, a, np.where(shape < 0.4, a * (1 + rng.uniform(0, 1e-6, n)), b))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    ends = rng.random(n)
    if not positive:
        lo = np.where(ends < 0.02, -np.inf, lo)
    hi = np.where((ends > 0.98) & ~positive, np.inf, hi)
    return lo, hi


def _iv(lo, hi):
    return iv.mpf([float(lo), float(hi)])


def _contains(ours_lo, ours_hi, ref) -> bool:
    """``[ours_lo, ours_hi] ⊇ ref`` (an mpmath interval), compared exactly."""
    r_lo, r_hi = ref._mpi_
    return mpf_le(from_float(float(ours_lo)), r_lo) and mpf_le(r_hi, from_float(float(ours_hi)))


def _failures(ours, refs) -> list:
    bad = [i for i, ref in enumerate(refs) if not _contains(ours.lo[i], ours.hi[i], ref)]
    return [(i, ours.lo[i], ours.hi[i], str(refs[i])) for i in bad[:5]]


UNARY = {
    "neg": (lambda x: -x, lambda x: -x, False),
    "reciprocal": (I.reciprocal, lambda x: 1 / x, False),
    "sqr": (I.sqr, lambda x: x ** 2, False),
    "exp": (I.exp, iv.exp, False),
    "log10": (I.log10, iv.log10, True),
    "cos": (I.cos, iv.cos, False),
    "sin": (I.sin, iv.sin, False),
}

BINARY = {
    "add": (lambda x, y: x + y, lambda x, y: x + y),
    "sub": (lambda x, y: x - y, lambda x, y: x - y),
    "mul": (lambda x, y: x * y, lambda x, y: x * y),
    "div": (lambda x, y: x / y, lambda x, y: x / y),
}


def _unary(name, seed, n):
    ours_op, ref_op, positive = UNARY[name]
    rng = np.random.default_rng(seed)
    lo, hi = random_intervals(rng, n, positive=positive)
    with np.errstate(all="ignore"):
        ours = ours_op(I.Interval(lo, hi))
    ours = I.Interval(np.broadcast_to(ours.lo, lo.shape), np.broadcast_to(ours.hi, lo.shape))
    with _precision():
        refs = [ref_op(_iv(a, b)) for a, b in zip(lo, hi)]
    return _failures(ours, refs)


def _binary(name, seed, n):
    ours_op, ref_op = BINARY[name]
    rng = np.random.default_rng(seed)
    xl, xh = random_intervals(rng, n)
    yl, yh = random_intervals(rng, n)
    with np.errstate(all="ignore"):
        ours = ours_op(I.Interval(xl, xh), I.Interval(yl, yh))
    with _precision():
        refs = [ref_op(_iv(a, b), _iv(c, d)) for a, b, c, d in zip(xl, xh, yl, yh)]
    return _failures(ours, refs)


@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_operations_contain_mpmath_enclosures(name):
    assert _unary(name, 1, CASES) == []


@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_operations_contain_mpmath_enclosures(name):
    assert _binary(name, 2, CASES) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(UNARY))
def test_unary_operations_on_many_more_cases(name):
    assert _unary(name, 11, SLOW_CASES) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BINARY))
def test_binary_operations_on_many_more_cases(name):
    assert _binary(name, 12, SLOW_CASES) == []


def random_rectangles(rng, n):
    """Finite complex rectangles (the certifier's complex values are finite where they are used)."""
    parts = []
    for _ in range(2):
        lo, hi = random_intervals(rng, n)
        lo = np.where(np.isinf(lo), np.minimum(hi, 0.0) - 1.0, lo)
        hi = np.where(np.isinf(hi), np.maximum(lo, 0.0) + 1.0, hi)
        parts.append(I.Interval(lo, hi))
    return I.Complex(*parts)


def _ivc(z, i):
    return iv.mpc(_iv(z.re.lo[i], z.re.hi[i]), _iv(z.im.lo[i], z.im.hi[i]))


def _complex_failures(ours, refs) -> list:
    bad = [i for i, r in enumerate(refs)
           if not (_contains(ours.re.lo[i], ours.re.hi[i], r.real) and _contains(ours.im.lo[i], ours.im.hi[i], r.imag))]
    return [(i, str(refs[i])) for i in bad[:5]]


COMPLEX = {
    "add": (lambda z, w: z + w, lambda z, w: z + w),
    "sub": (lambda z, w: z - w, lambda z, w: z - w),
    "mul": (lambda z, w: z * w, lambda z, w: z * w),
    "scale": (lambda z, w: z.scale(w.re), lambda z, w: z * w.real),
    "square": (lambda z, w: z.square(), lambda z, w: iv.mpc(z.real ** 2 - z.imag ** 2, 2 * z.real * z.imag)),
    "cexp": (lambda z, w: I.cexp(z), lambda z, w: iv.exp(z)),
}


def _complex(name, seed, n):
    ours_op, ref_op = COMPLEX[name]
    rng = np.random.default_rng(seed)
    z, w = random_rectangles(rng, n), random_rectangles(rng, n)
    with np.errstate(all="ignore"):
        ours = ours_op(z, w)
    with _precision():
        refs = [ref_op(_ivc(z, i), _ivc(w, i)) for i in range(n)]
    return _complex_failures(ours, refs)


@pytest.mark.parametrize("name", sorted(COMPLEX))
def test_complex_operations_contain_mpmath_enclosures(name):
    assert _complex(name, 3, CASES) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COMPLEX))
def test_complex_operations_on_many_more_cases(name):
    assert _complex(name, 13, SLOW_CASES) == []


def test_abs2_contains_mpmath_enclosures():
    rng = np.random.default_rng(4)
    z = random_rectangles(rng, CASES)
    with np.errstate(all="ignore"):
        ours = z.abs2()
    with _precision():
        refs = [abs(_ivc(z, i)) ** 2 for i in range(CASES)]
    assert _failures(ours, refs) == []


def _points(rng, z, n_points):
    t = rng.random((2, n_points, len(z.re.lo)))
    return z.re.lo + t[0] * (z.re.hi - z.re.lo), z.im.lo + t[1] * (z.im.hi - z.im.lo)


@pytest.mark.parametrize("name", ["div", "cube", "fifth"])
def test_repeated_argument_operations_contain_exact_values_at_points(name):
    """Division and ``z^n``: the exact value (rational arithmetic on the floats, ``fractions``)
    at two points of each rectangle lies inside. mpmath's own complex power goes through the
    polar form and loses a real part much smaller than the modulus, so it is no reference here."""
    rng = np.random.default_rng(5)
    n = CASES // 2
    z = random_rectangles(rng, n)
    w = random_rectangles(rng, n)
    with np.errstate(all="ignore"):
        ours = {"div": lambda: z / w, "cube": lambda: I.cpow(z, 3), "fifth": lambda: I.cpow(z, 5)}[name]()
    zr, zi = _points(rng, z, 2)
    wr, wi = _points(rng, w, 2)
    bad = []
    for p in range(2):
        for i in range(n):
            a, b = Fraction(float(zr[p, i])), Fraction(float(zi[p, i]))
            if name == "div":
                c, d = Fraction(float(wr[p, i])), Fraction(float(wi[p, i]))
                den = c * c + d * d
                if den == 0:
                    continue
                re, im = (a * c + b * d) / den, (b * c - a * d) / den
            else:
                re, im = a, b
                for _ in range(2 if name == "cube" else 4):
                    re, im = re * a - im * b, re * b + im * a
            if not (ours.re.lo[i] <= re <= ours.re.hi[i] and ours.im.lo[i] <= im <= ours.im.hi[i]):
                bad.append((i, float(re), float(im)))
    assert bad[:5] == []


def test_the_rounding_helpers_step_one_float_outward():
    x = np.array([1.0, 0.0, 5e-324, -1e308])
    assert np.all(I.down(x) < x) and np.all(I.up(x) > x)
    assert I.up(0.0) == 5e-324 and I.down(0.0) == -5e-324  # the smallest subnormal, IEEE 754
