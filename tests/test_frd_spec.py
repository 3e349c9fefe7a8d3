"""Measured frequency-response data as spec blocks: family, grids, checker, optimizer.

The reference is the same problem posed parametrically: a rational family sampled at the
checker's own grid and written as CSV must give the same optimum (0.1 %) and verdicts as the
parametric spec restricted to the same members.
"""

import subprocess
import sys

import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError
from qftopt.evaluate.response import frequency_response
from qftopt.spec import members as mem
from qftopt.spec.format import MEASURED_KEY


def _parametric():
    # A DC motor k/(s(s + a)) under a lead-lag gain: robust stability |T| <= 1.3 and disturbance
    # rejection |S| <= |s/(s + 2)|; the gain K is minimized.
    return {
        "parameters": {"k": {"min": 1, "max": 3, "nominal": 2}, "a": {"min": 1, "max": 2, "nominal": 1.5}},
        "tunables": {"K": {"min": 0.01, "max": 1000, "initial": 10, "log": True},
                     "z": {"min": 0.01, "max": 100, "initial": 1}},
        "blocks": {"Pm": "k/(s + a)", "P": "Pm/s", "C": "K*(s + z)/(s/100 + 1)", "L": "C*P",
                   "T": "L/(1 + L)", "S": "1/(1 + L)"},
        "loop": {"L": "L"},
        "specs": [{"name": "rs", "kind": "upper", "expr": "T", "bound": 1.3, "omega": {"min": 0.1, "max": 100}},
                  {"name": "dist", "kind": "upper", "expr": "S", "bound": "s/(s + 2)",
                   "omega": {"min": 0.1, "max": 2}}],
        "objective": "K",
        "check": {"random_members": 0, "worst_case_search": False},  # the same members only
    }


def _write_measured(path, spec, family, omega, block="Pm"):
    """The block's response of every member of ``family`` at ``omega``, as a CSV of members m0, m1, ..."""
    resp = frequency_response(spec, family, {}, {block: spec.blocks[block]}, omega)[block]
    with open(path, "w") as fh:
        fh.write("# generated from the parametric spec\nmember,omega,real,imag\n")
        for i in range(len(family)):
            for w, v in zip(omega, resp[i]):
                fh.write(f"m{i},{float(w)!r},{float(v.real)!r},{float(v.imag)!r}\n")
    return resp


@pytest.fixture
def measured(tmp_path):
    raw = _parametric()
    spec = qftopt.load_spec(raw)
    family = mem.design_members(spec)  # nominal and the 4 vertices
    grid = np.union1d(spec.specs[0].omega.grid(spec.check.points_per_decade),
                      spec.specs[1].omega.grid(spec.check.points_per_decade))
    _write_measured(tmp_path / "pm.csv", spec, family, grid)
    frd = {**raw, "blocks": {**raw["blocks"], "Pm": {"frd": "pm.csv"}}}
    del frd["parameters"]
    (tmp_path / "spec.yaml").write_text(__import__("yaml").safe_dump(frd))
    return raw, tmp_path / "spec.yaml", len(family)


def test_measured_data_gives_the_parametric_optimum(measured):
    raw, path, n = measured
    ref = qftopt.solve(raw, parallel=False)
    got = qftopt.solve(str(path), parallel=False)
    assert ref.status == got.status == "verified"
    assert got.design["K"] == pytest.approx(ref.design["K"], rel=1e-3)
    assert got.report.members_checked == n
    assert got.report.stability.method == "nyquist" and got.report.stable
    # the parametric checker also refines between grid points: it is at most that much stricter
    assert got.design["K"] <= ref.design["K"] * (1 + 1e-6)


def test_the_verdicts_agree_on_other_designs(measured):
    raw, path, _ = measured
    spec = qftopt.load_spec(str(path))
    for design in ({"K": 1.0, "z": 4.0}, {"K": 3.0, "z": 4.0}, {"K": 0.5, "z": 0.01}, {"K": 2.0, "z": 50.0}):
        a, b = qftopt.check(raw, design), qftopt.check(spec, design)
        assert a.stable == b.stable, design
        for ra, rb in zip(a.specs, b.specs):
            # the same members on a subset of the parametric check's points: never more critical
            assert rb.worst_margin_db >= ra.worst_margin_db - 1e-9
            assert rb.worst_margin_db == pytest.approx(ra.worst_margin_db, abs=0.05)


