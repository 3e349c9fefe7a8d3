name: hx-published
description: >
  Garcia-Sanz's heat exchanger: a 2 x 2 plant of first-order entries with uncertain gains and
  time constants, the published non-diagonal controller G = G_alpha G_beta (a fixed
  precompensator G_alpha and a diagonal G_beta), its diagonal designed with every loop at once
  on the exact equivalent loops L[i] (the other loop closed).
source: >
  M. Garcia-Sanz, Robust Control Engineering: Practical QFT Solutions, CRC Press, 2017,
  Example 8.1, as transcribed in MIMO/HX_MIMO_2x2_Method2.m of the public repository moe93/QFT
  (M. Odeh, 2023, commit aaf209c): plant, parameter ranges, specifications, G_alpha ("Dr.
  Garcia controller"), G_beta and the prefilter.
# Choices, each from the script unless said:
# - plant p_ij = k_ij/(t_ij s + 1), every gain and time constant in its [min, max] (the
#   script grids each at 2 levels: the 256 vertices here, with the nominal, its mean values).
# - G_alpha: g11 = g22 = (1.24 s + 0.16)/(s + 0.01), g12 = -(1.53 s + 0.19)/(s + 0.01),
#   g21 = -(0.18 s + 0.1)/(s + 0.01), fixed (the precompensator).
# - G_beta: the script's g11_b = 0.9 (s/0.24 + 1)/(s (s/40 + 1)) (its Eq. CS3.25) and
#   g22_b = 0.4 (s/0.1 + 1)/(s (s/40 + 1)) (Eq. CS3.29), used when its controllerDesigns/*.shp
#   files are absent; those files are binary (MAT) and are not read here. Structure
#   gain_zero_pole in Bode form with an integrator; the objective is the sum of the two
#   high-frequency gains k p/z.
# - specifications, per loop i on the loop's equivalent loop L[i] with the other loop closed
#   (the script applies them to its sequential equivalent plants qx11 = 1/Pxinv(1,1), loop 2
#   open at infinite gain, and qx22 with loop 1 closed; here both loops use the exact L[i]):
#   type 1, |L/(1 + L)| <= 1.01 on its omega_1 (0.001 to 1000 rad/s); type 3,
#   |1/(1 + L)| = |S[i,i]| <= |s/(s + 1)| on omega_3 (0.001 to 10 rad/s); type 6, the spread of
#   |L/(1 + L)| within |T_U/T_L|, T_U = (2 s + 1.02)/(0.8 s^2 + 1.7 s + 1),
#   T_L = 0.98/(0.4 s^2 + 2 s + 1), on omega_6 (0.001 to 10 rad/s). The script's working
#   frequencies are the design frequencies.
# - the prefilter f11 = f22 = (s/20 + 1)/(s/2 + 1) (its Eq. 8.184 and 8.188), fixed, for the
#   reference-to-output elements T[i,j].
parameters:
  k11: {min: 6.3, max: 7.7}
  t11: {min: 3.6, max: 4.4}
  k12: {min: 8.9, max: 9.1}
  t12: {min: 4.9, max: 5.1}
  k21: {min: 2.9, max: 3.1}
  t21: {min: 7.9, max: 8.1}
  k22: {min: 4.5, max: 5.5}
  t22: {min: 1.8, max: 2.2}
blocks:
  WS: s/(s + 1)
  TU: (2*s + 1.02)/(0.8*s**2 + 1.7*s + 1)
  TL: 0.98/(0.4*s**2 + 2*s + 1)
plant:
  - [k11/(t11*s + 1), k12/(t12*s + 1)]
  - [k21/(t21*s + 1), k22/(t22*s + 1)]
controller:
  precompensator:
    - [(1.24*s + 0.16)/(s + 0.01), -(1.53*s + 0.19)/(s + 0.01)]
    - [-(0.18*s + 0.1)/(s + 0.01), (1.24*s + 0.16)/(s + 0.01)]
  diagonal:
    - {name: G1, structure: gain_zero_pole, form: bode, zeros: 1, poles: 1, integrator: true, log: true,
       k: {min: 0.01, max: 100, log: true}, zero: {min: 0.001, max: 10}, pole: {min: 1, max: 1000}}
    - {name: G2, structure: gain_zero_pole, form: bode, zeros: 1, poles: 1, integrator: true, log: true,
       k: {min: 0.01, max: 100, log: true}, zero: {min: 0.001, max: 10}, pole: {min: 1, max: 1000}}
prefilter:
  diagonal: [(s/20 + 1)/(s/2 + 1), (s/20 + 1)/(s/2 + 1)]
specs:
  - {name: stability1, kind: upper, expr: "L[1]/(1 + L[1])", bound: 1.01, omega: {min: 0.001, max: 1000},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10, 50, 100, 500, 1000]}
  - {name: stability2, kind: upper, expr: "L[2]/(1 + L[2])", bound: 1.01, omega: {min: 0.001, max: 1000},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10, 50, 100, 500, 1000]}
  - {name: sensitivity1, kind: upper, expr: "S[1,1]", bound: WS, omega: {min: 0.001, max: 10},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10]}
  - {name: sensitivity2, kind: upper, expr: "S[2,2]", bound: WS, omega: {min: 0.001, max: 10},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10]}
  - {name: tracking1, kind: spread, expr: "L[1]/(1 + L[1])", upper: TU, lower: TL, omega: {min: 0.001, max: 10},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10]}
  - {name: tracking2, kind: spread, expr: "L[2]/(1 + L[2])", upper: TU, lower: TL, omega: {min: 0.001, max: 10},
     design_frequencies: [0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1, 5, 10]}
objective: G1_k*G1_p1/G1_z1 + G2_k*G2_p1/G2_z1
reference_designs:
  published: {G1_k: 0.9, G1_z1: 0.24, G1_p1: 40, G2_k: 0.4, G2_z1: 0.1, G2_p1: 40}
