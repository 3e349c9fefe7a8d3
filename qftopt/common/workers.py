"""Forked worker processes for independent pieces of work: :class:`Forked` and :func:`fork_map`.

This is the one pool of the solve, the reports and the servo's measurements. The work (a
function and its items) is inherited by the workers at the fork, so neither needs to be
picklable (CasADi functions, an optimizer's state, a closure): only an index goes to a worker,
and only the call's result comes back, pickled. ``fork`` makes every worker at the first
submission, so the workers see the state of that moment, and each call computes what it would
compute here: the results do not depend on the number of workers, nor on which worker ran
which call.

- :class:`Forked` starts the calls in workers *beside* this process, which goes on with other
  work until it asks for :meth:`Forked.results` (the global phase's minimizations without
  shared rows while this process runs those with shared rows; the reference designs' verdicts
  while the optimizer runs);
- :func:`fork_map` runs the calls *instead of* this process, spread over the workers (one
  worker: here).

Each worker uses one BLAS thread (:func:`qftopt.common.threads.single_blas_thread`) so that
the workers fill the cores, and :func:`parent_blas` gives a computation that is sensitive to the
BLAS kernels' rounding the parent's thread counts back.

The calls run here instead where ``fork`` is unavailable, inside a worker (no pools of
pools), with ``QFTOPT_WORKERS=1`` for :func:`fork_map`, and when the pool itself fails: no
process can be started (``OSError``), or a worker dies (``BrokenProcessPool``, with a
``RuntimeWarning`` saying so). An exception a call raises in a worker is the call's own: it is
raised here as it is, never hidden by a second run.

Tasks that pickle (the certifier's boxes) have the executor choice ``serial``, ``local`` or
``dask://`` of :mod:`qftopt.certify.executor`; the solve's work holds CasADi objects, which do
not pickle, so it uses this pool.
"""

from __future__ import annotations

import contextlib
import gc
import itertools
import os
import warnings

__all__ = ["Forked", "default_workers", "fork_map", "parent_blas"]


_WORK: dict = {}  # token → (function, items) of a running pool, inherited by its forked workers
_TOKENS = itertools.count()
_IN_WORKER = False  # set in a worker: no pools of its own
_PARENT_BLAS = None  # BLAS thread counts of the process that forked the workers


def _can_fork() -> bool:
    import multiprocessing as mp

    return not _IN_WORKER and "fork" in mp.get_all_start_methods() and not mp.current_process().daemon


def default_workers(workers: int | None = None) -> int:
    """How many worker processes :func:`fork_map` uses: ``workers`` if given, else the
    ``QFTOPT_WORKERS`` environment variable, else the cores this process may run on; 1 (serial)
    where ``fork`` is unavailable or inside a worker process."""
    if not _can_fork():
        return 1
    if workers is None:
        env = os.environ.get("QFTOPT_WORKERS", "").strip()
        if env:
            try:
                workers = int(env)
            except ValueError:
                workers = None
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, int(workers))


def _mark_worker() -> None:
    global _IN_WORKER
    _IN_WORKER = True


def _fork_call(token: int, i: int):
    from qftopt.common.threads import single_blas_thread

    fn, items = _WORK[token]
    with single_blas_thread():  # one BLAS thread per worker: the workers fill the cores
        return fn(items[i])


@contextlib.contextmanager
def parent_blas():
    """Context manager: in a worker (one BLAS thread), the BLAS thread counts of the parent
    process; elsewhere nothing.

    For the prefilter fit (SLSQP): it is that sensitive to the rounding of the BLAS kernels
    that with one thread instead of two it lands elsewhere for a design of the paper
    (hand_iteration1: F with gain 964.5 instead of 48.45), and the results in the workers
    must be the serial ones.
    """
    if not _IN_WORKER or not _PARENT_BLAS:
        yield
        return
    from qftopt.common.threads import single_blas_thread

    with single_blas_thread():  # makes sure the controller exists
        pass
    from qftopt.common import threads

    with threads._CONTROLLER.limit(limits=_PARENT_BLAS):
        yield


def _blas_counts():
    try:
        from threadpoolctl import threadpool_info

        return {lib["prefix"]: lib["num_threads"] for lib in threadpool_info() if lib.get("user_api") == "blas"}
    except Exception:  # no threadpoolctl support: nothing to restore
        return None


class Forked:
    """``fn(item)`` for every item, begun now in worker processes beside this one.

    Parameters
    ----------
    fn : callable
        A function of one item; it runs in a copy of this process, so what it changes there
        is not seen here (return what the caller needs).
    items : list
    workers : int, optional
        At most this many worker processes besides this one (default: one per core), never
        more than the items.

    Where no worker can be forked (see the module docstring) the calls run in this process
    when :meth:`results` is asked for.
    """

    def __init__(self, fn, items: list, workers: int | None = None):
        self.fn, self.items = fn, list(items)
        self.token = next(_TOKENS)
        self.pool = None
        self.futures: list = []
        count = min(len(self.items), max(1, int(workers if workers is not None else default_workers())))
        if not self.items or not _can_fork():
            return
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool

        global _PARENT_BLAS
        _WORK[self.token] = (fn, self.items)
        _PARENT_BLAS = _blas_counts()
        gc.freeze()  # the workers' garbage collections then leave the inherited objects (and pages) alone
        try:
            self.pool = ProcessPoolExecutor(max_workers=count, mp_context=mp.get_context("fork"),
                                            initializer=_mark_worker)
            # with fork, the first submission forks every worker
            self.futures = [self.pool.submit(_fork_call, self.token, i) for i in range(len(self.items))]
        except (OSError, BrokenProcessPool) as err:  # no worker could start: the calls run here later
            warnings.warn(f"no worker process could start ({err}): the calls run in this process",
                          RuntimeWarning, stacklevel=2)
            self._close()
        finally:
            gc.unfreeze()

    def results(self, each=None) -> list:
        """``[fn(item) for item in items]``; an exception a call raised is raised here.

        Parameters
        ----------
        each : callable, optional
            ``each(i)`` as result ``i`` arrives, in order (progress).

        Returns
        -------
        list
        """
        from concurrent.futures.process import BrokenProcessPool

        out: list = []
        try:
            try:
                for i, future in enumerate(self.futures):
                    out.append(future.result())
                    if each is not None:
                        each(i)
            except BrokenProcessPool as err:
                warnings.warn(f"a worker process was lost ({err}): the calls left run in this process",
                              RuntimeWarning, stacklevel=2)
            for i in range(len(out), len(self.items)):
                out.append(self.fn(self.items[i]))
                if each is not None:
                    each(i)
            return out
        finally:
            self._close()

    def _close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool, self.futures = None, []
        _WORK.pop(self.token, None)


def fork_map(fn, items, workers: int | None = None, each=None) -> list:
    """``[fn(x) for x in items]``, spread over forked worker processes instead of this one.

    ``fn`` and ``items`` are inherited by the workers at the fork (they need not be picklable,
    a closure is fine); only the results travel back, pickled. Items are handed out in order,
    so put the long ones first. Serial with one worker (:func:`default_workers`) or one item.
    An exception a call raises is raised here. ``each(i)`` is called as result ``i`` arrives
    (progress).
    """
    items = list(items)
    n = min(default_workers(workers), len(items))
    if n > 1:
        return Forked(fn, items, n).results(each)
    out = []
    for i, item in enumerate(items):
        out.append(fn(item))
        if each is not None:
            each(i)
    return out
