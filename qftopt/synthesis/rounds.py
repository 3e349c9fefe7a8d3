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

The verdict is always the full checker's (:func:`qftopt.verify.check.check`), never Ipopt's status.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from qftopt.expressions import expr as ex
from qftopt.spec import members as mem
from qftopt.synthesis import global_search as gs
from qftopt.synthesis.infeasibility import Proof, prove_infeasible
from qftopt.synthesis.active_nlp import ActiveNLP
from qftopt.verify.check import CheckReport, check, check_many
from qftopt.errors import SpecError
from qftopt.kinds import kind_of
from qftopt.synthesis.nlp import SampleSet, Scaling, SpecModel
from qftopt.synthesis.nlp_stability import ROW_FLOOR, StabilityModel, StabilitySet, maximize_degree
from qftopt.synthesis import nyquist_rows, nyquist_start
from qftopt.spec.format import DEFAULT_DEGREE_FRACTION, MEASURED_KEY, CheckSettings, Spec, load_spec
from qftopt.common.threads import single_blas_thread

WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-8,
              "warm_start_bound_frac": 1e-8, "warm_start_slack_bound_push": 1e-8,
              "warm_start_slack_bound_frac": 1e-8, "warm_start_mult_bound_push": 1e-8}
"""Ipopt options for a re-solve from the previous solution and its multipliers (a few rows added)."""

NEAR_MISS_TOLERANCES = 10.0
"""A quick check that misses by at most this many checker tolerances is a near miss: the
re-solve that adds its critical points goes straight to the verdict (the spec's own checker
settings), without another quick check first."""

VIOLATION_DB = 1e-6
"""A sample with margin below −VIOLATION_DB (dB) is violated in the NLP."""

STABILITY_NEAR = 0.05
"""A member's stability rows may enter the NLP at a start when one of them (on the reference
scale: 1 for a polynomial with every root on the negative real axis) is below this ..."""

STABILITY_MEMBERS = 8
"""... and it is among the STABILITY_MEMBERS least stable of its characteristic factor; others
enter when a solve leaves them unstable (measured on the Table I box, 2049 members: every
member below STABILITY_NEAR made NLPs of 21 000 rows and the solve 156 s)."""

STABILITY_VIOLATION = 0.5 * ROW_FLOOR
"""A normalized stability row below STABILITY_VIOLATION is violated (the NLP asks ≥ ROW_FLOOR)."""

RENORMALIZATIONS = 3
"""Re-solves of one local solve because stability rows sat at ROW_FLOOR of a stale scale."""

STABILIZE_PASSES = 10
"""Passes of :meth:`_Solver.stabilize` at most."""

STABILIZE_ITERATIONS = 30
"""Ipopt iterations per pass of :meth:`_Solver.stabilize`."""

STABILIZE_MEMBERS = 16
"""Members per characteristic factor in a pass of :meth:`_Solver.stabilize`: the least stable."""

POLISH_RTOL = 1e-6
"""A re-solve of an accepted design that lowers the objective by more than this (relative)
goes on with the rounds."""

PHASE1_DB = 0.1
"""Margin (dB) by which a start's feasibility solve meets every sample before minimizing."""

PHASE1_PASSES, PHASE1_ITERATIONS = 4, 100
"""Constraint-generation passes and Ipopt iterations per pass of a start's feasibility solve:
a start that needs more is not worth the time (measured on fopdt without reference designs:
unbounded, 6 screened starts took 11.6 s, three of them ending infeasible after 1.2–6.4 s)."""

PROOF_NEAR_DB, PROOF_SPREAD_MEMBERS, PROOF_SAMPLES, PROOF_SECONDS = 3.0, 3, 200, 10.0
"""The infeasibility proof's samples: per spec at most PROOF_SAMPLES of those within
PROOF_NEAR_DB of the least-violation design's worst, the most violated first (for a spread,
the PROOF_SPREAD_MEMBERS highest and lowest members at its worst frequencies); and its time
budget (s). A proof on fewer samples is as much a proof, and each box costs less."""

GLOBAL_KEEP = 3
"""Local optima of the global phase's reduced problem that start the full problem."""

@dataclass
class SolveOptions:
    """Options of :func:`solve`.

    Attributes
    ----------
    starts : int
        Starts chosen by the global phase, besides the reference designs and initial values.
    screen_points : int
        Points of the box the global phase scores (a scrambled Sobol' sequence).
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
    mode : str
        ``"dense"`` (default): design frequencies are only the first samples, exchange rounds
        add the checker's worst dense points, the answer is the verified optimum (dense range
        and stability). ``"design"``: each spec only at its ``design_frequencies`` (specs
        without them stay dense), as a published QFT design poses it.
    stability_degree : float or None
        Every closed-loop pole of every sampled member left of ``−stability_degree`` (1/s),
        where the family allows it. Default: :data:`DEFAULT_DEGREE_FRACTION` times the lowest
        frequency of any spec range.
    reference_starts : bool
        Use the spec's reference designs as starts, for the objective's scale and as the
        answer when one the checker accepts is cheaper than the optimum (default). ``False``:
        the references are only judged and compared, as for a user who has none.
    certify : bool
        Certify the verified optimum (:func:`qftopt.certify.certify`); each counterexample
        enters the exchange and the problem is solved again, until the design is certified or
        the certification budget (the spec's ``certify:`` section) runs out
        (:mod:`qftopt.synthesis.certified`).
    certify_settings : CertifySettings or None
        Overrides the spec's ``certify:`` section.
    """

    starts: int = 6
    screen_points: int = gs.SCREEN_POINTS
    seed: int = 0
    max_rounds: int = 12
    coarse_points_per_decade: int | None = None
    max_seconds: float | None = None
    near_db: float = 3.0
    round_random_members: int = 200
    ipopt: dict = field(default_factory=dict)
    progress: Callable | None = None
    parallel: bool = True
    mode: str = "dense"
    stability_degree: float | None = None
    reference_starts: bool = True
    certify: bool = False
    certify_settings: Any = None


