# The seed paper's pneumatic servo at the slowest sampling rate at which its specs (11), (12), (14)
# are still met: 24.4 Hz. The PI Gc and the high-pass pressure feedback H run as Tustin difference
# equations every 0.041 s, a zero-order hold drives the valve, and the position x_p and the load
# pressure P_L are sampled; each member's plant paths are replaced by their exact zero-order-hold
# equivalents (docs/digital.md).
# The rate was found by `python bench/digital_rate.py --met 0.0375 --not-met 0.05` (bisection on
# log T, each T solved as this spec is posed): verified at T = 0.0410275 s, no verified design at
# T = 0.0417718 s (docs/digital.md); 0.041 s is the round value on the met side.
# At 0.041 s the Nyquist frequency is π/T = 76.62 rad/s: every spec range, posed up to 1000 rad/s
# ((11), (14)) and 100 rad/s ((12)), is checked up to 76.5 rad/s (a sampled loop repeats itself
# above π/T).
# The continuous problem is specs/paper.yaml (model (5)-(10), specs (11)-(14), Table I as read in
# docs/paper.md); everything below but the sampling keys and the ranges is copied from it.
name: paper-servo-slowest
description: >
  The paper's PI with pressure feedback at 24.4 Hz, the slowest rate at which its specs are met.
source: >
  QFT Design of a PI Controller with Dynamic Pressure Feedback for Positioning a Pneumatic
  Actuator, eqs. (5)-(14) and Table I; hand designs from Section III (continuous designs, here run
  through the Tustin map at the stated rate).

sampling_time: 0.041   # s (24.4 Hz)
discretization: tustin  # the hand-written PI Gc and high-pass H (blocks of tunables and s)

parameters:
  A: {value: 10.6e-4, unit: m^2}          # piston annulus area
  kv: {value: 0.25e-3, unit: m/V}         # valve spool position gain
  R: {value: 287, unit: J/(kg K)}
  Tair: {value: 300, unit: K}            # temperature of the air source
  gamma: 1.4
  alpha: 0.9                              # pressure-volume work correction factor
  M: {min: 1.81, nominal: 1.91, max: 2.01, unit: kg}
  b: {min: 60, nominal: 70, max: 80, unit: N s/m}
  tau_v: {min: 3.4e-3, nominal: 4.2e-3, max: 5.0e-3, unit: s}
  V1o: {min: 1.32e-4, nominal: 2.64e-4, max: 3.96e-4, unit: m^3}
  V2o: {expr: 5.28e-4 - V1o, unit: m^3}   # the piston splits one cylinder

# Valve operating points: P1o, P2o (Pa), Cf (kg/(s m)) and Cp (kg/(Pa s)) move together.
scenarios:
  centred:                                # x_vo = 0
    P1o: 3.7e+5
    P2o: 3.7e+5
    Cf1: 13.6
    Cf2: 13.6
    Cp1: 0
    Cp2: 0
  offset:                                 # x_vo = 0.125 mm
    P1o: 4.5e+5
    P2o: 2.3e+5
    Cf1: 8.0
    Cf2: 8.0
    Cp1: 118.6e-10
    Cp2: 51.8e-10
nominal_scenario: centred

sampling:
  vertices: true          # 2^4 vertices x 2 scenarios, plus the nominal member = 33 members

tunables:
  Kp: {min: 0, max: 100, unit: V/m, initial: 20}
  Ki: {min: 0, max: 500, unit: V/(m s), initial: 26}
  K_PL: {min: 0, max: 5.0e-5, unit: V/Pa, initial: 0.5e-5, scale: 1.0e-5}
  tau_HP: {min: 0.005, max: 1, unit: s, initial: 1/15, scale: 0.1}

blocks:
  Z1: gamma*R*Tair*Cp1 + V1o*s
  Z2: gamma*R*Tair*Cp2 + V2o*s
  G1: gamma*R*Tair*kv*A*(Cf1*Z2 + Cf2*Z1) / ((tau_v*s + 1)*Z1*Z2)                 # (5)
  D: s*(M*s + b)*Z1*Z2 + alpha*gamma*A**2*s*(gamma*R*Tair*(P1o*Cp2 + P2o*Cp1) + (P1o*V2o + P2o*V1o)*s)  # (7)
  G2: Z1*Z2 / D                                                                 # (6)
  Gc: (Kp*s + Ki)/s                                                             # PI
  H: K_PL*tau_HP*s/(tau_HP*s + 1)                                               # (8)
  Hhat: H*(M*s**2 + b*s)/A                                                      # (9)
  Gd: G2*(G1*H/A + 1)                                                           # (10)
  LO: Gc*G1*G2
  LI: G1*G2*Hhat
  T: LO/(1 + LO + LI)
  TD: Gd/(1 + LO + LI)
  TL: 22500/((s + 5.7)*(s + 10)**2*(s + 39.3))                                  # (13)
  TU: 11.8*(s + 2)*(s + 20)/((s + 2.1)*(s + 15)**2)                             # (13)
  MD: 0.91*s/((s + 5)*(s**2 + 31.5*s + 2025))                                   # (14)

# The loop broken at the valve input (both loops pass through it): L = (Gc + Hhat) G1 G2. The
# checker reports its gain and phase margins per member (worst).
loop: {L: LO + LI}

# QFT views (Nichols bounds, prefilter, steps): the outer loop Gc drives G1*G2 with the pressure
# loop LI closed first (the paper's Sec. III-B); the paper's prefilter (16) is compared, held fixed.
views:
  controller: Gc
  plant: G1*G2
  inner_loop: LI
  disturbance: TD
  design_frequencies: [0.5, 1, 2, 5, 10, 20, 35, 45, 100]   # Figs. 3, 5, 6 name B(35) and B(45)
  reference_prefilter:                  # F(s) = 8.6(s+5.8)/((s+2.5)(s+20)), eq. (16); F(0) = 0.9976
    {k: 8.6, zeros: [5.8], poles: [2.5, 20], label: "the paper's F (16)"}
  output_name: position x_p
  output_unit: m
  disturbance_unit: N                   # TD: piston position per load force
  settling_time: 0.8                    # (14) read as |x| < 2 % of its peak for t > 0.8 s
  step_plot_duration: 3                 # s, the time axis of the step figures

specs:
  - name: robust_stability
    label: "(11)"
    kind: upper
    expr: T
    bound: 1.24
    omega: {min: 0.1, max: 76.5, points_per_decade: 12}
  - name: disturbance
    label: "(14)"
    kind: upper
    expr: TD
    bound: MD
    omega: {min: 0.1, max: 76.5, points_per_decade: 12}
  - name: tracking_spread
    label: "(12)"
    kind: spread
    expr: T
    upper: TU
    lower: TL
    omega: {min: 1, max: 76.5, points_per_decade: 12}

objective: Kp

reference_designs:
  hand: {Kp: 20, Ki: 26, K_PL: 0.5e-5, tau_HP: 1/15}
  hand_iteration1: {Kp: 17.3, Ki: 25.95, K_PL: 1.1e-5, tau_HP: 1/15}
  pi_only: {Kp: 15.3, Ki: 26.01, K_PL: 0, tau_HP: 1/15}

check:
  points_per_decade: 200
  random_members: 2000
  seed: 0
  tolerance_db: 0.01