def test_a_loop_still_large_at_the_last_measured_frequency_is_not_called_stable(measured):
    # |L(j100)| > 1/2 with K = 40: above the data the loop may still circle -1; the exact
    # model happens to be stable, the data cannot tell
    raw, path, _ = measured
    assert qftopt.check(raw, {"K": 40.0, "z": 0.01}).stable
    got = qftopt.check(str(path), {"K": 40.0, "z": 0.01})
    assert not got.stable and not got.verified
    assert "highest measured frequency" in got.stability.unstable_members[0]["undecided"]


def test_an_unstable_loop_is_found_from_the_data(measured):
    raw, path, _ = measured
    raw2 = dict(raw)
    raw2["blocks"] = {**raw["blocks"], "P": "Pm/s**2"}  # a double integrator more: unstable for any K > 0
    path2 = path.parent / "spec2.yaml"
    frd2 = qftopt.load_spec(str(path)).raw
    frd2 = {**frd2, "blocks": {**frd2["blocks"], "P": "Pm/s**2"}}
    path2.write_text(__import__("yaml").safe_dump(frd2))
    r = qftopt.check(str(path2), {"K": 2.0, "z": 4.0})
    assert not r.stable and not qftopt.check(raw2, {"K": 2.0, "z": 4.0}).stable
    assert r.stability.unstable_members[0]["rhp_zeros"] > 0


def test_the_family_is_the_product_of_measured_and_parametric_members(tmp_path):
    raw = _parametric()
    spec = qftopt.load_spec(raw)
    fam = mem.design_members(spec)
    _write_measured(tmp_path / "pm.csv", spec, fam.take([1, 4]), spec.specs[0].omega.grid(20))
    mixed = {**raw, "parameters": {"gain": {"min": 0.5, "max": 1.0}},
             "blocks": {**raw["blocks"], "Pm": {"frd": str(tmp_path / "pm.csv")}, "P": "gain*Pm/s"}}
    spec = qftopt.load_spec(mixed)
    family = mem.design_members(spec)
    assert spec.measured_labels == ("m0", "m1")
    # nominal (first measured plant) + 2 vertices of gain x 2 measured plants
    assert len(family) == 5
    pairs = {(float(g), int(j)) for g, j in zip(family.values["gain"], family.values[MEASURED_KEY])}
    assert pairs == {(0.75, 0), (0.5, 0), (0.5, 1), (1.0, 0), (1.0, 1)}
    report = qftopt.check(spec, {"K": 1.0, "z": 4.0})
    assert {"measured", "gain"} <= set(report.specs[0].member)


def test_ranges_are_cut_to_the_measured_range_and_said(tmp_path):
    raw = _parametric()
    spec = qftopt.load_spec(raw)
    _write_measured(tmp_path / "pm.csv", spec, mem.design_members(spec), np.logspace(-0.5, 1.5, 21))
    frd = {**raw, "blocks": {**raw["blocks"], "Pm": {"frd": str(tmp_path / "pm.csv")}}}
    del frd["parameters"]
    spec = qftopt.load_spec(frd)
    rs = spec.specs[0]
    assert rs.omega.min == pytest.approx(10 ** -0.5) and rs.omega.max == pytest.approx(10 ** 1.5)
    assert any("cut to the measured" in n and "rs" in n for n in spec.notes)
    assert set(rs.omega.grid(200)) <= set(np.logspace(-0.5, 1.5, 21))
    (tmp_path / "spec.yaml").write_text(__import__("yaml").safe_dump(frd))
    out = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(tmp_path / "spec.yaml"), "--design",
                          "none", "--json", str(tmp_path / "r.json")], capture_output=True, text=True)
    assert out.returncode == 2  # no such reference design: one line, exit 2
    out = subprocess.run([sys.executable, "-m", "qftopt.cli", "solve", str(tmp_path / "spec.yaml"), "--quiet",
                          "--json", str(tmp_path / "r.json")], capture_output=True, text=True)
    assert "note: specs[0] (rs): range [0.1, 100] rad/s cut to the measured" in out.stdout
    notes = __import__("json").loads((tmp_path / "r.json").read_text())["notes"]
    assert any("cut to the measured" in n for n in notes)


