"""One verdict line: with a certificate the text, JSON and HTML say its verdict; --certify is
offered only where it can prove, and refused at once on measured data."""

import json
import math
import os
import subprocess
import sys

import pytest
import yaml

import qftopt
from qftopt.certify import certify
from qftopt.common.notebook import report_html
from qftopt.spec.format import CertifySettings
from qftopt.views.text import format_report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEASURED = os.path.join(ROOT, "specs", "measured", "unstable.yaml")

ZETA, WC = 0.05, 500.0
PEAK = 1 / (2 * ZETA * (1 - ZETA ** 2) ** 0.5)  # exact peak of wn²/(s² + 2ζ·wn·s + wn²)

HIDDEN = {
    # F = (1 − 4((wn − wc)/wc)²)·wn²/(s² + 2ζ·wn·s + wn²): its peak is highest at wn = wc, inside
    # the box, where the bound leaves −0.3 dB; the sampled members (the two vertices, −1.5 dB
    # lower, and the nominal wn = 0.9·wc, 0.35 dB lower) all pass, and nothing searches between.
    "parameters": {"wn": {"min": 0.8 * WC, "max": 1.2 * WC, "nominal": 0.9 * WC}},
    "tunables": {"Kc": {"min": 0.5, "max": 2}},
    "blocks": {"F": f"Kc*(1 - 4*((wn - {WC})/{WC})**2)*wn**2/(s**2 + 2*{ZETA}*wn*s + wn**2)"},
    "specs": [{"name": "peak", "kind": "upper", "expr": "F", "bound": float(PEAK * 10 ** (-0.3 / 20)),
               "omega": {"min": 10, "max": 10000}}],
    "objective": "Kc",
    "reference_designs": {"unit": {"Kc": 1.0}},
    "check": {"random_members": 0, "worst_case_search": False},
    "certify": {"executor": "serial", "max_seconds": 120},
}


@pytest.fixture(scope="module")
def refuted():
    return qftopt.check(HIDDEN, {"Kc": 1.0}, certify=True,
                        certify_settings=CertifySettings(executor="serial", max_seconds=120))


def test_a_counterexample_is_the_verdict_in_text_json_and_html(refuted):
    r = refuted
    assert r.verified  # the sampled members alone pass
    assert r.certificate.status == "counterexample"
    assert r.certificate.counterexample["margin_db"] == pytest.approx(-0.3, abs=0.01)  # the exact -0.3 dB
    assert r.certificate.counterexample["parameters"]["wn"] == pytest.approx(WC, rel=0.01)
    text = format_report(qftopt.load_spec(HIDDEN), r)
    lines = text.splitlines()
    assert lines[-1].startswith("  verdict: COUNTEREXAMPLE")
    assert not any(line.startswith("  verdict: VERIFIED") for line in lines)
    assert sum(line.startswith("  verdict:") for line in lines) == 1
    assert lines.index(next(x for x in lines if x.startswith("  certificate: COUNTEREXAMPLE"))) < len(lines) - 1
    d = r.to_dict()
    assert d["verdict"] == "COUNTEREXAMPLE" and d["verdict_level"] == "design_frequencies"
    assert "COUNTEREXAMPLE by the certifier" in d["verdict_summary"]
    assert "COUNTEREXAMPLE" in report_html(r) and "VERIFIED" not in report_html(r)


def test_the_certificate_says_why_its_worst_evaluated_differs_from_the_checkers(refuted):
    (a,) = refuted.certificate_agreement()
    assert a["worst_evaluated_db"] < a["checker_worst_db"] - refuted.tolerance_db
    assert not a["agrees"] and "worse than every sampled one" in a["why"]
    assert refuted.to_dict()["certificate"]["agreement"][0]["why"] == a["why"]
    assert "the certifier evaluated a member worse than every sampled one" in format_report(
        qftopt.load_spec(HIDDEN), refuted)


