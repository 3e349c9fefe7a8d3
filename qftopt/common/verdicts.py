"""The verdict in words, the same wherever a report is shown (text, HTML, notebook, CLI).

A sampled verdict names how many members it judged; only a certificate says *certified*, and
it says what it proved (:meth:`qftopt.certify.certificate.Certificate.describe`).
"""

from __future__ import annotations

import enum


class Status(str, enum.Enum):
    """The certifier's answer on a design, a spec or a closed loop.

    The values are the strings of the JSON report: a status equals, hashes and prints as its
    string (``Status.CERTIFIED == "certified"``).
    """

    CERTIFIED = "certified"
    """Proven over the whole parameter box and frequency range."""
    COUNTEREXAMPLE = "counterexample"
    """A member (and a frequency) where the claim fails, re-checked."""
    UNDECIDED = "undecided"
    """Neither: the budget ran out first, or a part cannot be certified."""

    def __str__(self) -> str:
        return self.value

    __hash__ = str.__hash__


def short_verdict(report) -> str:
    """What a certificate proved (``CERTIFIED: every margin ≥ ...``), ``COUNTEREXAMPLE
    (certifier)``, ``VERIFIED on N sampled members`` or ``NOT VERIFIED on N sampled members``.

    Parameters
    ----------
    report : CheckReport
        Its ``verdict`` (the certificate's when it decided) and, when certified, its
        ``certificate``.
    """
    if report.verdict == "CERTIFIED":
        return report.certificate.describe()
    if report.verdict == "COUNTEREXAMPLE":
        return "COUNTEREXAMPLE (certifier)"
    word = "VERIFIED" if report.verified else "NOT VERIFIED"
    return f"{word} on {report.members_checked} sampled members"


def counterexample_text(cx: dict) -> str:
    """A certifier's counterexample in words: what fails, by how much, where, for which member.

    Parameters
    ----------
    cx : dict
        ``parameters``, ``scenario``, ``omega`` (rad/s) and ``margin_db`` with ``spec``, or
        ``pole_real`` (1/s) with ``function`` (:attr:`qftopt.certify.Certificate.counterexample`).
    """
    who = ", ".join(f"{k}={v:.6g}" for k, v in cx["parameters"].items())
    if cx.get("scenario"):
        who = f"{cx['scenario']} {who}".strip()
    if cx.get("margin_db") is not None:
        return f"{cx.get('spec')} {cx['margin_db']:+.3f} dB at {cx['omega']:.6g} rad/s for {who}"
    return f"{cx.get('function')}: closed-loop pole real part {cx['pole_real']:+.4g} 1/s for {who}"
