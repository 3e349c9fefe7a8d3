"""The ``qftopt plot`` and ``qftopt report`` subcommands, and the entry points ``qftopt solve``
calls for ``--plots DIR`` and ``--report FILE``.

Exit codes follow :mod:`qftopt.cli`: 0 every design verified, 1 some not, and bad input
raises :class:`~qftopt.errors.SpecError` / :class:`~qftopt.errors.OutputError` (printed as
one line, exit 2, by the main command).
"""

from __future__ import annotations

from qftopt.common.verdicts import short_verdict
from qftopt.errors import OutputError, SpecError
from qftopt.common.output import check_output_path
__all__ = ["add_subcommands"]


def _designs(spec, names: list) -> dict:
    if not names:
        raise SpecError("give a design: --design NAME (repeat for several)", "--design", file="<command line>")
    out = {}
    for n in names:
        if n not in spec.reference_designs:
            known = ", ".join(spec.reference_designs) or "none"
            raise SpecError(f"unknown design {n!r}; reference designs: {known}", "reference_designs", file=spec.file)
        out[n] = spec.reference_designs[n]
    return out


def _cmd_plot(args) -> int:
    from qftopt.spec.format import load_spec

    spec = load_spec(args.spec)
    designs = _designs(spec, args.design)
    check_output_path(args.out, protect=[spec.file], folder=True)
    from qftopt.report import analyze_all, make_plots  # matplotlib only when plotting

    analyses = analyze_all(spec, designs)
    for p in make_plots(spec, designs, args.out, analyses=analyses):
        print(p)
    return 0 if all(a["check"].verified for a in analyses.values()) else 1


def _cmd_report(args) -> int:
    from qftopt.spec.format import load_spec

    spec = load_spec(args.spec)
    designs = _designs(spec, args.design)
    if not args.out.lower().endswith((".html", ".htm")):
        raise OutputError(f"{args.out}: expected an .html file name")
    check_output_path(args.out, protect=[spec.file])
    from qftopt.report import analyze_all, write_report

    analyses = analyze_all(spec, designs)
    print(write_report(spec, designs, args.out, analyses=analyses))
    for n, a in analyses.items():
        print(f"  {n}: {short_verdict(a['check'])}, worst margin "
              f"{a['check'].worst_margin_db:+.3f} dB")
    return 0 if all(a["check"].verified for a in analyses.values()) else 1


def add_subcommands(subparsers) -> None:
    """Add ``plot`` and ``report`` to the ``qftopt`` subparsers.

    ``qftopt plot SPEC --design NAME [--design NAME ...] --out DIR`` and
    ``qftopt report SPEC --design NAME [--design NAME ...] --out FILE.html``.
    """
    p = subparsers.add_parser("plot", help="Nichols chart with QFT bounds, closed-loop families, step responses")
    p.add_argument("spec", help="the spec (YAML file)")
    p.add_argument("--design", action="append", metavar="NAME", help="a reference design (repeat)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG and SVG files")
    p.set_defaults(func=_cmd_plot)
    p = subparsers.add_parser("report", help="one self-contained HTML page comparing designs")
    p.add_argument("spec", help="the spec (YAML file)")
    p.add_argument("--design", action="append", metavar="NAME", help="a reference design (repeat)")
    p.add_argument("--out", required=True, metavar="FILE.html", help="the HTML file")
    p.set_defaults(func=_cmd_report)
