"""Budgets that decide an answer count work, not seconds: the same answer on a slow machine.

A machine loaded by other jobs is, to the code, a clock that runs fast against the work done.
These tests replace the clock of the modules that keep a budget by one that advances a fixed
step at every reading (deterministic: no real timing enters), and compare the answers.
"""

import copy

import pytest

import qftopt
from qftopt.certify import run as certify_run
from qftopt.spec.format import CertifySettings
from qftopt.synthesis import certified
from qftopt.synthesis import infeasibility as inf
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions
from servo_spec import SMALL
from test_infeasibility import _pi_spec


class SteppingClock:
    """``time`` for a module: ``perf_counter`` advances ``step`` seconds at every reading."""

    def __init__(self, step: float):
        self.step, self.now = step, 0.0

    def perf_counter(self) -> float:
        self.now += self.step
        return self.now


def _without_timings(result) -> dict:
    """The result's JSON without its seconds (every ``seconds`` and ``solve_seconds``)."""
    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in ("seconds", "solve_seconds")}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    return strip(result.to_dict())


def _proof(monkeypatch, step: float, max_seconds: float):
    spec = qftopt.load_spec(_pi_spec(1.5, 1.5))  # feasible: the proof can only run out of budget
    exchange = Exchange(spec, SolveOptions(reference_starts=False))
    monkeypatch.setattr(inf, "time", SteppingClock(step))
    return inf.prove_infeasible(exchange.samples.sets, exchange.scaling, max_enclosures=20_000,
                                max_seconds=max_seconds)


def test_the_proof_ends_on_its_work_budget_whatever_the_clock(monkeypatch):
    still = _proof(monkeypatch, 0.0, 60.0)
    loaded = _proof(monkeypatch, 1.0, 60.0)  # a second passes between two batches
    assert not still.proven and not still.timed_out and still.enclosures >= 20_000
    assert (loaded.boxes, loaded.open_boxes, loaded.enclosures, loaded.timed_out) == \
        (still.boxes, still.open_boxes, still.enclosures, False)


def test_the_proofs_safety_limit_is_reported_when_it_bites(monkeypatch):
    still = _proof(monkeypatch, 0.0, 60.0)
    slow = _proof(monkeypatch, 25.0, 60.0)  # the limit passes before the budget is spent
    assert slow.timed_out and not slow.proven and slow.max_seconds == 60.0
    assert slow.boxes < still.boxes


def _certified_servo(monkeypatch, step: float, max_seconds: float = 300.0):
    spec = qftopt.load_spec(copy.deepcopy(SMALL))
    for module in (certify_run, certified):
        monkeypatch.setattr(module, "time", SteppingClock(step))
    settings = CertifySettings(executor="serial", max_seconds=max_seconds)
    return qftopt.solve(spec, certify=True, certify_settings=settings, parallel=False)


@pytest.mark.slow
def test_certified_synthesis_gives_the_same_json_on_a_slow_clock(monkeypatch):
    still = _certified_servo(monkeypatch, 0.0)
    loaded = _certified_servo(monkeypatch, 2.0)
    assert still.status == "certified"
    assert not any(r["stopped_by_time_limit"] for r in loaded.certification_rounds)
    assert _without_timings(loaded) == _without_timings(still)


@pytest.mark.slow
def test_certified_synthesis_says_when_its_safety_limit_ended_it(monkeypatch):
    r = _certified_servo(monkeypatch, 50.0, max_seconds=120.0)
    assert r.status == "undecided" and r.certification_rounds[0]["stopped_by_time_limit"]
    assert "safety limit certify.max_seconds = 120 s" in r.message


@pytest.mark.parametrize("boxes", [0, 2.5, "many"])
def test_a_certification_budget_that_is_not_a_whole_number_of_boxes_is_a_spec_error(boxes):
    with pytest.raises(qftopt.SpecError) as info:
        qftopt.solve(SMALL, certify=True, certify_boxes=boxes)
    assert info.value.path == "solve.certify_boxes"
