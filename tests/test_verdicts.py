"""Verdict levels: the sampled verdict on unseen members, the instability search, the evaluation
fallback, and certified synthesis."""

import copy
import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import qftopt
from qftopt.spec.format import CertifySettings
from qftopt.synthesis.certified import decision_settings
from qftopt.verify import check as check_module
from qftopt.verify.instability import ORIGIN
from servo_spec import SMALL

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POCKET = os.path.join(ROOT, "specs", "flexible_pocket.yaml")

SERVO = SMALL  # a type-1 servo, PI control, robust stability and a sensitivity bound


def _in_pocket(w1: float, w2: float) -> bool:
    # specs/flexible_pocket.yaml's header: zeta1 = zeta0 - kappa/(1 + u^2 + v^2) with
    # zeta0 = 0.02, kappa = 0.04 is negative exactly where u^2 + v^2 < 1.
    return ((w1 - w2) / 0.003) ** 2 + ((w1 + w2 - 2.14) / 0.006) ** 2 < 1


def _exact_max_real_pole(w1: float, w2: float, k: float = 0.01) -> float:
    """numpy roots of the characteristic polynomial d1·d2 + K·(d2 + 0.5·d1) of the pocket's loop."""
    r2 = ((w1 - w2) / 0.003) ** 2 + ((w1 + w2 - 2.14) / 0.006) ** 2
    zeta1 = 0.02 - 0.04 / (1 + r2)
    d1, d2 = np.array([1, 2 * zeta1 * w1, w1 ** 2]), np.array([1, 2 * 0.02 * w2, w2 ** 2])
    char = np.polyadd(np.polymul(d1, d2), k * np.polyadd(d2, 0.5 * d1))
    return float(np.max(np.roots(char).real))


def test_the_instability_search_finds_the_pocket_the_random_members_miss():
    spec = qftopt.load_spec(POCKET)
    design = spec.reference_designs["small_gain"]
    # no worst-case search: the random members alone (2000, seed 0) miss the 1.8e-4 pocket
    base = dataclasses.replace(spec.check, worst_case_search=False, loop_margins=False)
    missed = qftopt.check(spec, design, dataclasses.replace(base, instability_search=False))
    assert missed.stable and missed.stability.unstable_count == 0
    found = qftopt.check(spec, design, base)
    assert not found.verified and not found.stable
    assert found.instability_search["searched"] and found.instability_search["unstable_found"] >= 1
    assert found.members_checked == missed.members_checked + found.instability_search["unstable_found"]
    bad = [u["member"] for u in found.stability.unstable_members if u["member"]["origin"] == ORIGIN]
    assert bad
    for m in bad:
        assert _in_pocket(m["w1"], m["w2"])
        assert _exact_max_real_pole(m["w1"], m["w2"]) > 0
    assert found.verdict_level == "design_frequencies"  # met at the design frequencies only
    assert "NOT VERIFIED" in found.verdict_summary


def test_the_instability_search_leaves_a_stable_family_alone(paper_spec, paper_reports):
    r = paper_reports["hand"]
    assert r.instability_search["searched"] and r.instability_search["unstable_found"] == 0
    assert r.instability_search["max_real_pole"] < 0
    assert r.verdict_level == "sampled"
    assert "sampled, not certified" in r.verdict_summary and f"seed {paper_spec.check.seed}" in r.verdict_summary


def test_the_direct_fallback_serves_grid_refinement_and_design_frequencies(paper_spec, monkeypatch):
    """With the exact forms declared in disagreement, no margin comes from them any more."""
    design = paper_spec.reference_designs["hand"]
    settings = dataclasses.replace(paper_spec.check, random_members=20, loop_margins=False)
    exact = qftopt.check(paper_spec, design, settings)
    assert exact.evaluation["direct"] == []
    monkeypatch.setattr(check_module, "ZPK_AGREEMENT_DB", -1.0)

    def no_exact_forms(*args, **kwargs):
        raise AssertionError("an exact-form margin after the fallback")

    monkeypatch.setattr(check_module._Evaluator, "margin_at", no_exact_forms)
    direct = qftopt.check(paper_spec, design, settings)
    assert direct.evaluation["direct"] == sorted({item.expr_name for item in paper_spec.specs})
    for a, b in zip(exact.specs, direct.specs):  # both evaluations agree on this design
        assert b.worst_margin_db == pytest.approx(a.worst_margin_db, abs=1e-6)
        assert b.design_frequency_margin_db == pytest.approx(a.design_frequency_margin_db, abs=1e-6)