@dataclass
class Result:
    """The outcome of :func:`solve`.

    Attributes
    ----------
    design : dict
        Tunable → value (SI): the optimum, or the least-violation design (``not_found``, ``infeasible``).
    objective : float
    verified : bool
        The full checker's verdict on ``design``.
    stable : bool
    status : str
        ``"verified"``, ``"met_at_design_frequencies"`` (design mode), ``"not_verified"``,
        ``"not_found"`` (no design that meets the specs was found; the least-violation design is
        returned), ``"infeasible"`` (proven: no design of the structure in the box meets them),
        ``"time_limit"``, ``"interrupted"``.
    message : str
        What happened and what the user can change.
    report : CheckReport
        The checker's report on ``design``.
    references : dict
        Reference design name → CheckReport.
    rounds : list of dict
        One entry per exchange round.
    least_violation_db : float or None
        For ``not_found`` / ``infeasible``: the smallest largest violation found (dB, positive),
        as the checker measures it on the least-violation design.
    binding : list of dict
        For ``not_found`` / ``infeasible``: the specs, frequencies and members that bind.
    solve_seconds : float
    nlp : dict
        Size of the last NLP: ``variables``, ``constraints``, ``candidates``, ``ipopt_iterations``.
    at_box_limits : list of dict
        The tunables of ``design`` at a limit of their box (:func:`qftopt.spec.box.at_box_limits`):
        there the box, not the specs, decided the value.
    certificate : Certificate or None
        With ``certify``: the certifier's answer on ``design``.
    certification_rounds : list of dict
        With ``certify``: one entry per certification (design, objective, answer, bound,
        counterexample, boxes, seconds).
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
    at_box_limits: list = field(default_factory=list)
    certificate: Any = None
    certification_rounds: list = field(default_factory=list)

    @property
    def verdict_level(self) -> str:
        """``"certified"``, ``"sampled"``, ``"design_frequencies"`` or ``"none"``
        (:attr:`qftopt.verify.check.CheckReport.verdict_level` of :attr:`report`)."""
        return self.report.verdict_level

    def __repr__(self) -> str:
        from qftopt.common.notebook import result_repr

        return result_repr(self)

    def _repr_html_(self) -> str:
        from qftopt.common.notebook import result_html

        return result_html(self)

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
            "verdict_level": rep.get("verdict_level"),
            "sampling": {"members_checked": rep.get("members_checked"), "random_members": rep.get("random_members"),
                         "seed": rep.get("seed")},
            "instability_search": rep.get("instability_search"),
            "evaluation": rep.get("evaluation"),
            "certificate": rep.get("certificate"),
            "certification_rounds": self.certification_rounds,
            "margins": rep.get("margins"),
            "reference_designs": {
                name: {"objective": r_obj, "verified": r.verified, "stable": r.stable,
                       "worst_margin_db": r.worst_margin_db}
                for name, (r, r_obj) in self.references.items()
            },
            "nlp": self.nlp,
            "solve_seconds": self.solve_seconds,
            "at_box_limits": self.at_box_limits,
        }


class _Samples:
    """The sampled problem: members × per-spec frequencies, with data for every candidate.

    ``frozen`` (per spec): the frequencies stay as given (design mode, a spec with
    ``design_frequencies``); members are still exchanged. ``backoff_db`` (spec index → dB):
    that spec's samples ask this much margin beyond the spec (certified synthesis: room for
    the proof).
    """

    def __init__(self, spec: Spec, scaling: Scaling, family: mem.Family, omegas: list, frozen: list):
        self.spec = spec
        self.frozen = frozen
        self.scaling = scaling
        self.models = [SpecModel(spec, item, scaling) for item in spec.specs]
        self.family = family
        self.omegas = [np.unique(w) for w in omegas]
        self.sets: list[SampleSet] = []
        self.backoff_db: dict = {}
        self._rebuild()

    def _rebuild(self) -> None:
        def bound(k, m, w):  # the allowed level whose margins are the back-off smaller
            return kind_of(m.item).tightened(m.bound_db(w), self.backoff_db.get(k, 0.0))

        self.sets = [SampleSet(m, w, len(self.family), m.data(self.family, w), bound(k, m, w), self.family)
                     for k, (m, w) in enumerate(zip(self.models, self.omegas))]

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
            if self.frozen[k]:
                continue  # design mode: only the listed frequencies
            new = np.setdiff1d(np.round(ws, 12), np.round(self.omegas[k], 12))
            if len(new):
                self.omegas[k] = np.unique(np.concatenate([self.omegas[k], new]))
                added += len(new)
        if added:
            self._rebuild()
        return added


class NoStabilizer(Exception):
    """No design of the structure, in the box, stabilizes every sampled member.

    Attributes
    ----------
    stability : StabilitySet or None
        Set when a member has a pole that no tunable moves at ``Re ≥ 0``.
    x : array
        The scaled design with the best stability degree found.
    degree : float or None
        That degree (1/s): the largest real part of a closed-loop pole, negated.
    """

    def __init__(self, stability, x, degree):
        super().__init__("no stabilizing controller in this structure")
        self.stability, self.x, self.degree = stability, x, degree


def _solution_order(r: tuple) -> tuple:
    """Sort key of ``(x, info)`` local solutions: feasible first by objective, then the least violating."""
    info = r[1]
    return (not info["feasible"], info["objective"] if info["feasible"] else -info["worst_sample_margin_db"])


def canonical_order(xs: list) -> list:
    """Starts sorted by their scaled coordinates (rounded to 12 digits)."""
    return sorted(xs, key=lambda x: tuple(np.round(np.asarray(x, dtype=float), 12)))


def _objective_function(spec: Spec, scaling: Scaling) -> ca.Function:
    x = ca.SX.sym("x", len(scaling.names))
    env = scaling.symbols(x)
    value = ex.evaluate(spec.objective, ex.NUMPY, lambda n: env[n])
    return ca.Function("objective", [x], [ca.SX(value) if not isinstance(value, ca.SX) else value])


def _select(samples: _Samples, x: np.ndarray, near_db: float, lv: float = 0.0, spread_k: int = 2) -> list:
    """Rows of every sample set that bind or nearly bind at ``x``: margins below ``near_db``
    (``lv`` is added to margins in the least-violation problem), chosen by each spec's kind
    (:meth:`~qftopt.kinds.base.Kind.select`; ``spread_k`` members each side for a spread)."""
    return [kind_of(ss.model.item).select(ss, ss.values_db(x), near_db, lv, spread_k) for ss in samples.sets]


def _worst_violation(samples: _Samples, x: np.ndarray) -> float:
    """Smallest margin over every candidate sample at ``x`` (dB)."""
    return float(min(np.min(ss.margins(x)) for ss in samples.sets))


class _Solver:
    def __init__(self, spec: Spec, options: SolveOptions, family: mem.Family | None = None):
        self.spec = spec
        self.options = options
        self.reference_designs = spec.reference_designs if options.reference_starts else {}
        self.scaling = Scaling(spec)
        if not self.scaling.names:
            raise SpecError("every tunable is fixed: nothing to optimize", "tunables", file=spec.file)
        self.objective = _objective_function(spec, self.scaling)
        self.t0 = time.perf_counter()
        # Objective scale: its largest magnitude over the starts that do not depend on ordering
        # (initial design and reference designs), so Ipopt sees O(1) objective values.
        bases = [self._initial_design(), *self.reference_designs.values()]
        values = [abs(float(self.objective(self.scaling.to_x(d)))) for d in bases]
        values = [v for v in values if np.isfinite(v)]
        self.obj_scale = max(values + [1e-12]) if values else 1.0
        omegas, frozen = [], []
        for item in spec.specs:
            listed = item.design_frequencies is not None
            if listed and options.mode == "design":
                omegas.append(np.array(item.design_frequencies))
            elif listed:  # dense: the design frequencies are only the first samples
                omegas.append(np.union1d(item.omega.grid(options.coarse_points_per_decade), item.design_frequencies))
            else:
                omegas.append(item.omega.grid(options.coarse_points_per_decade))
            frozen.append(listed and options.mode == "design")
        self.samples = _Samples(spec, self.scaling, family if family is not None else mem.design_members(spec),
                                omegas, frozen)
        self.iterations = 0
        self.last_size: dict = {}
        self.last_status = ""
        self.stability_model = StabilityModel(spec, self.scaling)
        # a measured or delayed loop: the Nyquist count kept by rows around a stabilizing design
        self.nyquist = nyquist_rows.NyquistModel(spec, self.scaling) if nyquist_rows.applies(spec) else None
        low = min(item.omega.min for item in spec.specs)
        self.sigma_target = (options.stability_degree if options.stability_degree is not None
                             else DEFAULT_DEGREE_FRACTION * low)
        self.sigma = self.sigma_target
        self.degree_floor = 1e-6 * low  # "stable" when nothing better than marginal is asked for
        lo, hi = self.scaling.bounds()
        self.probes = [lo + 0.37 * (hi - lo), lo + 0.81 * (hi - lo)]
        self._stable_starts = None
        self.best_degree: tuple = (-np.inf, None)
        self.screen = None           # the global phase's screening (global_search.Screen), once run
        self.nyquist_missed = None   # fewest members left with the wrong Nyquist count, once searched

    def stability_set(self, x: np.ndarray) -> StabilitySet:
        """The stability rows of the sampled members, normalized at ``x`` (the last few kept)."""
        x = np.asarray(x, dtype=float)
        key = (id(self.samples.family), x.tobytes(), self.sigma)
        cache = self.__dict__.setdefault("_stability_sets", {})
        hit = cache.get(key)
        if hit is None or hit[0] is not self.samples.family:
            if len(cache) >= 16:
                cache.pop(next(iter(cache)))
            sset = StabilitySet(self.stability_model, self.samples.family, x, self.sigma, self.probes)
            if self.nyquist is not None:
                sset = nyquist_rows.CombinedStability(sset, self.nyquist.set_at(self.samples.family, x))
            hit = cache[key] = (self.samples.family, sset)
        return hit[1]

    def stabilize(self, x0: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        """Maximize the stability degree from ``x0`` up to ``cap``, in short passes.

        Each pass renormalizes the rows at its start (rows normalized far from the current
        point make Ipopt crawl: on the paper's most unstable start, one pass of 300 iterations
        reached a degree of −0.36 1/s, passes of 20 iterations reach +1.28 1/s in the first).
        """
        x, deg = np.asarray(x0, dtype=float), -np.inf
        for _ in range(STABILIZE_PASSES):
            sset = self.stability_set(x)
            sset = getattr(sset, "lc", sset)  # the Liénard–Chipart rows: the Nyquist ones come after
            if not sset.patterns:
                break
            # The least stable members decide the degree: only they enter each pass's NLP.
            subset = [np.argsort(d, kind="stable")[:STABILIZE_MEMBERS] for d in sset.pattern_degrees(x)]
            x_new, deg_new, _ = maximize_degree(sset, x, self.scaling.bounds(), cap,
                                                dict(self.options.ipopt, max_iter=STABILIZE_ITERATIONS), subset)
            if deg_new <= deg + 1e-9 * max(abs(deg), abs(cap), 1e-12):
                break
            x, deg = x_new, deg_new
            if deg >= cap * (1 - 1e-6):
                break
        if self.nyquist is not None:
            cands = list(self.screen.x) if self.screen is not None else []
            x, missed = nyquist_start.stabilizing_start(self.nyquist, self.samples.family, x, self.scaling.bounds(),
                                                        cands + self.nyquist.references,
                                                        dict(self.options.ipopt, max_iter=100))
            self.nyquist_missed = missed if self.nyquist_missed is None else min(missed, self.nyquist_missed)
            deg = self.stability_set(x).degree(x)
        return x, deg

    def stable_starts(self) -> list:
        """The starts, each made stable with the required degree first where it is not.

        An unstable start is replaced by the design that maximizes the stability degree from
        it (:func:`~qftopt.synthesis.nlp_stability.maximize_degree`, capped at twice the required
        degree). When no start reaches the required degree but some reach a positive one, the
        required degree is lowered to half the best reached ("where the family allows it").

        Raises
        ------
        NoStabilizer
            A member has a pole no tunable moves at ``Re ≥ 0``, or no start reaches a
            positive degree.
        """
        if self._stable_starts is not None:
            return self._stable_starts
        reached = []
        cap = 2.0 * self.sigma if self.sigma > 0 else self.degree_floor
        for x0 in self.starts():
            sset = self.stability_set(x0)
            if sset.fixed_unstable:
                raise NoStabilizer(sset, x0, None)
            deg = sset.degree(x0)
            if deg < self.sigma or deg <= 0:
                x0, deg = self.stabilize(x0, cap)
            reached.append((x0, deg))
            if deg > self.best_degree[0]:
                self.best_degree = (deg, x0)
        ok = [x for x, d in reached if d >= self.sigma * (1 - 1e-6) and d > 0]
        if not ok:
            best, x_best = self.best_degree
            if not best > 0:
                raise NoStabilizer(None, x_best, best)
            self.sigma = 0.5 * best
            ok = [x for x, d in reached if d >= self.sigma]
        unique = []
        for x in ok:
            if not any(np.allclose(x, y, rtol=1e-9, atol=1e-9) for y in unique):
                unique.append(np.asarray(x, dtype=float))
        self._stable_starts = canonical_order(unique)
        return self._stable_starts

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
        """Reference designs (with ``reference_starts``), the initial values and the screened
        points of the global phase (:mod:`qftopt.synthesis.global_search`).

        Returned in a canonical order (sorted by their scaled coordinates), so that the result
        cannot depend on the order in which starts were listed.
        """
        xs = [self.scaling.to_x(d) for d in self.reference_designs.values()]
        xs.append(self.scaling.to_x(self._initial_design()))
        if self.options.starts > 0:
            found = self.global_starts()
            if found is None:
                stable, unstable = self.screened()
                found = stable + unstable
            xs += found
        unique = []
        for x in xs:
            if not any(np.allclose(x, y, rtol=1e-12, atol=1e-12) for y in unique):
                unique.append(np.asarray(x, dtype=float))
        return canonical_order(unique)

    def global_starts(self) -> list | None:
        """The global phase on a reduced family, for a family larger than
        :data:`~qftopt.synthesis.global_search.GLOBAL_MEMBERS`: the local optima of the problem
        on a spread of the design members, from the screened starts; the best
        :data:`GLOBAL_KEEP` distinct feasible ones (else the least violating) start the full
        problem. ``None`` when the family is small enough to screen directly."""
        fam = self.samples.family
        groups = fam.scenario.astype(str)
        if MEASURED_KEY in fam.values:
            groups = np.char.add(groups, fam.values[MEASURED_KEY].astype(int).astype(str))
        idx = gs.spread_members(mem.unit_coordinates(self.spec, fam), groups, gs.GLOBAL_MEMBERS)
        if len(idx) == len(fam):
            return None
        small = _Solver(self.spec, dataclasses.replace(self.options, reference_starts=False, progress=None),
                        family=fam.take(idx))
        small.t0, small.obj_scale = self.t0, self.obj_scale
        try:
            starts = small.stable_starts()
            sols = small.multistart(starts)
            # both paths of the multi-start: with rows shared between starts and without (each
            # reaches basins the other misses: docs/global_search.md)
            sols = sorted(sols + small.multistart(starts, share=False), key=_solution_order)
            if not any(info["feasible"] for _, info in sols):
                # nothing feasible from the minimizations: the least violation from every start,
                # and a minimization from each design that meets the samples
                for x, info in small.multistart(starts, least_violation=True):
                    if info["t"] is not None and info["t"] <= 0:
                        sols.append(small.local_solve(x))
                sols.sort(key=_solution_order)
        except NoStabilizer:
            return None
        self.iterations += small.iterations
        kept = []
        for x, info in sols:  # feasible first, by objective; then by violation
            if len(kept) >= GLOBAL_KEEP or (kept and not info["feasible"]):
                break
            if not any(np.allclose(x, y, rtol=1e-6, atol=1e-6) for y in kept):
                kept.append(x)
        return kept

    def screened(self) -> tuple[list, list]:
        """The global phase: Sobol' points of the box scored on the sampled problem, and the
        ``starts`` selected from them (stable ones, and unstable ones to stabilize)."""
        lo, hi = self.scaling.bounds()
        xs = gs.sobol_points(lo, hi, self.options.screen_points, self.options.seed)
        sset = self.stability_set(self.scaling.to_x(self._initial_design()))
        if sset.fixed_unstable:
            return [], []
        sc = gs.screen(xs, sset.degree, lambda x: -_worst_violation(self.samples, x),
                       lambda x: float(self.objective(x)))
        self.screen = sc
        return gs.select(sc, lo, hi, self.options.starts, max(self.sigma, self.degree_floor))

    def time_left(self) -> float:
        if self.options.max_seconds is None:
            return np.inf
        return self.options.max_seconds - (time.perf_counter() - self.t0)

    def local_solve(self, x0: np.ndarray, least_violation: bool = False,
                    shared: list | None = None, refine: bool = False,
                    t_floor: float = -np.inf, feasibility_first: bool = False) -> tuple[np.ndarray, dict]:
        """Constraint generation from one start: solve, add violated candidates, re-solve.

        ``feasibility_first`` (the retry of a start whose minimization ended infeasible): from
        a start that violates the samples, a first solve reduces the largest violation until
        every sample is met by :data:`PHASE1_DB`, and the minimization starts there; when no
        such design is found, the start has failed. Ipopt, minimizing from far outside the
        feasible set, can drive the objective to its bound and end infeasible (measured on
        acc90-toolbox without reference designs: 12 of 17 screened starts); as the first step
        of every start the feasibility solve leaves good basins instead (fopdt in design mode
        found no design, dcm-ka-w5 dense 59 841 for 594.198; docs/global_search.md).

        ``shared`` (per-spec row sets) is merged into the first NLP and updated with the final
        active rows, so that later starts of a multi-start begin with the rows that bound
        earlier ones. ``refine``: ``x0`` is a design to improve (an exchange round's re-solve),
        so cold least-violation solves start at its own violation (:meth:`ActiveNLP.solve`).
        """
        if feasibility_first and not least_violation and _worst_violation(self.samples, x0) < -VIOLATION_DB:
            x1, info1 = self.local_solve(x0, True, refine=True, t_floor=-PHASE1_DB)
            if not (info1["t"] <= 0 and info1["stability_row"] > 0):
                info1["feasible"] = False  # no design that meets the samples near this start
                return x1, info1
            x0 = x1
        active = _select(self.samples, x0, self.options.near_db, 0.0)
        if shared is not None:
            active = [np.union1d(a, s) for a, s in zip(active, shared)]
        sset = self.stability_set(x0)
        stab_active = [_least_stable(v) for v in sset.physical(x0)]
        renormalized, quasi_newton = 0, False
        x, info = x0, {}
        feasibility = np.isfinite(t_floor)
        for _ in range(PHASE1_PASSES if feasibility else 10):
            ipopt = dict(self.options.ipopt)
            if feasibility:
                ipopt.setdefault("max_iter", PHASE1_ITERATIONS)
            if quasi_newton:
                ipopt["hessian_approximation"] = "limited-memory"
            if np.isfinite(self.time_left()):
                ipopt.setdefault("max_wall_time", max(self.time_left(), 0.05))
            # Warm from the last solution only when it is nearly feasible: an iterate of a relaxed
            # problem can lie far outside the feasible set, where Ipopt may wrongly declare
            # infeasibility; then start again from x0.
            # A closed loop left unstable is as far outside as it gets (measured: from QFTbx's
            # acc90-toolbox-extended controller, warm re-solves from such points ended in
            # "Infeasible_Problem_Detected" at the gain's lower bound).
            warm = x is not x0 and self._warm_from(x, info, sset)
            if warm:
                ipopt.update(WARM_IPOPT)
            nlp = ActiveNLP(self.samples.sets, active, self.scaling.bounds(), self.objective, self.obj_scale,
                            least_violation, ipopt, list(zip(sset.patterns, stab_active)))
            x, info = (nlp.solve(x, info["warm"], t_floor=t_floor) if warm
                       else nlp.solve(x0, local=refine, t_floor=t_floor))
            if not np.all(np.isfinite(x)):  # Ipopt gave up on an invalid number: keep the start
                x, info["status"] = np.asarray(x0, dtype=float), info["status"] + " (non-finite iterate)"
            self.last_status = info["status"]
            self.iterations += info["iterations"]
            self.last_size = dict(nlp.size, candidates=self.samples.candidates)
            t = info["t"] if least_violation else 0.0
            if info["status"] == "Infeasible_Problem_Detected" and not least_violation:
                # Ipopt found no feasible point of these rows from this start; more rows only
                # constrain it further (measured: 10 re-solves, 3.4 s, from one start of the
                # paper's multi-start on its final samples). From a start that meets the rows,
                # that is Ipopt's failure on the exact (indefinite) Hessian: solve once more with
                # a quasi-Newton one (measured on acc90-toolbox-ex5 without reference designs:
                # the exact Hessian ends an exchange round at 1.878e-4, the quasi-Newton re-solve
                # keeps the 1.597e-4 basin). Otherwise the start has failed.
                if quasi_newton or _worst_violation(self.samples, x0) < -VIOLATION_DB:
                    break
                quasi_newton, x, info = True, x0, {}
                continue
            # The rows were normalized at the start; at a point far from it they can sit at the
            # floor only because the scale is stale. Normalize again here; if the floor was
            # binding and no longer is, solve again with the fresh scales.
            at_floor = any(v.min(initial=np.inf) < 2 * ROW_FLOOR for v in sset.values(x))
            before = {(p.factor, p.low, p.high): a for p, a in zip(sset.patterns, stab_active)}
            sset = self.stability_set(x)
            stab_active = [before.get((p.factor, p.low, p.high), np.zeros(0, int)) for p in sset.patterns]
            stab_vals = sset.values(x)
            stab_ok = all(v.min(initial=np.inf) >= STABILITY_VIOLATION for v in stab_vals)
            stale = at_floor and renormalized < RENORMALIZATIONS
            renormalized += stale
            if _worst_violation(self.samples, x) + t >= -VIOLATION_DB and stab_ok and not stale:
                break  # no candidate sample is violated: the relaxation is exact here
            new = _select(self.samples, x, 1e-3, t)
            grown = False
            for k, rows in enumerate(new):
                extra = np.setdiff1d(rows, active[k])
                if len(extra):
                    active[k] = np.union1d(active[k], extra)
                    grown = True
            for k, v in enumerate(stab_vals):
                if not v.size:
                    continue
                worst = v.min(axis=1)
                order = np.argsort(worst, kind="stable")
                violated = order[worst[order] < STABILITY_VIOLATION]  # the least stable first
                extra = violated[~np.isin(violated, stab_active[k])][:STABILITY_MEMBERS]
                if len(extra):
                    stab_active[k] = np.union1d(stab_active[k], extra)
                    grown = True
            if not grown and not stale:
                break
        if shared is not None:
            shared[:] = active
        if not least_violation and self._better_start(x0, x, sset):
            # Ipopt can leave a feasible start for a worse local optimum (measured: QFTbx's
            # acc90-toolbox controller, whose slowest closed-loop pole is at -3.3e-6 1/s, went
            # from 0.01753 to 0.01967); a feasible start that beats the solution is the answer.
            x = np.asarray(x0, dtype=float)
            sset = self.stability_set(x)
        worst = _worst_violation(self.samples, x)
        info["worst_sample_margin_db"] = worst
        info["stability_row"] = sset.worst(x)
        info["feasible"] = worst >= -1e-4 and info["stability_row"] > 0
        info["objective"] = float(self.objective(x))
        return x, info

    def _warm_from(self, x: np.ndarray, info: dict, sset: StabilitySet) -> bool:
        """Whether a re-solve starts warm from ``x``: nearly feasible and stable."""
        return (_worst_violation(self.samples, x) + (info.get("t") or 0.0) > -0.3
                and sset.worst(x) > 0)

    def _better_start(self, x0: np.ndarray, x: np.ndarray, sset: StabilitySet) -> bool:
        """``x0`` meets every candidate sample and is stable with the degree asked, and ``x``
        does not, or has a higher objective."""
        if _worst_violation(self.samples, x0) < -VIOLATION_DB or self.stability_set(x0).degree(x0) < self.sigma:
            return False
        x_ok = (_worst_violation(self.samples, x) >= -1e-4
                and sset.worst(x) > 0)
        return not x_ok or float(self.objective(x0)) < float(self.objective(x))

    def multistart(self, starts: list, least_violation: bool = False, share: bool = True) -> list:
        """Local solutions from every start, best first (feasible before infeasible).

        Ties keep the order of ``starts``; pass them through :func:`canonical_order` (as
        :meth:`starts` does) for an order-independent result. ``share``: each minimization
        begins with the rows that bound the earlier ones (fewer re-solves; a different path).
        """
        out = []
        shared = [np.zeros(0, dtype=int) for _ in self.samples.sets] if share else None
        for x0 in starts:
            if self.time_left() <= 0:
                break
            # Sharing the rows that bound earlier starts saves re-solves when minimizing; in the
            # least-violation problem it only grows the NLP (measured on the Table I box: 18.6 s
            # with sharing, 11.7 s without, same least violation).
            x, info = self.local_solve(x0, least_violation, None if least_violation else shared)
            if not least_violation and not info["feasible"]:
                # minimizing from outside the feasible set failed: feasibility first, then minimize
                x, info = self.local_solve(x0, False, shared, feasibility_first=True)
            out.append((x, info))
        out.sort(key=(lambda r: r[1]["t"]) if least_violation else _solution_order)
        return out

    def add_critical(self, report: CheckReport, threshold_db: float, mode: str = "dense") -> int:
        """Add the checker's local worst points with a margin below ``threshold_db``, and its
        closed-loop unstable members.

        In design mode the points of a spec with design frequencies are its worst members at
        those frequencies (its dense points are not part of the posed problem).
        """
        members, freqs = [], {}
        for k, res in enumerate(report.specs):
            points = res.design_frequency_critical if self.samples.frozen[k] else res.critical
            for cp in points:
                if cp.margin_db < threshold_db:
                    freqs.setdefault(k, []).append(cp.omega)
                    for m in (cp.member, cp.member_low):
                        if m is not None:
                            members.append(self._member_family(m))
        for bad in report.stability.unstable_members:
            members.append(self._member_family(bad["member"]))
        fam = mem.concat(members) if members else None
        added = self.samples.add(fam, {k: np.array(v) for k, v in freqs.items()})
        if self.nyquist is not None and not self.nyquist.measured and not report.stability.stable:
            # sampled members whose count the grid rows miss: add the frequencies where they fail
            x = self.scaling.to_x(report.design)
            sset = self.stability_set(x)
            new = self.nyquist.add_failures(self.samples.family, x, sset.ny.refs, sset.ny.omega)
            if new:
                self.__dict__.pop("_stability_sets", None)
            added += new
        return added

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
    if merged.get("mode", "dense") not in ("dense", "design"):
        raise SpecError(f"expected mode 'dense' or 'design', got {merged['mode']!r}", "solve.mode", file=spec.file)
    opts = SolveOptions(**merged)
    return _Run(spec, opts).run()


class Phase(enum.Enum):
    """The phases of a synthesis run (:meth:`_Run._run` steps through them).

    ``MINIMIZE`` → ``REFERENCES`` when a design meets the samples, else ``FEASIBILITY``;
    ``REFERENCES`` → ``DONE``; ``FEASIBILITY`` → ``MINIMIZE_FEASIBLE`` when some start's least
    violation reaches 0, else ``LEAST_VIOLATION``; ``MINIMIZE_FEASIBLE`` → ``DONE``, or
    ``LEAST_VIOLATION`` when it finds nothing; ``LEAST_VIOLATION`` → ``MINIMIZE_LEAST`` when the
    checker finds the least-violation design meets every spec, else ``DONE``;
    ``MINIMIZE_LEAST`` → ``DONE``.
    """

    MINIMIZE = "minimize"                    # multi-start, then exchange rounds
    REFERENCES = "references"                # never above a reference design the checker accepts
    FEASIBILITY = "feasibility"              # least violation over the starts: are the samples feasible?
    MINIMIZE_FEASIBLE = "minimize_feasible"  # minimize from the feasible point found
    LEAST_VIOLATION = "least_violation"      # minimize the largest violation, with exchange rounds
    MINIMIZE_LEAST = "minimize_least"        # the least-violation design meets every spec: minimize from it
    DONE = "done"


class Check(enum.Enum):
    """The checks of the exchange rounds in :meth:`_Run._minimize`.

    ``QUICK`` (few random members, no loop margins) met → ``VERDICT``; ``VERDICT`` (the spec's
    own settings, on members the exchange never used) met → the design is accepted and polished
    (re-solved on the samples so far): a lower objective → ``QUICK``, else the rounds end. A
    check not met adds its critical points and re-solves: the next check is ``VERDICT`` after a
    near miss or a ``VERDICT``, else ``QUICK``.
    """

    QUICK = "quick"
    VERDICT = "verdict"


class _Run:
    """One run of the synthesis: the state the phases share, every attribute set here."""

    def __init__(self, spec: Spec, opts: SolveOptions):
        self.spec, self.opts = spec, opts
        self.solver = _Solver(spec, opts)
        self.rounds: list = []
        self.report: CheckReport | None = None
        self.best_verified = None  # scaled design of the best fully verified point so far
        self.last_x = None
        self.phase = Phase.MINIMIZE
        self.x = None              # the current answer (scaled)
        self.status, self.message = "not_verified", ""
        self.least = None          # the least-violation phase's sampled violation (dB), when it ran
        self.lv_start = None       # (x, info) the least-violation phase starts from, or None
        self.stalled = False       # the last rounds ended with their critical points already sampled
        self.lv_converged, self.lv_sampled = True, None
        self.no_stabilizer: NoStabilizer | None = None
        self.proof: Proof | None = None
        self._references: _ReferenceChecks | None = None
        s = spec.check
        # Between rounds: fewer random members, no loop margins, no instability search (they do
        # not enter the verdict).
        self.quick = dataclasses.replace(s, random_members=min(s.random_members, opts.round_random_members),
                                         loop_margins=False, instability_search=False)
        self.reference_settings = dataclasses.replace(s, loop_margins=False)
        # The quick checks and the least-violation rounds draw with the spec's seed; a full check
        # draws with the first seed no check whose members entered the exchange has used, so a
        # passing one is a verdict on members the optimizer never saw.
        self.used_seeds = {s.seed}
        self.verdict_seed = s.seed + 1
        self.verdicts: list = []  # the reports made with the verdict's settings

    def _verdict_settings(self) -> CheckSettings:
        """The spec's checker settings with a seed whose members never entered the exchange."""
        return dataclasses.replace(self.spec.check, seed=self.verdict_seed)

    def _is_verdict(self, report: CheckReport) -> bool:
        """``report`` is a full check (the spec's settings, :meth:`_verdict_settings`) on members
        the exchange never used."""
        return any(r is report for r in self.verdicts) and (report.seed not in self.used_seeds
                                                             or not report.random_members)

    def _add_critical(self, report: CheckReport, threshold_db: float) -> int:
        """The solver's :meth:`_Solver.add_critical`; the report's seed is used from then on."""
        added = self.solver.add_critical(report, threshold_db, self.opts.mode)
        self.used_seeds.add(report.seed)
        while self.verdict_seed in self.used_seeds:
            self.verdict_seed += 1
        return added

    def _progress(self, x, report: CheckReport, mode: str, t_start: float) -> None:
        self.last_x = x
        if report.verified and self._is_verdict(report):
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
            result = self._run()
        if self.opts.certify:
            from qftopt.synthesis.certified import certify_result

            result = certify_result(self, result)
        return result

    def _run(self) -> Result:
        self._references = _ReferenceChecks(self.spec, self.reference_settings, self.opts.parallel)
        steps = {Phase.MINIMIZE: self._phase_minimize, Phase.REFERENCES: self._phase_references,
                 Phase.FEASIBILITY: self._phase_feasibility, Phase.MINIMIZE_FEASIBLE: self._phase_minimize_feasible,
                 Phase.LEAST_VIOLATION: self._phase_least_violation, Phase.MINIMIZE_LEAST: self._phase_minimize_least}
        try:
            while self.phase is not Phase.DONE:
                self.phase = steps[self.phase]()
        except NoStabilizer as err:
            self.no_stabilizer = err
            # a pole no tunable moves is a proof (on that sampled member); a degree never reached is not
            self.x, self.status = err.x, ("infeasible" if err.stability is not None else "not_found")
        except KeyboardInterrupt:
            self.status = "interrupted"
            if self.best_verified is not None:
                self.x = self.best_verified
                self.message = "interrupted by the user; returning the best design the checker verified so far"
            else:
                self.x = self.last_x
                self.message = ("interrupted by the user before any design was verified; the checker judged the "
                                "last iterate")
        return self._result(self.x, self.status, self.message, self.least)

    def _phase_minimize(self) -> Phase:
        self.x = self._minimize()
        return Phase.REFERENCES if self.x is not None else Phase.FEASIBILITY

    def _phase_references(self) -> Phase:
        self.x = self._not_above_references(self.x)
        return Phase.DONE

    def _phase_feasibility(self) -> Phase:
        self.lv_start = start = self._phase1()  # a least-violation point to go on from, or None
        return Phase.MINIMIZE_FEASIBLE if start is not None and start[1]["t"] <= 0 else Phase.LEAST_VIOLATION

    def _phase_minimize_feasible(self) -> Phase:
        self.x = self._minimize(self.lv_start[0])
        if self.x is not None:
            return Phase.DONE
        self.lv_start = None  # the feasible point led nowhere: the least-violation phase starts afresh
        return Phase.LEAST_VIOLATION

    def _phase_least_violation(self) -> Phase:
        self.x, self.least = self._least_violation(self.lv_start)
        self.status = "not_found"
        if self.x is not None and self.report is not None and _goal_met(self.report, self.opts.mode):
            return Phase.MINIMIZE_LEAST  # the least-violation design meets every spec: the problem is feasible
        return Phase.DONE

    def _phase_minimize_least(self) -> Phase:
        x_min = self._minimize(self.x)
        self.x = self.x if x_min is None else x_min
        self.status, self.least = "not_verified", None
        return Phase.DONE

    def _not_above_references(self, x: np.ndarray) -> np.ndarray:
        """The optimum, or better: never above a reference design the checker accepts.

        A local optimum can be worse than a reference design that meets the mode's verdict
        (the multi-start's basins depend on the exchange's path). Then the minimization goes
        on from the best such reference, and if it finds nothing better, that design is the
        answer (the checker's verdict on it is what the result reports).
        """
        if not self.solver.reference_designs or not _goal_met(self.report, self.opts.mode):
            return x
        scaling, objective = self.solver.scaling, self.solver.objective
        reports = self._references.result()
        current = float(objective(x))
        better = [(float(objective(scaling.to_x(d))), name) for name, d in self.spec.reference_designs.items()
                  if _goal_met(reports[name], self.opts.mode)]
        better = sorted(v for v in better if v[0] < current - 1e-9 * max(abs(current), 1e-300))
        if not better:
            return x
        value, name = better[0]
        x_ref = scaling.to_x(self.spec.reference_designs[name])
        x_new = self._minimize(x_ref)
        if x_new is not None and _goal_met(self.report, self.opts.mode) and float(objective(x_new)) <= value:
            return x_new
        self.report = None  # judged again by the spec's checker settings in the result
        return x_ref

    def _phase1(self):
        """The least-violation solution over the starts, when minimizing found nothing feasible.

        Stops at the first start whose largest violation reaches 0 (then the samples admit a
        design, and minimizing starts from it). Returns ``(x, info)`` or ``None``.
        """
        sols = []
        for x0 in self.solver.stable_starts():
            sols += self.solver.multistart([x0], least_violation=True)
            if sols and min(r[1]["t"] for r in sols) <= 0:
                break
        if not sols:
            return None
        return min(sols, key=lambda r: r[1]["t"])

    def _best(self, least_violation: bool, x_warm=None):
        starts = self.solver.stable_starts()
        starts = starts if x_warm is None else [x_warm] + starts
        sols = self.solver.multistart(starts, least_violation)
        if not sols:
            return None, None
        x, info = sols[0]
        if not least_violation and not info["feasible"]:
            return None, None
        return x, info

    def _minimize(self, x_warm=None, local: bool = False):
        """Multi-start, then exchange rounds; ``None`` when the samples admit no feasible design.

        ``x_warm``: a design that meets the samples, tried before the starts (with ``local``:
        a design that may violate new samples, re-solved from there first, the multi-start only
        if that fails). A design the
        mode's verdict accepts is re-solved once more on the samples so far: when that lowers
        the objective (a verified design can keep slack, e.g. after a re-solve fell back to
        another start), the rounds go on from there. The best accepted design is the answer.
        """
        x = None
        if local and x_warm is not None:
            x, info = self.solver.local_solve(x_warm, False)
            if not info["feasible"]:
                x, info = self.solver.local_solve(x_warm, False, feasibility_first=True)
            x = x if info["feasible"] else None
        if x is None:
            x, info = self._best(False, x_warm)
        if x is None:
            return None
        objective = self.solver.objective
        best = None  # (objective, x, report) of the best design the verdict accepted
        state = Check.QUICK
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = check(self.spec, self.solver.scaling.to_design(x),
                           self._verdict_settings() if state is Check.VERDICT else self.quick)
            if state is Check.VERDICT:
                self.verdicts.append(report)
            self._progress(x, report, "minimize", t_start)
            self.report = report
            if _goal_met(report, self.opts.mode):
                if state is Check.QUICK:
                    state = Check.VERDICT  # the spec's own checker settings, on unseen members
                    continue
                value = float(objective(x))  # accepted: polish it
                if best is None or value < best[0]:
                    best = (value, x, report)
                x_new, info = self.solver.local_solve(x, False)
                if not info["feasible"] or info["objective"] >= value - POLISH_RTOL * abs(value):
                    break
                x, state = x_new, Check.QUICK
                continue
            # not met: exchange
            if self._add_critical(report, 0.02) == 0 or self.solver.time_left() <= 0:
                self.stalled = best is None
                break
            if _goal_margin(report, self.opts.mode) >= -NEAR_MISS_TOLERANCES * report.tolerance_db:
                state = Check.VERDICT  # a near miss: the re-solve is judged by the verdict
            x_new, info = self.solver.local_solve(x, False)
            if not info["feasible"]:  # Ipopt lost its way from outside the new samples: feasibility first
                x_new, info = self.solver.local_solve(x, False, feasibility_first=True)
            if not info["feasible"]:
                x_new, info = self._best(False, x)
                if x_new is None:
                    x = None  # no design meets the samples any more
                    break
            x = x_new
        if best is not None:
            self.report = best[2]
            return best[1]
        return x

    def _least_violation(self, start=None):
        """Minimize the largest violation (dB) with exchange rounds; returns (x, sampled t)."""
        x, info = start if start is not None else self._best(True)
        if x is None:
            return None, None
        target = info["t"]
        self.lv_converged, self.lv_sampled = False, target
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = check(self.spec, self.solver.scaling.to_design(x), self.reference_settings)
            self._progress(x, report, "least_violation", t_start)
            self.report = report
            self.lv_sampled = target
            if _goal_met(report, self.opts.mode):
                break
            if report.worst_margin_db >= -target - report.tolerance_db:
                self.lv_converged = True  # the checker finds what the samples found
                break
            if self._add_critical(report, -target - 0.5 * report.tolerance_db) == 0:
                break
            if self.solver.time_left() <= 0:
                break
            x, info = self.solver.local_solve(x, True, refine=True)
            target = info["t"]
        return x, target

    def _result(self, x, status, message, least) -> Result:
        spec, solver = self.spec, self.solver
        if x is None:
            base = next(iter(solver.reference_designs.values()), None) or solver._initial_design()
            x = solver.scaling.to_x(base)
        design = solver.scaling.to_design(x)
        report = self.report
        if (report is None or report.design != design or not self._is_verdict(report)
                or (spec.check.loop_margins and getattr(spec, "loop_text", None) and report.margins is None)):
            # the reported verdict: the spec's own checker settings, on members the exchange never used
            report = check(spec, design, self._verdict_settings())
            self.verdicts.append(report)
        reports = self._references.result()
        refs = {name: (reports[name], float(solver.objective(solver.scaling.to_x(d))))
                for name, d in spec.reference_designs.items()}
        binding, least_db = [], None
        if self.no_stabilizer is not None:
            binding, message = self._no_stabilizer_binding(report)
        elif status == "not_found":
            least_db = max(0.0, -report.worst_margin_db)
            self.proof = self._prove_infeasible(x)
            if self.proof.proven:
                status = "infeasible"
            for r in sorted(report.specs, key=lambda r: r.worst_margin_db):
                if r.worst_margin_db < -report.tolerance_db:
                    binding.append({"spec": r.name, "label": r.label, "margin_db": r.worst_margin_db,
                                    "omega": r.omega, "member": r.member, "member_low": r.member_low})
            if self.lv_converged or self.lv_sampled is None:
                amount = (f"the least largest violation found is {least_db:.3f} dB (checker, on the "
                          "least-violation design)")
            else:
                amount = (f"the least largest violation found is between {max(self.lv_sampled, 0.0):.3f} dB "
                          f"(the sampled problem's) and {least_db:.3f} dB (the checker's, on the least-violation "
                          f"design; the exchange stopped after {len(self.rounds)} rounds before the two met)")
            proof = self.proof
            if proof.proven:
                message = (f"no design of this structure in the box meets every spec for every member, proven by "
                           f"interval branch and bound over the tunable box on {proof.samples} sampled points "
                           f"({proof.boxes} boxes): every design violates one of them by at least "
                           f"{proof.least_violation_bound_db:.3g} dB; {amount}; relax the binding specs or give "
                           "the controller more freedom")
            else:
                message = (f"no design found that meets every spec for every member: {amount}; a local search, "
                           f"not a proof that none exists (interval branch and bound on {proof.samples} sampled "
                           f"points left {proof.open_boxes} of {proof.boxes + proof.open_boxes} boxes undecided): "
                           "relax the binding specs, give the controller more freedom, or add starts "
                           "(solve.starts)")
        elif status != "interrupted":
            if report.verified:
                status = "verified"
            elif self.opts.mode == "design" and _goal_met(report, "design"):
                status = "met_at_design_frequencies"
                message = ("met at the design frequencies with every checked member closed-loop stable (design "
                           "mode); not verified on the dense range: " + report.verdict_summary.split(": ", 1)[-1])
            else:
                status = "not_verified"
                message = self._why_not_verified(report)
        if solver.time_left() <= 0 and status not in ("verified", "met_at_design_frequencies", "interrupted"):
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


    def _prove_infeasible(self, x: np.ndarray) -> Proof:
        """Interval branch and bound on the samples that bind the least-violation design ``x``
        (a proof on a subset of the samples holds for all of them, and for the family)."""
        solver = self.solver
        t = -_worst_violation(solver.samples, x)
        rows = _select(solver.samples, x, PROOF_NEAR_DB, t, spread_k=PROOF_SPREAD_MEMBERS)
        sets = []
        for ss, r in zip(solver.samples.sets, rows):
            if not len(r):
                continue
            cols, n_members, r = kind_of(ss.model.item).proof_rows(len(ss.omega), r, ss.margins(x), PROOF_SAMPLES,
                                                                   PROOF_SPREAD_MEMBERS)
            sets.append(SampleSet(ss.model, ss.omega[cols], n_members, ss.data[r], ss.bound[cols]))
        deadline = time.perf_counter() + PROOF_SECONDS
        return prove_infeasible(sets, solver.scaling, time_left=lambda: deadline - time.perf_counter())

    def _why_not_verified(self, report: CheckReport) -> str:
        """What the checker found wrong, with numbers, and why the rounds stopped."""
        parts = []
        st = report.stability
        undecided = getattr(st, "undecided_count", 0)
        if undecided:
            first = next(u for u in st.unstable_members if "undecided" in u)
            parts.append(f"closed-loop stability undecided from the data for {undecided} of {st.members_checked} "
                         f"members: {first['undecided']}")
        if not st.stable and st.unstable_count > undecided:
            where = (f"largest pole real part {st.max_real_pole:+.4g} 1/s" if np.isfinite(st.max_real_pole)
                     else "by the Nyquist count on loop.L")
            parts.append(f"{st.unstable_count - undecided} of {st.members_checked} members closed-loop unstable "
                         f"({where})")
        if not st.nyquist_agrees:
            hint = st.disagreements[0].get("hint") if st.disagreements else None
            parts.append(f"the Nyquist count is not an integer for {len(st.disagreements)}+ members ({hint})" if hint
                         else f"the argument-principle count disagrees with the poles for {len(st.disagreements)} members")
        for r in report.specs:
            if not r.met:
                where = _where(r)
                parts.append(f"{r.name} fails by {r.worst_margin_db:+.3f} dB at {r.omega:.4g} rad/s{where}")
        found = "; ".join(parts) if parts else "the checker's verdict is not met"
        if undecided and len(parts) == 1 and st.unstable_count == undecided:
            return (f"undecided: every spec is met, but {parts[0]}; the data cannot say whether this design "
                    "is stable")
        if len(self.rounds) >= self.opts.max_rounds:
            why = f"after the round limit (solve.max_rounds = {self.opts.max_rounds})"
        elif self.stalled:
            why = "the checker's critical points are already sampled and the optimizer's design still misses them"
        else:
            why = "the last re-solve found no design that meets the samples"
        return f"not verified: {found}; {why}"

    def _no_stabilizer_binding(self, report: CheckReport) -> tuple[list, str]:
        err = self.no_stabilizer
        sset = err.stability
        if sset is not None:
            m = sset.fixed_unstable[0]
            member = sset.family.member(m, self.spec.uncertain)
            binding = [{"spec": "stability", "label": "closed-loop stability",
                        "condition": "no stabilizing controller in this structure", "margin_db": float("nan"),
                        "omega": float("nan"), "member": member, "member_low": None}]
            detail = (f"{len(sset.fixed_unstable)} sampled members have a closed-loop pole that no tunable moves "
                      f"at real part {sset.fixed_max_real[m]:+.4g} 1/s (a plant pole cancelled by the structure, "
                      "or a pole at the origin the specs' expressions keep)")
            return binding, ("no stabilizing controller in this structure: " + detail
                             + "; change the controller structure or its bounds")
        binding = [{"spec": "stability", "label": "closed-loop stability",
                    "condition": "no stabilizing controller found", "margin_db": float("nan"),
                    "omega": float("nan"), "member": None, "member_low": None}]
        screened = self.solver.screen
        where = f"{len(screened.x)} screened points of the box and " if screened is not None else ""
        missed = self.solver.nyquist_missed
        if missed:
            n = len(self.solver.samples.family)
            return binding, (f"no stabilizing controller found in this structure: over {where}a search of the "
                             f"Nyquist count of 1 + L from every start, the best design gives {n - missed} of {n} "
                             f"sampled members the required count ({missed} left with closed-loop right-half-plane "
                             "zeros); not a proof that none exists: change the controller structure or its bounds, "
                             "or add starts (solve.starts)")
        return binding, (f"no stabilizing controller found: over {where}a stability-degree maximization from "
                         f"every start, the best degree reached is {err.degree:+.4g} 1/s (some closed-loop pole "
                         f"at real part {-err.degree:+.4g} 1/s); not a proof that none exists: change the "
                         "controller structure or its bounds, or add starts (solve.starts)")


def _where(r) -> str:
    """Where a dense failure lies relative to the spec's design frequencies."""
    w = sorted(r.design_frequencies or [])
    if not w or r.omega in w:
        return ""
    below = [f for f in w if f < r.omega]
    above = [f for f in w if f > r.omega]
    if below and above:
        return f" (between the design frequencies {below[-1]:.4g} and {above[0]:.4g} rad/s)"
    return " (outside the design frequencies)"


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
        self._reports = None
        if parallel and spec.reference_designs:
            try:
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                self.pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
                self.future = self.pool.submit(check_many, spec, spec.reference_designs, settings)
            except (OSError, ValueError, RuntimeError):  # no fork here: serial fallback
                self.pool = self.future = None

    def result(self) -> dict:
        """Name → CheckReport of every reference design (computed once)."""
        if self._reports is not None:
            return self._reports
        if self.future is not None:
            try:
                self._reports = self.future.result()
            except Exception:  # worker lost (e.g. interrupted): judge them here instead
                pass
            finally:
                self.pool.shutdown(wait=True, cancel_futures=True)
                self.future = None
        if self._reports is None:
            self._reports = check_many(self.spec, self.spec.reference_designs, self.settings)
        return self._reports


def _least_stable(rows: np.ndarray) -> np.ndarray:
    """Positions of the members whose stability rows enter the NLP at a start."""
    if not rows.size:
        return np.zeros(0, dtype=int)
    worst = rows.min(axis=1)
    order = np.argsort(worst, kind="stable")[:STABILITY_MEMBERS]
    return np.sort(order[worst[order] < STABILITY_NEAR])


def _goal_met(report: CheckReport, mode: str) -> bool:
    """The round's goal: verified (dense), or met at the design frequencies and stable (design)."""
    if mode == "design":
        return report.design_frequency_verdict and report.stable and report.stability.nyquist_agrees
    return report.verified


def _goal_margin(report: CheckReport, mode: str) -> float:
    """The worst margin the mode's goal judges (dB)."""
    return report.design_frequency_margin_db if mode == "design" else report.worst_margin_db


def _full_members(spec: Spec) -> int:
    return spec.check.random_members * len(spec.scenario_names) if spec.uncertain else 0
