"""qftopt — robust QFT controller synthesis by optimization, judged by an independent checker.

The pipeline (each stage a function of the one before; no global state)::

    YAML / dict --load_spec--> Spec --members--> plant family x frequencies
                                 |
                                 +--nlp--> NLP (CasADi) --solve (Ipopt, multi-start,
                                 |                        exchange rounds)--> design
                                 |                                              |
                                 +-------------- check (numpy only) <-----------+
                                                       |
                                                       v
                                            CheckReport (table, JSON)

The packages are the stages, each importing only the ones before it:
:mod:`~qftopt.common` (threads, progress, output), :mod:`~qftopt.expressions` (the expression
language, exact zero/pole/gain), :mod:`~qftopt.spec` (format, structures, the family),
:mod:`~qftopt.evaluate` (responses), :mod:`~qftopt.verify` (the checker),
:mod:`~qftopt.synthesis` (CasADi NLP, Ipopt, rounds), :mod:`~qftopt.views` (bounds,
prefilter, time domain, plots, text), :mod:`~qftopt.models` and :mod:`~qftopt.simulate` (the
nonlinear servo), :mod:`~qftopt.report`, :mod:`~qftopt.cli`.
"""

from qftopt.verify.check import CheckReport, check
from qftopt.errors import QftoptError, SolverError, SpecError
from qftopt.spec.format import Spec, load_spec

__all__ = ["CheckReport", "QftoptError", "SolverError", "Spec", "SpecError", "check", "load_spec", "solve"]
__version__ = "0.1.0"


def solve(spec, **options):
    """Find the minimum-objective design and have the checker judge it.

    See :func:`qftopt.synthesis.rounds.solve` for the options.
    """
    from qftopt.synthesis.rounds import solve as _solve

    return _solve(spec, **options)
