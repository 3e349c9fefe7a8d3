"""The response kinds (qftopt/kinds/margins.py, qftopt/kinds/step.py): their keys as an engineer
writes them, the checker's exact margins and step responses against python-control and mpmath,
the NLP's channels against the checker, and the exclusion region's sufficiency."""

import copy

import control
import mpmath
import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError
from qftopt.evaluate.response import transfer_functions
from qftopt.evaluate.steps import StepResponses
from qftopt.kinds import kind_of
from qftopt.kinds.margins import MARGINS
from qftopt.spec import members as mem
from qftopt.spec.format import load_spec
from qftopt.verify.margins import member_margins

DOCUMENTED_FORMS = """
name: forms
parameters:
  k: {min: 1, max: 4, nominal: 2}
  a: {min: 1, max: 3, nominal: 2}
tunables:
  kp: {min: 0.01, max: 20}
  ki: {min: 0.01, max: 20}
  kd: {min: 0, max: 5}
blocks:
  P: k/(s*(s + a))
  C: kp + ki/s + kd*s/(0.01*s + 1)
  L: C*P
  T: L/(1 + L)
  SP: P/(1 + L)
loop: {L: L, P: P, C: C}
specs:
  - {name: margins, kind: margins, gain_margin_db: 6, phase_margin_deg: 45}   # on loop.L
  - {name: step, kind: step, expr: T, overshoot: 0.15, settling_time: 2.5, settling_band: 0.02,
     rise_time: 1.0, horizon: 6}
  - {name: dist, kind: step, expr: SP, peak: 0.05, settling_time: 3, settling_band: 0.01, final: 0}
  - {name: env, kind: step, expr: T, upper_envelope: [[0, 1.2], [2, 1.05], [6, 1.02]],
     lower_envelope: [[1, 0.8], [2, 0.95], [6, 0.98]]}
objective: kp
"""


@pytest.fixture(scope="module")
def forms(tmp_path_factory):
    path = tmp_path_factory.mktemp("forms") / "forms.yaml"
    path.write_text(DOCUMENTED_FORMS)
    return load_spec(str(path))


def test_the_engineers_forms_load_as_written(forms):
    """The YAML of the margins and step kinds, as written, loads with its meaning."""
    assert forms.specs == []
    names = [(it.name, it.kind, it.expr_name) for it in forms.responses]
    assert names == [("margins", "margins", "L"), ("step", "step", "T"), ("dist", "step", "SP"), ("env", "step", "T")]
    assert forms.responses[0].options == {"gain_margin_db": 6.0, "phase_margin_deg": 45.0}
    assert forms.responses[1].options == {"overshoot": 0.15, "settling_time": 2.5, "settling_band": 0.02,
                                          "rise_time": 1.0, "horizon": 6.0}
    assert forms.responses[2].options["final"] == 0.0 and forms.responses[2].options["peak"] == 0.05
    assert forms.responses[3].options["lower_envelope"] == ((1.0, 0.8), (2.0, 0.95), (6.0, 0.98))
    # the closed loops whose stability the requirements presume: margins' L/(1+L), the steps' own
    assert list(forms.response_loops()) == ["(L)/(1 + (L))", "T", "SP"]


@pytest.mark.parametrize("entry, path, words", [
    ({"kind": "step", "expr": "T", "settling_band": 0.02}, "specs[0].settling_band", "needs settling_time"),
    ({"kind": "step", "expr": "T", "overshoot": -0.1}, "specs[0].overshoot", "expected a value in [0, 10]"),
    ({"kind": "step", "expr": "T"}, "specs[0]", "at least one of"),
    ({"kind": "step", "expr": "T", "upper_envelope": [[0, 1.2], [0, 1.1]]}, "specs[0].upper_envelope[1][0]",
     "times must increase"),
    ({"kind": "step", "expr": "T", "rise_time": 2, "horizon": 1}, "specs[0].rise_time", "not within the horizon"),
    ({"kind": "step", "expr": "T", "bound": 2}, "specs[0].bound", "does not take 'bound'"),
    ({"kind": "margins"}, "specs[0]", "asks gain_margin_db"),
    ({"kind": "margins", "phase_margin_deg": 200}, "specs[0].phase_margin_deg", "expected a value in"),
])
def test_bad_response_entries_name_the_key(forms, entry, path, words):
    data = {k: forms.raw[k] for k in ("name", "parameters", "tunables", "blocks", "loop", "objective")}
    data["specs"] = [dict(entry, name="x")]
    with pytest.raises(SpecError) as err:
        load_spec(data)
    assert err.value.path == path and words in err.value.message


def test_a_margins_spec_needs_the_loop_description(forms):
    data = {k: forms.raw[k] for k in ("name", "parameters", "tunables", "blocks", "objective")}
    data["specs"] = [{"name": "m", "kind": "margins", "phase_margin_deg": 45}]
    with pytest.raises(SpecError) as err:
        load_spec(data)
    assert err.value.path == "specs[0].kind" and "loop" in err.value.message


