"""The hook between the report, the CLI and a nonlinear model (:mod:`qftopt.validation`).

A second model, registered here, reaches the report, ``qftopt simulate`` and the errors of
``qftopt measure`` through the same hook as the pneumatic servo; the servo's results through
the report are those of its own functions, bit for bit.
"""

import base64
import copy
import json

import pytest
import yaml

import qftopt
from qftopt import report as rp
from qftopt import validation
from qftopt.cli import main
from qftopt.errors import SpecError
from qftopt.servo import simulation as sm
from qftopt.servo.section import parse_simulation
from qftopt.servo.validation import PNEUMATIC
from qftopt.views import prefilter as pf

from test_files import TINY
from test_report_speed import _drop_seconds, _same


class LagSection:
    """The section of the test model: ``report`` and ``scenarios``, as the hook requires."""

    def __init__(self, data):
        self.report = data.get("report", True)
        self.scenarios = {"hold": None}


class Lag(validation.NonlinearModel):
    """A test model: its result for a design is the design's ``Kp`` and the prefilter it was given."""

    name = "lag"
    title = "the test lag"

    def __init__(self):
        self.calls = []

    def parse(self, spec):
        return LagSection(spec.raw["simulation"])

    def simulate(self, spec, designs, *, scenario=None, fitted_prefilters=None, settings=None, workers=None,
                 quiet=False):
        self.calls.append({"designs": list(designs), "scenario": scenario, "workers": workers})
        fitted = fitted_prefilters or {}
        return {n: {"name": n, "Kp": float(d["Kp"]), "prefilter": n in fitted} for n, d in designs.items()}

    def summary_lines(self, results):
        return [f"lag {n}: Kp {r['Kp']:g} V/m" for n, r in results.items()]

    def to_dict(self, spec, results):
        return {"model": self.name, "designs": {n: dict(r) for n, r in results.items()}}

    def result_png(self, result):
        return b"\x89PNG lag " + result["name"].encode()

    def html_section(self, spec, results, images=None):
        images = images or {n: self.result_png(r) for n, r in results.items()}
        return "<h2>Lag model</h2>" + "".join(
            f"<p>{n}: Kp {r['Kp']:g}</p><img src=\"data:image/png;base64,{base64.b64encode(images[n]).decode()}\">"
            for n, r in results.items())

    def write_plots(self, spec, results, out_dir):
        return []


@pytest.fixture
def lag(monkeypatch):
    model = Lag()
    monkeypatch.setitem(validation.MODELS, "lag", model)
    return model


def _tiny(tmp_path, **section):
    raw = yaml.safe_load(TINY)
    raw["reference_designs"]["other"] = {"Kp": 8.0, "Ki": 3.0}
    raw["simulation"] = {"model": "lag", **section}
    path = tmp_path / "tiny_lag.yaml"
    path.write_text(yaml.safe_dump(raw), encoding="utf-8")
    return str(path)


# --------------------------------------------------------------------------- the registry


def test_the_pneumatic_servo_is_registered(paper_spec):
    assert validation.model_named("pneumatic") is PNEUMATIC
    assert isinstance(PNEUMATIC, validation.NonlinearModel) and PNEUMATIC.measures
    found = validation.spec_validation(paper_spec)
    assert found.model is PNEUMATIC and found.section.model == "pneumatic" and found.in_report
    assert list(found.section.scenarios) == list(parse_simulation(paper_spec).scenarios)


def test_a_section_without_model_key_is_the_default_model(raw):
    raw["simulation"].pop("model")
    assert validation.spec_validation(qftopt.load_spec(raw)).model is PNEUMATIC


def test_no_section_no_validation(raw):
    raw.pop("simulation")
    assert validation.spec_validation(qftopt.load_spec(raw)) is None


@pytest.mark.parametrize("name, words", [
    ("hydraulic", ["unknown model 'hydraulic'", "models: pneumatic"]),
    ("pneumatc", ["unknown model 'pneumatc'", "did you mean 'pneumatic'?"]),
    (3, ["expected a model name (a string), got int"]),
])
def test_an_unknown_model_names_the_key(raw, name, words):
    raw["simulation"]["model"] = name
    with pytest.raises(SpecError) as info:
        validation.spec_validation(qftopt.load_spec(raw))
    assert info.value.path == "simulation.model" and info.value.file == "<dict>"
    assert all(w in str(info.value) for w in words), str(info.value)


def test_a_registered_model_is_found_and_the_servo_parser_refuses_its_section(tmp_path, lag):
    spec = qftopt.load_spec(_tiny(tmp_path))
    found = validation.spec_validation(spec)
    assert found.model is lag and found.in_report
    with pytest.raises(SpecError, match="the test lag") as info:
        parse_simulation(spec)
    assert info.value.path == "simulation.model"


# --------------------------------------------------------------------------- the report and the CLI reach it