def test_bad_measured_data_is_one_line_with_file_and_line(tmp_path):
    raw = _parametric()
    (tmp_path / "pm.csv").write_text("member,omega,real,imag\na,1,0.5,0.1\na,1,0.4,0.2\n")
    frd = {**raw, "blocks": {**raw["blocks"], "Pm": {"frd": "pm.csv"}}}
    del frd["parameters"]
    (tmp_path / "spec.yaml").write_text(__import__("yaml").safe_dump(frd))
    out = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(tmp_path / "spec.yaml")],
                         capture_output=True, text=True)
    assert out.returncode == 2
    line = out.stderr.strip().splitlines()
    assert len(line) == 1 and "pm.csv:3" in line[0] and "blocks.Pm.frd" in line[0], out.stderr
    with pytest.raises(SpecError, match="rhp_poles"):
        qftopt.load_spec({**frd, "blocks": {**frd["blocks"], "Pm": {"frd": str(tmp_path / "pm.csv"),
                                                                     "rhp_poles": -1}}})


def _paper_on_the_measured_members():
    """specs/paper.yaml restricted to the 7 servos of specs/data/paper_frd (docs/measurement.md):
    valve centred, b and tau_v nominal, piston at -0.1, 0, +0.1 m x mass 1.81, 2.01 kg, and nominal."""
    import yaml

    raw = yaml.safe_load(open("specs/paper.yaml"))
    raw["parameters"]["b"] = {"value": 70}
    raw["parameters"]["tau_v"] = {"value": 4.2e-3}
    area = 10.6e-4
    raw["parameters"]["V1o"] = {"min": 2.64e-4 - 0.1 * area, "nominal": 2.64e-4, "max": 2.64e-4 + 0.1 * area}
    raw["scenarios"] = {"centred": raw["scenarios"]["centred"]}
    raw["nominal_scenario"] = "centred"
    raw["sampling"] = {"levels": {"V1o": [2.64e-4]}}
    raw["check"] = {"points_per_decade": 200, "random_members": 0, "tolerance_db": 0.01, "worst_case_search": False}
    raw.pop("simulation")
    raw.pop("views")
    return raw


@pytest.mark.slow
def test_the_paper_from_simulated_measurements():
    # The data are stepped sines on the nonlinear model with sensor noise; the model-based
    # optimum on the same seven servos is the reference (they differ by the nonlinearity and
    # the noise: within 0.5 %). The paper's 14.56 V/m comes from the valve's offset operating
    # point, which an unloaded measurement cannot hold (docs/measurement.md).
    got = qftopt.solve("specs/paper_frd.yaml", parallel=False)
    ref = qftopt.solve(_paper_on_the_measured_members(), parallel=False)
    assert got.status == ref.status == "verified"
    assert got.report.members_checked == ref.report.members_checked == 7
    assert got.design["Kp"] == pytest.approx(ref.design["Kp"], rel=5e-3)
    for name in ("hand", "hand_iteration1", "pi_only"):
        a, b = got.references[name][0], ref.references[name][0]
        assert a.verified == b.verified, name
        assert a.worst_margin_db == pytest.approx(b.worst_margin_db, abs=0.05), name


def test_views_of_a_measured_spec(tmp_path):
    # the Nichols chart and the families from the data; no step responses (no time-domain model)
    from qftopt import report as rp

    spec = qftopt.load_spec("specs/paper_frd.yaml")
    analyses = rp.analyze_all(spec, {"hand": spec.reference_designs["hand"]}, workers=1)
    a = analyses["hand"]
    assert a["steps"] is None and "prefilter" not in a
    measured = set(spec.measured["Px"].table[0])
    assert set(a["bounds"].omega) <= measured
    makers = rp.figure_makers(spec, analyses)
    assert set(makers) == {"nichols_hand", "families_hand"}
