"""The digital battery (specs/digital/): every spec loads as a sampled loop, and the checker's
verdicts on the sources' own designs.

Reference values: the QFT Toolbox's demo files (``qftex12.m``, ``qftex13.m``) give the controllers
and say they meet their specs; the 10 ms controller of Example 12 is short of the output
disturbance weight at DC on the nominal plant ``k = 1, a = 5, b = 30``, by a hand calculation:
``L(1) = G(1)·P(0) = 1998·0.7·0.37/(0.8·1.745)/150``, ``|1/(1 + L)| = 0.288080`` against
``W2(0) = 0.02·2400/169 = 0.284024``, 0.1232 dB. The paper's hand design (Kp = 20 V/m) meets
(11)–(14) with +0.062 dB in continuous time (docs/paper.md); sampled at 1 kHz through Tustin it
keeps most of that margin.
"""

import math
import os

import pytest

import qftopt
from qftopt.spec.format import CheckSettings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FOLDER = os.path.join(ROOT, "specs", "digital")
QUICK = CheckSettings(random_members=20, worst_case_search=False, instability_search=False)


def path(name):
    return os.path.join(FOLDER, name)


def test_every_digital_spec_is_a_sampled_loop_below_nyquist():
    names = sorted(n for n in os.listdir(FOLDER) if n.endswith(".yaml"))
    assert len(names) >= 7
    for name in names:
        spec = qftopt.load_spec(path(name))
        assert spec.sampled is not None, name
        assert all(item.omega.max < math.pi / spec.sampled.sampling_time for item in spec.specs), name
        assert spec.reference_designs, name


@pytest.mark.parametrize("name", ["qft-toolbox-ex12-1ms.yaml", "qft-toolbox-ex12-3ms.yaml",
                                  "qft-toolbox-ex13.yaml"])
def test_the_toolbox_controllers_meet_their_specs(name):
    spec = qftopt.load_spec(path(name))
    report = qftopt.check(spec, spec.reference_designs["published"], QUICK)
    assert report.verified and report.stable
    assert report.stability.max_pole_radius < 1


def test_the_10ms_toolbox_controller_misses_the_output_disturbance_weight_at_dc():
    spec = qftopt.load_spec(path("qft-toolbox-ex12-10ms.yaml"))
    report = qftopt.check(spec, spec.reference_designs["published"], QUICK)
    loop_gain = 1998 * 0.7 * 0.37 / (0.8 * 1.745) / 150
    expected = 20 * math.log10((0.02 * 2400 / 169) / (1 / (1 + loop_gain)))   # −0.1232 dB
    by_name = {r.name: r for r in report.specs}
    assert by_name["output_disturbance"].worst_margin_db == pytest.approx(expected, abs=2e-3)
    assert not report.verified and report.stable


def test_the_papers_hand_design_sampled_at_1khz():
    spec = qftopt.load_spec(path("paper-1khz.yaml"))
    report = qftopt.check(spec, spec.reference_designs["hand"], QUICK)
    assert report.verified
    assert 0 < report.worst_margin_db < 0.062 + 0.01
