"""Published SISO QFT problems (specs/literature/): what qftopt's checker finds for the published
controllers, in two views.

- the dense view: ``qftopt.check`` (dense grid, random members, worst-case search, stability);
- the design-frequency view: the margins at the source's own design frequencies over the design
  members only (``design_frequencies`` of each spec, vertices + nominal), computed here from the
  public response functions (the published templates' view);
- the checker's own two verdicts (``design_frequency_verdict``: the design frequencies over the
  same members as the dense check; ``verified``: the dense range plus closed-loop stability) and
  its worst loop margins (tests at the end of this file).

Sources and the numbers taken from them are cited in each YAML file. Findings worth knowing:
- QFT Toolbox Example 1: the strictly proper published controller is verified; the toolbox's
  alternative proper controller 379 (s/42+1)/(s/165+1) meets every spec at the design
  frequencies but fails the |T| <= 1.2 margin spec by 0.25 dB near 67 rad/s, between them.
- ACC'90 benchmark (Toolbox Example 5): verified, but the closed loops have resonant poles with
  real part only -0.005 1/s (damping ratio ~0.0025 at k = 2): |T| <= 2.25 does not see them.
- Garcia-Sanz Example 2.1 (DC motor): the loop is verified (the tracking spread only within the
  0.01 dB tolerance: -2e-5 dB at 8.5 rad/s, where the allowed spread is itself ~1e-3 dB); with
  the published prefilter F = 1/(s/550+1), F T falls below the lower tracking bound by 0.68 dB
  near 600 rad/s.
"""

import os

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.expressions import expr as ex
from qftopt.spec import members
from qftopt.evaluate.response import bound_response, db, frequency_response

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EX1 = os.path.join(ROOT, "specs", "literature", "qft-toolbox-ex1.yaml")
ACC = os.path.join(ROOT, "specs", "literature", "acc90-toolbox-ex5.yaml")
DC = os.path.join(ROOT, "specs", "literature", "garcia-sanz-dc-motor.yaml")


