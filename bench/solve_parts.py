"""Benchmark: where one solve spends its CPU time, part by part, in one process.

Usage::

    python bench/solve_parts.py [SPEC] [--json-views]

Imports ``qftopt`` and the rounds, then solves ``SPEC`` (default ``specs/paper.yaml``) with
``parallel=False``, so that every part runs in this process and its CPU time
(``time.process_time``) is counted once: the imports, the global phase, the multi-starts, the
checks (the rounds' quick checks and verdicts, the reference designs' checks), Ipopt's solves
(with CasADi's own timing of the function evaluations), the NLPs' construction, and inside the
checks their dense grid, worst-case search, instability search, stability and loop margins
(those in the checker's background thread). Each part is the CPU time of the thread it runs
in (``time.thread_time``), so a check does not count the loop margins computed beside it; parts
nest (a multi-start holds Ipopt's solves), so the rows do not add up to the total. With
``--json-views``, the views ``qftopt solve --json`` adds for the optimum follow: the import of
``qftopt.report`` and the steps of :func:`qftopt.report.analyze` without the bounds.
"""

from __future__ import annotations

import argparse
import collections
import functools
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

CPU: collections.Counter = collections.Counter()
CALLS: collections.Counter = collections.Counter()


def timed(owner, name: str, label: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its CPU seconds and calls to ``label``."""
    fn = getattr(owner, name)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        c = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            CPU[label] += time.thread_time() - c
            CALLS[label] += 1

    setattr(owner, name, wrapper)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec", nargs="?", default=os.path.join(ROOT, "specs", "paper.yaml"))
    parser.add_argument("--json-views", action="store_true", help="also the views of `solve --json`")
    args = parser.parse_args(argv)
    c0 = time.process_time()
    import qftopt
    from qftopt.synthesis import active_nlp, exchange, references, rounds, starts
    from qftopt.verify import check as chk

    CPU["imports (qftopt, the rounds)"] = time.process_time() - c0
    for owner, name, label in [
        (starts.Starts, "global_starts", "global phase (reduced family)"),
        (starts.Starts, "screened", "screening of Sobol' points"),
        (exchange.Exchange, "multistart", "multi-starts (rows shared)"),
        (exchange.Exchange, "unshared_start", "starts without shared rows"),
        (active_nlp.ActiveNLP, "__init__", "NLP construction"),
        (chk, "search_instability", "  check: instability search"),
        (chk, "check_stability", "  check: stability"),
        (chk, "_search", "  check: worst-case search"),
        (chk._Dense, "add", "  check: dense grid (exact forms, magnitudes, probe)"),
        (chk, "_margins_of", "  check: loop margins"),
    ]:
        timed(owner, name, label)
    ipopt = collections.Counter()
    solve_nlp = active_nlp.ActiveNLP.solve

    def solve_counted(self, *a, **k):
        c = time.thread_time()
        out = solve_nlp(self, *a, **k)
        ipopt["cpu"] += time.thread_time() - c
        ipopt["solves"] += 1
        ipopt["iterations"] += out[1]["iterations"]
        for key, value in self.solver.stats().items():
            if key.startswith("t_proc_nlp_"):
                ipopt[key[len("t_proc_"):]] += value
        return out

    active_nlp.ActiveNLP.solve = solve_counted

    def checker(kind):
        def run(spec, design, settings=None):
            c = time.thread_time()
            try:
                return chk.check(spec, design, settings)
            finally:
                CPU[f"checks: {kind}"] += time.thread_time() - c
                CALLS[f"checks: {kind}"] += 1
        return run

    quick_or_verdict = checker("the rounds' (quick and verdict)")
    references.check_many = lambda spec, designs, settings: {n: checker("reference designs")(spec, d, settings)
                                                            for n, d in designs.items()}
    spec = qftopt.load_spec(args.spec)
    opts = {k: v for k, v in spec.solve.items() if v is not None}
    c1 = time.process_time()
    result = rounds.Rounds(spec, rounds.SolveOptions(**{**opts, "parallel": False}), checker=quick_or_verdict).run()
    total = time.process_time() - c1
    print(f"{args.spec}: {result.status}, objective {result.objective!r}")
    print(f"solve: {total:.2f} s CPU after the imports ({CPU['imports (qftopt, the rounds)']:.2f} s CPU)")
    for label, seconds in CPU.items():
        if not label.startswith("imports"):
            print(f"  {label}: {seconds:.2f} s CPU, {CALLS[label]} calls")
    evals = {k: round(v, 3) for k, v in ipopt.items() if k.startswith("nlp_")}
    print(f"  Ipopt: {ipopt['solves']} solves, {ipopt['iterations']} iterations, {ipopt['cpu']:.2f} s CPU; "
          f"CasADi's evaluations (s): {evals}")
    if args.json_views:
        views(spec, result.design)
    return 0


def views(spec, design: dict) -> None:
    """The optimum's views of ``qftopt solve --json``, step by step (CPU seconds)."""
    c = time.process_time()
    import qftopt.report  # noqa: F401  (python-control, with matplotlib and scipy.signal)
    from qftopt.views import prefilter as pf
    from qftopt.views import timedomain as td
    from qftopt.views.settings import resolve

    print(f"views: import of qftopt.report {time.process_time() - c:.2f} s CPU")
    st = resolve(spec)
    c = time.process_time()
    data = pf.tracking_data(spec, design, st)
    print(f"  tracking data: {time.process_time() - c:.2f} s CPU")
    c = time.process_time()
    f = pf.fit_prefilter(spec, design, st, data=data)
    print(f"  prefilter fit: {time.process_time() - c:.2f} s CPU")
    c = time.process_time()
    pf.verify_absolute_tracking(spec, design, f, st)
    print(f"  absolute tracking checked: {time.process_time() - c:.2f} s CPU")
    c = time.process_time()
    td.step_figures(spec, design, f, st)
    print(f"  step responses: {time.process_time() - c:.2f} s CPU")


if __name__ == "__main__":
    raise SystemExit(main())
