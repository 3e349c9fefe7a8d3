"""Benchmark: wall time and CPU time of `qftopt.solve`, with and without the reference worker.

Usage::

    python bench/solve_cpu.py [SPEC] [--repeat N]

Runs the solve ``N`` times with ``parallel=True`` and ``N`` times with ``parallel=False``,
alternating, after one warm-up run, and prints per run the wall time (``solve_seconds``) and
the CPU time (user + system, ``resource.getrusage``) of this process and of its worker. The
total CPU time divided by the two cores is the least wall time any scheduling of that work
could reach; the serial runs give the work without the second process.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import qftopt  # noqa: E402


def _cpu(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", nargs="?", default=os.path.join(root, "specs", "paper.yaml"))
    parser.add_argument("--repeat", type=int, default=4)
    args = parser.parse_args(argv)
    spec = qftopt.load_spec(args.spec)
    qftopt.solve(spec, max_rounds=1)  # warm-up: first-call costs stay out of the numbers
    rows = {True: [], False: []}
    for _ in range(args.repeat):
        for parallel in (True, False):
            main0, child0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
            result = qftopt.solve(spec, parallel=parallel)
            main_cpu = _cpu(resource.RUSAGE_SELF) - main0
            worker_cpu = _cpu(resource.RUSAGE_CHILDREN) - child0
            rows[parallel].append((result.solve_seconds, main_cpu, worker_cpu))
            print(f"parallel={parallel!s:5}: wall {result.solve_seconds:.2f} s, CPU main {main_cpu:.2f} s "
                  f"+ worker {worker_cpu:.2f} s = {main_cpu + worker_cpu:.2f} s", flush=True)
    for parallel, runs in rows.items():
        wall = statistics.median(r[0] for r in runs)
        total = [r[1] + r[2] for r in runs]
        print(f"parallel={parallel!s:5}: median wall {wall:.2f} s; total CPU {min(total):.2f}-{max(total):.2f} s "
              f"(median {statistics.median(total):.2f} s), i.e. at least {statistics.median(total) / 2:.2f} s "
              "of wall time on two cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
