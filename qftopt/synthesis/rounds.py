"""Minimum-objective synthesis: multi-start Ipopt on samples, exchange rounds, checker verdict.

The semi-infinite problem (every member, every frequency) is solved by outer approximation on
the exchange engine (:class:`~qftopt.synthesis.exchange.Exchange`); :class:`Rounds` is the
strategy on top of it:

1. sample the design members on each spec's coarse grid; keep in the NLP only the active and
   near-active samples (constraint generation: solve, evaluate every candidate sample, add the
   violated ones, re-solve);
2. solve from several starts (reference designs, initial values, the global phase's picks:
   :mod:`qftopt.synthesis.starts`) and keep the best local optimum;
3. let the checker judge it; add the frequencies and members where it found the worst margins
   to the samples; re-solve warm-started; repeat until the checker verifies, or the round limit;
4. if no start is feasible, minimize the largest violation (dB) instead and report it.

The verdict is always the full checker's (:func:`qftopt.verify.check.check`), never Ipopt's
status, and the status of the answer is decided in one place (:meth:`Rounds.result`).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import Any, Callable

import numpy as np

from qftopt.common.threads import single_blas_thread
from qftopt.errors import SpecError
from qftopt.spec.format import CheckSettings, Spec, load_spec
from qftopt.synthesis import outcome
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.infeasibility import Proof, prove_infeasible
from qftopt.synthesis.local_solve import LocalSolution
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.outcome import Result
from qftopt.synthesis.references import ReferenceChecks
from qftopt.synthesis.starts import NoStabilizer, Starts
from qftopt.verify.check import CheckReport, check

NEAR_MISS_TOLERANCES = 10.0
"""A quick check that misses by at most this many checker tolerances is a near miss: the
re-solve that adds its critical points goes straight to the verdict (the spec's own checker
settings), without another quick check first."""

POLISH_RTOL = 1e-6
"""A re-solve of an accepted design that lowers the objective by more than this (relative)
goes on with the rounds."""

ITERATION_LIMIT = "Maximum_Iterations_Exceeded"
"""Ipopt's status when it stopped at its iteration limit."""

CRITICAL_DB = 0.02
"""A round adds the checker's critical points with a margin below this (dB)."""

PROOF_WORK = 1_600_000
"""The infeasibility proof's budget: sample enclosures (one sample's margin over one box of
tunables) times the free tunables (an enclosure carries a gradient per tunable, and costs about
that much: docs/benchmarks.md, "Figures behind the constants"). On paper_pi_only it is the
first 2589 boxes (785 134 enclosures; docs/global_search.md)."""

