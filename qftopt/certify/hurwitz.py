"""Robust stability of a box by the Liénard–Chipart criterion on exact Hurwitz determinants.

A real polynomial ``D(s) = a_n s^n + … + a_0`` with ``a_n > 0`` has every root in the open
left half-plane if and only if every coefficient is positive and the Hurwitz determinants
``Δ_{n−1}, Δ_{n−3}, …`` are positive (A. Liénard and M. H. Chipart, "Sur le signe de la partie
réelle des racines d'une équation algébrique", J. Math. Pures Appl. 10, 1914; F. R.
Gantmacher, *The Theory of Matrices*, vol. 2, ch. XV §13). ``Δ_k`` is the leading principal
minor of order ``k`` of the Hurwitz matrix ``H_ij = a_{n−2j+i}`` (``a_m = 0`` outside
``0 … n``; ``i, j = 1 … n``).

With the coefficients polynomials in the uncertain parameters ``θ`` (the closed loop's normal
form, :mod:`qftopt.certify.polynomial`), sympy expands each determinant exactly, so what the
parameters share cancels before any interval sees it: a loop that is stable only by a small
difference of large terms (a controller zero almost cancelling its pole) has a one-term
``Δ_{n−1}``. Positivity of every polynomial on the box is then proved by interval branch and
bound over ``θ`` alone (no frequency): a box is done when the lower end of each polynomial's
enclosure (the plain value intersected with the mean-value form) is positive.

This complements zero exclusion on ``jω`` (:mod:`qftopt.certify.stability`), which needs
``D(jω)`` enclosed away from 0 at every frequency and stalls where ``|D(jω)|`` is a tiny
difference of large terms. It is tried first, within a small budget of boxes, for
characteristic polynomials of degree at most :data:`MAX_DEGREE`; failing that the zero
exclusion decides.
"""

from __future__ import annotations

import numpy as np

from qftopt.certify.bisect import halve_widest

MAX_DEGREE = 6
"""Degree of the characteristic polynomial up to which the determinants are expanded (the
paper's degree-7 loop takes about 23 s in sympy, its degree-6 one 1.5 s)."""

MAX_BOXES = 4096
"""Parameter boxes of the positivity proof at most."""


def positive_polynomials(coeffs: list) -> list:
    """The polynomials Liénard–Chipart asks positive: every coefficient, then ``Δ_{n−1},
    Δ_{n−3}, …``.

    Parameters
    ----------
    coeffs : list
        Exact sympy coefficients of ``s^0 … s^n``, ``a_n`` positive on the box.

    Returns
    -------
    list
        Expanded sympy expressions in the uncertain parameters.
    """
    import sympy as sp

    n = len(coeffs) - 1

    def a(m):  # the coefficient of s^m
        return sp.sympify(coeffs[m]) if 0 <= m <= n else sp.Integer(0)

    hurwitz = sp.Matrix(n, n, lambda i, j: a(n - 2 * (j + 1) + (i + 1)))
    out = [sp.expand(a(m)) for m in range(n + 1)]
    for k in range(n - 1, 0, -2):
        out.append(sp.expand(hurwitz[:k, :k].det(method="berkowitz")))
    return out


def prove_positive(scope, trees: list, constants: dict, max_boxes: int = MAX_BOXES) -> tuple:
    """Whether every tree is positive on the whole box of ``scope``, by interval bisection.

    Returns
    -------
    tuple
        ``(proved, boxes)``: ``proved`` is ``True`` when every sub-box has every lower bound
        positive, ``False`` when a box centre has a polynomial ``≤ 0`` or the budget ran out.
    """
    blo, bhi = scope.box()
    todo_lo, todo_hi = blo[:, None].copy(), bhi[:, None].copy()
    boxes = 0
    while todo_lo.shape[1]:
        boxes += todo_lo.shape[1]
        mid = 0.5 * todo_lo + 0.5 * todo_hi
        _, at_mid = scope.enclose_real(trees, constants, mid, mid)  # intervals: a float would cancel
        if np.any(at_mid <= 0):
            return False, boxes  # a member where the criterion fails: not for this proof
        lo, _ = scope.enclose_real(trees, constants, todo_lo, todo_hi)
        ok = np.all(lo > 0, axis=1)
        if np.all(ok):
            return True, boxes
        if boxes + 2 * int(np.sum(~ok)) > max_boxes or len(blo) == 0:
            return False, boxes
        todo_lo, todo_hi = halve_widest(todo_lo[:, ~ok], todo_hi[:, ~ok], bhi - blo)
    return True, boxes


def certify_hurwitz(scope, form, sign: float, max_boxes: int = MAX_BOXES) -> tuple:
    """Liénard–Chipart on one closed loop's whole box.

    Parameters
    ----------
    scope : Scope
    form : Form
        The closed loop's normal form (``exact_den``: its characteristic polynomial).
    sign : float
        The sign of the leading coefficient on the box (``+1`` or ``−1``).

    Returns
    -------
    tuple
        ``(proved, boxes)``; ``(False, 0)`` above :data:`MAX_DEGREE`.
    """
    from qftopt.certify.polynomial import _tree

    coeffs = [c * int(sign) for c in form.exact_den]
    if len(coeffs) - 1 > MAX_DEGREE:
        return False, 0
    constants = dict(form.constants)
    trees = [_tree(p, constants) for p in positive_polynomials(coeffs)]
    return prove_positive(scope, trees, constants, max_boxes)
