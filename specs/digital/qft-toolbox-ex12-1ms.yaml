# QFT Frequency Domain Control Design Toolbox, Example #12: the main example in discrete time,
# sampled every 0.001 s.
#
# Source (what was read): the toolbox's demo file qftex12.m (Y. Chait, 2/15/93, rev. 4.20.03 for V2,
# (c) 2002 Terasoft), which states the problem and the controller it offers LPSHAPE for each of its
# three sampling times 0.001, 0.003 and 0.01 s:
#   plant P(z) = Z(zoh(s) P(s)), P(s) = k/((s + a)(s + b)), k in [1, 10], a in [1, 5], b in [20, 30];
#   nominal plant nompt = 21: k = 1, a = 5, b = 30 (the template plants' order in the file);
#   1) robust stability; 2) |PG/(1 + PG)| < 1.2 at z = e^(jωT), ω in [0, π/T];
#   3) |Y/D| = |1/(1 + PG)| < 0.02 |(jω)^3 + 64(jω)^2 + 748jω + 2400| / |(jω)^2 + 14.4jω + 169|, ω < 10;
#   4) |Y/V| = |P/(1 + PG)| < 0.01 (the disturbance V added to the controller's output: in discrete
#      time, through the hold); stated "w < 50", checked by the file's chksiso on wl <= 10 only;
#   design frequencies w = [.1, 5, 10, 100, π/T] (margins), wbd2 = wbd3 = [.1, 5, 10];
#   the controller for T = 0.001 s: G(z) = 1950(z - 0.96)/(z - 0.8).
#
# Documented choices (not in the source):
#  - the margin spec is checked on [0.01, 0.999·π/T] rad/s = [0.01, 3138.5]: a sampled loop's
#    frequencies end at the Nyquist frequency π/T, which itself (z = -1) is left out; the
#    toolbox's design frequency π/T becomes the range's top;
#  - spec 4 is checked on [0.01, 10] rad/s, as the file checks it;
#  - the output-disturbance weight gets a factor 1/(s/1e6 + 1) to be proper (as in
#    specs/literature/qft-toolbox-ex1.yaml; < 5e-10 dB on [0.01, 10] rad/s);
#  - the members are the 8 vertices of the (k, a, b) box and the nominal one (the toolbox: 40
#    boundary plants), the checker's seeded random members besides;
#  - the objective is the controller's high-frequency gain |G(-1)| (at the Nyquist frequency),
#    the discrete counterpart of the continuous examples' objective (2123.33 for the published one).
name: qft-toolbox-ex12-1ms
description: >
  QFT Toolbox Example 12 (the main example in discrete time) at T = 0.001 s: P(z) the zero-order-hold
  equivalent of k/((s+a)(s+b)), k in [1,10], a in [1,5], b in [20,30]; margins |T| < 1.2, output and
  input disturbance rejection; a controller written in z.
source: >
  C. Borghesani, Y. Chait, O. Yaniv, "QFT Frequency Domain Control Design Toolbox" (Terasoft, 2003),
  Example 12; problem data and controllers as in the toolbox demo file qftex12.m.

sampling_time: 0.001     # s

parameters:
  k: {min: 1, nominal: 1, max: 10}
  a: {min: 1, nominal: 5, max: 5, unit: rad/s}
  b: {min: 20, nominal: 30, max: 30, unit: rad/s}

controller:
  - {name: G, structure: z_gain_zero_pole, zeros: 1, poles: 1, k: {min: 1, max: 1.0e+5, log: true}}

blocks:
  P: k/((s + a)*(s + b))
  V: z/z                    # a discrete unit: V enters at the controller's output, through the hold
  L: G*P
  W2: 0.02*(s**3 + 64*s**2 + 748*s + 2400)/((s**2 + 14.4*s + 169)*(s/1.0e6 + 1))

loop: {L: L, P: P, C: G}

specs:
  - name: robust_margins
    label: "spec 2 (W1)"
    kind: robust_stability          # |L/(1+L)|
    bound: 1.2
    omega: {min: 0.01, max: 3138.45}
    design_frequencies: [0.1, 5, 10, 100]
  - name: output_disturbance
    label: "spec 3 (W2)"
    kind: output_disturbance        # |1/(1+L)|
    bound: W2
    omega: {min: 0.01, max: 10}
    design_frequencies: [0.1, 5, 10]
  - name: input_disturbance
    label: "spec 4 (W3)"
    kind: upper                     # |V P/(1+L)|: P(z)/(1 + P(z)G(z))
    expr: V*P/(1 + L)
    bound: 0.01
    omega: {min: 0.01, max: 10}
    design_frequencies: [0.1, 5, 10]

objective: {hf_gain: G}

reference_designs:
  published: {G_k: 1950, G_z1: 0.96, G_p1: 0.8}
