"""The optimizer: the paper's optimum, infeasibility of the PI law alone, determinism, fixed tunables."""

import copy
import json
import os

import pytest

import qftopt
from qftopt.common.output import to_json_text
from qftopt.spec.members import design_members
from servo_spec import SMALL

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))



@pytest.fixture(scope="module")
def paper_result():
    # as a new user solves it: the reference designs only compared, never used as starts
    return qftopt.solve(os.path.join(ROOT, "specs", "paper.yaml"), reference_starts=False)


def test_paper_optimum_is_verified_and_clearly_cheaper(paper_result):
    r = paper_result
    assert r.status == "verified" and r.verified and r.stable
    assert r.report.stability.nyquist_agrees
    # Measured 14.5588 V/m (qftopt solve specs/paper.yaml), 27 % below the hand design's
    # 20 V/m (paper, Sec. III-B); bench/scan_global.py finds no design below 14.5588 V/m
    # (docs/global_optimality.md), and its local solves from 6 regions end at 14.5588 V/m or at
    # a worse local optimum (21.11 V/m). rel 1e-4 (0.0015 V/m) is Ipopt's convergence on the
    # final samples, far from any other answer.
    assert r.design["Kp"] == pytest.approx(14.5588, rel=1e-4)
    assert r.objective == pytest.approx(r.design["Kp"])
    for name, t in qftopt.load_spec(os.path.join(ROOT, "specs", "paper.yaml")).tunables.items():
        assert t.min <= r.design[name] <= t.max


def test_paper_comparison_is_like_for_like(paper_result):
    hand_report, hand_objective = paper_result.references["hand"]
    assert hand_report.verified and hand_objective == 20.0
    assert not paper_result.references["pi_only"][0].verified
    # the same checker settings: the design members and as many random ones (the optimum's drawn
    # with a seed the optimizer never saw) on the same grid; each design's worst-case search adds
    # the few members it reaches
    for setting in ("random_members", "grid_points", "tolerance_db"):
        assert getattr(paper_result.report, setting) == getattr(hand_report, setting)
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "paper.yaml"))
    sampled = len(design_members(spec)) + hand_report.random_members * len(spec.scenario_names)
    for report in (paper_result.report, hand_report):
        assert sampled <= report.members_checked <= sampled + 10


def test_paper_json_content(paper_result):
    data = json.loads(to_json_text(paper_result.to_dict()))
    assert set(data) >= {"design", "objective", "verified", "stable", "rounds", "specs", "reference_designs",
                         "solve_seconds"}
    assert data["verified"] is True
    assert data["reference_designs"]["hand"] == {"objective": 20.0, "verified": True, "stable": True,
                                                 "worst_margin_db": pytest.approx(0.062, abs=0.01)}
    assert len(data["rounds"]) >= 1 and data["rounds"][-1]["verified"] is True


def test_a_near_miss_goes_straight_to_the_verdict(paper_result):
    # Every round judged by a quick check that missed by at most NEAR_MISS_TOLERANCES checker
    # tolerances is followed by the spec's own checker settings (the full member count), and
    # the run ends with a full, verified check. On the paper: quick -0.763 dB, quick -0.085 dB
    # (a near miss), then the verdict (measured: 3 rounds; 4 with another quick check first).
    from qftopt.synthesis.rounds import NEAR_MISS_TOLERANCES

    rounds = paper_result.rounds
    full = rounds[-1]["members_checked"]
    tol = paper_result.report.tolerance_db
    near = [i for i, e in enumerate(rounds[:-1])
            if not e["verified"] and e["members_checked"] < full and e["worst_margin_db"] >= -NEAR_MISS_TOLERANCES * tol]
    assert near, "the paper's rounds include a near miss"
    for i in near:
        assert rounds[i + 1]["members_checked"] == full
    assert rounds[-1]["verified"] and full == paper_result.report.members_checked


@pytest.mark.slow
def test_pi_law_alone_meets_no_design():
    # The paper (Sec. III-A, V): a PI law alone cannot meet (11), (12) and (14) together. The
    # interval branch and bound does not close the 0.451 dB gap within its budget (measured:
    # 1996 of 4585 boxes left), so the answer is "no design found", not a proven "infeasible".
    r = qftopt.solve(os.path.join(ROOT, "specs", "paper_pi_only.yaml"))
    assert r.status == "not_found" and not r.verified
    assert "not a proof that none exists" in r.message
    assert r.design["K_PL"] == 0.0  # fixed tunable kept
    # Measured least violation 0.451 dB (docs/benchmarks.md, README); the checker's worst margin
    # on that design is its negative. abs 0.005 dB: half the checker's tolerance of 0.01 dB.
    assert r.least_violation_db == pytest.approx(0.451, abs=0.005)
    assert r.least_violation_db == pytest.approx(-r.report.worst_margin_db, abs=1e-9)
    assert r.binding and {b["spec"] for b in r.binding} <= {"robust_stability", "disturbance", "tracking_spread"}
    assert all("omega" in b and "member" in b for b in r.binding)


def test_small_problem_is_solved_and_verified():
    r = qftopt.solve(SMALL)
    assert r.verified
    assert r.design["Kp"] < 5  # the reference guess (Kp = 5) is not verified and costs more
    assert not r.references["guess"][0].verified
    # The optimum is on the boundary: some spec binds within the checker tolerance.
    assert min(s.worst_margin_db for s in r.report.specs) < 0.05


def _without_timings(result) -> str:
    data = result.to_dict()
    data.pop("solve_seconds")
    for entry in data["rounds"]:
        entry.pop("seconds")
    return to_json_text(data)


def test_same_spec_and_seed_give_the_same_answer():
    a = qftopt.solve(SMALL, seed=3)
    b = qftopt.solve(SMALL, seed=3)
    assert _without_timings(a) == _without_timings(b)


def test_fixed_tunable_stays_fixed():
    # With Ki held at 0.2 the problem becomes slightly infeasible (measured least violation
    # 0.012 dB): the fixed value must survive the least-violation path too.
    spec = copy.deepcopy(SMALL)
    spec["tunables"]["Ki"]["fixed"] = 0.2
    spec["reference_designs"]["guess"] = {"Kp": 5}
    r = qftopt.solve(spec)
    assert r.design["Ki"] == 0.2
    assert r.status in ("verified", "not_found", "infeasible")
    assert r.rounds and all(entry["design"]["Ki"] == 0.2 for entry in r.rounds)


def test_all_fixed_is_a_spec_error():
    spec = copy.deepcopy(SMALL)
    spec["tunables"]["Kp"]["fixed"] = 2.0
    spec["tunables"]["Ki"]["fixed"] = 2.0
    spec["reference_designs"] = {}
    with pytest.raises(qftopt.SpecError, match="nothing to optimize"):
        qftopt.solve(spec)


def test_unknown_solve_option_is_a_spec_error():
    with pytest.raises(qftopt.SpecError, match="unknown solve option"):
        qftopt.solve(SMALL, stars=3)


def test_blas_runs_single_threaded_inside_solve_and_is_restored(paper_spec):
    # qftopt parallelizes by processes; OpenBLAS threads would only compete with the worker
    # (measured: median solve 2.77 s with one thread vs 3.61 s with two, qftopt/common/threads.py).
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas_threads():
        return [lib["num_threads"] for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"]

    before = blas_threads()
    inside = []
    qftopt.solve(paper_spec, starts=0, max_rounds=1, parallel=False,
                 progress=lambda entry: inside.append(blas_threads()))
    assert inside and all(n == 1 for seen in inside for n in seen)
    assert blas_threads() == before