PROOF_SECONDS = 120.0
"""A safety limit of the infeasibility proof (s): reported when it ends the proof before its budget."""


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
    boxes = merged.get("certify_boxes")
    if boxes is not None and (isinstance(boxes, bool) or not isinstance(boxes, (int, float)) or boxes != int(boxes)
                              or boxes < 1):
        raise SpecError(f"expected a whole number of boxes ≥ 1, got {boxes!r}", "solve.certify_boxes", file=spec.file)
    if boxes is not None:
        merged["certify_boxes"] = int(boxes)
    workers = merged.get("workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SpecError(f"expected a whole number of processes ≥ 1, got {workers!r}", "solve.workers", file=spec.file)
    opts = SolveOptions(**merged)
    return Rounds(spec, opts).run()


class Phase(enum.Enum):
    """The phases of a synthesis run (:meth:`Rounds.search` steps through them).

    ``MINIMIZE`` → ``REFERENCES`` when a design meets the samples, else ``FEASIBILITY``;
    ``REFERENCES`` → ``SECOND_PASS`` → ``DONE``; ``FEASIBILITY`` → ``MINIMIZE_FEASIBLE`` when some start's least
    violation reaches 0, else ``LEAST_VIOLATION``; ``MINIMIZE_FEASIBLE`` → ``DONE``, or
    ``LEAST_VIOLATION`` when it finds nothing; ``LEAST_VIOLATION`` → ``MINIMIZE_LEAST`` when the
    checker finds the least-violation design meets every spec, else ``DONE``;
    ``MINIMIZE_LEAST`` → ``DONE``.
    """

    MINIMIZE = "minimize"                    # multi-start, then exchange rounds
    REFERENCES = "references"                # never above a reference design the checker accepts
    SECOND_PASS = "second_pass"              # from the global phase's later minima cheaper than the answer
    FEASIBILITY = "feasibility"              # least violation over the starts: are the samples feasible?
    MINIMIZE_FEASIBLE = "minimize_feasible"  # minimize from the feasible point found
    LEAST_VIOLATION = "least_violation"      # minimize the largest violation, with exchange rounds
    MINIMIZE_LEAST = "minimize_least"        # the least-violation design meets every spec: minimize from it
    DONE = "done"


class Check(enum.Enum):
    """The checks of the exchange rounds in :meth:`Rounds.minimize`.

    ``QUICK`` (few random members, no loop margins) met → ``VERDICT``; ``VERDICT`` (the spec's
    own settings, on members the exchange never used) met → the design is accepted and polished
    (re-solved on the samples so far): a lower objective → ``QUICK``, else the rounds end. A
    check not met adds its critical points and re-solves: the next check is ``VERDICT`` after a
    near miss or a ``VERDICT``, else ``QUICK``.
    """

    QUICK = "quick"
    VERDICT = "verdict"


class Ending(enum.Enum):
    """How the search ended; :meth:`Rounds.result` turns it and the checker's report into the status.

    ``SEARCHED``: a design came out of the minimization (its status is the checker's verdict);
    ``NO_DESIGN``: the least-violation phase found no design that meets the samples
    (``not_found``, or ``infeasible`` with a proof); ``NO_STABILIZER``: no start could be made
    stable (``infeasible`` when a pole no tunable moves proves it, else ``not_found``);
    ``INTERRUPTED``: the user interrupted the run.
    """

    SEARCHED = "searched"
    NO_DESIGN = "no_design"
    NO_STABILIZER = "no_stabilizer"
    INTERRUPTED = "interrupted"


class Rounds:
    """The exchange rounds of one synthesis run, a strategy on an :class:`Exchange`.

    Parameters
    ----------
    spec : Spec
    opts : SolveOptions
    exchange : Exchange or None
        The engine (default: a new one on ``spec``).
    starts : Starts or None
        The starts of its local solves (default: ``Starts(exchange)``).
    checker : callable
        ``checker(spec, design, settings) → CheckReport`` (default :func:`qftopt.verify.check.check`).
    references : ReferenceChecks or None
        The verdicts on the reference designs (default: computed beside the search, with
        ``opts.parallel`` in a second process).

    Attributes
    ----------
    rounds : list of dict
        One entry per exchange round (the ``rounds`` of the result).
    report : CheckReport or None
        The checker's report on the current design.
    ending : Ending
        How the search ended (set by :meth:`search`).
    x : array or None
        The scaled answer of the search.
    """

    def __init__(self, spec: Spec, opts: SolveOptions, exchange: Exchange | None = None,
                 starts: Starts | None = None, checker: Callable = check, references: ReferenceChecks | None = None):
        self.spec, self.opts = spec, opts
        self.exchange = exchange if exchange is not None else Exchange(spec, opts)
        self.starts = starts if starts is not None else Starts(self.exchange)
        self.checker = checker
        self.references = references
        self.rounds: list = []
        self.report: CheckReport | None = None
        self.best_verified = None  # scaled design of the best fully verified point so far
        self.last_x = None
        self.x = None
        self.ending = Ending.SEARCHED
        self.interrupt_message = ""
        self.lv_start: LocalSolution | None = None  # the least-violation phase starts from it, or None
        self.stalled = False       # the last rounds ended with their critical points already sampled
        self.lv_converged, self.lv_sampled = True, None
        self.no_stabilizer: NoStabilizer | None = None
        self.proof: Proof | None = None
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

    # -- the run ---------------------------------------------------------------------------------

    def run(self) -> Result:
        """Search, then the result (and with ``opts.certify`` its certification).

        Returns
        -------
        Result
        """
        with single_blas_thread():  # the worker process inherits the limit at the fork
            self.search()
            result = self.result()
        if self.opts.certify:
            from qftopt.synthesis.certified import certify_result

            result = certify_result(self, result)
        return result

    def search(self) -> None:
        """Step through the phases (:class:`Phase`); sets :attr:`x` and :attr:`ending`."""
        if self.references is None:
            self.references = ReferenceChecks(self.spec, self.reference_settings, self.opts.parallel)
        steps = {Phase.MINIMIZE: self._phase_minimize, Phase.REFERENCES: self._phase_references,
                 Phase.SECOND_PASS: self._phase_second_pass,
                 Phase.FEASIBILITY: self._phase_feasibility, Phase.MINIMIZE_FEASIBLE: self._phase_minimize_feasible,
                 Phase.LEAST_VIOLATION: self._phase_least_violation, Phase.MINIMIZE_LEAST: self._phase_minimize_least}
        phase = Phase.MINIMIZE
        try:
            while phase is not Phase.DONE:
                phase = steps[phase]()
        except NoStabilizer as err:
            self.no_stabilizer, self.x, self.ending = err, err.x, Ending.NO_STABILIZER
        except KeyboardInterrupt:
            self.ending = Ending.INTERRUPTED
            if self.best_verified is not None:
                self.x = self.best_verified
                self.interrupt_message = ("interrupted by the user; returning the best design the checker "
                                          "verified so far")
            else:
                self.x = self.last_x
                self.interrupt_message = ("interrupted by the user before any design was verified; the checker "
                                          "judged the last iterate")

    def _phase_minimize(self) -> Phase:
        self.x = self.minimize()
        return Phase.REFERENCES if self.x is not None else Phase.FEASIBILITY

    def _phase_references(self) -> Phase:
        self.x = self._not_above_references(self.x)
        return Phase.SECOND_PASS

    def _phase_second_pass(self) -> Phase:
        self.x = self._second_pass(self.x)
        return Phase.DONE

    def _phase_feasibility(self) -> Phase:
        self.lv_start = start = self._phase1()
        return Phase.MINIMIZE_FEASIBLE if start is not None and start.t <= 0 else Phase.LEAST_VIOLATION

    def _phase_minimize_feasible(self) -> Phase:
        self.x = self.minimize(self.lv_start.x)
        if self.x is not None:
            return Phase.DONE
        self.lv_start = None  # the feasible point led nowhere: the least-violation phase starts afresh
        return Phase.LEAST_VIOLATION

    def _phase_least_violation(self) -> Phase:
        self.x = self._least_violation(self.lv_start)
        self.ending = Ending.NO_DESIGN
        if self.x is not None and self.report is not None and _goal_met(self.report, self.opts.mode):
            return Phase.MINIMIZE_LEAST  # the least-violation design meets every spec: the problem is feasible
        return Phase.DONE

    def _phase_minimize_least(self) -> Phase:
        x_min = self.minimize(self.x)
        self.x = self.x if x_min is None else x_min
        self.ending = Ending.SEARCHED
        return Phase.DONE

    # -- seeds and checks ------------------------------------------------------------------------

    def _verdict_settings(self) -> CheckSettings:
        """The spec's checker settings with a seed whose members never entered the exchange."""
        return dataclasses.replace(self.spec.check, seed=self.verdict_seed)

    def _is_verdict(self, report: CheckReport) -> bool:
        """``report`` is a full check (the spec's settings, :meth:`_verdict_settings`) on members
        the exchange never used."""
        return any(r is report for r in self.verdicts) and (report.seed not in self.used_seeds
                                                             or not report.random_members)

    def _add_critical(self, report: CheckReport, threshold_db: float) -> int:
        """The engine's :meth:`Exchange.add_critical`; the report's seed is used from then on."""
        added = self.exchange.add_critical(report, threshold_db, self.opts.mode)
        self.used_seeds.add(report.seed)
        while self.verdict_seed in self.used_seeds:
            self.verdict_seed += 1
        return added

    def _progress(self, x, report: CheckReport, mode: str, t_start: float) -> None:
        ex = self.exchange
        self.last_x = x
        if report.verified and self._is_verdict(report):
            if self.best_verified is None or ex.objective(x) < ex.objective(self.best_verified):
                self.best_verified = x
        entry = {
            "round": len(self.rounds) + 1,
            "mode": mode,
            "samples": ex.samples.candidates,
            "nlp_constraints": ex.last_size.get("constraints", 0),
            "objective": float(ex.objective(x)),
            "design": ex.scaling.to_design(x),
            "worst_margin_db": report.worst_margin_db,
            "verified": report.verified,
            "members_checked": report.members_checked,
            "seconds": time.perf_counter() - t_start,
        }
        self.rounds.append(entry)
        if self.opts.progress is not None:
            self.opts.progress(entry)

    # -- the searches ----------------------------------------------------------------------------

    def _best(self, least_violation: bool, x_warm=None) -> LocalSolution | None:
        """The best local solution of a multi-start (``x_warm`` first); ``None`` when minimizing
        found nothing feasible."""
        starts = self.starts.stable()
        starts = starts if x_warm is None else [x_warm] + starts
        sols = self.exchange.multistart(starts, least_violation)
        if not sols or (not least_violation and not sols[0].feasible):
            return None
        return sols[0]

    def _resolve(self, x: np.ndarray) -> LocalSolution:
        """A minimization from ``x``, feasibility first when the plain one ends infeasible (Ipopt
        lost its way from outside the new samples) or at Ipopt's iteration limit (no local
        optimum: the better of the two is kept).

        Measured on specs/search/toolbox-1-2z2p.yaml (dense, without reference designs): from the
        global phase's 868.855, 0.041 dB short on the first round's samples, the plain re-solve
        stopped at the iteration limit at 209 564 and the rounds ended at 56 440.3; feasibility
        first gives 877.445, the answer.
        """
        sol = self.exchange.local_solve(x, False)
        if sol.feasible and sol.status != ITERATION_LIMIT:
            return sol
        other = self.exchange.local_solve(x, False, feasibility_first=True)
        if not sol.feasible or (other.feasible and other.objective < sol.objective):
            return other
        return sol

    def minimize(self, x_warm=None, local: bool = False, fallback: bool = True):
        """Multi-start, then exchange rounds; ``None`` when the samples admit no feasible design.

        Parameters
        ----------
        x_warm : array or None
            A design that meets the samples, tried before the starts; with ``local``, a design
            that may violate new samples, re-solved from there first, the multi-start only if
            that fails.
        local : bool
        fallback : bool
            With ``local``: the multi-start when the re-solve from ``x_warm`` fails (else ``None``).

        Returns
        -------
        array or None
            The best design the mode's verdict accepted, else the last design, scaled. A design
            the verdict accepts is re-solved once more on the samples so far: when that lowers
            the objective (a verified design can keep slack, e.g. after a re-solve fell back to
            another start), the rounds go on from there.
        """
        ex = self.exchange
        x = None
        if local and x_warm is not None:
            sol = self._resolve(x_warm)
            x = sol.x if sol.feasible else None
            if x is None and not fallback:
                return None
        if x is None:
            sol = self._best(False, x_warm)
            if sol is None:
                return None
            x = sol.x
        best = None  # (objective, x, report) of the best design the verdict accepted
        state = Check.QUICK
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = self.checker(self.spec, ex.scaling.to_design(x),
                                  self._verdict_settings() if state is Check.VERDICT else self.quick)
            if state is Check.VERDICT:
                self.verdicts.append(report)
            self._progress(x, report, "minimize", t_start)
            self.report = report
            if _goal_met(report, self.opts.mode):
                if state is Check.QUICK:
                    state = Check.VERDICT  # the spec's own checker settings, on unseen members
                    continue
                value = float(ex.objective(x))  # accepted: polish it
                if best is None or value < best[0]:
                    best = (value, x, report)
                sol = ex.local_solve(x, False)
                if not sol.feasible or sol.objective >= value - POLISH_RTOL * abs(value):
                    break
                x, state = sol.x, Check.QUICK
                continue
            # not met: exchange
            if self._add_critical(report, CRITICAL_DB) == 0 or ex.time_left() <= 0:
                self.stalled = best is None
                break
            if _goal_margin(report, self.opts.mode) >= -NEAR_MISS_TOLERANCES * report.tolerance_db:
                state = Check.VERDICT  # a near miss: the re-solve is judged by the verdict
            sol = self._resolve(x)
            if not sol.feasible:
                sol = self._best(False, x)
                if sol is None:
                    x = None  # no design meets the samples any more
                    break
            x = sol.x
        if best is not None:
            self.report = best[2]
            return best[1]
        return x

    def _not_above_references(self, x: np.ndarray) -> np.ndarray:
        """The optimum, or better: never above a reference design the checker accepts.

        A local optimum can be worse than a reference design that meets the mode's verdict
        (the multi-start's basins depend on the exchange's path). Then the minimization goes
        on from the best such reference, and if it finds nothing better, that design is the
        answer (the checker's verdict on it is what the result reports).
        """
        ex = self.exchange
        if not ex.reference_designs or not _goal_met(self.report, self.opts.mode):
            return x
        scaling, objective = ex.scaling, ex.objective
        reports = self.references.result()
        current = float(objective(x))
        better = [(float(objective(scaling.to_x(d))), name) for name, d in self.spec.reference_designs.items()
                  if _goal_met(reports[name], self.opts.mode)]
        better = sorted(v for v in better if v[0] < current - 1e-9 * max(abs(current), 1e-300))
        if not better:
            return x
        value, name = better[0]
        x_ref = scaling.to_x(self.spec.reference_designs[name])
        x_new = self.minimize(x_ref)
        if x_new is not None and _goal_met(self.report, self.opts.mode) and float(objective(x_new)) <= value:
            return x_new
        self.report = None  # judged again by the spec's checker settings in the result
        return x_ref

    def _second_pass(self, x: np.ndarray) -> np.ndarray:
        """The answer, or a cheaper one from the global phase's later minima.

        Each minimum of the global phase's later batches (:attr:`Starts.second_pass`) cheaper
        than the answer is re-solved on the samples so far and goes through the exchange rounds;
        the cheapest design the mode's verdict accepts is the answer.
        """
        ex, mode = self.exchange, self.opts.mode
        if x is None or not self.starts.second_pass or self.report is None or not _goal_met(self.report, mode):
            return x
        best, report = float(ex.objective(x)), self.report
        for sol in self.starts.second_pass:
            if not sol.objective < best - POLISH_RTOL * abs(best):
                continue
            x_new = self.minimize(sol.x, local=True, fallback=False)
            if x_new is not None and _goal_met(self.report, mode) and float(ex.objective(x_new)) < best:
                x, best, report = x_new, float(ex.objective(x_new)), self.report
        self.report = report
        return x

    def _phase1(self) -> LocalSolution | None:
        """The least-violation solution over the starts, when minimizing found nothing feasible.

        Stops at the first start whose largest violation reaches 0 (then the samples admit a
        design, and minimizing starts from it).
        """
        sols: list = []
        for x0 in self.starts.stable():
            sols += self.exchange.multistart([x0], least_violation=True)
            if sols and min(s.t for s in sols) <= 0:
                break
        if not sols:
            return None
        return min(sols, key=lambda s: s.t)

    def _least_violation(self, start: LocalSolution | None = None):
        """Minimize the largest violation (dB) with exchange rounds; returns the scaled design
        (``None`` without one) and sets :attr:`lv_sampled`, :attr:`lv_converged`."""
        ex = self.exchange
        sol = start if start is not None else self._best(True)
        if sol is None:
            return None
        x, target = sol.x, sol.t
        self.lv_converged, self.lv_sampled = False, target
        for _ in range(self.opts.max_rounds):
            t_start = time.perf_counter()
            report = self.checker(self.spec, ex.scaling.to_design(x), self.reference_settings)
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
            if ex.time_left() <= 0:
                break
            sol = ex.local_solve(x, True, refine=True)
            x, target = sol.x, sol.t
        return x

    # -- the answer ------------------------------------------------------------------------------

    def result(self, x: np.ndarray | None = None) -> Result:
        """The answer at ``x`` (default: the search's), judged by the checker, with its status.

        This is the one place a run's status is decided: from :attr:`ending` and the checker's
        report on the design (with the spec's own settings, on members the exchange never used).

        Parameters
        ----------
        x : array or None
            A scaled design.

        Returns
        -------
        Result
        """
        spec, ex = self.spec, self.exchange
        x = self.x if x is None else x
        if x is None:
            base = next(iter(ex.reference_designs.values()), None) or ex.initial_design()
            x = ex.scaling.to_x(base)
        design = ex.scaling.to_design(x)
        report = self.report
        if (report is None or report.design != design or not self._is_verdict(report)
                or (spec.check.loop_margins and spec.loop_text and report.margins is None)):
            # the reported verdict: the spec's own checker settings, on members the exchange never used
            report = self.checker(spec, design, self._verdict_settings())
            self.verdicts.append(report)
        if self.references is None:
            self.references = ReferenceChecks(spec, self.reference_settings, self.opts.parallel)
        reports = self.references.result()
        refs = {name: (reports[name], float(ex.objective(ex.scaling.to_x(d))))
                for name, d in spec.reference_designs.items()}
        status, message, binding, least_db = self._status(x, report)
        return Result(
            design=design,
            objective=float(ex.objective(x)),
            verified=bool(report.verified),
            stable=bool(report.stable),
            status=status,
            message=message,
            report=report,
            references=refs,
            rounds=self.rounds,
            least_violation_db=least_db,
            binding=binding,
            solve_seconds=time.perf_counter() - ex.t0,
            nlp=dict(ex.last_size, ipopt_iterations=ex.iterations),
        )

    def _status(self, x: np.ndarray, report: CheckReport) -> tuple:
        """``(status, message, binding, least_violation_db)`` of the answer ``x``."""
        ex, mode = self.exchange, self.opts.mode
        binding, least_db = [], None
        if self.ending is Ending.NO_STABILIZER:
            # a pole no tunable moves is a proof (on that sampled member); a degree never reached is not
            status = "infeasible" if self.no_stabilizer.stability is not None else "not_found"
            screened = len(self.starts.screen.x) if self.starts.screen is not None else None
            binding, message = outcome.no_stabilizer_message(self.no_stabilizer, self.spec, screened,
                                                             self.starts.nyquist_missed, len(ex.samples.family))
        elif self.ending is Ending.NO_DESIGN:
            least_db = max(0.0, -report.worst_margin_db)
            self.proof = self._prove_infeasible(x)
            status = "infeasible" if self.proof.proven else "not_found"
            binding = outcome.binding_specs(report)
            message = outcome.no_design_message(least_db, self.lv_sampled, self.lv_converged, len(self.rounds),
                                                self.proof)
        elif self.ending is Ending.INTERRUPTED:
            status, message = "interrupted", self.interrupt_message
        elif report.verified:
            status, message = "verified", ""
        elif mode == "design" and _goal_met(report, "design"):
            status = "met_at_design_frequencies"
            message = ("met at the design frequencies with every checked member closed-loop stable (design "
                       "mode); not verified on the dense range: " + report.verdict_summary.split(": ", 1)[-1])
        else:
            status = "not_verified"
            message = outcome.why_not_verified(report, self._why_stopped())
        if ex.time_left() <= 0 and status not in ("verified", "met_at_design_frequencies", "interrupted"):
            binding, least_db = [], None  # a time-out proves nothing about feasibility
            status, message = "time_limit", ("time limit reached before a verified design was found; raise "
                                             "--max-seconds (solve.max_seconds)")
        if status == "not_verified" and ex.last_status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            message += f" (last Ipopt status: {ex.last_status})"
        return status, message, binding, least_db

    def _why_stopped(self) -> str:
        if len(self.rounds) >= self.opts.max_rounds:
            return f"after the round limit (solve.max_rounds = {self.opts.max_rounds})"
        if self.stalled:
            return "the checker's critical points are already sampled and the optimizer's design still misses them"
        return "the last re-solve found no design that meets the samples"

    def _prove_infeasible(self, x: np.ndarray) -> Proof:
        """Interval branch and bound on the samples that bind the least-violation design ``x``."""
        scaling = self.exchange.scaling
        return prove_infeasible(self.exchange.samples.proof_sets(x), scaling,
                                max_enclosures=PROOF_WORK // max(len(scaling.names), 1), max_seconds=PROOF_SECONDS)


def _goal_met(report: CheckReport, mode: str) -> bool:
    """The round's goal: verified (dense), or met at the design frequencies and stable (design)."""
    if mode == "design":
        return report.design_frequency_verdict and report.stable and report.stability.nyquist_agrees
    return report.verified


def _goal_margin(report: CheckReport, mode: str) -> float:
    """The worst margin the mode's goal judges (dB)."""
    return report.design_frequency_margin_db if mode == "design" else report.worst_margin_db