@pytest.fixture(scope="module")
def servo_result():
    return qftopt.solve(copy.deepcopy(SERVO))


def test_the_final_verdict_is_drawn_with_a_seed_the_exchange_never_used(servo_result):
    r = servo_result
    spec = qftopt.load_spec(copy.deepcopy(SERVO))
    assert r.status == "verified"
    assert r.report.seed != spec.check.seed  # the exchange's quick checks draw with the spec's seed
    assert r.report.random_members == spec.check.random_members
    d = r.to_dict()
    assert d["verdict_level"] == "sampled" and d["sampling"]["seed"] == r.report.seed
    assert d["certificate"] is None


@pytest.mark.parametrize("random_members", [5, 0])
def test_a_quick_check_never_ends_as_the_verdict(random_members):
    """Five (or no) random members per scenario: the quick check draws as many as the verdict,
    and with the design members it checks at least the random-member total."""
    data = copy.deepcopy(SERVO)
    data["check"] = {"random_members": random_members}
    spec = qftopt.load_spec(data)
    r = qftopt.solve(spec)
    assert r.status == "verified"
    assert r.report.seed != spec.check.seed
    assert r.report.instability_search["searched"]  # off in the quick checks


def test_certified_synthesis_agrees_with_the_certifier_on_its_answer():
    spec = qftopt.load_spec(copy.deepcopy(SERVO))
    settings = CertifySettings(executor="serial", max_seconds=300)
    r = qftopt.solve(spec, certify=True, certify_settings=settings)
    assert r.status == "certified" and r.verdict_level == "certified"
    assert r.certificate.status == "certified" and r.certification_rounds[-1]["status"] == "certified"
    # the same decision the synthesis asks of the certifier (boxes leave at −tolerance)
    again = qftopt.check(spec, r.design, certify=True, certify_settings=decision_settings(settings))
    a, b = r.certificate.to_dict(), again.certificate.to_dict()
    for d in (a, b):
        d.pop("seconds")
    assert a == b
    assert r.to_dict()["certificate"]["status"] == "certified"


def test_the_check_json_names_the_level_the_seed_and_the_members(tmp_path):
    import yaml

    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(SERVO))
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "guess", "--json",
                           str(out)], capture_output=True, text=True, cwd=ROOT, timeout=300)
    data = json.loads(out.read_text())
    assert data["verdict_level"] in ("sampled", "design_frequencies", "none")
    assert (proc.returncode == 0) == (data["verdict_level"] == "sampled")
    assert data["seed"] == 0 and data["random_members"] == 300
    assert data["members_checked"] >= 300
    assert set(data["instability_search"]) >= {"searched", "starts", "max_real_pole", "unstable_found"}
    assert data["evaluation"]["direct"] == []
    assert f"on {data['members_checked']} sampled members" in proc.stdout


def test_solve_certify_on_the_command_line_exits_0_only_when_certified(tmp_path):
    import yaml

    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(dict(SERVO, certify={"executor": "serial", "max_seconds": 300})))
    out = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", str(path), "--certify", "--quiet", "--json",
                           str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    data = json.loads(out.read_text())
    assert data["status"] == "certified" and proc.returncode == 0, proc.stdout[-2000:]
    assert data["verdict_level"] == "certified" and data["certificate"]["status"] == "certified"
    assert data["certification_rounds"][-1]["status"] == "certified"
    assert "verdict level: certified" in proc.stdout


def test_solve_certify_does_not_apply_to_design_mode(tmp_path):
    import yaml

    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(SERVO))
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", str(path), "--certify", "--mode", "design"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "--certify" in proc.stderr and "Traceback" not in proc.stderr
