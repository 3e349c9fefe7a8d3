# The ACC robust control benchmark (two-mass-spring system, non-collocated control), stated as
# an engineer states it: margins for every spring stiffness, and the settling of the impulse
# response of the second mass.
#
# Sources (what was read):
#   - the plant, its uncertainty and the toolbox's controller: the QFT Toolbox's Example 5
#     ("ACC benchmark"), demo files qftdm5.m and qftdm5c.m, as specs/literature/acc90-toolbox-ex5.yaml
#     transcribes them: P = k/(m1 s^2 (m2 s^2 + (1 + m2/m1) k)), m1 = m2 = 1, k in [0.5, 2];
#     G = 0.032 (10 s + 1)/(s^2/0.25 + s/0.5 + 1) ("toolbox");
#   - the benchmark: B. Wie and D. S. Bernstein, "A benchmark problem for robust control
#     design", Proc. American Control Conference 1990, pp. 961-962 (not read here); its
#     Problem 1 as commonly restated: closed-loop stable for k in [0.5, 2], and for a unit
#     impulse disturbance on the second mass, a settling time of about 15 s of its position.
#
# Documented choices (not in the sources):
#   - the margins are those the toolbox's robust-stability bound |L/(1+L)| <= 2.25 guarantees
#     (an M-circle of radius M excludes gain margins below 20 log10(1 + 1/M) = 3.19 dB and phase
#     margins below 2 asin(1/(2M)) = 25.7 deg), asked as margins for every k;
#   - "settling time 15 s" is read as |x2(t)| <= 0.1 (per unit impulse) from 15 s on, for the
#     nominal stiffness k = 1, judged to 40 s; the impulse response of PW/(1 + L) is the unit
#     step response of s PW/(1 + L) (a step kind on that expression, final value 0);
#   - the controller structure is the toolbox's (gain, one real zero, a complex pole pair);
#     objective: its high-frequency asymptote K wn^2/z (G ~ K wn^2/(z s)), the noise it passes.
name: acc-benchmark-engineer
description: >
  ACC two-mass-spring benchmark, k in [0.5, 2]: gain margin >= 3.19 dB and phase margin >=
  25.7 deg for every k; the nominal plant's impulse response settles within 0.1 by 15 s.
source: >
  QFT Toolbox (Borghesani, Chait, Yaniv) Example 5, qftdm5.m, qftdm5c.m; B. Wie and D. S.
  Bernstein, Proc. ACC 1990, pp. 961-962 (Problem 1, as commonly restated).

parameters:
  m1: {value: 1, unit: kg}
  m2: {value: 1, unit: kg}
  k: {min: 0.5, nominal: 1, max: 2, unit: N/m}
  k0: {value: 1, unit: N/m}            # the benchmark's nominal stiffness

sampling:
  vertices: true
  grid: {k: 7}

tunables:
  K: {min: 0.001, max: 10, log: true, initial: 0.032}
  z: {min: 0.001, max: 100, unit: rad/s, log: true, initial: 0.1}
  wn: {min: 0.01, max: 100, unit: rad/s, log: true, initial: 0.5}
  zeta: {min: 0.05, max: 2, initial: 0.5}

blocks:
  P: k/(m1*s**2*(m2*s**2 + (1 + m2/m1)*k))             # force on m1 -> position of m2
  G: K*(s/z + 1)/(s**2/wn**2 + 2*zeta*s/wn + 1)
  L: G*P
  P0: k0/(m1*s**2*(m2*s**2 + (1 + m2/m1)*k0))
  PW0: (m1*s**2 + k0)/(m1*s**2*(m2*s**2 + (1 + m2/m1)*k0))   # force on m2 -> position of m2
  XW0: s*PW0/(1 + G*P0)                                  # step response = impulse response of PW0/(1 + L0)

loop: {L: L, P: P, C: G}

specs:
  - {name: margins, kind: margins, gain_margin_db: 3.19, phase_margin_deg: 25.7}
  - {name: impulse_settling, kind: step, expr: XW0, final: 0, settling_time: 15, settling_band: 0.1,
     horizon: 40}

objective: K*wn**2/z

reference_designs:
  toolbox: {K: 0.032, z: 0.1, wn: 0.5, zeta: 0.5}

check: {random_members: 500}
