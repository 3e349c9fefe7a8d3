# acc90-toolbox-2z3p: a problem of the global search's own battery (docs/global_search.md), not from the literature.
# specs/literature/acc90-toolbox.yaml (its plant, family, specs and box) with a gain_zero_pole controller of
# 2 zeros and 3 poles (6 tunables) instead of 1 zero(s) and 2 pole(s).
# Its best design known is measured, not published: docs/global_search.md says how.
# lower_order_optimum: the reference-free dense optimum of acc90-toolbox (objective 0.0675476) with C_z2 = 1, C_p3 = 1:
#   a cancelling zero-pole pair, the same loop.
name: search-acc90-toolbox-2z3p
description: 'acc90-toolbox (specs/literature/acc90-toolbox.yaml) with a controller of 2 zeros and 3 poles
  instead of 1 zero(s) and 2 pole(s): 6 tunables.'
parameters:
  ev:
    min: 0.5
    nominal: 0.5
    max: 2
sampling:
  grid:
    ev: 602
  include_nominal: false
controller:
- name: C
  structure: gain_zero_pole
  form: root
  zeros: 2
  poles: 3
  log: true
  k:
    min: 0.0001
    max: 10
    log: true
  zero:
    min: 0.01
    max: 10
  pole:
    min: 0.01
    max: 10
blocks:
  P: ev/(s**2*(s**2 + 2*ev))
  L: C*P
loop:
  L: L
  P: P
  C: C
specs:
- name: stability
  kind: robust_stability
  bound: 2.25
  omega:
    min: 0.0001
    max: 1000000.0
  design_frequencies:
  - 0.01
  - 0.05
  - 0.1
  - 0.9
  - 0.99
  - 1.01
  - 1.5
  - 2.01
  - 20
- name: sensitivity
  kind: sensitivity
  bound: 0.2
  omega:
    min: 0.01
    max: 0.05
  design_frequencies:
  - 0.01
  - 0.05
objective:
  hf_gain: C
reference_designs:
  lower_order_optimum:
    C_k: 0.06754759995276838
    C_z1: 0.06361857040858304
    C_p1: 0.4280337520504237
    C_p2: 0.4280337531475269
    C_z2: 1.0
    C_p3: 1.0
check:
  random_members: 200
