"""Structural numerator and denominator of an expression: ``f = N/D`` without cancellation.

:func:`as_fraction` rewrites a tree as two trees, a numerator and a denominator, by the rules of
fractions (``a/b + c/d = (a·d + c·b)/(b·d)``, with a shared denominator kept once when both
terms have the same one), following blocks by name. Nothing is cancelled: the denominator is
the expression's denominator *as written*, which is what a realization of the expression as
written has for its poles (a controller structure's ``s`` of an integrator, the ``(s + p)`` of
a lag). A delay ``exp(-tau*s)`` stays a factor of the numerator, a measured block too (its
declared poles at the origin, when asked, a factor ``s**k`` of the denominator).
"""

from __future__ import annotations

from typing import Callable, Mapping

from qftopt.expressions import expr as ex

ONE = ex.Num(1.0)


def _mul(a, b):
    if a is ONE or (isinstance(a, ex.Num) and a.value == 1.0):
        return b
    if b is ONE or (isinstance(b, ex.Num) and b.value == 1.0):
        return a
    return ex.Bin("*", a, b)


def is_one(node) -> bool:
    """Whether a tree is the number 1."""
    return isinstance(node, ex.Num) and node.value == 1.0


def as_fraction(node, blocks: Mapping, opaque: Callable[[str], tuple] | None = None) -> tuple:
    """``(numerator, denominator)`` trees of ``node`` (blocks followed by name), uncancelled.

    Parameters
    ----------
    node : Node
    blocks : mapping
        Block name → tree.
    opaque : callable, optional
        ``opaque(name)`` → ``(numerator, denominator)`` for a name that is not to be followed (a
        measured block), or ``None`` to treat it as any other name.

    Returns
    -------
    tuple of Node
        Trees with ``node = numerator/denominator`` identically; the denominator is free of
        delays.
    """
    memo: dict = {}

    def walk(n):
        key = id(n)
        if key in memo:
            return memo[key][1]
        out = _walk(n)
        memo[key] = (n, out)
        return out

    def _walk(n):
        if isinstance(n, ex.Num) or isinstance(n, ex.Exp):
            return n, ONE
        if isinstance(n, ex.Name):
            if opaque is not None:
                hit = opaque(n.id)
                if hit is not None:
                    return hit
            if n.id in blocks:
                return walk(blocks[n.id])
            return n, ONE
        if isinstance(n, ex.Neg):
            a, b = walk(n.operand)
            return ex.Neg(a), b
        if isinstance(n, ex.Pow):
            a, b = walk(n.base)
            if n.exponent >= 0:
                return _power(a, n.exponent), _power(b, n.exponent)
            return _power(b, -n.exponent), _power(a, -n.exponent)
        na, da = walk(n.left)
        nb, db = walk(n.right)
        if n.op == "*":
            return _mul(na, nb), _mul(da, db)
        if n.op == "/":
            return _mul(na, db), _mul(da, nb)
        if da is db or (is_one(da) and is_one(db)):
            return ex.Bin(n.op, na, nb), da
        return ex.Bin(n.op, _mul(na, db), _mul(nb, da)), _mul(da, db)

    return walk(node)


def _power(node, k: int):
    if k == 0:
        return ONE
    if k == 1 or is_one(node):
        return node
    return ex.Pow(node, k)
