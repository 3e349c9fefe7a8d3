"""The exchange rounds as a strategy: their transitions on a stub engine and a stub checker.

The problem of the stubs is one tunable ``k`` with objective ``k``. The checker's verdict (the
spec's own settings) asks ``k ≥ TRUE_K`` (margin ``k − TRUE_K`` dB); its quick check, which sees
fewer members, asks only ``k ≥ QUICK_K``. The engine's samples know a lower bound on ``k``
that each ``add_critical`` raises along a script; a local solve returns that bound (the
sampled optimum). So every path through :class:`~qftopt.synthesis.rounds.Rounds` is known by
hand, and these tests run in milliseconds.
"""

from dataclasses import dataclass, field

import numpy as np
import pytest

import qftopt
from qftopt.synthesis import rounds as rd
from qftopt.synthesis.infeasibility import Proof
from qftopt.synthesis.local_solve import LocalSolution
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.starts import NoStabilizer
from test_solve import SMALL

TRUE_K, QUICK_K, TOL = 2.0, 1.9, 0.01


@dataclass
class StubStability:
    stable: bool = True
    nyquist_agrees: bool = True
    unstable_members: list = field(default_factory=list)
    undecided_count: int = 0
    unstable_count: int = 0
    members_checked: int = 10
    max_real_pole: float = -1.0
    disagreements: list = field(default_factory=list)


@dataclass
class StubReport:
    design: dict
    worst_margin_db: float
    seed: int
    random_members: int
    tolerance_db: float = TOL
    members_checked: int = 10
    stability: StubStability = field(default_factory=StubStability)
    specs: list = field(default_factory=list)
    margins: dict | None = None
    verdict_summary: str = "stub: stub"

    @property
    def verified(self):
        return self.worst_margin_db >= -self.tolerance_db

    stable = True
    design_frequency_verdict = property(lambda self: self.verified)
    design_frequency_margin_db = property(lambda self: self.worst_margin_db)


class StubChecker:
    """The checker: the quick settings (fewer random members) ask ``k ≥ QUICK_K``, the verdict
    ``k ≥ TRUE_K``; ``interrupt_at`` raises KeyboardInterrupt at that call (1-based)."""

    def __init__(self, full_members: int, interrupt_at: int | None = None):
        assert full_members > SolveOptions().round_random_members  # the quick check sees fewer
        self.full_members, self.interrupt_at = full_members, interrupt_at
        self.calls = []

    def __call__(self, spec, design, settings):
        self.calls.append(settings)
        if self.interrupt_at is not None and len(self.calls) >= self.interrupt_at:
            raise KeyboardInterrupt
        limit = TRUE_K if settings.random_members >= self.full_members else QUICK_K
        return StubReport(dict(design), design["k"] - limit, settings.seed, settings.random_members)


class StubScaling:
    names = ["k"]

    def to_design(self, x):
        return {"k": float(np.asarray(x, dtype=float).ravel()[0])}

    def to_x(self, design):
        return np.array([design["k"]], dtype=float)


class StubSamples:
    def __init__(self):
        self.family = list(range(3))
        self.candidates = 3


class StubExchange:
    """Samples that know ``k ≥ known``; ``script`` gives the next bound at each add_critical
    (exhausted: nothing new, 0 added). ``feasible=False``: no design meets the samples."""

    def __init__(self, script, known=1.0, feasible=True, time_left=np.inf):
        self.script, self.known, self.feasible = list(script), known, feasible
        self.scaling, self.samples = StubScaling(), StubSamples()
        self.reference_designs, self.last_size, self.iterations, self.last_status = {}, {}, 0, "Solve_Succeeded"
        self.t0, self._time_left = 0.0, time_left
        self.solves = []

    def objective(self, x):
        return float(np.asarray(x).ravel()[0])

    def time_left(self):
        return self._time_left

    def initial_design(self):
        return {"k": 1.0}

    def _solution(self, least_violation):
        x = np.array([self.known])
        t = (0.5 if not self.feasible else -0.1) if least_violation else None
        return LocalSolution(x=x, objective=self.known, feasible=self.feasible, worst_sample_margin_db=0.0,
                             stability_row=1.0, t=t, status="Solve_Succeeded", iterations=1)

    def local_solve(self, x0, least_violation=False, shared=None, refine=False, t_floor=-np.inf,
                    feasibility_first=False):
        self.solves.append(("local", least_violation, feasibility_first))
        return self._solution(least_violation)

    def multistart(self, starts, least_violation=False, share=True):
        self.solves.append(("multistart", least_violation, len(starts)))
        return [self._solution(least_violation)]

    def add_critical(self, report, threshold_db, mode="dense"):
        if not self.script:
            return 0
        self.known = self.script.pop(0)
        return 1


