"""Sampled loops (qftopt/spec/sampled.py, qftopt/verify/sampled.py, the NLP's rows in w).

Reference values: the stability limit of an integrator ``1/s`` behind a zero-order hold with a
gain ``K`` (``G(z) = T/(z − 1)``; the closed-loop pole ``z = 1 − KT`` is inside the unit circle
for ``0 < K < 2/T``; with one sample of computation delay ``z² − z + KT``, Jury's test gives
``0 < K < 1/T``), and the continuous loop, which the sampled one tends to as ``T → 0``.
"""

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.errors import SpecError
from qftopt.evaluate.response import frequency_response
from qftopt.spec import members as mem
from qftopt.spec.format import CheckSettings

QUICK = CheckSettings(random_members=20, worst_case_search=False, instability_search=False)

DOCUMENTED_YAML = """
sampling_time: 0.01            # s; the loop is sampled: ZOH at the plant input, sampler at its output
computation_delay: 1           # optional, whole samples of delay from sample to output (default 0)
controller:
  - {name: C, structure: lead_lag, discretization: tustin}   # tustin | zoh | matched | prewarp: w
  - {name: R, structure: pid, filter: true, discretization: tustin}
parameters:
  k: {min: 1, max: 2}
blocks:
  P: k/(s*(s + 1))
  L: C*R*P
loop: {L: L, P: P, C: C}
specs:
  - {name: rs, kind: robust_stability, bound: 1.3, omega: {min: 0.1, max: 300}}
objective: C_k
"""


def test_the_documented_yaml_loads_as_written(tmp_path):
    path = tmp_path / "digital.yaml"
    path.write_text(DOCUMENTED_YAML)
    spec = qftopt.load_spec(str(path))
    loop = spec.sampled
    assert loop.sampling_time == 0.01 and loop.computation_delay == 1
    assert {n: d.method for n, d in loop.controllers.items()} == {"C": "tustin", "R": "tustin"}
    assert list(loop.held.values())[0].id == "P"


def integrator(K_max=1000.0, delay=0):
    return {"sampling_time": 0.01, "computation_delay": delay, "parameters": {"g": 1.0},
            "tunables": {"K": {"min": 0.1, "max": K_max}}, "blocks": {"P": "g/s", "C": "K + 0*s", "L": "C*P"},
            "loop": {"L": "L", "P": "P", "C": "C"},
            "specs": [{"name": "rs", "kind": "robust_stability", "bound": 100, "omega": {"min": 0.01, "max": 300}}],
            "objective": "K"}


@pytest.mark.parametrize("delay, limit", [(0, 2 / 0.01), (1, 1 / 0.01)])
def test_stability_limit_of_a_held_integrator(delay, limit):
    spec = qftopt.load_spec(integrator(delay=delay))
    inside = qftopt.check(spec, {"K": 0.98 * limit}, QUICK)
    outside = qftopt.check(spec, {"K": 1.02 * limit}, QUICK)
    assert inside.stable and inside.stability.nyquist_agrees
    assert inside.stability.max_pole_radius < 1
    assert not outside.stable and outside.stability.nyquist_agrees
    assert outside.stability.max_pole_radius > 1


