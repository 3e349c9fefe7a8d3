"""Certified synthesis on the 15 posed problems of the literature battery (dense mode).

Each problem is solved with ``qftopt.solve(spec, certify=True)`` in a fresh process, with the
certification budget ``--max-seconds`` (seconds over all certifications of one solve, default
120) and the ``serial`` executor unless ``--executor`` says otherwise; one row per problem:
status, objective of the sampled optimum and of the answer, the proven worst margin, boxes,
seconds (whole process). ``--json FILE`` keeps the rows.

    python bench/certify_literature.py [--specs NAME ...] [--max-seconds S] [--json FILE] [--no-reference-starts]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LITERATURE = os.path.join(ROOT, "specs", "literature")
EXTRA = ("qft-toolbox-ex1", "acc90-toolbox-ex5", "garcia-sanz-dc-motor", "fopdt-delay", "unstable-delay")
"""Files beside the 15 posed problems (toolbox examples, Garcia-Sanz, the exact delays)."""


def posed() -> list:
    """The 15 posed problems: ``NAME.yaml`` without ``-extended`` / ``-published``."""
    names = sorted(f[:-5] for f in os.listdir(LITERATURE) if f.endswith(".yaml"))
    return [n for n in names if "-extended" not in n and "-published" not in n and n not in EXTRA]


def one(name: str, max_seconds: float, executor: str, reference_starts: bool = True) -> dict:
    """Solve one problem with certification (in this process)."""
    import dataclasses

    import qftopt

    spec = qftopt.load_spec(os.path.join(LITERATURE, name + ".yaml"))
    settings = dataclasses.replace(spec.certify, max_seconds=max_seconds, executor=executor)
    r = qftopt.solve(spec, certify=True, certify_settings=settings, reference_starts=reference_starts)
    cert = r.certificate
    rounds = r.certification_rounds
    return {"name": name, "status": r.status, "objective": r.objective,
            "sampled_objective": rounds[0]["objective"] if rounds else None,
            "certifications": len(rounds),
            "bound_db": None if cert is None else cert.to_dict()["worst_margin_lower_bound_db"],
            "boxes": sum(h["boxes"] for h in rounds), "certify_seconds": sum(h["seconds"] for h in rounds),
            "message": r.message}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--specs", nargs="*", help="names in specs/literature/ (default: the 15 posed problems)")
    parser.add_argument("--max-seconds", type=float, default=120.0, help="certification budget per problem, s")
    parser.add_argument("--executor", default="serial", help="certification boxes: serial (default), local, local:N")
    parser.add_argument("--json", help="write the rows as JSON here")
    parser.add_argument("--no-reference-starts", action="store_true",
                        help="solve as a user without reference designs (they are only judged)")
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.one, args.max_seconds, args.executor, not args.no_reference_starts)))
        return 0
    rows = []
    print("| problem | status | sampled optimum | answer | proven worst margin | certifications | boxes | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.specs or posed():
        t0 = time.perf_counter()
        free = ["--no-reference-starts"] if args.no_reference_starts else []
        proc = subprocess.run([sys.executable, __file__, "--one", name, "--max-seconds", str(args.max_seconds),
                               "--executor", args.executor] + free, capture_output=True, text=True, cwd=ROOT)
        seconds = time.perf_counter() - t0
        try:
            row = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            row = {"name": name, "status": "error", "message": proc.stderr.strip().splitlines()[-1:]}
        row["seconds"] = seconds
        rows.append(row)

        def g(v):
            return "–" if v is None else f"{v:.6g}"

        bound = "none" if row.get("bound_db") is None else f"{row['bound_db']:+.3f} dB"
        print(f"| {name} | {row['status']} | {g(row.get('sampled_objective'))} | {g(row.get('objective'))} | "
              f"{bound} | {row.get('certifications', '–')} | {row.get('boxes', '–')} | {seconds:.0f} |", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
