"""Independent calls in forked worker processes, their results in call order.

A forked worker starts with a copy of this process's memory, so the calls may use objects that
do not pickle (CasADi functions, an optimizer's state): only an index goes to a worker, and
only the call's result comes back. The workers are forked when the calls are submitted, so
they see the state of that moment, and this process is free to go on with other work until it
asks for the results. Each call computes what it would compute here, so the results do not
depend on the number of workers, nor on which worker ran which call.
"""

from __future__ import annotations

import itertools
import os

_CALLS: dict = {}
_TOKENS = itertools.count()


def _call(token: int, i: int):
    fn, items = _CALLS[token]
    return fn(items[i])


class Forked:
    """``fn(item)`` for every item, in worker processes forked now.

    Parameters
    ----------
    fn : callable
        A function of one item; it runs in a copy of this process, so what it changes there
        is not seen here (return what the caller needs).
    items : list
    workers : int, optional
        At most this many processes (default: the CPU count), never more than the items.

    Without ``fork`` (or when no worker can be started) the calls run in this process when
    :meth:`results` is asked for.
    """

    def __init__(self, fn, items: list, workers: int | None = None):
        self.fn, self.items = fn, list(items)
        self.token = next(_TOKENS)
        self.pool = None
        self.futures: list = []
        count = min(len(self.items), max(1, int(workers or os.cpu_count() or 1)))
        if not self.items:
            return
        _CALLS[self.token] = (fn, self.items)
        try:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(max_workers=count, mp_context=multiprocessing.get_context("fork"))
            self.futures = [self.pool.submit(_call, self.token, i) for i in range(len(self.items))]
        except Exception:  # no fork here, or no children allowed (a daemon process): run them here later
            self._close()

    def results(self) -> list:
        """``[fn(item) for item in items]``; an exception a call raised is raised here."""
        try:
            if self.futures:
                from concurrent.futures.process import BrokenProcessPool

                try:
                    return [f.result() for f in self.futures]
                except BrokenProcessPool:  # a worker was lost: the calls again, here
                    pass
            return [self.fn(item) for item in self.items]
        finally:
            self._close()

    def _close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool, self.futures = None, []
        _CALLS.pop(self.token, None)
