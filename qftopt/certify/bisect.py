"""How the certifier's searches cut boxes: the initial frequency cells, and halving across the
coordinate that costs a box's bound most (or the widest one).

A box is a row of ``lo``, ``hi`` (the uncertain parameters, then ω for the searches over
frequencies). Everything here is a pure function of the boxes, so a search cuts the same way on
any executor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CELLS_PER_DECADE = 10
"""The frequency range starts cut into this many cells per decade."""

OMEGA_CELL = 0.01
"""Where a box's bound is not finite, its frequency is halved first while wider than this
(decades)."""


def split_dimension(lo: np.ndarray, hi: np.ndarray, smear: np.ndarray, full: np.ndarray, full_omega=None) -> np.ndarray:
    """The coordinate :func:`split` halves for each box.

    Where a smear is not finite (the bound is not yet informative), the coordinate widest
    relative to the whole box (the frequency in decades), the frequency first while it spans
    more than :data:`OMEGA_CELL` decades (``full_omega``: the whole range); else the largest
    smear.
    """
    width = hi - lo
    rel = width / np.where(full > 0, full, 1.0)
    if full_omega is not None and full_omega[0] > 0:
        # a rectangle around D(jω) holds 0 once D turns by about 90° inside the cell: split
        # the frequency first, down to OMEGA_CELL decades; below that, the frequency's share
        # of the whole range in decades (the range is log-spaced: a cell of 0.006 decade is
        # 3e-8 of a range of ten decades in rad/s, but 6e-4 of it in decades)
        with np.errstate(divide="ignore", invalid="ignore"):  # a cell from ω = 0 counts as wide
            decades = np.log10(hi[:, -1] / lo[:, -1])
            span = max(math.log10(full_omega[1] / full_omega[0]), OMEGA_CELL)
        rel[:, -1] = np.where(~(decades <= OMEGA_CELL), np.inf, decades / span)
    finite = np.all(np.isfinite(smear), axis=1) & np.any(smear > 0, axis=1)
    score = np.where(finite[:, None], np.where(width > 0, smear, -1.0), rel)
    return np.argmax(score, axis=1)


def halve(lo: np.ndarray, hi: np.ndarray, dim: np.ndarray) -> tuple:
    """Each box cut in two across coordinate ``dim``: box ``i``'s halves at rows ``2i``, ``2i + 1``."""
    rows = np.arange(len(lo))
    cut = 0.5 * lo[rows, dim] + 0.5 * hi[rows, dim]
    lo2, hi2 = np.repeat(lo, 2, axis=0), np.repeat(hi, 2, axis=0)
    hi2[2 * rows, dim] = cut
    lo2[2 * rows + 1, dim] = cut
    return lo2, hi2


def halve_widest(lo: np.ndarray, hi: np.ndarray, full: np.ndarray) -> tuple:
    """Parameter boxes as columns (shape ``(k, n)``) cut in two across the coordinate widest
    relative to ``full``: box ``i``'s halves at columns ``2i``, ``2i + 1``."""
    dim = np.argmax((hi - lo) / np.where(full > 0, full, 1.0)[:, None], axis=0)
    lo2, hi2 = halve(lo.T, hi.T, dim)
    return np.ascontiguousarray(lo2.T), np.ascontiguousarray(hi2.T)


def split(lo: np.ndarray, hi: np.ndarray, smear: np.ndarray, full: np.ndarray, full_omega=None) -> tuple:
    """Halve each box across its costliest coordinate (:func:`split_dimension`).

    Returns
    -------
    tuple
        ``(lo, hi)`` of the children, the two halves of box ``i`` at rows ``2i`` and ``2i + 1``.
    """
    return halve(lo, hi, split_dimension(lo, hi, smear, full, full_omega))


def initial_boxes(lo: np.ndarray, hi: np.ndarray, cells_per_decade: int = CELLS_PER_DECADE) -> tuple:
    """The whole parameter box times frequency cells, log-spaced (the last coordinate)."""
    w0, w1 = lo[-1], hi[-1]
    if w0 > 0 and w1 > w0:
        n = max(1, math.ceil(math.log10(w1 / w0) * cells_per_decade))
        edges = np.geomspace(w0, w1, n + 1)
        edges[0], edges[-1] = w0, w1
    else:
        edges = np.array([w0, w1])
    n = len(edges) - 1
    blo, bhi = np.repeat(lo[None], n, axis=0), np.repeat(hi[None], n, axis=0)
    blo[:, -1], bhi[:, -1] = edges[:-1], edges[1:]
    return blo, bhi


@dataclass
class SmearBisector:
    """The bisector of a search: each box halved across its costliest coordinate (:func:`split`),
    judged against its own target's whole box.

    Parameters
    ----------
    full : list of ndarray
        Per target, the widths of its whole box.
    omega : list
        Per target, its whole frequency range ``(lo, hi)`` in rad/s (the frequency is cut in
        decades), or ``None``.
    """

    full: list
    omega: list

    def dimension(self, lo: np.ndarray, hi: np.ndarray, smear: np.ndarray, t: int) -> np.ndarray:
        """The coordinate each box of target ``t`` is halved across (:func:`split_dimension`)."""
        return split_dimension(lo, hi, smear, self.full[t], self.omega[t])

    def __call__(self, lo: np.ndarray, hi: np.ndarray, smear: np.ndarray, t: int) -> tuple:
        return split(lo, hi, smear, self.full[t], self.omega[t])
