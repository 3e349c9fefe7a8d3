"""Tests of the ``simulation:`` section, :mod:`qftopt.servo.simulation`, the ``simulate`` CLI and the
report section (docs/simulation.md).

Most tests use the paper's prefilter (16) (``prefilter: paper``) so that no prefilter is
fitted (the fit takes ~2 s per design); the full paper section is marked slow.
"""

import argparse
import copy
import json
import os

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.cli import simulate as cli_simulate
from qftopt.spec import members as mem
from qftopt import report as rp
from qftopt.servo import simulation as sm
from qftopt.errors import OutputError, SpecError
from qftopt.servo.section import parse_simulation
from qftopt.views.timedomain import step_figures


def _spec(raw, **section):
    """The paper's spec with its simulation section changed (prefilter paper unless given)."""
    r = copy.deepcopy(raw)
    sim = r["simulation"]
    sim["prefilter"] = "reference"
    sim.update(section)
    return qftopt.load_spec(r)


def _raise(raw, path_expected, mutate):
    r = copy.deepcopy(raw)
    mutate(r["simulation"])
    with pytest.raises(SpecError) as info:
        parse_simulation(qftopt.load_spec(r))
    err = info.value
    assert err.path == path_expected, str(err)
    assert "paper.yaml" in str(err) or err.file == "<dict>"
    return err


# --------------------------------------------------------------------------- the section


def test_paper_section_parses(paper_spec):
    sim = parse_simulation(paper_spec)
    assert sim.model == "pneumatic"
    # supply-pressure decision: 5 bar absolute (Table I reading), Kf calibrated for it
    assert sim.params.Ps == 5.0e5 and sim.params.Kf == pytest.approx(0.015808, rel=1e-4)
    m = sim.members["heavy_left"]
    assert (m.M, m.b, m.tau_v) == (2.01, 60.0, 5.0e-3)
    assert m.x_p == pytest.approx((1.32e-4 - 2.64e-4) / 10.6e-4)  # V1o min <-> x_p = -0.1245 m
    assert sim.scenarios["large_step"].position == -0.1
    assert sim.scenarios["unfiltered_step"].prefilter == "none"
    st = sim.scenarios["staircase"]
    assert st.duration == pytest.approx(0.1 + 5 * 1.5) and st.members == ("nominal",)
    assert sim.tolerance == 0.005 and sim.sample_time is None


def test_defaults_without_parameters(raw):
    r = copy.deepcopy(raw)
    r["simulation"] = {"scenarios": {"s": {"kind": "reference_step", "size": 1e-3}}}
    sim = parse_simulation(qftopt.load_spec(r))
    assert sim.params.Ps == 5.0e5  # the section's default (not the model class's 6e5)
    assert list(sim.members) == ["nominal"] and sim.prefilter == "fitted"
    assert sim.scenarios["s"].t_step == pytest.approx(0.1) and sim.scenarios["s"].duration == 3.0


def test_no_section(raw):
    r = copy.deepcopy(raw)
    del r["simulation"]
    spec = qftopt.load_spec(r)
    assert parse_simulation(spec) is None
    with pytest.raises(SpecError, match="no simulation"):
        sm.simulate_designs(spec, {"hand": spec.reference_designs["hand"]})


