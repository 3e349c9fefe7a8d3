"""Controller structures, QFT spec kinds, loop margins, design-frequency verdicts, parameter grids,
python-control interop and the jω-axis-pole evaluation."""

import copy

import control
import numpy as np
import pytest

import qftopt
from qftopt import SpecError
from qftopt.spec import members
from qftopt.expressions import expr as ex
from qftopt.evaluate.interop import closed_loops, controller_tf
from qftopt.spec.tf_text import tf_to_expr
from qftopt.evaluate.response import frequency_response
from qftopt.spec.structures import expand_controllers

BASE = {
    "parameters": {"k": {"min": 1, "max": 4}, "a": {"min": 2, "max": 6, "unit": "rad/s"}},
    "blocks": {"P": "k/(s*(s/a + 1))"},
    "controller": [{"name": "C", "structure": "lead_lag", "k": {"min": 0.1, "max": 100}}],
    "loop": {"P": "P", "C": "C"},
    "specs": [{"name": "rs", "kind": "robust_stability", "bound": 1.3, "omega": {"min": 0.01, "max": 1000}}],
    "objective": {"hf_gain": "C"},
    "check": {"points_per_decade": 50, "random_members": 20, "worst_case_search": False},
}


def spec_with(**changes):
    data = copy.deepcopy(BASE)
    data.update(changes)
    return data


def value(text, **names):
    return complex(ex.evaluate(ex.parse(text), ex.NUMPY, lambda n: names[n]))


# --- structures ---------------------------------------------------------------------------------

def test_gain_zero_pole_root_form_with_integrator_and_complex_pair():
    blocks, tun, hf = expand_controllers([{"name": "G", "structure": "gain_zero_pole", "zeros": 1, "poles": 2,
                                           "complex_poles": 1, "integrator": True, "log": True}])
    assert set(tun) == {"G_k", "G_z1", "G_p1", "G_p2", "G_wn_pole1", "G_zeta_pole1"}
    assert tun["G_z1"]["log"] and tun["G_wn_pole1"]["log"] and not tun["G_k"].get("log")
    assert tun["G_zeta_pole1"].get("log") is None
    vals = {"G_k": 3.0, "G_z1": 2.0, "G_p1": 5.0, "G_p2": 7.0, "G_wn_pole1": 10.0, "G_zeta_pole1": 0.3, "s": 1.7j}
    s = vals["s"]
    want = 3 * (s + 2) / (s * (s + 5) * (s + 7) * (s**2 + 2 * 0.3 * 10 * s + 100))
    assert value(blocks["G"], **vals) == pytest.approx(want, rel=1e-12)
    assert hf["G"] == "G_k"


def test_bode_form_hf_gain_and_pid_pi():
    blocks, tun, hf = expand_controllers([
        {"name": "G", "structure": "gain_zero_pole", "form": "bode", "zeros": 1, "complex_poles": 1},
        {"name": "R", "structure": "pid"}, {"name": "Q", "structure": "pi", "prefix": "q"}])
    v = {"G_k": 379.0, "G_z1": 42.0, "G_wn_pole1": 247.0, "G_zeta_pole1": 0.5}
    # the QFT Toolbox Example 1 controller: hf gain 379 * 247^2 / 42
    assert value(hf["G"], **v).real == pytest.approx(379 * 247**2 / 42)
    s = 1e9j
    assert abs(value(blocks["G"], s=s, **v) * s) == pytest.approx(379 * 247**2 / 42, rel=1e-6)
    r = {"R_kp": 2.0, "R_ki": 3.0, "R_kd": 0.5, "R_tf": 0.01}
    assert value(blocks["R"], s=1j, **r) == pytest.approx(2 + 3 / 1j + 0.5j / (0.01j + 1))
    assert value(hf["R"], **r).real == pytest.approx(2 + 0.5 / 0.01)
    assert set(tun) >= {"qkp", "qki"} and hf["Q"] == "qkp"


def test_complex_pair_structure_and_objective_helper_load():
    data = spec_with(controller=[{"name": "C", "structure": "lead_lag", "k": {"min": 0.1, "max": 100}},
                                 {"name": "N", "structure": "complex_pair", "role": "zero",
                                  "wn": {"min": 1, "max": 100, "fixed": 10}}])
    data["blocks"] = {"P": "k/(s*(s/a + 1))", "CN": "C*N"}
    data["loop"] = {"P": "P", "C": "CN"}
    spec = qftopt.load_spec(data)
    assert set(spec.tunables) == {"C_k", "C_z1", "C_p1", "N_wn", "N_zeta"}
    assert spec.tunables["N_wn"].fixed == 10
    assert ex.to_text(spec.objective) == ex.to_text(ex.parse("C_k*C_p1/(C_z1)"))