class StubStarts:
    def __init__(self, error=None, second_pass=()):
        self.error, self.screen, self.nyquist_missed = error, None, None
        self.second_pass = [LocalSolution(x=np.array([k]), objective=k, feasible=True, worst_sample_margin_db=0.0,
                                          stability_row=1.0) for k in second_pass]

    def stable(self):
        if self.error is not None:
            raise self.error
        return [np.array([1.0])]


class NoReferences:
    def result(self):
        return {}


@pytest.fixture(scope="module")
def spec():
    # the spec gives the checker settings (seed, random members, tolerance); the stubs the rest
    return qftopt.load_spec({k: v for k, v in SMALL.items() if k != "reference_designs"})


def _rounds(spec, exchange, starts=None, interrupt_at=None, **options):
    checker = StubChecker(spec.check.random_members, interrupt_at)
    opts = SolveOptions(parallel=False, **options)
    return rd.Rounds(spec, opts, exchange=exchange, starts=starts or StubStarts(), checker=checker,
                     references=NoReferences())


def _trace(run):
    return [(e["design"]["k"], e["verified"]) for e in run.rounds]


def test_a_quick_pass_goes_to_the_verdict_and_a_far_miss_back_to_a_quick_check(spec):
    # k = 1 fails the quick check by 0.9 dB (far): critical points, re-solve at 1.9, quick check
    # again; met there, so the verdict (fails by 0.1 dB: a near miss) adds its points; the
    # re-solve at 2.0 is judged by the verdict directly, met, polished without gain: the answer.
    run = _rounds(spec, StubExchange([1.9, 2.0]))
    result = run.run()
    assert _trace(run) == [(1.0, False), (1.9, True), (1.9, False), (2.0, True)]
    quick, verdict = run.quick.random_members, spec.check.random_members
    assert [s.random_members for s in run.checker.calls] == [quick, quick, verdict, verdict]
    assert result.status == "verified" and result.objective == pytest.approx(TRUE_K, abs=0)
    assert result.report is run.verdicts[-1]


def test_the_verdict_draws_a_seed_no_exchanged_check_used(spec):
    run = _rounds(spec, StubExchange([1.9, 2.0]))
    result = run.run()
    # the quick check's seed (the spec's, 0) and the failed verdict's (1) entered the exchange
    assert run.used_seeds == {spec.check.seed, spec.check.seed + 1}
    assert result.report.seed == spec.check.seed + 2


def test_a_near_miss_skips_the_quick_check(spec):
    # the quick check misses by 5 tolerances (within NEAR_MISS_TOLERANCES): the re-solve that
    # adds its points goes straight to the verdict
    run = _rounds(spec, StubExchange([2.0], known=QUICK_K - 5 * TOL))
    result = run.run()
    assert _trace(run) == [(QUICK_K - 5 * TOL, False), (2.0, True)]
    assert run.checker.calls[1].random_members == spec.check.random_members
    assert result.status == "verified"


def test_critical_points_already_sampled_end_the_rounds_as_not_verified(spec):
    run = _rounds(spec, StubExchange([1.9]))  # the verdict's points add nothing new
    result = run.run()
    assert _trace(run) == [(1.0, False), (1.9, True), (1.9, False)]
    assert run.stalled and result.status == "not_verified"
    assert "already sampled" in result.message


def test_the_round_limit_ends_the_rounds(spec):
    run = _rounds(spec, StubExchange([1.2, 1.4, 1.6, 1.8, 1.9, 2.0]), max_rounds=3)
    result = run.run()
    assert len(run.rounds) == 3 and result.status == "not_verified"
    assert "round limit (solve.max_rounds = 3)" in result.message


def test_a_polish_that_lowers_the_objective_goes_on_and_the_best_accepted_design_is_the_answer(spec):
    class Slack(StubExchange):
        # the first local solve after acceptance lands on a cheaper design that still passes
        def local_solve(self, x0, *args, **kwargs):
            sol = super().local_solve(x0, *args, **kwargs)
            if float(x0[0]) > 2.5:
                sol.x, sol.objective = np.array([2.2]), 2.2
            return sol

    ex = Slack([], known=3.0)
    run = _rounds(spec, ex)
    result = run.run()
    assert _trace(run) == [(3.0, True), (3.0, True), (2.2, True), (2.2, True)]
    assert result.objective == pytest.approx(2.2, abs=0) and result.status == "verified"


