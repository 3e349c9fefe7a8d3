"""The starts of the local solves: reference designs, initial values and the global phase.

Without a design to start from, the starts come from the whole tunable box: Sobol' points
scored on the sampled problem (:mod:`qftopt.synthesis.global_search`), or, for a family
larger than :data:`~qftopt.synthesis.global_search.GLOBAL_MEMBERS`, the local optima of the
problem on a spread of its members (the global phase's reduced problem, an
:class:`~qftopt.synthesis.exchange.Exchange` of its own). Every start is made closed-loop
stable with the required degree before it is used (:meth:`Starts.stable`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from qftopt.common.workers import default_workers
from qftopt.spec import members as mem
from qftopt.spec.format import MEASURED_KEY
from qftopt.synthesis import global_search as gs
from qftopt.synthesis import nyquist_start
from qftopt.synthesis.basins import BasinSearch
from qftopt.synthesis.exchange import Exchange, canonical_order, solution_order
from qftopt.synthesis.nlp import worst_margins
from qftopt.synthesis.nlp_stability import maximize_degree

GLOBAL_KEEP = 3
"""Local optima of the global phase's reduced problem that start the full problem."""

STABILIZE_PASSES = 10
"""Passes of :meth:`Starts.stabilize` at most."""

STABILIZE_ITERATIONS = 30
"""Ipopt iterations per pass of :meth:`Starts.stabilize`."""

STABILIZE_MEMBERS = 16
"""Members per characteristic factor in a pass of :meth:`Starts.stabilize`: the least stable."""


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


