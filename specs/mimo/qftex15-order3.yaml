name: qftex15-order3
description: >
  The QFT Toolbox's multi-loop example (Example 15, 2 x 2 MIMO): a diagonal controller for a
  2 x 2 plant with one uncertain parameter, every loop designed at once on the exact closed-loop
  elements, with a controller of order 3 per loop (the published controllers are of order 5:
  specs/mimo/qftex15-published.yaml).
source: >
  Y. Chait, QFT Frequency Domain Control Design Toolbox, Terasoft, 2002, Example 15
  "Multi-Loop Design"; demo file QFTDemos/qftex15.m (public repository oygx210/QFT, commit
  9f65c86): plant, specifications and design frequencies.
# Choices, each from the demo file unless said:
# - plant: p11 = a/d, p12 = (3 + 0.5a)/d, p21 = 1/d, p22 = 8/d, d = s^2 + 0.03 a s + 10,
#   a in [6, 8]. The file's header comment gives p21 = 1/s; its code (the plant it designs
#   and analyses) has p21 = tf(1, den) = 1/d, which is used here.
# - robust margins |1 + L_i| > 1/1.8 with the other loop closed: 1/(1 + L_i) = S_ii, so
#   |S[i,i]| <= 1.8 over the demo's analysis band (it plots it on logspace(0,3); its bounds
#   use w = [.01 .1 1 5 7.5 10 100]): 0.01 to 1000 rad/s here.
# - sensitivity |s_ij| < a_i(w), w < 10: 0.01 w on the diagonal, 0.005 w off it, from 0.01
#   to 10 rad/s; the bound 0.01 s is made proper by a factor 1/(s/1e6 + 1) (1 + 1e-10 at
#   10 rad/s).
# - the controller: k (s + z)(s^2 + 2 zeta wn s + wn^2) / (s (s + p1) (s + p2)) per loop, in
#   root form, frequencies and the gain log-scaled; k is its high-frequency gain, so the
#   objective is not comparable with the published order-5 controllers' k (their k/s rolls off).
# - the family: a = 6, 7, 8 for the design members (the demo takes 20 values,
#   linspace(6, 8, 20), for its templates), the checker's 2000 random members besides.
parameters:
  a: {min: 6, max: 8, nominal: 6}
blocks:
  d: s**2 + 0.03*a*s + 10
  WS: 0.01*s/(s/1.0e+6 + 1)
  WC: 0.005*s/(s/1.0e+6 + 1)
plant:
  - [a/d, (3 + 0.5*a)/d]
  - [1/d, 8/d]
controller:
  diagonal:
    - {name: G1, structure: gain_zero_pole, zeros: 1, complex_zeros: 1, poles: 2, integrator: true, log: true,
       k: {min: 1, max: 1.0e+8, log: true}, zero: {min: 0.1, max: 1000}, wn_zero: {min: 0.1, max: 1000},
       pole: {min: 0.1, max: 2000}}
    - {name: G2, structure: gain_zero_pole, zeros: 1, complex_zeros: 1, poles: 2, integrator: true, log: true,
       k: {min: 1, max: 1.0e+8, log: true}, zero: {min: 0.1, max: 1000}, wn_zero: {min: 0.1, max: 1000},
       pole: {min: 0.1, max: 2000}}
sampling: {levels: {a: [7]}}
specs:
  - {name: margin1, kind: upper, expr: "S[1,1]", bound: 1.8, omega: {min: 0.01, max: 1000},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10, 100]}
  - {name: margin2, kind: upper, expr: "S[2,2]", bound: 1.8, omega: {min: 0.01, max: 1000},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10, 100]}
  - {name: s11, kind: upper, expr: "S[1,1]", bound: WS, omega: {min: 0.01, max: 10},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10]}
  - {name: s12, kind: upper, expr: "S[1,2]", bound: WC, omega: {min: 0.01, max: 10},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10]}
  - {name: s21, kind: upper, expr: "S[2,1]", bound: WC, omega: {min: 0.01, max: 10},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10]}
  - {name: s22, kind: upper, expr: "S[2,2]", bound: WS, omega: {min: 0.01, max: 10},
     design_frequencies: [0.01, 0.1, 1, 5, 7.5, 10]}
solve: {starts: 2}
objective: G1_k + G2_k
