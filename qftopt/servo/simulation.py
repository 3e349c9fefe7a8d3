"""Closed-loop validation of a design on the nonlinear pneumatic servo (paper eq. (1)–(2)).

For each design (the optimum, reference designs) the controller ``u = Gc (F r − x_p) − H P_L``
— PI ``Gc``, high-pass pressure feedback ``H``, prefilter ``F`` fitted with
:func:`qftopt.views.prefilter.fit_prefilter` (as :func:`qftopt.report.analyze` does) or given — is
run on the nonlinear model (:mod:`qftopt.servo.model`) for every scenario and member of
the spec's ``simulation:`` section, and beside it on the **linear closed loop of the same
member**: the Jacobian of the same equations at the same equilibrium, with the same
controller (:func:`~qftopt.servo.model.linear_closed_loop`).

Both loops work in deviations from the starting rest state (the position sensor and the
reference are read relative to the start position, so a rest state exists also when
``F(0) ≠ 1``). Outputs, per run: figures of merit (90 % rise time, overshoot, disturbance
peak, 2 % recovery time) nonlinear beside linear; the agreement ``max|x_nl − x_lin|`` against
``tolerance × scale`` (scale: the step size, the linear disturbance peak, or the largest
stair), the first time they part; and what the nonlinear loop did that the linear one cannot
(time the spool command and the voltage are saturated, fraction of time each metering edge
is open and choked, valve reversals, end-stop contact, pressure range).

See ``docs/simulation.md``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from qftopt.common.progress import progress, status
from qftopt.common.workers import default_workers, fork_map, parent_blas
from qftopt.errors import SpecError
from qftopt.servo import model as pm
from qftopt.servo.section import Member, Scenario, SimulationSpec, parse_simulation
from qftopt.views.timedomain import overshoot, rise_time, settling_time

__all__ = ["OffsetController", "Staircase", "resolve_prefilter", "run", "simulate_design",
           "simulate_designs", "to_dict", "figure", "make_plots", "html_section", "summary_lines"]

EDGES = ("supply->1", "1->exhaust", "supply->2", "2->exhaust")


# --------------------------------------------------------------------------- signals, controller


@dataclass
class OffsetController(pm.LTIController):
    """An :class:`~qftopt.servo.model.LTIController` that reads its inputs
    ``w = [r, x_p, P_L]`` relative to ``offset`` (the start position for ``r`` and ``x_p``)."""

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def output(self, xc, w) -> float:
        return super().output(xc, np.asarray(w, dtype=float) - self.offset)

    def deriv(self, xc, w) -> np.ndarray:
        return super().deriv(xc, np.asarray(w, dtype=float) - self.offset)

    def evaluate(self, xc, w) -> tuple:
        return super().evaluate(xc, np.asarray(w, dtype=float) - self.offset)

    def outputs(self, XC, W) -> np.ndarray:
        return super().outputs(XC, np.asarray(W, dtype=float) - self.offset)


@dataclass(frozen=True)
class Staircase:
    """Piecewise-constant signal: ``levels[0]`` before ``times[0]``, ``levels[k+1]`` from ``times[k]``."""

    times: tuple
    levels: tuple

    def __call__(self, t: float) -> float:
        k = int(np.searchsorted(np.asarray(self.times), t, side="right"))
        return float(self.levels[k])

    @property
    def breakpoints(self) -> tuple:
        return tuple(self.times)


def _signals(sc: Scenario, x0pos: float):
    """Reference (absolute, m) and disturbance (N) signals of a scenario."""
    if sc.kind == "reference_step":
        return pm.Step(sc.t_step, sc.size, x0pos), 0.0 if sc.load == 0 else float(sc.load)
    if sc.kind == "disturbance_step":
        return float(x0pos), pm.Step(sc.t_step, sc.force, sc.load)
    return Staircase(tuple(sc.step_times()), tuple(sc.positions)), 0.0


def _value(sig, t: float) -> float:
    return float(sig(t)) if callable(sig) else float(sig)


def resolve_prefilter(spec, sim: SimulationSpec, design: dict, given=None, settings=None):
    """The prefilter of a design: ``given`` (a Prefilter, or ``(num, den)``), else as the section says.

    Returns
    -------
    (num, den, source) : (list, list, str)
        Coefficients (highest power first); ``source`` is ``fitted``, ``reference``, ``none``,
        ``spec`` or ``given``.
    """
    from qftopt.views import prefilter as pf

    if given is not None:
        if hasattr(given, "num"):
            return list(given.num), list(given.den), "given"
        return list(given[0]), list(given[1]), "given"
    if sim.prefilter == "none":
        return [1.0], [1.0], "none"
    if sim.prefilter == "reference":
        f = pf.reference_prefilter(spec, settings)
        if f is None:
            raise SpecError("prefilter 'reference' needs views.reference_prefilter in the spec",
                            "simulation.prefilter", file=spec.file)
        return f.num, f.den, "reference"
    if sim.prefilter == "fitted":
        from qftopt.views.settings import resolve

        st = resolve(spec, settings)
        if "tracking" not in st.nodes or "reference" not in st.nodes:
            raise SpecError("prefilter 'fitted' needs a tracking (spread) spec; give num/den or 'none'",
                            "simulation.prefilter", file=spec.file)
        data = pf.tracking_data(spec, design, st)
        f = pf.fit_prefilter(spec, design, st, data=data)
        return f.num, f.den, "fitted"
    num, den = sim.prefilter
    return list(num), list(den), "spec"


def gains(sim: SimulationSpec, design: dict) -> dict:
    """Controller gains ``Kp, Ki, K_PL, tau_HP`` of a design (via ``simulation.controller``)."""
    return {k: float(design[v]) if isinstance(v, str) else float(v) for k, v in sim.controller.items()}


# --------------------------------------------------------------------------- one run


def _linear_response(Acl, Bcl, Ccl, h: float, u: np.ndarray) -> np.ndarray:
    """Exact response of ``x' = A x + B u`` to inputs constant on each grid interval
    (``u[k]`` on ``[t_k, t_k+1)``), from rest; returns output row 0 at the grid points."""
    n, m = Bcl.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = Acl * h, Bcl * h
    E = expm(big)
    Phi, Gam = E[:n, :n], E[:n, n:]
    drive = np.asarray(u, dtype=float) @ Gam.T  # Gam u[k] for every k at once
    X = np.empty((len(u), n))
    x = np.zeros(n)
    for k in range(len(u)):
        X[k] = x
        x = Phi @ x + drive[k]
    return X @ Ccl[0]


def _zoh_runs(p, ctrl: pm.LTIController, lin, x0, xc0, offset, ref, dist, grid, Ts):
    """Sampled-data loops: the controller discretized (ZOH) at Ts; nonlinear and linear plants."""
    from scipy.signal import cont2discrete

    Ad, Bd, Cd, Dd, _ = cont2discrete((ctrl.A, ctrl.B, ctrl.C, ctrl.D), Ts, method="zoh")
    nk = len(grid)
    # nonlinear
    x, xc = np.array(x0, float), np.array(xc0, float)
    X = np.empty((nk, 5))
    U = np.empty(nk)
    atol = np.array([1e-9, 1e-8, 1e-3, 1e-3, 1e-11])
    ok, msg = True, ""
    for k, tk in enumerate(grid):
        X[k] = x
        w = np.array([_value(ref, tk), x[0], x[2] - x[3]]) - offset
        u = float((Cd @ xc + Dd @ w)[0])
        U[k] = u
        xc = Ad @ xc + Bd @ w
        if k + 1 < nk:
            d = _value(dist, tk)
            sol = solve_ivp(lambda t, y: pm.derivatives(t, y, u, d, p), (tk, grid[k + 1]), x,
                            method="LSODA", rtol=1e-7, atol=atol)
            if sol.status < 0:
                ok, msg = False, sol.message
                X[k + 1:] = np.nan
                U[k + 1:] = np.nan
                break
            x = sol.y[:, -1]
    # linear (plant discretized exactly for held u and d)
    n = 5
    big = np.zeros((n + 2, n + 2))
    big[:n, :n], big[:n, n], big[:n, n + 1] = lin.A * Ts, lin.B[:, 0] * Ts, lin.E[:, 0] * Ts
    E = expm(big)
    Phi, Gu, Gd = E[:n, :n], E[:n, n], E[:n, n + 1]
    dx, xcl = np.zeros(n), np.array(xc0, float)
    yl = np.empty(nk)
    d0 = _value(dist, 0.0)
    pl0 = x0[2] - x0[3]
    for k, tk in enumerate(grid):
        yl[k] = dx[0]
        w = np.array([_value(ref, tk) - offset[0], dx[0], dx[2] - dx[3] + pl0 - offset[2]])
        u = float((Cd @ xcl + Dd @ w)[0])
        xcl = Ad @ xcl + Bd @ w
        dx = Phi @ dx + Gu * u + Gd * (_value(dist, tk) - d0)
    return X, U, yl, ok, msg


def _figures(kind: str, t: np.ndarray, y: np.ndarray, sc: Scenario, f0: float) -> dict:
    """Figures of merit of one response ``y`` (deviation from the start, m) on grid ``t``."""
    k0 = int(np.searchsorted(t, sc.t_step - 1e-12))
    ts, ys = t[k0:] - t[k0], y[k0:]
    if kind == "reference_step":
        final = f0 * sc.size
        return {"rise_time_90_s": rise_time(ts, ys, final), "overshoot_pct": overshoot(ys, final),
                "final_value_m": float(ys[-1]), "target_m": final}
    if kind == "disturbance_step":
        a = np.abs(ys)
        i = int(np.argmax(a))
        return {"disturbance_peak_m": float(a[i]), "peak_per_newton_m_per_N": float(a[i] / abs(sc.force)),
                "peak_time_s": float(ts[i]), "recovery_2pct_s": settling_time(ts, ys),
                "final_value_m": float(ys[-1])}
    x0 = sc.positions[0]
    stairs = []
    times = sc.step_times() + [t[-1] + 1e-9]
    for j in range(1, len(sc.positions)):
        a, b = np.searchsorted(t, times[j - 1] - 1e-12), np.searchsorted(t, times[j] - 1e-12)
        tt, yy = t[a:b] - t[a], y[a:b] - f0 * (sc.positions[j - 1] - x0)
        final = f0 * (sc.positions[j] - sc.positions[j - 1])
        stairs.append({"from_m": sc.positions[j - 1], "to_m": sc.positions[j],
                       "rise_time_90_s": rise_time(tt, yy, final), "overshoot_pct": overshoot(yy, final)})
    return {"rise_time_90_s": float(np.nanmax([s["rise_time_90_s"] for s in stairs])),
            "overshoot_pct": float(np.max([s["overshoot_pct"] for s in stairs])), "stairs": stairs}


def _saturation(p, t, X, u_cmd, t_step) -> dict:
    """What the nonlinear loop did after the first step (fractions of that time)."""
    sel = t >= t_step - 1e-12
    tt, x, uc = t[sel], X[sel], u_cmd[sel]
    span = float(tt[-1] - tt[0]) if len(tt) > 1 else 0.0
    wts = np.gradient(tt) if len(tt) > 1 else np.ones(1)

    def frac(mask):
        return float(np.sum(wts[mask]) / np.sum(wts)) if len(tt) > 1 else float(bool(mask.any()))

    P1, P2, xv = x[:, 2], x[:, 3], x[:, 4]
    pos, neg = xv > 0, xv < 0
    ratio = {"supply->1": P1 / p.Ps, "1->exhaust": p.Pa / P1, "supply->2": P2 / p.Ps, "2->exhaust": p.Pa / P2}
    opened = {"supply->1": pos, "1->exhaust": neg, "supply->2": neg, "2->exhaust": pos}
    edges = {e: {"open_fraction": frac(opened[e]), "choked_fraction": frac(opened[e] & (ratio[e] <= p.Pcr)),
                 "min_pressure_ratio_when_open": float(np.min(np.where(opened[e], ratio[e], np.inf)))
                 if opened[e].any() else None} for e in EDGES}
    u_sat = np.abs(uc) > p.u_max
    spool_sat = np.abs(p.kv * np.clip(uc, -p.u_max, p.u_max)) >= p.xv_max * (1 - 1e-9)
    stops = (x[:, 0] > p.x_max) | (x[:, 0] < p.x_min)
    sgn = np.sign(xv[np.abs(xv) > 1e-12])
    return {"window_s": span, "spool_saturated_fraction": frac(spool_sat),
            "spool_saturated_s": frac(spool_sat) * span,
            "voltage_saturated_fraction": frac(u_sat), "voltage_saturated_s": frac(u_sat) * span,
            "end_stop_fraction": frac(stops), "max_abs_spool_over_limit": float(np.max(np.abs(xv)) / p.xv_max),
            "max_abs_u_cmd_V": float(np.max(np.abs(uc))), "valve_reversals": int(np.sum(sgn[1:] != sgn[:-1])),
            "P1_range_Pa": [float(P1.min()), float(P1.max())], "P2_range_Pa": [float(P2.min()), float(P2.max())],
            "edges": edges}


def _diagnosis(agree: dict, sat: dict) -> str:
    if agree["agrees"]:
        return "matches the linear loop within the tolerance"
    why = []
    if sat["spool_saturated_fraction"] > 0:
        why.append(f"spool command saturated {sat['spool_saturated_s']:.3g} s")
    if sat["voltage_saturated_fraction"] > 0:
        why.append(f"voltage saturated {sat['voltage_saturated_s']:.3g} s")
    ch = [f"{e} choked {100 * v['choked_fraction']:.3g} %" for e, v in sat["edges"].items() if v["choked_fraction"] > 0]
    why += ch or ["no edge choked"]
    if sat["end_stop_fraction"] > 0:
        why.append(f"on an end stop {100 * sat['end_stop_fraction']:.3g} %")
    if not sat["spool_saturated_fraction"] and not sat["voltage_saturated_fraction"] and not ch:
        why.append("large-signal flow function / volume and pressure changes (no hard limit reached)")
    return f"parts from the linear loop at t = {agree['parts_at_s']:.4g} s: " + "; ".join(why)


def run(sim: SimulationSpec, sc: Scenario, member: Member, g: dict, num, den) -> dict:
    """One scenario on one member: nonlinear and linear closed loop, figures, agreement, saturation.

    Returns
    -------
    dict
        ``t``, ``x_nl``, ``x_lin`` (deviation of x_p from the start, m), ``x_v``, ``u``, plus the
        plain-data entries ``nonlinear``, ``linear`` (figures of merit), ``agreement``,
        ``saturation``, ``diagnosis``, ``success``, ``seconds``.
    """
    t_start = time.perf_counter()
    p = sim.params.replace(M=member.M, b=member.b, tau_v=member.tau_v)
    x0pos = sc.start_position(member)
    x0, u0 = pm.equilibrium(p, x0pos, sc.load)
    ctrl = pm.pi_pressure_feedback_controller(g["Kp"], g["Ki"], g["K_PL"], g["tau_HP"], num, den)
    offset = np.array([x0pos, x0pos, 0.0])
    octrl = OffsetController(ctrl.A, ctrl.B, ctrl.C, ctrl.D, offset=offset)
    ref, dist = _signals(sc, x0pos)
    w0 = np.array([0.0, 0.0, x0[2] - x0[3]])  # deviations at rest before the first step
    xc0 = pm.initial_controller_state(ctrl, w0, u0)
    h = sim.output_step
    nk = int(round(sc.duration / h)) + 1
    grid = np.arange(nk) * h
    lin = pm.linearize(p, x0pos, sc.load)
    f0 = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
    if sim.sample_time is None:
        res = pm.simulate(p, octrl, (0.0, grid[-1]), x0=x0, reference=ref, disturbance=dist, xc0=xc0,
                          t_eval=grid)
        ok, msg = res.success, res.message
        X, ucmd = res.x, res.u_cmd
        if len(res.t) != nk:  # failed run: pad
            Xf = np.full((nk, 5), np.nan)
            Xf[:len(res.t)] = X
            uf = np.full(nk, np.nan)
            uf[:len(res.t)] = ucmd
            X, ucmd = Xf, uf
        Acl, Bcl, Ccl, _ = pm.linear_closed_loop(lin, ctrl)
        rd = np.array([_value(ref, tk) - x0pos for tk in grid])
        dd = np.array([_value(dist, tk) - sc.load for tk in grid])
        y_lin = _linear_response(Acl, Bcl, Ccl, h, np.column_stack([rd, dd]))
        n_restarts = res.n_restarts
    else:
        X, ucmd, y_lin, ok, msg = _zoh_runs(p, ctrl, lin, x0, xc0, offset, ref, dist, grid, sim.sample_time)
        n_restarts = 0
    y_nl = X[:, 0] - x0pos
    if sc.kind == "reference_step":
        scale = abs(sc.size)
    elif sc.kind == "disturbance_step":
        scale = float(np.max(np.abs(y_lin)))
    else:
        scale = float(np.max(np.abs(np.asarray(sc.positions) - sc.positions[0])))
    dev = y_nl - y_lin
    lim = sim.tolerance * scale
    over = np.nonzero(~(np.abs(dev) <= lim))[0]
    agree = {"max_abs_deviation_m": float(np.nanmax(np.abs(dev))) if ok else float("nan"),
             "scale_m": scale, "relative_deviation": float(np.nanmax(np.abs(dev)) / scale) if ok else float("nan"),
             "tolerance": sim.tolerance, "agrees": bool(ok and len(over) == 0),
             "parts_at_s": float(grid[over[0]]) if len(over) else None,
             "parts_after_step_s": float(grid[over[0]] - sc.t_step) if len(over) else None}
    good = np.all(np.isfinite(X), axis=1)
    sat = _saturation(p, grid[good], X[good], ucmd[good], sc.t_step)
    return {"member": member.name, "scenario": sc.name, "start_position_m": x0pos,
            "success": bool(ok), "message": msg, "n_restarts": n_restarts,
            "nonlinear": _figures(sc.kind, grid[good], y_nl[good], sc, f0),
            "linear": _figures(sc.kind, grid, y_lin, sc, f0),
            "agreement": agree, "saturation": sat, "diagnosis": _diagnosis(agree, sat) if ok else f"failed: {msg}",
            "seconds": time.perf_counter() - t_start,
            "t": grid, "x_nl": y_nl, "x_lin": y_lin, "x_v": X[:, 4], "u": np.clip(ucmd, -p.u_max, p.u_max),
            "dev_over_tol": dev / lim}


# --------------------------------------------------------------------------- designs


_WORST = (("rise_time_90_s", np.nanmax), ("overshoot_pct", np.nanmax), ("disturbance_peak_m", np.nanmax),
          ("recovery_2pct_s", np.nanmax))


def _worst(runs: list, which: str) -> dict:
    out = {}
    for key, fn in _WORST:
        vals = [r[which].get(key) for r in runs if r[which].get(key) is not None]
        if vals:
            arr = np.array(vals, dtype=float)
            out[key] = float(fn(arr)) if np.any(~np.isnan(arr)) else float("nan")
    return out


def simulate_design(spec, design: dict, name: str = "design", scenario: str | None = None,
                    prefilter=None, sim: SimulationSpec | None = None, settings=None, quiet: bool = False) -> dict:
    """Every scenario (or one) of the ``simulation:`` section for one design.

    Parameters
    ----------
    spec : Spec
    design : dict
        Tunable values.
    name : str
    scenario : str, optional
        Only this scenario.
    prefilter : Prefilter or (num, den), optional
        Use this prefilter instead of the section's choice (e.g. the one
        :func:`qftopt.report.analyze` fitted).
    quiet : bool
        No progress bar (it is shown on stderr only when that is a terminal).

    Returns
    -------
    dict
        ``name``, ``design``, ``gains``, ``prefilter`` (num, den, source, F(0)), ``scenarios``
        (name → {``kind``, ``runs`` list of :func:`run` results, ``worst`` nonlinear / linear,
        ``agrees``}), ``seconds``.
    """
    t0 = time.perf_counter()
    plan = _plan(spec, design, name, scenario, prefilter, sim, settings)
    bar = progress(plan["jobs"], f"simulate {name}", unit="run", quiet=quiet)
    runs = []
    for job in bar:
        status(bar, f"{job[1]} / {job[2]}")
        runs.append(_run_job(plan, job))
    return _assemble(plan, runs, time.perf_counter() - t0)


def _plan(spec, design: dict, name: str, scenario, prefilter, sim, settings) -> dict:
    """What :func:`simulate_design` runs for one design: the gains, the prefilters (resolved
    once per choice) and the jobs ``(index, scenario, member, prefilter)`` in order."""
    sim = sim or parse_simulation(spec)
    if sim is None:
        raise SpecError("the spec has no simulation: section (see docs/simulation.md)", "simulation", file=spec.file)
    design = spec.validate_design(design)
    names = list(sim.scenarios)
    if scenario is not None:
        if scenario not in sim.scenarios:
            raise SpecError(f"unknown scenario {scenario!r}; scenarios: {', '.join(names)}",
                            "simulation.scenarios", file=spec.file)
        names = [scenario]
    cache: dict = {}

    def pre_of(choice):
        key = repr(choice)
        if key not in cache:
            given = prefilter if choice == sim.prefilter else None
            with parent_blas():  # a fit gives in a worker what it gives serially
                num, den, source = resolve_prefilter(spec, dataclasses.replace(sim, prefilter=choice), design,
                                                     given, settings)
            cache[key] = {"num": num, "den": den, "source": source,
                          "dc_gain": float(np.polyval(num, 0.0) / np.polyval(den, 0.0))}
        return cache[key]

    main = pre_of(sim.prefilter)
    pres = {sn: pre_of(sim.scenarios[sn].prefilter if sim.scenarios[sn].prefilter is not None else sim.prefilter)
            for sn in names}
    jobs = [(i, sn, m) for i, (sn, m) in enumerate((sn, m) for sn in names for m in sim.scenarios[sn].members)]
    return {"sim": sim, "name": name, "design": design, "gains": gains(sim, design), "prefilter": main,
            "names": names, "pres": pres, "jobs": jobs}


def _run_job(plan: dict, job: tuple) -> dict:
    """One job of a plan: :func:`run` of a scenario on a member."""
    _, sn, m = job
    sim = plan["sim"]
    pre = plan["pres"][sn]
    return run(sim, sim.scenarios[sn], sim.members[m], plan["gains"], pre["num"], pre["den"])


def _assemble(plan: dict, runs: list, seconds: float) -> dict:
    """The result of :func:`simulate_design` from a plan and its runs (in the plan's job order)."""
    sim = plan["sim"]
    out = {"name": plan["name"], "design": plan["design"], "gains": plan["gains"], "prefilter": plan["prefilter"],
           "scenarios": {}}
    done: dict = {}
    for (_, sn, _m), r in zip(plan["jobs"], runs):
        done.setdefault(sn, []).append(r)
    for sn in plan["names"]:
        sc = sim.scenarios[sn]
        runs_ = done.get(sn, [])
        out["scenarios"][sn] = {
            "kind": sc.kind, "settings": sc.to_dict(), "prefilter": plan["pres"][sn], "runs": runs_,
            "worst": {"nonlinear": _worst(runs_, "nonlinear"), "linear": _worst(runs_, "linear")},
            "max_relative_deviation": float(np.nanmax([r["agreement"]["relative_deviation"] for r in runs_])),
            "agrees": all(r["agreement"]["agrees"] for r in runs_),
            "spool_saturated_s": float(max(r["saturation"]["spool_saturated_s"] for r in runs_)),
            "voltage_saturated_s": float(max(r["saturation"]["voltage_saturated_s"] for r in runs_)),
            "max_choked_fraction": float(max(v["choked_fraction"] for r in runs_
                                             for v in r["saturation"]["edges"].values())),
        }
    out["seconds"] = seconds
    return out


def simulate_designs(spec, designs: dict, scenario: str | None = None, prefilters: dict | None = None,
                     settings=None, quiet: bool = False, workers: int | None = None) -> dict:
    """:func:`simulate_design` for every design (name → tunable values).

    The runs (every scenario and member of every design) are independent: they are spread
    over forked worker processes (:func:`fork_map`, ``workers`` of them, default one per
    core) and the results are the same as the serial ones, bit for bit (same code, same
    inputs, no randomness). ``seconds`` of a design is then the sum of its runs' times."""
    sim = parse_simulation(spec)
    if sim is None:
        raise SpecError("the spec has no simulation: section (see docs/simulation.md)", "simulation", file=spec.file)
    prefilters = prefilters or {}
    if default_workers(workers) <= 1:
        return {n: simulate_design(spec, d, n, scenario, prefilters.get(n), sim, settings, quiet)
                for n, d in designs.items()}
    t0 = time.perf_counter()
    plans = {n: _plan(spec, d, n, scenario, prefilters.get(n), sim, settings) for n, d in designs.items()}
    prep = (time.perf_counter() - t0) / max(len(plans), 1)
    jobs = [(n, job) for n, plan in plans.items() for job in plan["jobs"]]
    bar = progress(range(len(jobs)), "simulate", total=len(jobs), unit="run", quiet=quiet)
    done = fork_map(lambda nj: _run_job(plans[nj[0]], nj[1]), jobs, workers,
                    each=(lambda i: bar.update(1)) if hasattr(bar, "update") else None)
    if hasattr(bar, "close"):
        bar.close()
    out = {}
    for n, plan in plans.items():
        runs = [r for (m, _), r in zip(jobs, done) if m == n]
        out[n] = _assemble(plan, runs, prep + sum(r["seconds"] for r in runs))
    return out


_ARRAYS = ("t", "x_nl", "x_lin", "x_v", "u", "dev_over_tol")


def to_dict(spec, results: dict) -> dict:
    """Plain data for JSON (time series left out): the section as parsed and every design's results."""
    sim = parse_simulation(spec)
    designs = {}
    for n, r in results.items():
        d = {k: v for k, v in r.items() if k != "scenarios"}
        d["scenarios"] = {}
        for sn, s in r["scenarios"].items():
            s2 = {k: v for k, v in s.items() if k != "runs"}
            s2["runs"] = [{k: v for k, v in run_.items() if k not in _ARRAYS} for run_ in s["runs"]]
            d["scenarios"][sn] = s2
        designs[n] = d
    return {"spec": spec.name, "simulation": sim.to_dict() if sim else None, "designs": designs}


# --------------------------------------------------------------------------- text, figures, HTML


def _fmt(v, unit="", scale=1.0, digits=4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞ (not recovered)"
    return f"{v * scale:.{digits}g}{(' ' + unit) if unit else ''}"


_ROWS = (("rise_time_90_s", "90 % rise time", "s", 1.0), ("overshoot_pct", "overshoot", "%", 1.0),
         ("disturbance_peak_m", "disturbance peak", "mm", 1e3), ("recovery_2pct_s", "2 % recovery time", "s", 1.0))


def summary_lines(results: dict) -> list:
    """Human-readable lines: per design and scenario, worst figures nonlinear vs linear, agreement."""
    lines = []
    for n, r in results.items():
        pre = r["prefilter"]
        lines.append(f"design {n}: Kp {r['gains']['Kp']:.4g} V/m, Ki {r['gains']['Ki']:.4g} V/(m s), "
                     f"K_PL {r['gains']['K_PL']:.4g} V/Pa, tau_HP {r['gains']['tau_HP']:.4g} s; "
                     f"prefilter {pre['source']} (F(0) = {pre['dc_gain']:.4g}); {r['seconds']:.2f} s")
        for sn, s in r["scenarios"].items():
            figs = []
            for key, label, unit, sc in _ROWS:
                if key in s["worst"]["nonlinear"]:
                    figs.append(f"{label} {_fmt(s['worst']['nonlinear'][key], unit, sc)} "
                                f"(linear {_fmt(s['worst']['linear'].get(key), unit, sc)})")
            lines.append(f"  {sn} [{s['kind']}, {len(s['runs'])} members]: " + ", ".join(figs))
            lines.append(f"    max |nonlinear - linear| = {100 * s['max_relative_deviation']:.3g} % of scale "
                         f"(tolerance {100 * s['runs'][0]['agreement']['tolerance']:.3g} %): "
                         f"{'agrees' if s['agrees'] else 'parts'}; spool saturated up to "
                         f"{s['spool_saturated_s']:.3g} s, voltage {s['voltage_saturated_s']:.3g} s, "
                         f"max choked fraction {100 * s['max_choked_fraction']:.3g} %")
            if not s["agrees"]:
                worst = max(s["runs"], key=lambda r_: r_["agreement"]["relative_deviation"])
                lines.append(f"    {worst['member']}: {worst['diagnosis']}")
    return lines


def figure(result: dict):
    """One figure per design: per scenario, x_p nonlinear (solid) vs linear (dashed), the deviation
    in units of the tolerance (band ±1), and the spool opening relative to its limit."""
    from qftopt.views.plot import _colors, plt

    scs = result["scenarios"]
    fig, axes = plt.subplots(len(scs), 3, figsize=(14, 2.8 * len(scs)), squeeze=False)
    for i, (sn, s) in enumerate(scs.items()):
        cols = _colors(len(s["runs"]))
        a0, a1, a2 = axes[i]
        for c, r in zip(cols, s["runs"]):
            unit = 1e3
            a0.plot(r["t"], r["x_nl"] * unit, color=c, lw=1.4, label=f"{r['member']} nonlinear")
            a0.plot(r["t"], r["x_lin"] * unit, color=c, lw=1.0, ls="--", label=f"{r['member']} linear")
            a1.plot(r["t"], r["dev_over_tol"], color=c, lw=1.0, label=r["member"])
            a2.plot(r["t"], r["x_v"] / 1e-3, color=c, lw=1.0)
        a0.set_title(f"{result['name']} · {sn}: x_p − x_p0 (mm)", fontsize=9)
        a1.axhspan(-1, 1, color="0.85", zorder=0)
        a1.set_title(f"(nonlinear − linear) / (tolerance·scale); band = ±tolerance "
                     f"{100 * s['runs'][0]['agreement']['tolerance']:.2g} %", fontsize=9)
        lim = max(1.5, min(float(np.nanmax(np.abs(np.concatenate([r["dev_over_tol"] for r in s["runs"]])))) * 1.1, 1e4))
        a1.set_ylim(-lim, lim)
        if lim > 20:
            a1.set_yscale("symlog", linthresh=1.0)
        a2.set_title("spool x_v (mm); limit ±1 mm", fontsize=9)
        for a in axes[i]:
            a.set_xlabel("t (s)", fontsize=8)
        if i == 0:
            a0.legend(fontsize=7, ncol=2)
    from qftopt.views.plot import fixed_layout

    fixed_layout(fig, left=0.6, right=0.15, bottom=0.45, top=0.3, wspace=0.6, hspace=0.65)
    return fig


def simulation_png(result: dict) -> bytes:
    """:func:`figure` of one design's result as the PNG the report embeds."""
    from qftopt.views import plot

    fig = figure(result)
    png = plot.figure_bytes(fig, "png")
    plot.plt.close(fig)
    return png


def make_plots(spec, results: dict, out_dir: str) -> list:
    """Write one figure per design (``simulate_<design>.png/.svg``) into ``out_dir``."""
    from qftopt.errors import OutputError
    from qftopt.views.plot import save

    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise OutputError(f"{out_dir}: is a file, expected a folder")
    paths = []
    for n, r in results.items():
        slug = "".join(c if c.isalnum() or c in "-_" else "_" for c in n)
        paths += save(figure(r), os.path.join(out_dir, f"simulate_{slug}"), [spec.file])
    return paths


def html_section(spec, results: dict, images: dict | None = None) -> str:
    """The report section: figures of merit nonlinear beside linear per design, agreement and
    saturation per scenario, and the response figures (``images``: their PNG by design, else
    drawn here, in forked worker processes)."""
    import base64
    import html

    e = lambda x: html.escape(str(x))  # noqa: E731
    sim = parse_simulation(spec)
    names = list(results)
    h = ["<h2>Nonlinear simulation (paper eq. (1)–(2))</h2>",
         f"<p>Model <code>{e(sim.model)}</code>, supply {sim.params.Ps / 1e5:.3g} bar absolute, valve gain "
         f"K<sub>f</sub> = {sim.params.Kf * 1e3:.4g} mm, spool limit ±{sim.params.xv_max * 1e3:g} mm, voltage "
         f"±{sim.params.u_max:g} V, end stops {sim.params.x_min:g}…{sim.params.x_max:g} m; controller "
         + ("continuous" if sim.sample_time is None else f"sampled at T<sub>s</sub> = {sim.sample_time:g} s (ZOH)")
         + f". The linear loop is the Jacobian of the same model at the same start; agreement tolerance "
         f"{100 * sim.tolerance:g} % of the scale (step size, linear disturbance peak, largest stair). "
         "Values: worst over the members; linear in parentheses.</p>",
         "<table><tr><th>scenario</th><th>figure</th>" + "".join(f"<th>{e(n)}</th>" for n in names) + "</tr>"]
    scen = list(next(iter(results.values()))["scenarios"])
    for sn in scen:
        s0 = results[names[0]]["scenarios"][sn]
        keys = [k for k in _ROWS if k[0] in s0["worst"]["nonlinear"]]
        for key, label, unit, sc in keys:
            h.append(f"<tr><td>{e(sn)} ({e(s0['kind'])})</td><td>{e(label)}</td>" + "".join(
                f"<td>{_fmt(results[n]['scenarios'][sn]['worst']['nonlinear'].get(key), unit, sc)} "
                f"({_fmt(results[n]['scenarios'][sn]['worst']['linear'].get(key), unit, sc)})</td>" for n in names)
                + "</tr>")
        h.append(f"<tr><td>{e(sn)}</td><td>max |nonlinear − linear| / scale</td>" + "".join(
            f"<td class='{'ok' if results[n]['scenarios'][sn]['agrees'] else 'bad'}'>"
            f"{100 * results[n]['scenarios'][sn]['max_relative_deviation']:.3g} %"
            f"{'' if results[n]['scenarios'][sn]['agrees'] else ' (parts)'}</td>" for n in names) + "</tr>")
        h.append(f"<tr><td>{e(sn)}</td><td>spool / voltage saturated, max choked</td>" + "".join(
            f"<td>{results[n]['scenarios'][sn]['spool_saturated_s']:.3g} s / "
            f"{results[n]['scenarios'][sn]['voltage_saturated_s']:.3g} s, "
            f"{100 * results[n]['scenarios'][sn]['max_choked_fraction']:.3g} %</td>" for n in names) + "</tr>")
    h.append("</table>")
    if not images or any(n not in images for n in names):
        images = dict(zip(names, fork_map(lambda n: simulation_png(results[n]), names)))
    for n, r in results.items():
        notes = [f"{sn}/{run_['member']}: {run_['diagnosis']}" for sn, s in r["scenarios"].items()
                 for run_ in s["runs"] if not run_["agreement"]["agrees"]]
        h.append(f"<h3>{e(n)}: nonlinear (solid) and linear (dashed)</h3>")
        h.append(f"<p>Prefilter {e(r['prefilter']['source'])}: num {e([round(c, 6) for c in r['prefilter']['num']])}, "
                 f"den {e([round(c, 6) for c in r['prefilter']['den']])}.</p>")
        if notes:
            h.append("<ul>" + "".join(f"<li>{e(x)}</li>" for x in notes) + "</ul>")
        data = base64.b64encode(images[n]).decode("ascii")
        h.append(f'<img alt="nonlinear simulation {e(n)}" src="data:image/png;base64,{data}">')
    return "\n".join(h)