class Starts:
    """The starts of one exchange (see the module docstring).

    Parameters
    ----------
    exchange : Exchange
    screen_points : int or None
        Points the global phase screens (default :attr:`SolveOptions.screen_points`).

    Attributes
    ----------
    screen : Screen or None
        The global phase's screening (:class:`~qftopt.synthesis.global_search.Screen`), once run.
    nyquist_missed : int or None
        Fewest sampled members left with the wrong Nyquist count, once searched.
    best_degree : tuple
        ``(degree, x)``: the best stability degree (1/s) a start reached, and that start.
    second_pass : list of LocalSolution
        Minima of the global phase's later batches (:mod:`qftopt.synthesis.basins`), best
        first, distinct from the starts: the exchange rounds try each that is cheaper than
        their answer.
    """

    def __init__(self, exchange: Exchange, screen_points: int | None = None):
        self.exchange = exchange
        self.screen_points = exchange.options.screen_points if screen_points is None else screen_points
        self.screen = None
        self.second_pass: list = []
        self.nyquist_missed = None
        self.best_degree: tuple = (-np.inf, None)
        self._stable = None

    def stabilize(self, x0: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        """Maximize the stability degree from ``x0`` up to ``cap``, in short passes.

        Each pass renormalizes the rows at its start (rows normalized far from the current
        point make Ipopt crawl: on the paper's most unstable start, one pass of 300 iterations
        reached a degree of −0.36 1/s, passes of 20 iterations reach +1.28 1/s in the first).

        Returns
        -------
        x : array
        degree : float
            Its stability degree (1/s).
        """
        ex = self.exchange
        x, deg = np.asarray(x0, dtype=float), -np.inf
        for _ in range(STABILIZE_PASSES):
            sset = ex.stability_set(x)
            sset = getattr(sset, "lc", sset)  # the Liénard–Chipart rows: the Nyquist ones come after
            if not sset.patterns:
                break
            # The least stable members decide the degree: only they enter each pass's NLP.
            subset = [np.argsort(d, kind="stable")[:STABILIZE_MEMBERS] for d in sset.pattern_degrees(x)]
            x_new, deg_new, _ = maximize_degree(sset, x, ex.scaling.bounds(), cap,
                                                dict(ex.options.ipopt, max_iter=STABILIZE_ITERATIONS), subset)
            if deg_new <= deg + 1e-9 * max(abs(deg), abs(cap), 1e-12):
                break
            x, deg = x_new, deg_new
            if deg >= cap * (1 - 1e-6):
                break
        if ex.nyquist is not None:
            cands = list(self.screen.x) if self.screen is not None else []
            x, missed = nyquist_start.stabilizing_start(ex.nyquist, ex.samples.family, x, ex.scaling.bounds(),
                                                        cands + ex.nyquist.references,
                                                        dict(ex.options.ipopt, max_iter=100))
            self.nyquist_missed = missed if self.nyquist_missed is None else min(missed, self.nyquist_missed)
            deg = ex.stability_set(x).degree(x)
        return x, deg

    def stable(self) -> list:
        """The starts, each made stable with the required degree first where it is not.

        An unstable start is replaced by the design that maximizes the stability degree from
        it (:func:`~qftopt.synthesis.nlp_stability.maximize_degree`, capped at twice the required
        degree). When no start reaches the required degree but some reach a positive one, the
        required degree (:attr:`Exchange.sigma`) is lowered to half the best reached ("where
        the family allows it").

        Raises
        ------
        NoStabilizer
            A member has a pole no tunable moves at ``Re ≥ 0``, or no start reaches a
            positive degree.
        """
        if self._stable is not None:
            return self._stable
        ex = self.exchange
        reached = []
        cap = 2.0 * ex.sigma if ex.sigma > 0 else ex.degree_floor
        for x0 in self.all():
            sset = ex.stability_set(x0)
            if sset.fixed_unstable:
                raise NoStabilizer(sset, x0, None)
            deg = sset.degree(x0)
            if deg < ex.sigma or deg <= 0:
                x0, deg = self.stabilize(x0, cap)
            reached.append((x0, deg))
            if deg > self.best_degree[0]:
                self.best_degree = (deg, x0)
        ok = [x for x, d in reached if d >= ex.sigma * (1 - 1e-6) and d > 0]
        if not ok:
            best, x_best = self.best_degree
            if not best > 0:
                raise NoStabilizer(None, x_best, best)
            ex.sigma = 0.5 * best
            ok = [x for x, d in reached if d >= ex.sigma]
        unique = []
        for x in ok:
            if not any(np.allclose(x, y, rtol=1e-9, atol=1e-9) for y in unique):
                unique.append(np.asarray(x, dtype=float))
        self._stable = canonical_order(unique)
        return self._stable

    def stable_or_none(self) -> list:
        """:meth:`stable`, or no start where no start can be made stable."""
        try:
            return self.stable()
        except NoStabilizer:
            return []

    def all(self) -> list[np.ndarray]:
        """Reference designs (with ``reference_starts``), the initial values and the screened
        points of the global phase.

        Returned in a canonical order (sorted by their scaled coordinates), so that the result
        cannot depend on the order in which starts were listed.
        """
        ex = self.exchange
        xs = [ex.scaling.to_x(d) for d in ex.reference_designs.values()]
        xs.append(ex.scaling.to_x(ex.initial_design()))
        if ex.options.starts > 0:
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
        :data:`~qftopt.synthesis.global_search.GLOBAL_MEMBERS`.

        The local optima of the problem on a spread of the design members, from the screened
        starts; the best :data:`GLOBAL_KEEP` distinct feasible ones (else the least violating)
        start the full problem. ``None`` when the family is small enough to screen directly.
        """
        ex = self.exchange
        fam = ex.samples.family
        groups = fam.scenario.astype(str)
        if MEASURED_KEY in fam.values:
            groups = np.char.add(groups, fam.values[MEASURED_KEY].astype(int).astype(str))
        idx = gs.spread_members(mem.unit_coordinates(ex.spec, fam), groups, gs.GLOBAL_MEMBERS)
        if len(idx) == len(fam):
            return None
        small = Exchange(ex.spec, dataclasses.replace(ex.options, reference_starts=False, progress=None),
                         family=fam.take(idx), clock_start=ex.t0, obj_scale=ex.obj_scale)
        try:
            # both paths of the multi-start: with rows shared between starts and without (each
            # reaches basins the other misses: docs/global_search.md), in batches while more
            # basins are likely (qftopt.synthesis.basins)
            first = Starts(small)
            search = BasinSearch(first, lambda points: Starts(small, points), self.workers())
            sols, later = search.run()
            if not any(s.feasible for s in sols):
                # nothing feasible from the minimizations: the least violation from every start,
                # and a minimization from each design that meets the samples
                for s in small.multistart(first.stable(), least_violation=True):
                    if s.t is not None and s.t <= 0:
                        sols.append(small.local_solve(s.x))
                sols.sort(key=solution_order)
        except NoStabilizer:
            return None
        ex.iterations += small.iterations
        kept = [s.x for s in _best_distinct(sols, [])]
        self.second_pass = _best_distinct([s for s in later if s.feasible], kept)
        return kept

    def workers(self) -> int:
        """Processes for independent local solves (:attr:`SolveOptions.workers`; one without
        ``parallel``)."""
        opts = self.exchange.options
        if not opts.parallel:
            return 1
        return opts.workers if opts.workers is not None else default_workers()

    def screened(self) -> tuple[list, list]:
        """The global phase: Sobol' points of the box scored on the sampled problem, and the
        ``starts`` selected from them (stable ones, and unstable ones to stabilize)."""
        ex = self.exchange
        lo, hi = ex.scaling.bounds()
        xs = gs.sobol_points(lo, hi, self.screen_points, ex.options.seed)
        sset = ex.stability_set(ex.scaling.to_x(ex.initial_design()))
        if sset.fixed_unstable:
            return [], []
        sc = gs.screen(xs, sset.degree, lambda x: -ex.worst_margin(x), lambda x: float(ex.objective(x)),
                       getattr(sset, "degrees", None), lambda xs: -worst_margins(ex.samples.sets, xs))
        self.screen = sc
        return gs.select(sc, lo, hi, ex.options.starts, max(ex.sigma, ex.degree_floor))


def _best_distinct(sols: list, avoid: list) -> list:
    """At most :data:`GLOBAL_KEEP` solutions of ``sols`` (best first), feasible first and the
    infeasible only when none is, each distinct from the others and from the designs ``avoid``
    (within 1e-6)."""
    kept: list = []
    for s in sols:
        if len(kept) >= GLOBAL_KEEP or (kept and not s.feasible):
            break
        if not any(np.allclose(s.x, y, rtol=1e-6, atol=1e-6) for y in [k.x for k in kept] + list(avoid)):
            kept.append(s)
    return kept

