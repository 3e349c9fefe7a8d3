# Tharewal's unstable plant (unstable.yaml) with a transport delay added: a delayed loop with an
# open-loop right-half-plane pole. Not a published problem: the delay range is chosen here
# (2 to 5 ms, about 15 deg of phase at the fastest member's crossover near 50 rad/s).
#
# Tharewal 3.6 unstable plant, stability alone, as QFTbx poses it.
#
# Source (what was read): QFTbx (Martínez-Forte), github.com/Isaac-Martinez-Forte/QFTbx,
#   examples/unstable.qft
#   examples/unstable-extended.qft
#   (inputs: plant, parameter ranges, specifications with their frequency ranges, omega values =
#   design frequencies, controller structure and search box; results: the MC2 controller and its
#   check), and examples/README.md (tables "The problems", "The extended versions", the problem's page).
# Publication(s):
#   S. Tharewal, PhD thesis, IIT Bombay 2005 (QFT controller synthesis by interval methods), example 3.6 (p. 47-48): static gain 5.18, searched in (0, 1e8]; Chen and Ballance's hand design 6.582
#
# As the QFTbx file poses it:
#   P = k (s+a)/(s (s-2.5)), k in [1, 10], a in [0.1, 1] (nominal 1, 1): an integrator and a RHP pole;
#   stability 2.1 on [0.1, 50] and nothing else; omega = 0.1 1 2 6 50; a static gain kc in [0.01, 1e8].
# QFTbx's result (all decimals the file gives are in reference_designs):
#   unstable.qft: kc = 5.20471 (binding at 2 rad/s); 625 plants stable; README: exceeded by 0.05 dB at 2.14 rad/s.
#   unstable-extended.qft: kc = 5.23401 (added 2.138 rad/s).
# "Gain" in QFTbx is kc of kc*prod(s+z_i)/prod(s+p_j) (QFTbx controller type 1, zero-pole-gain): the
# objective here (hf_gain of the root-form gain_zero_pole block = C_k).
#
# Documented choices (not in the source):
#  - each spec's design_frequencies are the file's omega values inside that spec's frequency range
#    (QFTbx asks every specification at those of its omega values inside the specification's range).
#  - sweep: the templates step a by 0.9/24 and k by 9/24 (625 family members), so 25 x 25.
#  - make_problems.py (an early generator in examples/generate/) writes the denominator s^2-2.5; the
#    .qft file and README have s(s-2.5), used here.
#  - 'published' = Tharewal's 5.18; 'chen_ballance' = 6.582 (both static gains, this structure).
name: qftbx-unstable-delay
description: >
  Unstable plant k(s+a)exp(-td s)/(s(s-2.5)), td in [2, 5] ms, stability 2.1 alone, static gain.
source: >
  S. Tharewal, PhD thesis, IIT Bombay 2005 (QFT controller synthesis by interval methods), ex.
  3.6; numbers read from QFTbx (Martínez-Forte), github.com/Isaac-Martinez-Forte/QFTbx,
  examples/unstable.qft and README.md.

parameters:
  k: {min: 1, nominal: 1, max: 10}
  a: {min: 0.1, nominal: 1, max: 1, unit: rad/s}
  td: {min: 0.002, nominal: 0.002, max: 0.005, unit: s}

sampling:
  grid: {k: 9, a: 9, td: 3}   # 243 plants
  include_nominal: false   # the file's nominal (k = 1, a = 1) is a grid corner

controller:
  - name: C
    structure: gain_zero_pole
    form: root
    zeros: 0
    poles: 0
    k: {min: 0.01, max: 100000000.0, log: true}

blocks:
  P: k*(s + a)*exp(-td*s)/(s*(s - 2.5))
  L: C*P

loop: {L: L, P: P, C: C}

specs:
  - name: stability
    kind: robust_stability
    bound: 2.1
    omega: {min: 0.1, max: 50}
    design_frequencies: [0.1, 1, 2, 6, 50]

objective: {hf_gain: C}     # = C_k, QFTbx's gain kc

reference_designs:
  qftbx_undelayed: {C_k: 5.234012898716614}   # unstable-extended.qft's gain, for the plant without delay
