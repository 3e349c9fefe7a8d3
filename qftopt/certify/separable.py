"""Branch and bound on a separable margin: one member's box per term, not their product.

A spread's margin ``allowed(ω) − 20log|f(θ_p, ω)| + 20log|f(θ_q, ω)|`` is the sum of a
*high* term ``allowed − 20log|f(θ_p)|`` and a *low* term ``20log|f(θ_q)|``
(:meth:`qftopt.kinds.base.Kind.part`), each a function of one member. On a frequency
interval, its minimum over the pairs is at least the sum of the terms' minima over the
members, so each term is bounded over boxes of one member's parameters (``k + 1``
coordinates with ω, not ``2k + 1``): a budget of boxes halves each coordinate about twice as
often.

The frequency range is cut into *cells*; every box of either term (and of every scenario)
belongs to one cell and spans at least its cell's frequency interval. A cell's proven bound is
the smallest lower bound of its high boxes plus the smallest of its low boxes. A round takes
the open cells with the lowest bounds (below ``floor``, or more than ``gap`` below the
smallest evaluated margin, as :class:`~qftopt.certify.branch.MarginSearch`) and halves the
high and the low box that give each one's bound across their costliest parameter, each only
where its bound has slack (:func:`_slack`: a term already bounded by a value it takes gains
nothing from a cut). Where that
is the frequency, the cell itself is halved: its boxes keep their bounds in both halves (a
bound on a box holds on any part of it), and only the binding pair is enclosed again on each
half; a box inherited that way is enclosed again on its cell's frequencies when it binds. So a
frequency cut costs four enclosures, not two per box of the cell. Boxes are never dropped, so
the proven bound is the smallest cell bound. The evaluated margin of a cell is its two binding
boxes' centred points as a pair, at the high point's frequency. Ordered by value and then by creation, so a budget
in boxes gives the same answer on any executor.
"""

from __future__ import annotations

import math

import numpy as np

from qftopt.certify.bisect import SmearBisector, halve, initial_boxes
from qftopt.certify.branch import enclose_task
from qftopt.certify.certificate import NOTHING_OPEN, OpenBoxes
from qftopt.certify.search import BoxQueue, BoxSearch

SLACK_SHARE = 0.25
"""Of a cell's binding pair, a box is refined only where its slack (the margin at its centred
point less its bound) is at least this share of the larger one."""


def _slack(pair: list, b: dict) -> list:
    """The boxes of a binding pair worth refining: a term whose bound is already close to a
    value it takes (a vertex where it is monotone) gains nothing from a cut, the other does
    (see :data:`SLACK_SHARE`)."""
    if len(pair) < 2:
        return pair
    slack = np.array([b["ub"][j] - b["lb"][j] for j in pair])
    if not np.all(np.isfinite(slack)):
        return [j for j, x in zip(pair, slack) if not np.isfinite(x)]
    return [j for j, x in zip(pair, slack) if x >= SLACK_SHARE * np.max(slack)]


PAIR_POINTS = 8
"""Cells per round whose two binding boxes are evaluated as a pair (candidate counterexamples)."""


