"""Solves of margins and step specs judged by python-control, a judge that shares no code with
qftopt: what the solve verifies meets the margins to 0.01 dB / 0.01° on seeded random members
it never saw."""

import control
import numpy as np
import pytest

import qftopt
from qftopt.spec import members as mem
from qftopt.spec.format import load_spec

PID_LOOP = {
    "parameters": {"k": {"min": 1, "max": 3}, "tau": {"min": 0.5, "max": 1.5, "unit": "s"}},
    "sampling": {"grid": {"k": 5, "tau": 5}},
    "tunables": {"kp": {"min": 0.01, "max": 20, "log": True, "initial": 0.5},
                 "ki": {"min": 0.01, "max": 20, "log": True, "initial": 0.2},
                 "kd": {"min": 0.001, "max": 20, "log": True, "initial": 0.1}},
    "blocks": {"P": "k/(tau*s + 1)**3", "C": "kp + ki/s + kd*s/(0.05*s + 1)", "L": "C*P", "T": "L/(1 + L)"},
    "loop": {"L": "L", "P": "P", "C": "C"},
    "objective": "-ki",
}


def _loop(design: dict, k: float, tau: float):
    s = control.tf("s")
    C = design["kp"] + design["ki"] / s + design["kd"] * s / (0.05 * s + 1)
    return C * k / (tau * s + 1) ** 3


@pytest.mark.slow
def test_a_solved_margins_spec_meets_python_controls_margins_on_unseen_members():
    """A 5 × 5 family, three PID gains, 6 dB and 45° on every member, the largest ki: the
    verified optimum's margins by python-control's ``stability_margins`` (every crossing) on
    40 seeded random members are ≥ 6 dB − 0.01 dB and ≥ 45° − 0.01°, and the phase margin binds
    (within 0.1° of 45° on the worst design member, as a maximal ki must)."""
    spec = load_spec(dict(PID_LOOP, name="pid-margins", specs=[
        {"name": "margins", "kind": "margins", "gain_margin_db": 6, "phase_margin_deg": 45}]))
    result = qftopt.solve(spec)
    assert result.status == "verified"
    family = mem.concat([mem.random_members(spec, 40, seed=2024), mem.design_members(spec)])
    pms, gms = [], []
    for i in range(len(family)):
        gm, pm = control.stability_margins(_loop(result.design, family.values["k"][i], family.values["tau"][i]),
                                           returnall=True)[:2]
        gms.append(np.min(np.abs(20 * np.log10(gm))))
        pms.append(np.min(np.abs(pm)))
    assert min(gms) >= 6 - 0.01 and min(pms) >= 45 - 0.01
    assert min(pms[40:]) <= 45 + 0.1
