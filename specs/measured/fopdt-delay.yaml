# Measured-data version of specs/literature/fopdt-delay.yaml (data: bench/make_measured.py);
# the comments below describe the literature problem.
#
# First-order plant with delay, Purohit et al. 4.3, with the exact delay exp(-td*s) in place of
# QFTbx's first-order Pade (fopdt.yaml is the Pade version, as QFTbx poses it).
#
# Source (what was read): QFTbx (Martínez-Forte), github.com/Isaac-Martinez-Forte/QFTbx,
#   examples/fopdt.qft
#   examples/fopdt-extended.qft
#   (inputs: plant, parameter ranges, specifications with their frequency ranges, omega values =
#   design frequencies, controller structure and search box; results: the MC2 controller and its
#   check), and examples/README.md (tables "The problems", "The extended versions", the problem's page).
# Publication(s):
#   J. Purohit, A. Goldsztejn, C. Jermann, L. Granvilliers, F. Goualard, P. S. V. Nataraj, Int. J. Robust Nonlinear Control 2016, doi 10.1002/rnc.3695, experiment 4.3 (p. 15-16): PID Kp = 1.88, Td = 0.05, Ti = 0.72
#
# As the QFTbx file poses it:
#   P = k (1 - td s/2)/((s+a)(1 + td s/2)), k in [1,3], a in [1,2], td in [0.08,0.12] (nominal 2, 1.5, 0.1);
#   stability 1.2 on [0.1, 50]; tracking T_L = 9/(s^3+7s^2+15s+9), T_U = 4/(s^2+3.3s+4) on [0.1, 50];
#   omega = 0.1 0.2 0.5 1 2 5 8 10 50; kc (s+z1)(s+z2)/(s+p1) (improper), kc in [0.01, 1e8].
# QFTbx's result (all decimals the file gives are in reference_designs):
#   fopdt.qft: kc = 0.0639392, z = 2.08517, 31.6244, p1 = 0.01 (box floor); 729 plants stable; README: margin
#   exceeded by 0.0008 dB at 4.90 rad/s. fopdt-extended.qft: kc = 0.0647000, z = 31.2597, 2.08517, p1 = 0.01.
# "Gain" in QFTbx is kc of kc*prod(s+z_i)/prod(s+p_j) (QFTbx controller type 1, zero-pole-gain): the
# objective here (hf_gain of the root-form gain_zero_pole block = C_k).
#
# Documented choices (not in the source):
#  - each spec's design_frequencies are the file's omega values inside that spec's frequency range
#    (QFTbx asks every specification at those of its omega values inside the specification's range).
#  - sweep: 9 levels of each parameter (729 family members; the templates step td evenly), so a 9^3
#    grid.
#  - QFTbx's tracking specification is the spread 20log|T_U/T_L| of |L/(1+L)| over the sweep (its
#    check's bound-db for tracking is exactly that), so it is posed as tracking_spread; no prefilter.
#  - the published PID is in fopdt-published.yaml.
#  - the delay is exact here: the checker evaluates exp(-td*s) at every frequency and decides
#    closed-loop stability by the Nyquist criterion on L; QFTbx's controllers are kept as
#    reference designs qftbx_pade and qftbx_pade_extended: they were designed for the Pade
#    plant, so they are no certificate for this problem.
name: qftbx-fopdt-delay-measured
description: >
  The FOPDT plant k exp(-td s)/(s + a) given as measured responses of the 729 grid plants
  (0.1 to 1000 rad/s, the delay inside the data).
source: >
  J. Purohit, A. Goldsztejn, C. Jermann, L. Granvilliers, F. Goualard, P. S. V. Nataraj, Int.
  J. Robust Nonlinear Control 2016, doi 10.1002/rnc.3695, exp. 4.3; numbers read from QFTbx
  (Martínez-Forte), github.com/Isaac-Martinez-Forte/QFTbx, examples/fopdt.qft and README.md.

controller:
  - name: C
    structure: gain_zero_pole
    form: root
    zeros: 2
    poles: 1
    log: true
    k: {min: 0.01, max: 100000000.0, log: true}
    zero: {min: 0.01, max: 1000}
    pole: {min: 0.01, max: 1000}

blocks:
  P: {frd: data/fopdt-delay.csv}   # k exp(-td s)/(s + a), 9 x 9 x 9 grid (bench/make_measured.py)
  L: C*P
  TL: 9/(s**3 + 7*s**2 + 15*s + 9)
  TU: 4/(s**2 + 3.3*s + 4)

loop: {L: L, P: P, C: C}

specs:
  - name: stability
    kind: robust_stability
    bound: 1.2
    omega: {min: 0.1, max: 50}
    design_frequencies: [0.1, 0.2, 0.5, 1, 2, 5, 8, 10, 50]
  - name: tracking
    kind: tracking_spread
    upper: TU
    lower: TL
    omega: {min: 0.1, max: 50}
    design_frequencies: [0.1, 0.2, 0.5, 1, 2, 5, 8, 10, 50]

objective: {hf_gain: C}     # = C_k, QFTbx's gain kc

reference_designs:        # QFTbx's controllers for the Pade plant (fopdt.yaml), judged here on the exact delay
  qftbx_pade: {C_k: 0.06393924765496914, C_z1: 2.085174560546875, C_z2: 31.624351671617823, C_p1: 0.01}
  qftbx_pade_extended: {C_k: 0.06470003492795073, C_z1: 31.259687500000002, C_z2: 2.085174560546875, C_p1: 0.01}