@pytest.mark.parametrize("path, mutate", [
    ("simulation.bogus", lambda s: s.update(bogus=1)),
    ("simulation.model", lambda s: s.update(model="hydraulic")),
    ("simulation.parameters.Pz", lambda s: s["parameters"].update(Pz=5e5)),
    ("simulation.parameters.Ps", lambda s: s["parameters"].update(Ps=0.9e5)),
    ("simulation.parameters.Ps", lambda s: s["parameters"].update(Ps="high")),
    ("simulation.prefilter", lambda s: s.update(prefilter="fited")),
    ("simulation.prefilter.den[0]", lambda s: s.update(prefilter={"num": [1], "den": [0, 1]})),
    ("simulation.controller.Kp", lambda s: s.update(controller={"Kp": "Kq"})),
    ("simulation.sample_time", lambda s: s.update(sample_time=-1e-3)),
    ("simulation.tolerance", lambda s: s.update(tolerance=2)),
    ("simulation.report", lambda s: s.update(report="yes")),
    ("simulation.members.heavy_centre.M", lambda s: s["members"]["heavy_centre"].update(M=3.0)),
    ("simulation.members.nominal.mass", lambda s: s["members"]["nominal"].update(mass=2.0)),
    ("simulation.members.nominal.x_p", lambda s: s["members"]["nominal"].update(x_p=0.3)),
    ("simulation.scenarios.small_step.kind", lambda s: s["scenarios"]["small_step"].update(kind="ramp")),
    ("simulation.scenarios.small_step", lambda s: s["scenarios"]["small_step"].pop("size")),
    ("simulation.scenarios.large_step.size", lambda s: s["scenarios"]["large_step"].update(size=0.4)),
    ("simulation.scenarios.large_load.force", lambda s: s["scenarios"]["large_load"].update(force=400)),
    ("simulation.scenarios.staircase.members[0]", lambda s: s["scenarios"]["staircase"].update(members=["x"])),
    ("simulation.scenarios.staircase.positions[1]", lambda s: s["scenarios"]["staircase"].update(positions=[0, 1])),
    ("simulation.scenarios.small_step.duration", lambda s: s["scenarios"]["small_step"].update(duration=0.05)),
    ("simulation.scenarios", lambda s: s.update(scenarios={})),
])
def test_bad_input_names_the_key(raw, path, mutate):
    _raise(raw, path, mutate)


def test_unknown_top_key_still_rejected(raw):
    r = copy.deepcopy(raw)
    r["simulations"] = r.pop("simulation")
    with pytest.raises(SpecError, match="simulation"):
        qftopt.load_spec(r)


# --------------------------------------------------------------------------- small / large signal


def test_small_step_matches_linear_loop(raw):
    # 1 mm reference step at mid-stroke and at the V1o-min end of the family, hand design with
    # the paper's F (16). Tolerance 0.5 % of the step (docs/simulation.md); the neglected terms
    # are products of deviations, O(1e-4) of a 1 mm step (docs/nonlinear_model.md, measured
    # there 1e-4, and in tests/test_pneumatic_model.py::test_small_step_matches_linear_model).
    spec = _spec(raw, scenarios={"s": {"kind": "reference_step", "size": 1e-3, "duration": 2,
                                       "members": ["nominal", "heavy_left"]}})
    res = sm.simulate_designs(spec, {"hand": spec.reference_designs["hand"]})["hand"]["scenarios"]["s"]
    assert res["agrees"]
    for run in res["runs"]:
        assert run["success"]
        assert run["agreement"]["relative_deviation"] < 1e-3   # measured 1.2e-4 / 2.0e-4
        assert run["nonlinear"]["rise_time_90_s"] == pytest.approx(run["linear"]["rise_time_90_s"], rel=1e-3)
        assert run["saturation"]["spool_saturated_fraction"] == 0.0
        assert run["nonlinear"]["final_value_m"] == pytest.approx(run["linear"]["final_value_m"], rel=1e-3)
        assert run["linear"]["target_m"] == pytest.approx(0.9976e-3, abs=1e-7)  # F(0) of (16) times the step


def test_jacobian_loop_equals_qft_linear_model_at_5bar_abs(raw):
    # The supply-pressure decision: with Ps = 5e5 abs the small-signal loop of the nonlinear
    # model is the spec's linear model (Table I, centred scenario): unit disturbance step on the
    # nominal member, peak and 2 % recovery within 0.2 %. With Ps = 6e5 they differ by ~11 %.
    spec = qftopt.load_spec(raw)
    fam = mem.nominal(spec)
    t = np.arange(0, 3.0005, 1e-3)
    lin = step_figures(spec, spec.reference_designs["hand"], None, None, family=fam, t=t)
    peaks = {}
    for ps in (5e5, 6e5):
        s = _spec(raw, parameters={"Ps": ps},
                  scenarios={"d": {"kind": "disturbance_step", "force": 1, "duration": 3, "members": ["nominal"]}})
        run = sm.simulate_designs(s, {"hand": s.reference_designs["hand"]})["hand"]["scenarios"]["d"]["runs"][0]
        peaks[ps] = run
    r5 = peaks[5e5]
    assert r5["linear"]["disturbance_peak_m"] == pytest.approx(lin.peak[0], rel=2e-3)
    assert r5["linear"]["recovery_2pct_s"] == pytest.approx(lin.settling_time[0], rel=2e-3)
    assert r5["agreement"]["agrees"]  # and the nonlinear unit-step response matches it
    assert abs(peaks[6e5]["linear"]["disturbance_peak_m"] / lin.peak[0] - 1) > 0.05