@pytest.mark.parametrize("entry, path", [
    ({"name": "C", "structure": "lead_lag", "pole": {"min": 0, "max": 10}}, "controller[0].pole.min"),
    ({"name": "C", "structure": "gain_zero_pole", "poles": 1, "p1": {"min": -1, "max": 10}}, "controller[0].p1.min"),
    ({"name": "C", "structure": "pid", "tf": {"min": 0, "max": 1}}, "controller[0].tf.min"),
    ({"name": "C", "structure": "complex_pair", "zeta": {"min": -0.1, "max": 1}}, "controller[0].zeta.min"),
    ({"name": "C", "structure": "pi", "kp": {"min": -5, "max": 5}}, "controller[0].kp"),
    ({"name": "C", "structure": "lead_lags"}, "controller[0].structure"),
    ({"name": "C", "structure": "lead_lag", "zeroes": {}}, "controller[0].zeroes"),
    ({"name": "C", "structure": "pid", "filter": False}, "controller[0].filter"),
    ({"name": "C", "structure": "lead_lag", "zero": {"min": 1, "max": 10, "mx": 3}}, "controller[0].zero.mx"),
])
def test_bad_structures_are_rejected_with_the_key_path(entry, path):
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(spec_with(controller=[entry]))
    assert err.value.path == path


def test_generated_tunable_clash_and_log_bound_checks():
    data = spec_with(tunables={"C_k": {"min": 0, "max": 1}})
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(data)
    assert err.value.path == "tunables.C_k"
    with pytest.raises(SpecError) as err:  # a log-scaled gain needs min > 0
        qftopt.load_spec(spec_with(controller=[{"name": "C", "structure": "lead_lag",
                                               "k": {"min": 0, "max": 10, "log": True}}]))
    assert err.value.path == "tunables.C_k.min"


def test_improper_bound_and_empty_range_are_rejected():
    data = spec_with()
    data["specs"][0]["bound"] = "(s + 1)**2/(s + 3)"
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(data)
    assert err.value.path == "specs[0].bound" and "not proper" in err.value.message
    data["specs"][0]["bound"] = 1.3
    data["specs"][0]["omega"] = {"min": 10, "max": 10}
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(data)
    assert err.value.path == "specs[0].omega"


# --- QFT spec kinds -----------------------------------------------------------------------------

def test_spec_kinds_expand_to_the_generic_ones():
    data = spec_with()
    data["blocks"].update({"F": "1/(s/5 + 1)", "TU": "1.1/(s/4 + 1)", "TL": "0.9/(s/3 + 1)**2"})
    data["loop"]["F"] = "F"
    common = {"omega": {"min": 0.1, "max": 10}}
    data["specs"] = [
        {"name": "rs", "kind": "robust_stability", "bound": 1.3, **common},
        {"name": "sn", "kind": "sensor_noise", "bound": 2, **common},
        {"name": "od", "kind": "sensitivity", "bound": 2, **common},
        {"name": "id", "kind": "input_disturbance", "bound": 2, **common},
        {"name": "ce", "kind": "control_effort", "bound": 100, **common},
        {"name": "tr", "kind": "tracking", "upper": "TU", "lower": "TL", **common},
        {"name": "sp", "kind": "tracking_spread", "upper": "TU", "lower": "TL", **common},
    ]
    spec = qftopt.load_spec(data)
    names = [(i.name, i.kind) for i in spec.specs]
    assert names == [("rs", "upper"), ("sn", "upper"), ("od", "upper"), ("id", "upper"), ("ce", "upper"),
                     ("tr_upper", "upper"), ("tr_lower", "lower"), ("sp", "spread")]
    fam = members.nominal(spec)
    design = {"C_k": 2.0, "C_z1": 1.0, "C_p1": 10.0}
    w = np.array([0.3, 3.0])
    got = frequency_response(spec, fam, design, {i.name: i.expr for i in spec.specs}, w)
    c = 2 * (1j * w + 1) / (1j * w / 10 + 1)
    p = 2.5 / (1j * w * (1j * w / 4 + 1))
    L = c * p
    want = {"rs": L / (1 + L), "od": 1 / (1 + L), "id": p / (1 + L), "ce": c / (1 + L),
            "tr_upper": L / (1 + L) / (1j * w / 5 + 1)}
    for k, v in want.items():
        np.testing.assert_allclose(got[k][0], v, rtol=1e-12)


