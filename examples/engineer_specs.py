"""Specs as an engineer states them: a phase margin and step-response requirements, solved,
verified, and compared with python-control.

The plant is a DC motor's speed loop, P(s) = K/(tau s + 1), K in [2, 4] rad/(V s), tau in
[0.2, 0.5] s, under PI control C(s) = kp + ki/s with kp at most 2 V s/rad (the noise the
amplifier may pass). The requirements, for every member: 60 deg of phase margin; a reference
step that overshoots by at most 5 % and is within 2 % from 1 s on; a load step (the
disturbance path P/(1 + L)) whose speed error peaks below 0.5 and is within 0.02 from 1.5 s on.
The objective is the largest integral gain (the best low-frequency load rejection).

An independent answer: with kp at its limit the integral gain is the only free direction, and
a bisection on ki with python-control's step responses of the 3 x 3 design grid of members
finds where the overshoot reaches 5 %; the optimizer's ki is within 1 % of it.

Run: python examples/engineer_specs.py
"""

import control
import numpy as np

import qftopt
from qftopt.views.text import format_solve

SPEC = {
    "name": "motor-speed-pi-engineer",
    "parameters": {"K": {"min": 2, "max": 4, "unit": "rad/(V s)"}, "tau": {"min": 0.2, "max": 0.5, "unit": "s"}},
    "sampling": {"grid": {"K": 3, "tau": 3}},
    "tunables": {"kp": {"min": 0.01, "max": 2, "unit": "V s/rad", "initial": 0.5},
                 "ki": {"min": 0.01, "max": 50, "unit": "V/rad", "initial": 1}},
    "blocks": {"P": "K/(tau*s + 1)", "C": "kp + ki/s", "L": "C*P", "T": "L/(1 + L)", "SP": "P/(1 + L)"},
    "loop": {"L": "L", "P": "P", "C": "C"},
    "specs": [
        {"name": "margins", "kind": "margins", "phase_margin_deg": 60},
        {"name": "reference", "kind": "step", "expr": "T", "overshoot": 0.05, "settling_time": 1.0,
         "settling_band": 0.02, "horizon": 3},
        {"name": "load", "kind": "step", "expr": "SP", "final": 0, "peak": 0.5, "settling_time": 1.5,
         "settling_band": 0.02, "horizon": 3},
    ],
    "objective": "-ki",
    "check": {"random_members": 300},
}


def overshoot(kp: float, ki: float, K: float, tau: float) -> float:
    """python-control's overshoot (fraction) of the reference step of one member."""
    s = control.tf("s")
    T = control.feedback((kp + ki / s) * K / (tau * s + 1), 1)
    t = np.linspace(0, 3, 3001)
    return control.step_info(control.step_response(T, T=t).outputs.ravel(), t, yfinal=1.0)["Overshoot"] / 100


def bisect_ki(kp: float) -> float:
    """The largest ki whose reference step overshoots by at most 5 % on every design member."""
    members = [(K, tau) for K in (2, 3, 4) for tau in (0.2, 0.35, 0.5)]
    lo, hi = 1.0, 20.0
    for _ in range(22):  # to 20/2^22 V/rad
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max(overshoot(kp, mid, K, tau) for K, tau in members) <= 0.05 else (lo, mid)
    return lo


def main() -> None:
    spec = qftopt.load_spec(SPEC)
    result = qftopt.solve(spec)
    print(format_solve(spec, result))
    kp, ki = result.design["kp"], result.design["ki"]
    worst = next(q for q in result.report.responses[1].requirements if q.name == "overshoot")
    pc = overshoot(kp, ki, worst.member["K"], worst.member["tau"])
    print(f"worst member's overshoot: qftopt {100 * worst.value:.4f} %, python-control {100 * pc:.4f} %")
    ref = bisect_ki(kp)
    print(f"independent bisection on ki (python-control, design members): ki = {ref:.5g} V/rad; "
          f"qftopt ki = {ki:.5g} V/rad (relative difference {abs(ref - ki) / ref:.1e})")


if __name__ == "__main__":
    main()
