"""The verdict in words, the same wherever a report is shown (text, HTML, notebook, CLI).

A sampled verdict names how many members it judged; only a certificate says *certified*.
"""

from __future__ import annotations


def short_verdict(report) -> str:
    """``CERTIFIED``, ``VERIFIED on N sampled members`` or ``NOT VERIFIED on N sampled members``.

    Parameters
    ----------
    report : CheckReport
        Its ``verdict_level`` (``certified``, ``sampled``, ``none``) when it has one.
    """
    level = getattr(report, "verdict_level", "sampled" if report.verified else "none")
    if level == "certified":
        return "CERTIFIED"
    word = "VERIFIED" if report.verified else "NOT VERIFIED"
    return f"{word} on {report.members_checked} sampled members"
