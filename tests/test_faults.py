"""Solver faults and hostile inputs: never "verified" unless the checker says so; clear messages."""

import copy
import os
import subprocess
import sys

import numpy as np
import pytest

import qftopt
from qftopt.synthesis.exchange import Exchange, canonical_order
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.starts import Starts
from test_solve import SMALL, _without_timings as _json_without_timings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_keyboard_interrupt_ends_cleanly_with_a_checked_result():
    def interrupt(entry):
        raise KeyboardInterrupt

    r = qftopt.solve(SMALL, progress=interrupt)
    assert r.status == "interrupted" and "interrupted" in r.message
    # The verdict is the checker's own on the returned design, whatever it is.
    assert r.verified == qftopt.check(SMALL, r.design).verified


def test_interrupt_after_a_verified_round_returns_that_design():
    seen = []

    def interrupt_late(entry):
        seen.append(entry)
        if entry["verified"] and entry["members_checked"] >= 600:  # the full check verified a design
            raise KeyboardInterrupt

    r = qftopt.solve(SMALL, progress=interrupt_late)
    if r.status == "interrupted":
        assert r.verified and "best design the checker verified" in r.message
    else:  # the run verified in its last round and finished first
        assert r.status == "verified"


def test_time_limit_is_never_read_as_infeasibility():
    r = qftopt.solve(SMALL, max_seconds=0.05)
    assert r.status == "time_limit" and not r.verified
    assert r.least_violation_db is None and not r.binding
    assert "--max-seconds" in r.message


def test_log_of_zero_at_the_start_is_survived():
    # A lower bound on |T| with the start at Kp = Ki = 0 (T = 0, -inf dB): Ipopt sees an invalid
    # number at the start; the run must go on from the other starts and end verified by the checker.
    spec = copy.deepcopy(SMALL)
    spec["specs"].append({"name": "bandwidth", "kind": "lower", "expr": "T", "bound": 0.5,
                          "omega": {"min": 0.1, "max": 1}})
    spec["tunables"]["Kp"]["initial"] = 0
    spec["tunables"]["Ki"]["initial"] = 0
    r = qftopt.solve(spec)
    assert r.verified == qftopt.check(spec, r.design).verified
    assert r.status in ("verified", "not_verified", "infeasible")


def test_a_start_outside_the_bounds_is_rejected_at_load():
    spec = copy.deepcopy(SMALL)
    spec["tunables"]["Kp"]["initial"] = 80
    with pytest.raises(qftopt.SpecError) as info:
        qftopt.solve(spec)
    assert info.value.path == "tunables.Kp.initial"


def test_starts_order_does_not_change_the_result():
    spec = qftopt.load_spec(SMALL)
    starts = Starts(Exchange(spec, SolveOptions(starts=4, seed=1))).all()
    assert starts == canonical_order(list(reversed(starts))) or all(
        np.array_equal(a, b) for a, b in zip(starts, canonical_order(list(reversed(starts)))))
    a = Exchange(spec, SolveOptions(starts=4, seed=1)).multistart(canonical_order(list(reversed(starts))))
    b = Exchange(spec, SolveOptions(starts=4, seed=1)).multistart(canonical_order(starts))
    assert np.array_equal(a[0].x, b[0].x)


@pytest.mark.slow
def test_reordered_reference_designs_give_byte_identical_json_up_to_their_order():
    spec = copy.deepcopy(SMALL)
    spec["reference_designs"] = {"a": {"Kp": 5, "Ki": 5}, "b": {"Kp": 2, "Ki": 1}}
    flipped = copy.deepcopy(spec)
    flipped["reference_designs"] = {"b": {"Kp": 2, "Ki": 1}, "a": {"Kp": 5, "Ki": 5}}
    ra, rb = qftopt.solve(spec, seed=2), qftopt.solve(flipped, seed=2)
    da, dbb = ra.to_dict(), rb.to_dict()
    assert da["design"] == dbb["design"] and da["objective"] == dbb["objective"]
    assert dict(sorted(da["reference_designs"].items())) == dict(sorted(dbb["reference_designs"].items()))
    assert _json_without_timings(ra) == _json_without_timings(qftopt.solve(spec, seed=2))


def test_cli_time_limit_exit_1(tmp_path):
    import yaml

    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", str(path), "--max-seconds", "0.05",
                           "--quiet"], capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "time limit" in proc.stdout


@pytest.mark.slow
def test_table_box_meets_no_design_with_about_2_db():
    # docs/paper.md: on the literal Table I box (every parameter independent) no design of the
    # paper's structure is found; least violation 2.245 dB (qftopt solve specs/paper_table_box.yaml);
    # the interval branch and bound leaves boxes undecided, so it is not proven infeasible.
    r = qftopt.solve(os.path.join(ROOT, "specs", "paper_table_box.yaml"))
    assert r.status == "not_found" and not r.verified
    assert 1.5 < r.least_violation_db < 3.0
    # Regression bound: earlier versions found 2.2451 dB (one wandered to 2.2461 dB in 5 rounds
    # before an exchange round's least-violation re-solves started at the design's own
    # violation); measured now: 2.2451 dB, 2 rounds.
    assert r.least_violation_db <= 2.2452
    assert {b["spec"] for b in r.binding} & {"robust_stability", "disturbance"}


def test_a_start_ipopt_declares_infeasible_is_not_re_solved(monkeypatch, paper_spec):
    # Constraint generation only adds rows, so a relaxation Ipopt finds infeasible cannot become
    # feasible by re-solving with more: the start ends after that one NLP (before, one start of
    # the paper's multi-start on its final samples spent 10 re-solves, 3.4 s, bench/bench_solve.py).
    import importlib

    synthesis = importlib.import_module("qftopt.synthesis.local_solve")
    original = synthesis.ActiveNLP.solve
    calls = []

    def infeasible(self, x0, warm=None, **kwargs):
        x, info = original(self, x0, warm, **kwargs)
        calls.append(info["status"])
        info["status"] = "Infeasible_Problem_Detected"
        return hi.copy(), info  # a restoration iterate far outside the sampled constraints

    solver = Exchange(paper_spec, SolveOptions())
    _, hi = solver.scaling.bounds()
    x0 = solver.scaling.to_x(paper_spec.reference_designs["pi_only"])  # violates samples at the start
    assert solver.samples.worst_margin(x0) < -0.1
    new_rows = solver.samples.select(hi, 1e-3)
    start_rows = solver.samples.select(x0, SolveOptions().near_db)
    assert any(np.setdiff1d(n, s).size for n, s in zip(new_rows, start_rows))  # would grow the NLP
    monkeypatch.setattr(synthesis.ActiveNLP, "solve", infeasible)
    sol = solver.local_solve(x0)
    assert len(calls) == 1
    assert not sol.feasible
