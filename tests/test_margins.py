"""Loop margins from the exact forms (qftopt.verify.margins) against closed-form values and python-control."""

import control
import numpy as np
import pytest

from qftopt.verify import margins
from qftopt.expressions.zpk import Zpk


def _batch(ks, zeros, poles) -> Zpk:
    """Members with the given gains and the same roots (nan pads absent roots)."""
    n = len(ks)
    return Zpk(np.asarray(ks, dtype=float),
               np.tile(np.asarray(zeros, dtype=complex), (n, 1)).reshape(n, len(zeros)),
               np.tile(np.asarray(poles, dtype=complex), (n, 1)).reshape(n, len(poles)))


def test_third_order_lag_margins_equal_the_closed_form():
    # L = k/(s+1)^3: the phase is -180 deg at w = sqrt(3), where |L| = k/8, so GM = 20log10(8/k);
    # |L| = 1 at w_c = sqrt(k^(2/3) - 1), where PM = 180 - 3 atan(w_c) (deg).
    ks = np.array([2.0, 4.0, 6.0, 7.9, 12.0])
    gm, w_gm, pm, w_pm = margins.member_margins(_batch(ks, [], [-1, -1, -1]))
    wc = np.sqrt(ks ** (2 / 3) - 1)
    assert w_gm == pytest.approx(np.full(len(ks), np.sqrt(3.0)), rel=1e-12)
    assert gm == pytest.approx(20 * np.log10(8 / ks), rel=1e-10, abs=1e-10)
    assert w_pm == pytest.approx(wc, rel=1e-12)
    assert pm == pytest.approx(180 - 3 * np.degrees(np.arctan(wc)), rel=1e-10, abs=1e-10)


def test_lightly_damped_loop_margins_agree_with_python_control():
    # A type-1 loop with a resonance of damping 0.002 (several crossings near it): the refinement
    # must find each crossing inside its bracket, where the regula-falsi point can stall.
    wn, zeta = 30.0, 0.002
    poles = [0.0, -zeta * wn + 1j * wn * np.sqrt(1 - zeta ** 2), -zeta * wn - 1j * wn * np.sqrt(1 - zeta ** 2), -2.0]
    ks = np.array([5.0, 40.0, 400.0])
    gm, w_gm, pm, w_pm = margins.member_margins(_batch(ks * wn ** 2, [-1.0], poles))
    for i, k in enumerate(ks):
        sys = control.zpk([-1.0], poles, k * wn ** 2)
        gm_pc, pm_pc, _, w_gm_pc, w_pm_pc, _ = control.stability_margins(sys)
        assert pm[i] == pytest.approx(pm_pc, abs=1e-6)
        assert w_pm[i] == pytest.approx(w_pm_pc, rel=1e-6)
        if np.isfinite(gm[i]):
            assert 10 ** (-gm[i] / 20) == pytest.approx(1 / gm_pc, rel=1e-6)
            assert w_gm[i] == pytest.approx(w_gm_pc, rel=1e-6)


def test_refinement_reaches_the_tolerance_in_few_evaluations():
    # Illinois steps converge superlinearly: 0.01-decade brackets of a smooth function reach
    # 1e-13 decades in far fewer than the 37 halvings bisection needs (counted evaluations).
    calls = []

    class Counting(margins._Rows):
        def take(self, rows):
            out = super().take(rows)
            out.__class__ = Counting
            return out

        def __call__(self, s):
            calls.append(len(s))
            return super().__call__(s)

    tf = _batch([4.0, 6.0], [], [-1, -1, -1])
    rows = Counting.__new__(Counting)
    margins._Rows.__init__(rows, tf, np.array([0, 1]))
    w = margins._refine(rows, np.log10(np.array([1.7, 1.7])), np.log10(np.array([1.75, 1.75])), lambda v: v.imag)
    assert 10 ** w == pytest.approx([np.sqrt(3.0)] * 2, rel=1e-13)
    assert len(calls) <= 14