def test_a_registered_model_reaches_the_report(tmp_path, lag, capsys):
    spec_file = _tiny(tmp_path)
    page = tmp_path / "r.html"
    assert main(["report", spec_file, "--design", "start", "--design", "other", "--out", str(page)]) in (0, 1)
    html = page.read_text()
    assert "<h2>Lag model</h2>" in html and "<p>start: Kp 5</p>" in html and "<p>other: Kp 8</p>" in html
    assert lag.calls[-1]["designs"] == ["start", "other"]


def test_the_report_pool_hands_the_models_images_to_its_section(tmp_path, lag):
    spec = qftopt.load_spec(_tiny(tmp_path))
    designs = {n: spec.reference_designs[n] for n in ("start", "other")}
    analyses = rp.analyze_all(spec, designs, quiet=True, workers=1)
    out = rp.render_outputs(spec, designs, analyses, formats=("png",), quiet=True)
    assert out["simulation"] == {"start": {"name": "start", "Kp": 5.0, "prefilter": False},
                                 "other": {"name": "other", "Kp": 8.0, "prefilter": False}}
    assert out["simulation_images"] == {n: b"\x89PNG lag " + n.encode() for n in designs}
    page = rp.render(spec, analyses, simulation=out["simulation"], figures=out["figures"],
                     simulation_images=out["simulation_images"])
    assert base64.b64encode(b"\x89PNG lag other").decode() in page


def test_report_false_leaves_the_models_section_out(tmp_path, lag):
    spec = qftopt.load_spec(_tiny(tmp_path, report=False))
    assert rp.simulation_results(spec, {"start": spec.reference_designs["start"]}) is None
    assert lag.calls == []


def test_simulate_command_reaches_a_registered_model(tmp_path, lag, capsys):
    spec_file = _tiny(tmp_path)
    out = tmp_path / "lag.json"
    assert main(["simulate", spec_file, "--design", "other", "--scenario", "hold", "--json", str(out)]) == 0
    assert "lag other: Kp 8 V/m" in capsys.readouterr().out
    assert json.loads(out.read_text()) == {"model": "lag", "designs": {"other": {"name": "other", "Kp": 8.0,
                                                                               "prefilter": False}}}
    assert lag.calls == [{"designs": ["other"], "scenario": "hold", "workers": None}]
    assert main(["simulate", spec_file, "--design", "other", "--scenario", "nope"]) == 2
    assert "unknown scenario 'nope'; scenarios: hold" in capsys.readouterr().err


# --------------------------------------------------------------------------- qftopt measure


def _one_line_exit_2(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("name, words", [
    ("hydraulic", "<command line>: --model: unknown model 'hydraulic'"),
    ("pneumatc", "unknown model 'pneumatc' (did you mean 'pneumatic'?)"),
    ("lag", "<command line>: --model: model 'lag' offers no simulated measurement"),
])
def test_measure_says_only_the_servo_can_be_measured(tmp_path, lag, capsys, name, words):
    out = tmp_path / "frd"
    err = _one_line_exit_2(capsys, ["measure", _tiny(tmp_path), "--out", str(out), "--model", name])
    assert words in err and "only the pneumatic servo ('pneumatic') can be measured" in err, err
    assert not out.exists()


def test_measure_takes_the_model_of_the_section(tmp_path, lag, capsys):
    spec_file = _tiny(tmp_path)
    err = _one_line_exit_2(capsys, ["measure", spec_file, "--out", str(tmp_path / "frd")])
    assert f"{spec_file}: simulation.model: model 'lag' offers no simulated measurement" in err, err


# --------------------------------------------------------------------------- the servo through the hook


@pytest.mark.parametrize("choice, source", [("reference", "reference"), ("fitted", "given")])
def test_the_report_runs_the_servo_as_its_own_functions_do(raw, monkeypatch, choice, source):
    """The report hands the servo the prefilters it fitted; the servo takes them only for
    ``prefilter: fitted``. The runs are those of :func:`qftopt.servo.simulation.simulate_design`."""
    r = copy.deepcopy(raw)
    r["simulation"]["prefilter"] = choice
    r["simulation"]["scenarios"] = {"s": {"kind": "reference_step", "size": 1e-3, "duration": 0.5,
                                          "members": ["nominal"]}}
    spec = qftopt.load_spec(r)
    design = spec.reference_designs["hand"]
    fitted = pf.reference_prefilter(spec)  # stands for the one the report fitted (no fit: fast)
    monkeypatch.setattr(rp, "figure_makers", lambda *a, **k: {})  # the simulations alone
    out = rp.render_outputs(spec, {"hand": design}, {"hand": {"design": design, "prefilter": fitted}},
                            formats=("png",), quiet=True)
    direct = sm.simulate_design(spec, design, "hand", prefilter=fitted if choice == "fitted" else None, quiet=True)
    _same(_drop_seconds(out["simulation"]["hand"]), _drop_seconds(direct))
    assert out["simulation"]["hand"]["prefilter"]["source"] == source
    assert out["simulation"]["hand"]["prefilter"]["num"] == list(fitted.num)
    served = rp.simulation_results(spec, {"hand": design}, {"hand": {"design": design, "prefilter": fitted}})
    _same(_drop_seconds(served["hand"]), _drop_seconds(direct))
