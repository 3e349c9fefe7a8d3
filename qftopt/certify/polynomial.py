"""Exact normal forms: a spec expression as a ratio of polynomials in ``s`` (sympy).

For one scenario and one design, every fixed and scenario parameter, tunable and number of the
expression is an exact rational (the float's binary value), the uncertain parameters are
symbols, and derived parameters and blocks are substituted. ``sympy.cancel`` then removes the
common factors exactly (the paper's ``Z1·Z2`` shared by ``G1`` and ``G2``, the integrators
shared by a loop and its closed loop), which leaves ``f = N(s, θ)/D(s, θ)`` with ``N`` and ``D``
polynomials in ``s`` whose coefficients are polynomials in the uncertain parameters ``θ``.

- ``D`` is the characteristic polynomial of the closed loop ``f`` (its poles are the roots of
  ``D`` for every ``θ`` where no further factor cancels): robust stability is decided on it
  (:mod:`qftopt.certify.stability`).
- Evaluated by intervals, ``N`` and ``D`` suffer far less from the dependency problem than
  the block-by-block tree (``G1 = …/(Z1·Z2)`` times ``G2 = Z1·Z2/…`` overestimates badly).

The forms are trees of the expression language (:mod:`qftopt.expressions.expr`): the
coefficients in Horner form in ``s``, every rational constant a leaf named ``_q<i>`` whose value
is a float interval enclosing it (:attr:`Form.constants`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.spec.format import ParameterKind

S = ex.S


class NotPolynomial(ValueError):
    """The expression has no rational normal form (a delay ``exp(-tau*s)`` or measured data)."""


@dataclass
class Form:
    """``N(s, θ)/D(s, θ)`` for one scenario.

    Attributes
    ----------
    num, den : list of Node
        Coefficients of ``s^0, s^1, …`` (trees in the uncertain parameters and ``_q<i>``).
    constants : dict
        ``_q<i>`` → ``(lo, hi)``, a float interval enclosing the exact rational.
    exact_den : list
        The sympy coefficients of ``D`` (exact), for the Routh–Hurwitz test at a rational member.
    symbols : list of str
        The uncertain parameters the coefficients use.
    slopes : dict
        ``x`` (an uncertain parameter, or ``s``) → the coefficients of ``∂N/∂x·D − N·∂D/∂x``:
        with it ``∂ln f/∂x = (∂N/∂x·D − N·∂D/∂x)/(N·D)``, where the parts of ``N`` and ``D``
        that vary alike cancel exactly (a loop gain in both, for a closed loop at high gain).
    """

    num: list
    den: list
    constants: dict = field(default_factory=dict)
    exact_den: list = field(default_factory=list)
    symbols: list = field(default_factory=list)
    slopes: dict = field(default_factory=dict)

    def horner(self, coeffs: list) -> ex.Node:
        """``Σ c_k s^k`` as a tree, in Horner form."""
        node = coeffs[-1]
        for c in reversed(coeffs[:-1]):
            node = ex.Bin("+", ex.Bin("*", node, ex.Name(S)), c)
        return node

    def slope(self, name: str) -> ex.Node:
        """``∂N/∂x·D − N·∂D/∂x`` for ``x`` = ``name``, as a tree in Horner form."""
        return self.horner(self.slopes[name])

    @property
    def numerator(self) -> ex.Node:
        """``N(s)``."""
        return self.horner(self.num)

    @property
    def denominator(self) -> ex.Node:
        """``D(s)``."""
        return self.horner(self.den)


def _rational(value: float):
    import sympy as sp

    return sp.Rational(Fraction(float(value)))


def sympy_value(spec, design: dict, scenario: str, node, delay=None) -> tuple:
    """An expression for one scenario as a sympy expression in ``s`` and the uncertain parameters.

    Fixed and scenario parameters, tunables and numbers are the exact rationals of their floats;
    derived parameters and blocks are substituted.

    Parameters
    ----------
    delay : callable, optional
        ``delay(argument)`` → the sympy value of ``exp(argument)``, a delay ``exp(-tau*s)``
        (default: refused, :class:`NotPolynomial`).

    Returns
    -------
    tuple
        ``(value, symbols)``: the sympy expression and the uncertain parameters' symbols by name.
    """
    import sympy as sp

    s = sp.Symbol(S)
    scen = spec.scenarios.get(scenario, {})
    symbols: dict = {}
    cache: dict = {}

    class _Ops(ex.OperatorOps):
        def const(self, v):
            return _rational(v)

        def power(self, a, n):
            return a ** n

        def exp(self, a):
            if delay is None:
                raise NotPolynomial("a delay exp(-tau*s) has no polynomial form")
            return delay(a)

    ops = _Ops()

    def leaf(name: str):
        if name in cache:
            return cache[name]
        if name == S:
            out = s
        elif name in design:
            out = _rational(design[name])
        elif name in scen:
            out = _rational(scen[name])
        elif name in spec.parameters:
            p = spec.parameters[name]
            if p.kind is ParameterKind.FIXED:
                out = _rational(p.value)
            elif p.kind is ParameterKind.UNCERTAIN:
                out = symbols.setdefault(name, sp.Symbol(name)) if p.min < p.max else _rational(p.nominal)
            else:
                out = ex.evaluate(p.expr, ops, leaf)
        else:
            out = ex.evaluate(spec.blocks[name], ops, leaf)
        cache[name] = out
        return out

    return ex.evaluate(node, ops, leaf), symbols


def normal_form(spec, design: dict, scenario: str, node) -> Form:
    """The cancelled ratio ``N/D`` of an expression for one scenario.

    Raises
    ------
    NotPolynomial
        The expression holds a delay or a measured block.
    """
    import sympy as sp

    if ex.has_delay(node, spec.blocks):
        raise NotPolynomial("a delay exp(-tau*s) has no polynomial form")
    if spec.measured_in(node):
        raise NotPolynomial("measured data has no polynomial form")
    s = sp.Symbol(S)
    value, symbols = sympy_value(spec, design, scenario, node)
    n, d = sp.fraction(sp.cancel(sp.together(value)))
    pn, pd = sp.Poly(n, s), sp.Poly(d, s)
    lead = pd.LC()
    if lead.is_number and lead < 0:  # a positive leading coefficient where it is a constant
        pn, pd = -pn, -pd
    # N and D scaled by the same power of two (exactly), so D's largest coefficient at the
    # nominal member is about 1: the cleared denominators make them ~1e120, and |D(jω)|² would
    # overflow
    nominal = {sp.Symbol(n): _rational(spec.parameters[n].nominal) for n in symbols}
    big = max(abs(float(c.subs(nominal))) for c in pd.all_coeffs())
    if big > 0 and np.isfinite(big):
        scale = sp.Integer(2) ** (-int(np.floor(np.log2(big))))
        pn, pd = pn * scale, pd * scale
    constants: dict = {}
    num = [_tree(c, constants) for c in reversed(pn.all_coeffs())]
    den = [_tree(c, constants) for c in reversed(pd.all_coeffs())]
    ne, de = pn.as_expr(), pd.as_expr()
    slopes = {}
    probe = {sym: float(v) for sym, v in nominal.items()}
    for name, x in [(S, s)] + sorted(symbols.items()):
        dn, dd = sp.diff(ne, x), sp.diff(de, x)
        if _cancellation(ne, de, dn, dd, s, probe) >= SLOPE_CANCELLATION:
            continue  # nothing cancels: the forward-mode gradient is as tight, and cheaper
        p = sp.Poly(sp.expand(dn * de - ne * dd), s)
        slopes[name] = [_tree(c, constants) for c in reversed(p.all_coeffs())]
    return Form(num, den, constants, list(reversed(pd.all_coeffs())), sorted(str(x) for x in symbols.values()),
                slopes)


SLOPE_CANCELLATION = 0.1
"""A quotient-form gradient (:attr:`Form.slopes`) is kept for a coordinate where, at the
nominal member and some probe frequency, ``|∂N·D − N·∂D|`` is below this share of
``|∂N·D| + |N·∂D|``: the common variation it cancels is what the forward-mode gradient
overestimates. Elsewhere it costs more than it tightens (on the paper's specs about twice the
time per box for bounds within 1 dB of the forward mode's)."""

PROBE_FREQUENCIES = np.geomspace(1e-3, 1e4, 15)
"""Frequencies (rad/s) of the cancellation probe."""


def _cancellation(ne, de, dn, dd, s, values: dict) -> float:
    """The smallest ``|dn·de − ne·dd| / (|dn·de| + |ne·dd|)`` over :data:`PROBE_FREQUENCIES`
    at the nominal member (``values``)."""
    import sympy as sp

    parts = [sp.lambdify(s, e.subs(values), "numpy") for e in (ne, de, dn, dd)]
    jw = 1j * PROBE_FREQUENCIES
    n, d, a, b = (np.broadcast_to(np.asarray(f(jw), dtype=complex), jw.shape) for f in parts)
    with np.errstate(all="ignore"):
        ratio = np.abs(a * d - n * b) / (np.abs(a * d) + np.abs(n * b))
    ratio = ratio[np.isfinite(ratio)]
    return float(np.min(ratio)) if len(ratio) else 1.0


def _tree(expr, constants: dict) -> ex.Node:
    """A sympy polynomial in the uncertain parameters as a tree (Horner in its first symbol)."""
    import sympy as sp

    syms = sorted(expr.free_symbols, key=str)
    if syms:
        expr = sp.horner(sp.Poly(expr, *syms), wrt=syms[0]) if len(syms) else expr
    return _convert(expr, constants)


def _convert(expr, constants: dict) -> ex.Node:
    import sympy as sp

    if expr.is_Symbol:
        return ex.Name(str(expr))
    if expr.is_Rational:
        q = Fraction(int(expr.p), int(expr.q))
        f = float(q)
        if Fraction(f) == q:
            return ex.Num(f)
        name = f"_q{len(constants)}"
        lo, hi = (f, float(np.nextafter(f, np.inf))) if Fraction(f) < q else (float(np.nextafter(f, -np.inf)), f)
        constants[name] = (lo, hi)
        return ex.Name(name)
    if expr.is_Add:
        args = [_convert(a, constants) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = ex.Bin("+", out, a)
        return out
    if expr.is_Mul:
        args = [_convert(a, constants) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = ex.Bin("*", out, a)
        return out
    if expr.is_Pow and expr.exp.is_Integer:
        return ex.Pow(_convert(expr.base, constants), int(expr.exp))
    raise NotPolynomial(f"unexpected term {sp.srepr(expr)[:60]}")  # pragma: no cover


def routh_stable(coeffs: list) -> bool | None:
    """Whether the real polynomial ``Σ c_k s^k`` (exact rationals, ``c_n ≠ 0``) has every root
    in the open left half-plane, by the Routh array in exact arithmetic.

    Returns ``None`` when a first-column zero leaves the test undecided.
    """
    c = [Fraction(int(x.p), int(x.q)) if hasattr(x, "p") else Fraction(x) for x in coeffs]
    while c and c[-1] == 0:
        c.pop()
    c = c[::-1]  # highest power first
    if len(c) <= 1:
        return True
    if not (all(x > 0 for x in c) or all(x < 0 for x in c)):
        return False  # a Hurwitz polynomial has coefficients of one strict sign
    rows = [c[0::2], c[1::2]]
    while len(rows) < len(c):
        a, b = rows[-2], rows[-1]
        if b[0] == 0:
            return None
        nxt = []
        for i in range(len(a) - 1):
            bi = b[i + 1] if i + 1 < len(b) else Fraction(0)
            nxt.append((b[0] * a[i + 1] - a[0] * bi) / b[0])
        if not nxt:
            nxt = [Fraction(0)]
        rows.append(nxt)
    first = [r[0] for r in rows]
    if any(x == 0 for x in first):
        return None
    return all(x > 0 for x in first) or all(x < 0 for x in first)
