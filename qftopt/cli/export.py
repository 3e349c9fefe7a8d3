"""The ``qftopt export`` subcommand: a solve's controllers as they run.

``qftopt export RESULT.json --format c|python|json [--out FILE] [--saturation U_MIN U_MAX]
[--anti-windup back_calculation|clamping]``

``RESULT.json`` is the JSON of ``qftopt solve SPEC --json RESULT.json``: for a sampled spec it holds
the controllers the checker verified in the sampled loop. For a continuous spec the controllers
are discretized afterwards (``--spec SPEC --sampling-time T [--discretization tustin|zoh|matched]
[--prewarp W]``), and the code says that the sampled loop was not verified. Exit code 0; bad input
is one line and exit code 2.
"""

from __future__ import annotations

import json

from qftopt.errors import SpecError

__all__ = ["add_subcommands"]


def _read_result(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise SpecError(f"cannot read the result: {exc.strerror}", file=path) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"not a JSON result of qftopt solve ({exc})", file=path) from None
    if not isinstance(data, dict) or not isinstance(data.get("design"), dict):
        raise SpecError("not a JSON result of qftopt solve: no design", "design", file=path)
    return data


def _cmd_export(args) -> int:
    from qftopt.common.output import check_output_path, write_text
    from qftopt.export import controllers_from_dict, export

    data = _read_result(args.result)
    if args.out:
        check_output_path(args.out, protect=[args.result])
    limits = tuple(args.saturation) if args.saturation else None
    spec, controllers = None, None
    if "discrete_controllers" in data and args.spec is None:
        if args.sampling_time is not None:
            raise SpecError("the result is of a sampled spec: its controllers run at its sampling_time",
                            "--sampling-time", file="<command line>")
        try:
            controllers = controllers_from_dict(data["discrete_controllers"])
        except (KeyError, TypeError, ValueError) as exc:
            raise SpecError(f"the result's discrete_controllers are malformed ({exc})", "discrete_controllers",
                            file=args.result) from None
    else:
        from qftopt.spec.format import load_spec

        source = args.spec or data.get("spec")
        if not source:
            raise SpecError("the result of a continuous spec: give the spec (--spec SPEC) and --sampling-time T",
                            "--spec", file="<command line>")
        spec = load_spec(source)
    text = export(spec, data["design"], args.format, limits, args.anti_windup, args.sampling_time,
                  args.discretization, args.prewarp, controllers)
    if args.out:
        print(f"wrote {write_text(args.out, text, protect=[args.result])}")
    else:
        print(text, end="")
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``export`` to the ``qftopt`` subparsers."""
    p = subparsers.add_parser("export", help="a solve's controllers as difference equations: C, Python or JSON")
    p.add_argument("result", help="the JSON of qftopt solve --json")
    p.add_argument("--format", choices=("c", "python", "json"), default="c", help="the code to write (default c)")
    p.add_argument("--out", metavar="FILE", help="write here instead of printing")
    p.add_argument("--saturation", nargs=2, type=float, metavar=("U_MIN", "U_MAX"),
                   help="limit each controller's output, with anti-windup")
    p.add_argument("--anti-windup", choices=("back_calculation", "clamping"), default="back_calculation",
                   help="with --saturation: back-calculation (default) or clamping")
    p.add_argument("--spec", help="the spec (a continuous result: its controllers are discretized here)")
    p.add_argument("--sampling-time", type=float, default=None, metavar="T",
                   help="a continuous result: discretize at this sampling time (s)")
    p.add_argument("--discretization", choices=("tustin", "zoh", "matched"), default="tustin",
                   help="a continuous result: the map (python-control's sample_system)")
    p.add_argument("--prewarp", type=float, default=None, metavar="W", help="tustin prewarped at W rad/s")
    p.set_defaults(func=_cmd_export)
