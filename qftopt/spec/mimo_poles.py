"""The characteristic polynomial of a square feedback loop, exact in the parameters and tunables.

For minimal realizations of the plant ``P`` and the controller ``G``, the closed loop's
characteristic polynomial is ``χ(s) = φ_P(s)·φ_G(s)·det(I + P(s)G(s))``, with ``φ`` the pole
polynomial of each (T. Kailath, *Linear Systems*, Prentice-Hall, 1980, §6.3; K. Zhou, J. C.
Doyle, K. Glover, *Robust and Optimal Control*, Prentice-Hall, 1996, Lemma 5.3 for the
internal stability it decides). Nothing in it is cancelled: a plant pole that no loop sees (a
decentralized fixed mode) stays a root of ``χ`` for every controller.

The pole polynomials, the conventions:

- a plant given by entries: the least common multiple of the denominators of all its minors,
  each in lowest terms (the Smith–McMillan pole polynomial; its degree is the McMillan degree),
  generic in the parameters (sympy, exact rationals);
- a plant given in state space: ``det(sI − A)``, every mode of the realization;
- a fixed precompensator ``G_α`` (``G = G_α·G_β``): its own pole polynomial (entries), as a
  separate system, so a plant pole that it cancels still counts;
- the controller: the product of its entries' denominators as written (each entry realized on
  its own, as a structure is built; for a diagonal controller this is its McMillan polynomial).

By Cauchy–Binet, ``det(I + P·G_α·G) = Σ det(P[I,J])·det(G_α[J,K])·det(G[K,I])`` over index sets
of equal size, so ``χ = Σ M_P[I,J]·M_α[J,K]·M_G[K,I]`` with ``M_X[I,J] = φ_X·det(X[I,J])``,
every one a polynomial (each minor's denominator divides its matrix's ``φ``). The plant's and
the precompensator's are computed by sympy once, when the spec is loaded; the controller's from
its entries' numerators and denominators (:func:`qftopt.expressions.fraction.as_fraction`). The
result is an expression tree, a sum of products of polynomials with no division, which every
stage evaluates: the checker for its exact roots, the optimizer for its Liénard–Chipart rows,
the certifier for its zero exclusion.
"""

from __future__ import annotations

import itertools
from typing import Mapping

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.expressions.fraction import as_fraction, is_one
from qftopt.expressions.matrix import minors

FACTOR_TERMS = 400
"""A polynomial with more terms than this (in ``s`` and the symbols) is kept unfactored."""


class SympyContext:
    """Trees of the expression language as sympy expressions: parameters and tunables symbols.

    Fixed parameters and numbers are exact rationals of their decimal text; derived parameters
    and blocks are substituted; each distinct delay ``exp(-tau*s)`` is a symbol of its own (a
    delay has no poles, and no polynomial in ``s`` cancels it); a measured block is a symbol over
    ``s**origin_poles``.

    Parameters
    ----------
    parameters : mapping
        Name → :class:`qftopt.spec.format.Parameter`.
    blocks : mapping
        Block name → tree.
    measured : mapping, optional
        Measured block name → its declared poles at the origin.
    """

    def __init__(self, parameters: Mapping, blocks: Mapping, measured: Mapping | None = None):
        import sympy as sp

        self.sp = sp
        self.s = sp.Symbol(ex.S)
        self.parameters, self.blocks, self.measured = parameters, blocks, dict(measured or {})
        self.delays: dict = {}
        self._memo: dict = {}

    def number(self, value: float):
        """The exact rational of a float's shortest decimal text."""
        return self.sp.Rational(repr(float(value)))

    def __call__(self, node):
        """The sympy value of a tree."""
        key = id(node)
        hit = self._memo.get(key)
        if hit is not None and hit[0] is node:
            return hit[1]
        out = self._value(node)
        self._memo[key] = (node, out)
        return out

    def _value(self, node):
        sp = self.sp
        if isinstance(node, ex.Num):
            return self.number(node.value)
        if isinstance(node, ex.Name):
            return self._name(node.id)
        if isinstance(node, ex.Neg):
            return -self(node.operand)
        if isinstance(node, ex.Pow):
            return self(node.base) ** node.exponent
        if isinstance(node, ex.Exp):
            text = ex.to_text(node)
            if text not in self.delays:
                self.delays[text] = sp.Symbol(f"delay{len(self.delays)}")
            return self.delays[text]
        a, b = self(node.left), self(node.right)
        return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[node.op]

    def _name(self, name: str):
        from qftopt.spec.format import ParameterKind

        sp = self.sp
        if name == ex.S:
            return self.s
        if name in self.measured:
            return sp.Symbol(name) / self.s ** self.measured[name]
        if name in self.parameters:
            p = self.parameters[name]
            if p.kind is ParameterKind.FIXED:
                return self.number(p.value)
            if p.kind is ParameterKind.DERIVED:
                return self(p.expr)
            return sp.Symbol(name)
        if name in self.blocks:
            return self(self.blocks[name])
        return sp.Symbol(name)  # a tunable


