"""The ``qftopt simulate`` subcommand: the designs on the nonlinear model of the ``simulation:`` section.

``qftopt simulate SPEC --design NAME [--design NAME ...] [--scenario NAME] [--plots DIR] [--json FILE]``

Exit code 0 when the simulations ran (whatever they show); bad input raises
:class:`~qftopt.errors.SpecError` / :class:`~qftopt.errors.OutputError`, which the main
command prints as one line and turns into exit code 2.
"""

from __future__ import annotations

from qftopt.errors import SpecError
from qftopt.common.output import check_output_path

__all__ = ["add_subcommands"]


def _cmd_simulate(args) -> int:
    from qftopt.common.output import write_json
    from qftopt.spec.format import load_spec
    from qftopt.validation import spec_validation

    spec = load_spec(args.spec)
    found = spec_validation(spec)
    if found is None:
        raise SpecError("the spec has no simulation: section (see docs/simulation.md)", "simulation", file=spec.file)
    if not args.design:
        raise SpecError("give a design: --design NAME (repeat for several)", "--design", file="<command line>")
    designs = {}
    for n in args.design:
        if n not in spec.reference_designs:
            known = ", ".join(spec.reference_designs) or "none"
            raise SpecError(f"unknown design {n!r}; reference designs: {known}", "reference_designs", file=spec.file)
        designs[n] = spec.reference_designs[n]
    model, scenarios = found.model, found.section.scenarios
    if args.scenario is not None and args.scenario not in scenarios:
        raise SpecError(f"unknown scenario {args.scenario!r}; scenarios: {', '.join(scenarios)}",
                        "--scenario", file="<command line>")
    if args.plots:
        check_output_path(args.plots, protect=[spec.file], folder=True)
    if args.json:
        check_output_path(args.json, protect=[spec.file])
    results = model.simulate(spec, designs, scenario=args.scenario)
    print(f"qftopt simulate: {args.spec}")
    for line in model.summary_lines(results):
        print(line)
    if args.plots:
        for p in model.write_plots(spec, results, args.plots):
            print(f"wrote {p}")
    if args.json:
        print(f"wrote {write_json(args.json, model.to_dict(spec, results), protect=[spec.file])}")
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``simulate`` to the ``qftopt`` subparsers."""
    p = subparsers.add_parser("simulate", help="run designs on the nonlinear model of the simulation: section "
                                               "(the pneumatic servo) beside the linear loop")
    p.add_argument("spec", help="the spec (YAML file) with a simulation: section")
    p.add_argument("--design", action="append", metavar="NAME", help="a reference design (repeat)")
    p.add_argument("--scenario", metavar="NAME", help="only this scenario of the simulation: section")
    p.add_argument("--plots", metavar="DIR", help="write one figure per design (PNG and SVG) here")
    p.add_argument("--json", metavar="FILE", help="write the figures of merit and diagnostics as JSON")
    p.set_defaults(func=_cmd_simulate)
