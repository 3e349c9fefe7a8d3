"""The literature battery (specs/literature/, after QFTbx's examples): qftopt's optimum against
QFTbx's certified-minimum controllers and the published ones.

Reference gains: QFTbx (Martínez-Forte), examples/README.md, tables "The problems" and "The
extended versions", and the controllers in the .qft files (the specs' reference designs
``qftbx`` and ``qftbx_extended``). QFTbx's controllers meet the specs at the design
frequencies on its sweep, so in design mode qftopt's gain may be at most 0.5 % above them;
it may be below (QFTbx's search stops within a tolerance of the least gain), and then the
checker's design-frequency verdict is what shows it is still right.
"""

import os

import pytest

import qftopt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FOLDER = os.path.join(ROOT, "specs", "literature")
TOLERANCE_GAIN = 10 ** (0.01 / 20) - 1


def _spec(name: str):
    return qftopt.load_spec(os.path.join(FOLDER, name + ".yaml"))


def _reference(result, name: str) -> tuple:
    report, objective = result.references[name]
    return report, objective


def _assert_design_mode_against_qftbx(spec, reference="qftbx"):
    r = qftopt.solve(spec, mode="design", reference_starts=False)
    assert r.status in ("met_at_design_frequencies", "verified"), r.message
    assert r.report.design_frequency_verdict and r.stable
    _, qftbx = _reference(r, reference)
    assert r.objective <= qftbx * 1.005
    return r


def _assert_dense_verified_and_not_above(spec, names=()):
    r = qftopt.solve(spec, reference_starts=False)
    assert r.status == "verified" and r.verified and r.stable, r.message
    for name in names:
        report, objective = _reference(r, name)
        if report.verified:
            # A verified reference design bounds the verified optimum, up to the checker's
            # tolerance: "verified" admits margins down to -0.01 dB, which buys a gain up to
            # 10^(0.01/20) - 1 = 0.115 % lower than the optimum that meets every sample exactly.
            assert r.objective <= objective * (1 + TOLERANCE_GAIN), name
    return r


def test_unstable_plant_static_gain_matches_qftbx_in_both_modes():
    # Tharewal 2005 ex. 3.6, k(s+a)/(s(s-2.5)), |T| <= 2.1: QFTbx gain 5.20471 as posed,
    # 5.23401 extended (margin at every frequency); stability needs the gain above 2.5/k.
    spec = _spec("unstable")
    r = _assert_design_mode_against_qftbx(spec)
    assert r.objective == pytest.approx(5.20471, rel=5e-3)
    assert not r.verified  # as posed, the margin fails between design frequencies (-0.05 dB at 2.14 rad/s)
    dense = _assert_dense_verified_and_not_above(spec, ["qftbx", "qftbx_extended"])
    assert dense.objective == pytest.approx(5.23401, rel=5e-3)


@pytest.mark.slow
def test_dc_motor_t33_and_maglev_upper_are_verified_at_or_below_qftbx():
    # dcm-T33 (QFTbx 68.524) and maglev-upper (708.503): QFTbx's designs meet the margin at
    # every frequency as posed, so they are verified too, and bound the dense optimum.
    for name, gain in (("dcm-T33", 68.524), ("maglev-upper", 708.503)):
        r = _assert_dense_verified_and_not_above(_spec(name), ["qftbx"])
        assert r.objective <= gain * (1 + TOLERANCE_GAIN)


@pytest.mark.slow
def test_dc_motor_w8_is_verified_in_qftbx_structure():
    # Purohit et al. 2016 exp. 4.1 in QFTbx's two zeros and one pole (gain 0.326047 as posed).
    r = _assert_dense_verified_and_not_above(_spec("dcm-ka-w8"), ["qftbx", "qftbx_extended"])
    assert r.report.stability.nyquist_agrees