def minor_polynomials(matrix, s) -> tuple:
    """``φ`` and ``{(I, J): φ·det(X[I, J])}`` of a square matrix of rational functions of ``s``.

    ``φ`` is the least common multiple of the minors' denominators in lowest terms; zero minors
    are left out.
    """
    import sympy as sp

    n = matrix.shape[0]
    reduced = {}
    phi = sp.Integer(1)
    for rows, cols in minors(n):
        m = matrix.extract(list(rows), list(cols)).det(method="berkowitz")
        if m == 0:
            continue
        num, den = sp.fraction(sp.cancel(sp.together(m)))
        if num == 0:
            continue
        reduced[(rows, cols)] = (num, den)
        phi = sp.lcm(phi, den)
    out = {}
    for key, (num, den) in reduced.items():
        q, r = sp.div(sp.expand(phi * num), den, s)
        if r != 0:
            q = sp.cancel(phi * num / den)
        out[key] = sp.expand(q)
    return sp.expand(phi), out


def state_space_polynomials(A, B, C, D, s) -> tuple:
    """``det(sI − A)`` and ``{(I, J): det([[sI − A, B[:, J]], [−C[I, :], D[I, J]]])}``: the pole
    polynomial of the realization and ``det(sI − A)·det(P[I, J])`` for every minor (Schur's
    formula on the system matrix)."""
    import sympy as sp

    nx = A.shape[0]
    E = s * sp.eye(nx) - A
    phi = sp.expand(E.det(method="berkowitz"))
    out = {}
    for rows, cols in minors(C.shape[0]):
        top = E.row_join(B.extract(list(range(nx)), list(cols)))
        bottom = (-C.extract(list(rows), list(range(nx)))).row_join(D.extract(list(rows), list(cols)))
        m = sp.expand(top.col_join(bottom).det(method="berkowitz"))
        if m != 0:
            out[(rows, cols)] = m
    return phi, out


def state_space_entries(A, B, C, D, s) -> list:
    """The plant's entries ``(num, den)`` (sympy polynomials): ``C·adj(sI − A)·B + D·det(sI − A)``
    over ``det(sI − A)``, every entry on the one denominator."""
    import sympy as sp

    nx = A.shape[0]
    E = s * sp.eye(nx) - A
    phi = sp.expand(E.det(method="berkowitz"))
    num = (C * E.adjugate() * B).applyfunc(sp.expand) + D * phi
    return [[(sp.expand(num[i, j]), phi) for j in range(num.shape[1])] for i in range(num.shape[0])]


