"""Command-line interface: a thin layer over the public API.

Exit codes: 0 verified (with ``--certify``: certified), 1 not verified (a design-mode answer met at
the design frequencies only included), not certified, no design found or infeasible, 2 bad input
or unwritable output.
"""

from __future__ import annotations

import argparse
import sys

from qftopt.cli import certify as cli_certify
from qftopt.cli.certify import certify_report, command_line_settings
from qftopt.errors import OutputError, QftoptError, SpecError

EXIT_VERIFIED, EXIT_NOT_VERIFIED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's own convention)
        self.exit(EXIT_BAD_INPUT, f"qftopt: {message}\n")


def _parse_sets(items: list[str]) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise SpecError(f"expected NAME=VALUE, got {item!r}", "--set", file="<command line>")
        name, value = item.split("=", 1)
        out[name.strip()] = value.strip()
    return out


def _design_from_args(spec, args) -> tuple[str, dict]:
    """The design of ``--design NAME`` with the values of ``--set NAME=VALUE`` over it."""
    base, name = {}, "--set"
    if args.design:
        if args.design not in spec.reference_designs:
            known = ", ".join(spec.reference_designs) or "none"
            raise SpecError(f"unknown design {args.design!r}; reference designs: {known}",
                            "reference_designs", file=spec.file)
        base, name = dict(spec.reference_designs[args.design]), args.design
        if not args.set:
            return name, spec.reference_designs[args.design]
    if args.set:
        values = {**base, **_parse_sets(args.set)}
        if args.design:
            name = f"{args.design} with " + ", ".join(args.set)
        try:
            return name, spec.validate_design(values, "--set")
        except SpecError as err:
            raise err.with_file("<command line>") from None
    raise SpecError("give a design: --design NAME, --set NAME=VALUE ..., or both (--set over the named design)",
                    "--design", file="<command line>")


def _certifiable(spec, args) -> None:
    """Refuse ``--certify`` at once where the certifier cannot prove (measured data)."""
    if (getattr(args, "certify", False) or getattr(args, "strict", False)) and spec.measured:
        from qftopt.certify.run import MEASURED_NOTE

        raise SpecError(MEASURED_NOTE, "--certify", file="<command line>")


def _cmd_check(args) -> int:
    from qftopt.verify.check import check
    from qftopt.common.output import write_json
    from qftopt.spec.format import load_spec
    from qftopt.views.text import format_report

    spec = load_spec(args.spec)
    _check_output_paths(args, spec)
    name, design = _design_from_args(spec, args)
    _certifiable(spec, args)
    if args.certify or args.strict:
        command_line_settings(spec, args)  # bad flags before the work
    report = check(spec, design)
    if args.certify:
        certify_report(spec, design, report, args)
    if args.json:
        data = report.to_dict()
        if spec.notes:  # ranges cut to measured data, frequencies moved: what the text's note lines say
            data["notes"] = list(spec.notes)
        write_json(args.json, data, protect=[args.spec])
    print(format_report(spec, report, f"qftopt check: {args.spec}, design {name!r}"))  # with the certificate
    if report.certificate is not None:
        return EXIT_VERIFIED if report.certificate.status == "certified" else EXIT_NOT_VERIFIED
    return EXIT_VERIFIED if report.verified else EXIT_NOT_VERIFIED


def _cmd_solve(args) -> int:
    import qftopt
    from qftopt.common.output import write_json
    from qftopt.spec.format import load_spec
    from qftopt.views.text import format_round, format_solve

    spec = load_spec(args.spec)
    _check_output_paths(args, spec)
    if args.plots or args.report:  # the Nichols views need a controller and a plant: say so before the solve
        from qftopt.views.settings import require_loop, resolve

        require_loop(spec, resolve(spec))
    progress = None if args.quiet else (lambda entry: print(format_round(spec, entry), flush=True))
    certify_settings = None
    _certifiable(spec, args)
    if args.certify or args.strict:
        if args.max_boxes is not None and args.max_boxes < 1:
            raise SpecError(f"expected a whole number ≥ 1, got {args.max_boxes}", "--max-boxes", file="<command line>")
        # --max-boxes is the solve's budget over every certification (certify_boxes below)
        certify_settings = command_line_settings(spec, argparse.Namespace(**{**vars(args), "max_boxes": None}),
                                                 seconds=False)
        if (args.mode or spec.solve.get("mode") or "dense") == "design":
            raise SpecError("--certify proves the dense range: it does not apply to --mode design", "--certify",
                            file="<command line>")
    result = qftopt.solve(spec, starts=args.starts, seed=args.seed, max_seconds=args.max_seconds,
                          progress=progress, mode=args.mode,
                          reference_starts=False if args.no_reference_starts else None,
                          certify=True if args.certify else None, certify_settings=certify_settings,
                          certify_boxes=args.max_boxes)
    print(format_solve(spec, result), flush=True)
    data = result.to_dict()
    if spec.notes:
        data["notes"] = list(spec.notes)
    if args.json:  # the result first: nothing after this can lose it
        write_json(args.json, data, protect=[args.spec])
    if args.plots or args.report or args.json:
        from qftopt.report import analyze_all, make_plots, write_report

        name = "least_violation" if result.status in ("infeasible", "not_found") else "optimum"
        designs = {name: result.design, **spec.reference_designs}
        reports = {name: result.report, **{n: r for n, (r, _) in result.references.items()}}
        wanted = designs if (args.plots or args.report) else {name: result.design}
        try:
            views = bool(args.plots or args.report)  # else the JSON only: no Nichols-chart data
            analyses = analyze_all(spec, wanted, reports, bounds=views, quiet=args.quiet)
        except SpecError:
            if args.plots or args.report:
                raise
            analyses = {name: {}}  # the views do not apply to this spec; the JSON goes without them
        pre = analyses[name].get("prefilter")
        if pre is not None:
            data["prefilter"] = pre.to_dict()
            checked = analyses[name].get("prefilter_check")
            if checked is not None:  # absolute tracking |T_L| <= |F T| <= |T_U|, by the checker
                data["prefilter"]["verified"] = checked.verified
                data["prefilter"]["worst_margin_db"] = checked.worst_margin_db
        if analyses[name].get("time") is not None:
            data["time_domain"] = analyses[name]["time"]
        if args.json and ("prefilter" in data or "time_domain" in data):
            write_json(args.json, data, protect=[args.spec])
        if args.plots or args.report:  # every figure drawn once (files and page), with the simulations
            from qftopt.report import render_outputs

            out = render_outputs(spec, designs, analyses, formats=("png", "svg") if args.plots else ("png",),
                                 simulation=bool(args.report), quiet=args.quiet)
        if args.plots:
            for path in make_plots(spec, designs, args.plots, analyses=analyses, figures=out["figures"]):
                print(f"wrote {path}")
        if args.report:
            extra = {"status": result.status, "solve time": f"{result.solve_seconds:.2f} s",
                     "rounds": len(result.rounds)}
            page = write_report(spec, designs, args.report, optimum_name=name, extra=extra, analyses=analyses,
                                simulation=out["simulation"], figures=out["figures"],
                                simulation_images=out["simulation_images"])
            print(f"wrote {page}")
    return solve_exit_code(result.status, bool(args.certify))


