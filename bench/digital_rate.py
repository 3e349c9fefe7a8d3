"""The slowest sampling rate at which the paper's specs (11), (12), (14) are still met, by bisection.

At each sampling time ``T`` the paper's spec (``specs/paper.yaml``) is solved as a sampled loop
(Tustin controllers, zero-order hold), the ranges of (11) and (14) ending at
``min(1000, 0.999·π/T)`` rad/s (a sampled loop's frequencies end at π/T). ``T`` counts as *met*
when the solve's answer is ``verified``. The bisection is on ``log T`` between a rate that is
met and one that is not, until they are within ``--rtol`` of each other; each solve is its own
process (whole-process seconds, imports included).

Usage::

    python bench/digital_rate.py                    # bisection between 200 Hz and 20 Hz
    python bench/digital_rate.py --one 0.01         # one solve, its JSON summary on stdout
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def paper_at(T: float) -> dict:
    """The paper's spec sampled every ``T`` seconds (Tustin controllers)."""
    with open(os.path.join(ROOT, "specs", "paper.yaml"), encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    data.pop("simulation", None)
    data.update({"name": f"paper-servo-T{T:.6g}", "sampling_time": T, "discretization": "tustin"})
    top = min(1000.0, 0.999 * math.pi / T)
    for item in data["specs"]:
        item["omega"]["max"] = min(item["omega"]["max"], top)
    return data


def one(T: float) -> dict:
    """Solve at ``T``: the answer, the objective, the worst margin, the CPU and wall seconds."""
    import resource

    import qftopt

    t0 = time.perf_counter()
    r = qftopt.solve(paper_at(T))
    used = resource.getrusage(resource.RUSAGE_SELF)
    return {"T": T, "status": r.status, "objective": r.objective, "design": r.design,
            "worst_margin_db": r.report.worst_margin_db, "wall_s": time.perf_counter() - t0,
            "cpu_s": used.ru_utime + used.ru_stime}


def solve_in_process(T: float) -> dict:
    out = subprocess.run([sys.executable, __file__, "--one", repr(T)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", type=float, help="one solve at this sampling time (s)")
    parser.add_argument("--met", type=float, default=0.005, help="a sampling time (s) at which the specs are met")
    parser.add_argument("--not-met", type=float, default=0.05, help="one at which they are not")
    parser.add_argument("--rtol", type=float, default=0.02, help="stop when the bracket is this narrow (relative)")
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one(args.one)))
        return 0
    lo, hi = args.met, args.not_met
    for T in (lo, hi):
        r = solve_in_process(T)
        print(json.dumps(r), flush=True)
        if (r["status"] == "verified") != (T == lo):
            raise SystemExit(f"the bracket does not hold at T = {T:g} s: {r['status']}")
    while hi / lo > 1 + args.rtol:
        T = math.sqrt(lo * hi)
        r = solve_in_process(T)
        print(json.dumps(r), flush=True)
        if r["status"] == "verified":
            lo = T
        else:
            hi = T
    print(f"slowest rate met: T = {lo:.6g} s ({1 / lo:.4g} Hz); not met at T = {hi:.6g} s ({1 / hi:.4g} Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
