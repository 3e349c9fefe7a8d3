"""The exchange engine: the sampled problem, its local solves, and the moves that change it.

The semi-infinite problem (every member, every frequency) is solved by outer approximation on
samples (:class:`~qftopt.synthesis.samples.Samples`). :class:`Exchange` holds them with what a
local solve needs (the scaling, the objective and its scale, the closed-loop stability rows)
and offers the moves of every strategy built on it:

- :meth:`Exchange.local_solve` and :meth:`Exchange.multistart`: constraint generation from one
  start or from many (:mod:`qftopt.synthesis.local_solve`), each returning a typed
  :class:`~qftopt.synthesis.local_solve.LocalSolution`;
- :meth:`Exchange.add_critical`: the checker's worst points and unstable members join the samples;
- :meth:`Exchange.add_counterexample`: a certifier's counterexample joins them;
- :meth:`Exchange.back_off`: named specs' samples ask margin beyond the spec (room for a proof).

The exchange rounds (:mod:`qftopt.synthesis.rounds`), the global phase
(:mod:`qftopt.synthesis.starts`) and certified synthesis (:mod:`qftopt.synthesis.certified`)
drive this engine and nothing else of each other.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.kinds import kind_of
from qftopt.spec import members as mem
from qftopt.spec.format import Spec, stability_degree
from qftopt.synthesis import nyquist_rows
from qftopt.synthesis.local_solve import LocalSolution, local_solve
from qftopt.synthesis.nlp import Scaling
from qftopt.synthesis.nlp_stability import StabilityModel, StabilitySet
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.samples import Samples

STABILITY_CACHE = 16
"""Stability row sets kept (normalized at the last designs asked)."""


def objective_function(spec: Spec, scaling: Scaling) -> ca.Function:
    """The spec's objective as a CasADi function of the scaled tunables."""
    x = ca.SX.sym("x", len(scaling.names))
    env = scaling.symbols(x)
    value = ex.evaluate(spec.objective, ex.NUMPY, lambda n: env[n])
    return ca.Function("objective", [x], [ca.SX(value) if not isinstance(value, ca.SX) else value])


def solution_order(sol: LocalSolution) -> tuple:
    """Sort key of local solutions: feasible first by objective, then the least violating."""
    return (not sol.feasible, sol.objective if sol.feasible else -sol.worst_sample_margin_db)


def canonical_order(xs: list) -> list:
    """Starts sorted by their scaled coordinates (rounded to 12 digits)."""
    return sorted(xs, key=lambda x: tuple(np.round(np.asarray(x, dtype=float), 12)))


