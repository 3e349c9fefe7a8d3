"""The checker's verdicts on a spec's reference designs, computed beside the optimization."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from qftopt.spec.format import CheckSettings, Spec
from qftopt.verify.check import check_many


class ReferenceChecks:
    """The checker's verdicts on the reference designs, computed beside the optimization.

    They do not depend on the optimizer, so with ``parallel`` they run in one forked worker
    process while the optimizer uses the other core; the reports are the same objects the
    serial path gives (same code, same inputs, deterministic).

    Parameters
    ----------
    spec : Spec
    settings : CheckSettings
    parallel : bool
        Judge them in a forked worker process.
    """

    def __init__(self, spec: Spec, settings: CheckSettings, parallel: bool):
        self.spec, self.settings = spec, settings
        self.future = None
        self.pool = None
        self._reports = None
        if parallel and spec.reference_designs:
            try:
                import multiprocessing

                self.pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
                self.future = self.pool.submit(check_many, spec, spec.reference_designs, settings)
            except (OSError, ValueError, RuntimeError):  # no fork here: serial fallback
                self.pool = self.future = None

    def result(self) -> dict:
        """Name → CheckReport of every reference design (computed once)."""
        if self._reports is not None:
            return self._reports
        if self.future is not None:
            try:
                self._reports = self.future.result()
            except BrokenProcessPool:  # the worker died (killed, out of memory): judge them here instead
                pass
            finally:
                self.pool.shutdown(wait=True, cancel_futures=True)
                self.future = None
        if self._reports is None:
            self._reports = check_many(self.spec, self.spec.reference_designs, self.settings)
        return self._reports
