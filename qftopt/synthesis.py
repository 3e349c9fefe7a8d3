"""Minimum-objective synthesis: multi-start Ipopt on samples, exchange rounds, checker verdict.

The semi-infinite problem (every member, every frequency) is solved by outer approximation:

1. sample the design members on each spec's coarse grid; keep in the NLP only the active and
   near-active samples (constraint generation: solve, evaluate every candidate sample, add the
   violated ones, re-solve);
2. solve from several starts (reference designs, initial values, a seeded spread inside the
   bounds) and keep the best local optimum;
3. let the checker judge it; add the frequencies and members where it found the worst margins
   to the samples; re-solve warm-started; repeat until the checker verifies, or the round limit;
4. if no start is feasible, minimize the largest violation (dB) instead and report it.

The verdict is always the full checker's (:func:`qftopt.check.check`), never Ipopt's status.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from . import expr as ex
from . import members as mem
from .active_nlp import ActiveNLP
from .check import CheckReport, check, check_many
from .errors import SpecError
from .nlp import SampleSet, Scaling, SpecModel
from .spec import CheckSettings, Spec, load_spec
from .threads import single_blas_thread

WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-8,
              "warm_start_bound_frac": 1e-8, "warm_start_slack_bound_push": 1e-8,
              "warm_start_slack_bound_frac": 1e-8, "warm_start_mult_bound_push": 1e-8}
"""Ipopt options for a re-solve from the previous solution and its multipliers (a few rows added)."""

ROWS_PER_FREQUENCY = 4
"""Members per frequency and spec that enter the NLP at once (the worst ones)."""

NEAR_MISS_TOLERANCES = 10.0
"""A quick check that misses by at most this many checker tolerances is a near miss: the
re-solve that adds its critical points goes straight to the verdict (the spec's own checker
settings), without another quick check first."""

VIOLATION_DB = 1e-6
"""A sample with margin below −VIOLATION_DB (dB) is violated in the NLP."""


@dataclass
class SolveOptions:
    """Options of :func:`solve`.

    Attributes
    ----------
    starts : int
        Seeded random starts inside the bounds, besides the reference designs and initial values.
    seed : int
    max_rounds : int
        Exchange rounds.
    coarse_points_per_decade : int or None
        First-round grid density (default: each spec's ``omega.points_per_decade``, else 10).
    max_seconds : float or None
        Time limit; the best verified design so far is returned when it is hit.
    near_db : float
        Samples with a margin below this (dB) at a start enter the NLP.
    round_random_members : int
        Random members per scenario of the quick checks between rounds (the final verdict
        always uses the spec's ``check`` settings, and so does the round after a quick check
        that missed by at most :data:`NEAR_MISS_TOLERANCES` checker tolerances).
    ipopt : dict
        Extra Ipopt options.
    progress : callable or None
        Called with a dict per round.
    parallel : bool
        Judge the reference designs in a second process while optimizing.
    """

    starts: int = 4
    seed: int = 0
    max_rounds: int = 12
    coarse_points_per_decade: int | None = None
    max_seconds: float | None = None
    near_db: float = 3.0
    round_random_members: int = 200
    ipopt: dict = field(default_factory=dict)
    progress: Callable | None = None
    parallel: bool = True


@dataclass
class Result:
    """The outcome of :func:`solve`.

    Attributes
    ----------
    design : dict
        Tunable → value (SI): the optimum, or the least-violation design if infeasible.
    objective : float
    verified : bool
        The full checker's verdict on ``design``.
    stable : bool
    status : str
        ``"verified"``, ``"not_verified"``, ``"infeasible"``, ``"time_limit"``, ``"interrupted"``.
    message : str
        What happened and what the user can change.
    report : CheckReport
        The checker's report on ``design``.
    references : dict
        Reference design name → CheckReport.
    rounds : list of dict
        One entry per exchange round.
    least_violation_db : float or None
        For an infeasible problem: the smallest achievable largest violation (dB, positive),
        as the checker measures it on the least-violation design.
    binding : list of dict
        For an infeasible problem: the specs, frequencies and members that bind.
    solve_seconds : float
    nlp : dict
        Size of the last NLP: ``variables``, ``constraints``, ``candidates``, ``ipopt_iterations``.
    """

    design: dict
    objective: float
    verified: bool
    stable: bool
    status: str
    message: str
    report: CheckReport
    references: dict
    rounds: list
    least_violation_db: float | None
    binding: list
    solve_seconds: float
    nlp: dict

    def to_dict(self) -> dict:
        """The JSON of ``qftopt solve``."""
        rep = self.report.to_dict()
        return {
            "design": self.design,
            "objective": self.objective,
            "verified": self.verified,
            "stable": self.stable,
            "status": self.status,
            "message": self.message,
            "least_violation_db": self.least_violation_db,
            "binding": self.binding,
            "rounds": self.rounds,
            "specs": rep["specs"],
            "stability": rep["stability"],
            "design_frequency_verdict": rep.get("design_frequency_verdict"),
            "verdict_summary": rep.get("verdict_summary"),
            "margins": rep.get("margins"),
            "reference_designs": {
                name: {"objective": r_obj, "verified": r.verified, "stable": r.stable,
                       "worst_margin_db": r.worst_margin_db}
                for name, (r, r_obj) in self.references.items()
            },
            "nlp": self.nlp,
            "solve_seconds": self.solve_seconds,
        }


class _Samples:
    """The sampled problem: members × per-spec frequencies, with data for every candidate."""

    def __init__(self, spec: Spec, scaling: Scaling, family: mem.Family, omegas: list):
        self.spec = spec
        self.scaling = scaling
        self.models = [SpecModel(spec, item, scaling) for item in spec.specs]
        self.family = family
        self.omegas = [np.unique(w) for w in omegas]
        self.sets: list[SampleSet] = []
        self._rebuild()

    def _rebuild(self) -> None:
        self.sets = [SampleSet(m, w, len(self.family), m.data(self.family, w), m.bound_db(w), self.family)
                     for m, w in zip(self.models, self.omegas)]

    @property
    def candidates(self) -> int:
        return int(sum(len(s.data) for s in self.sets))

    def add(self, members: mem.Family | None, freqs: dict) -> int:
        """Add members (to every spec) and frequencies (per spec index); returns how many are new."""
        added = 0
        if members is not None and len(members):
            before = len(self.family)
            self.family = mem.dedupe(mem.concat([self.family, members]))
            added += len(self.family) - before
        for k, ws in freqs.items():
            if self.spec.specs[k].design_frequencies is not None:
                continue  # design-frequency mode: only the listed frequencies
            new = np.setdiff1d(np.round(ws, 12), np.round(self.omegas[k], 12))
            if len(new):
                self.omegas[k] = np.unique(np.concatenate([self.omegas[k], new]))
                added += len(new)
        if added:
            self._rebuild()
        return added


def canonical_order(xs: list) -> list:
    """Starts sorted by their scaled coordinates (rounded to 12 digits)."""
    return sorted(xs, key=lambda x: tuple(np.round(np.asarray(x, dtype=float), 12)))


def _objective_function(spec: Spec, scaling: Scaling) -> ca.Function:
    x = ca.SX.sym("x", len(scaling.names))
    env = scaling.symbols(x)
    value = ex.evaluate(spec.objective, ex.NUMPY, lambda n: env[n])
    return ca.Function("objective", [x], [ca.SX(value) if not isinstance(value, ca.SX) else value])


def _local_minima_rows(m: np.ndarray, below: float) -> np.ndarray:
    """Flat indices of the per-member local minima along frequency of ``m`` that are below ``below``."""
    left = np.concatenate([np.full((m.shape[0], 1), np.inf), m[:, :-1]], axis=1)
    right = np.concatenate([m[:, 1:], np.full((m.shape[0], 1), np.inf)], axis=1)
    return np.flatnonzero((m <= left) & (m <= right) & (m < below))


def _select(samples: _Samples, x: np.ndarray, near_db: float, lv: float = 0.0, spread_k: int = 2) -> list:
    """Rows of every sample set that bind or nearly bind at ``x``.

    Upper and lower specs: each member's local worst frequencies with a margin below
    ``near_db`` (``lv`` is added to margins in the least-violation problem) and within 1 dB of
    the worst member at that frequency. Spread specs: at the local minima over frequency of
    the spread margin below ``near_db`` and their neighbours, the ``spread_k`` highest and
    lowest members.
    """
    active = []
    for ss in samples.sets:
        kind = ss.model.item.kind
        f = ss.values_db(x)
        if kind in ("upper", "lower"):
            m = (ss.bound[None, :] - f) if kind == "upper" else (f - ss.bound[None, :])
            m = m + lv
            rows = _local_minima_rows(m, near_db)
            close = (m <= m.min(axis=0, keepdims=True) + 1.0).ravel()
            rows = rows[close[rows]]
            # At most ROWS_PER_FREQUENCY members per frequency: the worst ones.
            cols = rows % m.shape[1]
            order = np.lexsort((m.ravel()[rows], cols))
            rows, cols = rows[order], cols[order]
            rank = np.arange(len(rows)) - np.searchsorted(cols, cols)
            rows = np.sort(rows[rank < ROWS_PER_FREQUENCY])
        else:
            margin = ss.bound - (f.max(axis=0) - f.min(axis=0)) + lv
            cols = np.flatnonzero(_local_minima_rows(margin[None, :], near_db) >= 0)
            cols = _local_minima_rows(margin[None, :], near_db)
            cols = np.unique(np.clip(np.concatenate([cols - 1, cols, cols + 1]), 0, len(margin) - 1))
            order = np.argsort(f[:, cols], axis=0)
            k = min(spread_k, f.shape[0])
            members = np.concatenate([order[:k], order[-k:]], axis=0)  # (2k, len(cols))
            # Every frequency keeps its current extremes, so the spread cannot escape elsewhere.
            everywhere = np.stack([f.argmax(axis=0), f.argmin(axis=0)]) * f.shape[1] + np.arange(f.shape[1])
            rows = np.unique(np.concatenate([(members * f.shape[1] + cols[None, :]).ravel(), everywhere.ravel()]))
        active.append(rows)
    return active


def _worst_violation(samples: _Samples, x: np.ndarray) -> float:
    """Smallest margin over every candidate sample at ``x`` (dB)."""
    return float(min(np.min(ss.margins(x)) for ss in samples.sets))


class _Solver:
    def __init__(self, spec: Spec, options: SolveOptions):
        self.spec = spec
        self.options = options
        self.scaling = Scaling(spec)
        if not self.scaling.names:
            raise SpecError("every tunable is fixed: nothing to optimize", "tunables", file=spec.file)
        self.objective = _objective_function(spec, self.scaling)
        self.t0 = time.perf_counter()
        # Objective scale: its largest magnitude over the starts that do not depend on ordering
        # (initial design and reference designs), so Ipopt sees O(1) objective values.
        bases = [self._initial_design(), *spec.reference_designs.values()]
        values = [abs(float(self.objective(self.scaling.to_x(d)))) for d in bases]
        values = [v for v in values if np.isfinite(v)]
        self.obj_scale = max(values + [1e-12]) if values else 1.0
        omegas = []
        for item in spec.specs:
            if item.design_frequencies is not None:
                omegas.append(np.array(item.design_frequencies))
            else:
                omegas.append(item.omega.grid(options.coarse_points_per_decade))
        self.samples = _Samples(spec, self.scaling, mem.design_members(spec), omegas)
        self.iterations = 0
        self.last_size: dict = {}
        self.last_status = ""

    def _initial_design(self) -> dict:
        out = {}
        for name, t in self.spec.tunables.items():
            if t.fixed is not None:
                out[name] = t.fixed
            elif t.initial is not None:
                out[name] = t.initial
            else:
                out[name] = np.sqrt(t.min * t.max) if t.log else 0.5 * (t.min + t.max)
        return out

    def starts(self) -> list[np.ndarray]:
        """Reference designs, the initial values and a seeded Latin-hypercube spread.

        Returned in a canonical order (sorted by their scaled coordinates), so that the result
        cannot depend on the order in which starts were listed.
        """
        xs = [self.scaling.to_x(d) for d in self.spec.reference_designs.values()]
        xs.append(self.scaling.to_x(self._initial_design()))
        lo, hi = self.scaling.bounds()
        n = self.options.starts
        if n > 0:
            rng = np.random.default_rng(self.options.seed)
            strata = np.stack([rng.permutation(n) for _ in lo], axis=1)
            u = (strata + rng.uniform(size=strata.shape)) / n
            xs += list(lo + u * (hi - lo))
        unique = []
        for x in xs:
            if not any(np.allclose(x, y, rtol=1e-12, atol=1e-12) for y in unique):
                unique.append(np.asarray(x, dtype=float))
        return canonical_order(unique)

    def time_left(self) -> float:
        if self.options.max_seconds is None:
            return np.inf
        return self.options.max_seconds - (time.perf_counter() - self.t0)

    def local_solve(self, x0: np.ndarray, least_violation: bool = False,
                    shared: list | None = None, refine: bool = False) -> tuple[np.ndarray, dict]:
        """Constraint generation from one start: solve, add violated candidates, re-solve.

        ``shared`` (per-spec row sets) is merged into the first NLP and updated with the final
        active rows, so that later starts of a multi-start begin with the rows that bound
        earlier ones. ``refine``: ``x0`` is a design to improve (an exchange round's re-solve),
        so cold least-violation solves start at its own violation (:meth:`ActiveNLP.solve`).
        """
        active = _select(self.samples, x0, self.options.near_db, 0.0)
        if shared is not None:
            active = [np.union1d(a, s) for a, s in zip(active, shared)]
        x, info = x0, {}
        for _ in range(10):
            ipopt = dict(self.options.ipopt)
            if np.isfinite(self.time_left()):
                ipopt.setdefault("max_wall_time", max(self.time_left(), 0.05))
            # Warm from the last solution only when it is nearly feasible: an iterate of a relaxed
            # problem can lie far outside the feasible set, where Ipopt may wrongly declare
            # infeasibility; then start again from x0.
            warm = x is not x0 and _worst_violation(self.samples, x) + (info.get("t") or 0.0) > -0.3
            if warm:
                ipopt.update(WARM_IPOPT)
            nlp = ActiveNLP(self.samples.sets, active, self.scaling.bounds(), self.objective, self.obj_scale,
                            least_violation, ipopt)
            x, info = nlp.solve(x, info["warm"]) if warm else nlp.solve(x0, local=refine)
            if not np.all(np.isfinite(x)):  # Ipopt gave up on an invalid number: keep the start
                x, info["status"] = np.asarray(x0, dtype=float), info["status"] + " (non-finite iterate)"
            self.last_status = info["status"]
            self.iterations += info["iterations"]
            self.last_size = dict(nlp.size, candidates=self.samples.candidates)
            t = info["t"] if least_violation else 0.0
            if info["status"] == "Infeasible_Problem_Detected" and not least_violation:
                # Ipopt found no feasible point of these rows from this start; more rows only
                # constrain it further (measured: 10 re-solves, 3.4 s, from one start of the
                # paper's multi-start on its final samples). The start has failed.
                break
            if _worst_violation(self.samples, x) + t >= -VIOLATION_DB:
                break  # no candidate sample is violated: the relaxation is exact here
            new = _select(self.samples, x, 1e-3, t)
            grown = False
            for k, rows in enumerate(new):
                extra = np.setdiff1d(rows, active[k])
                if len(extra):
                    active[k] = np.union1d(active[k], extra)
                    grown = True
            if not grown:
                break
        if shared is not None:
            shared[:] = active
        worst = _worst_violation(self.samples, x)
        info["worst_sample_margin_db"] = worst
        info["feasible"] = worst >= -1e-4
        info["objective"] = float(self.objective(x))
        return x, info

    def multistart(self, starts: list, least_violation: bool = False) -> list:
        """Local solutions from every start, best first (feasible before infeasible).

        Ties keep the order of ``starts``; pass them through :func:`canonical_order` (as
        :meth:`starts` does) for an order-independent result.
        """
        out = []
        shared = [np.zeros(0, dtype=int) for _ in self.samples.sets]
        for x0 in starts:
            if self.time_left() <= 0:
                break
            # Sharing the rows that bound earlier starts saves re-solves when minimizing; in the
            # least-violation problem it only grows the NLP (measured on the Table I box: 18.6 s
            # with sharing, 11.7 s without, same least violation).
            x, info = self.local_solve(x0, least_violation, None if least_violation else shared)
            out.append((x, info))
        key = (lambda r: r[1]["t"]) if least_violation else (
            lambda r: (not r[1]["feasible"], r[1]["objective"] if r[1]["feasible"] else -r[1]["worst_sample_margin_db"]))
        out.sort(key=key)
        return out

    def add_critical(self, report: CheckReport, threshold_db: float) -> int:
        """Add the checker's local worst points with a margin below ``threshold_db``."""
        members, freqs = [], {}
        for k, res in enumerate(report.specs):
            for cp in res.critical:
                if cp.margin_db < threshold_db:
                    freqs.setdefault(k, []).append(cp.omega)
                    for m in (cp.member, cp.member_low):
                        if m is not None:
                            members.append(self._member_family(m))
        fam = mem.concat(members) if members else None
        return self.samples.add(fam, {k: np.array(v) for k, v in freqs.items()})

    def _member_family(self, m: dict) -> mem.Family:
        table = {name: np.array([m[name]]) for name in self.spec.uncertain}
        return mem.from_uncertain(self.spec, m.get("scenario", ""), table, "exchange")


def solve(spec_or_path: Any, **options) -> Result:
    """Find the tunables that minimize the objective subject to every spec, and verify them.

    Parameters
    ----------
    spec_or_path : Spec or str or mapping
    **options
        Fields of :class:`SolveOptions` (``starts``, ``seed``, ``max_rounds``, ``max_seconds``,
        ``progress``...). The spec's ``solve`` section gives the defaults.

    Returns
    -------
    Result
        ``verified`` is the independent checker's verdict.
    """
    spec = load_spec(spec_or_path)
    merged = {k: v for k, v in spec.solve.items() if v is not None}
    merged.update({k: v for k, v in options.items() if v is not None})
    known = {f.name for f in dataclasses.fields(SolveOptions)}
    for key in merged:
        if key not in known:
            raise SpecError(f"unknown solve option {key!r}; known: {', '.join(sorted(known))}", f"solve.{key}",
                            file=spec.file)
    opts = SolveOptions(**merged)
    return _Run(spec, opts).run()


class _Run:
    """One run of the synthesis (keeps the state the rounds share)."""

    def __init__(self, spec: Spec, opts: SolveOptions):
        self.spec, self.opts = spec, opts
        self.solver = _Solver(spec, opts)
        self.rounds: list = []
        self.report: CheckReport | None = None
        self.best_verified = None  # scaled design of the best fully verified point so far
        self.last_x = None
        s = spec.check
        # Between rounds: fewer random members and no loop margins (they do not enter the verdict).
        self.quick = dataclasses.replace(s, random_members=min(s.random_members, opts.round_random_members),
                                         loop_margins=False)
        self.reference_settings = dataclasses.replace(s, loop_margins=False)

    def _progress(self, x, report: CheckReport, mode: str, t_start: float) -> None:
        self.last_x = x
        if report.verified and report.members_checked >= _full_members(self.spec):
            if self.best_verified is None or self.solver.objective(x) < self.solver.objective(self.best_verified):
                self.best_verified = x
        entry = {
            "round": len(self.rounds) + 1,
            "mode": mode,
            "samples": self.solver.samples.candidates,
            "nlp_constraints": self.solver.last_size.get("constraints", 0),
            "objective": float(self.solver.objective(x)),
            "design": self.solver.scaling.to_design(x),
            "worst_margin_db": report.worst_margin_db,
            "verified": report.verified,
            "members_checked": report.members_checked,
            "seconds": time.perf_counter() - t_start,
        }
        self.rounds.append(entry)
        if self.opts.progress is not None:
            self.opts.progress(entry)

    def run(self) -> Result:
        with single_blas_thread():  # the worker process inherits the limit at the fork
            return self._run()

    def _run(self) -> Result:
        status, message, least, x = "not_verified", "", None, None
        self._references = _ReferenceChecks(self.spec, self.reference_settings, self.opts.parallel)
        try:
            start = self._phase1()
            x = self._minimize() if start is None else None
            if x is None:
                x, least = self._least_violation(start)
                status = "infeasible"
        except KeyboardInterrupt:
            status = "interrupted"
            if self.best_verified is not None:
                x = self.best_verified
                message = "interrupted by the user; returning the best design the checker verified so far"
            else:
                x = self.last_x
                message = "interrupted by the user before any design was verified; the checker judged the last iterate"
        return self._result(x, status, message, least)

    def _phase1(self):
        """Is the sampled problem feasible? ``None`` if so, else the least-violation solution.

        Minimizes the largest violation from the first start; only when that is positive are
        the other starts tried too, so an infeasible problem is recognized without
        minimizing the objective from every start.
        """
        starts = self.solver.starts()
        if any(_worst_violation(self.solver.samples, x) >= -VIOLATION_DB for x in starts):
            return None  # a start already meets every sample: feasible, no phase 1 needed
        first = self.solver.multistart(starts[:1], least_violation=True)
        if first and first[0][1]["t"] <= 0:
            return None
        rest = self.solver.multistart(starts[1:], least_violation=True) if len(starts) > 1 else []
        sols = sorted(first + rest, key=lambda r: r[1]["t"])
        if not sols or sols[0][1]["t"] <= 0:
            return None
        return sols[0]

    def _best(self, least_violation: bool, x_warm=None):
        starts = self.solver.starts() if x_warm is None else [x_warm] + self.solver.starts()
        sols = self.solver.multistart(starts, least_violation)
        if not sols:
            return None, None
        x, info = sols[0]
        if not least_violation and not info["feasible"]:
            return None, None
        return x, info

    def _minimize(self):
        """Multi-start, then exchange rounds; ``None`` when the samples admit no feasible design."""
        x, info = self._best(False)
        if x is None:
            return None
        settings, final = self.quick, False
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = check(self.spec, self.solver.scaling.to_design(x), settings)
            self._progress(x, report, "minimize", t_start)
            self.report = report
            if report.verified:
                if final:
                    return x
                settings, final = self.spec.check, True  # the verdict: the spec's own checker settings
                continue
            if self.solver.add_critical(report, 0.02) == 0 or self.solver.time_left() <= 0:
                return x
            if report.worst_margin_db >= -NEAR_MISS_TOLERANCES * report.tolerance_db:
                settings, final = self.spec.check, True  # a near miss: the re-solve is judged by the verdict
            x_new, info = self.solver.local_solve(x, False)
            if not info["feasible"]:
                x_new, info = self._best(False, x)
                if x_new is None:
                    return None
            x = x_new
        return x

    def _least_violation(self, start=None):
        """Minimize the largest violation (dB) with exchange rounds; returns (x, sampled t)."""
        x, info = start if start is not None else self._best(True)
        if x is None:
            return None, None
        target = info["t"]
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = check(self.spec, self.solver.scaling.to_design(x), self.reference_settings)
            self._progress(x, report, "least_violation", t_start)
            self.report = report
            if report.worst_margin_db >= -target - report.tolerance_db:
                break
            if self.solver.add_critical(report, -target - 0.5 * report.tolerance_db) == 0:
                break
            if self.solver.time_left() <= 0:
                break
            x, info = self.solver.local_solve(x, True, refine=True)
            target = info["t"]
        return x, target

    def _result(self, x, status, message, least) -> Result:
        spec, solver = self.spec, self.solver
        if x is None:
            base = next(iter(spec.reference_designs.values()), None) or solver._initial_design()
            x = solver.scaling.to_x(base)
        design = solver.scaling.to_design(x)
        report = self.report
        if (report is None or report.design != design or report.members_checked < _full_members(spec)
                or (spec.check.loop_margins and getattr(spec, "loop_text", None) and report.margins is None)):
            report = check(spec, design)  # the reported verdict: the spec's own checker settings
        reports = self._references.result()
        refs = {name: (reports[name], float(solver.objective(solver.scaling.to_x(d))))
                for name, d in spec.reference_designs.items()}
        binding, least_db = [], None
        if status == "infeasible":
            least_db = max(0.0, -report.worst_margin_db)
            for r in sorted(report.specs, key=lambda r: r.worst_margin_db):
                if r.worst_margin_db < -report.tolerance_db:
                    binding.append({"spec": r.name, "label": r.label, "margin_db": r.worst_margin_db,
                                    "omega": r.omega, "member": r.member, "member_low": r.member_low})
            message = (f"no design of this structure meets every spec for every member: the least achievable "
                       f"largest violation is {least_db:.3f} dB (checker, on the least-violation design); relax "
                       "the binding specs or give the controller more freedom")
        elif status != "interrupted":
            status = "verified" if report.verified else "not_verified"
            if not report.verified:
                message = ("the optimizer's design is not verified by the checker within the round limit; "
                           "raise solve.max_rounds or the coarse grid density")
        if solver.time_left() <= 0 and status not in ("verified", "interrupted"):
            binding, least_db = [], None  # a time-out proves nothing about feasibility
            status, message = "time_limit", ("time limit reached before a verified design was found; raise "
                                             "--max-seconds (solve.max_seconds)")
        if status == "not_verified" and solver.last_status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            message += f" (last Ipopt status: {solver.last_status})"
        return Result(
            design=design,
            objective=float(solver.objective(x)),
            verified=bool(report.verified),
            stable=bool(report.stable),
            status=status,
            message=message,
            report=report,
            references=refs,
            rounds=self.rounds,
            least_violation_db=least_db,
            binding=binding,
            solve_seconds=time.perf_counter() - solver.t0,
            nlp=dict(solver.last_size, ipopt_iterations=solver.iterations),
        )


class _ReferenceChecks:
    """The checker's verdicts on the reference designs, computed beside the optimization.

    They do not depend on the optimizer, so with ``parallel`` they run in one forked worker
    process while the optimizer uses the other core; the reports are the same objects the
    serial path gives (same code, same inputs, deterministic).
    """

    def __init__(self, spec: Spec, settings: CheckSettings, parallel: bool):
        self.spec, self.settings = spec, settings
        self.future = None
        self.pool = None
        if parallel and spec.reference_designs:
            try:
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                self.pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
                self.future = self.pool.submit(check_many, spec, spec.reference_designs, settings)
            except (OSError, ValueError, RuntimeError):  # no fork here: serial fallback
                self.pool = self.future = None

    def result(self) -> dict:
        """Name → CheckReport of every reference design."""
        if self.future is not None:
            try:
                return self.future.result()
            except Exception:  # worker lost (e.g. interrupted): judge them here instead
                pass
            finally:
                self.pool.shutdown(wait=True, cancel_futures=True)
        return check_many(self.spec, self.spec.reference_designs, self.settings)


def _full_members(spec: Spec) -> int:
    return spec.check.random_members * len(spec.scenario_names) if spec.uncertain else 0
