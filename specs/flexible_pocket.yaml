# A flexible structure with two lightly damped modes whose uncertain natural frequencies
# w1, w2 may coincide. Where they coalesce near 1.07 rad/s the first mode loses its damping
# (a rational model of modal coupling: zeta1 = zeta0 - kappa/(1 + u^2 + v^2) with
# u = (w1 - w2)/0.003 and v = (w1 + w2 - 2.14)/0.006), and the closed loop under a small
# proportional gain is unstable exactly where zeta1 < 0: the ellipse u^2 + v^2 < 1 in the
# (w1, w2) plane, pi*0.003*0.006/2 / 0.16 = 1.8e-4 of the parameter box, away from every
# vertex and from the nominal member (w1 = w2 = 1). Sampled members rarely
# fall inside it; the certifier's zero exclusion finds it (docs/certification.md).
name: flexible-pocket
description: Two coalescing lightly damped modes; closed loop unstable only in a small pocket.
source: constructed for the certifier's tests (the pocket's shape is known in closed form)

parameters:
  w1: {min: 0.8, max: 1.2, unit: rad/s}
  w2: {min: 0.8, max: 1.2, unit: rad/s}
  zeta0: 0.02
  kappa: 0.04
  zeta2: 0.02
  u: {expr: (w1 - w2)/0.003}
  v: {expr: (w1 + w2 - 2.14)/0.006}
  zeta1: {expr: zeta0 - kappa/(1 + u**2 + v**2)}

tunables:
  K: {min: 0, max: 1, unit: "1"}

blocks:
  P: 1/(s**2 + 2*zeta1*w1*s + w1**2) + 0.5/(s**2 + 2*zeta2*w2*s + w2**2)
  C: K
  L: C*P
  T: L/(1 + L)

loop: {L: L}

specs:
  - {name: peak, kind: upper, expr: T, bound: 10, omega: {min: 0.1, max: 10, points_per_decade: 10}}

objective: K

reference_designs:
  small_gain: {K: 0.01}

certify: {max_seconds: 120, executor: serial}
