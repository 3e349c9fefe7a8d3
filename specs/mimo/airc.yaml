name: airc
description: >
  Maciejowski's aircraft model AIRC (3 x 3: altitude, forward speed and pitch angle from
  spoiler angle, forward acceleration and elevator angle), with an uncertain effectiveness of
  each input, under a decentralized (diagonal) controller designed with every loop at once.
source: >
  J. M. Maciejowski, Multivariable Feedback Design, Addison-Wesley, 1989 (the AIRC model,
  state-space matrices A, B, C); the matrices as used in many public copies, e.g. the
  repositories found by the string "-0.0538 -0.1712" (the second row of A).
# Choices (the source poses no QFT problem on this model; these are ours):
# - the plant is given in state space, so its pole polynomial is det(sI - A) (AIRC is minimal:
#   McMillan degree 5; its poles 0, -0.780 +- 1.030j, -0.0176 +- 0.183j by numpy.linalg.eigvals)
#   and its entries are derived exactly from A, B, C;
# - each input's effectiveness e1, e2, e3 in [0.8, 1.2] (B's columns scaled), a 20 %
#   actuator uncertainty;
# - the pairing of the source's inputs and outputs (spoiler -> altitude, forward acceleration
#   -> speed, elevator -> pitch); the altitude loop k (s + z)/(s + p) (the plant integrates
#   altitude), the others k (s + z)/(s (s + p)); the low-frequency signs of P[1,1] and P[3,3]
#   are negative, so are their gains (a random search of 200 000 static diagonal gains finds
#   u = -diag(-0.10, 0.47, -34.3) y stable with every pole left of -0.37 1/s, so the pairing
#   can be stabilized);
# - specifications: robust margins |S[i,i]| <= 2 (6 dB) from 0.001 to 100 rad/s;
#   disturbance rejection |S[i,i]| <= |2 s/(s + w_i)| below w_i (w_1 = 0.01 rad/s: P[1,1] has
#   zeros at +0.0553 and +0.658 rad/s, which limit the altitude loop; w_2 = w_3 = 0.2 rad/s);
#   interaction |T[i,j]| <= 0.5 (i != j) from 0.001 to 100 rad/s;
# - objective: the sum of the loops' gains |k| (the high-frequency gain coefficient k/s).
parameters:
  e1: {min: 0.8, max: 1.2}
  e2: {min: 0.8, max: 1.2}
  e3: {min: 0.8, max: 1.2}
blocks:
  W1: 2*s/(s + 0.01)
  W2: 2*s/(s + 0.2)
plant:
  A: [[0, 0, 1.132, 0, -1],
      [0, -0.0538, -0.1712, 0, 0.0705],
      [0, 0, 0, 1, 0],
      [0, 0.0485, 0, -0.8556, -1.013],
      [0, -0.2909, 0, 1.0532, -0.6859]]
  B: [[0, 0, 0],
      [-0.12*e1, 1*e2, 0],
      [0, 0, 0],
      [4.419*e1, 0, -1.665*e3],
      [1.575*e1, 0, -0.0732*e3]]
  C: [[1, 0, 0, 0, 0],
      [0, 1, 0, 0, 0],
      [0, 0, 1, 0, 0]]
controller:
  diagonal:
    - {name: G1, structure: gain_zero_pole, zeros: 1, poles: 1, log: true,
       k: {min: -10, max: 0}, zero: {min: 0.001, max: 10}, pole: {min: 0.01, max: 100}}
    - {name: G2, structure: gain_zero_pole, zeros: 1, poles: 1, integrator: true, log: true,
       k: {min: 0, max: 10}, zero: {min: 0.001, max: 10}, pole: {min: 0.01, max: 100}}
    - {name: G3, structure: gain_zero_pole, zeros: 1, poles: 1, integrator: true, log: true,
       k: {min: -100, max: 0}, zero: {min: 0.001, max: 10}, pole: {min: 0.01, max: 100}}
specs:
  - {name: margin1, kind: upper, expr: "S[1,1]", bound: 2, omega: {min: 0.001, max: 100}}
  - {name: margin2, kind: upper, expr: "S[2,2]", bound: 2, omega: {min: 0.001, max: 100}}
  - {name: margin3, kind: upper, expr: "S[3,3]", bound: 2, omega: {min: 0.001, max: 100}}
  - {name: rejection1, kind: upper, expr: "S[1,1]", bound: W1, omega: {min: 0.001, max: 0.01}}
  - {name: rejection2, kind: upper, expr: "S[2,2]", bound: W2, omega: {min: 0.001, max: 0.2}}
  - {name: rejection3, kind: upper, expr: "S[3,3]", bound: W2, omega: {min: 0.001, max: 0.2}}
  - {name: t12, kind: upper, expr: "T[1,2]", bound: 0.5, omega: {min: 0.001, max: 100}}
  - {name: t13, kind: upper, expr: "T[1,3]", bound: 0.5, omega: {min: 0.001, max: 100}}
  - {name: t21, kind: upper, expr: "T[2,1]", bound: 0.5, omega: {min: 0.001, max: 100}}
  - {name: t23, kind: upper, expr: "T[2,3]", bound: 0.5, omega: {min: 0.001, max: 100}}
  - {name: t31, kind: upper, expr: "T[3,1]", bound: 0.5, omega: {min: 0.001, max: 100}}
  - {name: t32, kind: upper, expr: "T[3,2]", bound: 0.5, omega: {min: 0.001, max: 100}}
objective: -G1_k + G2_k - G3_k