PID_FAMILY = {
    "name": "pid-lag", "parameters": {"k": {"min": 1, "max": 4}, "tau": {"min": 0.5, "max": 2}},
    "tunables": {"kp": {"min": 0.01, "max": 20}, "ki": {"min": 0.001, "max": 20}, "kd": {"min": 0, "max": 10}},
    "blocks": {"P": "k/((tau*s + 1)*(0.2*s + 1)*s)", "C": "kp + ki/s + kd*s/(0.05*s + 1)", "L": "C*P", "T": "L/(1 + L)"},
    "loop": {"L": "L"},
    "specs": [{"name": "margins", "kind": "margins", "gain_margin_db": 6, "phase_margin_deg": 45}],
    "objective": "-ki",
}
PID_DESIGN = {"kp": 0.657, "ki": 0.191, "kd": 0.934}


def test_member_margins_agree_with_python_control_on_random_members():
    """Every member's phase and gain margins nearest the critical point (the checker's) against
    python-control's ``stability_margins`` (all crossings, the smallest |margin| of each), on 30
    seeded random members: 0.01° and 0.01 dB."""
    spec = load_spec(PID_FAMILY)
    family = mem.random_members(spec, 30, seed=7)
    tf = transfer_functions(spec, family, PID_DESIGN, {"L": spec.responses[0].expr})["L"]
    gm, _, pm, _ = member_margins(tf)
    margins = MARGINS.member_margins(spec.responses[0], gm, pm)
    s = control.tf("s")
    for i in range(len(family)):
        k, tau = family.values["k"][i], family.values["tau"][i]
        C = PID_DESIGN["kp"] + PID_DESIGN["ki"] / s + PID_DESIGN["kd"] * s / (0.05 * s + 1)
        gms, pms, *_ = control.stability_margins(C * k / ((tau * s + 1) * (0.2 * s + 1) * s), returnall=True)
        assert margins["phase_margin_deg"][i] + 45 == pytest.approx(np.min(np.abs(pms)), abs=0.01)
        assert margins["gain_margin_db"][i] + 6 == pytest.approx(np.min(np.abs(20 * np.log10(gms))), abs=0.01)


def test_a_delayed_loop_margin_agrees_with_mpmath_root_finding():
    """L = K·e^(−τs)/(s(s + 1)), the delay in the exact form: the phase margin at the gain
    crossover and the gain margin at the first phase crossover, against mpmath's root finding
    on |L(jω)| = 1 and on ∠L(jω) = −180° (30 digits), 0.01° and 0.01 dB."""
    spec = load_spec({"name": "dl", "parameters": {"K": {"min": 0.2, "max": 0.8}, "td": {"min": 0.1, "max": 0.6}},
                      "tunables": {"g": {"min": 0.1, "max": 10}}, "blocks": {"L": "g*K*exp(-td*s)/(s*(s + 1))"},
                      "loop": {"L": "L"}, "specs": [{"name": "m", "kind": "margins", "phase_margin_deg": 30,
                                                      "gain_margin_db": 3}], "objective": "g"})
    family = mem.random_members(spec, 6, seed=3)
    tf = transfer_functions(spec, family, {"g": 1.0}, {"L": spec.responses[0].expr})["L"]
    gm, w_gm, pm, w_pm = member_margins(tf)
    mpmath.mp.dps = 30
    for i in range(len(family)):
        K, td = mpmath.mpf(family.values["K"][i]), mpmath.mpf(family.values["td"][i])
        wc = mpmath.findroot(lambda w: K / (w * mpmath.sqrt(w * w + 1)) - 1, (0.01, 10), solver="illinois")
        pm_ref = 180 - 90 - mpmath.degrees(mpmath.atan(wc)) - mpmath.degrees(wc * td)
        wp = mpmath.findroot(lambda w: mpmath.pi / 2 - mpmath.atan(w) - w * td, (0.01, 20), solver="illinois")
        gm_ref = -20 * mpmath.log10(K / (wp * mpmath.sqrt(wp * wp + 1)))
        assert pm[i] == pytest.approx(float(pm_ref), abs=0.01)
        assert gm[i] == pytest.approx(float(gm_ref), abs=0.01)


