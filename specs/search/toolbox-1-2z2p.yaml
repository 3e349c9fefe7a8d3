# toolbox-1-2z2p: a problem of the global search's own battery (docs/global_search.md), not from the literature.
# specs/literature/toolbox-1.yaml (its plant, family, specs and box) with a gain_zero_pole controller of
# 2 zeros and 2 poles (5 tunables) instead of 1 zero(s) and 1 pole(s).
# Its best design known is measured, not published: docs/global_search.md says how.
# lower_order_optimum: the reference-free dense optimum of toolbox-1 (objective 1645.93) with C_z2 = 10, C_p2 = 10:
#   a cancelling zero-pole pair, the same loop.
name: search-toolbox-1-2z2p
description: 'toolbox-1 (specs/literature/toolbox-1.yaml) with a controller of 2 zeros and 2 poles instead
  of 1 zero(s) and 1 pole(s): 5 tunables.'
parameters:
  k:
    min: 1
    nominal: 1
    max: 10
  a:
    min: 1
    nominal: 1
    max: 5
    unit: rad/s
  b:
    min: 20
    nominal: 20
    max: 30
    unit: rad/s
sampling:
  grid:
    k: 9
    a: 9
    b: 9
  include_nominal: false
controller:
- name: C
  structure: gain_zero_pole
  form: root
  zeros: 2
  poles: 2
  log: true
  k:
    min: 1
    max: 1000000.0
  zero:
    min: 0.01
    max: 1000
  pole:
    min: 0.01
    max: 1000
blocks:
  P: k/((s + a)*(s + b))
  L: C*P
  W2: 0.02*(s**3 + 64*s**2 + 748*s + 2400)/((s**2 + 14.4*s + 169)*(s/1.0e6 + 1))
loop:
  L: L
  P: P
  C: C
specs:
- name: stability
  kind: robust_stability
  bound: 1.2
  omega:
    min: 0.1
    max: 100
  design_frequencies:
  - 0.1
  - 5
  - 10
  - 100
- name: output_disturbance
  kind: sensitivity
  bound: W2
  omega:
    min: 0.1
    max: 10
  design_frequencies:
  - 0.1
  - 5
  - 10
- name: input_disturbance
  kind: input_disturbance
  bound: 0.01
  omega:
    min: 0.1
    max: 50
  design_frequencies:
  - 0.1
  - 5
  - 10
objective:
  hf_gain: C
reference_designs:
  lower_order_optimum:
    C_k: 1645.9316590636893
    C_z1: 38.723234901496056
    C_p1: 168.56941150672841
    C_z2: 10.0
    C_p2: 10.0
