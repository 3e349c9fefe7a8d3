"""One local solve of the exchange: constraint generation from a start.

Only the active and near-active samples enter the NLP (:class:`~qftopt.synthesis.active_nlp.ActiveNLP`):
solve, evaluate every candidate sample at the solution, add the violated ones, re-solve, until
no candidate is violated (the relaxation is exact there). Closed-loop stability enters the
same way: the Liénard–Chipart rows of the least stable members at the start, and of every
member a solve leaves unstable.

Three things make a pass end otherwise than by growing the rows:

- Ipopt declares the rows infeasible. From a start that meets them that is Ipopt's failure on
  the exact (indefinite) Hessian, and one more solve with a quasi-Newton Hessian follows;
  otherwise the start has failed;
- the stability rows sat at their floor only because they were normalized far from the
  solution: they are normalized again there and the pass is repeated (at most
  :data:`RENORMALIZATIONS` times);
- the pass limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from qftopt.synthesis.active_nlp import ActiveNLP
from qftopt.synthesis.nlp_stability import ROW_FLOOR

WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-8,
              "warm_start_bound_frac": 1e-8, "warm_start_slack_bound_push": 1e-8,
              "warm_start_slack_bound_frac": 1e-8, "warm_start_mult_bound_push": 1e-8}
"""Ipopt options for a re-solve from the previous solution and its multipliers (a few rows added)."""

VIOLATION_DB = 1e-6
"""A sample with margin below −VIOLATION_DB (dB) is violated in the NLP."""

FEASIBLE_DB = 1e-4
"""A local solution is feasible when no candidate sample is violated by more than this (dB)
and every sampled member is stable."""

STABILITY_NEAR = 0.05
"""A member's stability rows may enter the NLP at a start when one of them (on the reference
scale: 1 for a polynomial with every root on the negative real axis) is below this ..."""

STABILITY_MEMBERS = 8
"""... and it is among the STABILITY_MEMBERS least stable of its characteristic factor; others
enter when a solve leaves them unstable (every member below STABILITY_NEAR makes NLPs far
larger on big families: docs/benchmarks.md, "Figures behind the constants")."""

STABILITY_VIOLATION = 0.5 * ROW_FLOOR
"""A normalized stability row below STABILITY_VIOLATION is violated (the NLP asks ≥ ROW_FLOOR)."""

RENORMALIZATIONS = 3
"""Re-solves of one local solve because stability rows sat at ROW_FLOOR of a stale scale."""

PASSES = 10
"""Constraint-generation passes of a local solve at most, by default (``SolveOptions.local_passes``)."""

NEW_ROWS_DB = 1e-3
"""After a pass, the candidate samples with a margin below this (dB) join the rows."""

PHASE1_DB = 0.1
"""Margin (dB) by which a start's feasibility solve meets every sample before minimizing."""

PHASE1_PASSES, PHASE1_ITERATIONS = 4, 100
"""Constraint-generation passes and Ipopt iterations per pass of a start's feasibility solve:
a start that needs more is not worth the time (docs/benchmarks.md, "Figures behind the
constants")."""

WARM_VIOLATION_DB = 0.3
"""A re-solve starts warm from the last solution only when it violates the samples by less
than this (dB) and its sampled members are stable."""


@dataclass
class LocalSolution:
    """The outcome of one local solve.

    Attributes
    ----------
    x : array
        The scaled design.
    objective : float
    feasible : bool
        Every candidate sample met (within :data:`FEASIBLE_DB`) and every sampled member stable.
    worst_sample_margin_db : float
        The smallest margin over every candidate sample at ``x`` (dB).
    stability_row : float
        The smallest normalized stability row of the sampled members at ``x`` (> 0: stable).
    t : float or None
        The least-violation problem's largest violation (dB); ``None`` when minimizing.
    status : str
        Ipopt's return status of the last pass.
    iterations : int
        Ipopt iterations over every pass.
    size : dict
        Size of the last pass's NLP: ``variables``, ``constraints``, ``stability_constraints``,
        ``candidates``.
    """

    x: np.ndarray
    objective: float
    feasible: bool
    worst_sample_margin_db: float
    stability_row: float
    t: float | None = None
    status: str = ""
    iterations: int = 0
    size: dict = field(default_factory=dict)


def least_stable(rows: np.ndarray) -> np.ndarray:
    """Positions of the members whose stability rows enter the NLP at a start: among the
    :data:`STABILITY_MEMBERS` least stable, those with a row below :data:`STABILITY_NEAR`."""
    if not rows.size:
        return np.zeros(0, dtype=int)
    worst = rows.min(axis=1)
    order = np.argsort(worst, kind="stable")[:STABILITY_MEMBERS]
    return np.sort(order[worst[order] < STABILITY_NEAR])


