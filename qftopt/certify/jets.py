"""Interval jets: an enclosure of a value and of its gradient over a box, as an expression backend.

A :class:`Jet` is a complex interval ``v`` (the value over every point of a box) and complex
intervals ``g[i]`` enclosing ``∂v/∂x_i`` over the same box (``None`` for a zero gradient).
:class:`JetOps` plugs into :func:`qftopt.expressions.expr.evaluate`, so the spec's own
expression trees are evaluated with the chain rule in interval arithmetic (forward mode). A
gradient enclosure gives the mean-value form ``f(X) ⊆ f(c) + Σ ∂f/∂x_i(X)·(X_i − c_i)``,
whose overestimation shrinks with the square of the box width (the plain interval value's
only with the width); the certifier intersects both.

Boxes are evaluated in batches: every interval end is an array of shape ``(n,)``, and a
gradient of shape ``(d, n)`` for ``d`` box coordinates.
"""

from __future__ import annotations

import numpy as np

from qftopt.expressions.expr import Ops
from qftopt.certify.intervals import Complex, Interval, cexp, cpow


class Jet:
    """A value enclosure with its gradient enclosure.

    Parameters
    ----------
    v : Complex
        The value over the box, shape ``(n,)``.
    g : Complex or None
        The gradient over the box, shape ``(d, n)``; ``None`` where it is zero.
    """

    __slots__ = ("v", "g")

    def __init__(self, v: Complex, g: Complex | None = None):
        self.v = v
        self.g = g


def _gadd(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return a + b


def _gmul(g, v: Complex):
    return None if g is None else g * v


class JetOps(Ops):
    """The expression backend on :class:`Jet` values (complex intervals with gradients)."""

    def const(self, value: float) -> Jet:
        return Jet(Complex.point(value))

    def add(self, a: Jet, b: Jet) -> Jet:
        return Jet(a.v + b.v, _gadd(a.g, b.g))

    def sub(self, a: Jet, b: Jet) -> Jet:
        return Jet(a.v - b.v, _gadd(a.g, None if b.g is None else -b.g))

    def mul(self, a: Jet, b: Jet) -> Jet:
        return Jet(a.v * b.v, _gadd(_gmul(a.g, b.v), _gmul(b.g, a.v)))

    def div(self, a: Jet, b: Jet) -> Jet:
        q = a.v / b.v
        if a.g is None and b.g is None:
            return Jet(q)
        num = _gadd(a.g, None if b.g is None else -(b.g * q))
        return Jet(q, num / b.v)

    def neg(self, a: Jet) -> Jet:
        return Jet(-a.v, None if a.g is None else -a.g)

    def power(self, a: Jet, n: int) -> Jet:
        if n == 0:
            return self.const(1.0)
        if n < 0:
            return self.div(self.const(1.0), self.power(a, -n))
        v = cpow(a.v, n)
        if a.g is None:
            return Jet(v)
        dv = Complex.point(1.0) if n == 1 else cpow(a.v, n - 1).scale(Interval.point(float(n)))
        return Jet(v, a.g * dv)

    def exp(self, a: Jet) -> Jet:
        v = cexp(a.v)
        return Jet(v, _gmul(a.g, v))


JETS = JetOps()


def real_leaf(lo: np.ndarray, hi: np.ndarray, index: int | None, d: int) -> Jet:
    """A real box coordinate ``[lo, hi]`` as a jet (gradient the unit vector ``index``; none
    when ``index`` is ``None``, e.g. at a point)."""
    v = Complex(Interval(lo, hi), Interval.point(np.zeros_like(lo)))
    if index is None or d == 0:
        return Jet(v)
    return Jet(v, Complex(Interval.point(_unit(index, d, lo.shape)), Interval.point(np.zeros((d,) + lo.shape))))


def jw_leaf(lo: np.ndarray, hi: np.ndarray, index: int | None, d: int) -> Jet:
    """``s = jω`` for ``ω ∈ [lo, hi]`` as a jet (``∂s/∂ω = j`` at coordinate ``index``)."""
    v = Complex(Interval.point(np.zeros_like(lo)), Interval(lo, hi))
    if index is None or d == 0:
        return Jet(v)
    return Jet(v, Complex(Interval.point(np.zeros((d,) + lo.shape)), Interval.point(_unit(index, d, lo.shape))))


def _unit(index: int, d: int, shape: tuple) -> np.ndarray:
    out = np.zeros((d,) + shape)
    out[index] = 1.0
    return out