def test_no_feasible_start_goes_through_feasibility_to_least_violation(spec, monkeypatch):
    monkeypatch.setattr(rd, "prove_infeasible", lambda sets, scaling, **kw: Proof(False, None, 7, 3, 0))
    ex = StubExchange([], feasible=False)
    ex.samples.proof_sets = lambda x: []
    run = _rounds(spec, ex)
    result = run.run()
    assert run.ending is rd.Ending.NO_DESIGN
    assert [s[:2] for s in ex.solves[:2]] == [("multistart", False), ("multistart", True)]
    assert result.status == "not_found" and "3 of 10 boxes undecided" in result.message
    # the least violation the spec's own check measures at the least-violation design k = 1
    assert result.least_violation_db == pytest.approx(TRUE_K - 1.0, abs=0)


def test_a_proof_makes_the_least_violation_infeasible(spec, monkeypatch):
    monkeypatch.setattr(rd, "prove_infeasible", lambda sets, scaling, **kw: Proof(True, 0.25, 9, 0, 4))
    ex = StubExchange([], feasible=False)
    ex.samples.proof_sets = lambda x: []
    result = _rounds(spec, ex).run()
    assert result.status == "infeasible" and "at least 0.25 dB" in result.message


def test_no_stabilizer_is_not_found_without_a_fixed_pole(spec):
    err = NoStabilizer(None, np.array([1.5]), -0.3)
    result = _rounds(spec, StubExchange([]), starts=StubStarts(err)).run()
    assert result.status == "not_found" and result.design == {"k": 1.5}
    assert "best degree reached is -0.3 1/s" in result.message
    assert result.binding[0]["spec"] == "stability"


def test_an_interrupt_returns_the_best_verified_design(spec):
    # calls: quick 1.0 (fail), quick 1.9, verdict 1.9 (fail), verdict 2.0 (pass), then the
    # polish lands on 1.95: the interrupt comes at its quick check, the 5th call
    class Cheaper(StubExchange):
        def local_solve(self, x0, *args, **kwargs):
            sol = super().local_solve(x0, *args, **kwargs)
            if float(x0[0]) == 2.0:
                sol.x, sol.objective = np.array([1.95]), 1.95
            return sol

    run = _rounds(spec, Cheaper([1.9, 2.0]), interrupt_at=5)
    run.search()
    assert run.ending is rd.Ending.INTERRUPTED and run.x[0] == 2.0
    result = run.result()  # the verdict on 2.0 is the report kept: no further check
    assert len(run.checker.calls) == 5
    assert result.status == "interrupted" and "best design the checker verified" in result.message


def test_a_time_out_is_reported_as_such_and_never_as_a_verdict(spec):
    result = _rounds(spec, StubExchange([1.9], time_left=0.0)).run()
    # the first quick check fails, and the rounds stop on the clock
    assert result.status == "time_limit" and result.binding == [] and result.least_violation_db is None


class SecondBasin(StubChecker):
    """The verdict also accepts 1.2 ≤ k ≤ 1.5 (a cheaper basin the first search never reaches)."""

    def __call__(self, spec, design, settings):
        report = super().__call__(spec, design, settings)
        k = design["k"]
        report.worst_margin_db = max(report.worst_margin_db, min(k - 1.2, 1.5 - k))
        return report


class FromAnywhere(StubExchange):
    """A local solve from 1.2 ≤ k < 1.8 stays where it starts (in the second basin where that is)."""

    def local_solve(self, x0, *args, **kwargs):
        sol = super().local_solve(x0, *args, **kwargs)
        if 1.2 <= float(x0[0]) < 1.8:
            sol.x, sol.objective = np.array([float(x0[0])]), float(x0[0])
        return sol


def test_a_cheaper_minimum_of_the_global_phase_gets_a_second_pass_and_wins(spec):
    run = _rounds(spec, FromAnywhere([1.9, 2.0]), starts=StubStarts(second_pass=[1.3]))
    run.checker = SecondBasin(spec.check.random_members)
    result = run.run()
    assert result.status == "verified" and result.objective == pytest.approx(1.3, abs=0)
    assert result.report.design == {"k": 1.3}


def test_a_second_pass_never_raises_the_answer(spec):
    # 1.7 is cheaper than 2.0 but fails the verdict (no basin there): the answer stays 2.0;
    # 2.5 is not cheaper and is not tried
    run = _rounds(spec, FromAnywhere([1.9, 2.0]), starts=StubStarts(second_pass=[1.7, 2.5]))
    result = run.run()
    assert result.status == "verified" and result.objective == pytest.approx(2.0, abs=0)
    assert result.report.design == {"k": 2.0}
    assert all(e["design"]["k"] != 2.5 for e in run.rounds)