def test_large_unfiltered_step_saturates_the_spool(raw):
    # 0.3 m step without prefilter from -0.15 m: Kp*0.3 = 6 V -> kv*6 V = 1.5 mm > 1 mm spool limit
    spec = _spec(raw, scenarios={"big": {"kind": "reference_step", "size": 0.3, "position": -0.15,
                                         "duration": 2, "prefilter": "none", "members": ["nominal"]}})
    run = sm.simulate_designs(spec, {"hand": spec.reference_designs["hand"]})["hand"]["scenarios"]["big"]["runs"][0]
    sat = run["saturation"]
    assert run["success"]
    assert sat["spool_saturated_s"] > 0.02
    assert sat["max_abs_spool_over_limit"] == pytest.approx(1.0, rel=1e-6)   # held at, never beyond, 1 mm
    assert np.all(np.abs(run["x_v"]) <= 1e-3 * (1 + 1e-9))
    assert sat["voltage_saturated_s"] == 0.0                                  # 6 V < 10 V
    assert not run["agreement"]["agrees"] and run["agreement"]["parts_after_step_s"] > 0
    assert "spool command saturated" in run["diagnosis"]
    # the saturated loop is slower to 90 % than the linear one
    assert run["nonlinear"]["rise_time_90_s"] > 1.2 * run["linear"]["rise_time_90_s"]
    p1, p2 = sat["P1_range_Pa"], sat["P2_range_Pa"]
    assert min(p1[0], p2[0]) > 1.013e5 * 0.5 and max(p1[1], p2[1]) < 5e5 * (1 + 1e-6)


def test_sampled_controller_zoh(raw):
    # Ts = 2 ms, zero-order hold: the sampled-data nonlinear loop against the sampled-data linear loop
    spec = _spec(raw, sample_time=0.002,
                 scenarios={"s": {"kind": "reference_step", "size": 1e-3, "duration": 1.5, "members": ["nominal"]}})
    run = sm.simulate_designs(spec, {"hand": spec.reference_designs["hand"]})["hand"]["scenarios"]["s"]["runs"][0]
    assert run["success"] and run["agreement"]["agrees"]
    assert np.allclose(np.diff(run["t"]), 0.002)
    assert run["agreement"]["relative_deviation"] < 1e-3


# --------------------------------------------------------------------------- JSON, CLI, report


def _harness():
    ap = argparse.ArgumentParser(prog="qftopt")
    sub = ap.add_subparsers(dest="command")
    cli_simulate.add_subcommands(sub)
    return ap


@pytest.fixture
def small_spec_file(raw, tmp_path):
    r = copy.deepcopy(raw)
    r["simulation"]["prefilter"] = "reference"
    r["simulation"]["scenarios"] = {
        "small_step": {"kind": "reference_step", "size": 1e-3, "duration": 1.5, "members": ["nominal"]},
        "small_load": {"kind": "disturbance_step", "force": 1, "duration": 1.5, "members": ["nominal"]}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(r), encoding="utf-8")
    return str(path)


def test_cli_json_and_plots(small_spec_file, tmp_path, capsys):
    ap = _harness()
    out = tmp_path / "out"
    args = ap.parse_args(["simulate", small_spec_file, "--design", "hand", "--design", "pi_only",
                          "--json", str(out / "sim.json"), "--plots", str(out / "plots")])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "small_step" in text and "agrees" in text
    assert sorted(os.listdir(out / "plots")) == ["simulate_hand.png", "simulate_hand.svg",
                                                 "simulate_pi_only.png", "simulate_pi_only.svg"]
    data = json.loads((out / "sim.json").read_text())
    assert data["simulation"]["supply_pressure_Pa_abs"] == 5e5
    assert set(data["designs"]) == {"hand", "pi_only"}
    hand = data["designs"]["hand"]
    assert hand["gains"] == {"Kp": 20.0, "Ki": 26.0, "K_PL": 5e-6, "tau_HP": pytest.approx(1 / 15)}
    assert hand["prefilter"]["source"] == "reference" and hand["prefilter"]["dc_gain"] == pytest.approx(0.9976, abs=1e-4)
    s = hand["scenarios"]["small_step"]
    run = s["runs"][0]
    assert set(run) >= {"member", "nonlinear", "linear", "agreement", "saturation", "diagnosis"}
    assert "t" not in run and "x_nl" not in run                      # no time series in the JSON
    assert s["agrees"] is True and run["agreement"]["tolerance"] == 0.005
    assert set(run["saturation"]["edges"]) == set(sm.EDGES)
    d = hand["scenarios"]["small_load"]["worst"]
    assert d["nonlinear"]["disturbance_peak_m"] == pytest.approx(d["linear"]["disturbance_peak_m"], rel=5e-3)
    assert set(d["nonlinear"]) == {"disturbance_peak_m", "recovery_2pct_s"}