class Exchange:
    """The sampled problem and its local solves (see the module docstring).

    Parameters
    ----------
    spec : Spec
    options : SolveOptions
    family : Family or None
        The first sampled members (default: the spec's design members).
    clock_start : float or None
        ``time.perf_counter()`` at which the solve began (:attr:`SolveOptions.max_seconds`
        counts from it); default now.
    obj_scale : float or None
        The objective's scale (default: its largest magnitude over the initial and reference
        designs).

    Attributes
    ----------
    scaling : Scaling
    objective : casadi.Function
        The objective of the scaled tunables.
    obj_scale : float
        The NLP minimizes ``objective / obj_scale`` (Ipopt sees O(1) values).
    reference_designs : dict
        The spec's reference designs with ``reference_starts``, else empty.
    samples : Samples
    sigma : float
        The stability degree (1/s) every sampled member's closed loop is asked; the global
        phase may lower it where the family allows no more (:mod:`qftopt.synthesis.starts`).
    sigma_target : float
        The degree asked by the options.
    degree_floor : float
        The degree that counts as stable when nothing better than marginal is asked (1/s).
    nyquist : NyquistModel or None
        A measured or delayed loop: the Nyquist count kept by rows around a stabilizing design.
    iterations : int
        Ipopt iterations of every local solve so far.
    last_status : str
        Ipopt's status at the end of the last local solve.
    last_size : dict
        Size of the last local solve's last NLP.
    """

    def __init__(self, spec: Spec, options: SolveOptions, family: mem.Family | None = None,
                 clock_start: float | None = None, obj_scale: float | None = None):
        self.spec = spec
        self.options = options
        self.reference_designs = spec.reference_designs if options.reference_starts else {}
        self.scaling = Scaling(spec)
        if not self.scaling.names:
            raise SpecError("every tunable is fixed: nothing to optimize", "tunables", file=spec.file)
        self.objective = objective_function(spec, self.scaling)
        self.t0 = time.perf_counter() if clock_start is None else clock_start
        self.obj_scale = self._objective_scale() if obj_scale is None else obj_scale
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
        self.samples = Samples(spec, self.scaling, family if family is not None else mem.design_members(spec),
                               omegas, frozen, self.scaling.to_x(self.initial_design()),
                               options.coarse_points_per_decade or 10)
        self.iterations = 0
        self.last_size: dict = {}
        self.last_status = ""
        self.stability_model = StabilityModel(spec, self.scaling)
        self.nyquist = nyquist_rows.NyquistModel(spec, self.scaling) if nyquist_rows.applies(spec) else None
        low = self.samples.lowest_frequency()
        self.sigma_target = (options.stability_degree if options.stability_degree is not None
                             else stability_degree(spec))
        self.sigma = self.sigma_target
        self.degree_floor = 1e-6 * low
        lo, hi = self.scaling.bounds()
        self.probes = [lo + 0.37 * (hi - lo), lo + 0.81 * (hi - lo)]
        self._stability_sets: dict = {}

    def _objective_scale(self) -> float:
        """The objective's largest magnitude over the starts that do not depend on ordering
        (initial design and reference designs)."""
        bases = [self.initial_design(), *self.reference_designs.values()]
        values = [abs(float(self.objective(self.scaling.to_x(d)))) for d in bases]
        values = [v for v in values if np.isfinite(v)]
        return max(values + [1e-12]) if values else 1.0

    def initial_design(self) -> dict:
        """The tunables' initial values (fixed values; else the box's (geometric) centre)."""
        out = {}
        for name, t in self.spec.tunables.items():
            if t.fixed is not None:
                out[name] = t.fixed
            elif t.initial is not None:
                out[name] = t.initial
            else:
                out[name] = np.sqrt(t.min * t.max) if t.log else 0.5 * (t.min + t.max)
        return out

    def time_left(self) -> float:
        """Seconds left of :attr:`SolveOptions.max_seconds` (infinite without a limit)."""
        if self.options.max_seconds is None:
            return np.inf
        return self.options.max_seconds - (time.perf_counter() - self.t0)

    def stability_set(self, x: np.ndarray) -> StabilitySet:
        """The stability rows of the sampled members, normalized at ``x`` (the last few kept)."""
        x = np.asarray(x, dtype=float)
        key = (id(self.samples.family), x.tobytes(), self.sigma)
        cache = self._stability_sets
        hit = cache.get(key)
        if hit is None or hit[0] is not self.samples.family:
            if len(cache) >= STABILITY_CACHE:
                cache.pop(next(iter(cache)))
            sset = StabilitySet(self.stability_model, self.samples.family, x, self.sigma, self.probes)
            if self.nyquist is not None:
                sset = nyquist_rows.CombinedStability(sset, self.nyquist.set_at(self.samples.family, x))
            hit = cache[key] = (self.samples.family, sset)
        return hit[1]

    def worst_margin(self, x: np.ndarray) -> float:
        """Smallest margin over every candidate sample at ``x`` (dB)."""
        return self.samples.worst_margin(x)

    def local_solve(self, x0: np.ndarray, least_violation: bool = False, shared: list | None = None,
                    refine: bool = False, t_floor: float = -np.inf, feasibility_first: bool = False) -> LocalSolution:
        """Constraint generation from one start (:func:`~qftopt.synthesis.local_solve.local_solve`,
        which documents the arguments); the iterations and the last NLP are recorded here.

        Returns
        -------
        LocalSolution
        """
        sol = local_solve(self, x0, least_violation, shared, refine, t_floor, feasibility_first)
        self.record(sol)
        return sol

    def record(self, sol: LocalSolution) -> None:
        """Count a local solution's Ipopt iterations, and keep its status and NLP size as the last."""
        self.iterations += sol.iterations
        self.last_status = sol.status
        if sol.size:
            self.last_size = sol.size

    def multistart(self, starts: list, least_violation: bool = False, share: bool = True,
                   rows: list | None = None) -> list:
        """Local solutions from every start, best first (feasible before infeasible).

        Ties keep the order of ``starts``; pass them through :func:`canonical_order` for an
        order-independent result. ``share``: each minimization begins with the rows that bound
        the earlier ones (fewer re-solves; a different path). Sharing them saves re-solves when
        minimizing; in the least-violation problem it only grows the NLP (docs/benchmarks.md,
        "Figures behind the constants"), so it never shares.
        ``rows`` (with ``share``): the shared rows to begin with, per spec, updated in place (a
        chain that goes on from an earlier multi-start); default none.

        Returns
        -------
        list of LocalSolution
        """
        out = []
        shared = None
        if share:
            shared = rows if rows is not None else [np.zeros(0, dtype=int) for _ in self.samples.sets]
        for x0 in starts:
            if self.time_left() <= 0:
                break
            sol = self.local_solve(x0, least_violation, None if least_violation else shared)
            if not least_violation and not sol.feasible:
                # minimizing from outside the feasible set failed: feasibility first, then minimize
                sol = self.local_solve(x0, False, shared, feasibility_first=True)
            out.append(sol)
        out.sort(key=(lambda s: s.t) if least_violation else solution_order)
        return out

    def unshared_start(self, x0: np.ndarray) -> tuple[list, int]:
        """``multistart([x0], share=False)`` and its Ipopt iterations, which it leaves uncounted
        here (a task of :class:`~qftopt.common.workers.Forked`; the caller adds them)."""
        before = self.iterations
        out = self.multistart([x0], share=False)
        iterations, self.iterations = self.iterations - before, before
        return out, iterations

    def add_critical(self, report, threshold_db: float, mode: str = "dense") -> int:
        """Add the checker's local worst points with a margin below ``threshold_db``, and its
        closed-loop unstable members.

        In design mode the points of a spec with design frequencies are its worst members at
        those frequencies (its dense points are not part of the posed problem).

        Parameters
        ----------
        report : CheckReport
        threshold_db : float
        mode : str

        Returns
        -------
        int
            Samples added (members and frequencies).
        """
        members, freqs = [], {}
        for k, res in enumerate(report.specs):
            points = res.design_frequency_critical if self.samples.frozen[k] else res.critical
            for cp in points:
                if cp.margin_db < threshold_db:
                    freqs.setdefault(k, []).append(cp.omega)
                    for m in (cp.member, cp.member_low):
                        if m is not None:
                            members.append(self.member_family(m))
        for j, res in enumerate(report.responses):
            for cp in res.critical:
                k = self.samples.channel(j, cp.channel)
                if k is not None and cp.scaled_margin < threshold_db:
                    freqs.setdefault(k, []).extend(kind_of(self.spec.responses[j]).exchange_points(cp.channel, cp.point))
                    members.append(self.member_family(cp.member))
        for bad in report.stability.unstable_members:
            members.append(self.member_family(bad["member"]))
        fam = mem.concat(members) if members else None
        added = self.samples.add(fam, {k: np.array(v) for k, v in freqs.items()})
        if self.nyquist is not None and not self.nyquist.measured and not report.stability.stable:
            # sampled members whose count the grid rows miss: add the frequencies where they fail
            x = self.scaling.to_x(report.design)
            sset = self.stability_set(x)
            new = self.nyquist.add_failures(self.samples.family, x, sset.ny.refs, sset.ny.omega)
            if new:
                self._stability_sets.clear()
            added += new
        return added

    def add_counterexample(self, cx: dict) -> int:
        """A certifier's counterexample into the samples: its member(s) on every spec, its
        frequency into its spec's.

        Parameters
        ----------
        cx : dict
            :attr:`Certificate.counterexample`: ``parameters``, ``scenario``, and for a spec
            ``spec`` and ``omega`` (a spread's ``low_member`` too).

        Returns
        -------
        int
            Samples added.
        """
        members = [dict(cx["parameters"], scenario=cx["scenario"])]
        low = cx.get("low_member")
        if low:
            members.append(dict(low["parameters"], scenario=low["scenario"]))
        fam = mem.concat([self.member_family(m) for m in members])
        freqs = {}
        if cx.get("spec") is not None:
            k = next(i for i, item in enumerate(self.spec.specs) if item.name == cx["spec"])
            freqs[k] = np.array([float(cx["omega"])])
        return self.samples.add(fam, freqs)

    def back_off(self, names: list, first_db: float) -> dict:
        """More room in the named specs' samples: ``first_db`` of margin beyond the spec the
        first time, twice the last room after that.

        Returns
        -------
        dict
            Spec index → dB of every spec with room.
        """
        room = dict(self.samples.backoff_db)
        for k, item in enumerate(self.spec.specs):
            if item.name in names:
                old = room.get(k, 0.0)
                room[k] = 2.0 * old if old else first_db
        self.samples.set_backoff(room)
        return dict(room)

    def member_family(self, m: dict) -> mem.Family:
        """A one-member family of a member dict (uncertain parameter → value, ``scenario``)."""
        table = {name: np.array([m[name]]) for name in self.spec.uncertain}
        return mem.from_uncertain(self.spec, m.get("scenario", ""), table, "exchange")
