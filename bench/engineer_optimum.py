"""The margins and step kinds' optimum against an independent global search.

For each problem: ``qftopt.solve`` (CPU and wall time), then SciPy's differential evolution
over the same tunables (``log10`` of a ``log`` tunable) on the same design members, with the
checker's exact figures as constraints (:func:`qftopt.verify.responses.judge_responses`: every
requirement's worst margin ≥ 0; :func:`qftopt.verify.stability.check_stability`: every closed
loop's rightmost pole in the left half plane). Both designs are then judged by python-control
on the design members (``stability_margins`` for a margins spec, a fine ``step_response`` for
a step spec), a judge that shares no code with qftopt.

The problems:

- ``pid-margins``: ``P = k/(τs + 1)³``, ``k ∈ [1, 3]``, ``τ ∈ [0.5, 1.5]`` s on a 5 × 5 grid,
  ``C = kp + ki/s + kd·s/(0.05s + 1)``; 6 dB and 45° on every member; the largest ``ki``;
- ``pid-step``: the same loop; the reference step overshoots by at most 20 % and is within
  5 % from 25 s on (to 50 s); the largest ``ki``;
- ``motor-pi``: ``examples/engineer_specs.py``'s motor speed loop (60° of phase margin,
  reference and load steps), two tunables on a 3 × 3 grid.

Usage::

    python bench/engineer_optimum.py [--only NAME] [--maxiter N] [--seed S]
"""

from __future__ import annotations

import argparse
import copy
import resource
import sys
import time
from pathlib import Path

import control
import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

import qftopt
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem
from qftopt.verify.responses import judge_responses
from qftopt.verify.stability import check_stability

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from engineer_specs import SPEC as MOTOR  # noqa: E402

PID_LOOP = {
    "parameters": {"k": {"min": 1, "max": 3}, "tau": {"min": 0.5, "max": 1.5, "unit": "s"}},
    "sampling": {"grid": {"k": 5, "tau": 5}},
    "tunables": {"kp": {"min": 0.01, "max": 20, "log": True, "initial": 0.5},
                 "ki": {"min": 0.01, "max": 20, "log": True, "initial": 0.2},
                 "kd": {"min": 0.001, "max": 20, "log": True, "initial": 0.1}},
    "blocks": {"P": "k/(tau*s + 1)**3", "C": "kp + ki/s + kd*s/(0.05*s + 1)", "L": "C*P", "T": "L/(1 + L)"},
    "loop": {"L": "L", "P": "P", "C": "C"},
    "objective": "-ki",
}

PROBLEMS = {
    "pid-margins": dict(PID_LOOP, name="pid-margins-5x5",
                        specs=[{"name": "margins", "kind": "margins", "gain_margin_db": 6, "phase_margin_deg": 45}]),
    "pid-step": dict(PID_LOOP, name="pid-step-5x5",
                     specs=[{"name": "reference", "kind": "step", "expr": "T", "overshoot": 0.2, "settling_time": 25,
                             "settling_band": 0.05, "horizon": 50}]),
    "motor-pi": copy.deepcopy(MOTOR),
}


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and its finished children, s."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


class Judge:
    """The checker's exact figures of one spec on its design members, as DE constraints."""

    def __init__(self, spec):
        self.spec = spec
        self.family = mem.design_members(spec)
        self.names = spec.free_tunables
        self.log = [spec.tunables[n].log for n in self.names]
        self.bounds = [(np.log10(spec.tunables[n].min), np.log10(spec.tunables[n].max)) if lg
                       else (spec.tunables[n].min, spec.tunables[n].max) for n, lg in zip(self.names, self.log)]
        self.evaluations = 0

    def design(self, z) -> dict:
        """The design of DE's point ``z``."""
        return {n: float(10 ** v if lg else v) for n, v, lg in zip(self.names, z, self.log)}

    def objective(self, z) -> float:
        """The spec's objective at ``z``."""
        d = self.spec.validate_design(self.design(z))
        return float(ex.evaluate(self.spec.objective, ex.NUMPY, lambda n: d[n]))

    def margins(self, z) -> np.ndarray:
        """Every requirement's worst margin over the design members (its own unit), and the
        negated rightmost closed-loop pole real part (1/s)."""
        self.evaluations += 1
        d = self.spec.validate_design(self.design(z))
        describe = self.family.member
        stab = check_stability(self.spec, self.family, d, self.spec.response_loops(), describe)
        if not stab.stable:
            return np.full(self.rows, -1.0 - max(stab.max_real_pole, 0.0))
        res = judge_responses(self.spec, d, self.family, describe, self.spec.check)
        out = [r.margin for resp in res for r in resp.requirements] + [-stab.max_real_pole]
        return np.minimum(np.asarray(out, dtype=float), 1e3)

    @property
    def rows(self) -> int:
        return sum(len(qftopt.kinds.kind_of(it).requirements(it)) for it in self.spec.responses) + 1