@pytest.mark.slow
def test_toolbox_1_extended_is_verified():
    # QFTbx could not finish this one (README: 8 GB in half an hour with one zero and one pole).
    r = _assert_dense_verified_and_not_above(_spec("toolbox-1-extended"), ["qftbx", "published"])
    spec = r.report.specs[0]
    assert spec.name == "stability" and spec.met  # the margin on [0.001, 1e6] rad/s


@pytest.mark.slow
def test_fopdt_in_the_published_pid_structure_beats_the_published_pid():
    # Purohit et al. 2016 exp. 4.3: the published PID (Kp 1.88, Ti 0.72, Td 0.05, a fast
    # derivative filter added) is verified, so the dense optimum in that structure is below it.
    r = _assert_dense_verified_and_not_above(_spec("fopdt-published"), ["published"])
    report, objective = _reference(r, "published")
    assert report.verified and r.objective < objective


@pytest.mark.slow
def test_fopdt_with_the_exact_delay_against_the_pade():
    # fopdt-delay.yaml is fopdt.yaml with k·exp(-td·s)/(s + a) for QFTbx's first-order Padé. The
    # Padé lags at most 180°, the delay ω·td without bound (6 rad at 50 rad/s, td = 0.12 s): the
    # exact problem needs more gain (docs/literature.md), and QFTbx's controller, designed on
    # the Padé plant, misses the stability margin (11) on the exact delay.
    r = qftopt.solve(_spec("fopdt-delay"), mode="design", reference_starts=False)
    assert r.status == "verified" and r.report.stability.method == "nyquist"
    pade = qftopt.solve(_spec("fopdt"), mode="design", reference_starts=False)
    assert r.objective > 1.2 * pade.objective
    report, _ = _reference(r, "qftbx_pade")
    assert report.stable and not report.verified and report.worst_margin_db < -0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["qft-toolbox-ex1", "acc90-toolbox-ex5", "garcia-sanz-dc-motor"])
def test_the_published_controllers_structures_are_verified_below_them(name):
    # The QFT Toolbox examples 1 and 5 and Garcia-Sanz's example 2.1 with their published
    # controllers as reference designs (each verified by the checker: tests/test_literature.py).
    r = _assert_dense_verified_and_not_above(_spec(name), ["published"])
    report, objective = _reference(r, "published")
    assert report.verified and r.objective < objective


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(f[:-5] for f in os.listdir(FOLDER) if f.endswith(".yaml")
                                        and f != "maglev-upper-extended-1z1p.yaml"))
def test_every_battery_problem_is_verified_in_dense_mode(name):
    spec = _spec(name)
    r = _assert_dense_verified_and_not_above(spec, list(spec.reference_designs))
    if "qftbx" in spec.reference_designs and not name.endswith("-extended"):
        _assert_design_mode_against_qftbx(spec)
    if name.endswith("-extended") and "qftbx_extended" in spec.reference_designs:
        _assert_design_mode_against_qftbx(spec, "qftbx_extended")


@pytest.mark.slow
def test_maglev_upper_extended_has_no_design_in_one_zero_and_one_pole():
    # QFTbx's extended maglev-upper needed two zeros and two poles; in the posed structure the
    # margin at every frequency cannot be met (QFTbx found no design): no design found, with the
    # least violation; the magnitude-only interval branch and bound cannot prove it, as the
    # violation comes from the stability of an open-loop unstable plant.
    r = qftopt.solve(_spec("maglev-upper-extended-1z1p"), reference_starts=False)
    assert r.status == "not_found" and r.least_violation_db > 1.0
    assert r.binding and r.binding[0]["spec"] == "stability"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dcm-ka-w5-extended", "maglev-upper-extended"])
def test_the_global_phase_reaches_qftbx_extended_gain_in_design_mode_without_reference_starts(name):
    # QFTbx's certified-minimum extended controllers (kc = 1298.93 and 38.4827, the specs'
    # reference design qftbx_extended): one batch of 256 screened points ended at 4881.66 and
    # 70.5994; the wider screen's batch and the second pass reach them (docs/global_search.md)
    _assert_design_mode_against_qftbx(_spec(name), "qftbx_extended")
