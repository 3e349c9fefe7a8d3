"""Solve every spec of the literature battery in both modes and write docs/literature.md.

Each solve runs as its own process (``python bench/literature.py --one SPEC MODE``), so the
seconds in the table are whole-process seconds, imports included, as a user running
``qftopt solve SPEC --mode MODE`` sees them.

Usage::

    python bench/literature.py                      # every spec in specs/literature/, both modes
    python bench/literature.py --specs dcm-k unstable --out /tmp/lit.md
    python bench/literature.py --no-reference-starts   # as a user without reference designs

The two runs keep tables of their own in docs/literature.md; ``bench/compare_battery.py``
compares a run without reference starts with the best gain known.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FOLDER = os.path.join(ROOT, "specs", "literature")


def one(path: str, mode: str, reference_starts: bool = True) -> dict:
    """Solve one spec in one mode; the fields of a table row."""
    import qftopt

    spec = qftopt.load_spec(path)
    r = qftopt.solve(spec, mode=mode, reference_starts=reference_starts)
    refs = {name: {"objective": obj, "verified": rep.verified, "stable": rep.stable,
                   "design_frequency_verdict": rep.design_frequency_verdict,
                   "design_frequency_margin_db": rep.design_frequency_margin_db,
                   "worst_margin_db": rep.worst_margin_db}
            for name, (rep, obj) in r.references.items()}
    return {"spec": os.path.basename(path), "mode": mode, "status": r.status, "objective": r.objective,
            "design": r.design, "verified": r.verified, "stable": r.stable,
            "design_frequency_verdict": r.report.design_frequency_verdict,
            "design_frequency_margin_db": r.report.design_frequency_margin_db,
            "worst_margin_db": r.report.worst_margin_db, "message": r.message,
            "least_violation_db": r.least_violation_db, "max_real_pole": r.report.stability.max_real_pole,
            "members_checked": r.report.members_checked, "rounds": len(r.rounds),
            "solve_seconds": r.solve_seconds, "references": refs, "structure": structure_text(spec)}


def structure_text(spec) -> str:
    """The controller structure in a few words."""
    parts = []
    for entry in spec.raw.get("controller") or []:
        kind = entry.get("structure", "")
        if kind == "gain_zero_pole":
            extra = []
            for key, word in (("zeros", "z"), ("poles", "p"), ("complex_zeros", "cz"), ("complex_poles", "cp")):
                if entry.get(key):
                    extra.append(f"{entry[key]}{word}")
            if entry.get("integrator"):
                extra.append("1/s")
            parts.append("k·" + " ".join(extra) if extra else "gain")
        elif kind == "pid":
            parts.append("PID + filter")
        else:
            parts.append(kind)
    if parts:
        return ", ".join(parts)
    c = spec.loop.get("C") if hasattr(spec, "loop") else None
    text = spec.block_text.get(getattr(c, "id", ""), "") if c is not None else ""
    return f"`{text}`" if text else "–"


def run(path: str, mode: str, reference_starts: bool = True) -> dict:
    """One solve in a fresh process; adds ``seconds`` (whole process)."""
    t0 = time.perf_counter()
    extra = [] if reference_starts else ["--no-reference-starts"]
    out = subprocess.run([sys.executable, __file__, "--one", path, mode, *extra], capture_output=True, text=True,
                         cwd=ROOT, check=False)
    seconds = time.perf_counter() - t0
    if out.returncode != 0:
        return {"spec": os.path.basename(path), "mode": mode, "error": out.stderr.strip().splitlines()[-1:],
                "seconds": seconds}
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["seconds"] = seconds
    return row


def _verdicts(d: dict) -> str:
    if d is None:
        return "–"
    dfv = "met" if d["design_frequency_verdict"] else "not met"
    dense = "verified" if d["verified"] else "not verified"
    return f"{dfv} ({d['design_frequency_margin_db']:+.3f} dB) / {dense} ({d['worst_margin_db']:+.3f} dB) / " \
           f"{'stable' if d['stable'] else 'UNSTABLE'}"


def _gain(d: dict | None) -> str:
    return "–" if d is None else f"{d['objective']:.6g}"


def _certified(c: dict | None) -> str:
    """A row of ``bench/certify_literature.py --json``: the answer of ``solve --certify``."""
    if c is None:
        return "–"
    bound = "none" if c.get("bound_db") is None else f"{c['bound_db']:+.3f} dB"
    return f"{c['status']} (≥ {bound}, {c['seconds']:.0f} s)"


def table(rows: list, certified: list | None = None) -> str:
    """The markdown table of docs/literature.md; with ``certified`` (the rows of
    ``bench/certify_literature.py --json``), a column of the certified synthesis."""
    cert = {c["name"]: c for c in certified or []}
    by = {}
    for r in rows:
        by.setdefault(r["spec"], {})[r["mode"]] = r
    lines = ["| problem | structure | QFTbx gain posed / extended | qftopt gain design / dense | "
             "design mode: design-ω, dense, stability | dense mode: design-ω, dense, stability | "
             "published: design-ω, dense, stability | seconds design / dense |"
             + (" certified (solve --certify, dense) |" if certified is not None else ""),
             "|---|---|---|---|---|---|---|---|" + ("---|" if certified is not None else "")]
    for name in sorted(by, key=lambda n: n.removesuffix(".yaml")):
        d, n = by[name].get("design"), by[name].get("dense")
        any_row = d or n
        if "error" in any_row:
            lines.append(f"| {name} | error: {any_row['error']} | | | | | | |")
            continue
        refs = any_row["references"]
        posed, ext = refs.get("qftbx"), refs.get("qftbx_extended")
        pub = refs.get("published")

        def status(r):
            if r is None:
                return "–"
            if r["status"] in ("infeasible", "not_found"):
                word = "infeasible" if r["status"] == "infeasible" else "no design found"
                return f"{word}, least violation {r['least_violation_db'] or 0:.3f} dB"
            return _verdicts(r)

        lines.append(
            f"| {name.removesuffix('.yaml')} | {any_row['structure']} | {_gain(posed)} / {_gain(ext)} | "
            f"{_gain(d)} / {_gain(n)} | {status(d)} | {status(n)} | {_verdicts(pub)} | "
            f"{d['seconds'] if d else float('nan'):.1f} / {n['seconds'] if n else float('nan'):.1f} |"
            + (f" {_certified(cert.get(name.removesuffix('.yaml')))} |" if certified is not None else ""))
    return "\n".join(lines)


BEGIN, END = "<!-- table: bench/literature.py -->", "<!-- /table -->"
BEGIN_FREE, END_FREE = "<!-- table: bench/literature.py --no-reference-starts -->", "<!-- /table-free -->"


def write_table(path: str, text: str, reference_starts: bool = True) -> None:
    """Replace the table between the markers of ``path`` (the rest of the page is kept), or
    append it. The run without reference starts has markers of its own."""
    begin, end = (BEGIN, END) if reference_starts else (BEGIN_FREE, END_FREE)
    block = f"{begin}\n{text}\n{end}"
    old = ""
    if os.path.exists(path):
        with open(path, encoding="utf-8") as fh:
            old = fh.read()
    if begin in old and end in old:
        new = old[:old.index(begin)] + block + old[old.index(end) + len(end):]
    else:  # a page without this table: appended
        new = (old.rstrip() + "\n\n" if old else "") + block + "\n"
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(new)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--one", nargs=2, metavar=("SPEC", "MODE"), help=argparse.SUPPRESS)
    parser.add_argument("--specs", nargs="*", help="spec names in specs/literature/ (default: all)")
    parser.add_argument("--modes", nargs="*", default=["design", "dense"])
    parser.add_argument("--out", default=os.path.join(ROOT, "docs", "literature.md"),
                        help="the page whose table is replaced (between its table markers), or a new file")
    parser.add_argument("--json", help="also write the rows as JSON here")
    parser.add_argument("--from-json", help="write the table from the rows of an earlier --json run")
    parser.add_argument("--certified-json", help="add the certified column from bench/certify_literature.py --json")
    parser.add_argument("--no-reference-starts", action="store_true",
                        help="solve as a user without reference designs (they are only judged)")
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(one(*args.one, reference_starts=not args.no_reference_starts), default=float))
        return 0
    certified = None
    if args.certified_json:
        with open(args.certified_json, encoding="utf-8") as fh:
            certified = json.load(fh)
    if args.from_json:
        with open(args.from_json, encoding="utf-8") as fh:
            write_table(args.out, table(json.load(fh), certified), not args.no_reference_starts)
        return 0
    names = args.specs or sorted(f.removesuffix(".yaml") for f in os.listdir(FOLDER) if f.endswith(".yaml"))
    from qftopt.common.progress import enabled, progress, status

    rows = []
    jobs = [(name, mode) for name in names for mode in args.modes]
    bar = progress(jobs, "literature battery", unit="solve")
    for name, mode in bar:
        status(bar, f"{name} ({mode})")
        row = run(os.path.join(FOLDER, name + ".yaml"), mode, not args.no_reference_starts)
        rows.append(row)
        if not enabled():  # on a terminal the bar says it; in a log, a line per solve
            brief = row.get("error") or f"{row['status']} {row['objective']:.6g}"
            print(f"{name:32s} {mode:6s} {brief}  {row['seconds']:.1f} s", file=sys.stderr, flush=True)
    write_table(args.out, table(rows, certified), not args.no_reference_starts)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
