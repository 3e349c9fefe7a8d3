"""Stability from the Nyquist count without a rational model: measured and delayed loops.

The references are exact: every measured block here is written from a rational family, so the
closed-loop right-half-plane zeros of ``1 + L`` are the roots of ``den + num`` of the model.
"""

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.evaluate.response import frequency_response
from qftopt.spec import members as mem
from qftopt.synthesis import nyquist_rows, nyquist_start
from qftopt.synthesis.nlp import Scaling
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions

OMEGA = np.logspace(-3, 4, 281)  # 40 points per decade, past every root of the plants below


def _write(path, values, omega):
    with open(path, "w") as fh:
        fh.write("member,omega,real,imag\n")
        for i, row in enumerate(values):
            for w, v in zip(omega, row):
                fh.write(f"m{i},{float(w)!r},{float(v.real)!r},{float(v.imag)!r}\n")


def _measured_spec(tmp_path, plant, params, grid, rhp, omega=OMEGA, controller="K*(s + z)/(s/p + 1)"):
    """A spec whose plant ``plant`` (of ``params``) is given as data on a parameter grid, and the
    rational spec of the same members; returns (measured spec, model spec)."""
    tunables = {"K": {"min": 0.01, "max": 1000, "initial": 1, "log": True},
                "z": {"min": 0.1, "max": 10, "initial": 1}, "p": {"min": 10, "max": 1000, "initial": 100}}
    raw = {"parameters": params, "sampling": {"grid": grid, "include_nominal": False},
           "tunables": tunables,
           "blocks": {"P": plant, "C": controller, "L": "C*P", "T": "L/(1 + L)"},
           "loop": {"L": "L"},
           "specs": [{"name": "rs", "kind": "upper", "expr": "T", "bound": 1.5, "omega": {"min": 0.1, "max": 100}}],
           "objective": "K", "check": {"random_members": 0, "worst_case_search": False}}
    model = qftopt.load_spec(raw)
    family = mem.design_members(model)
    values = frequency_response(model, family, {}, {"P": model.blocks["P"]}, omega)["P"]
    _write(tmp_path / "p.csv", values, omega)
    data = {k: v for k, v in raw.items() if k not in ("parameters", "sampling")}
    data["blocks"] = {**raw["blocks"], "P": {"frd": "p.csv", "rhp_poles": rhp}}
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(data))
    return qftopt.load_spec(str(tmp_path / "m.yaml")), model


def _exact_ok(model, design):
    """Per member: every closed-loop pole (roots of the cleared 1 + L) in the open left half plane."""
    from qftopt.evaluate.response import transfer_functions

    tf = transfer_functions(model, mem.design_members(model), design, {"T": model.blocks["T"]})["T"]
    re = np.where(np.isnan(tf.poles), -np.inf, tf.poles.real)
    return (re < 0).all(axis=1)


@pytest.fixture
def unstable_data(tmp_path):
    # one right-half-plane pole at +a, a in [0.5, 2]: stabilized by a large enough gain
    return _measured_spec(tmp_path, "k*(s + 3)/((s - a)*(s + 5))",
                          {"k": {"min": 1, "max": 4}, "a": {"min": 0.5, "max": 2}}, {"k": 3, "a": 3}, 1)


def test_the_count_on_data_is_the_exact_one(unstable_data):
    measured, model = unstable_data
    ny = nyquist_rows.NyquistModel(measured, Scaling(measured))
    fam = mem.design_members(measured)
    rng = np.random.default_rng(1)
    lo, hi = Scaling(measured).bounds()
    agree = 0
    for x in lo + rng.random((40, len(lo))) * (hi - lo):
        design = Scaling(measured).to_design(x)
        got, want = ny.counts_ok(fam, x), _exact_ok(model, design)
        assert np.array_equal(got, want), design
        agree += want.any() and not want.all()
    assert agree > 0  # some designs stabilize only part of the family: the count is per member


def test_the_linearized_condition_keeps_the_exact_count(unstable_data):
    # Re{(1 + L) conj(1 + L_ref)} > 0 on the measured grid (with the step and tail rows) around a
    # stabilizing design: every design that meets the rows has the reference's exact count.
    measured, model = unstable_data
    scaling = Scaling(measured)
    ny = nyquist_rows.NyquistModel(measured, scaling)
    fam = mem.design_members(measured)
    rng = np.random.default_rng(2)
    lo, hi = scaling.bounds()
    met = failed = 0
    for _ in range(12):
        x_ref = lo + rng.random(len(lo)) * (hi - lo)
        if not _exact_ok(model, scaling.to_design(x_ref)).all():
            continue
        sset = ny.set_at(fam, x_ref)
        for x in x_ref + 0.6 * rng.standard_normal((15, len(lo))) * (hi - lo):
            x = np.clip(x, lo, hi)
            rows_hold = sset.values(x).min(axis=1) > 0
            exact = _exact_ok(model, scaling.to_design(x))
            assert exact[rows_hold].all()
            met += int(rows_hold.sum())
            failed += int((~exact).sum())
    assert met > 0 and failed > 0  # both sides of the condition were exercised