def python_control_figures(spec, design: dict) -> dict:
    """python-control's figures on the design members: the worst gain margin (dB, the crossing
    nearest 0 dB over every phase crossover), the worst phase margin (deg), and per step spec
    the largest overshoot (fraction of the final value), peak, settling time (the last time
    outside the band, of ``|final|`` or of 1 for a final value of 0) and 10–90 % rise time
    (``step_info``), from ``step_response`` on 200 001 points over the horizon."""
    s = control.tf("s")
    fam = mem.design_members(spec)
    out: dict = {}
    for i in range(len(fam)):
        blocks: dict = {}
        for name, text in spec.raw["blocks"].items():
            blocks[name] = eval(str(text), {}, {**fam.member(i), **design, "s": s, **blocks})  # noqa: S307
        for item in spec.responses:
            if item.kind == "margins":
                gm, pm = control.stability_margins(blocks[spec.raw["loop"]["L"]], returnall=True)[:2]
                gm = np.abs(20 * np.log10(np.asarray(gm, dtype=float)))
                pm = np.abs(np.asarray(pm, dtype=float))
                out.setdefault("gain_margin_db", []).append(float(gm.min(initial=np.inf)))
                out.setdefault("phase_margin_deg", []).append(float(pm.min(initial=np.inf)))
                continue
            tf = control.minreal(blocks[item.expr_name], verbose=False)
            t = np.linspace(0, item.options["horizon"], 200001)
            y = control.step_response(tf, T=t).outputs.ravel()
            final = item.options.get("final", float(control.dcgain(tf)))
            ref = abs(final) if final != 0 else 1.0
            name = item.name
            out.setdefault(f"{name} peak", []).append(float(np.max(np.abs(y))))
            outside = np.flatnonzero(np.abs(y - final) > item.options.get("settling_band", 0.02) * ref)
            out.setdefault(f"{name} settling_s", []).append(float(t[min(outside[-1] + 1, len(t) - 1)])
                                                              if len(outside) else 0.0)
            if final != 0:
                out.setdefault(f"{name} overshoot", []).append(float((np.max(np.sign(final) * y) - abs(final)) / ref))
                out.setdefault(f"{name} rise_s", []).append(float(control.step_info(y, t, yfinal=final)["RiseTime"]))
    return {k: (min(v) if "margin" in k else max(v)) for k, v in out.items()}


def run(name: str, maxiter: int, seed: int) -> dict:
    """One problem: qftopt's optimum and DE's best, with their figures."""
    spec = qftopt.load_spec(copy.deepcopy(PROBLEMS[name]))
    c0, w0 = cpu_seconds(), time.perf_counter()
    result = qftopt.solve(spec)
    solve_cpu, solve_wall = cpu_seconds() - c0, time.perf_counter() - w0
    print(f"{name}: qftopt {result.status}, objective {result.objective:.6g} ({solve_cpu:.1f} s CPU, "
          f"{solve_wall:.1f} s wall), design {result.design}", flush=True)
    judge = Judge(spec)
    c0, w0 = cpu_seconds(), time.perf_counter()
    de = differential_evolution(judge.objective, judge.bounds, constraints=NonlinearConstraint(judge.margins, 0.0, np.inf),
                                seed=seed, maxiter=maxiter, popsize=15, tol=1e-8, polish=False, init="sobol")
    de_cpu, de_wall = cpu_seconds() - c0, time.perf_counter() - w0
    de_design = judge.design(de.x)
    de_ok = bool(np.all(judge.margins(de.x) >= 0))
    mine = {n: result.design[n] for n in judge.names}
    row = {"problem": name, "status": result.status, "objective": result.objective, "design": mine,
           "solve_cpu_s": solve_cpu, "solve_wall_s": solve_wall,
           "de_objective": float(de.fun), "de_design": de_design, "de_feasible": de_ok,
           "de_evaluations": judge.evaluations, "de_cpu_s": de_cpu, "de_wall_s": de_wall,
           "qftopt_margins_on_design_members": judge.margins([np.log10(mine[n]) if lg else mine[n]
                                                              for n, lg in zip(judge.names, judge.log)]).tolist(),
           "python_control_qftopt": python_control_figures(spec, mine),
           "python_control_de": python_control_figures(spec, de_design)}
    row["gap"] = (row["objective"] - row["de_objective"]) / abs(row["de_objective"])
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", choices=sorted(PROBLEMS))
    parser.add_argument("--maxiter", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    for name in ([args.only] if args.only else PROBLEMS):
        r = run(name, args.maxiter, args.seed)
        print(f"{name}: qftopt {r['status']}, objective {r['objective']:.6g} "
              f"({r['solve_cpu_s']:.1f} s CPU, {r['solve_wall_s']:.1f} s wall), design {r['design']}")
        print(f"  differential evolution: objective {r['de_objective']:.6g}, feasible {r['de_feasible']}, "
              f"{r['de_evaluations']} evaluations ({r['de_cpu_s']:.1f} s CPU), design {r['de_design']}")
        print(f"  qftopt relative to DE: {100 * r['gap']:+.3f} % (negative: qftopt better)")
        print(f"  checker margins of qftopt's design on the design members: {r['qftopt_margins_on_design_members']}")
        print(f"  python-control, qftopt's design: {r['python_control_qftopt']}")
        print(f"  python-control, DE's design:     {r['python_control_de']}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
