"""Paired solve timings of this working tree against other revisions, each run a fresh process.

Usage::

    python bench/paired.py --runs 5 --baseline e41a8e2 [--baseline REV ...] [--case box] [--case scale_10001]

The cases run in turn, the trees alternating within each run (this tree first, then each
baseline), so that the machine's drift falls on every tree alike. Per case and tree it prints
the median whole-process wall time, the median solve time (``qftopt.solve`` alone, after
imports and spec loading), the median CPU time of the process and its workers, and their
ratios to each baseline (on a machine shared with other work, CPU time varies less than wall
time), and the result of the last run
(status, objective, largest violation or worst margin). Cases:

- ``box``: ``qftopt solve specs/paper_table_box.yaml --quiet`` (2049 design members, no design),
  its ``solve time`` line as the solve time;
- ``paper``: ``qftopt solve specs/paper.yaml --quiet``, the same;
- ``scale_10001``: the scale benchmark's ``family_10001`` solve (``bench/bench_scale.py``; its
  ``max_seconds`` 180), in a process of its own.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCALE = r"""
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
sys.path.insert(0, os.path.join(sys.argv[1], "bench"))
import qftopt
import bench_scale
spec = bench_scale.build_spec("family_10001")
t = time.perf_counter()
r = qftopt.solve(spec, max_seconds=180)
print(json.dumps({"solve_s": time.perf_counter() - t, "status": r.status, "objective": r.objective,
                  "worst_margin_db": r.report.worst_margin_db}))
"""

CASES = {"box": "specs/paper_table_box.yaml", "paper": "specs/paper.yaml", "scale_10001": None}


def _worktree(rev: str) -> str:
    path = tempfile.mkdtemp(prefix="qftopt-paired-")
    subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-f", path, rev], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return path


def run_once(tree: str, case: str) -> dict:
    """One fresh process of ``case`` on ``tree``: whole-process wall time, the solve's own, the result."""
    spec = CASES[case]
    env = dict(os.environ, PYTHONPATH=tree)
    if spec is None:
        args = [sys.executable, "-c", SCALE, tree]
    else:
        args = [sys.executable, "-m", "qftopt.cli", "solve", os.path.join(tree, spec), "--quiet"]
    t, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True)
    wall, after = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = p.stdout.strip().splitlines()
    if spec is None:
        out = json.loads(lines[-1])
        out["result"] = (f"{out['status']}, objective {out['objective']:.6g}, "
                         f"worst margin {out['worst_margin_db']:+.4f} dB")
    else:  # the text report: its solve time and the comparison row of the answer
        if p.returncode not in (0, 1):
            raise RuntimeError(p.stderr)
        timing = next(line for line in lines if line.startswith("solve time "))
        out = {"solve_s": float(timing.split()[2])}
        row = lines[next(i for i, line in enumerate(lines) if line.startswith("comparison")) + 2]
        out["result"] = f"exit {p.returncode}, " + " ".join(row.split())
    out["wall_s"] = wall
    out["cpu_s"] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)  # with its workers
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--baseline", action="append", default=[], help="a revision to compare with (repeatable)")
    parser.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    args = parser.parse_args(argv)
    cases = args.case or ["box", "scale_10001"]
    made = [_worktree(rev) for rev in args.baseline]
    trees = [("this tree", ROOT)] + list(zip(args.baseline, made))
    try:
        for case in cases:
            runs = {name: [] for name, _ in trees}
            for _ in range(args.runs):
                for name, tree in trees:
                    runs[name].append(run_once(tree, case))
            print(f"{case}: {args.runs} alternating runs per tree")
            med = {name: tuple(statistics.median(r[k] for r in rs) for k in ("wall_s", "solve_s", "cpu_s"))
                   for name, rs in runs.items()}
            for name, rs in runs.items():
                last = rs[-1]
                walls = ", ".join(f"{r['wall_s']:.2f}" for r in rs)
                line = (f"  {name:>10}: whole process median {med[name][0]:.2f} s ({walls}); solve median "
                        f"{med[name][1]:.2f} s; CPU median {med[name][2]:.2f} s; {last['result']}")
                if name != "this tree":
                    line += (f"; this tree / {name}: {med['this tree'][0] / med[name][0]:.3f} whole process, "
                             f"{med['this tree'][1] / med[name][1]:.3f} solve, "
                             f"{med['this tree'][2] / med[name][2]:.3f} CPU")
                print(line, flush=True)
    finally:
        for tree in made:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", tree],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
