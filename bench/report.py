"""Time of the paper's solve with every view: ``qftopt solve SPEC --quiet --plots DIR --report FILE``.

Each run is a fresh process, as a user starts it. With ``--baseline REV`` the same command runs
from a checkout of that git revision too, alternating with the working tree (so both see the
same machine load); the figures are the medians of wall and CPU time (user + system, the
process and its workers) and the ratio working tree / baseline. ``--phases`` times, in one
more process per tree, the stages one after the other: imports, solve, the designs' analyses
(bounds, prefilter, steps), the figures and simulations, writing. ``--parts`` times, ``--runs``
times per tree in alternating processes, two pieces after a warm-up in the same process: the 17
nonlinear runs of the paper's optimum (``simulate_design``, fitted prefilter) and its QFT bounds
(``compute_bounds``).

    python bench/report.py [--runs 5] [--baseline REV] [--phases] [--parts] [--spec specs/paper.yaml]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

PHASES = r'''
import os, resource, sys, tempfile, time
t0 = time.perf_counter()
def cpu():
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime
last = [t0, 0.0]
def mark(name):
    now, c = time.perf_counter(), cpu()
    print(f"{name}\t{now - last[0]:.3f}\t{c - last[1]:.3f}", flush=True)
    last[0], last[1] = now, c
import qftopt
from qftopt.synthesis.rounds import solve
from qftopt.report import analyze_all, make_plots, render_outputs, write_report
mark("imports")
spec = qftopt.load_spec(sys.argv[1])
result = solve(spec)
mark("solve")
designs = {"optimum": result.design, **spec.reference_designs}
reports = {"optimum": result.report, **{n: r for n, (r, _) in result.references.items()}}
analyses = analyze_all(spec, designs, reports, quiet=True)
mark("analyses")
out = render_outputs(spec, designs, analyses, formats=("png", "svg"), simulation=True, quiet=True)
mark("figures and simulations")
d = tempfile.mkdtemp()
make_plots(spec, designs, os.path.join(d, "plots"), analyses=analyses, figures=out["figures"])
write_report(spec, designs, os.path.join(d, "r.html"), optimum_name="optimum", analyses=analyses,
             simulation=out["simulation"], figures=out["figures"], simulation_images=out["simulation_images"])
mark("writing")
'''

PARTS = r'''
import sys, time
import qftopt
from qftopt.servo import simulation as sr
from qftopt.servo.section import parse_simulation
from qftopt.views import bounds as bd, prefilter as pf
from qftopt.views.settings import resolve
spec = qftopt.load_spec(sys.argv[1])
d = {"Kp": 14.5588, "Ki": 22.26, "K_PL": 8.941e-07, "tau_HP": 0.03339}  # the optimum, as printed by solve
sim = parse_simulation(spec)
pre = pf.fit_prefilter(spec, d, resolve(spec, None))
sr.simulate_design(spec, d, "optimum", next(iter(sim.scenarios)), pre, sim, None, quiet=True)
t = time.perf_counter(); sr.simulate_design(spec, d, "optimum", None, pre, sim, None, quiet=True)
a = time.perf_counter() - t
bd.compute_bounds(spec, spec.reference_designs["hand"])
t = time.perf_counter(); bd.compute_bounds(spec, d); b = time.perf_counter() - t
print(f"{a:.4f}\t{b:.4f}")
'''


def checkout(rev: str) -> str:
    """A temporary worktree of ``rev`` (removed at exit by the caller)."""
    path = tempfile.mkdtemp(prefix="qftopt-baseline-")
    subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-f", path, rev], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return path


def run_once(tree: str, spec: str) -> tuple:
    """Wall and CPU seconds of one whole-process solve with every view, from ``tree``."""
    out = tempfile.mkdtemp()
    env = dict(os.environ, PYTHONPATH=tree)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", os.path.join(tree, spec), "--quiet",
                    "--plots", os.path.join(out, "plots"), "--report", os.path.join(out, "report.html")],
                   cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    shutil.rmtree(out, ignore_errors=True)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def phases(tree: str, spec: str) -> list:
    """(stage, wall s, CPU s) of the stages in one process from ``tree``."""
    env = dict(os.environ, PYTHONPATH=tree)
    p = subprocess.run([sys.executable, "-c", PHASES, os.path.join(tree, spec)], cwd=tree, env=env, check=True,
                       capture_output=True, text=True)
    return [(a, float(b), float(c)) for a, b, c in (line.split("\t") for line in p.stdout.splitlines())]


def parts(tree: str, spec: str) -> tuple:
    """Seconds of the optimum's nonlinear runs and of its QFT bounds, in one process from ``tree``."""
    env = dict(os.environ, PYTHONPATH=tree)
    p = subprocess.run([sys.executable, "-c", PARTS, os.path.join(tree, spec)], cwd=tree, env=env, check=True,
                       capture_output=True, text=True)
    a, b = p.stdout.split()
    return float(a), float(b)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--baseline", metavar="REV", help="a git revision to time beside the working tree")
    ap.add_argument("--phases", action="store_true", help="also time the stages, once per tree")
    ap.add_argument("--parts", action="store_true", help="also time the nonlinear runs and the bounds alone")
    ap.add_argument("--spec", default="specs/paper.yaml")
    args = ap.parse_args(argv)
    trees = {"working tree": os.path.abspath(ROOT)}
    if args.baseline:
        trees[f"baseline {args.baseline}"] = checkout(args.baseline)
    try:
        times: dict = {k: [] for k in trees}
        for i in range(args.runs):
            for name, tree in trees.items():
                times[name].append(run_once(tree, args.spec))
                print(f"run {i + 1}/{args.runs} {name}: {times[name][-1][0]:.2f} s wall, "
                      f"{times[name][-1][1]:.2f} s CPU", file=sys.stderr, flush=True)
        med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
        print(f"| tree | median wall (s) | median CPU (s) | runs |\n|---|---|---|---|")
        for k, (w, c) in med.items():
            print(f"| {k} | {w:.2f} | {c:.2f} | {args.runs} |")
        if args.baseline:
            (w0, c0), (w1, c1) = med["working tree"], med[f"baseline {args.baseline}"]
            print(f"\nratio working tree / baseline: wall {w0 / w1:.2f}, CPU {c0 / c1:.2f}")
        if args.parts:
            got: dict = {k: [] for k in trees}
            for _ in range(args.runs):
                for name, tree in trees.items():
                    got[name].append(parts(tree, args.spec))
            print(f"\n| tree | 17 nonlinear runs, median (s) | QFT bounds, median (s) | runs |\n|---|---|---|---|")
            for k, v in got.items():
                print(f"| {k} | {statistics.median(a for a, _ in v):.2f} | {statistics.median(b for _, b in v):.2f} "
                      f"| {len(v)} |")
            if args.baseline:
                new, old = got["working tree"], got[f"baseline {args.baseline}"]
                print(f"\nratio working tree / baseline: nonlinear runs "
                      f"{statistics.median(a for a, _ in new) / statistics.median(a for a, _ in old):.2f}, bounds "
                      f"{statistics.median(b for _, b in new) / statistics.median(b for _, b in old):.2f}")
        if args.phases:
            for name, tree in trees.items():
                print(f"\n{name}, stages:\n| stage | wall (s) | CPU (s) |\n|---|---|---|")
                for stage, w, c in phases(tree, args.spec):
                    print(f"| {stage} | {w:.2f} | {c:.2f} |")
    finally:
        for name, tree in trees.items():
            if name != "working tree":
                subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", tree],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