@pytest.mark.parametrize("item, loop, path", [
    ({"name": "x", "kind": "input_disturbance", "bound": 1, "omega": [1]}, {"L": "C*P"}, "specs[0].kind"),
    ({"name": "x", "kind": "tracking", "upper": 1, "lower": 0.5, "omega": [1]}, {"L": "C*P"}, "specs[0].kind"),
    ({"name": "x", "kind": "robust_stability", "expr": "C", "bound": 1, "omega": [1]}, {"L": "C*P"}, "specs[0].expr"),
    ({"name": "x", "kind": "robust_stability", "bound": 1, "omega": [1]}, None, "specs[0].kind"),
    ({"name": "x", "kind": "robust_stabilty", "bound": 1, "omega": [1]}, {"L": "C*P"}, "specs[0].kind"),
])
def test_bad_spec_kinds(item, loop, path):
    data = spec_with(specs=[item])
    if loop is None:
        del data["loop"]
    else:
        data["loop"] = loop
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(data)
    assert err.value.path == path


# --- margins and the two verdicts ---------------------------------------------------------------

def test_loop_margins_agree_with_python_control():
    spec = qftopt.load_spec(BASE)
    design = {"C_k": 2.0, "C_z1": 1.0, "C_p1": 10.0}
    r = qftopt.check(spec, design)
    m = r.margins
    worst = None
    for member, sys in closed_loops(spec, design, "L", members.design_members(spec)):
        gm, pm, *_ = control.stability_margins(sys)
        worst = pm if worst is None else min(worst, pm)
    assert m.phase_margin_deg == pytest.approx(worst, abs=1e-6)
    assert m.gain_margin_omega is None and m.gain_margin_db == np.inf   # type 1 + lead: no phase crossover
    assert m.phase_margin_member["k"] == 4


def test_a_design_passing_only_at_the_design_frequencies_is_shown_as_such():
    data = spec_with()
    data["specs"][0]["design_frequencies"] = [0.01, 100, 1000]   # skips the resonance near 3 rad/s
    spec = qftopt.load_spec(data)
    r = qftopt.check(spec, {"C_k": 4.0, "C_z1": 1.0, "C_p1": 1.5})
    s = r.specs[0]
    assert r.design_frequency_mode and r.design_frequency_verdict and s.design_frequency_met
    assert not r.verified and not s.met and 0.3 < s.omega < 30
    assert s.design_frequencies == [0.01, 100, 1000]
    assert "between the design frequencies 0.01 and 100 rad/s" in r.verdict_summary
    from qftopt.views.text import format_report
    text = format_report(spec, r)
    assert "passes at the design frequencies but NOT on the dense range" in text
    d = r.to_dict()
    assert d["design_frequency_verdict"] is True and d["specs"][0]["design_frequency_margin_db"] > 0


# --- parameter grids ----------------------------------------------------------------------------

def test_25_by_25_grid_linear_and_log():
    data = spec_with(sampling={"grid": {"k": 25, "a": 25}, "grid_log": ["a"], "include_nominal": False})
    spec = qftopt.load_spec(data)
    fam = members.design_members(spec)
    assert len(fam) == 625
    assert np.allclose(np.unique(fam.values["k"]), np.linspace(1, 4, 25))
    assert np.allclose(np.unique(fam.values["a"]), np.geomspace(2, 6, 25))
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(spec_with(sampling={"grid": {"k": 5}, "grid_log": ["a"]}))
    assert err.value.path == "sampling.grid_log[0]"


# --- python-control interop ---------------------------------------------------------------------

def test_transfer_function_objects_in_a_dict_spec():
    data = spec_with()
    data["blocks"]["W"] = control.tf([1, 0], [1, 2])
    data["specs"].append({"name": "od", "kind": "sensitivity", "bound": control.tf([1, 0], [1, 2]),
                          "omega": {"min": 0.01, "max": 1}})
    spec = qftopt.load_spec(data)
    assert value(spec.block_text["W"], s=2j) == pytest.approx(2j / (2j + 2))
    assert tf_to_expr(control.tf([2, 0, 1], [1, 3])) == "(2.0*s**2 + 1.0)/(1.0*s + 3.0)"
    with pytest.raises(SpecError) as err:
        data["blocks"]["W"] = control.tf([1], [1, 2], 0.1)
        qftopt.load_spec(data)
    assert err.value.path == "blocks.W"