class SeparableSearch(BoxSearch):
    """The branch and bound of one separable spec over its terms' boxes.

    Parameters
    ----------
    name : str
        The spec.
    terms : list of list of MarginTarget
        Per term (two: high, low), one target per scenario (``part`` set), scenarios in one order.
    pairs : list of MarginTarget
        The pair targets (high scenario × low scenario, high major): what a counterexample is
        reported on (``best_point`` indexes them).
    gap, floor, batch : float, float, int
        As :class:`~qftopt.certify.branch.MarginSearch` (``batch``: boxes halved per round).
    contractor : callable, optional
        Encloses a term's target on boxes (default
        :func:`~qftopt.certify.branch.enclose_task`).

    Notes
    -----
    The contractor's targets (:attr:`targets`) are the terms' targets in one list, term major:
    target ``f`` is term ``f // S``, scenario ``f % S`` of ``S`` scenarios. The queue holds every
    box of both terms with its ``term``, scenario ``t``, ``cell``, bound ``lb``, centred point
    ``point`` and its margin ``ub``, and ``smear``.
    """

    def __init__(self, name: str, terms: list, pairs: list, gap: float = 0.02, floor: float = -math.inf,
                 batch: int = 256, contractor=enclose_task):
        self._scenarios = len(terms[0])
        full = [np.subtract(*t.box()[::-1]) for term in terms for t in term]
        lo, hi = terms[0][0].box()
        self._omega = (lo[-1], hi[-1])
        super().__init__([t for term in terms for t in term], contractor,
                         SmearBisector(full, [self._omega] * len(full)), BoxQueue(), batch)
        self.name = name
        self.terms = terms
        self.pairs = pairs
        self.gap = gap
        self.floor = floor
        self.best_ub = math.inf
        self.best_point: tuple | None = None
        cell_lo, cell_hi = initial_boxes(lo, hi)
        self._cells = np.stack([cell_lo[:, -1], cell_hi[:, -1]], axis=1)  # (cells, 2): ω interval
        self._env = None

    def _flat(self, term, t):
        """The contractor's target index of term ``term``, scenario ``t``."""
        return term * self._scenarios + t

    # ------------------------------------------------------------------ the cells' bounds
    def _envelope(self) -> dict:
        """Per cell: each term's smallest lower bound and its box, and their sum."""
        if self._env is not None:
            return self._env
        b = self.queue
        n_c = len(self._cells)
        terms = np.full((2, n_c), np.inf)
        arg = np.full((2, n_c), -1, dtype=int)
        if len(b):
            lb = np.where(np.isnan(b["lb"]), -np.inf, b["lb"])
            order = np.lexsort((b["id"], lb, b["cell"], b["term"]))  # per (term, cell): the lowest bound first
            key = b["term"][order] * n_c + b["cell"][order]
            first = order[np.flatnonzero(np.r_[True, key[1:] != key[:-1]])]
            terms[b["term"][first], b["cell"][first]] = lb[first]
            arg[b["term"][first], b["cell"][first]] = first
        bound = terms[0] + terms[1]
        self._env = {"bound": np.where(np.isnan(bound), -np.inf, bound), "terms": terms, "arg": arg}
        return self._env

    def _open(self) -> np.ndarray:
        """The cells still to refine, lowest bound first."""
        bound = self._envelope()["bound"]
        keep = (bound < self.best_ub - self.gap) | ((bound < self.floor) & (self.best_ub >= self.floor))
        idx = np.flatnonzero(keep)
        return idx[np.lexsort((idx, bound[idx]))]

    @property
    def done(self) -> bool:
        """Nothing left to refine."""
        return self._started and not self._pending and len(self._open()) == 0

    @property
    def lower_bound(self) -> float:
        """The proven lower bound of the worst margin so far (dB)."""
        if not self._started or not len(self.queue):
            return -math.inf
        return float(np.min(self._envelope()["bound"]))

    def best_target(self):
        """The pair target :attr:`best_point` belongs to."""
        return self.pairs[self.best_point[0]]

    # ------------------------------------------------------------------ rounds
    def initial(self) -> list:
        """Every term's whole box on every scenario, in frequency cells (one box per cell)."""
        parts = []
        for term, targets in enumerate(self.terms):
            for t, target in enumerate(targets):
                lo, hi = initial_boxes(*target.box())
                parts.append((self._flat(term, t), lo, hi, {"cell": np.arange(len(lo))}))
        return parts

    def tasks(self) -> list:
        """The next round's tasks (empty when done): the first round encloses the initial boxes."""
        if not self._started:
            self._started = True
            return self.send(self.initial())
        open_cells = self._open()
        if not len(open_cells):
            return []
        b, arg = self.queue, self._envelope()["arg"]
        halve_boxes, halve_cells, clips, count = [], [], [], 0
        for c in open_cells:
            pair = _slack([int(j) for j in arg[:, c] if j >= 0], b)
            w_lo, w_hi = self._cells[c]
            wide = [j for j in pair if b["lo"][j, -1] < w_lo or b["hi"][j, -1] > w_hi]
            if wide:  # inherited from a wider cell: enclosed again on this cell's frequencies
                clips += [(j, int(c)) for j in wide]
                count += len(wide)
            else:
                dims = [int(self.bisector.dimension(b["lo"][[j]], b["hi"][[j]], b["smear"][[j]],
                                                    self._flat(b["term"][j], b["t"][j]))[0]) for j in pair]
                if any(d == b["lo"].shape[1] - 1 for d in dims):
                    halve_cells.append((int(c), pair))
                    count += 2 * len(pair)
                else:
                    halve_boxes += [(j, d) for j, d in zip(pair, dims)]
                    count += 2 * len(pair)
            if count >= 2 * self.batch:
                break
        parts = []
        drop = np.zeros(len(b), dtype=bool)
        if halve_boxes:
            j = np.array([x for x, _ in halve_boxes], dtype=int)
            d = np.array([y for _, y in halve_boxes], dtype=int)
            drop[j] = True
            lo, hi = halve(b["lo"][j], b["hi"][j], d)
            parts += self._by_target(np.repeat(b["term"][j], 2), np.repeat(b["t"][j], 2),
                                     np.repeat(b["cell"][j], 2), lo, hi)
        copies = []
        for c, pair in halve_cells:
            # the cell's boxes keep their bounds in both halves (a box's bound holds on any
            # part of it); only the binding pair is enclosed again, on each half
            w_lo, w_hi = self._cells[c]
            cut = 0.5 * w_lo + 0.5 * w_hi
            self._cells[c] = (w_lo, cut)
            self._cells = np.vstack([self._cells, [[cut, w_hi]]])
            new = len(self._cells) - 1
            members = np.flatnonzero(b["cell"] == c)
            copies.append((b.rows(members[~np.isin(members, pair)]), new))
            for j in pair:
                drop[j] = True
                clips += [(j, c), (j, new)]
        if clips:
            j = np.array([x for x, _ in clips], dtype=int)
            cells = np.array([y for _, y in clips], dtype=int)
            drop[j] = True
            lo, hi = b["lo"][j].copy(), b["hi"][j].copy()
            lo[:, -1] = np.maximum(lo[:, -1], self._cells[cells, 0])
            hi[:, -1] = np.minimum(hi[:, -1], self._cells[cells, 1])
            parts += self._by_target(b["term"][j], b["t"][j], cells, lo, hi)
        b.remove(drop)
        for rows, new in copies:
            b.push_rows(rows, cell=np.full(len(rows["id"]), new))
        self._env = None
        return self.send(parts)

    def _by_target(self, term, t, cells, lo, hi) -> list:
        """Boxes to enclose as ``(target, lo, hi, {"cell": …})`` parts, one per target (term, scenario)."""
        parts = []
        for a in range(2):
            for scen in range(len(self.terms[a])):
                sel = (term == a) & (t == scen)
                if np.any(sel):
                    parts.append((self._flat(a, scen), lo[sel], hi[sel], {"cell": cells[sel]}))
        return parts

    def take(self, t: int, lo: np.ndarray, hi: np.ndarray, result: dict, carried: dict) -> None:
        """One task's enclosures queued in their cells."""
        n = len(lo)
        term, scen = divmod(t, self._scenarios)
        self.queue.push(lo, hi, term=np.full(n, term), t=np.full(n, scen),
                        cell=np.asarray(carried["cell"], dtype=int), lb=np.asarray(result["lb"], dtype=float),
                        point=np.asarray(result["point"], dtype=float), smear=np.asarray(result["smear"], dtype=float),
                        ub=np.asarray(result["ub"], dtype=float))

    def settle(self) -> None:
        """The cells' bounds again, and the binding pairs of the lowest cells evaluated."""
        self._env = None
        self._evaluate_pairs()

    def _evaluate_pairs(self) -> None:
        """The margin of the binding pair of the lowest cells, at the high point's frequency."""
        env = self._envelope()
        bound, arg = env["bound"], env["arg"]
        b = self.queue
        cells = np.lexsort((np.arange(len(bound)), bound))[:PAIR_POINTS]
        cells = cells[(arg[0, cells] >= 0) & (arg[1, cells] >= 0)]
        if not len(cells):
            return
        jh, jl = arg[0, cells], arg[1, cells]
        high = b["point"][jh]
        low = b["point"][jl].copy()
        low[:, -1] = high[:, -1]
        values = np.zeros(len(cells))
        for term, j, pts in ((0, jh, high), (1, jl, low)):
            for t in np.unique(b["t"][j]):
                sel = b["t"][j] == t
                values[sel] += self.terms[term][int(t)].value_at(pts[sel])
        i = int(np.argmin(values))
        if np.isfinite(values[i]) and values[i] < self.best_ub:
            self.best_ub = float(values[i])
            th, tl = int(b["t"][jh[i]]), int(b["t"][jl[i]])
            self.best_point = (th * len(self.terms[1]) + tl, np.concatenate([high[i, :-1], low[i, :-1], high[i, -1:]]))

    def left(self) -> OpenBoxes:
        """What is still undecided: the boxes of open cells that could still bring a cell's bound
        below what it needs, their share of their term's volume (averaged over the terms), and
        the frequencies of the open cells."""
        open_cells = self._open()
        if not len(open_cells):
            return NOTHING_OPEN
        env = self._envelope()
        b = self.queue
        need = self.floor if self.best_ub >= self.floor else self.best_ub - self.gap
        is_cell_open = np.zeros(len(self._cells), dtype=bool)
        is_cell_open[open_cells] = True
        lb = np.where(np.isnan(b["lb"]), -np.inf, b["lb"])
        is_open = is_cell_open[b["cell"]] & (lb + env["terms"][1 - b["term"], b["cell"]] < need)
        frac = 0.0
        for term in range(2):
            for t in range(len(self.terms[term])):
                mine = np.flatnonzero(is_open & (b["term"] == term) & (b["t"] == t))
                if not len(mine):
                    continue
                full = self.bisector.full[self._flat(term, t)]
                lo, hi = b["lo"][mine].copy(), b["hi"][mine].copy()  # a box counts on its cell only
                lo[:, -1] = np.maximum(lo[:, -1], self._cells[b["cell"][mine], 0])
                hi[:, -1] = np.minimum(hi[:, -1], self._cells[b["cell"][mine], 1])
                w = (hi - lo) / np.where(full > 0, full, 1.0)
                frac += float(np.sum(np.prod(np.where(full > 0, w, 1.0), axis=1))) / len(self.terms[term])
        cells = self._cells[open_cells]
        return OpenBoxes(int(is_open.sum()), frac / 2.0, [float(np.min(cells[:, 0])), float(np.max(cells[:, 1]))])
