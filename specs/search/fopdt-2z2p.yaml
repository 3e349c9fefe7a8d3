# fopdt-2z2p: a problem of the global search's own battery (docs/global_search.md), not from the literature.
# specs/literature/fopdt.yaml (its plant, family, specs and box) with a gain_zero_pole controller of
# 2 zeros and 2 poles (5 tunables) instead of 2 zero(s) and 1 pole(s).
# Its best design known is measured, not published: docs/global_search.md says how.
# lower_order_optimum: the reference-free dense optimum of fopdt (gain 0.0658906) with a second
#   pole at 1000 rad/s, the box's top, and the gain times 1000 (the same loop below that pole;
#   it is judged, not assumed).
name: search-fopdt-2z2p
description: 'fopdt (specs/literature/fopdt.yaml) with a controller of 2 zeros and 2 poles instead of
  2 zero(s) and 1 pole(s): 5 tunables.'
parameters:
  k:
    min: 1
    nominal: 2
    max: 3
  a:
    min: 1
    nominal: 1.5
    max: 2
    unit: rad/s
  td:
    min: 0.08
    nominal: 0.1
    max: 0.12
    unit: s
sampling:
  grid:
    k: 9
    a: 9
    td: 9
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
  P: k*(1 - td*s/2)/((s + a)*(1 + td*s/2))
  L: C*P
  TL: 9/(s**3 + 7*s**2 + 15*s + 9)
  TU: 4/(s**2 + 3.3*s + 4)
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
    max: 50
  design_frequencies:
  - 0.1
  - 0.2
  - 0.5
  - 1
  - 2
  - 5
  - 8
  - 10
  - 50
- name: tracking
  kind: tracking_spread
  upper: TU
  lower: TL
  omega:
    min: 0.1
    max: 50
  design_frequencies:
  - 0.1
  - 0.2
  - 0.5
  - 1
  - 2
  - 5
  - 8
  - 10
  - 50
objective:
  hf_gain: C
reference_designs:
  lower_order_optimum:
    C_k: 65.8906369977552
    C_z1: 2.011828428662849
    C_z2: 32.14104676668543
    C_p1: 0.010000036561552081
    C_p2: 1000.0
