"""The reference-free optimum of multivariable problems against a 30-start local optimizer.

Each problem is generated here from a seed (so it was never tuned for): an n × n plant of
first-order entries, the diagonal ones with uncertain gains and time constants, the coupling
ones fixed; a diagonal PI controller; specifications on every loop's sensitivity (a robust
margin ``|S[i,i]| ≤ 1.6`` and rejection ``|S[i,i]| ≤ |2s/(s + w)|`` below ``w = 3/τ_min``,
beyond the entry's pole, so that integral action alone does not meet it) and every
interaction (``|T[i,j]| ≤ 0.3``, i ≠ j); objective the sum of the proportional gains.

For each problem:

1. ``qftopt.solve`` without reference designs (:class:`qftopt.synthesis.rounds.Rounds`), as a
   user runs it: its optimum ``f*`` and the final samples of its exchange rounds;
2. on those same samples, 30 local solves (the solver's own constraint-generation NLP,
   :meth:`Exchange.multistart` one start at a time, rows not shared) from starts drawn
   uniformly in the scaled tunable box (``numpy.random.default_rng(seed)``); the best feasible
   one ``f30``, also judged by the checker;
3. the gap ``(f* − f30)/|f30|``: the target is ``≤ 0.01`` (1 %).

Usage::

    python bench/mimo_multistart.py                 # the default problems, a Markdown table
    python bench/mimo_multistart.py --problems 2x2:1 3x3:4 --starts 30 --passes 40
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import qftopt  # noqa: E402
from qftopt.synthesis.options import SolveOptions  # noqa: E402
from qftopt.synthesis.rounds import Rounds  # noqa: E402

DEFAULT_PROBLEMS = ("2x2:1", "2x2:2", "3x3:3")
"""Size and seed of each default problem."""


def problem(n: int, seed: int) -> dict:
    """A generated multivariable QFT problem (the module docstring says its form)."""
    rng = np.random.default_rng(seed)
    parameters, rows = {}, []
    for i in range(n):
        row = []
        for j in range(n):
            if i == j:
                g, tau = rng.uniform(1.0, 3.0), rng.uniform(0.5, 5.0)
                parameters[f"k{i + 1}"] = {"min": round(g, 3), "max": round(2 * g, 3)}
                parameters[f"t{i + 1}"] = {"min": round(tau, 3), "max": round(1.5 * tau, 3)}
                row.append(f"k{i + 1}/(t{i + 1}*s + 1)")
            else:
                c, tau = rng.uniform(-0.4, 0.4), rng.uniform(0.5, 5.0)
                row.append(f"{c:.3f}/({tau:.3f}*s + 1)")
        rows.append(row)
    controller = [{"name": f"G{i + 1}", "structure": "pi", "kp": {"min": 0, "max": 100},
                   "ki": {"min": 0, "max": 100}} for i in range(n)]
    specs = []
    for i in range(n):
        w = round(3.0 / parameters[f"t{i + 1}"]["min"], 4)  # beyond the entry's pole: proportional gain needed
        specs.append({"name": f"margin{i + 1}", "kind": "upper", "expr": f"S[{i + 1},{i + 1}]", "bound": 1.6,
                      "omega": {"min": 0.01, "max": 100}})
        specs.append({"name": f"rejection{i + 1}", "kind": "upper", "expr": f"S[{i + 1},{i + 1}]",
                      "bound": f"2*s/(s + {w})", "omega": {"min": 0.01, "max": w}})
    for i in range(n):
        for j in range(n):
            if i != j:
                specs.append({"name": f"t{i + 1}{j + 1}", "kind": "upper", "expr": f"T[{i + 1},{j + 1}]",
                              "bound": 0.3, "omega": {"min": 0.01, "max": 100}})
    return {"name": f"generated_{n}x{n}_seed{seed}", "parameters": parameters, "plant": rows,
            "controller": {"diagonal": controller}, "specs": specs,
            "objective": " + ".join(f"G{i + 1}_kp" for i in range(n))}


def cpu_seconds() -> float:
    """User + system seconds of this process and its finished children (the forked starts)."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def compare(n: int, seed: int, starts: int, passes: int) -> dict:
    """The solve's optimum and the best of ``starts`` local solves on its final samples, every
    local solve of at most ``passes`` constraint-generation passes (``SolveOptions.local_passes``)."""
    data = problem(n, seed)
    spec = qftopt.load_spec(data)
    t0 = cpu_seconds()
    run = Rounds(spec, SolveOptions(reference_starts=False, local_passes=passes))
    res = run.run()
    solve_cpu = cpu_seconds() - t0
    ex = run.exchange
    out = {"problem": data["name"], "status": res.status, "solve_cpu_seconds": solve_cpu,
           "samples": int(sum(len(ss.data) for ss in ex.samples.sets)), "starts": starts,
           "passes": passes}
    x_star = ex.scaling.to_x(res.design)
    out["objective"] = float(ex.objective(x_star))
    out["optimum_sampled_worst_db"] = float(ex.worst_margin(x_star))
    lo, hi = ex.scaling.bounds()
    rng = np.random.default_rng(seed)
    t1 = cpu_seconds()
    best, feasible = None, 0
    for _ in range(starts):
        x0 = lo + rng.random(len(lo)) * (hi - lo)
        sol = ex.multistart([x0], share=False)[0]
        if not sol.feasible:
            continue
        feasible += 1
        value = float(ex.objective(sol.x))
        if best is None or value < best[0]:
            best = (value, sol.x)
    out["multistart_cpu_seconds"] = cpu_seconds() - t1
    out["feasible_starts"] = feasible
    if best is None:
        out["best_of_starts"] = None
        return out
    out["best_of_starts"] = best[0]
    out["gap"] = (out["objective"] - best[0]) / max(abs(best[0]), 1e-12)
    report = qftopt.check(spec, ex.scaling.to_design(best[1]))
    out["best_of_starts_verified"] = bool(report.verified)
    out["best_of_starts_worst_db"] = float(report.worst_margin_db)
    return out


def table(rows: list) -> str:
    """The Markdown table of docs/mimo.md."""
    lines = ["| problem | passes | solve (reference-free) | f* | best of 30 local starts (feasible starts; checker) | "
             "gap (f* − f30)/f30 | CPU s: solve, starts |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        best = "none feasible" if r["best_of_starts"] is None else (
            f"{r['best_of_starts']:.5g} ({r['feasible_starts']}/{r['starts']}; "
            f"{'verified' if r['best_of_starts_verified'] else 'not verified'}, {r['best_of_starts_worst_db']:+.3f} dB)")
        gap = f"{100 * r['gap']:+.3f} %" if "gap" in r else "—"
        lines.append(f"| {r['problem']} | {r['passes']} | {r['status']} | {r['objective']:.5g} | {best} | {gap} | "
                     f"{r['solve_cpu_seconds']:.0f}, {r['multistart_cpu_seconds']:.0f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", nargs="*", default=list(DEFAULT_PROBLEMS), help="SIZExSIZE:SEED, e.g. 2x2:1")
    ap.add_argument("--starts", type=int, default=30)
    ap.add_argument("--passes", type=int, default=SolveOptions().local_passes,
                    help="constraint-generation passes of each local solve at most")
    args = ap.parse_args()
    rows = []
    for p in args.problems:
        size, seed = p.split(":")
        rows.append(compare(int(size.split("x")[0]), int(seed), args.starts, args.passes))
        print(json.dumps(rows[-1], default=float), file=sys.stderr, flush=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
