"""The certifier's flags on the command line: ``--certify``, ``--strict``, ``--executor``,
``--max-boxes`` and ``--max-seconds`` of ``qftopt check`` and ``qftopt solve``."""

from __future__ import annotations

import dataclasses
from typing import Mapping

from qftopt.errors import SpecError
from qftopt.spec.format import CertifySettings

COMMAND_LINE = "<command line>"


def add_arguments(parser, per_certification: bool = False) -> None:
    """The certifier's flags on a subcommand's parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    per_certification : bool
        ``qftopt solve``: the budget in boxes is the solve's, over every certification, and the
        command has its own ``--max-seconds`` (the optimizer's).
    """
    parser.add_argument("--strict", action="store_true",
                        help="with --certify: prove every margin ≥ 0 dB, not ≥ −check.tolerance_db")
    parser.add_argument("--executor", metavar="WHERE",
                        help="certification boxes: local (default), local:N, serial, dask://HOST:PORT")
    parser.add_argument("--max-boxes", type=int, default=None,
                        help="certification budget in boxes" + (" over every certification of the solve (default 400000)"
                                                                  if per_certification else ""))
    if not per_certification:
        parser.add_argument("--max-seconds", type=float, default=None, help="certification budget in seconds")


def command_line_settings(spec, args, seconds: bool = True) -> CertifySettings:
    """The spec's ``certify:`` settings with the command line's ``--strict``, ``--max-boxes``,
    ``--executor`` and (with ``seconds``) ``--max-seconds``.

    Parameters
    ----------
    spec : Spec
    args : argparse.Namespace
    seconds : bool
        Whether ``--max-seconds`` is the certifier's (``qftopt check``).

    Returns
    -------
    CertifySettings

    Raises
    ------
    SpecError
        A flag out of range, ``--strict`` without ``--certify``, or a ``check.tolerance_db``
        too large to certify (:func:`qftopt.certify.run.certification_tolerance`).
    """
    from qftopt.certify.run import certification_tolerance

    if args.strict and not args.certify:
        raise SpecError("--strict says what --certify proves: give --certify too", "--strict", file=COMMAND_LINE)
    changes = {}
    if args.strict:
        changes["strict"] = True
    if args.max_boxes is not None:
        if args.max_boxes < 1:
            raise SpecError(f"expected a whole number ≥ 1, got {args.max_boxes}", "--max-boxes", file=COMMAND_LINE)
        changes["max_boxes"] = args.max_boxes
    if seconds and args.max_seconds is not None:
        if not args.max_seconds > 0:
            raise SpecError(f"expected a time > 0 s, got {args.max_seconds:g}", "--max-seconds", file=COMMAND_LINE)
        changes["max_seconds"] = args.max_seconds
    if args.executor is not None:
        if args.executor.startswith("dask://") or args.executor in ("local", "serial") or \
                args.executor.startswith("local:"):
            changes["executor"] = args.executor
        else:
            raise SpecError(f"expected local, local:N, serial or dask://HOST:PORT, got {args.executor!r}",
                            "--executor", file=COMMAND_LINE)
    if args.certify:
        certification_tolerance(spec)
    return dataclasses.replace(spec.certify, **changes)


def certify_report(spec, design: Mapping, report, args) -> None:
    """Certify for the command line (``qftopt check --certify``): the spec's ``certify:``
    settings with the budget and executor of the command line, into ``report.certificate``.

    Parameters
    ----------
    spec : Spec
    design : mapping
    report : CheckReport
        The sampled checker's verdict on ``design``; it receives the certificate (withdrawn
        where it contradicts the verdict, :meth:`qftopt.certify.Certificate.withdraw_if_contradicted`).
    args : argparse.Namespace
    """
    from qftopt.certify import certify

    settings = command_line_settings(spec, args)
    try:
        cert = certify(spec, design, settings, tolerance_db=report.tolerance_db)
    except SpecError as err:
        if args.executor is not None and err.path == "certify.executor":
            raise SpecError(err.message, "--executor", file=COMMAND_LINE) from None
        raise
    report.certificate = cert.withdraw_if_contradicted(report)
