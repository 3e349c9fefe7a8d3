"""The checker's verdicts on a spec's reference designs, computed beside the optimization."""

from __future__ import annotations

from qftopt.common.workers import Forked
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
        self._reports = None
        self.apart = None
        if parallel and spec.reference_designs:
            self.apart = Forked(self._judge, [None], workers=1)

    def _judge(self, _=None) -> dict:
        return check_many(self.spec, self.spec.reference_designs, self.settings)

    def result(self) -> dict:
        """Name → CheckReport of every reference design (computed once)."""
        if self._reports is None:
            self._reports = self.apart.results()[0] if self.apart is not None else self._judge()
            self.apart = None
        return self._reports