def test_a_loop_meeting_an_m_circle_but_missing_45_degrees_is_not_verified_and_names_the_member():
    """L = K/(s(s + 1)), K in [1, 1.6]: |T| ≤ 1.5 holds (the resonance peak of K = 1.6 is
    1/(2ζ√(1 − ζ²)) = 1.378 with ζ = 1/(2√K)), yet its gain crossover ω_c² = (√(1 + 4K²) − 1)/2
    gives PM = 90° − atan(ω_c) = 42.68° < 45°: the margins spec fails there and the verdict
    names the member K = 1.6."""
    spec = load_spec({"name": "m-circle", "parameters": {"K": {"min": 1, "max": 1.6}},
                      "tunables": {"g": {"min": 0.5, "max": 2}}, "blocks": {"L": "g*K/(s*(s + 1))"},
                      "loop": {"L": "L"},
                      "specs": [{"name": "robust_stability", "kind": "robust_stability", "bound": 1.5,
                                 "omega": {"min": 0.01, "max": 100}},
                                {"name": "margins", "kind": "margins", "phase_margin_deg": 45}],
                      "objective": "g", "check": {"random_members": 50}})
    report = qftopt.check(spec, {"g": 1.0})
    assert report.specs[0].met and report.specs[0].worst_margin_db > 0.1
    pm = report.responses[0].requirements[0]
    wc = np.sqrt((np.sqrt(1 + 4 * 1.6 ** 2) - 1) / 2)
    assert pm.value == pytest.approx(90 - np.degrees(np.arctan(wc)), abs=0.01)
    assert pm.member["K"] == pytest.approx(1.6) and not pm.met
    assert not report.verified
    shown = f"margins fails: phase margin {90 - np.degrees(np.arctan(wc)):.2f}°"
    assert shown in report.verdict_summary and "'K': 1.6" in report.verdict_summary


def test_a_conditionally_stable_loop_is_judged_on_its_gain_reduction_margin():
    """L = K(s + 1)²/(s³(0.05 s + 1)) is closed-loop stable and crosses −180° from below at
    1.054 rad/s with |L| above 0 dB (python-control: +11.13 dB at K = 2, a gain *reduction* of
    11.13 dB destabilizes it): 6 dB both ways is met, 12 dB is not."""
    def spec(gm):
        return load_spec({"name": "cond", "parameters": {"K": {"value": 2.0}}, "tunables": {"g": {"min": 0.5, "max": 2}},
                          "blocks": {"L": "g*K*(s + 1)**2/(s**3*(0.05*s + 1))"}, "loop": {"L": "L"},
                          "specs": [{"name": "m", "kind": "margins", "gain_margin_db": gm}], "objective": "g"})

    s = control.tf("s")
    gms, *_ = control.stability_margins(2 * (s + 1) ** 2 / (s ** 3 * (0.05 * s + 1)), returnall=True)
    ok, short = qftopt.check(spec(6), {"g": 1.0}), qftopt.check(spec(12), {"g": 1.0})
    assert ok.stable and ok.verified
    q = ok.responses[0].requirements[0]
    assert q.value == pytest.approx(20 * np.log10(gms[0]), abs=0.01) and q.value < 0
    assert not short.verified and "gain reduction" in short.verdict_summary


STEP_FAMILY = dict(PID_FAMILY, specs=[{"name": "step", "kind": "step", "expr": "T", "overshoot": 0.2,
                                       "settling_time": 12, "rise_time": 3, "horizon": 30}])


def test_step_figures_agree_with_a_fine_python_control_step_response():
    """The worst member's overshoot, settling time (2 %) and 10–90 % rise time against
    python-control's step response of its closed loop on a 60 001-point grid (``step_info``):
    overshoot to 1e-4 of the final value, times to 1e-3 s."""
    spec = load_spec(dict(STEP_FAMILY, check={"random_members": 40}))
    report = qftopt.check(spec, PID_DESIGN)
    s = control.tf("s")
    C = PID_DESIGN["kp"] + PID_DESIGN["ki"] / s + PID_DESIGN["kd"] * s / (0.05 * s + 1)
    for q in report.responses[0].requirements:
        k, tau = q.member["k"], q.member["tau"]
        T = control.feedback(C * k / ((tau * s + 1) * (0.2 * s + 1) * s), 1)
        t = np.linspace(0, 30, 60_001)
        y = control.step_response(T, T=t).outputs.ravel()
        final = control.dcgain(T)
        info = control.step_info(y, t, yfinal=final)
        if q.name == "overshoot":
            assert q.value == pytest.approx((y.max() - final) / final, abs=1e-4)
        elif q.name == "settling_time":
            assert q.value == pytest.approx(info["SettlingTime"], abs=1e-3)
        elif q.name == "rise_time":
            assert q.value == pytest.approx(info["RiseTime"], abs=1e-3)