def solve_exit_code(status: str, certify: bool = False) -> int:
    """The exit code of ``qftopt solve`` for an answer's ``status`` (``docs/spec.md``): 0 for
    ``verified`` and ``certified`` (with ``--certify``, ``certified`` only), 1 otherwise (a
    design-mode answer met at the design frequencies only fails the dense range)."""
    if certify:
        return EXIT_VERIFIED if status == "certified" else EXIT_NOT_VERIFIED
    return EXIT_VERIFIED if status in ("verified", "certified") else EXIT_NOT_VERIFIED


def _check_output_paths(args, spec) -> None:
    """Fail before the work if an output path is an input, a folder, or cannot be written."""
    from qftopt.common.output import check_output_path

    for path in (getattr(args, "json", None), getattr(args, "report", None)):
        if path:
            check_output_path(path, protect=[spec.file])
    if getattr(args, "plots", None):
        check_output_path(args.plots, protect=[spec.file], folder=True)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``qftopt``."""
    parser = _Parser(prog="qftopt", description="Robust QFT controller synthesis by optimization.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True
    p = sub.add_parser("check", help="judge one design against every spec and member")
    p.add_argument("spec", help="the spec (YAML file)")
    p.add_argument("--design", help="a reference design named in the spec")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a tunable value (repeat); with --design, over that design's values")
    p.add_argument("--json", metavar="FILE", help="write the report as JSON")
    p.add_argument("--certify", action="store_true",
                   help="also prove the specs and stability over the whole box and frequency range (exit 0 only if certified)")
    cli_certify.add_arguments(p)
    p.set_defaults(func=_cmd_check)
    p = sub.add_parser("solve", help="find the minimum-objective design and verify it")
    p.add_argument("spec", help="the spec (YAML file)")
    p.add_argument("--json", metavar="FILE", help="write the result as JSON")
    p.add_argument("--starts", type=int, default=None, help="number of seeded random starts")
    p.add_argument("--seed", type=int, default=None, help="seed of the random starts")
    p.add_argument("--max-seconds", type=float, default=None, help="time limit of the optimizer")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--mode", choices=("dense", "design"), default=None,
                   help="dense (default): verified on the dense range; design: each spec at its design frequencies")
    p.add_argument("--no-reference-starts", action="store_true",
                   help="judge the spec's reference designs only; never start from them or return one")
    p.add_argument("--certify", action="store_true",
                   help="certify the optimum over the whole box and frequency range, re-solving on counterexamples "
                        "(exit 0 only if certified)")
    cli_certify.add_arguments(p, per_certification=True)
    p.add_argument("--plots", metavar="DIR", help="write Nichols charts, closed-loop families and steps here")
    p.add_argument("--report", metavar="FILE", help="write a self-contained HTML report")
    p.set_defaults(func=_cmd_solve)
    from qftopt.cli import measure as cli_measure
    from qftopt.cli import simulate as cli_simulate
    from qftopt.cli import views as cli_views

    cli_views.add_subcommands(sub)
    cli_simulate.add_subcommands(sub)
    cli_measure.add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qftopt`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (SpecError, OutputError) as err:
        print(f"qftopt: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("qftopt: interrupted", file=sys.stderr)
        return 130
    except QftoptError as err:
        print(f"qftopt: error: {err}", file=sys.stderr)
        return EXIT_NOT_VERIFIED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
