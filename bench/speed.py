"""Speed benchmark: the paper, the Table I box, ``family_10001`` and the reference-free battery.

Usage::

    python bench/speed.py [--runs 5] [--baseline REV ...] [--case paper --case box ...]
                          [--specs dcm-k fopdt ...] [--modes design dense] [--json FILE] [--markdown]

Every solve is a fresh process, so its seconds are whole-process seconds (imports included),
and the CPU time is the process's with its workers (``RUSAGE_CHILDREN``; on a machine shared
with other work it varies less than wall time). With ``--baseline REV`` each revision is
checked out in a temporary git worktree and its runs alternate with this tree's, one run of
each tree after the other, so that the machine's drift falls on every tree alike; the table
then gives this tree's medians over the baseline's (paired ratios). Each solve's result JSON
(``Result.to_dict()``, times left out) is hashed, and the table says whether the trees gave
the same answers. Cases:

- ``paper``: ``qftopt solve specs/paper.yaml --quiet --json FILE``, ``--runs`` times;
- ``box``: the same on ``specs/paper_table_box.yaml`` (2049 members, no design);
- ``family_10001``: ``bench/bench_scale.py``'s ``family_10001`` spec, ``qftopt.solve(spec,
  max_seconds=180)``;
- ``battery``: ``qftopt.solve(spec, mode=MODE, reference_starts=False)`` for every spec of
  ``specs/literature/`` (or ``--specs``) in each of ``--modes``, once per tree: the median and
  the largest per-solve seconds, and the median of the per-solve paired ratios.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

RUNNER = r"""
import json, os, sys, time
tree, case = sys.argv[1], sys.argv[2]
sys.path.insert(0, tree)
sys.path.insert(0, os.path.join(tree, "bench"))
import qftopt
if case == "family_10001":
    import bench_scale
    r = qftopt.solve(bench_scale.build_spec("family_10001"), max_seconds=180)
else:
    r = qftopt.solve(sys.argv[3], mode=sys.argv[4], reference_starts=False)
print(json.dumps(r.to_dict(), default=float))
"""

CLI_CASES = {"paper": "specs/paper.yaml", "box": "specs/paper_table_box.yaml"}
CASES = ["paper", "box", "family_10001", "battery"]


def strip_times(obj):
    """A result's JSON without its seconds (``seconds``, ``solve_seconds``, ``*_seconds``)."""
    if isinstance(obj, dict):
        return {k: strip_times(v) for k, v in obj.items() if k != "seconds" and not k.endswith("_seconds")}
    if isinstance(obj, list):
        return [strip_times(v) for v in obj]
    return obj


def fingerprint(result: dict) -> str:
    """A short hash of the result's JSON, times left out."""
    text = json.dumps(strip_times(result), sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_once(tree: str, case: str, spec: str | None = None, mode: str | None = None) -> dict:
    """One fresh process on ``tree``: wall and CPU seconds, status, objective, the JSON's hash."""
    env = dict(os.environ, PYTHONPATH=tree)
    with tempfile.TemporaryDirectory() as tmp:
        if case in CLI_CASES:
            out_json = os.path.join(tmp, "result.json")
            args = [sys.executable, "-m", "qftopt.cli", "solve", os.path.join(tree, CLI_CASES[case]), "--quiet",
                    "--json", out_json]
        else:
            args = [sys.executable, "-c", RUNNER, tree, case] + ([spec, mode] if spec else [])
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        p = subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if case in CLI_CASES:
            if p.returncode not in (0, 1) or not os.path.exists(out_json):
                raise RuntimeError(f"{case} on {tree}: exit {p.returncode}\n{p.stderr[-2000:]}")
            with open(out_json) as f:
                result = json.load(f)
        else:
            if p.returncode != 0:
                raise RuntimeError(f"{case} {spec or ''} {mode or ''} on {tree}: exit {p.returncode}\n{p.stderr[-2000:]}")
            result = json.loads(p.stdout.strip().splitlines()[-1])
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "solve_s": result.get("solve_seconds"), "status": result["status"],
            "objective": result["objective"], "hash": fingerprint(result)}


def _worktree(rev: str) -> str:
    path = tempfile.mkdtemp(prefix="qftopt-speed-")
    subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-f", path, rev], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return path


def battery_items(specs: list | None, modes: list) -> list:
    """``(spec path relative to a tree, mode)`` of the battery."""
    names = specs or sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(ROOT, "specs", "literature", "*.yaml")))
    return [(os.path.join("specs", "literature", name + ".yaml"), mode) for name in names for mode in modes]


def _median(rows: list, key: str) -> float:
    return statistics.median(r[key] for r in rows)


