"""The least damped closed-loop pole, the stability degree of every verdict, and the warnings of
nearly undamped or nearly marginal stable members."""

import os

import numpy as np
import pytest

import qftopt
from qftopt.spec.format import CheckSettings, stability_degree
from qftopt.verify.stability import LOW_DAMPING
from qftopt.views.text import format_report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAGLEV = os.path.join(ROOT, "specs", "literature", "maglev-upper.yaml")


@pytest.fixture(scope="module")
def maglev():
    spec = qftopt.load_spec(MAGLEV)
    return spec, qftopt.check(spec, spec.reference_designs["qftbx"])


def _maglev_roots(member: dict, design: dict) -> np.ndarray:
    """numpy roots of (s + p)(s² − a) + kc·k·(s + z), the characteristic polynomial of
    C·P/(1 + C·P) with C = kc (s + z)/(s + p) and P = k/(s² − a) (the spec's blocks)."""
    k, a = member["k"], member["a"]
    kc, z, p = design["C_k"], design["C_z1"], design["C_p1"]
    return np.roots(np.polyadd(np.polymul([1, p], [1, 0, -a]), kc * k * np.array([1, z])))


def test_maglev_upper_is_verified_with_a_warning_of_its_nearly_undamped_pair(maglev):
    spec, r = maglev
    st = r.stability
    assert r.verified and st.stable
    # QFTbx's file reports the worst pole at −9.6e-5 (a lightly damped pair near 850–885 rad/s)
    assert st.stability_degree == pytest.approx(9.6e-5, rel=0.01)
    assert st.degree_asked == pytest.approx(1e-3 * 0.1, rel=1e-12)  # 1e-3 × the lowest spec frequency
    kinds = {w["kind"]: w for w in st.warnings}
    assert set(kinds) == {"low damping", "near the axis"}
    for w in kinds.values():
        roots = _maglev_roots(w["member"], r.design)
        pole = roots[np.argmin(np.abs(roots - complex(w["pole_real"], w["pole_imag"])))]
        assert complex(w["pole_real"], w["pole_imag"]) == pytest.approx(pole, rel=1e-9)
        assert w["damping_ratio"] == pytest.approx(-pole.real / abs(pole), rel=1e-6)
        assert 840 < w["natural_frequency"] < 890  # rad/s
        assert w["members"] == st.members_checked
    assert kinds["low damping"]["damping_ratio"] < LOW_DAMPING
    assert -kinds["near the axis"]["pole_real"] < st.degree_asked
    assert st.least_damped["damping_ratio"] == pytest.approx(kinds["low damping"]["damping_ratio"], rel=1e-12)


def test_the_warning_is_in_the_text_and_the_json(maglev):
    spec, r = maglev
    text = format_report(spec, r)
    assert "WARNING" in text and f"damping ratio below {LOW_DAMPING:g}" in text
    assert "within the stability degree 0.0001 1/s" in text
    assert "least damped closed-loop pole" in text and "rad/s" in text
    data = r.to_dict()["stability"]
    assert {w["kind"] for w in data["warnings"]} == {"low damping", "near the axis"}
    assert "origin" in data["warnings"][0]["member"] and "k" in data["warnings"][0]["member"]
    assert data["least_damped"]["natural_frequency"] > 800


def test_the_paper_has_no_warning(paper_spec, paper_reports):
    r = paper_reports["hand"]
    st = r.stability
    assert st.warnings == []
    assert st.least_damped["damping_ratio"] >= LOW_DAMPING
    assert st.stability_degree == pytest.approx(-st.max_real_pole, rel=0, abs=0)
    assert st.stability_degree > stability_degree(paper_spec)
    assert "WARNING" not in format_report(paper_spec, r)


@pytest.mark.slow
def test_the_papers_optimum_has_no_warning(paper_spec):
    r = qftopt.solve(paper_spec)
    assert r.report.stability.warnings == []
    assert r.report.stability.least_damped["damping_ratio"] >= LOW_DAMPING


def test_the_stability_degree_follows_the_solve_setting(raw):
    raw["solve"] = {"stability_degree": 2.0}
    spec = qftopt.load_spec(raw)
    assert stability_degree(spec) == 2.0
    r = qftopt.check(spec, spec.reference_designs["hand"], CheckSettings(random_members=20, loop_margins=False))
    # the paper's loops decay at 1.41 1/s at best (the hand design's check): within 2 1/s of the axis
    near = [w for w in r.stability.warnings if w["kind"] == "near the axis"]
    assert near and near[0]["threshold"] == 2.0 and -2.0 < near[0]["pole_real"] < 0
