"""The certificate as typed data (qftopt/certify/certificate.py): its JSON, the words of its
verdict, the one rule that withdraws it, the strict claim (every margin ≥ 0), the refused
tolerances, and the box queue its searches share (qftopt/certify/search.py)."""

import copy
import json
import math
import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.certify import Certificate, certify
from qftopt.certify.bisect import halve_widest
from qftopt.certify.branch import MarginSearch
from qftopt.certify.certificate import SpecCertificate, StabilityCertificate
from qftopt.certify.enclose import MarginTarget, Scope
from qftopt.certify.polynomial import normal_form
from qftopt.certify.run import MAX_TOLERANCE_DB, certification_tolerance
from qftopt.certify.search import BoxQueue, Search
from qftopt.common.verdicts import Status, short_verdict
from qftopt.errors import SpecError
from qftopt.spec.format import CertifySettings, load_spec
from servo_spec import SMALL

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

NEAR_MISS = {"Kp": 1.4998981057092289, "Ki": 0.00014999335768174602}
"""SMALL's certified optimum (``qftopt.solve(SMALL, certify=True)`` with the serial executor, this
code): its sensitivity margin is −3.5e-9 dB at 0.1 rad/s, within the 0.01 dB tolerance but below 0."""


def _certificate(status, strict=False, tolerance=0.01, lower=0.05):
    spec = SpecCertificate(status, lower, lower + 0.01, 10)
    return Certificate(status, lower, {"a": spec}, StabilityCertificate(Status.CERTIFIED, {}), None, 10, 0.1,
                       0.0, tolerance, strict=strict)


def test_a_certified_verdict_says_what_it_proved():
    assert _certificate(Status.CERTIFIED).describe() == "CERTIFIED: every margin ≥ −0.010 dB (tolerance), stable"
    assert _certificate(Status.CERTIFIED, strict=True).describe() == "CERTIFIED: every margin ≥ 0 dB (strict), stable"
    undecided = _certificate(Status.UNDECIDED, lower=-0.5).describe()
    assert undecided.startswith("UNDECIDED: every margin ≥ -0.500 dB proven, not yet every margin ≥ −0.010 dB")


def test_every_view_of_a_certified_report_carries_the_claim():
    """The notebook's and the HTML report's verdict (short_verdict), the JSON, the text lines."""
    spec = load_spec(copy.deepcopy(SMALL))
    report = qftopt.check(spec, NEAR_MISS)
    assert report.verified
    report.certificate = _certificate(Status.CERTIFIED)
    claim = "CERTIFIED: every margin ≥ −0.010 dB (tolerance), stable"
    assert short_verdict(report) == claim
    assert claim in report._repr_html_() and claim in repr(report)
    assert report.to_dict()["certificate"]["verdict"] == claim
    assert claim in report.certificate.lines()[-1]


def test_the_one_rule_withdraws_a_certificate_only_over_a_failing_sampled_member():
    cert = _certificate(Status.CERTIFIED).withdraw_if_contradicted(SimpleNamespace(verified=False))
    assert cert.status is Status.UNDECIDED and "withdrawn" in cert.notes[-1]
    kept = _certificate(Status.CERTIFIED).withdraw_if_contradicted(SimpleNamespace(verified=True))
    assert kept.status is Status.CERTIFIED and not kept.notes


def test_the_json_keeps_the_strings_and_keys_of_the_report():
    """A tiny budget leaves SMALL's guess undecided: every part in the JSON as plain data, and
    each part read by its JSON keys as by its attributes."""
    spec = load_spec(copy.deepcopy(SMALL))
    cert = certify(spec, spec.reference_designs["guess"], CertifySettings(max_seconds=math.inf, max_boxes=50, executor="serial"))
    d = json.loads(json.dumps(cert.to_dict()))
    assert d["status"] == str(cert.status) and d["status"] in ("certified", "counterexample", "undecided")
    for name, s in cert.specs.items():
        assert d["specs"][name]["status"] == s.status.value == s["status"]
        assert set(d["specs"][name]) >= {"status", "lower_bound_db", "worst_evaluated_db", "boxes"}
    for label, loop in cert.stability.loops.items():
        assert d["stability"]["loops"][label]["status"] == loop.status.value
        assert set(d["stability"]["loops"][label]) >= {"status", "boxes", "root_bound"}
    assert Status("undecided") is Status.UNDECIDED and f"{Status.CERTIFIED}" == "certified"
    assert {"certified": 1}[Status.CERTIFIED] == 1 and Status.COUNTEREXAMPLE in {"counterexample"}


