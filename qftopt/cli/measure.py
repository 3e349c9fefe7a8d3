"""The ``qftopt measure`` subcommand: simulated FRD measurements of a nonlinear model.

``qftopt measure SPEC --out DIR [--model NAME] [--points-per-decade N] [--omega-min W]
[--omega-max W] [--noise-x M] [--noise-p PA] [--seed N] [--kp KP] [--positions X ...]
[--masses M ...] [--loads F ...] [--workers N] [--force] [--quiet]``

The model is ``--model``, else the one the spec's ``simulation:`` section names
(:func:`qftopt.validation.measuring_model`); the pneumatic servo is the one that can be
measured, and its options are the experiment's (``docs/measurement.md``). It writes
``Px.csv``, ``Pp.csv``, ``Pdx.csv`` and ``Pdp.csv`` (``member,omega,real,imag``) into ``DIR``.
An existing file is never replaced without ``--force``; that, an unknown model, and any other
bad input, is one line on stderr and exit code 2 (raised as
:class:`~qftopt.errors.OutputError` / :class:`~qftopt.errors.SpecError` for the main command).
"""

from __future__ import annotations

import shlex

from qftopt.common.output import check_output_path
from qftopt.errors import SpecError

__all__ = ["add_subcommands"]

_CMDLINE = "<command line>"


def _command(args) -> str:
    """The command that reproduces this run (every setting spelled out)."""
    words = ["qftopt", "measure", args.spec, "--out", args.out]
    if args.model is not None:
        words += ["--model", args.model]
    words += ["--points-per-decade", str(args.points_per_decade)]
    for flag, value in (("--omega-min", args.omega_min), ("--omega-max", args.omega_max)):
        if value is not None:
            words += [flag, f"{value:g}"]
    words += ["--noise-x", f"{args.noise_x:g}", "--noise-p", f"{args.noise_p:g}", "--seed", str(args.seed),
              "--kp", f"{args.kp:g}"]
    for flag, values in (("--positions", args.positions), ("--masses", args.masses), ("--loads", args.loads)):
        if values is not None:
            words += [flag] + [f"{v:g}" for v in values]
    return shlex.join(words)


def _validate(args) -> None:
    if args.points_per_decade < 1:
        raise SpecError(f"expected a whole number >= 1, got {args.points_per_decade}", "--points-per-decade",
                        file=_CMDLINE)
    for flag, value in (("--noise-x", args.noise_x), ("--noise-p", args.noise_p)):
        if not value >= 0 or value == float("inf"):
            raise SpecError(f"expected a standard deviation >= 0, got {value:g}", flag, file=_CMDLINE)
    if args.seed < 0:
        raise SpecError(f"expected a whole number >= 0, got {args.seed}", "--seed", file=_CMDLINE)
    if not args.kp > 0 or args.kp == float("inf"):
        raise SpecError(f"expected a positive gain (V/m), got {args.kp:g}", "--kp", file=_CMDLINE)
    if args.workers is not None and args.workers < 1:
        raise SpecError(f"expected a whole number >= 1, got {args.workers}", "--workers", file=_CMDLINE)


def _options(args) -> dict:
    """The experiment's settings, by name (:meth:`qftopt.validation.NonlinearModel.measure_files`)."""
    return {k: getattr(args, k) for k in ("points_per_decade", "omega_min", "omega_max", "noise_x", "noise_p",
                                          "seed", "kp", "positions", "masses", "loads")}


def _cmd_measure(args) -> int:
    from qftopt.spec.format import load_spec
    from qftopt.validation import measuring_model

    _validate(args)
    spec = load_spec(args.spec)
    model = measuring_model(spec, args.model, file=_CMDLINE)
    check_output_path(args.out, protect=[spec.file], folder=True)
    try:
        lines = model.measure_files(spec, args.out, _options(args), command=_command(args), force=args.force,
                                    quiet=args.quiet, workers=args.workers)
    except SpecError as err:
        if err.path.startswith("--"):  # an option of this command
            raise err.with_file(_CMDLINE) from None
        raise
    print(f"qftopt measure: {args.spec}: {lines[0]}")
    for line in lines[1:]:
        print(line)
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``measure`` to the ``qftopt`` subparsers."""
    p = subparsers.add_parser("measure", help="simulated stepped-sine FRD measurements of a nonlinear model "
                                              "(the pneumatic servo)")
    p.add_argument("spec", help="the spec (YAML file) with a simulation: section")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for Px.csv, Pp.csv, Pdx.csv, Pdp.csv")
    p.add_argument("--model", default=None, metavar="NAME",
                   help="the model measured (default: the spec's simulation.model; only 'pneumatic' can be measured)")
    p.add_argument("--points-per-decade", type=int, default=12, metavar="N", help="frequencies per decade (12)")
    p.add_argument("--omega-min", type=float, default=None, metavar="W",
                   help="lowest frequency, rad/s (default: the spec's lowest)")
    p.add_argument("--omega-max", type=float, default=None, metavar="W",
                   help="highest frequency, rad/s (default: the spec's highest)")
    p.add_argument("--noise-x", type=float, default=1.0e-6, metavar="M",
                   help="sd of the position sensor noise per sample, m (1e-6)")
    p.add_argument("--noise-p", type=float, default=100.0, metavar="PA",
                   help="sd of the load-pressure sensor noise per sample, Pa (100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise (0)")
    p.add_argument("--kp", type=float, default=5.0, metavar="KP", help="gain of the holding position loop, V/m (5)")
    p.add_argument("--positions", type=float, nargs="+", metavar="X",
                   help="piston positions, m from mid-stroke (default -0.1 0 0.1); the nominal member "
                        "(mid-stroke, nominal mass, no load) is always measured too")
    p.add_argument("--masses", type=float, nargs="+", metavar="M", help="moving masses, kg (default: the spec's M min, max)")
    p.add_argument("--loads", type=float, nargs="+", metavar="F", help="static loads, N (default 0: centred valve)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="worker processes (default: one per core)")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_measure)