def raw(path):
    with open(path, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def by_name(report):
    return {s.name: s for s in report.specs}


def design_frequency_margins(spec, design):
    """Spec name -> (worst margin dB, at rad/s) over the design members at the design frequencies."""
    family = members.design_members(spec)
    design = spec.validate_design(design)
    out = {}
    for item in spec.specs:
        w = np.array(item.design_frequencies, dtype=float)
        f = db(frequency_response(spec, family, design, {"f": item.expr}, w)["f"])
        if item.kind == "upper":
            m = db(bound_response(spec, item.bounds["bound"], w)) - f.max(axis=0)
        elif item.kind == "lower":
            m = f.min(axis=0) - db(bound_response(spec, item.bounds["bound"], w))
        else:
            allowed = db(bound_response(spec, item.bounds["upper"], w)) - db(bound_response(spec, item.bounds["lower"], w))
            m = allowed - (f.max(axis=0) - f.min(axis=0))
        out[item.name] = (float(m.min()), float(w[np.argmin(m)]))
    return out


@pytest.fixture(scope="module")
def specs():
    return {name: qftopt.load_spec(path) for name, path in (("ex1", EX1), ("acc", ACC), ("dc", DC))}


@pytest.fixture(scope="module")
def reports(specs):
    return {name: qftopt.check(spec, spec.reference_designs["published"]) for name, spec in specs.items()}


# --- QFT Toolbox Example 1 (Borghesani, Chait, Yaniv; qftdm1*.m / qftex1.m) -----------------------

def test_toolbox_ex1_published_controller_is_verified(reports):
    # G = 379 (s/42+1)/(s^2/247^2 + s/247 + 1), P = k/((s+a)(s+b)), k in [1,10], a in [1,5], b in [20,30].
    r = reports["ex1"]
    m = by_name(r)
    assert r.verified and r.stable and r.stability.nyquist_agrees
    # |T| <= 1.2: +0.34 dB near 66 rad/s, at the vertex k = 10, a = 1, b = 20 (the largest loop gain)
    assert m["robust_margins"].worst_margin_db == pytest.approx(0.335, abs=0.01)
    assert 60 < m["robust_margins"].omega < 72
    assert m["robust_margins"].member["k"] == 10 and m["robust_margins"].member["a"] == 1
    # output disturbance: only +0.014 dB, at the low end of the range, for the nominal plant
    # (k = 1, a = 5, b = 30): |S(0)| = 1/(1 + 379/150) = 0.2835 against W2(0) = 0.02*2400/169 = 0.2840
    assert m["output_disturbance"].worst_margin_db == pytest.approx(0.0144, abs=0.002)
    assert m["output_disturbance"].omega == pytest.approx(0.01)
    # input disturbance |P/(1+L)| <= 0.01: +11.6 dB
    assert m["input_disturbance"].worst_margin_db == pytest.approx(11.62, abs=0.02)
    assert r.stability.max_real_pole == pytest.approx(-14.79, abs=0.05)


def test_toolbox_ex1_design_frequency_view(specs):
    spec = specs["ex1"]
    dm = design_frequency_margins(spec, spec.reference_designs["published"])
    assert dm["robust_margins"][0] == pytest.approx(0.50, abs=0.01) and dm["robust_margins"][1] == 100
    assert dm["output_disturbance"][0] == pytest.approx(0.0148, abs=0.002)
    assert dm["input_disturbance"][0] == pytest.approx(11.62, abs=0.02)
    assert objective(spec, spec.reference_designs["published"]) == pytest.approx(379 * 247**2 / 42)


def objective(spec, design):
    """The spec's objective (an expression of tunables) at a design."""
    d = spec.validate_design(design)
    return float(ex.evaluate(spec.objective, ex.NUMPY, lambda name: d[name]))


def ex1_proper_spec():
    """Example 1 with the toolbox's proper alternative controller (another structure)."""
    data = raw(EX1)
    data["tunables"] = {"K": {"min": 1, "max": 1.0e4}, "z": {"min": 0.01, "max": 1000},
                        "p": {"min": 0.01, "max": 1.0e4}}
    data["blocks"]["G"] = "K*(s/z + 1)/(s/p + 1)"
    data["objective"] = "K*p/z"
    data["reference_designs"] = {"published_proper": {"K": 379, "z": 42, "p": 165}}
    spec = qftopt.load_spec(data)
    return spec


def test_toolbox_ex1_proper_alternative_fails_between_design_frequencies():
    # qftdm1d.m offers a second pre-designed controller, 379 (s/42+1)/(s/165+1) (another structure).
    # It meets every spec at the design frequencies [.1, 5, 10, 100], but |T| <= 1.2 fails by
    # about 0.25 dB near 67 rad/s (k = 10, a = 1, b = 20), between 10 and 100 rad/s.
    spec = ex1_proper_spec()
    design = spec.reference_designs["published_proper"]
    dm = design_frequency_margins(spec, design)
    assert all(m > 0 for m, _ in dm.values())
    assert dm["robust_margins"][0] == pytest.approx(0.88, abs=0.01)
    r = qftopt.check(spec, design)
    m = by_name(r)
    assert not r.verified and r.stable
    assert m["robust_margins"].worst_margin_db == pytest.approx(-0.254, abs=0.01)
    assert 60 < m["robust_margins"].omega < 72
    assert m["output_disturbance"].met and m["input_disturbance"].met


# --- ACC'90 benchmark, QFT Toolbox Example 5 (qftdm5*.m; Wie & Bernstein, ACC 1990) --------------

def test_acc_benchmark_published_controller_is_verified_but_barely_damped(reports, specs):
    # G = 0.032 (10 s + 1)/(s^2/0.25 + s/0.5 + 1), P = k/(s^2 (s^2 + 2k)), k in [0.5, 2], |T| <= 2.25.
    r = reports["acc"]
    m = by_name(r)["robust_stability"]
    assert r.verified and r.stable and r.stability.nyquist_agrees
    assert m.worst_margin_db == pytest.approx(2.864, abs=0.01)
    assert m.omega == pytest.approx(0.148, abs=0.003)
    assert m.member["k"] == 2
    # every member stable, but the resonant closed-loop pair is nearly undamped:
    # largest real part -0.0051 1/s (at k = 2, the pair sits near +-2.0j)
    assert r.stability.max_real_pole == pytest.approx(-0.00507, abs=2e-4)
    dm = design_frequency_margins(specs["acc"], specs["acc"].reference_designs["published"])
    assert dm["robust_stability"][0] == pytest.approx(3.706, abs=0.01) and dm["robust_stability"][1] == 0.1
    # high-frequency gain of G: 0.032*0.25/0.1
    assert objective(specs["acc"], specs["acc"].reference_designs["published"]) == pytest.approx(0.08)


# --- Garcia-Sanz, Robust Control Engineering: Practical QFT Solutions, Example 2.1 (DC motor) ---

def test_dc_motor_published_loop_is_verified(reports, specs):
    # G = 1000 (s/55+1)(s/1700+1)/(s (s/25000+1)); numbers as transcribed (see the YAML).
    r = reports["dc"]
    m = by_name(r)
    assert r.verified and r.stable and r.stability.nyquist_agrees
    # |T| <= 1.46: +0.14 dB near 1530 rad/s, between the design frequencies 1000 and 2000,
    # where the design-frequency view shows +0.82 dB (at 2000 rad/s)
    assert m["robust_stability"].worst_margin_db == pytest.approx(0.143, abs=0.01)
    assert 1400 < m["robust_stability"].omega < 1700
    assert m["sensitivity"].worst_margin_db == pytest.approx(5.71, abs=0.02)
    assert m["sensitivity"].omega == pytest.approx(1000)
    # the spread spec is met only within the 0.01 dB tolerance: -2e-5 dB near 8.5 rad/s, where
    # T_U/T_L is itself within ~1e-3 dB of 1 (the bounds pinch together at low frequency)
    spread = m["tracking_spread"]
    assert spread.met and -1e-3 < spread.worst_margin_db < 0
    assert 5 < spread.omega < 15
    dm = design_frequency_margins(specs["dc"], specs["dc"].reference_designs["published"])
    assert dm["robust_stability"][0] == pytest.approx(0.816, abs=0.01) and dm["robust_stability"][1] == 2000
    assert dm["sensitivity"][0] == pytest.approx(5.71, abs=0.02)
    assert -1e-3 < dm["tracking_spread"][0] < 0
    # high-frequency gain of G: 1000*25000/(55*1700)
    assert objective(specs["dc"], specs["dc"].reference_designs["published"]) == pytest.approx(267.38, abs=0.01)


def test_dc_motor_published_prefilter_misses_the_lower_tracking_bound():
    # With the published prefilter F = 1/(s/550 + 1), the absolute tracking spec
    # |T_L| <= |F T| <= |T_U| on [1, 5000] rad/s fails: F T drops 0.68 dB below T_L near 600 rad/s
    # (J = 4e-5, b = 9e-5, La = 1e-3, Ra = 0.7, KT = 0.06). The upper bound holds (margin ~0 at DC).
    data = raw(DC)
    data["blocks"]["F"] = "1/(s/550 + 1)"
    data["blocks"]["FT"] = "F*T"
    data["specs"] += [
        {"name": "tracking_upper", "kind": "upper", "expr": "FT", "bound": "TU", "omega": {"min": 1, "max": 5000}},
        {"name": "tracking_lower", "kind": "lower", "expr": "FT", "bound": "TL", "omega": {"min": 1, "max": 5000}},
    ]
    spec = qftopt.load_spec(data)
    r = qftopt.check(spec, spec.reference_designs["published"])
    m = by_name(r)
    assert not r.verified and r.stable
    assert m["tracking_upper"].met
    low = m["tracking_lower"]
    assert low.worst_margin_db == pytest.approx(-0.685, abs=0.01)
    assert 500 < low.omega < 700
    assert low.member["J"] == 4e-5 and low.member["KT"] == 0.06


# --- the checker's two verdicts and loop margins on every published design ---------------------
# Loop margins cross-checked against python-control's stability_margins on the binding member.

def _pc_margins(spec, design, member):
    import control
    from qftopt.evaluate.interop import closed_loops

    member = {k: v for k, v in member.items() if k != "origin"}
    (_, sys), = closed_loops(spec, design, "L", [member])
    gm, pm, *_ = control.stability_margins(sys)
    return gm, pm


def test_toolbox_ex1_verdicts_and_margins(reports, specs):
    r = reports["ex1"]
    assert r.design_frequency_mode and r.design_frequency_verdict and r.verified
    m = by_name(r)
    assert m["robust_margins"].design_frequency_margin_db == pytest.approx(0.499, abs=0.01)
    assert m["robust_margins"].design_frequency_omega == 100
    assert r.margins.gain_margin_db == pytest.approx(7.92, abs=0.02)      # at 236 rad/s, k = 10, a = 1, b = 20
    assert r.margins.phase_margin_deg == pytest.approx(52.5, abs=0.1)     # at 103 rad/s, same member
    gm, pm = _pc_margins(specs["ex1"], specs["ex1"].reference_designs["published"], r.margins.phase_margin_member)
    assert pm == pytest.approx(r.margins.phase_margin_deg, abs=1e-6)
    assert 20 * np.log10(gm) == pytest.approx(r.margins.gain_margin_db, abs=1e-6)


def test_toolbox_ex1_proper_alternative_two_verdicts():
    # the checker itself now says: met at the design frequencies, NOT verified on the dense range
    spec = ex1_proper_spec()
    r = qftopt.check(spec, spec.reference_designs["published_proper"])
    assert r.design_frequency_verdict and not r.verified and r.stable
    rm = by_name(r)["robust_margins"]
    assert rm.design_frequency_met and rm.design_frequency_margin_db == pytest.approx(0.879, abs=0.01)
    assert "between the design frequencies 10 and 100 rad/s" in r.verdict_summary
    assert r.margins.gain_margin_omega is None                             # no phase crossover
    assert r.margins.phase_margin_deg == pytest.approx(50.1, abs=0.1)


def test_acc_benchmark_natural_form_verdicts_and_margins(reports, specs):
    # posed as robust_stability on L = G P: the plant's jω-axis poles (1 rad/s at k = 0.5 is a grid
    # point) no longer give nan; same numbers as the single-fraction form it replaced
    r = reports["acc"]
    assert specs["acc"].specs[0].expr_name == "(L)/(1 + (L))"
    assert r.design_frequency_verdict and r.verified
    assert by_name(r)["robust_stability"].design_frequency_margin_db == pytest.approx(3.706, abs=0.01)
    # GM 2 (6.02 dB) at 0.447 rad/s and PM 38.0 deg at 0.200 rad/s for k = 0.5; python-control agrees
    assert r.margins.gain_margin_db == pytest.approx(6.021, abs=0.01)
    assert r.margins.phase_margin_deg == pytest.approx(37.96, abs=0.05)
    gm, pm = _pc_margins(specs["acc"], specs["acc"].reference_designs["published"], r.margins.phase_margin_member)
    assert pm == pytest.approx(r.margins.phase_margin_deg, abs=1e-6) and gm == pytest.approx(2.0, abs=1e-6)


def test_dc_motor_verdicts_and_margins(reports, specs):
    r = reports["dc"]
    assert r.design_frequency_verdict and r.verified
    m = by_name(r)
    # over all checked members (not only the 33 templates) the margin at 2000 rad/s is +0.79 dB
    assert m["robust_stability"].design_frequency_margin_db == pytest.approx(0.786, abs=0.01)
    assert m["robust_stability"].design_frequency_omega == 2000
    assert r.margins.gain_margin_omega is None
    assert r.margins.phase_margin_deg == pytest.approx(50.5, abs=0.1)    # at 2230 rad/s
    gm, pm = _pc_margins(specs["dc"], specs["dc"].reference_designs["published"], r.margins.phase_margin_member)
    assert pm == pytest.approx(r.margins.phase_margin_deg, abs=1e-6)
