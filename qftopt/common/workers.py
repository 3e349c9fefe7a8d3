"""Forked worker processes for independent pieces of work: :func:`fork_map`.

The work (a function and its items) is inherited by the workers at the fork, so neither needs
to be picklable; only the results travel back. Each worker uses one BLAS thread
(:func:`qftopt.common.threads.single_blas_thread`) so that the workers fill the cores, and
:func:`parent_blas` gives a computation that is sensitive to the BLAS kernels' rounding the
parent's thread counts back. Serial where ``fork`` is unavailable, with one worker or one item,
with ``QFTOPT_WORKERS=1``, and inside a worker.
"""

from __future__ import annotations

import contextlib
import gc
import os

__all__ = ["default_workers", "fork_map", "parent_blas"]


_FORK_WORK = None  # (function, items) of the running fork_map, inherited by its forked workers
_IN_WORKER = False  # set in a fork_map worker: no pools of its own


def default_workers(workers: int | None = None) -> int:
    """How many worker processes :func:`fork_map` uses: ``workers`` if given, else the
    ``QFTOPT_WORKERS`` environment variable, else the cores this process may run on; 1 (serial)
    where ``fork`` is unavailable or inside a daemonic (pool worker) process."""
    import multiprocessing as mp

    if _IN_WORKER or "fork" not in mp.get_all_start_methods() or mp.current_process().daemon:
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


def _fork_call(i: int):
    from qftopt.common.threads import single_blas_thread

    global _IN_WORKER
    _IN_WORKER = True
    fn, items = _FORK_WORK
    try:
        with single_blas_thread():  # one BLAS thread per worker: the workers fill the cores
            return True, fn(items[i])
    except BaseException:  # the parent redoes the item, so the error is raised there as it is
        return False, None


_PARENT_BLAS = None  # BLAS thread counts of the process that forked the workers


@contextlib.contextmanager
def parent_blas():
    """Context manager: in a :func:`fork_map` worker (one BLAS thread), the BLAS thread counts
    of the parent process; elsewhere nothing.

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


def fork_map(fn, items, workers: int | None = None, each=None) -> list:
    """``[fn(x) for x in items]``, spread over forked worker processes.

    ``fn`` and ``items`` are inherited by the workers at the fork (they need not be picklable,
    a closure is fine); only the results travel back, pickled. Items are handed out in order,
    one at a time, so put the long ones first. Serial where ``fork`` is unavailable, with one
    worker or one item, and inside a worker. An item whose call fails in a worker is done
    again in this process, so its exception is raised here as the serial loop would.
    ``each(i)`` is called as result ``i`` arrives (progress).
    """
    items = list(items)
    n = min(default_workers(workers), len(items))
    out: list = []
    if n > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        global _FORK_WORK, _PARENT_BLAS
        _FORK_WORK = (fn, items)
        _PARENT_BLAS = _blas_counts()
        gc.freeze()  # the workers' garbage collections then leave the inherited objects (and pages) alone
        try:
            with ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork")) as pool:
                for i, (ok, value) in enumerate(pool.map(_fork_call, range(len(items)))):
                    out.append(value if ok else fn(items[i]))
                    if each is not None:
                        each(i)
        except (OSError, RuntimeError):  # no processes here, or a worker was lost: the rest serially
            pass
        finally:
            _FORK_WORK = None
            gc.unfreeze()
    for i in range(len(out), len(items)):
        out.append(fn(items[i]))
        if each is not None:
            each(i)
    return out