def local_solve(exchange, x0: np.ndarray, least_violation: bool = False, shared: list | None = None,
                refine: bool = False, t_floor: float = -np.inf, feasibility_first: bool = False) -> LocalSolution:
    """Constraint generation from one start (see the module docstring).

    Parameters
    ----------
    exchange : Exchange
        The samples, the stability rows, the objective and the options.
    x0 : array
        The scaled start.
    least_violation : bool
        Minimize the largest violation (dB) instead of the objective.
    shared : list of int arrays or None
        Per spec, rows merged into the first NLP and replaced by the final active rows, so
        that later starts of a multi-start begin with the rows that bound earlier ones.
    refine : bool
        ``x0`` is a design to improve (an exchange round's re-solve): cold least-violation
        solves start at its own violation (:meth:`ActiveNLP.solve`).
    t_floor : float
        Least violation: the violation is not pushed below it (a feasibility solve).
    feasibility_first : bool
        From a start that violates the samples, a first solve reduces the largest violation
        until every sample is met by :data:`PHASE1_DB`, and the minimization starts there;
        when no such design is found, the start has failed. Ipopt, minimizing from far
        outside the feasible set, can drive the objective to its bound and end infeasible;
        as the first step of every start the feasibility solve leaves good basins instead
        (docs/global_search.md). So it is the retry of a start whose minimization ended
        infeasible.

    Returns
    -------
    LocalSolution
    """
    spent = 0
    if feasibility_first and not least_violation and exchange.samples.worst_margin(x0) < -VIOLATION_DB:
        first = local_solve(exchange, x0, True, refine=True, t_floor=-PHASE1_DB)
        if not (first.t <= 0 and first.stability_row > 0):
            return replace(first, feasible=False)  # no design that meets the samples near this start
        x0, spent = first.x, first.iterations
    sol = _ConstraintGeneration(exchange, x0, least_violation, shared, refine, t_floor).run()
    sol.iterations += spent
    return sol


