# The paper's problem designed from measured frequency responses alone: the PI controller with
# high-pass filtered load-pressure feedback of specs/paper.yaml, its specs (11), (12), (14),
# with the servo given by the simulated measurements of specs/data/paper_frd/ instead of the
# linear model (5)-(10) and Table I.
#
# The data: `qftopt measure specs/paper.yaml --out specs/data/paper_frd` (docs/measurement.md):
# stepped sines on the nonlinear model of eqs. (1)-(2) under a weak position loop, 7 measured
# servos (piston at -0.1, 0, +0.1 m from the centre x payload mass 1.81, 2.01 kg, and the
# nominal one; b and tau_v nominal; valve centred, unloaded), 49 frequencies 0.1-1000 rad/s,
# 12 per decade, sensor noise 1 um on x_p and 100 Pa on P_L. Four channels, from the valve
# voltage u and from a force d on the load to the position x_p and the load pressure P_L:
#   Px = x_p/u, Pp = P_L/u, Pdx = x_p/d, Pdp = P_L/d.
# The loop of the paper closes around them: u = Gc (r - x_p) - H P_L, so
#   T  = Gc Px / (1 + Gc Px + H Pp)                               (LO = Gc Px, LI = H Pp)
#   TD = (Pdx (1 + H Pp) - Px H Pdp) / (1 + Gc Px + H Pp),
# which with the linear model's channels is the paper's Gd/(1 + LO + LI) (tests/test_measure.py).
name: pneumatic-servo-from-measurements
description: >
  The paper's PI + high-pass pressure feedback designed from simulated frequency-response
  measurements of the nonlinear servo (7 operating points and loads, four channels).
source: >
  QFT Design of a PI Controller with Dynamic Pressure Feedback for Positioning a Pneumatic
  Actuator, specs (11), (12), (14) and the hand designs of Section III; plant data simulated
  with qftopt measure on the model of eqs. (1)-(2).

tunables:
  Kp: {min: 0, max: 100, unit: V/m, initial: 20}
  Ki: {min: 0, max: 500, unit: V/(m s), initial: 26}
  K_PL: {min: 0, max: 5.0e-5, unit: V/Pa, initial: 0.5e-5, scale: 1.0e-5}
  tau_HP: {min: 0.005, max: 1, unit: s, initial: 1/15, scale: 0.1}

blocks:
  Px: {frd: data/paper_frd/Px.csv, origin_poles: 1}   # u -> x_p, m/V; the servo integrates (G1 ~ 1/s)
  Pp: {frd: data/paper_frd/Pp.csv}        # u -> P_L, Pa/V
  Pdx: {frd: data/paper_frd/Pdx.csv}      # d -> x_p, m/N
  Pdp: {frd: data/paper_frd/Pdp.csv}      # d -> P_L, Pa/N
  Gc: (Kp*s + Ki)/s                       # PI
  H: K_PL*tau_HP*s/(tau_HP*s + 1)         # (8)
  LO: Gc*Px
  LI: H*Pp
  T: LO/(1 + LO + LI)
  TD: (Pdx*(1 + LI) - Px*H*Pdp)/(1 + LO + LI)
  TL: 22500/((s + 5.7)*(s + 10)**2*(s + 39.3))                                  # (13)
  TU: 11.8*(s + 2)*(s + 20)/((s + 2.1)*(s + 15)**2)                             # (13)
  MD: 0.91*s/((s + 5)*(s**2 + 31.5*s + 2025))                                   # (14)

loop: {L: LO + LI}

views:                      # the Nichols bounds and closed-loop families, at measured frequencies
  controller: Gc
  plant: Px
  inner_loop: LI
  disturbance: TD
  design_frequencies: [0.562, 1, 2.15, 4.64, 10, 21.5, 31.6, 46.4, 100]

specs:
  - name: robust_stability
    label: "(11)"
    kind: upper
    expr: T
    bound: 1.24
    omega: {min: 0.1, max: 1000, points_per_decade: 12}
  - name: disturbance
    label: "(14)"
    kind: upper
    expr: TD
    bound: MD
    omega: {min: 0.1, max: 1000, points_per_decade: 12}
  - name: tracking_spread
    label: "(12)"
    kind: spread
    expr: T
    upper: TU
    lower: TL
    omega: {min: 1, max: 100, points_per_decade: 12}

objective: Kp

reference_designs:
  hand: {Kp: 20, Ki: 26, K_PL: 0.5e-5, tau_HP: 1/15}
  hand_iteration1: {Kp: 17.3, Ki: 25.95, K_PL: 1.1e-5, tau_HP: 1/15}
  pi_only: {Kp: 15.3, Ki: 26.01, K_PL: 0, tau_HP: 1/15}

check:
  points_per_decade: 200   # every measured frequency
  tolerance_db: 0.01
