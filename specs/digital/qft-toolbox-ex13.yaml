# QFT Frequency Domain Control Design Toolbox, Example #13: QFT tracking in discrete time (2 DOF).
#
# Source (what was read): the toolbox's demo file qftex13.m (Y. Chait, 2/15/93, rev. 4.21.03 for V2,
# (c) 2002 Terasoft):
#   plant P(z) = Z(zoh(s) P(s)), k in [1, 10], a in [1, 10], T = 0.001 s; the file lists its 16 template
#   plants as z-domain coefficients, and they are those of P(s) = k·a/(s(s + a)) (the gains of the
#   numerators, 1 to 90, are k·a: rows 1-5 a = 1, k = 1, 2.5, 5, 7.5, 10; rows 6-10 a = 10, the same k;
#   rows 11-16 a = 2, 4.5, 9 with k = 1 and 10), the plant of the toolbox's continuous Example 2 —
#   its comment writes k/(s(s + a)); nominal P(1,1,1): k = 1, a = 1;
#   1) robust stability; 2) |PG/(1 + PG)| < 1.2 at z = e^(jωT), ω > 0;
#   3) tracking a(ω) < |F PG/(1 + PG)| < b(ω), a = 120/(s^3 + 17s^2 + 82s + 120) (the file's ml; its
#      comment reads 828 for 82), b = 0.6584(s + 30)/(s^2 + 4s + 19.752); stated "w < 10", bounds at
#      wbd7 = [.1, .5, 1, 15] and checked by chksiso on wl <= 15;
#   design frequencies w = [.1, .5, 1, 2, 15, 100, 1000, π/T] (margins);
#   the controller G(z) = 2235(z - 0.998)/(z - 0.5) and the prefilter F(z) = 0.2489027e-4 z/(z^2 - 1.9912137z + 0.9912386).
#
# Documented choices (not in the source):
#  - the tracking spec is posed as in QFT's usual order (specs/paper.yaml does the same): the spread of
#    |T| over the members at most |b|/|a| (dB), the prefilter fitted afterwards; on [0.1, 15] rad/s;
#  - the margin spec on [0.01, 0.999·π/T] = [0.01, 3138.5] rad/s (π/T itself, z = -1, left out);
#  - the members: the 4 vertices of the (k, a) box and the nominal one, the checker's random members besides;
#  - the objective is |G(-1)| (the gain at the Nyquist frequency; 2235·1.998/1.5 = 2977 for the published G).
name: qft-toolbox-ex13
description: >
  QFT Toolbox Example 13 (QFT tracking, discrete time, T = 0.001 s): P(z) the zero-order-hold equivalent
  of k·a/(s(s+a)), k in [1,10], a in [1,10]; margins |T| < 1.2 and the tracking spread between a(ω) and b(ω).
source: >
  C. Borghesani, Y. Chait, O. Yaniv, "QFT Frequency Domain Control Design Toolbox" (Terasoft, 2003),
  Example 13; problem data and controller as in the toolbox demo file qftex13.m.

sampling_time: 0.001     # s

parameters:
  k: {min: 1, nominal: 1, max: 10}
  a: {min: 1, nominal: 1, max: 10, unit: rad/s}

controller:
  - {name: G, structure: z_gain_zero_pole, zeros: 1, poles: 1, k: {min: 1, max: 1.0e+5, log: true}}

blocks:
  P: k*a/(s*(s + a))          # the template plants' gains are k·a (see above)
  L: G*P
  T: L/(1 + L)
  TU: 0.6584*(s + 30)/(s**2 + 4*s + 19.752)
  TL: 120/(s**3 + 17*s**2 + 82*s + 120)

loop: {L: L, P: P, C: G}

specs:
  - name: robust_margins
    label: "spec 2 (W1)"
    kind: robust_stability
    bound: 1.2
    omega: {min: 0.01, max: 3138.45}
    design_frequencies: [0.1, 0.5, 1, 2, 15, 100, 1000]
  - name: tracking_spread
    label: "spec 3 (W7)"
    kind: spread
    expr: T
    upper: TU
    lower: TL
    omega: {min: 0.1, max: 15}
    design_frequencies: [0.1, 0.5, 1, 15]

objective: {hf_gain: G}

reference_designs:
  published: {G_k: 2235, G_z1: 0.998, G_p1: 0.5}
