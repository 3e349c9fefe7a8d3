# dcm-ka-w5-2z2p: a problem of the global search's own battery (docs/global_search.md), not from the literature.
# specs/literature/dcm-ka-w5.yaml (its plant, family, specs and box) with a gain_zero_pole controller of
# 2 zeros and 2 poles (5 tunables) instead of 1 zero(s) and 1 pole(s).
# Its best design known is measured, not published: docs/global_search.md says how.
name: search-dcm-ka-w5-2z2p
description: 'dcm-ka-w5 (specs/literature/dcm-ka-w5.yaml) with a controller of 2 zeros and 2 poles instead
  of 1 zero(s) and 1 pole(s): 5 tunables.'
parameters:
  k:
    min: 1
    nominal: 1
    max: 10
  a:
    min: 1
    nominal: 1
    max: 10
    unit: rad/s
sampling:
  grid:
    k: 25
    a: 25
  include_nominal: false
controller:
- name: C
  structure: gain_zero_pole
  form: root
  zeros: 2
  poles: 2
  log: true
  k:
    min: 0.01
    max: 100000000.0
    log: true
  zero:
    min: 0.01
    max: 1000
  pole:
    min: 0.01
    max: 1000
blocks:
  P: k*a/(s*(s + a))
  L: C*P
  TL: 120/(s**3 + 17*s**2 + 82*s + 120)
  TU: 0.6584*(s + 30)/(s**2 + 4*s + 19.752)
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
  - 0.5
  - 1
  - 15
  - 100
- name: tracking
  kind: tracking_spread
  upper: TU
  lower: TL
  omega:
    min: 0.1
    max: 100
  design_frequencies:
  - 0.1
  - 0.5
  - 1
  - 15
  - 100
objective:
  hf_gain: C
reference_designs: {}
