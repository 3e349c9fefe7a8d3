"""Closed-loop elements of a square feedback loop, derived symbolically on the entries' names.

For the loop ``y = P·u``, ``u = G·(F·r − y)`` (``n × n``, ``n ≤ 4``) with entries taken as
opaque symbols, sympy derives once, for a zero pattern of ``G`` and ``F``:

- ``det(I + PG)``, expanded in the entries ``PG_i_j`` of ``PG`` (named, so a full ``4 × 4``
  loop stays 24 products);
- ``S = (I + PG)⁻¹ = adj(I + PG)/det(I + PG)`` (output disturbance to output);
- ``T = (I + PG)⁻¹PG·F = adj(I + PG)·PG·F/det(I + PG)`` (reference to output);
- ``SP = (I + PG)⁻¹P`` (plant input disturbance to output) and ``GS = G(I + PG)⁻¹`` (reference
  or sensor noise to the control signal);
- ``L[i] = det(I + PG)/det(I + PG)_rr − 1``: loop ``i`` opened at output ``i`` with the other
  loops closed (``r`` the other indices; the Schur complement of ``(I + PG)_rr``, so
  ``1 + L[i] = 1/S[i,i]``), QFT's equivalent loop;
- ``Peq[i] = (∂det/∂G_ii)/det|_{G_ii = 0}``: the plant that ``G_ii`` drives with every other
  entry in place (``det(I + PG) = det|_{G_ii=0}·(1 + G_ii·Peq[i])``; for a diagonal ``G``,
  ``L[i] = G_ii·Peq[i]``).

Each element is a numerator polynomial in the entry symbols over the determinant, so an entry
may be anything the expression language evaluates (rational, delayed, measured): the formulas
hold for every value of the entries. Stability does not come from these quotients (a
cancellation in them may hide a mode); see :mod:`qftopt.spec.mimo_poles`.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

DET = "__det__"
"""The determinant's placeholder name in :attr:`Formulas.elements`."""


@dataclass(frozen=True)
class Formulas:
    """The closed-loop elements as expression texts in the entry names.

    Attributes
    ----------
    determinant : str
        ``det(I + PG)`` in the entry names.
    elements : dict
        ``"S[1,2]"``, ``"T[1,1]"``, ``"SP[2,1]"``, ``"GS[1,2]"``, ``"L[1]"``, ``"Peq[1]"`` → text
        in the entry names and :data:`DET` (the determinant).
    """

    determinant: str
    elements: dict


def _names(prefix: str, n: int, pattern) -> list:
    return [[f"{prefix}_{i + 1}_{j + 1}" if (pattern is None or pattern[i][j]) else None for j in range(n)]
            for i in range(n)]


def loop_pattern(plant: tuple, controller: tuple) -> tuple:
    """Which entries of ``PG`` are structurally nonzero."""
    n = len(plant)
    return tuple(tuple(any(plant[i][k] and controller[k][j] for k in range(n)) for j in range(n)) for i in range(n))


@functools.lru_cache(maxsize=64)
def _formulas(n: int, plant: tuple, controller: tuple, prefilter: tuple | None) -> tuple:
    import sympy as sp

    def matrix(names, identity=False):
        if names is None:
            return sp.eye(n) if identity else None
        return sp.Matrix(n, n, lambda i, j: sp.Symbol(names[i][j]) if names[i][j] else sp.Integer(0))

    P, G = matrix(_names("P", n, plant)), matrix(_names("G", n, controller))
    L = matrix(_names("PG", n, loop_pattern(plant, controller)))
    F = matrix(_names("F", n, prefilter) if prefilter is not None else None, identity=True)
    M = sp.eye(n) + L
    det = sp.expand(M.det(method="berkowitz"))
    adj = M.adjugate().applyfunc(sp.expand)
    out = {}

    def text(e):
        return sp.sstr(e, order="none")

    T = (adj * L).applyfunc(sp.expand) * F
    SP = (adj * P).applyfunc(sp.expand)
    GS = (G * adj).applyfunc(sp.expand)
    for i, j in itertools.product(range(n), repeat=2):
        key = f"[{i + 1},{j + 1}]"
        out["S" + key] = f"({text(adj[i, j])})/{DET}"
        out["T" + key] = f"({text(sp.expand(T[i, j]))})/{DET}"
        out["SP" + key] = f"({text(SP[i, j])})/{DET}"
        out["GS" + key] = f"({text(GS[i, j])})/{DET}"
    for i in range(n):
        rest = adj[i, i]  # det of (I + PG) without row and column i
        out[f"L[{i + 1}]"] = f"({text(sp.expand(det - rest))})/({text(rest)})"
        if G[i, i] != 0:
            # det is affine in G_ii, with slope (adj(I + PG)·P)_ii; with G diagonal, det at G_ii = 0
            # is the cofactor (column i of PG vanishes)
            slope = SP[i, i]
            diagonal = all(G[a, b] == 0 for a in range(n) for b in range(n) if a != b)
            base = text(rest) if diagonal else f"{DET} - ({text(G[i, i] * slope)})"
            out[f"Peq[{i + 1}]"] = f"({text(slope)})/({base})"
    return text(det), tuple(sorted(out.items()))


def closed_loop_formulas(n: int, plant: tuple, controller: tuple, prefilter: tuple | None = None) -> Formulas:
    """The elements of the loop for zero patterns of its matrices.

    Parameters
    ----------
    n : int
        The size (1 to 4).
    plant, controller : tuple of tuple of bool
        Which entries are nonzero (row by row).
    prefilter : tuple of tuple of bool, optional
        Which prefilter entries are nonzero; ``None`` for ``F = I``.

    Returns
    -------
    Formulas
        In the names ``P_i_j``, ``G_i_j``, ``F_i_j`` (1-based) of the nonzero entries and
        ``PG_i_j`` of the nonzero entries of ``PG`` (:func:`loop_pattern`).
    """
    det, elements = _formulas(n, plant, controller, prefilter)
    return Formulas(det, dict(elements))


def minors(n: int):
    """Every pair of index sets ``(I, J)`` of equal size ``1 … n`` (0-based, sorted), for the
    minors ``det(X[I, J])`` of an ``n × n`` matrix."""
    for k in range(1, n + 1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.combinations(range(n), k):
                yield rows, cols
