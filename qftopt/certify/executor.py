"""Where the box batches are evaluated: in this process, in local processes, or on a dask cluster.

Every executor takes a list of tasks ``(function, arguments)`` and returns their results in the
same order, so the branch and bound sees the same numbers whatever runs them: the batches and
their chunks are fixed by the search, never by the executor or by timing.

- ``"serial"``: in this process;
- ``"local"`` (the default): :class:`concurrent.futures.ProcessPoolExecutor`, one process per
  core (``"local:N"`` for ``N``);
- ``"dask://HOST:PORT"``: a running ``dask.distributed`` scheduler (``distributed.Client``,
  ``submit`` and ``gather``); ``dask://`` followed by any address ``distributed.Client``
  accepts (``tcp://…``, ``inproc://…``), or a ``distributed.Client`` object itself.
"""

from __future__ import annotations

import os

from qftopt.errors import SpecError


class SerialExecutor:
    """Tasks run one after the other in this process."""

    name = "serial"

    def run(self, tasks: list) -> list:
        """Results of ``fn(*args)`` for each task, in order."""
        return [fn(*args) for fn, args in tasks]

    def close(self) -> None:
        """Nothing to release."""


class LocalExecutor:
    """Tasks on local worker processes.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: the CPU count).
    """

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.name = f"local:{self.workers}"
        self._pool = None

    def run(self, tasks: list) -> list:
        """Results of ``fn(*args)`` for each task, in order."""
        if self.workers == 1 or len(tasks) <= 1:
            return [fn(*args) for fn, args in tasks]
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("forkserver"))
        futures = [self._pool.submit(fn, *args) for fn, args in tasks]
        return [f.result() for f in futures]

    def close(self) -> None:
        """Shut the worker processes down."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster.

    Parameters
    ----------
    address : str or distributed.Client
        The scheduler's address, or a connected client (left open on :meth:`close`).
    """

    def __init__(self, address):
        try:
            import distributed
        except ImportError:  # pragma: no cover - depends on the installation
            raise SpecError("the dask executor needs dask.distributed: pip install 'qftopt[dask]'",
                            "certify.executor") from None
        if isinstance(address, distributed.Client):
            self.client, self._own = address, False
        else:
            try:
                self.client, self._own = distributed.Client(address, timeout="10s"), True
            except (OSError, TimeoutError) as err:
                raise SpecError(f"cannot reach the dask scheduler at {address}: {err}", "certify.executor") from None
        self.name = f"dask {self.client.scheduler.address}"

    def run(self, tasks: list) -> list:
        """Results of ``fn(*args)`` for each task, in order."""
        futures = [self.client.submit(fn, *args, pure=False) for fn, args in tasks]
        return self.client.gather(futures)

    def close(self) -> None:
        """Disconnect (a client passed in stays open)."""
        if self._own:
            self.client.close()


def make_executor(spec) -> SerialExecutor | LocalExecutor | DaskExecutor:
    """An executor from its description (see the module docstring).

    Raises
    ------
    SpecError
        For an unknown description.
    """
    if spec is None or spec == "local":
        return LocalExecutor()
    if not isinstance(spec, str):
        return DaskExecutor(spec)
    if spec == "serial":
        return SerialExecutor()
    if spec.startswith("local:"):
        try:
            n = int(spec[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise SpecError(f"expected local:N with a whole N ≥ 1, got {spec!r}", "certify.executor")
        return LocalExecutor(n)
    if spec.startswith("dask://"):
        rest = spec[len("dask://"):]
        if not rest:
            raise SpecError("expected dask://HOST:PORT", "certify.executor")
        return DaskExecutor(rest if "://" in rest else f"tcp://{rest}")
    raise SpecError(f"expected serial, local, local:N or dask://HOST:PORT, got {spec!r}", "certify.executor")