def summarize(case: str, runs: dict, names: list) -> list:
    """Table rows (dicts) of one case: per tree its medians, and against each baseline its ratios."""
    out = []
    mine = runs[names[0]]
    for name in names:
        rows = runs[name]
        row = {"case": case, "tree": name, "solves": len(rows), "wall_median_s": _median(rows, "wall_s"),
               "cpu_median_s": _median(rows, "cpu_s"), "wall_max_s": max(r["wall_s"] for r in rows),
               "over_15_s": sum(r["wall_s"] > 15.0 for r in rows),
               "result": f"{rows[-1]['status']}, objective {rows[-1]['objective']:.6g}"}
        if name != names[0]:
            row["wall_ratio"] = _median(mine, "wall_s") / row["wall_median_s"]
            row["cpu_ratio"] = _median(mine, "cpu_s") / row["cpu_median_s"]
            row["paired_wall_ratio"] = statistics.median(a["wall_s"] / b["wall_s"] for a, b in zip(mine, rows))
            row["paired_cpu_ratio"] = statistics.median(a["cpu_s"] / b["cpu_s"] for a, b in zip(mine, rows))
            row["same_answers"] = sum(a["hash"] == b["hash"] for a, b in zip(mine, rows))
        out.append(row)
    return out


def markdown(rows: list) -> str:
    """The table of ``docs/benchmarks.md``."""
    lines = ["| case | tree | solves | median wall (s) | median CPU (s) | largest wall (s) | wall > 15 s | "
             "this tree / tree: wall, CPU (paired median) | same JSON | last result |",
             "|---|---|---:|---:|---:|---:|---:|---|---:|---|"]
    for r in rows:
        ratio = (f"{r['wall_ratio']:.3f}, {r['cpu_ratio']:.3f} ({r['paired_wall_ratio']:.3f}, "
                 f"{r['paired_cpu_ratio']:.3f})" if "wall_ratio" in r else "–")
        same = f"{r['same_answers']} of {r['solves']}" if "same_answers" in r else "–"
        lines.append(f"| {r['case']} | {r['tree']} | {r['solves']} | {r['wall_median_s']:.2f} | "
                     f"{r['cpu_median_s']:.2f} | {r['wall_max_s']:.2f} | {r['over_15_s']} | {ratio} | {same} | "
                     f"{r['result']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per tree of paper, box and family_10001")
    parser.add_argument("--baseline", action="append", default=[], help="a revision to compare with (repeatable)")
    parser.add_argument("--case", action="append", choices=CASES, default=None, help="default: all")
    parser.add_argument("--specs", nargs="*", default=None, help="battery spec names (default: specs/literature/*)")
    parser.add_argument("--modes", nargs="*", default=["design", "dense"])
    parser.add_argument("--json", help="write every run here (JSON)")
    parser.add_argument("--markdown", action="store_true", help="print the table as markdown")
    args = parser.parse_args(argv)
    made = [_worktree(rev) for rev in args.baseline]
    trees = [("this tree", ROOT)] + list(zip(args.baseline, made))
    names = [name for name, _ in trees]
    table, raw = [], {}
    try:
        for case in args.case or CASES:
            runs = {name: [] for name in names}
            items = battery_items(args.specs, args.modes) if case == "battery" else [(None, None)] * args.runs
            for spec, mode in items:
                for name, tree in trees:
                    r = run_once(tree, case, spec, mode)
                    r.update(spec=spec, mode=mode)
                    runs[name].append(r)
                    where = f" {os.path.basename(spec)[:-5]} {mode}" if spec else ""
                    print(f"  {case}{where} [{name}]: {r['wall_s']:.2f} s wall, {r['cpu_s']:.2f} s CPU, "
                          f"{r['status']}, {r['objective']:.6g}, {r['hash']}", file=sys.stderr, flush=True)
            rows = summarize(case, runs, names)
            table += rows
            raw[case] = runs
            for r in rows:
                ratio = (f"; this tree / {r['tree']}: {r['wall_ratio']:.3f} wall, {r['cpu_ratio']:.3f} CPU "
                         f"(paired medians {r['paired_wall_ratio']:.3f}, {r['paired_cpu_ratio']:.3f}), same JSON "
                         f"{r['same_answers']} of {r['solves']}" if "wall_ratio" in r else "")
                print(f"{case} [{r['tree']}]: {r['solves']} solves, median {r['wall_median_s']:.2f} s wall, "
                      f"{r['cpu_median_s']:.2f} s CPU, largest {r['wall_max_s']:.2f} s, {r['over_15_s']} over 15 s; "
                      f"{r['result']}{ratio}", flush=True)
    finally:
        for tree in made:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", tree],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if args.markdown:
        print(markdown(table))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"table": table, "runs": raw}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
