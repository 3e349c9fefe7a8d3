"""Compare a battery run (``bench/literature.py --json``) with the best gain known per spec and mode.

The best known gain of a (spec, mode) is the lowest of: the same solve with reference starts
(``--with-json``, a run of ``bench/literature.py`` without ``--no-reference-starts``) and
every reference design the checker accepts in that mode (met at the design frequencies and
stable in design mode; verified in dense mode), as judged in the run itself.

Usage::

    python bench/compare_battery.py RUN.json [--with-json WITH.json] [--tolerance 0.01]
"""

from __future__ import annotations

import argparse
import json
import statistics


def _accepted(ref: dict, mode: str) -> bool:
    if mode == "design":
        return bool(ref["design_frequency_verdict"] and ref["stable"])
    return bool(ref["verified"])


def _reached(row: dict) -> bool:
    return row.get("status") in ("verified", "met_at_design_frequencies")


def best_known(rows: list, with_rows: list | None) -> dict:
    """(spec, mode) → (best gain, where it comes from)."""
    best = {}
    for r in rows + (with_rows or []):
        if "error" in r:
            continue
        key = (r["spec"], r["mode"])
        cands = [(ref["objective"], f"reference {name}") for name, ref in r["references"].items()
                 if _accepted(ref, r["mode"])]
        if r in (with_rows or []) and _reached(r):
            cands.append((r["objective"], "with reference starts"))
        for c in cands:
            if key not in best or c[0] < best[key][0]:
                best[key] = c
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run")
    parser.add_argument("--with-json", help="the run with reference starts")
    parser.add_argument("--tolerance", type=float, default=0.01, help="relative shortfall allowed")
    args = parser.parse_args(argv)
    rows = json.load(open(args.run))
    with_rows = json.load(open(args.with_json)) if args.with_json else None
    best = best_known(rows, with_rows)
    short, seconds = 0, []
    for r in rows:
        key = (r["spec"], r["mode"])
        if "error" in r:
            print(f"{key[0]:34s} {key[1]:6s} ERROR {r['error']}")
            short += 1
            continue
        seconds.append(r["seconds"])
        b = best.get(key)
        ratio = r["objective"] / b[0] if b and _reached(r) else float("nan")
        bad = (not _reached(r) and b is not None) or (ratio > 1 + args.tolerance)
        short += bad
        mark = "SHORT" if bad else "ok"
        where = f"best {b[0]:.6g} ({b[1]})" if b else "no accepted design known"
        print(f"{key[0]:34s} {key[1]:6s} {mark:5s} {r['status']:26s} {r['objective']:.6g} ratio {ratio:.4f}  "
              f"{where}  {r['seconds']:.1f} s")
    print(f"{short} of {len(rows)} short of the best known by more than {100 * args.tolerance:g} % "
          f"(or not reached); seconds median {statistics.median(seconds):.1f}, max {max(seconds):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
