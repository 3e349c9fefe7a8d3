"""Input a control engineer writes by hand: bounds in dB, improper controllers, negative delays,
box limits, the solve's progress option, --design with --set, python-control systems of a delay.

Small problems built here; closed forms of the delayed integrator ``L = g·K·exp(-tau·s)/s``
as in test_delay.py.
"""

import json

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.cli import main
from qftopt.errors import SpecError
from qftopt.spec.box import at_box_limits
from qftopt.views.text import format_solve


def _servo(**blocks):
    raw = {
        "name": "servo",
        "parameters": {"k": {"min": 1.0, "max": 4.0}},
        "tunables": {"K": {"min": 0.1, "max": 100.0, "unit": "V/m"}, "zc": {"min": 0.1, "max": 100.0, "unit": "rad/s"}},
        "blocks": {"P": "k/(s*(s + 2))", "C": "K*(s/zc + 1)/(s/100 + 1)", **blocks},
        "loop": {"C": "C", "P": "P"},
        "specs": [{"name": "rs", "kind": "robust_stability", "bound": 1.3, "omega": {"min": 0.1, "max": 100}}],
        "objective": "K",
        "reference_designs": {"hand": {"K": 2.0, "zc": 5.0}},
        "check": {"random_members": 10, "worst_case_search": False},
    }
    return raw


def _write(tmp_path, raw):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return str(path)


def test_a_negative_magnitude_bound_exits_2_with_its_key_path(tmp_path, capsys):
    raw = _servo()
    raw["specs"][0]["bound"] = -6
    assert main(["check", _write(tmp_path, raw), "--design", "hand"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "spec.yaml: specs[0].bound: expected a magnitude > 0" in err and "bound_db: -6" in err


def test_bound_db_is_a_magnitude_in_db():
    raw = _servo()
    raw["specs"][0].pop("bound")
    raw["specs"][0]["bound_db"] = -6
    spec = qftopt.load_spec(raw)
    from qftopt.evaluate.response import bound_response

    # 10**(-6/20) = 0.50119
    np.testing.assert_allclose(np.abs(bound_response(spec, spec.specs[0].bounds["bound"], np.array([1.0]))), 0.501187,
                               rtol=1e-6)
    raw["specs"][0]["bound"] = 0.5
    with pytest.raises(SpecError, match="not both") as err:
        qftopt.load_spec(raw)
    assert err.value.path == "specs[0].bound_db"


def test_an_improper_controller_block_is_refused():
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(_servo(C="K*(s/zc + 1)"))
    assert err.value.path == "blocks.C"
    assert "improper (1 more zero than poles)" in str(err.value) and "filter pole" in str(err.value)
    with pytest.raises(SpecError) as err:  # a loop with more zeros than poles
        qftopt.load_spec(_servo(P="k*(s + 1)**2/(s + 2)"))
    assert err.value.path == "loop.L"


def test_an_improper_controller_structure_asked_for_is_kept_with_a_note():
    # QFTbx's fopdt problem poses C = k(s + z1)(s + z2)/(s + p1) (specs/literature/fopdt.yaml)
    spec = qftopt.load_spec("specs/literature/fopdt.yaml")
    assert "blocks.C: improper as asked (1 more zero than poles, from controller[0] (C))" in " ".join(spec.notes)
    # a block built from a notch's numerator (a complex_pair zero, 2 zeros) is kept the same way
    raw = _servo(C="K*N/(s/100 + 1)")
    raw["controller"] = [{"name": "N", "structure": "complex_pair", "role": "zero"}]
    raw.pop("reference_designs")
    assert "blocks.C: improper as asked (1 more zero than poles, from controller[0] (N))" in \
        " ".join(qftopt.load_spec(raw).notes)


def test_a_negative_delay_is_named_at_its_parameter():
    raw = _servo(P="k*exp(-td*s)/(s*(s + 2))")
    raw["parameters"]["td"] = {"min": -0.01, "max": 0.05, "unit": "s"}
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(raw)
    assert err.value.path == "parameters.td.min" and "negative delay" in str(err.value)


def test_tunables_at_a_box_limit_are_named():
    spec = qftopt.load_spec(_servo())
    box = at_box_limits(spec, {"K": 100.0, "zc": 0.1 * (1 + 1e-5)})  # zc within 1e-3 of its range of min
    assert [(b["name"], b["limit"]) for b in box] == [("K", "max"), ("zc", "min")]
    assert at_box_limits(spec, {"K": 50.0, "zc": 0.2}) == []  # 0.1 of the range from min: inside


def _gain_only():
    """L = g/(s + 1) with a loose bound: nothing but the box stops g from falling to its min."""
    return {
        "name": "loose",
        "parameters": {"a": {"min": 1.0, "max": 2.0}},
        "tunables": {"g": {"min": 0.01, "max": 10.0, "initial": 1.0}},
        "blocks": {"P": "1/(s + a)", "C": "g*(s + 1)/(s + 1)"},
        "loop": {"C": "C", "P": "P"},
        "specs": [{"name": "rs", "kind": "robust_stability", "bound": 100.0, "omega": {"min": 0.1, "max": 10}}],
        "objective": "g",
        "check": {"random_members": 10, "worst_case_search": False},
    }


def test_the_box_decides_is_in_the_result_the_json_and_the_text(capsys):
    spec = qftopt.load_spec(_gain_only())
    result = qftopt.solve(spec, progress=False, starts=1)
    assert result.verified and result.design["g"] == pytest.approx(0.01, rel=1e-3)
    assert [(b["name"], b["limit"]) for b in result.to_dict()["at_box_limits"]] == [("g", "min")]
    assert "the box decides: g = 0.01 at its min (tunables.g.min = 0.01)" in format_solve(spec, result)
    assert capsys.readouterr().out == ""  # progress=False: quiet


def test_progress_true_prints_one_line_per_round(capsys):
    result = qftopt.solve(_gain_only(), progress=True, starts=1)
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("round")]
    assert len(lines) == len(result.rounds) >= 1
    with pytest.raises(SpecError, match="expected True, False, None or a function"):
        qftopt.solve(_gain_only(), progress="yes")


def test_check_design_with_set_overrides_the_named_design(tmp_path, capsys):
    out = tmp_path / "check.json"
    code = main(["check", _write(tmp_path, _servo()), "--design", "hand", "--set", "K=3", "--json", str(out)])
    assert code in (0, 1)
    assert json.loads(out.read_text())["design"] == {"K": 3.0, "zc": 5.0}  # zc from the design 'hand'
    assert "design 'hand with K=3'" in capsys.readouterr().out


def test_closed_loops_of_a_delayed_loop_use_the_pade_model_of_the_steps():
    from qftopt.evaluate.interop import closed_loops
    from qftopt.evaluate.response import STEP_PADE_ORDER

    raw = _servo(P="k*exp(-0.2*s)/(s*(s + 2))")
    spec = qftopt.load_spec(raw)
    design = spec.reference_designs["hand"]
    (_, sys), = closed_loops(spec, design, "L/(1 + L)", "nominal")
    assert len(sys.den[0][0]) - 1 == 3 + STEP_PADE_ORDER  # C, P, and an order-8 delay
    w = np.array([0.1, 1.0, 5.0])  # ω·tau ≤ 1: the (8, 8) Padé model is exact to far below 1e-8
    k = spec.parameters["k"].nominal
    L = design["K"] * (1j * w / design["zc"] + 1) / (1j * w / 100 + 1) * k * np.exp(-0.2j * w) / (1j * w * (1j * w + 2))
    np.testing.assert_allclose(sys(1j * w), L / (1 + L), rtol=1e-8)
