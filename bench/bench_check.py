"""Benchmark: where the time of one ``qftopt.check`` goes.

Usage::

    python bench/bench_check.py [SPEC] [--design NAME] [--repeat N]

Checks the design ``--repeat`` times in one process (after one untimed run) and prints the
median of the whole check and of each phase: the dense grid (exact forms, agreement probe,
per-frequency extremes; ``_Dense.add``), the worst-case parameter search, the refinement
between grid points, closed-loop stability (exact poles and the argument-principle sweep),
the design-frequency verdict, and the loop margins (computed in a background thread beside
the rest, so they overlap with it and the phases do not add up to the whole).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import qftopt  # noqa: E402

check_mod = importlib.import_module("qftopt.verify.check")

PHASES = {"dense grid": ("_Dense", "add"), "worst-case search": (None, "_search"),
          "refinement": (None, "_refine"), "stability": (None, "check_stability"),
          "design frequencies": (None, "_design_frequency_margin"), "loop margins (thread)": (None, "_margins_of")}


def _instrument(spent: dict) -> None:
    for label, (cls, name) in PHASES.items():
        owner = getattr(check_mod, cls) if cls else check_mod
        original = getattr(owner, name)

        @functools.wraps(original)
        def timed(*args, _original=original, _label=label, **kwargs):
            t0 = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                spent[_label] = spent.get(_label, 0.0) + time.perf_counter() - t0

        setattr(owner, name, timed)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", nargs="?", default=os.path.join("specs", "paper.yaml"))
    parser.add_argument("--design", default="hand")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    spec = qftopt.load_spec(args.spec)
    design = spec.reference_designs[args.design]
    spent: dict = {}
    _instrument(spent)
    qftopt.check(spec, design)  # warm-up: first-call costs (imports, thread start) not timed
    totals, phases = [], {label: [] for label in PHASES}
    for _ in range(args.repeat):
        spent.clear()
        t0 = time.perf_counter()
        report = qftopt.check(spec, design)
        totals.append(time.perf_counter() - t0)
        for label in PHASES:
            phases[label].append(spent.get(label, 0.0))
    print(f"qftopt.check({args.spec}, {args.design}): median {statistics.median(totals):.3f} s over "
          f"{args.repeat} runs (min {min(totals):.3f} s); {report.members_checked} members, "
          f"{report.grid_points} grid points, verified={report.verified}")
    for label, values in phases.items():
        print(f"  {label:24s} median {statistics.median(values):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
