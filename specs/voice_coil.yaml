# A voice-coil actuator: a double integrator with an uncertain gain, times a lightly damped
# structural resonance, under a lead/lag controller and a notch; the sensitivity |S| <= 2.
name: voice-coil-resonance
description: >
  Voice-coil positioning stage: k/s^2 times a lightly damped resonance (zeta_r in [0.01, 0.05],
  w_r in [3000, 5000] rad/s); a two-section lead/lag and a notch at 4000 rad/s; |S| <= 2.
source: >
  Posed for qftopt as a motion-control example with a sharp resonance peak between the
  checker's grid points.

parameters:
  k: {min: 0.7e+6, nominal: 1.0e+6, max: 1.3e+6, unit: m/(V s^2)}   # force constant / mass
  zeta_r: {min: 0.01, nominal: 0.03, max: 0.05}                     # resonance damping
  w_r: {min: 3000, nominal: 4000, max: 5000, unit: rad/s}           # resonance frequency

controller:
  - name: Lead
    structure: lead_lag
    sections: 2
    k: {min: 0.01, max: 10}
    zero: {min: 1, max: 10000}
    pole: {min: 1, max: 10000}
  - name: N
    structure: gain_zero_pole
    form: bode
    complex_zeros: 1
    complex_poles: 1
    k: {fixed: 1, min: 0.5, max: 2}
    wn_zero: {min: 1000, max: 10000}
    wn_pole: {min: 1000, max: 10000}
    zeta_zero: {min: 0.001, max: 1}
    zeta_pole: {min: 0.05, max: 2}

blocks:
  C: Lead*N
  P: k/s**2 * w_r**2/(s**2 + 2*zeta_r*w_r*s + w_r**2)

loop: {L: C*P, P: P, C: C}

specs:
  - name: s_peak
    kind: sensitivity
    bound: 2
    omega: {min: 10, max: 20000}

objective: {hf_gain: Lead*N}   # the loop's high-frequency gain: Lead's times the notch's

reference_designs:
  # The lead: zero 200, pole 1500 rad/s; the lag: pole 10, zero 30 rad/s; the notch's zero pair
  # at 4000 rad/s (zeta 0.05), its pole pair at 4000 rad/s (zeta 0.5). It breaks |S| <= 2 at
  # the vertex k = 1.3e6, zeta_r = 0.01, w_r = 5000: max|S| = 2.0707 at 4986.54 rad/s, -0.302 dB
  # (python-control on that member, tests/test_peaks.py), between the checker's grid points
  # 4954.5 and 5011.9 rad/s.
  hand: {Lead_k: 0.2084, Lead_z1: 200, Lead_p1: 1500, Lead_z2: 30, Lead_p2: 10,
         N_wn_zero1: 4000, N_zeta_zero1: 0.05, N_wn_pole1: 4000, N_zeta_pole1: 0.5}

check:
  random_members: 2000
