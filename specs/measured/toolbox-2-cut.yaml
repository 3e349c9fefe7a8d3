# Measured-data version of specs/literature/toolbox-2.yaml (data: bench/make_measured.py);
# the comments below describe the literature problem.
#
# QFT Toolbox manual, example 2 (DC motor), as QFTbx poses it.
#
# Source (what was read): QFTbx (Martínez-Forte), github.com/Isaac-Martinez-Forte/QFTbx,
#   examples/toolbox-2.qft
#   examples/toolbox-2-extended.qft
#   (inputs: plant, parameter ranges, specifications with their frequency ranges, omega values =
#   design frequencies, controller structure and search box; results: the MC2 controller and its
#   check), and examples/README.md (tables "The problems", "The extended versions", the problem's page).
# Publication(s):
#   C. Borghesani, Y. Chait, O. Yaniv, "Quantitative Feedback Theory Toolbox for use with MATLAB" (The MathWorks 1995) / "QFT Frequency Domain Control Design Toolbox" (Terasoft 2003), example 2 (the corridor as in the toolbox code: 0.6584 and 82; the manual's text misprints 0.6854 and "828")
#
# As the QFTbx file poses it:
#   P = k a/(s(s+a)), k, a in [1, 10] (nominal 1, 1); stability |L/(1+L)| <= 1.2 on [0.1, 100];
#   tracking between T_L = 120/(s^3+17s^2+82s+120) and T_U = 0.6584 (s+30)/(s^2+4s+19.752) on [0.1, 100];
#   omega = 0.1 0.5 1 2 15 100 rad/s; controller kc (s+z1)/(s+p1), kc in [1, 1e6], z1, p1 in [0.01, 1000].
# QFTbx's result (all decimals the file gives are in reference_designs):
#   toolbox-2.qft: kc = 568.394, z1 = 1.963, p1 = 140.59; 625 plants, none unstable, worst excess -1e-12 dB
#   (tracking at 15 rad/s binding); README: margin exceeded by 2.9 dB at 217 rad/s above the last design ω.
#   toolbox-2-extended.qft: kc = 1297.91, z1 = 3.763, p1 = 329.87 (added 2.917 3.516 5.433 217.3 267.3).
# "Gain" in QFTbx is kc of kc*prod(s+z_i)/prod(s+p_j) (QFTbx controller type 1, zero-pole-gain): the
# objective here (hf_gain of the root-form gain_zero_pole block = C_k).
#
# Documented choices (not in the source):
#  - each spec's design_frequencies are the file's omega values inside that spec's frequency range
#    (QFTbx asks every specification at those of its omega values inside the specification's range).
#  - sweep: QFTbx's templates step k and a by 9/24 (25 evenly spaced levels each; family-members =
#    625 in the file's check), reproduced by grid {k: 25, a: 25}; the checker adds its random members
#    and worst-case search on top (so its design-frequency margin can be slightly below QFTbx's,
#    which holds on the 625 sweep plants only).
#  - QFTbx's tracking specification is the spread 20log|T_U/T_L| of |L/(1+L)| over the sweep (its
#    check's bound-db for tracking is exactly that), so it is posed as tracking_spread; no prefilter.
#  - no published controller of this structure with numbers in the source (the manual's is by hand;
#    Chen, Ballance and Li 1998 and Cervera and Banos 2008 are other structures), so no 'published'
#    design.
name: qftbx-toolbox-2-measured-to-100
description: >
  toolbox-2.yaml of this folder with the data ending at 100 rad/s, where |L| is still above 1:
  the data cannot decide closed-loop stability.
source: >
  C. Borghesani, Y. Chait, O. Yaniv, "Quantitative Feedback Theory Toolbox for use with
  MATLAB" (The MathWorks 1995) / "QFT Frequency Domain Control Design Toolbox" (Terasoft
  2003), example 2; numbers read from QFTbx (Martínez-Forte), github.com/Isaac-Martinez-
  Forte/QFTbx, examples/toolbox-2.qft and README.md.

controller:
  - name: C
    structure: gain_zero_pole
    form: root
    zeros: 1
    poles: 1
    log: true
    k: {min: 1, max: 1000000.0, log: true}
    zero: {min: 0.01, max: 1000}
    pole: {min: 0.01, max: 1000}

blocks:
  Pm: {frd: data/toolbox-2-cut.csv}   # k a/(s + a), 0.1 to 100 rad/s only (bench/make_measured.py)
  P: Pm/s
  L: C*P
  TL: 120/(s**3 + 17*s**2 + 82*s + 120)
  TU: 0.6584*(s + 30)/(s**2 + 4*s + 19.752)

loop: {L: L, P: P, C: C}

specs:
  - name: stability
    kind: robust_stability
    bound: 1.2
    omega: {min: 0.1, max: 100}
    design_frequencies: [0.1, 0.5, 1, 2, 15, 100]
  - name: tracking
    kind: tracking_spread
    upper: TU
    lower: TL
    omega: {min: 0.1, max: 100}
    design_frequencies: [0.1, 0.5, 1, 2, 15, 100]

objective: {hf_gain: C}     # = C_k, QFTbx's gain kc

reference_designs:
  qftbx: {C_k: 568.3937738254742, C_z1: 1.96310546875, C_p1: 140.59435548758844}
  qftbx_extended: {C_k: 1297.911406641475, C_z1: 3.763431300585179, C_p1: 329.8719570829659}
