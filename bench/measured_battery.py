"""Solve each problem of ``specs/measured/`` and its rational model; print the comparison table.

    python bench/measured_battery.py [NAME ...]

One ``qftopt.solve`` per spec with the default options; the time is the solve's own
``solve_seconds`` (after loading). The data files are made by ``bench/make_measured.py``.
"""

from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import qftopt  # noqa: E402

PAIRS = {
    # name: (measured spec, model spec)
    "toolbox-2": ("specs/measured/toolbox-2.yaml", "specs/literature/toolbox-2.yaml"),
    "toolbox-2-noisy": ("specs/measured/toolbox-2-noisy.yaml", "specs/literature/toolbox-2.yaml"),
    "toolbox-2-cut": ("specs/measured/toolbox-2-cut.yaml", "specs/literature/toolbox-2.yaml"),
    "unstable": ("specs/measured/unstable.yaml", "specs/literature/unstable.yaml"),
    "fopdt-delay": ("specs/measured/fopdt-delay.yaml", "specs/literature/fopdt-delay.yaml"),
    "paper_frd": ("specs/paper_frd.yaml", None),
    # a rational loop with an exact delay and an open-loop unstable pole, beside the undelayed plant
    "unstable-delay": ("specs/literature/unstable-delay.yaml", "specs/literature/unstable.yaml"),
}


def _row(path: str) -> tuple:
    spec = qftopt.load_spec(path)
    t = time.perf_counter()
    result = qftopt.solve(spec)
    wall = time.perf_counter() - t
    return result.objective, result.status, result.solve_seconds, wall, result.message


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(PAIRS)
    print("| problem | spec | objective | verdict | solve time |")
    print("|---|---|---|---|---|")
    for name in names:
        for path in PAIRS[name]:
            if path is None:
                continue
            objective, status, seconds, _, message = _row(path)
            print(f"| {name} | `{path}` | {objective:.6g} | {status} | {seconds:.1f} s |", flush=True)
            if status != "verified":
                print(f"|  | message | {message} | | |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
