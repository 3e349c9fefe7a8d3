"""The verdict in words, the same wherever a report is shown (text, HTML, notebook, CLI).

A sampled verdict names how many members it judged; only a certificate says *certified*.
"""

from __future__ import annotations


def short_verdict(report) -> str:
    """``CERTIFIED``, ``COUNTEREXAMPLE (certifier)``, ``VERIFIED on N sampled members`` or
    ``NOT VERIFIED on N sampled members``.

    Parameters
    ----------
    report : CheckReport
        Its ``verdict`` (the certificate's when it decided) when it has one.
    """
    verdict = getattr(report, "verdict", None)
    if verdict == "CERTIFIED":
        return "CERTIFIED"
    if verdict == "COUNTEREXAMPLE":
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
