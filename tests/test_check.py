"""The checker's verdicts on the paper's reference designs and on a family it must catch out."""

import dataclasses
import importlib

import numpy as np
import pytest

import qftopt
from qftopt.spec.format import CheckSettings


def margins(report):
    return {s.name: s.worst_margin_db for s in report.specs}


def test_hand_design_is_verified(paper_reports):
    # Reference values (this checker's definition of the paper's specs, docs/paper.md):
    # (11) +0.34 dB, (14) about +0.38 dB, spread +0.06 dB. Our worst-case search finds a slightly worse (14) member inside the volume
    # range (+0.36 dB), so (14) is compared at 0.03 dB.
    r = paper_reports["hand"]
    m = margins(r)
    assert r.verified and r.stable
    assert m["robust_stability"] == pytest.approx(0.34, abs=0.01)
    assert m["disturbance"] == pytest.approx(0.37, abs=0.03)
    assert m["tracking_spread"] == pytest.approx(0.06, abs=0.01)
    assert r.stability.nyquist_agrees


def test_pi_only_fails_disturbance_near_38_rad_s(paper_reports):
    # The paper's Sec. III-B: the PI-only design misses (14) between B(35) and B(45); here by about
    # 1.3 dB near 38 rad/s, and (11) by ~0.1 dB.
    r = paper_reports["pi_only"]
    d = next(s for s in r.specs if s.name == "disturbance")
    rs = next(s for s in r.specs if s.name == "robust_stability")
    assert not r.verified and r.stable
    assert d.worst_margin_db == pytest.approx(-1.3, abs=0.05)
    assert 35 <= d.omega <= 42
    assert rs.worst_margin_db == pytest.approx(-0.1, abs=0.02)


def test_hand_iteration1_fails_11_and_14(paper_reports):
    r = paper_reports["hand_iteration1"]
    m = margins(r)
    assert not r.verified
    assert m["robust_stability"] < -0.01 and m["disturbance"] < -0.01


def test_worst_member_is_inside_the_volume_range(paper_spec):
    # docs/paper.md: the pneumatic stiffness is lowest at V1o = V2o, inside the range; the PI-only
    # disturbance peak binds there, so vertices alone overstate the margin.
    pi = paper_spec.reference_designs["pi_only"]
    vertices_only = qftopt.check(paper_spec, pi, CheckSettings(random_members=0, worst_case_search=False))
    full = qftopt.check(paper_spec, pi)
    v = next(s for s in vertices_only.specs if s.name == "disturbance").worst_margin_db
    f = next(s for s in full.specs if s.name == "disturbance")
    assert f.worst_margin_db < v - 0.05
    assert 1.32e-4 < f.member["V1o"] < 3.96e-4


def test_refinement_finds_peaks_between_grid_points(paper_spec):
    # A coarse dense grid (10 points/decade) with refinement must land within 0.01 dB of the
    # 200 points/decade result: the 1-D search recovers the peak between grid points.
    pi = paper_spec.reference_designs["pi_only"]
    base = CheckSettings(random_members=0, worst_case_search=False)
    fine = qftopt.check(paper_spec, pi, base)
    coarse = qftopt.check(paper_spec, pi, dataclasses.replace(base, points_per_decade=10))
    for a, b in zip(fine.specs, coarse.specs):
        assert b.worst_margin_db == pytest.approx(a.worst_margin_db, abs=0.01)


UNSTABLE = {
    # L = Kc*g*K/(s+1)^3 is closed-loop unstable for Kc*g*K > 8 (Routh: (s+1)^3 + 8 has roots on
    # the jw axis). Operating point "high" has g = 10, so with Kc = 1 all its members (g*K in
    # [10, 20]) are unstable, yet |T| <= (gK/8)/(gK/8 - 1) <= 5 on the axis: a magnitude-only
    # check would pass it. Operating point "low" (g*K in [1, 2]) is stable.
    "parameters": {"K": {"min": 1, "max": 2}},
    "scenarios": {"low": {"g": 1}, "high": {"g": 10}},
    "tunables": {"Kc": {"min": 0, "max": 2}},
    "blocks": {"P": "g*K/(s + 1)**3", "L": "Kc*P", "T": "L/(1 + L)"},
    "specs": [{"name": "peak", "kind": "upper", "expr": "T", "bound": 10,
               "omega": {"min": 0.01, "max": 100}}],
    "objective": "Kc",
    "check": {"random_members": 200},
}