def test_an_undecided_certificate_leaves_the_sampled_verdict_and_offers_nothing():
    r = qftopt.check(HIDDEN, {"Kc": 1.0}, certify=True,
                     certify_settings=CertifySettings(max_seconds=math.inf, executor="serial", max_boxes=1))
    assert r.certificate.status == "undecided"
    last = format_report(qftopt.load_spec(HIDDEN), r).splitlines()[-1]
    assert last == (f"  verdict: VERIFIED on {r.members_checked} sampled members (dense range + closed-loop "
                    "stability); not certified: the certificate is UNDECIDED")
    assert r.verdict == "VERIFIED" and r.verdict_level == "sampled"


def test_check_certify_on_the_command_line_prints_one_verdict(tmp_path):
    path = tmp_path / "hidden.yaml"
    path.write_text(yaml.safe_dump(HIDDEN))
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "unit", "--certify",
                           "--json", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 1, proc.stderr
    verdicts = [line for line in proc.stdout.splitlines() if line.startswith("  verdict:")]
    assert len(verdicts) == 1 and verdicts[0].startswith("  verdict: COUNTEREXAMPLE")
    assert proc.stdout.rstrip().endswith(verdicts[0])
    data = json.loads(out.read_text())
    assert data["verdict"] == "COUNTEREXAMPLE" and data["certificate"]["status"] == "counterexample"


def test_a_sampled_verdict_on_measured_data_does_not_offer_certify():
    spec = qftopt.load_spec(MEASURED)
    r = qftopt.check(spec, spec.reference_designs["chen_ballance"])
    assert r.verified
    last = format_report(spec, r).splitlines()[-1]
    assert "--certify" not in last and "measured data cannot be certified" in last
    rational = format_report(qftopt.load_spec(HIDDEN), qftopt.check(HIDDEN, {"Kc": 0.5})).splitlines()[-1]
    assert "--certify proves it" in rational  # where it can prove, it is offered


@pytest.mark.parametrize("command", [["check", MEASURED, "--design", "chen_ballance", "--certify"],
                                     ["solve", MEASURED, "--certify"]])
def test_certify_on_measured_data_is_refused_at_once(command):
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", *command], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith("--certify: measured data: certification covers rational and delayed "
                                        "models only")
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_the_certifier_answers_measured_data_at_once_with_nothing_to_resume():
    spec = qftopt.load_spec(MEASURED)
    cert = certify(spec, spec.reference_designs["chen_ballance"], CertifySettings(max_seconds=math.inf, executor="serial"))
    assert cert.status == "undecided" and cert.boxes == 0 and cert.state is None
    assert "measured data: certification covers rational and delayed models only" in cert.notes


@pytest.mark.slow
def test_after_several_certifications_the_printed_answer_is_the_json_design(tmp_path):
    # The servo with a 200-box budget: each certification is undecided, the next one asks for
    # more room; the answer is the cheapest design left undecided. The text prints that
    # design, its checker table and its certificate, as the JSON does.
    from servo_spec import SMALL

    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(dict(SMALL, certify={"executor": "serial", "max_boxes": 200, "max_seconds": 300})))
    out = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", str(path), "--certify", "--quiet", "--json",
                           str(out)], capture_output=True, text=True, cwd=ROOT, timeout=900)
    data = json.loads(out.read_text())
    assert len(data["certification_rounds"]) >= 2 and data["status"] == "undecided"
    spec = qftopt.load_spec(str(path))
    from qftopt.views.text import format_design

    printed = format_design(spec, data["design"])
    lines = proc.stdout.splitlines()
    assert lines[lines.index(next(x for x in lines if x.startswith("optimum"))) + 2] == f"  {printed}"
    assert f"  design: {printed}" in lines  # the checker's table is on that design
    cheapest = min(data["certification_rounds"], key=lambda r: r["objective"])
    assert data["design"] == cheapest["design"] and data["objective"] == cheapest["objective"]
    assert data["certificate"]["status"] == "undecided" and data["verdict"] == "VERIFIED"
    assert "verdict level: verified on sampled members (not certified: the certificate is UNDECIDED)" in proc.stdout
    assert "solve --certify proves it" not in proc.stdout
