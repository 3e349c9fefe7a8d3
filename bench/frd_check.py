"""Check time on measured blocks against the same plants as a rational family.

A DC motor family ``k/(s(s + a))`` on a ``G × G`` parameter grid is checked twice with the same
controller: parametrically, and with ``k/(s + a)`` replaced by its response at the checker's
own grid, written as CSV (one measured member per grid member). Both checks see the same
members and frequencies (no random members, no worst-case search). The figure is the median
wall time of ``--runs`` alternating runs in this process, per member × frequency, and the ratio
measured/rational.

    python bench/frd_check.py [--grid 15] [--runs 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402

import qftopt  # noqa: E402
from qftopt.evaluate.response import frequency_response  # noqa: E402
from qftopt.spec import members as mem  # noqa: E402


def problem(grid: int) -> dict:
    """The parametric spec: a lead-lag gain on ``k/(s(s + a))``, robust stability and disturbance."""
    return {
        "parameters": {"k": {"min": 1, "max": 3}, "a": {"min": 1, "max": 2}},
        "sampling": {"grid": {"k": grid, "a": grid}, "include_nominal": False},
        "tunables": {"K": {"min": 0.01, "max": 1000, "initial": 10, "log": True},
                     "z": {"min": 0.01, "max": 100, "initial": 1}},
        "blocks": {"Pm": "k/(s + a)", "P": "Pm/s", "C": "K*(s + z)/(s/100 + 1)", "L": "C*P",
                   "T": "L/(1 + L)", "S": "1/(1 + L)"},
        "loop": {"L": "L"},
        "specs": [{"name": "rs", "kind": "upper", "expr": "T", "bound": 1.3, "omega": {"min": 0.1, "max": 100}},
                  {"name": "dist", "kind": "upper", "expr": "S", "bound": "s/(s + 2)",
                   "omega": {"min": 0.1, "max": 2}}],
        "objective": "K",
        "check": {"random_members": 0, "worst_case_search": False},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=15)
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    raw = problem(args.grid)
    spec = qftopt.load_spec(raw)
    family = mem.design_members(spec)
    omega = np.union1d(*(item.omega.grid(spec.check.points_per_decade) for item in spec.specs))
    resp = frequency_response(spec, family, {}, {"Pm": spec.blocks["Pm"]}, omega)["Pm"]
    design = {"K": 1.72, "z": 4.3}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "pm.csv")
        with open(path, "w") as fh:
            fh.write("member,omega,real,imag\n")
            for i in range(len(family)):
                fh.writelines(f"m{i},{float(w)!r},{float(v.real)!r},{float(v.imag)!r}\n"
                              for w, v in zip(omega, resp[i]))
        measured = {**raw, "blocks": {**raw["blocks"], "Pm": {"frd": path}}}
        del measured["parameters"], measured["sampling"]
        measured = qftopt.load_spec(measured)
        times = {"rational": [], "measured": []}
        reports = {}
        for name, s in (("rational", spec), ("measured", measured)):
            reports[name] = qftopt.check(s, design)  # warm-up
        for _ in range(args.runs):
            for name, s in (("rational", spec), ("measured", measured)):
                t0 = time.perf_counter()
                qftopt.check(s, design)
                times[name].append(time.perf_counter() - t0)
    n, m = len(family), len(omega)
    print(f"{n} members x {m} frequencies, {args.runs} alternating runs each")
    for name in times:
        med = statistics.median(times[name])
        r = reports[name]
        print(f"  {name:<9} median {med * 1e3:8.1f} ms  = {med / (n * m) * 1e9:7.1f} ns per member x frequency  "
              f"(verified {r.verified}, worst margin {r.worst_margin_db:+.4f} dB, stability {r.stability.method})")
    ratio = statistics.median(times["measured"]) / statistics.median(times["rational"])
    print(f"  ratio measured / rational: {ratio:.2f}")


if __name__ == "__main__":
    main()