class _ConstraintGeneration:
    """The passes of one local solve from ``x0``: the rows in the NLP and how they grow."""

    def __init__(self, exchange, x0, least_violation: bool, shared, refine: bool, t_floor: float):
        self.exchange, self.samples = exchange, exchange.samples
        self.x0, self.least_violation, self.shared = x0, least_violation, shared
        self.refine, self.t_floor = refine, t_floor
        self.feasibility = bool(np.isfinite(t_floor))
        self.rows = self.samples.select(x0, exchange.options.near_db, 0.0)
        if shared is not None:
            self.rows = [np.union1d(a, s) for a, s in zip(self.rows, shared)]
        self.sset = exchange.stability_set(x0)
        self.stab_rows = [least_stable(v) for v in self.sset.physical(x0)]
        self.renormalized = 0
        self.quasi_newton = False
        self.iterations, self.status, self.size = 0, "", {}

    def run(self) -> LocalSolution:
        x, info = self.x0, {}
        for _ in range(PHASE1_PASSES if self.feasibility else self.exchange.options.local_passes):
            x, info = self._solve(x, info)
            if info["status"] == "Infeasible_Problem_Detected" and not self.least_violation:
                # Ipopt found no feasible point of these rows from this start; more rows only
                # constrain it further (measured: 10 re-solves, 3.4 s, from one start of the
                # paper's multi-start on its final samples). From a start that meets the rows,
                # that is Ipopt's failure on the exact (indefinite) Hessian: solve once more with
                # a quasi-Newton one (measured on acc90-toolbox-ex5 without reference designs:
                # the exact Hessian ends an exchange round at 1.878e-4, the quasi-Newton re-solve
                # keeps the 1.597e-4 basin). Otherwise the start has failed.
                if self.quasi_newton or self.samples.worst_margin(self.x0) < -VIOLATION_DB:
                    break
                self.quasi_newton, x, info = True, self.x0, {}
                continue
            if not self._grow(x, info["t"] if self.least_violation else 0.0):
                break
        if self.shared is not None:
            self.shared[:] = self.rows
        return self._solution(x, info)

    def _ipopt(self, warm: bool) -> dict:
        ipopt = dict(self.exchange.options.ipopt)
        if self.feasibility:
            ipopt.setdefault("max_iter", PHASE1_ITERATIONS)
        if self.quasi_newton:
            ipopt["hessian_approximation"] = "limited-memory"
        left = self.exchange.time_left()
        if np.isfinite(left):
            ipopt.setdefault("max_wall_time", max(left, 0.05))
        if warm:
            ipopt.update(WARM_IPOPT)
        return ipopt

    def _solve(self, x, info: dict) -> tuple:
        """One pass: the NLP on the current rows, warm from ``x`` when that is safe, else from ``x0``."""
        # An iterate of a relaxed problem can lie far outside the feasible set, where Ipopt may
        # wrongly declare infeasibility; a closed loop left unstable is as far outside as it gets
        # (measured: from QFTbx's acc90-toolbox-extended controller, warm re-solves from such
        # points ended in "Infeasible_Problem_Detected" at the gain's lower bound).
        warm = x is not self.x0 and self._warm_from(x, info)
        ex = self.exchange
        nlp = ActiveNLP(self.samples.sets, self.rows, ex.scaling.bounds(), ex.objective, ex.obj_scale,
                        self.least_violation, self._ipopt(warm), list(zip(self.sset.patterns, self.stab_rows)))
        x, info = (nlp.solve(x, info["warm"], t_floor=self.t_floor) if warm
                   else nlp.solve(self.x0, local=self.refine, t_floor=self.t_floor))
        if not np.all(np.isfinite(x)):  # Ipopt gave up on an invalid number: keep the start
            x, info["status"] = np.asarray(self.x0, dtype=float), info["status"] + " (non-finite iterate)"
        self.status = info["status"]
        self.iterations += info["iterations"]
        self.size = dict(nlp.size, candidates=self.samples.candidates)
        return x, info

    def _warm_from(self, x: np.ndarray, info: dict) -> bool:
        return (self.samples.worst_margin(x) + (info.get("t") or 0.0) > -WARM_VIOLATION_DB
                and self.sset.worst(x) > 0)

    def _grow(self, x: np.ndarray, t: float) -> bool:
        """After a pass at ``x`` (least violation ``t``): whether another pass follows.

        The stability rows were normalized at the start; at a point far from it they can sit
        at the floor only because the scale is stale. They are normalized again at ``x``; if
        the floor was binding, the pass is repeated with the fresh scales. Otherwise the
        violated candidates join the rows, and a pass follows when some did.
        """
        at_floor = any(v.min(initial=np.inf) < 2 * ROW_FLOOR for v in self.sset.values(x))
        self._renormalize(x)
        stab_values = self.sset.values(x)
        stab_ok = all(v.min(initial=np.inf) >= STABILITY_VIOLATION for v in stab_values)
        stale = at_floor and self.renormalized < RENORMALIZATIONS
        self.renormalized += stale
        if self.samples.worst_margin(x) + t >= -VIOLATION_DB and stab_ok and not stale:
            return False  # no candidate sample is violated: the relaxation is exact here
        grown = self._add_violated_samples(x, t)
        grown = self._add_unstable_members(stab_values) or grown
        return grown or stale

    def _renormalize(self, x: np.ndarray) -> None:
        """The stability rows normalized at ``x``, each pattern keeping its members."""
        before = {(p.factor, p.low, p.high): a for p, a in zip(self.sset.patterns, self.stab_rows)}
        self.sset = self.exchange.stability_set(x)
        self.stab_rows = [before.get((p.factor, p.low, p.high), np.zeros(0, int)) for p in self.sset.patterns]

    def _add_violated_samples(self, x: np.ndarray, t: float) -> bool:
        grown = False
        for k, rows in enumerate(self.samples.select(x, NEW_ROWS_DB, t)):
            extra = np.setdiff1d(rows, self.rows[k])
            if len(extra):
                self.rows[k] = np.union1d(self.rows[k], extra)
                grown = True
        return grown

    def _add_unstable_members(self, stab_values: list) -> bool:
        grown = False
        for k, v in enumerate(stab_values):
            if not v.size:
                continue
            worst = v.min(axis=1)
            order = np.argsort(worst, kind="stable")
            violated = order[worst[order] < STABILITY_VIOLATION]  # the least stable first
            extra = violated[~np.isin(violated, self.stab_rows[k])][:STABILITY_MEMBERS]
            if len(extra):
                self.stab_rows[k] = np.union1d(self.stab_rows[k], extra)
                grown = True
        return grown

    def _solution(self, x: np.ndarray, info: dict) -> LocalSolution:
        ex, sset = self.exchange, self.sset
        if not self.least_violation and self._better_start(x):
            # Ipopt can leave a feasible start for a worse local optimum (measured: QFTbx's
            # acc90-toolbox controller, whose slowest closed-loop pole is at -3.3e-6 1/s, went
            # from 0.01753 to 0.01967); a feasible start that beats the solution is the answer.
            x = np.asarray(self.x0, dtype=float)
            sset = ex.stability_set(x)
        worst = self.samples.worst_margin(x)
        row = sset.worst(x)
        return LocalSolution(x=x, objective=float(ex.objective(x)), feasible=bool(worst >= -FEASIBLE_DB and row > 0),
                             worst_sample_margin_db=worst, stability_row=row, t=info.get("t"), status=self.status,
                             iterations=self.iterations, size=self.size)

    def _better_start(self, x: np.ndarray) -> bool:
        """``x0`` meets every candidate sample and is stable with the degree asked, and ``x``
        does not, or has a higher objective."""
        ex, x0 = self.exchange, self.x0
        if self.samples.worst_margin(x0) < -VIOLATION_DB or ex.stability_set(x0).degree(x0) < ex.sigma:
            return False
        x_ok = self.samples.worst_margin(x) >= -FEASIBLE_DB and self.sset.worst(x) > 0
        return not x_ok or float(ex.objective(x0)) < float(ex.objective(x))
