"""The global phase's multi-start on the reduced problem, in batches until no unseen basin is likely.

The first batch is the screened starts (:meth:`~qftopt.synthesis.starts.Starts.stable`, on
:attr:`SolveOptions.screen_points` points), minimized twice: with rows shared from start to
start (a chain) here and without in forked workers meanwhile (:meth:`BasinSearch.minimize`).
When its local optima suggest
basins not seen yet, the search goes on, up to :func:`max_batches` batches in all:

- a wider screen, of :func:`screen_points` points (more for more tunables), gives the second
  batch: its own selection of starts (and the initial design), minimized the same two ways
  with a chain of its own;
- later batches take ``solve.starts`` more stable points of that screen, each a quarter of the
  box away from every start used so far, and minimize from them the same two ways (the chain
  goes on with its rows).

The first batch's minima alone start the full problem, as before later batches existed; the
later batches' best minima are kept for a second pass
(:attr:`~qftopt.synthesis.starts.Starts.second_pass`): the exchange rounds minimize from each
that is cheaper than the answer, and take the result only when the checker accepts it and it
is cheaper still. So a later batch can lower an answer and never raise one.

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

from qftopt.common.workers import Forked
from qftopt.synthesis import global_search as gs
from qftopt.synthesis.exchange import canonical_order, solution_order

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
    """Points of the global phase's wider screen: :data:`~qftopt.synthesis.global_search.SCREEN_POINTS`
    for one or two tunables, twice as many for each tunable more, at most :data:`SCREEN_CAP`.

    Measured without reference designs in design mode (docs/global_search.md): dcm-ka-w5-extended
    (3 tunables) reaches 1295.93 from a first screen of 512 points and 4881.66 from one of 256;
    acc90-toolbox-published (4) 0.00123774 from 1024 and 0.00385083 from 256; but acc90-toolbox
    (4) 0.0196742 from 512 and 0.0175103 from 256: the wider screen adds a batch, it does not
    replace the first.
    """
    return min(gs.SCREEN_POINTS * 2 ** max(0, dimension - 2), SCREEN_CAP)


def max_batches(dimension: int) -> int:
    """Batches of the global phase at most: one, and one more per tunable beyond two."""
    return 1 + max(0, dimension - 2)


class BasinSearch:
    """The batches of the global phase on a reduced problem (see the module docstring).

    Parameters
    ----------
    starts : Starts
        The starts of the reduced problem's exchange (its first batch, and its screen).
    wider : callable
        ``wider(points)``: the starts of the same exchange on a screen of that many points.
    workers : int
        Processes for the independent minimizations, this one included.

    Attributes
    ----------
    used : list of arrays
        Every start minimized so far.
    solutions : list of LocalSolution
        Every local solution so far, both paths of every batch.
    batches : int
    """

    def __init__(self, starts, wider, workers: int):
        self.starts, self.wider, self.workers = starts, wider, workers
        self.exchange = starts.exchange
        self.rows = self._no_rows()
        self.used: list = []
        self.solutions: list = []
        self.batches = 0

    def _no_rows(self) -> list:
        return [np.zeros(0, dtype=int) for _ in self.exchange.samples.sets]

    def run(self) -> tuple[list, list]:
        """Batches while more minima are likely and the dimension allows.

        Returns
        -------
        first : list of LocalSolution
            The first batch's solutions, best first: the global phase's answer as it was
            before later batches existed.
        later : list of LocalSolution
            The later batches' solutions, best first: the designs of a second pass
            (:attr:`~qftopt.synthesis.starts.Starts.second_pass`).
        """
        limit = max_batches(len(self.exchange.scaling.names))
        batch = self.starts.stable()
        first = None
        while batch:
            self._minimize(batch)
            if first is None:
                first = list(self.solutions)
            if self.batches >= limit or not self._more_likely():
                break
            batch = self._wider_batch() if self.batches == 1 else []
            if not batch:
                batch = self._next_batch()
        first = first or []
        return sorted(first, key=solution_order), sorted(self.solutions[len(first):], key=solution_order)

    def _minimize(self, batch: list) -> None:
        """Both paths from ``batch``: the chain here (its rows carried on), the starts without
        shared rows in forked workers meanwhile (:meth:`forks`); their solutions and Ipopt
        iterations are those of the serial path, whatever the number of workers."""
        ex = self.exchange
        apart = Forked(ex.unshared_start, batch, self.workers - 1) if self.forks() else None
        chain = ex.multistart(batch, rows=self.rows)
        unshared = apart.results() if apart is not None else [ex.unshared_start(x) for x in batch]
        for _, iterations in unshared:
            ex.iterations += iterations
        self.solutions += chain + sorted((s for found, _ in unshared for s in found), key=solution_order)
        self.used += batch
        self.batches += 1

    def forks(self) -> bool:
        """Whether the minimizations without shared rows run in workers: with more than one
        process, and not where one solve changes the next (a loop judged by its Nyquist count
        keeps the designs it has seen as references for its rows,
        :meth:`~qftopt.synthesis.nyquist_rows.NyquistModel.remember`) or where the clock
        decides (``solve.max_seconds``)."""
        ex = self.exchange
        return self.workers > 1 and ex.nyquist is None and ex.options.max_seconds is None

    def _more_likely(self) -> bool:
        feasible = [s.objective for s in self.solutions if s.feasible]
        return more_minima_likely(len(feasible), distinct_minima(feasible))

    def _wider_batch(self) -> list:
        """The starts of the wider screen, with a chain of their own."""
        points = screen_points(len(self.exchange.scaling.names))
        if self.starts.screen is None or points <= len(self.starts.screen.x):
            return []
        wider = self.wider(points)
        batch = wider.stable_or_none()  # the initial design too: a search of its own
        if batch:
            self.starts, self.rows = wider, self._no_rows()
        return batch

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
