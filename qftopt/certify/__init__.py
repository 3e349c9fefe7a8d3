"""The certifier: a proof over the continuous parameter box and frequency range, or a counterexample.

A third opinion beside the optimizer and the sampled checker, sharing only the spec loader and
the expression parser: :func:`certify` bounds every spec's worst margin from below by branch
and bound with interval enclosures (:mod:`~qftopt.certify.intervals`,
:mod:`~qftopt.certify.jets`, :mod:`~qftopt.certify.enclose`, :mod:`~qftopt.certify.branch`),
proves robust stability by zero exclusion (:mod:`~qftopt.certify.stability`) on exact
characteristic polynomials (:mod:`~qftopt.certify.polynomial`), and runs the boxes through an
executor (:mod:`~qftopt.certify.executor`). Every search is a contractor, a bisector
(:mod:`~qftopt.certify.bisect`) and one box queue (:mod:`~qftopt.certify.search`); the answer
is a :class:`Certificate` (:mod:`~qftopt.certify.certificate`). See ``docs/certification.md``.
"""

from qftopt.certify.certificate import Certificate
from qftopt.certify.run import certify

__all__ = ["Certificate", "certify"]