def test_a_tolerance_above_a_tenth_of_a_db_is_refused_for_certification(tmp_path):
    data = copy.deepcopy(SMALL)
    data["check"] = dict(data["check"], tolerance_db=0.5)
    spec = load_spec(data)
    with pytest.raises(SpecError) as err:
        certify(spec, spec.reference_designs["guess"], CertifySettings(max_seconds=math.inf, executor="serial"))
    assert err.value.path == "check.tolerance_db" and "0.5 dB" in err.value.message
    with pytest.raises(SpecError):  # before the solve
        qftopt.solve(spec, certify=True)
    assert certification_tolerance(spec, MAX_TOLERANCE_DB) == MAX_TOLERANCE_DB
    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "guess", "--certify"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "check.tolerance_db" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_strict_is_a_certify_key_and_a_flag_of_certify_only(tmp_path):
    data = copy.deepcopy(SMALL)
    assert load_spec(dict(data, certify={"strict": True})).certify.strict is True
    with pytest.raises(SpecError) as err:
        load_spec(dict(data, certify={"strict": 1}))
    assert err.value.path == "certify.strict"
    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "guess", "--strict"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "--strict" in proc.stderr and "Traceback" not in proc.stderr


def test_strict_refutes_a_margin_below_zero_within_the_tolerance():
    """NEAR_MISS meets every spec within the tolerance (the sampled checker's worst margin is in
    [−0.01, 0) dB), so it is certified; strictly, the same member is a counterexample, and the
    certificate asks for room in the spec that misses."""
    spec = load_spec(copy.deepcopy(SMALL))
    sampled = qftopt.check(spec, NEAR_MISS)
    assert -0.01 <= sampled.worst_margin_db < 0
    serial = CertifySettings(max_seconds=math.inf, executor="serial")
    assert certify(spec, NEAR_MISS, serial).status is Status.CERTIFIED
    strict = certify(spec, NEAR_MISS, CertifySettings(max_seconds=math.inf, executor="serial", strict=True))
    assert strict.status is Status.COUNTEREXAMPLE and strict.floor_db == 0
    cx = strict.counterexample
    assert cx.spec == "sensitivity" and -0.01 <= cx.margin_db < 0
    assert strict.needs_room() == ["sensitivity"]
    assert strict.describe().startswith("COUNTEREXAMPLE: sensitivity")


def test_strict_certified_synthesis_takes_the_room_it_needs():
    spec = load_spec(copy.deepcopy(SMALL))
    r = qftopt.solve(spec, certify=True, certify_settings=CertifySettings(executor="serial", max_seconds=300,
                                                                          strict=True))
    assert r.status == "certified" and r.certificate.strict
    assert all(s.lower_bound_db >= 0 for s in r.certificate.specs.values())
    assert r.certificate.describe() == "CERTIFIED: every margin ≥ 0 dB (strict), stable"
    assert any(h.get("backoff_db") for h in r.certification_rounds)  # room was asked for


def test_the_box_queue_pops_by_value_then_by_creation_and_first_in_first_out():
    q = BoxQueue(key="lb")
    box = np.zeros((3, 1))
    q.push(box, box + 1, lb=np.array([2.0, 1.0, 2.0]))
    q.push(box[:2], box[:2] + 1, lb=np.array([1.0, 0.5]))
    popped = q.pop(3)
    assert list(popped["id"]) == [4, 1, 3] and list(popped["lb"]) == [0.5, 1.0, 1.0]
    assert list(q["id"]) == [0, 2] and len(q) == 2
    removed = q.remove(q["lb"] > 1.5)
    assert list(removed["id"]) == [0, 2] and len(q) == 0
    fifo = BoxQueue()
    fifo.push(box, box + 1, smear=np.ones((3, 1)))
    fifo.push_rows(fifo.rows(np.array([0])), smear=np.zeros((1, 1)))
    assert list(fifo.pop(2)["id"]) == [0, 1] and list(fifo["id"]) == [2, 3] and fifo["smear"][-1, 0] == 0


def test_a_search_with_another_bisector_proves_a_bound_below_every_sampled_margin():
    """The margin search with the bisector injected (the widest coordinate instead of the
    costliest): still a search, and its proven bound is at most the margin of every member the
    sampled checker judged (qftopt.check, numpy)."""
    spec = load_spec(copy.deepcopy(SMALL))
    design = spec.reference_designs["guess"]
    item = spec.specs[1]
    scope = Scope(spec, design, "")
    target = MarginTarget(item, [scope], [normal_form(spec, design, "", item.expr)])
    lo, hi = target.box()

    def widest(blo, bhi, smear, t):
        return tuple(a.T for a in halve_widest(blo.T, bhi.T, hi - lo))

    search = MarginSearch(item.name, [target], bisector=widest)
    assert isinstance(search, Search)
    while not search.done and search.boxes < 3000:
        search.absorb([fn(*args) for fn, args in search.tasks()])
    sampled = qftopt.check(spec, design)
    worst = next(s for s in sampled.specs if s.name == item.name).worst_margin_db
    assert search.lower_bound <= worst + 1e-9 and search.lower_bound <= search.best_ub