def test_an_unstable_start_is_made_stable_from_data(unstable_data):
    measured, model = unstable_data
    scaling = Scaling(measured)
    ny = nyquist_rows.NyquistModel(measured, scaling)
    fam = mem.design_members(measured)
    x0 = scaling.to_x({"K": 0.01, "z": 1.0, "p": 100.0})
    assert not _exact_ok(model, scaling.to_design(x0)).any()  # too little gain: every member unstable
    x, missed = nyquist_start.stabilizing_start(ny, fam, x0, scaling.bounds(), [])
    assert missed == 0
    assert _exact_ok(model, scaling.to_design(x)).all()


def test_no_stabilizer_in_the_structure_is_said_with_the_best_count(tmp_path):
    # k/((s - 1)(s - 2)) under a gain with a lag zero: no gain stabilizes two real unstable poles
    measured, _ = _measured_spec(tmp_path, "k/((s - 1)*(s - 2))", {"k": {"min": 1, "max": 2}}, {"k": 3}, 2,
                                 controller="K")
    result = qftopt.solve(measured, parallel=False)
    assert result.status == "not_found"
    assert "no stabilizing controller found in this structure" in result.message
    assert "0 of 3 sampled members the required count" in result.message


def test_data_that_end_too_early_are_undecided(tmp_path):
    # an integrating plant under a high-gain lead: |L| is still above 1/2 at 10 rad/s, where the data end
    measured, _ = _measured_spec(tmp_path, "k/(s*(s + 1))", {"k": {"min": 1, "max": 2}}, {"k": 2}, 0,
                                 omega=np.logspace(-3, 1, 81))
    report = qftopt.check(measured, {"K": 20.0, "z": 1.0, "p": 100.0})
    st = report.stability
    assert not st.stable and st.undecided_count == 2
    why = st.unstable_members[0]["undecided"]
    assert "at the highest measured frequency, 10 rad/s" in why and "|L| = " in why and "measure up to about" in why
    assert "undecided from the data for 2 members" in report.verdict_summary
    assert "-inf" not in report.verdict_summary


def test_a_measured_unstable_plant_solves_verified_as_its_model(unstable_data):
    measured, model = unstable_data
    got, ref = qftopt.solve(measured, parallel=False), qftopt.solve(model, parallel=False)
    assert ref.status == "verified" and got.status == "verified"
    assert got.report.stability.method == "nyquist"
    assert got.design["K"] == pytest.approx(ref.design["K"], rel=1e-2)


@pytest.mark.slow
def test_a_delayed_unstable_plant_solves_verified():
    raw = yaml.safe_load(open("specs/literature/unstable-delay.yaml"))
    raw["sampling"]["grid"] = {"k": 3, "a": 3, "td": 2}
    result = qftopt.solve(raw, parallel=False)
    assert result.status == "verified"
    assert result.report.stability.method == "nyquist"
    # near unstable.yaml's 5.234 (the same plant without the delay, verified there)
    assert result.design["C_k"] == pytest.approx(5.234, rel=0.05)


def test_rational_specs_get_no_nyquist_rows():
    spec = qftopt.load_spec("specs/literature/toolbox-2.yaml")
    assert not nyquist_rows.applies(spec)
    assert Exchange(spec, SolveOptions()).nyquist is None
    assert nyquist_rows.applies(qftopt.load_spec("specs/literature/fopdt-delay.yaml"))


@pytest.mark.slow
def test_the_toolbox_data_cut_at_100_rad_s_give_an_undecided_answer():
    # specs/measured/toolbox-2-cut.yaml: k a/(s(s + a)) measured up to 100 rad/s only, where the
    # model's optimum (594.2, specs/literature/toolbox-2.yaml) still has |L| above 1
    result = qftopt.solve("specs/measured/toolbox-2-cut.yaml", parallel=False)
    assert result.status == "not_verified"
    assert result.message.startswith("undecided: every spec is met")
    assert "at the highest measured frequency, 100 rad/s" in result.message and "measure up to about" in result.message
    assert "-inf" not in result.message and "pole real part" not in result.message
    assert result.objective == pytest.approx(594.2, rel=1e-3)
