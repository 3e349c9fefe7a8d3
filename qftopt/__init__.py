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
language, exact zero/pole/gain), :mod:`~qftopt.kinds` (what each spec kind means: its
expansion, margins, NLP rows, enclosures), :mod:`~qftopt.spec` (format, structures, the family),
:mod:`~qftopt.evaluate` (responses), :mod:`~qftopt.verify` (the checker),
:mod:`~qftopt.synthesis` (CasADi NLP, Ipopt, rounds), :mod:`~qftopt.views` (bounds,
prefilter, time domain, plots, text), :mod:`~qftopt.validation` (the hook to nonlinear models),
:mod:`~qftopt.servo` (the paper's nonlinear servo), :mod:`~qftopt.report`, :mod:`~qftopt.cli`.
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
    contradict itself; it is then reported *undecided* with a note
    (:meth:`qftopt.certify.Certificate.withdraw_if_contradicted`).
    """
    report = _check(spec, design, settings, extra_members)
    if certify:
        from qftopt.certify import certify as _certify

        cert = _certify(spec, design, certify_settings, executor=executor,
                        tolerance_db=report.tolerance_db)
        report.certificate = cert.withdraw_if_contradicted(report)
    return report


def solve(spec, progress=None, **options):
    """Find the minimum-objective design and have the checker judge it.

    Parameters
    ----------
    spec : Spec or str or mapping
    progress : None, bool or callable
        ``None`` or ``False``: quiet; ``True``: one line per exchange round on stdout (as
        ``qftopt solve`` prints them); a callable: called with a dict per round.
    **options
        See :func:`qftopt.synthesis.rounds.solve`.

    Returns
    -------
    Result
        With ``at_box_limits`` filled in (:func:`qftopt.spec.box.at_box_limits`).
    """
    from qftopt.spec.box import at_box_limits
    from qftopt.synthesis.rounds import solve as _solve

    spec = load_spec(spec)
    if progress is True:
        from qftopt.views.text import format_round

        def progress(entry, spec=spec):
            print(format_round(spec, entry), flush=True)
    elif progress is False:
        progress = None
    elif progress is not None and not callable(progress):
        raise SpecError(f"expected True, False, None or a function of one round's dict, got "
                        f"{type(progress).__name__}", "solve.progress", file=spec.file)
    if options.get("certify"):  # a tolerance the certifier refuses is refused before the solve
        from qftopt.certify.run import certification_tolerance

        certification_tolerance(spec)
    result = _solve(spec, progress=progress, **options)
    result.at_box_limits = at_box_limits(spec, result.design)
    return result
