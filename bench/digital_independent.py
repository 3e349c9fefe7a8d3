"""An independent optimizer on the exact zero-order-hold loop, against qftopt's discrete optimum.

For a sampled spec with one controller written in z (``z_gain_zero_pole``) and the loop
``L = G·P``, this script poses the problem without qftopt's evaluators: each member's plant is
sampled by python-control (``sample_system(ss(P), T, 'zoh')``), the controller is evaluated at
``z = e^{jωT}`` from its coefficients, the specs on a grid of 200 points per decade, and
stability from the closed-loop poles of ``control.feedback(G·P_d, 1)`` (``|z| < 1``). scipy's SLSQP
then minimizes the objective from every point of a scrambled Sobol' sequence over the tunable
box (feasible starts first); the best feasible design is compared with ``qftopt.solve``'s optimum,
and judged by qftopt's checker.

Usage::

    python bench/digital_independent.py specs/digital/qft-toolbox-ex12-3ms.yaml [--starts 64]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import control
import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

import qftopt
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem


def problem(path: str, random_members: int = 200):
    """The members' sampled plants and the specs as numpy functions of the tunables."""
    spec = qftopt.load_spec(path)
    T = spec.sampled.sampling_time
    fam = mem.concat([mem.design_members(spec), mem.random_members(spec, random_members, 12345)])
    plant_text = spec.block_text[spec.loop_text["P"]]
    plants = []
    for i in range(len(fam)):
        values = {k: float(v[i]) for k, v in fam.values.items()}
        num, den = _polys(plant_text, values)
        plants.append(control.sample_system(control.ss(control.tf(num, den)), T, method="zoh"))
    names = spec.free_tunables
    entry = next(e for e in spec.raw["controller"] if e["structure"] == "z_gain_zero_pole")
    prefix = entry.get("prefix", entry["name"] + "_")
    nz, npo = entry.get("zeros", 0), entry.get("poles", 0)

    def controller(x):
        d = dict(zip(names, x))
        zeros = [d[f"{prefix}z{i}"] for i in range(1, nz + 1)]
        poles = [d[f"{prefix}p{i}"] for i in range(1, npo + 1)]
        return control.TransferFunction(d[f"{prefix}k"] * np.poly(zeros), np.poly(poles), T)

    grids = []
    for item in spec.specs:
        w = item.omega.grid(200)
        kind = item.kind
        bound = {k: np.abs(_bound(spec, node, w)) for k, node in item.bounds.items()}
        grids.append((item, w, kind, bound))
    responses = [[np.array([complex(np.squeeze(P(np.exp(1j * om * T)))) for om in w]) for P in plants]
                 for _, w, _, _ in grids]

    def margins(x):
        C = controller(x)
        out = []
        for (item, w, kind, bound), resp in zip(grids, responses):
            c = np.array([complex(np.squeeze(C(np.exp(1j * om * T)))) for om in w])
            values = []
            for r in resp:
                L = c * r
                f = {"T": L / (1 + L), "S": 1 / (1 + L), "V": r / (1 + L)}[_which(spec, item)]
                values.append(20 * np.log10(np.abs(f)))
            values = np.array(values)
            if kind == "upper":
                out.append((20 * np.log10(bound["bound"]) - values).min())
            else:  # spread
                allowed = 20 * np.log10(bound["upper"] / bound["lower"])
                out.append((allowed - (values.max(axis=0) - values.min(axis=0))).min())
        return np.array(out)

    def stable(x):
        C = controller(x)
        return max(np.max(np.abs(control.poles(control.feedback(C * P, 1)))) for P in plants)

    objective = lambda x: float(ex.evaluate(spec.objective, ex.NUMPY, lambda n: dict(zip(names, x))[n]))
    bounds = [(spec.tunables[n].min, spec.tunables[n].max) for n in names]
    return spec, names, margins, stable, objective, bounds


def _polys(text: str, values: dict):
    """Numerator and denominator of a plant expression of s for one member (sympy)."""
    import sympy

    s = sympy.Symbol("s")
    expr = sympy.sympify(text, locals={k: sympy.Float(v) for k, v in values.items()} | {"s": s})
    num, den = sympy.fraction(sympy.together(expr))
    return ([float(c) for c in sympy.Poly(num, s).all_coeffs()], [float(c) for c in sympy.Poly(den, s).all_coeffs()])


def _bound(spec, node, w):
    from qftopt.evaluate.response import bound_response

    return bound_response(spec, node, w)


def _which(spec, item) -> str:
    """Which closed-loop function a spec item of the toolbox examples bounds: ``T`` (robust
    stability, the tracking spread), ``S`` (output disturbance) or ``V`` (the input disturbance
    V·P/(1 + L), the spec written as ``upper`` on that expression)."""
    kind = item.origin.kind
    if kind in ("robust_stability", "spread"):
        return "T"
    if kind in ("output_disturbance", "sensitivity"):
        return "S"
    return "V"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("spec")
    parser.add_argument("--starts", type=int, default=64)
    args = parser.parse_args(argv)
    spec, names, margins, stable, objective, bounds = problem(args.spec)
    lo, hi = np.array(bounds).T
    scale = np.where(np.array([spec.tunables[n].log for n in names]), 0, 1)
    to_x = lambda u: np.where(scale == 0, lo * (hi / lo) ** u, lo + (hi - lo) * u)
    sobol = qmc.Sobol(len(names), scramble=True, seed=0).random(args.starts)
    starts = [to_x(u) for u in sobol]
    if "published" in spec.reference_designs:
        starts.insert(0, np.array([spec.reference_designs["published"][n] for n in names]))
    t0 = time.perf_counter()
    best = None
    for x0 in starts:
        u0 = np.where(scale == 0, np.log(x0 / lo) / np.log(hi / lo), (x0 - lo) / (hi - lo))
        fun = lambda u: objective(to_x(u)) / max(abs(objective(x0)), 1e-12)
        cons = [{"type": "ineq", "fun": lambda u: margins(to_x(u))},
                {"type": "ineq", "fun": lambda u: 1 - 1e-9 - stable(to_x(u))}]
        try:
            res = minimize(fun, u0, method="SLSQP", bounds=[(0, 1)] * len(names), constraints=cons,
                           options={"maxiter": 200, "ftol": 1e-10})
        except (ValueError, np.linalg.LinAlgError):
            continue
        x = to_x(np.clip(res.x, 0, 1))
        if margins(x).min() >= -1e-6 and stable(x) < 1:
            if best is None or objective(x) < objective(best):
                best = x
    found = {"independent": dict(zip(names, best.tolist())) if best is not None else None,
             "independent_objective": objective(best) if best is not None else None,
             "independent_seconds": time.perf_counter() - t0}
    r = qftopt.solve(spec)
    found.update({"qftopt": r.design, "qftopt_objective": r.objective, "qftopt_status": r.status})
    if best is not None:
        rep = qftopt.check(spec, dict(zip(names, best)))
        found["independent_checked"] = {"verified": rep.verified, "worst_margin_db": rep.worst_margin_db}
        found["gap_percent"] = 100 * (r.objective / objective(best) - 1)
    print(json.dumps(found, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