def test_exact_step_responses_agree_with_python_control():
    """Cascade realization and matrix exponentials against python-control on the same grid:
    1e-10 of the response's scale, on 8 seeded random stable systems (real and complex poles)."""
    rng = np.random.default_rng(11)
    for _ in range(8):
        poles = []
        while len(poles) < 5:
            if rng.random() < 0.5:
                w, z = 10 ** rng.uniform(-0.5, 1), rng.uniform(0.05, 0.9)
                poles += [complex(-z * w, w * np.sqrt(1 - z * z)), complex(-z * w, -w * np.sqrt(1 - z * z))]
            else:
                poles.append(complex(-10 ** rng.uniform(-0.5, 1.5), 0))
        zeros = list(-10 ** rng.uniform(-1, 1, size=2))
        k = float(10 ** rng.uniform(-1, 1))
        sr = StepResponses(qftopt.expressions.zpk.Zpk([k], [zeros], [poles]), 20.0, 2001)
        ref = control.step_response(control.zpk(zeros, poles, k), T=sr.t).outputs.ravel()
        assert np.max(np.abs(sr.y[0] - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_the_nlp_step_channels_agree_with_the_checkers_exact_response():
    """The NLP's overshoot channel (CasADi: companion form, Padé and squarings) gives the
    checker's exact response at every sample, to 1e-9, at seeded random designs."""
    from qftopt.synthesis.exchange import Exchange
    from qftopt.synthesis.options import SolveOptions

    spec = load_spec(STEP_FAMILY)
    ex = Exchange(spec, SolveOptions())
    k = ex.samples.channel(0, "overshoot")
    ss = ex.samples.sets[k]
    rng = np.random.default_rng(5)
    for _ in range(3):
        design = {"kp": rng.uniform(0.3, 2), "ki": rng.uniform(0.005, 0.3), "kd": rng.uniform(0.2, 2)}
        value = ss.values_db(ex.scaling.to_x(design))  # 100·(0.2·F − (y − F)), F = 1 (integral action)
        y_nlp = 1 + 0.2 - value / 100
        tf = transfer_functions(spec, ex.samples.family, design, {"f": spec.responses[0].expr})["f"]
        sr = StepResponses(tf, 30, 3)
        exact = np.array([sr.at(np.full(len(ss.omega), i), ss.omega) for i in range(len(tf))])
        np.testing.assert_allclose(y_nlp, exact, atol=1e-9)


def test_outside_the_exclusion_diamond_at_every_frequency_the_margins_hold():
    """Sufficiency of the NLP's region: 40 seeded random loops (gain, delay, poles); wherever
    the smoothed diamond value D ≥ 0 on a dense grid (4000 points over 6 decades), the exact
    margins of the checker meet the requirement; and loops that fail it are found too."""
    item = load_spec(dict(PID_FAMILY, specs=[{"name": "m", "kind": "margins", "gain_margin_db": 6,
                                              "phase_margin_deg": 45}])).responses[0]
    rng = np.random.default_rng(2)
    w = np.logspace(-3, 3, 4000)
    outside, failing = 0, 0
    for _ in range(40):
        poles = [0.0] + list(-10 ** rng.uniform(-1.5, 1.5, size=rng.integers(1, 4)))
        zeros = list(-10 ** rng.uniform(-1.5, 1.5, size=rng.integers(0, len(poles) - 1)))
        k, td = float(10 ** rng.uniform(-1, 1)), float(rng.uniform(0, 0.3))
        tf = qftopt.expressions.zpk.Zpk([k * np.prod(np.abs(poles[1:])) / max(np.prod(np.abs(zeros)), 1e-300)],
                                        [zeros], [poles], [td])
        value = tf(1j * w)[0]
        d = MARGINS.nichols(item, value.real, value.imag)
        gm, _, pm, _ = member_margins(tf)
        met = all(m[0] >= -1e-9 for m in MARGINS.member_margins(item, gm, pm).values())
        if d.min() >= 0:
            outside += 1
            assert met
        failing += not met
    assert outside >= 5 and failing >= 5  # both sides were exercised


def test_a_step_spec_is_not_certified():
    """The certifier has no enclosures of step responses: a step spec is undecided, with why."""
    from qftopt.certify import certify

    spec = load_spec(dict(STEP_FAMILY, check={"random_members": 10}))
    cert = certify(spec, PID_DESIGN, executor="serial")
    assert cert.status == "undecided"
    assert cert.specs["step"]["status"] == "undecided" and "does not cover the 'step' kind" in cert.specs["step"]["reason"]


def test_the_response_kinds_leave_the_kinds_registry_of_frequency_kinds_alone():
    assert kind_of(load_spec(PID_FAMILY).responses[0]) is MARGINS
    assert set(qftopt.kinds.KINDS) == {"upper", "lower", "spread"}
    assert set(qftopt.kinds.RESPONSE_KINDS) == {"margins", "step"}


def test_a_copy_of_the_forms_with_a_tied_gain_loads(forms):
    data = copy.deepcopy(forms.raw)
    data["tunables"]["kd"] = {"expr": "0.25*kp"}
    spec = load_spec(data)
    assert spec.free_tunables == ["kp", "ki"] and spec.derived_values({"kp": 2.0, "ki": 1.0}) == {"kd": 0.5}