class TreeBuilder:
    """sympy expressions as trees of the expression language, equal sub-expressions shared.

    Sums and products become balanced trees (a polynomial of hundreds of terms stays far from
    the nesting limit); numbers become floats.
    """

    def __init__(self):
        import sympy as sp

        self.sp = sp
        self._memo: dict = {}

    def __call__(self, e):
        """The tree of ``e``."""
        hit = self._memo.get(e)
        if hit is None:
            hit = self._memo[e] = self._tree(e)
        return hit

    def _tree(self, e):
        sp = self.sp
        if e.is_Number:
            return ex.Num(float(e))
        if e.is_Symbol:
            return ex.Name(str(e))
        if e.is_Add:
            return balanced("+", [self(a) for a in e.args])
        if e.is_Mul:
            return balanced("*", [self(a) for a in e.args])
        if e.is_Pow and e.exp.is_Integer:
            return ex.Pow(self(e.base), int(e.exp))
        raise SpecError(f"the loop's algebra produced {sp.sstr(e)!r}, which is not a rational expression", "plant")

    def polynomial(self, p, s):
        """A polynomial in ``s`` as a product of its factors (sympy's ``factor_list`` where the
        polynomial is small), each factor ``Σ c_k s^k``."""
        sp = self.sp
        p = sp.expand(p)
        if len(sp.Add.make_args(p)) <= FACTOR_TERMS:
            const, factors = sp.factor_list(p)
        else:
            const, factors = sp.Integer(1), [(p, 1)]
        parts = [] if const == 1 else [self(const)]
        for f, k in factors:
            node = self._in_s(f, s)
            parts.append(node if int(k) == 1 else ex.Pow(node, int(k)))
        return balanced("*", parts) if parts else ex.Num(1.0)

    def _in_s(self, f, s):
        sp = self.sp
        poly = sp.Poly(f, s)
        terms = []
        for (k,), c in sorted(poly.terms()):
            k = int(k)
            power = ex.Name(ex.S) if k == 1 else ex.Pow(ex.Name(ex.S), k)
            if k == 0:
                terms.append(self(sp.expand(c)))
            else:
                terms.append(power if c == 1 else ex.Bin("*", self(sp.expand(c)), power))
        return balanced("+", terms)


def balanced(op: str, parts: list):
    """``parts[0] op parts[1] op ...`` as a balanced tree."""
    if len(parts) == 1:
        return parts[0]
    mid = len(parts) // 2
    return ex.Bin(op, balanced(op, parts[:mid]), balanced(op, parts[mid:]))


def _product(parts: list):
    parts = [p for p in parts if not is_one(p)]
    return balanced("*", parts) if parts else ex.Num(1.0)


def controller_minors(entries: list, blocks: Mapping) -> dict:
    """``{(K, I): φ_G·det(G[K, I])}`` as trees, with ``φ_G`` the product of the nonzero entries'
    denominators (as written), from the entries' trees (``None`` for a zero entry)."""
    n = len(entries)
    frac = [[as_fraction(e, blocks) if e is not None else None for e in row] for row in entries]
    nonzero = [(r, c) for r in range(n) for c in range(n) if frac[r][c] is not None]
    out = {((), ()): _product([frac[r][c][1] for r, c in nonzero])}
    for rows, cols in minors(n):
        terms = []
        for perm in itertools.permutations(cols):
            used = list(zip(rows, perm))
            if any(frac[r][c] is None for r, c in used):
                continue
            sign = _parity(perm, cols)
            rest = [frac[r][c][1] for r, c in nonzero if (r, c) not in used]
            term = _product([frac[r][c][0] for r, c in used] + rest)
            terms.append(ex.Neg(term) if sign < 0 else term)
        if terms:
            out[(rows, cols)] = balanced("+", terms)
    return out


def _parity(perm: tuple, order: tuple) -> int:
    index = [order.index(p) for p in perm]
    sign = 1
    for i in range(len(index)):
        for j in range(i + 1, len(index)):
            if index[i] > index[j]:
                sign = -sign
    return sign


def characteristic(plant: dict, pre: dict | None, control: dict, n: int):
    """``χ = Σ M_P[I,J]·M_α[J,K]·M_G[K,I]`` as a tree (the empty index sets included: ``M[(), ()]``
    is the matrix's ``φ``); ``pre`` is ``None`` without a precompensator (``G_α = I``)."""
    sets = [()] + [c for k in range(1, n + 1) for c in itertools.combinations(range(n), k)]
    terms = []
    for rows in sets:
        for mid in (m for m in sets if len(m) == len(rows)):
            a = plant.get((rows, mid))
            if a is None:
                continue
            inner = [(mid, None)] if pre is None else [(k, pre.get((mid, k))) for k in sets if len(k) == len(rows)]
            for cols, b in inner:
                if pre is not None and b is None:
                    continue
                c = control.get((cols, rows))
                if c is None:
                    continue
                terms.append(_product([a] + ([b] if b is not None else []) + [c]))
    if not terms:
        raise SpecError("the loop has no characteristic polynomial (every term vanishes)", "plant")
    return balanced("+", terms)
