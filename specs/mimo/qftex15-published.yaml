name: qftex15-published
description: >
  The QFT Toolbox's multi-loop example (Example 15, 2 x 2 MIMO): a diagonal controller for a
  2 x 2 plant with one uncertain parameter, every loop designed at once on the exact closed-loop
  elements, in the published controller's structure (order 5 per loop).
source: >
  Y. Chait, QFT Frequency Domain Control Design Toolbox, Terasoft, 2002, Example 15
  "Multi-Loop Design"; demo file QFTDemos/qftex15.m (public repository oygx210/QFT, commit
  9f65c86): plant, specifications, design frequencies and the published c1, c2.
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
# - the controller: the published c1 and c2 are k (s^2 + 2 zeta wn s + wn^2)^2 / (s (s + p1)
#   (s + p2) (s^2 + 2 zeta wn s + wn^2)) in root form (roots of nc1, dc1, nc2, dc2 by
#   numpy.roots); the gain is log-scaled over [1, 1e8].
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
    - {name: G1, structure: gain_zero_pole, complex_zeros: 2, poles: 2, complex_poles: 1, integrator: true, log: true,
       k: {min: 1, max: 1.0e+8, log: true}, wn_zero: {min: 0.1, max: 1000}, pole: {min: 0.1, max: 1000},
       wn_pole: {min: 0.1, max: 2000}}
    - {name: G2, structure: gain_zero_pole, complex_zeros: 2, poles: 2, complex_poles: 1, integrator: true, log: true,
       k: {min: 1, max: 1.0e+8, log: true}, wn_zero: {min: 0.1, max: 1000}, pole: {min: 0.1, max: 1000},
       wn_pole: {min: 0.1, max: 2000}}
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
# The global phase screens 1024 points of the 18-dimensional box (the default 256 found no
# stabilizing start in 258 s on this machine) and starts 2 local solves from them.
solve: {starts: 2, screen_points: 1024}
objective: G1_k + G2_k
reference_designs:
  # nc1 = 2.0532e+6 [1 173.4 1.361077e4 2.75809e4 1.1270886e5], dc1 = [1 854.43 2.5363e5
  # 2.87192337e7 7.5729623405e8 0]; c2 the same numerator with gain 6.086878e+5 and
  # dc2 = [1 718.65 1.785867e5 1.6925058e7 4.165129287e8 0]
  published: {G1_k: 2.0532e+6, G1_wn_zero1: 2.914950525342651, G1_zeta_zero1: 0.33782145345818015,
              G1_wn_zero2: 115.17224715733931, G1_zeta_zero2: 0.7442354325141596,
              G1_p1: 301.716965, G1_p2: 37.03764098, G1_wn_pole1: 260.3223011178179,
              G1_zeta_pole1: 0.9904556617130104,
              G2_k: 6.086878e+5, G2_wn_zero1: 2.914950525342651, G2_zeta_zero1: 0.33782145345818015,
              G2_wn_zero2: 115.17224715733931, G2_zeta_zero2: 0.7442354325141596,
              G2_p1: 165.91733404, G2_p2: 37.0377036, G2_wn_pole1: 260.3432589180906,
              G2_zeta_pole1: 0.9904135111958717}
