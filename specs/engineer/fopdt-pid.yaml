# First-order plant with a delay (first-order Padé) and PID control, experiment 4.3 of
# Purohit et al. (2016), stated as an engineer states it: margins for every member, and the
# response to a unit reference step through a first-order prefilter against the time-domain
# requirements the QFT tracking models stand for.
#
# Source (what was read): QFTbx (Martinez-Forte), github.com/Isaac-Martinez-Forte/QFTbx,
#   examples/fopdt.qft and examples/README.md, as specs/literature/fopdt-published.yaml
#   transcribes them:
#   P = k (1 - td s/2)/((s + a)(1 + td s/2)), k in [1, 3], a in [1, 2], td in [0.08, 0.12] s;
#   robust stability |L/(1+L)| <= 1.2; tracking models T_L = 9/(s^3 + 7 s^2 + 15 s + 9),
#   T_U = 4/(s^2 + 3.3 s + 4); the published PID Kp = 1.88, Ti = 0.72 s, Td = 0.05 s.
# Publication: J. Purohit, A. Goldsztejn, C. Jermann, L. Granvilliers, F. Goualard,
#   P. S. V. Nataraj, Int. J. Robust Nonlinear Control 2016, doi 10.1002/rnc.3695, exp. 4.3.
#
# Documented choices (not in the source):
#   - margins: what |L/(1+L)| <= 1.2 guarantees, an M-circle of radius 1.2 excludes gain
#     margins below 20 log10(1 + 1/1.2) = 5.26 dB and phase margins below 2 asin(1/2.4) = 49.25 deg;
#   - the step requirements are the tracking models' own step responses (python-control,
#     200 001 points on [0, 20] s): T_U overshoots by 1.02 %, T_L's 10-90 % rise time is
#     2.559 s and it settles within 2 % by 4.723 s; asked of F L/(1+L), F = 1/(s/wf + 1), to 10 s;
#   - the PID has a derivative filter kd s/(tf s + 1), tf in [1e-3, 0.1] s, and the objective
#     is its high-frequency gain kp + kd/tf; the members are the vertices of the box and the
#     nominal one (the checker adds 500 random members);
#   - reference "published": the published PID with tf = 1e-3 s and the prefilter corner 2 rad/s.
name: fopdt-pid-engineer
description: >
  FOPDT (first-order Padé), k in [1, 3], a in [1, 2], td in [0.08, 0.12] s, PID: gain margin >=
  5.26 dB, phase margin >= 49.25 deg; reference step through F = 1/(s/wf + 1): overshoot <=
  1.02 %, 10-90 % rise time <= 2.559 s, settled within 2 % by 4.723 s.
source: >
  J. Purohit et al., Int. J. Robust Nonlinear Control 2016, doi 10.1002/rnc.3695, exp. 4.3;
  problem read from QFTbx (Martinez-Forte), examples/fopdt.qft and README.md.

parameters:
  k: {min: 1, nominal: 2, max: 3}
  a: {min: 1, nominal: 1.5, max: 2}
  td: {min: 0.08, nominal: 0.1, max: 0.12, unit: s}

sampling:
  vertices: true

tunables:
  kp: {min: 0.01, max: 100, log: true, initial: 1.88}
  ki: {min: 0.001, max: 100, log: true, initial: 2.61}
  kd: {min: 0.0001, max: 10, log: true, initial: 0.094}
  tf: {min: 0.001, max: 0.1, unit: s, log: true, initial: 0.001}
  wf: {min: 0.1, max: 100, unit: rad/s, log: true, initial: 2}

blocks:
  P: k*(1 - td*s/2)/((s + a)*(1 + td*s/2))
  C: kp + ki/s + kd*s/(tf*s + 1)
  L: C*P
  F: 1/(s/wf + 1)
  FT: F*L/(1 + L)

loop: {L: L, P: P, C: C}

specs:
  - {name: margins, kind: margins, gain_margin_db: 5.26, phase_margin_deg: 49.25}
  - {name: reference_step, kind: step, expr: FT, overshoot: 0.0102, rise_time: 2.559, settling_time: 4.723,
     settling_band: 0.02, horizon: 10}

objective: kp + kd/tf

reference_designs:
  published: {kp: 1.88, ki: 2.611111111111111, kd: 0.094, tf: 0.001, wf: 2}

check: {random_members: 500}