def test_unstable_members_are_reported_although_magnitudes_pass():
    r = qftopt.check(UNSTABLE, {"Kc": 1.0})
    assert r.specs[0].worst_margin_db > 0  # every magnitude meets the bound
    assert not r.stable and not r.verified
    assert r.stability.unstable_count > 0
    worst = r.stability.unstable_members[0]
    assert worst["member"]["scenario"] == "high"
    assert worst["max_real_pole"] > 0
    assert r.stability.unstable_count == r.members_checked // 2  # exactly the "high" half
    assert r.stability.nyquist_agrees  # the frequency-response count sees the same RHP poles
    ok = qftopt.check(UNSTABLE, {"Kc": 0.3})  # 0.3*20 = 6 < 8: stable for all members
    assert ok.stable and ok.verified


def test_report_json_content(paper_reports):
    d = paper_reports["hand"].to_dict()
    assert set(d) >= {"design", "verified", "stable", "specs"}
    assert set(d["specs"][0]) >= {"name", "worst_margin_db", "omega", "member"}
    assert d["design"]["Kp"] == 20.0
    assert np.isfinite(d["worst_margin_db"])


def test_checker_never_imports_casadi():
    # design.md: the checker is the second opinion; it must not share the optimizer's CasADi code.
    import subprocess
    import sys

    code = ("import sys, qftopt; from test_check import UNSTABLE; qftopt.check(UNSTABLE, {'Kc': 0.3}); "
            "print('casadi' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=__import__("os").path.dirname(__file__))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


RESONANT = {
    # Lightly damped pairs, zeta = +-0.001: the phase turns by pi within ~1e-3 decade of wn,
    # far finer than the 10 points/decade sweep. The exact poles say 0 (damped) or 2 (negative
    # damping) right-half-plane poles; the frequency-response count must find the same.
    "parameters": {"wn": {"min": 5, "max": 50}},
    "scenarios": {"damped": {"z": 0.001}, "negative": {"z": -0.001}},
    "tunables": {"Kc": {"min": 0.1, "max": 2}},
    "blocks": {"T": "Kc/((s**2 + 2*z*wn*s + wn**2)*(s + 1))"},
    "specs": [{"name": "peak", "kind": "upper", "expr": "T", "bound": 1e6,
               "omega": {"min": 0.01, "max": 100}}],
    "objective": "Kc",
    "check": {"random_members": 50, "worst_case_search": False},
}


def test_argument_count_resolves_lightly_damped_pairs_by_local_refinement(monkeypatch):
    r = qftopt.check(RESONANT, {"Kc": 1.0})
    assert r.stability.nyquist_skipped == 0
    assert r.stability.unstable_count == r.members_checked // 2  # exactly the negative-damping half
    assert r.stability.nyquist_agrees and not r.stability.disagreements
    # Without subdividing the coarse steps the sweep miscounts: the refinement is what resolves it.
    monkeypatch.setattr(importlib.import_module("qftopt.verify.stability"), "REFINE_LEVELS", 0)
    coarse = qftopt.check(RESONANT, {"Kc": 1.0})
    assert not coarse.stability.nyquist_agrees


COINCIDENT = {
    # Two lightly damped pole pairs (zeta = 0.003) at 1.1 and 1.13-1.18 rad/s, both inside one
    # interval of the sweep (10 points/decade from 1e-3 rad/s: 1 to 1.259 rad/s): their -pi and
    # -pi read as one wrapped step near 0 unless the intervals near lightly damped roots are
    # subdivided. All poles are stable.
    "parameters": {"w2": {"min": 1.13, "max": 1.18}},
    "tunables": {"Kc": {"min": 0.1, "max": 2}},
    "blocks": {"T": "Kc*(s + 1)/((s**2 + 0.0066*s + 1.21)*(s**2 + 0.006*w2*s + w2**2)*(s + 2))"},
    "specs": [{"name": "peak", "kind": "upper", "expr": "T", "bound": 1e6,
               "omega": {"min": 0.01, "max": 100}}],
    "objective": "Kc",
    "check": {"random_members": 50, "worst_case_search": False, "instability_search": False},
}


def test_argument_count_resolves_two_lightly_damped_pairs_in_one_sweep_step(monkeypatch):
    stability = importlib.import_module("qftopt.verify.stability")
    r = qftopt.check(COINCIDENT, {"Kc": 1.0})
    assert r.stable and r.stability.nyquist_skipped == 0
    assert r.stability.nyquist_agrees and not r.stability.disagreements
    # without the subdivision near lightly damped roots, members miscount by a full turn
    monkeypatch.setattr(stability, "HIDDEN_DAMPING", 0.0)
    blind = qftopt.check(COINCIDENT, {"Kc": 1.0})
    assert not blind.stability.nyquist_agrees


def test_a_function_the_argument_count_never_applies_to_is_skipped():
    """A notch (zeros on the jω axis) for every member: the count skips that function alone."""
    data = {
        "parameters": {"a": {"min": 1, "max": 2}},
        "tunables": {"K": {"min": 0.1, "max": 2}},
        "blocks": {"T": "K/(s + a)", "N": "(s**2 + 1)/(s + a)**2"},
        "specs": [{"name": "t", "kind": "upper", "expr": "T", "bound": 10, "omega": {"min": 0.01, "max": 100}},
                  {"name": "n", "kind": "upper", "expr": "N", "bound": 10, "omega": {"min": 0.01, "max": 100}}],
        "objective": "K",
        "check": {"random_members": 20},
    }
    r = qftopt.check(data, {"K": 1.0})
    assert r.stable and r.stability.nyquist_agrees
    assert r.stability.nyquist_skipped == r.members_checked  # every member of N, none of T


def test_a_failed_check_leaves_no_margin_work_running(paper_spec, monkeypatch):
    # The loop margins run in a background thread beside the check; when the check raises,
    # the margin job is cancelled or waited for, so nothing of a failed check runs on (or
    # warns) into the next call. Whether the job had started is up to the thread scheduler:
    # the test asserts what holds either way, with no timing.
    import sys
    import threading

    check_module = sys.modules["qftopt.verify.check"]
    started, finished = threading.Event(), threading.Event()

    def slow_margins(*args):
        started.set()
        threading.Event().wait(0.2)  # long enough that a job left running would still be running
        finished.set()

    def failing_add(self, family, offset=0):
        raise qftopt.SpecError("T is not finite at 1 rad/s", "specs[0].expr")

    monkeypatch.setattr(check_module, "_margins_of", slow_margins)
    monkeypatch.setattr(check_module._Dense, "add", failing_add)
    with pytest.raises(qftopt.SpecError):
        qftopt.check(paper_spec, paper_spec.reference_designs["hand"])
    assert started.is_set() == finished.is_set()  # not running now: never started, or done
    ran_before = started.is_set()
    # The executor has one worker and runs jobs in order: once a job submitted now is done,
    # any job of the failed check has run or will never run.
    check_module._background().submit(lambda: None).result()
    assert started.is_set() == ran_before and started.is_set() == finished.is_set()


def test_instability_search_skips_closed_loops_without_poles():
    # F = Kc*(s + 1) has no poles for any member: there is no pole to push to the right, and the
    # search says so instead of dividing by an infinite scale.
    spec = {"parameters": {"g": {"min": 1, "max": 2}}, "tunables": {"Kc": {"min": 0.1, "max": 2}},
            "blocks": {"F": "Kc*g*(s + 1)"},
            "specs": [{"name": "floor", "kind": "lower", "expr": "F", "bound": 0.05, "omega": {"min": 0.1, "max": 10}}],
            "objective": "Kc", "check": {"random_members": 20}}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = qftopt.check(spec, {"Kc": 1.0})
    assert r.instability_search["reason"] == "the closed loops have no poles"
    assert r.verified