def test_controller_and_closed_loop_export():
    spec = qftopt.load_spec(BASE)
    design = {"C_k": 2.0, "C_z1": 1.0, "C_p1": 10.0}
    c = controller_tf(spec, design, "C")
    assert complex(c(1j)) == pytest.approx(2 * (1j + 1) / (0.1j + 1))
    loops = closed_loops(spec, design, "L/(1 + L)")
    assert len(loops) == len(members.design_members(spec))
    member, t = loops[0]
    assert t.ninputs == 1 and len(control.poles(t)) == 3   # C (1) + P (2), nothing cancelled
    assert np.all(control.poles(t).real < 0)


# --- jω-axis plant poles ------------------------------------------------------------------------

def test_closed_loop_finite_at_a_plant_pole_on_the_grid():
    # P = k/(s (s^2 + 1)): undamped pole at 1 rad/s, on every log grid. L/(1+L) is inf/inf there
    # block by block; the exact form has |T(j1)| = 1.
    data = spec_with(blocks={"P": "k/(s*(s**2 + 1))"})
    spec = qftopt.load_spec(data)
    fam = members.nominal(spec)
    design = {"C_k": 0.1, "C_z1": 0.1, "C_p1": 10.0}
    out = frequency_response(spec, fam, design, {"T": spec.specs[0].expr, "P": ex.parse("P")},
                             np.array([0.5, 1.0, 2.0]))
    assert np.isfinite(out["T"]).all() and abs(out["T"][0, 1]) == pytest.approx(1.0)
    assert not np.isfinite(out["P"][0, 1])   # a genuine pole stays infinite


def test_paper_hand_design_loop_margins(paper_reports, paper_spec):
    # loop broken at the valve input, L = LO + LI (specs/paper.yaml `loop`)
    r = paper_reports["hand"]
    assert r.margins.loop == "LO + LI"
    assert r.margins.gain_margin_omega is None                    # no phase crossover for any member
    assert r.margins.phase_margin_deg == pytest.approx(65.2, abs=0.1)
    assert 7.5 < r.margins.phase_margin_omega < 8.5
    member = {k: v for k, v in r.margins.phase_margin_member.items() if k != "origin"}
    (_, sys), = closed_loops(paper_spec, paper_spec.reference_designs["hand"], "L", [member])
    assert control.stability_margins(sys)[1] == pytest.approx(r.margins.phase_margin_deg, abs=1e-6)
    # the PI-only design has a phase crossover: 6.4 dB gain margin near 41 rad/s
    assert paper_reports["pi_only"].margins.gain_margin_db == pytest.approx(6.41, abs=0.02)


def test_margins_merged_from_two_parts_equal_one_pass_over_all(paper_reports, paper_spec):
    # The checker computes the sampled members' margins in a background thread and the worst-case
    # search's members apart, then merges: merging two parts must give one pass over all members
    # (up to the bisection's resolution: each part brackets on its own grid).
    import importlib

    check_mod = importlib.import_module("qftopt.verify.check")
    design = paper_spec.validate_design(paper_spec.reference_designs["pi_only"])
    family = members.concat([members.design_members(paper_spec), members.random_members(paper_spec, 300, 3)])
    half = len(family) // 2
    whole = check_mod._margins_of(paper_spec, design, family)
    merged = check_mod._merge_margins(
        check_mod._margins_of(paper_spec, design, family.take(np.arange(half))),
        check_mod._margins_of(paper_spec, design, family.take(np.arange(half, len(family)))))
    assert merged.members == whole.members == len(family)
    assert merged.gain_margin_db == pytest.approx(whole.gain_margin_db, abs=1e-9)
    assert merged.phase_margin_deg == pytest.approx(whole.phase_margin_deg, abs=1e-9)
    assert merged.gain_margin_member == whole.gain_margin_member
    assert merged.phase_margin_member == whole.phase_margin_member
    assert np.isfinite(whole.gain_margin_db)  # pi_only has a phase crossover: both kinds compared
    r = paper_reports["pi_only"]
    assert r.margins.members == r.members_checked  # the search's members are included
