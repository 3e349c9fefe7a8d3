"""The global phase's multi-start on the reduced problem, in batches until no unseen basin is likely.

The first batch is the screened starts (:meth:`~qftopt.synthesis.starts.Starts.stable`),
minimized twice: with rows shared from start to start (a chain) and without
(:mod:`qftopt.synthesis.parallel`). When its local optima suggest basins not seen yet, a further
batch takes ``solve.starts`` more starts among the screened points that are stable and away
from every start used so far, and minimizes from them the same two ways (the chain goes on
with its rows). The screen and the number of batches grow with the dimension
(:func:`screen_points`, :func:`max_batches`).

Whether to go on is the Bayesian stopping rule of Boender and Rinnooy Kan for multi-start
methods (C. G. E. Boender, A. H. G. Rinnooy Kan, "Bayesian stopping rules for multistart global
optimization methods", Mathematical Programming 37, 1987, pp. 59–80): after ``n`` local
searches that found ``w`` distinct local minima, the posterior estimate of the number of
minima is ``w(n − 1)/(n − w − 2)``; the search stops once that is below ``w + 1/2``. On the
paper's reduced problem the first batch's 14 minimizations all reach one minimum (estimate
1.18): the rule stops there, and the paper is solved as before.
"""

from __future__ import annotations

import numpy as np

from qftopt.synthesis import global_search as gs
from qftopt.synthesis.exchange import canonical_order, solution_order
from qftopt.synthesis.parallel import IndependentMinimizations

DISTINCT_RTOL = 1e-6
"""Two feasible local minima are distinct when their objectives differ by more than this (relative)."""


def distinct_minima(values: list, rtol: float = DISTINCT_RTOL) -> int:
    """How many distinct values (objectives of local minima) ``values`` holds, within ``rtol``."""
    out: list = []
    for v in sorted(values):
        if not out or v > out[-1] + rtol * max(abs(out[-1]), 1e-300):
            out.append(v)
    return len(out)


def more_minima_likely(n: int, w: int) -> bool:
    """Boender and Rinnooy Kan's rule: after ``n`` local searches with ``w`` distinct minima,
    is the estimated number of minima ``w(n − 1)/(n − w − 2)`` at least ``w + 1/2``?

    Without a minimum there is nothing to estimate from (``False``: the least-violation search
    takes over); with too few searches for the estimate (``n ≤ w + 2``), more are likely.
    """
    if w == 0:
        return False
    if n <= w + 2:
        return True
    return w * (n - 1) / (n - w - 2) >= w + 0.5


SCREEN_CAP = 2048
"""Screened points by default at most."""


def screen_points(dimension: int) -> int:
    """Points the global phase screens by default: :data:`~qftopt.synthesis.global_search.SCREEN_POINTS`
    for one or two tunables, twice as many for each tunable more, at most :data:`SCREEN_CAP`.

    Measured without reference designs in design mode (docs/global_search.md): dcm-ka-w5-extended
    (3 tunables) reaches 1295.93 from 512 points and 4881.66 from 256; acc90-toolbox-published
    (4) 0.00123774 from 1024 and 0.00385083 from 256.
    """
    return min(gs.SCREEN_POINTS * 2 ** max(0, dimension - 2), SCREEN_CAP)


def max_batches(dimension: int) -> int:
    """Batches of the global phase at most: one, and one more per tunable beyond three."""
    return 1 + max(0, dimension - 3)


class BasinSearch:
    """The batches of the global phase on a reduced problem (see the module docstring).

    Parameters
    ----------
    starts : Starts
        The starts of the reduced problem's exchange (its first batch, and its screen).
    workers : int
        Processes for the independent minimizations.

    Attributes
    ----------
    used : list of arrays
        Every start minimized so far.
    solutions : list of LocalSolution
        Every local solution so far, both paths of every batch.
    batches : int
    """

    def __init__(self, starts, workers: int):
        self.starts, self.exchange, self.workers = starts, starts.exchange, workers
        self.rows = [np.zeros(0, dtype=int) for _ in self.exchange.samples.sets]
        self.used: list = []
        self.solutions: list = []
        self.batches = 0

    def run(self) -> list:
        """Batches while more minima are likely and the dimension allows; the solutions, best first.

        Returns
        -------
        list of LocalSolution
        """
        batch = self.starts.stable()
        limit = max_batches(len(self.exchange.scaling.names))
        while batch:
            self._minimize(batch)
            if self.batches >= limit or not self._more_likely():
                break
            batch = self._next_batch()
        return sorted(self.solutions, key=solution_order)

    def _minimize(self, batch: list) -> None:
        """Both paths from ``batch``: the chain here (its rows carried on), the rest in workers."""
        independent = IndependentMinimizations(self.exchange, batch, self.workers)
        chain = self.exchange.multistart(batch, rows=self.rows)
        self.solutions += chain + independent.result()
        self.used += batch
        self.batches += 1

    def _more_likely(self) -> bool:
        feasible = [s.objective for s in self.solutions if s.feasible]
        return more_minima_likely(len(feasible), distinct_minima(feasible))

    def _next_batch(self) -> list:
        """``solve.starts`` more stable screened points, away from every start used so far."""
        ex, screen = self.exchange, self.starts.screen
        if screen is None:
            return []
        lo, hi = ex.scaling.bounds()
        return canonical_order(_away_from(screen, lo, hi, ex.options.starts, max(ex.sigma, ex.degree_floor),
                                          self.used))


def _away_from(sc, lo: np.ndarray, hi: np.ndarray, count: int, sigma: float, used: list) -> list:
    """Up to ``count`` stable points of ``sc``, least violating first (ties by objective), each
    at least :data:`~qftopt.synthesis.global_search.DISTANCE` from the others and from ``used``."""
    span = np.where(hi > lo, hi - lo, 1.0)
    u = (sc.x - lo) / span
    taken = [(np.asarray(x) - lo) / span for x in used]
    ok = np.flatnonzero((sc.degree >= sigma) & np.isfinite(sc.violation) & np.isfinite(sc.objective))
    out = []
    for i in ok[np.lexsort((sc.objective[ok], sc.violation[ok]))]:
        if len(out) >= count:
            break
        if all(np.max(np.abs(u[i] - t)) >= gs.DISTANCE for t in taken):
            taken.append(u[i])
            out.append(sc.x[i])
    return out
