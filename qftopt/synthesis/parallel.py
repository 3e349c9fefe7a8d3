"""Independent local solves and screening in forked worker processes, with the answers of the serial path.

The global phase minimizes from every start twice: once with rows shared from start to start
(a chain: each solve begins with the rows of the ones before) and once without. The second
list is a set of independent solves, each a function of the exchange's samples and its start
only, so they can run in other processes while the chain runs here. The workers are forked
with the exchange as it is when they start (nothing a minimization does changes the samples);
their solutions come back in the order of the starts and are recorded as the serial path
records them, so the answer is the same for any number of workers.

The screening of the global phase (:func:`~qftopt.synthesis.global_search.screen`) scores each
point on its own, so its points are cut into one contiguous part per process
(:func:`screen_in_workers`) and the scores put back in order.

A loop judged by its Nyquist count keeps the designs it has seen as references for its rows
(:meth:`~qftopt.synthesis.nyquist_rows.NyquistModel.remember`): there one solve changes the
next, and the solves and the screening stay serial.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from qftopt.synthesis import global_search as gs
from qftopt.synthesis.exchange import solution_order
from qftopt.synthesis.local_solve import local_solve

_ENGINE = None
"""The exchange a forked worker solves on (set while the workers are forked)."""

_SCREENING = None
"""``(xs, degree, violation, objective)`` a forked worker screens a part of."""

SCREEN_PART = 128
"""Points per process at least, for the screening to be cut into parts."""


def default_workers() -> int:
    """Processes for independent solves by default: one per core."""
    return max(1, os.cpu_count() or 1)


def _minimize(exchange, x0) -> list:
    """The serial multi-start's work for one start without shared rows: the minimization, and
    feasibility first when it ends infeasible; every solution it made, in order."""
    sol = local_solve(exchange, x0)
    if sol.feasible:
        return [sol]
    return [sol, local_solve(exchange, x0, feasibility_first=True)]


def _minimize_in_worker(x0) -> list:
    return _minimize(_ENGINE, x0)


def _fork_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))


def _screen_part(bounds: tuple) -> tuple:
    xs, degree, violation, objective = _SCREENING
    sc = gs.screen(xs[bounds[0]:bounds[1]], degree, violation, objective)
    return sc.degree, sc.violation, sc.objective


def screen_in_workers(xs: np.ndarray, degree, violation, objective, workers: int, serial: bool = False):
    """:func:`~qftopt.synthesis.global_search.screen` of ``xs``, cut into one part per process.

    Parameters
    ----------
    xs : array, shape (n, d)
    degree, violation, objective : callable
        Of one scaled design (see :func:`~qftopt.synthesis.global_search.screen`).
    workers : int
        Processes, this one included.
    serial : bool
        Screen here only (a Nyquist loop's references).

    Returns
    -------
    Screen
        The same scores as one process gives.
    """
    global _SCREENING
    parts = min(workers, len(xs) // SCREEN_PART)
    if serial or parts < 2:
        return gs.screen(xs, degree, violation, objective)
    cuts = np.linspace(0, len(xs), parts + 1).astype(int)
    bounds = list(zip(cuts[:-1], cuts[1:]))
    pool, futures = None, None
    try:
        _SCREENING = (xs, degree, violation, objective)
        pool = _fork_pool(parts - 1)
        futures = [pool.submit(_screen_part, b) for b in bounds[1:]]
    except (OSError, ValueError, RuntimeError):  # no fork here: serial
        futures = None
    finally:
        _SCREENING = None
    try:
        here = gs.screen(xs[bounds[0][0]:bounds[0][1]], degree, violation, objective)
        scores = [(here.degree, here.violation, here.objective)]
        for b, future in zip(bounds[1:], futures or []):
            try:
                scores.append(future.result())
            except Exception:  # worker lost: screen that part here
                sc = gs.screen(xs[b[0]:b[1]], degree, violation, objective)
                scores.append((sc.degree, sc.violation, sc.objective))
        if futures is None:
            for b in bounds[1:]:
                sc = gs.screen(xs[b[0]:b[1]], degree, violation, objective)
                scores.append((sc.degree, sc.violation, sc.objective))
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return gs.Screen(np.asarray(xs, dtype=float), *(np.concatenate(parts_) for parts_ in zip(*scores)))


class IndependentMinimizations:
    """The minimizations from ``starts`` without shared rows, begun in ``workers − 1`` forked
    processes (here, when that is 0 or the solves must stay serial).

    Parameters
    ----------
    exchange : Exchange
    starts : list of arrays
    workers : int
        Processes of the whole search, this one included.
    """

    def __init__(self, exchange, starts: list, workers: int):
        global _ENGINE
        self.exchange, self.starts = exchange, list(starts)
        self.pool, self.futures = None, None
        if workers < 2 or not self.starts or exchange.nyquist is not None or exchange.time_left() != float("inf"):
            return  # serial: one process, a Nyquist loop's references, or a clock that decides
        try:
            _ENGINE = exchange
            self.pool = _fork_pool(min(workers - 1, len(self.starts)))
            self.futures = [self.pool.submit(_minimize_in_worker, x0) for x0 in self.starts]
        except (OSError, ValueError, RuntimeError):  # no fork here: serial
            self.close()
        finally:
            _ENGINE = None

    def result(self) -> list:
        """The solutions, best first, as :meth:`Exchange.multistart` with ``share=False`` gives
        them; each solve recorded in the exchange in the serial order.

        Returns
        -------
        list of LocalSolution
        """
        if self.futures is None:
            return self.exchange.multistart(self.starts, share=False)
        out = []
        try:
            for x0, future in zip(self.starts, self.futures):
                try:
                    sols = future.result()
                except Exception:  # worker lost: solve it here
                    sols = _minimize(self.exchange, x0)
                for sol in sols:
                    self.exchange.record(sol)
                out.append(sols[-1])
        finally:
            self.close()
        out.sort(key=solution_order)
        return out

    def close(self) -> None:
        """Shut the workers down."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool = self.futures = None