def test_cli_one_scenario(small_spec_file, tmp_path):
    ap = _harness()
    args = ap.parse_args(["simulate", small_spec_file, "--design", "hand", "--scenario", "small_load",
                          "--json", str(tmp_path / "s.json")])
    assert args.func(args) == 0
    data = json.loads((tmp_path / "s.json").read_text())
    assert list(data["designs"]["hand"]["scenarios"]) == ["small_load"]


@pytest.mark.parametrize("argv, err, match", [
    (["--design", "nope"], SpecError, "unknown design 'nope'"),
    ([], SpecError, "give a design"),
    (["--design", "hand", "--scenario", "zz"], SpecError, "unknown scenario 'zz'"),
    (["--design", "hand", "--json", "SPEC"], OutputError, "refusing to overwrite"),
])
def test_cli_bad_input(small_spec_file, argv, err, match):
    ap = _harness()
    argv = [small_spec_file if a == "SPEC" else a for a in argv]
    args = ap.parse_args(["simulate", small_spec_file] + argv)
    with pytest.raises(err, match=match):
        args.func(args)


def test_cli_spec_without_section(raw, tmp_path):
    r = copy.deepcopy(raw)
    del r["simulation"]
    path = tmp_path / "nosim.yaml"
    path.write_text(yaml.safe_dump(r), encoding="utf-8")
    args = _harness().parse_args(["simulate", str(path), "--design", "hand"])
    with pytest.raises(SpecError) as info:
        args.func(args)
    assert info.value.path == "simulation"


def test_report_section(raw):
    spec = _spec(raw, scenarios={"s": {"kind": "reference_step", "size": 1e-3, "duration": 1, "members": ["nominal"]}})
    res = sm.simulate_designs(spec, {"hand": spec.reference_designs["hand"]})
    html = sm.html_section(spec, res)
    assert "Nonlinear simulation" in html and "90 % rise time" in html and "data:image/png;base64" in html
    assert "5 bar absolute" in html


def test_write_report_simulation_optional(raw, tmp_path, monkeypatch):
    spec = _spec(raw, scenarios={"s": {"kind": "reference_step", "size": 1e-3, "duration": 1, "members": ["nominal"]}})
    calls = []
    monkeypatch.setattr(rp, "analyze", lambda *a, **k: calls.append(1) or {})
    monkeypatch.setattr(rp, "render", lambda spec, an, o, e, sim=None, **kw: "SIM" if sim else "NOSIM")
    assert open(rp.write_report(spec, {"hand": spec.reference_designs["hand"]}, str(tmp_path / "a.html"),
                                simulation=False)).read() == "NOSIM"
    assert open(rp.write_report(spec, {"hand": spec.reference_designs["hand"]}, str(tmp_path / "b.html"))
                ).read() == "SIM"
    r = copy.deepcopy(raw)
    r["simulation"]["report"] = False
    off = qftopt.load_spec(r)
    assert open(rp.write_report(off, {"hand": off.reference_designs["hand"]}, str(tmp_path / "c.html"))
                ).read() == "NOSIM"


@pytest.mark.slow
def test_full_paper_section(paper_spec):
    # the whole section of specs/paper.yaml, fitted prefilters (~12 s)
    res = sm.simulate_designs(paper_spec, {n: paper_spec.reference_designs[n] for n in ("hand", "pi_only")})
    for r in res.values():
        assert all(run["success"] for s in r["scenarios"].values() for run in s["runs"])
        assert r["scenarios"]["small_step"]["agrees"] and r["scenarios"]["small_load"]["agrees"]
        assert not r["scenarios"]["large_load"]["agrees"]
        assert r["scenarios"]["unfiltered_step"]["spool_saturated_s"] > 0
