"""Benchmark: `qftopt.solve` on a spec, and a plain SciPy SLSQP baseline on the same samples.

Usage::

    python bench/bench_solve.py [SPEC] [--repeat N]

Prints, for qftopt: median wall time of the whole solve (multi-start, exchange rounds, final
verdict), Ipopt iterations, rounds and the last NLP's size; then, in the same process, the
NLP stage alone (multi-start from the same starts on the final sample set of the first run)
by qftopt's CasADi/Ipopt transcription and by ``scipy.optimize.minimize(method="SLSQP")``
with finite-difference gradients on the same samples (constraints evaluated with the numpy
evaluator), with the ratio of the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import qftopt  # noqa: E402
from qftopt.evaluate.response import db, frequency_response  # noqa: E402
from qftopt.kinds import kind_of  # noqa: E402
from qftopt.synthesis.exchange import Exchange  # noqa: E402
from qftopt.synthesis.rounds import Rounds, SolveOptions  # noqa: E402
from qftopt.synthesis.starts import Starts  # noqa: E402


def _slsqp_constraints(solver: Exchange):
    """Margins (dB) of every candidate sample at a scaled design, numpy evaluator only."""
    spec, samples = solver.spec, solver.samples

    def margins(x):
        design = solver.scaling.to_design(x)
        out = []
        for ss in samples.sets:
            item = ss.model.item
            f = db(frequency_response(spec, samples.family, design, {"f": item.expr}, ss.omega)["f"])
            out.append(kind_of(item).sample_margins(ss.bound, f).ravel())
        m = np.concatenate(out)
        return np.where(np.isfinite(m), m, -1e3)

    return margins


def slsqp_multistart(solver: Exchange, starts: list) -> tuple[float, int, float]:
    """Best objective, total iterations and seconds of SLSQP from every start."""
    cons = {"type": "ineq", "fun": _slsqp_constraints(solver)}
    lo, hi = solver.scaling.bounds()
    best, iters = np.inf, 0
    t0 = time.perf_counter()
    for x0 in starts:
        res = minimize(lambda x: float(solver.objective(x)), x0, method="SLSQP", bounds=list(zip(lo, hi)),
                       constraints=[cons], options={"maxiter": 200, "ftol": 1e-9})
        iters += int(res.nit)
        if res.success and np.min(cons["fun"](res.x)) >= -1e-4:
            best = min(best, float(solver.objective(res.x)))
    return best, iters, time.perf_counter() - t0


def ipopt_multistart(solver: Exchange, starts: list) -> tuple[float, int, float]:
    """Best objective, Ipopt iterations and seconds of qftopt's multi-start on the same samples."""
    before = solver.iterations
    t0 = time.perf_counter()
    sols = solver.multistart(starts)
    seconds = time.perf_counter() - t0
    feasible = [s.objective for s in sols if s.feasible]
    return (min(feasible) if feasible else np.inf), solver.iterations - before, seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", nargs="?", default=os.path.join("specs", "paper.yaml"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    spec = qftopt.load_spec(args.spec)

    times, runs = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        run = Rounds(spec, SolveOptions())
        result = run.run()
        times.append(time.perf_counter() - t0)
        runs.append((run, result))
    run, r = runs[0]
    print(f"qftopt.solve({args.spec}): median {statistics.median(times):.2f} s over {args.repeat} runs "
          f"(min {min(times):.2f} s), of which solve_seconds median "
          f"{statistics.median(res.solve_seconds for _, res in runs):.2f} s; status {r.status}, objective "
          f"{r.objective:.6g}, {len(r.rounds)} rounds, {r.nlp.get('ipopt_iterations')} Ipopt iterations, "
          f"last NLP {r.nlp.get('variables')} variables x {r.nlp.get('constraints')} constraints "
          f"({r.nlp.get('candidates')} candidate samples)")

    # The NLP stage alone on the first run's final samples, same starts: Ipopt vs SLSQP.
    solver = run.exchange
    starts = Starts(solver).all()
    ip, sl = [], []
    for _ in range(args.repeat):
        ip.append(ipopt_multistart(solver, starts))
        sl.append(slsqp_multistart(solver, starts))
    ip_t = statistics.median(v[2] for v in ip)
    sl_t = statistics.median(v[2] for v in sl)
    print(f"NLP stage on {solver.samples.candidates} samples from {len(starts)} starts:")
    print(f"  qftopt CasADi/Ipopt (exact derivatives): median {ip_t:.2f} s, {ip[0][1]} iterations, best {ip[0][0]:.6g}")
    print(f"  SciPy SLSQP, finite differences:         median {sl_t:.2f} s, {sl[0][1]} iterations, best {sl[0][0]:.6g}")
    print(f"  ratio SLSQP / qftopt: {sl_t / ip_t:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