def test_the_least_damped_pole_is_the_discrete_poles_continuous_equivalent():
    """The held integrator at K = 0.5/T: the closed-loop pole z = 1 − KT = 0.5, whose continuous
    equivalent is s = ln(0.5)/T = −69.31 1/s (real: damping ratio 1)."""
    spec = qftopt.load_spec(integrator())
    st = qftopt.check(spec, {"K": 0.5 / 0.01}, QUICK).stability
    assert st.max_pole_radius == pytest.approx(0.5, rel=1e-12)
    assert st.stability_degree == pytest.approx(-np.log(0.5) / 0.01, rel=1e-12)
    assert st.least_damped["pole_real"] == pytest.approx(np.log(0.5) / 0.01, rel=1e-12)
    assert st.least_damped["damping_ratio"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("delay, limit", [(0, 2 / 0.01), (1, 1 / 0.01)])
def test_nlp_rows_in_w_have_the_same_limit(delay, limit):
    from qftopt.synthesis.nlp import Scaling
    from qftopt.synthesis.nlp_stability import StabilityModel, StabilitySet

    spec = qftopt.load_spec(integrator(delay=delay))
    scaling = Scaling(spec)
    model = StabilityModel(spec, scaling)
    fam = mem.design_members(spec)
    for factor, stable in ((0.98, True), (1.02, False)):
        x = scaling.to_x({"K": factor * limit})
        sset = StabilitySet(model, fam, x, 0.0, [x])
        assert (sset.worst(x) > 0) == stable, factor


def paper(T, extra=None):
    with open("specs/paper.yaml") as fh:
        data = yaml.safe_load(fh)
    data.update({"sampling_time": T, "discretization": "tustin"})
    data.pop("simulation")
    data.update(extra or {})
    return data


def test_the_papers_loop_is_derived_into_held_and_continuous_paths():
    spec = qftopt.load_spec(paper(1e-3))
    from qftopt.expressions import expr as ex

    held = sorted(ex.to_text(v) for v in spec.sampled.held.values())
    assert "(G1 * G2)" in held and "((G1 * G2) / A)" in held and len(held) == 3
    assert [ex.to_text(v) for v in spec.sampled.continuous.values()] == ["G2"]   # the load force's own path in TD
    assert set(spec.sampled.controllers) == {"Gc", "H"}


def test_as_T_goes_to_zero_the_sampled_loop_is_the_continuous_one():
    design = {"Kp": 20, "Ki": 26, "K_PL": 0.5e-5, "tau_HP": 1 / 15}
    omega = np.logspace(-1, 2, 30)
    cont = qftopt.load_spec("specs/paper.yaml")
    fam = mem.design_members(cont)
    want = frequency_response(cont, fam, design, {i.name: i.expr for i in cont.specs[:2]}, omega)
    spec = qftopt.load_spec(paper(1e-6))
    got = frequency_response(spec, fam, design, {i.name: i.expr for i in spec.specs[:2]}, omega)
    for name in want:   # the hold lags by ωT/2: 5e-5 rad at 100 rad/s
        np.testing.assert_allclose(got[name], want[name], rtol=2e-4)


def test_the_screenings_batched_responses_are_the_sampled_loops():
    """Several designs at once (the global phase's screening) give each design's own response."""
    from qftopt.evaluate.response import responses_at_designs

    spec = qftopt.load_spec(paper(1e-3))
    fam = mem.design_members(spec)
    omega = np.logspace(-1, 2.5, 25)
    designs = [{"Kp": 20, "Ki": 26, "K_PL": 0.5e-5, "tau_HP": 1 / 15},
               {"Kp": 12, "Ki": 40, "K_PL": 1e-5, "tau_HP": 0.1}]
    item = spec.specs[0]
    got = responses_at_designs(spec, fam, designs, item.expr, omega)
    for d, row in zip(designs, got):
        want = frequency_response(spec, fam, d, {"f": item.expr}, omega)["f"]
        np.testing.assert_allclose(row, want, rtol=1e-12)


def test_members_at_their_own_frequencies_are_each_member_alone():
    """The worst-case search evaluates each member at its own points: batched, bit for bit the same."""
    from qftopt.evaluate import discrete
    from qftopt.evaluate.hold import warp

    spec = qftopt.load_spec(paper(1e-3))
    fam = mem.concat([mem.design_members(spec), mem.random_members(spec, 20, 3)])
    s = 1j * warp(np.random.default_rng(0).uniform(0.1, 3000, size=(len(fam), 7)), 1e-3)
    for name in spec.sampled.held:
        forms = discrete.held_forms(spec, name, fam.values)
        alone = np.array([forms.take([i])(s[i])[0] for i in range(len(forms))])
        np.testing.assert_array_equal(discrete._per_member(forms, s), alone)


def test_a_range_above_nyquist_names_its_key():
    with pytest.raises(SpecError, match=r"specs\[0\]\.omega\.max: .*Nyquist frequency π/T = 314\.159"):
        qftopt.load_spec(paper(0.01))


@pytest.mark.parametrize("method", ["zoh", "matched"])
def test_maps_not_implemented_are_refused_with_their_key(method):
    data = yaml.safe_load(DOCUMENTED_YAML)
    data["controller"][0]["discretization"] = method
    with pytest.raises(SpecError, match=r"controller\[0\]\.discretization: the .* map is not implemented"):
        qftopt.load_spec(data)


def test_response_kinds_are_refused_in_a_sampled_loop_with_their_key():
    data = integrator()
    data["specs"].append({"name": "m", "kind": "margins", "gain_margin_db": 6, "phase_margin_deg": 45})
    with pytest.raises(SpecError, match=r"specs\[1\]\.kind: the margins kind .* frequency-response kinds only"):
        qftopt.load_spec(data)


def test_sampled_keys_need_sampling_time():
    data = yaml.safe_load(DOCUMENTED_YAML)
    data.pop("sampling_time")
    with pytest.raises(SpecError, match="computation_delay: computation_delay needs sampling_time"):
        qftopt.load_spec(data)
    data.pop("computation_delay")
    data["controller"] = [{"name": "C", "structure": "z_pi"}]
    with pytest.raises(SpecError, match=r"controller\[0\]\.structure: a z_pi controller is written in z"):
        qftopt.load_spec(data)


def test_the_certifier_and_the_views_say_they_do_not_cover_sampled_loops():
    spec = qftopt.load_spec(paper(1e-3))
    from qftopt.certify.run import certification_tolerance

    with pytest.raises(SpecError, match="the certifier does not yet cover sampled loops"):
        certification_tolerance(spec)
    from qftopt.views.settings import require_loop, resolve

    with pytest.raises(SpecError, match="a sampled loop"):
        require_loop(spec, resolve(spec))


def test_a_sampled_verdict_does_not_offer_certify_and_the_cli_refuses_it_at_once():
    import subprocess
    import sys

    from qftopt.views.text import format_report

    spec = qftopt.load_spec("specs/digital/qft-toolbox-ex12-3ms.yaml")
    r = qftopt.check(spec, spec.reference_designs["published"], QUICK)
    last = format_report(spec, r).splitlines()[-1]
    assert r.verified and "--certify" not in last and "the certifier does not cover sampled loops" in last
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", "specs/digital/qft-toolbox-ex12-3ms.yaml",
                           "--design", "published", "--certify"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    assert proc.stderr.strip().endswith("--certify: the certifier does not yet cover sampled loops (sampling_time): "
                                        "its enclosures are of continuous plants, not of their zero-order-hold "
                                        "equivalents; the checker's verdict on the discrete loop (sampled members) "
                                        "is the strongest one given")


def test_margins_of_the_sampled_loop_lie_below_nyquist():
    spec = qftopt.load_spec(paper(5e-3, {"specs": [
        {"name": "rs", "kind": "upper", "expr": "T", "bound": 1.24, "omega": {"min": 0.1, "max": 600}}]}))
    report = qftopt.check(spec, spec.reference_designs["hand"], QUICK)
    m = report.margins
    assert m.gain_margin_omega < np.pi / 5e-3 and m.phase_margin_omega < np.pi / 5e-3
    cont = qftopt.check("specs/paper.yaml", spec.reference_designs["hand"], QUICK).margins
    # the hold's lag, about ωT/2 at the crossover, costs phase margin
    lag = np.degrees(cont.phase_margin_omega * 5e-3 / 2)
    assert cont.phase_margin_deg - m.phase_margin_deg == pytest.approx(lag, rel=0.2)


@pytest.mark.slow
def test_the_papers_optimum_is_recovered_as_T_goes_to_zero():
    """At T = 1e-4 s within 0.5 % of the continuous optimum Kp = 14.5588 V/m (docs/paper.md)."""
    result = qftopt.solve(paper(1e-4))
    assert result.status == "verified"
    assert result.objective == pytest.approx(14.5588, rel=5e-3)
