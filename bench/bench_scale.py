"""Scale benchmark: wall time and peak memory of `qftopt.check` and `qftopt.solve`.

Usage::

    python bench/bench_scale.py [--repeat N] [--solve-max-seconds S] [--skip-solve-above M]
                                [--out docs/benchmarks.md] [--only CASE ...]

Two sweeps, each case in its own subprocess so that the peak resident
memory of one case is not hidden by an earlier, larger one:

* **family** — the members grow (33, 501, 2049, 10 001), same problem: ``specs/paper.yaml``
  with its ``sampling`` replaced (vertices of the 4-parameter box, or an even parameter grid,
  in both valve scenarios, plus the nominal member) and ``check.random_members: 0``, so the
  checker and the optimizer see exactly that family (plus the few members the checker's
  worst-case search adds). Plus the literal Table I box, ``specs/paper_table_box.yaml``
  (2^11 vertices + nominal = 2049, no feasible design), and that box with 7951 random members
  in the checker (10 000 members).
* **grid** — the dense grid grows: ``specs/paper.yaml`` as published (33 design members +
  2 × 2000 random members in the checker) with ``check.points_per_decade`` 25, 250, 2500, i.e.
  101, 1001 and 10 001 frequencies on each 4-decade spec (51, 501, 5001 on the 2-decade one).

Per case: the median wall time of ``--repeat`` runs in one process (check: the ``hand``
reference design; solve: ``qftopt.solve`` with default options and ``max_seconds``), the rise
of the peak resident set size (``ru_maxrss``) over the level after importing and loading the
spec, and for check the peak of the traced Python/numpy heap (``tracemalloc``, one extra
untimed run). Ratios are to the smallest case of the same sweep, measured in the same run.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from qftopt.common.progress import enabled, progress, status  # noqa: E402

PAPER = os.path.join(ROOT, "specs", "paper.yaml")
BOX = os.path.join(ROOT, "specs", "paper_table_box.yaml")

# name: (sweep, base spec, sampling override or None, check overrides, how it is made)
CASES = {
    "family_33": ("family", PAPER, None, {"random_members": 0},
                  "paper.yaml: 2^4 vertices x 2 scenarios + nominal"),
    "family_501": ("family", PAPER, {"vertices": True, "grid": {"M": 5, "b": 5, "tau_v": 5}},
                   {"random_members": 0}, "paper.yaml: grid M,b,tau_v 5 levels x V1o vertices (250) x 2 scenarios + nominal"),
    "family_2049": ("family", PAPER, {"vertices": True, "grid": {"M": 4, "b": 4, "tau_v": 8, "V1o": 8}},
                    {"random_members": 0}, "paper.yaml: grid 4x4x8x8 (1024) x 2 scenarios + nominal"),
    "family_10001": ("family", PAPER, {"vertices": True, "grid": {"M": 10, "b": 10, "tau_v": 10, "V1o": 5}},
                     {"random_members": 0}, "paper.yaml: grid 10x10x10x5 (5000) x 2 scenarios + nominal"),
    "box_2049": ("family", BOX, None, {"random_members": 0},
                 "paper_table_box.yaml: 2^11 vertices + nominal (infeasible)"),
    "box_10000": ("family", BOX, None, {"random_members": 7951},
                  "paper_table_box.yaml: 2049 design + 7951 random members (checker only)"),
    "grid_101": ("grid", PAPER, None, {"points_per_decade": 25},
                 "paper.yaml as published (33 + 2x2000 random), 25 points/decade"),
    "grid_1001": ("grid", PAPER, None, {"points_per_decade": 250},
                  "paper.yaml as published (33 + 2x2000 random), 250 points/decade"),
    "grid_10001": ("grid", PAPER, None, {"points_per_decade": 2500},
                   "paper.yaml as published (33 + 2x2000 random), 2500 points/decade"),
}
SOLVE_CASES = {"family_33", "family_501", "family_2049", "family_10001", "box_2049",
               "grid_101", "grid_1001", "grid_10001"}


def build_spec(name: str):
    """The spec of one case (a modified copy of the base spec's YAML)."""
    import yaml

    import qftopt

    _, base, sampling, check_over, _ = CASES[name]
    with open(base, encoding="utf-8") as fh:
        raw = yaml.safe_load(fh)
    raw = copy.deepcopy(raw)
    if sampling is not None:
        raw["sampling"] = sampling
    raw["check"] = {**raw.get("check", {}), **check_over}
    raw.pop("simulation", None)
    return qftopt.load_spec(raw)


def _maxrss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def child(name: str, what: str, repeat: int, max_seconds: float) -> dict:
    """Run one case in this process; return its measurements."""
    import qftopt
    from qftopt.spec import members as mem

    spec = build_spec(name)
    design_members = len(mem.design_members(spec))
    rss0 = _maxrss_mb()
    times, out = [], {}
    for _ in range(repeat):
        t0 = time.perf_counter()
        if what == "check":
            r = qftopt.check(spec, spec.reference_designs["hand"])
            out = {"members_checked": r.members_checked, "grid_points": r.grid_points,
                   "verified": r.verified, "worst_margin_db": r.worst_margin_db}
        else:
            r = qftopt.solve(spec, max_seconds=max_seconds)
            out = {"status": r.status, "objective": r.objective, "rounds": len(r.rounds),
                   "members_checked": r.report.members_checked, "grid_points": r.report.grid_points,
                   "nlp_candidates": r.nlp.get("candidates"), "nlp_constraints": r.nlp.get("constraints")}
        times.append(time.perf_counter() - t0)
    out.update(case=name, what=what, design_members=design_members, times=times,
               median_s=statistics.median(times), rss_base_mb=rss0, rss_peak_rise_mb=_maxrss_mb() - rss0)
    if what == "check":
        import tracemalloc

        tracemalloc.start()
        qftopt.check(spec, spec.reference_designs["hand"])
        out["traced_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    return out


def machine() -> str:
    import numpy
    import scipy

    try:
        import casadi
        cas = casadi.__version__
    except ImportError:  # pragma: no cover
        cas = "absent"
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{os.cpu_count()} CPUs ({cpu}), Python {platform.python_version()}, numpy {numpy.__version__}, "
            f"scipy {scipy.__version__}, casadi {cas}, {platform.system()} {platform.release()}")


def table(rows: list) -> str:
    base = {}
    for r in rows:  # the smallest case of each sweep and kind, measured in this run
        key = (CASES[r["case"]][0], r["what"], CASES[r["case"]][1])
        if key not in base:
            base[key] = r
    lines = ["| sweep | case | how it is made | members checked | design members | grid points | "
             "what | median wall (s) | × smallest | peak RSS rise (MB) | traced peak (MB) | result |",
             "|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|---|"]
    for r in rows:
        sweep, _, _, _, how = CASES[r["case"]]
        b = base[(sweep, r["what"], CASES[r["case"]][1])]
        if "error" in r:
            lines.append(f"| {sweep} | {r['case']} | {how} | | | | {r['what']} | — | — | — | — | {r['error']} |")
            continue
        res = (f"verified={r['verified']}, worst {r['worst_margin_db']:+.3f} dB" if r["what"] == "check" else
               f"{r['status']}, Kp={r['objective']:.4g}, {r['rounds']} rounds, NLP {r['nlp_candidates']} samples")
        traced = f"{r['traced_peak_mb']:.0f}" if "traced_peak_mb" in r else "—"
        runs = len(r["times"])
        lines.append(
            f"| {sweep} | {r['case']} | {how} | {r['members_checked']} | {r['design_members']} | {r['grid_points']} | "
            f"{r['what']} | {r['median_s']:.2f} ({runs} run{'s' if runs > 1 else ''}) | "
            f"{r['median_s'] / b['median_s']:.1f} | {r['rss_peak_rise_mb']:.0f} | {traced} | {res} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--solve-repeat", type=int, default=None,
                        help="runs per solve case (default: --repeat)")
    parser.add_argument("--solve-max-seconds", type=float, default=300.0)
    parser.add_argument("--skip-solve", action="append", default=[], help="case names without solve")
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--out", default=os.path.join(ROOT, "docs", "benchmarks.md"))
    parser.add_argument("--child", nargs=2, metavar=("CASE", "WHAT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        name, what = args.child
        repeat = args.repeat if what == "check" else (args.solve_repeat or args.repeat)
        print(json.dumps(child(name, what, repeat, args.solve_max_seconds)))
        return 0

    names = args.only or list(CASES)
    jobs = [(n, "check") for n in names] + [(n, "solve") for n in names
                                             if n in SOLVE_CASES and n not in args.skip_solve]
    rows = []
    t_all = time.perf_counter()
    bar = progress(jobs, "scale benchmark", unit="case")
    for name, what in bar:
        status(bar, f"{what} {name}")
        cmd = [sys.executable, os.path.abspath(__file__), "--child", name, what, "--repeat", str(args.repeat),
               "--solve-max-seconds", str(args.solve_max_seconds)]
        if args.solve_repeat:
            cmd += ["--solve-repeat", str(args.solve_repeat)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            err = (proc.stderr.strip().splitlines() or ["failed"])[-1]
            rows.append({"case": name, "what": what, "error": err})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        if not enabled():  # on a terminal the bar says it; in a log, a line per case
            print(f"[{time.perf_counter() - t0:7.1f} s] {json.dumps(rows[-1])}", file=sys.stderr, flush=True)
    command = "python bench/bench_scale.py " + " ".join(a for a in (argv if argv is not None else sys.argv[1:]))
    md = table(rows)
    print(md)
    text = (
        "# Scale benchmark\n\n"
        f"Command: `{command.strip()}` (total {time.perf_counter() - t_all:.0f} s)\n\n"
        f"Machine: {machine()}\n\n"
        "Medians of wall time per case; each case runs in its own subprocess. *peak RSS rise* is "
        "`ru_maxrss` at the end minus `ru_maxrss` after imports and spec loading; *traced peak* is "
        "the `tracemalloc` peak of one extra untimed check run (numpy buffers included; CasADi/Ipopt "
        "memory is not traced, so solve has RSS only). *× smallest* is the ratio of medians to the "
        "smallest case of the same sweep and base spec, in this run. Check: the `hand` reference "
        "design. Solve: `qftopt.solve` with default options and `max_seconds` "
        f"{args.solve_max_seconds:g}; its time includes the final verdict and the reference designs' "
        "checks with the spec's `check` settings.\n\n" + md + "\n\n"
        "Raw measurements (JSON lines):\n\n```\n" + "\n".join(json.dumps(r) for r in rows) + "\n```\n"
    )
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
