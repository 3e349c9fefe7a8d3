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

from qftopt.verify.check import CheckReport, check as _check
from qftopt.errors import QftoptError, SolverError, SpecError
from qftopt.spec.format import Spec, load_spec

__all__ = ["CheckReport", "QftoptError", "SolverError", "Spec", "SpecError", "check", "load_spec", "solve"]
__version__ = "0.1.0"


def check(spec, design, settings=None, extra_members=None, *, certify=False, certify_settings=None,
          executor=None):
    """Judge a design on sampled members (:func:`qftopt.verify.check.check`), and with
    ``certify=True`` also prove it over the whole box and frequency range
    (:func:`qftopt.certify.certify`; ``report.certificate``).

    A certificate that says *certified* where the sampled checker found a failing member would
    contradict itself; it is then reported *undecided* with a note (it cannot happen when the
    enclosures are right, as every sampled member lies in the box).
    """
    report = _check(spec, design, settings, extra_members)
    if certify:
        from qftopt.certify import certify as _certify

        cert = _certify(spec, design, certify_settings, executor=executor,
                        tolerance_db=report.tolerance_db)
        if cert.status == "certified" and not report.verified:
            cert.status = "undecided"
            cert.notes.append("the sampled checker found a failing member: the certificate is withdrawn")
        report.certificate = cert
    return report


def solve(spec, **options):
    """Find the minimum-objective design and have the checker judge it.

    See :func:`qftopt.synthesis.rounds.solve` for the options.
    """
    from qftopt.synthesis.rounds import solve as _solve

    return _solve(spec, **options)
