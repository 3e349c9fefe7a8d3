# DC motor speed loop with five uncertain physical parameters (Example 2.1 of M. Garcia-Sanz,
# "Robust Control Engineering: Practical QFT Solutions", CRC Press, 2017), stated as an
# engineer states it: margins for every member, and the speed's response to a unit step of the
# reference, through a first-order prefilter, against the time-domain requirements the QFT
# tracking models stand for.
#
# Source (what was read): the plant, its uncertainty, the tracking models, the controller and
# the prefilter as specs/literature/garcia-sanz-dc-motor.yaml transcribes them (from M. Odeh's
# public MATLAB QFT scripts for Example 2.1, 2023; not checked against the book):
#   P(s) = KT/((J La) s^2 + (J Ra + b La) s + (b Ra + KT Ke)), Ke = KT, J in [4e-5, 8e-5],
#   b in [6e-5, 9e-5], La in [1e-3, 3e-3], Ra in [0.5, 0.7], KT in [0.04, 0.06];
#   robust stability |L/(1+L)| <= 1.46;
#   tracking models T_U = (s/1000 + 1)/((s/1562.5)^2 + 1.6 s/1562.5 + 1), T_L = 1/(s/1000 + 1)^2;
#   G(s) = 1000 (s/55 + 1)(s/1700 + 1)/(s (s/25000 + 1))                        <- "published"
#   F(s) = 1/(s/550 + 1).
#
# Documented choices (not in the source):
#   - margins: what |L/(1+L)| <= 1.46 guarantees, an M-circle of radius 1.46 excludes gain
#     margins below 20 log10(1 + 1/1.46) = 4.53 dB and phase margins below 2 asin(1/2.92) = 40.05 deg;
#   - the step requirements are the tracking models' own step responses (python-control,
#     200 001 points on [0, 0.02] s): T_U overshoots by 16.9 %, T_L's 10-90 % rise time is
#     3.358 ms and it settles within 2 % by 5.834 ms; asked of F L/(1+L) with the published F:
#     overshoot <= 16.9 %, rise time <= 3.358 ms, within 2 % from 5.834 ms on, to 20 ms;
#   - the prefilter is F = 1/(s/wf + 1) with wf a tunable: with the published wf = 550 rad/s
#     F alone rises (10-90 %) in 2.2/550 s = 4.0 ms, slower than T_L allows, so the time-domain
#     requirements ask another prefilter corner;
#   - the controller structure and the objective (the high-frequency gain K p1/(z1 z2)) are
#     those of the literature battery's file.
name: garcia-sanz-dc-motor-engineer
description: >
  DC motor speed loop, five uncertain parameters: gain margin >= 4.53 dB and phase margin >=
  40.05 deg; the reference step through F = 1/(s/wf + 1): overshoot <= 16.9 %, 10-90 % rise
  time <= 3.358 ms, settled within 2 % by 5.834 ms.
source: >
  M. Garcia-Sanz, "Robust Control Engineering: Practical QFT Solutions", CRC Press, 2017,
  Example 2.1 (DC motor); numbers as transcribed in M. Odeh's public MATLAB QFT scripts (2023).

parameters:
  J: {min: 4.0e-5, nominal: 6.0e-5, max: 8.0e-5, unit: kg m^2}
  b: {min: 6.0e-5, nominal: 6.0e-5, max: 9.0e-5, unit: N m s/rad}
  La: {min: 1.0e-3, nominal: 1.0e-3, max: 3.0e-3, unit: H}
  Ra: {min: 0.5, nominal: 0.7, max: 0.7, unit: ohm}
  KT: {min: 0.04, nominal: 0.04, max: 0.06, unit: N m/A}
  Ke: {expr: KT, unit: V s/rad}

sampling:
  vertices: true          # 2^5 vertices + nominal = 33 members

tunables:
  K: {min: 1, max: 1.0e+6, log: true, initial: 1000}
  z1: {min: 0.1, max: 1.0e+5, unit: rad/s, log: true, initial: 55}
  z2: {min: 0.1, max: 1.0e+5, unit: rad/s, log: true, initial: 1700}
  p1: {min: 1, max: 1.0e+6, unit: rad/s, log: true, initial: 25000}
  wf: {min: 100, max: 1.0e+5, unit: rad/s, log: true, initial: 550}

blocks:
  P: KT/(J*La*s**2 + (J*Ra + b*La)*s + (b*Ra + KT*Ke))
  G: K*(s/z1 + 1)*(s/z2 + 1)/(s*(s/p1 + 1))
  L: G*P
  F: 1/(s/wf + 1)
  FT: F*L/(1 + L)

loop: {L: L, P: P, C: G}

specs:
  - {name: margins, kind: margins, gain_margin_db: 4.53, phase_margin_deg: 40.05}
  - {name: reference_step, kind: step, expr: FT, overshoot: 0.169, rise_time: 3.358e-3,
     settling_time: 5.834e-3, settling_band: 0.02, horizon: 0.02}

objective: K*p1/(z1*z2)

reference_designs:
  published: {K: 1000, z1: 55, z2: 1700, p1: 25000, wf: 550}

check: {random_members: 500}
