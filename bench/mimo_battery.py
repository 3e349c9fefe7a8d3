"""Check the published controller and solve every spec of ``specs/mimo/`` without it as a start.

Each spec runs as its own process (``python bench/mimo_battery.py --one SPEC``), so the seconds
are whole-process seconds, imports included, as a user running
``qftopt solve SPEC --no-reference-starts`` sees them; the CPU seconds (user + system, the
process and its workers) are printed beside the wall-clock ones, since a shared machine's
wall clock measures its load too.

Usage::

    python bench/mimo_battery.py                    # every spec in specs/mimo/, a Markdown table
    python bench/mimo_battery.py --specs hx-published airc
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FOLDER = os.path.join(ROOT, "specs", "mimo")


def one(path: str) -> dict:
    """The published designs' verdicts and the reference-free solve of one spec."""
    import qftopt

    spec = qftopt.load_spec(path)
    r = qftopt.solve(spec, reference_starts=False)  # the published designs are judged, never started from
    published = {name: {"verified": rep.verified, "stable": rep.stable, "worst_margin_db": rep.worst_margin_db,
                        "objective": obj} for name, (rep, obj) in r.references.items()}
    return {"spec": os.path.basename(path), "status": r.status, "objective": r.objective,
            "worst_margin_db": r.report.worst_margin_db if r.report is not None else None,
            "members_checked": r.report.members_checked if r.report is not None else None,
            "solve_seconds": r.solve_seconds, "published": published, "design": r.design}


def run(path: str) -> dict:
    """:func:`one` in a fresh process, with its wall-clock and CPU seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, __file__, "--one", path], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["wall_seconds"] = wall
    row["cpu_seconds"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return row


def table(rows: list) -> str:
    """The Markdown table of docs/mimo.md."""
    lines = ["| spec | published controller (checked) | qftopt's optimum, reference-free | objective | "
             "time: wall (CPU) |", "|---|---|---|---|---|"]
    for r in rows:
        pub = "; ".join(f"{n}: {'VERIFIED' if p.get('verified') else 'NOT VERIFIED'} ({p.get('worst_margin_db', 0):+.3f} dB"
                        + (f", objective {p['objective']:.4g}" if p.get("objective") is not None else "") + ")"
                        for n, p in r["published"].items()) or "none"
        margin = f", worst margin {r['worst_margin_db']:+.3f} dB" if r["worst_margin_db"] is not None else ""
        lines.append(f"| {r['spec']} | {pub} | {r['status']}{margin} | {r['objective']:.4g} | "
                     f"{r['wall_seconds']:.0f} s ({r['cpu_seconds']:.0f} s) |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--specs", nargs="*", help="spec names (without .yaml) in specs/mimo/")
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one), default=float))
        return 0
    names = args.specs or sorted(f[:-5] for f in os.listdir(FOLDER) if f.endswith(".yaml"))
    rows = []
    for name in names:
        rows.append(run(os.path.join(FOLDER, f"{name}.yaml")))
        print(json.dumps(rows[-1], default=float), file=sys.stderr)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
