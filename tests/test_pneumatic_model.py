"""Tests of the nonlinear pneumatic servo model (qftopt.servo.model).

Reference values are derived in docs/nonlinear_model.md; each assertion says
where its number comes from.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import StateSpace, lsim

from qftopt.servo.model import (
    PneumaticParams,
    Step,
    balance_pressure,
    derivatives,
    equilibrium,
    flow_constant,
    flow_function,
    flow_gains,
    linear_closed_loop,
    linearize,
    mass_flows,
    orifice_mass_flow,
    pi_pressure_feedback_controller,
    simulate,
)

P_DEFAULT = PneumaticParams()          # Ps = 6e5 Pa absolute (project default)
P_TABLE1 = PneumaticParams.table1()    # Ps = 5e5 Pa absolute (reproduces Table I)

# Paper's hand design with pressure feedback (Sec. III-B) and prefilter (16).
HAND = dict(Kp=20.0, Ki=26.0, K_PL=0.5e-5, tau_HP=1.0 / 15.0,
            prefilter_num=[8.6, 8.6 * 5.8], prefilter_den=[1.0, 22.5, 50.0])


# ---------------------------------------------------------------------------
# parameters and orifice law
# ---------------------------------------------------------------------------

def test_from_mapping_overrides_and_unknown_key():
    p = PneumaticParams.from_mapping({"M": 2.01, "b": 60.0})
    assert p.M == 2.01 and p.b == 60.0 and p.A == 10.6e-4
    with pytest.raises(ValueError, match="bogus"):
        PneumaticParams.from_mapping({"bogus": 1.0})
    with pytest.raises(ValueError):
        PneumaticParams.from_mapping({"x_max": 0.26})  # V2 would be negative at the stop


def test_flow_constant():
    # C1 = sqrt(1.4/287 * (2/2.4)**6) = sqrt(4.8780e-3 * 0.33490) = 0.0404184 (hand calculation)
    assert flow_constant(1.4, 287.0) == pytest.approx(0.0404184, rel=1e-5)


def test_orifice_law_regimes():
    p = P_DEFAULT
    c = p.C1 * p.Kf / math.sqrt(p.T)
    a = 0.5e-3
    # choked (Pd/Pu <= 0.2): mdot = c a Pu, eq. (2) first branch
    assert orifice_mass_flow(a, 6e5, 1.0e5, p) == pytest.approx(c * a * 6e5, rel=1e-12)
    # continuity at the critical ratio and zero flow at equal pressures
    assert orifice_mass_flow(a, 5e5, 0.2 * 5e5 * (1 + 1e-12), p) == pytest.approx(c * a * 5e5, rel=1e-9)
    assert orifice_mass_flow(a, 4e5, 4e5, p) == 0.0
    # subsonic branch: r = 0.6 -> z = 0.5 -> f = sqrt(0.75), eq. (2) second branch
    assert orifice_mass_flow(a, 5e5, 3e5, p) == pytest.approx(c * a * 5e5 * math.sqrt(0.75), rel=1e-12)
    # reversed pressure difference -> reversed flow; closed orifice -> no flow; vectorized
    assert orifice_mass_flow(a, 3e5, 5e5, p) == pytest.approx(-c * a * 5e5 * math.sqrt(0.75), rel=1e-12)
    assert orifice_mass_flow(0.0, 6e5, 1e5, p) == 0.0
    out = orifice_mass_flow(np.array([0.0, a, 2 * a]), 6e5, 1e5, p)
    np.testing.assert_allclose(out, c * 6e5 * np.array([0.0, a, 2 * a]))
    # regularization band (r > r_lin = 0.999) stays within f(0.999) of the exact law
    assert float(flow_function(0.9995, p.Pcr, p.r_lin)) <= float(flow_function(0.999, p.Pcr)) + 1e-15


def test_valve_direction_and_signs():
    # x_v > 0: chamber 1 charged from supply (m1 > 0 into 1), chamber 2 vents (m2 > 0 out of 2)
    x = np.array([0.0, 0.0, 3.7e5, 3.7e5, 0.2e-3])
    m1, m2 = mass_flows(x, P_DEFAULT)
    assert m1 > 0 and m2 > 0
    d = derivatives(0, x, 0.0, 0.0, P_DEFAULT)
    assert d[2] > 0 and d[3] < 0
    # x_v < 0: the reverse
    x[4] = -0.2e-3
    m1, m2 = mass_flows(x, P_DEFAULT)
    assert m1 < 0 and m2 < 0
    # x_v = 0: all edges closed
    x[4] = 0.0
    assert mass_flows(x, P_DEFAULT) == (0.0, 0.0)
    # batched evaluation agrees with the scalar right-hand side
    X = np.array([[0.0, 0.0, 4.1e5, 2.9e5, s] for s in (-1e-3, -1e-4, 0.0, 3e-4)])
    m1v, m2v = mass_flows(X, P_DEFAULT)
    for k in range(len(X)):
        dk = derivatives(0, X[k], 0.0, 0.0, P_DEFAULT)
        gRT = P_DEFAULT.gamma * P_DEFAULT.R * P_DEFAULT.T
        assert dk[2] == pytest.approx(gRT / P_DEFAULT.V10 * m1v[k], rel=1e-12, abs=1e-6)
        assert dk[3] == pytest.approx(-gRT / P_DEFAULT.V20 * m2v[k], rel=1e-12, abs=1e-6)


# ---------------------------------------------------------------------------
# operating points and flow gains (Table I)
# ---------------------------------------------------------------------------

def test_balance_pressure_vs_table1():
    # Solve Ps f(P/Ps) = P f(Pa/P) (docs, "Equilibrium"): Ps = 5e5 abs -> 3.702e5,
    # i.e. Table I's 3.7 bar; Ps = 6e5 abs (5 bar gauge) -> 4.435e5.
    assert balance_pressure(P_TABLE1) == pytest.approx(3.7e5, rel=1e-3)
    assert balance_pressure(P_DEFAULT) == pytest.approx(4.435e5, rel=1e-3)


@pytest.mark.parametrize("params", [P_DEFAULT, P_TABLE1])
@pytest.mark.parametrize("x_p,F_d", [(0.0, 0.0), (0.1, 0.0), (-0.2, 50.0), (0.05, -100.0)])
def test_equilibrium_is_fixed_point(params, x_p, F_d):
    x0, u0 = equilibrium(params, x_p, F_d)
    assert u0 == 0.0 and x0[4] == 0.0 and x0[1] == 0.0
    assert params.A * (x0[2] - x0[3]) == pytest.approx(F_d, abs=1e-9)
    d = derivatives(0.0, x0, u0, F_d, params)
    # scales: 1 m/s, A*Ps/M m/s^2, Ps per second, xv_max per tau_v
    scales = np.array([1.0, params.A * params.Ps / params.M, params.Ps, params.Ps,
                       params.xv_max / params.tau_v])
    assert np.all(np.abs(d) <= 1e-12 * scales)


def test_equilibrium_with_leakage_is_fixed_point():
    p = PneumaticParams.from_mapping({"x_leak": 2e-6})
    for F_d in (0.0, 80.0):
        x0, u0 = equilibrium(p, 0.0, F_d)
        d = derivatives(0.0, x0, u0, F_d, p)
        assert abs(d[2]) < 1e-6 * p.Ps and abs(d[3]) < 1e-6 * p.Ps and abs(d[1]) < 1e-9
    x0, _ = equilibrium(p, 0.0, 0.0)
    assert x0[2] == pytest.approx(balance_pressure(p), rel=1e-6)  # symmetric leak -> balance pressure


def test_centred_flow_gains_vs_table1():
    # Kf is calibrated so that the mean of the supply-side gain S = c Ps f(P/Ps)
    # and the exhaust-side gain E = c P f(Pa/P) at P = 3.7e5 equals 13.6 (docs, "Valve gain").
    for p in (P_DEFAULT, P_TABLE1):
        Cf1, Cf2, Cp1, Cp2 = flow_gains(p, 3.7e5, 3.7e5, 0.0)
        assert Cf1 == pytest.approx(13.6, rel=1e-12) and Cf2 == pytest.approx(13.6, rel=1e-12)
        assert Cp1 == 0.0 and Cp2 == 0.0  # Table I: Cp = 0 at the centred point
    # one-sided gains, Ps = 6e5: S = 15.82, E = 11.38 (-> +16.3 % / -16.3 % of 13.6)
    Cf1p, Cf2p, _, _ = flow_gains(P_DEFAULT, 3.7e5, 3.7e5, 0.0, side="+")
    assert Cf1p == pytest.approx(15.82, abs=0.01) and Cf2p == pytest.approx(11.38, abs=0.01)
    Cf1m, Cf2m, _, _ = flow_gains(P_DEFAULT, 3.7e5, 3.7e5, 0.0, side="-")
    assert (Cf1m, Cf2m) == pytest.approx((Cf2p, Cf1p))
    # Ps = 5e5: S and E differ by 0.13 % -> both within 0.1 % of 13.6
    Cf1p, Cf2p, _, _ = flow_gains(P_TABLE1, 3.7e5, 3.7e5, 0.0, side="+")
    assert Cf1p == pytest.approx(13.6, rel=1e-3) and Cf2p == pytest.approx(13.6, rel=1e-3)
    # at the model's own equilibrium (balance pressure) the one-sided gains coincide
    Pb = balance_pressure(P_DEFAULT)
    g = flow_gains(P_DEFAULT, Pb, Pb, 0.0, side="+")
    assert g[0] == pytest.approx(g[1], rel=1e-9) and g[0] == pytest.approx(13.69, abs=0.01)


def test_offset_flow_gains_vs_table1():
    # Offset point x_vo = 0.125 mm, P1o = 4.5 bar, P2o = 2.3 bar (Table I extremes).
    # Hand values with Ps = 5e5 (docs table): Cf1 = 8.93, Cf2 = 8.09,
    # Cp1 = 104.2e-10, Cp2 = 52.0e-10; Table I: 8.0, 8.0, 118.6e-10, 51.8e-10.
    Cf1, Cf2, Cp1, Cp2 = flow_gains(P_TABLE1, 4.5e5, 2.3e5, 0.125e-3)
    assert Cf1 == pytest.approx(8.93, abs=0.01) and Cf2 == pytest.approx(8.09, abs=0.01)
    assert Cp1 == pytest.approx(104.2e-10, rel=2e-3) and Cp2 == pytest.approx(52.0e-10, rel=2e-3)
    assert abs(Cf2 / 8.0 - 1) < 0.015 and abs(Cp2 / 51.8e-10 - 1) < 0.005   # close to Table I
    assert abs(Cf1 / 8.0 - 1) < 0.13 and abs(Cp1 / 118.6e-10 - 1) < 0.13    # ~12 % off
    # analytic coefficients agree with finite differences of the mass flows
    h = 1.0
    x = np.array([0.0, 0.0, 4.5e5, 2.3e5, 0.125e-3])
    def m(dx):
        return np.array(mass_flows(x + dx, P_TABLE1))
    e = np.eye(5)
    assert -(m(h * e[2])[0] - m(-h * e[2])[0]) / (2 * h) == pytest.approx(Cp1, rel=1e-5)
    assert (m(h * e[3])[1] - m(-h * e[3])[1]) / (2 * h) == pytest.approx(Cp2, rel=1e-5)
    assert (m(1e-9 * e[4])[0] - m(-1e-9 * e[4])[0]) / 2e-9 == pytest.approx(Cf1, rel=1e-6)


@pytest.mark.parametrize("params", [P_DEFAULT, P_TABLE1])
def test_jacobian_reproduces_paper_transfer_functions(params):
    # X_p = G1 G2 U - G2 F_d, eq. (4)-(7), with Cf from flow_gains at the equilibrium.
    x0, _ = equilibrium(params, 0.0, 0.0)
    lin = linearize(params, 0.0, 0.0)
    P1o, P2o = x0[2], x0[3]
    V1o, V2o = params.volumes(0.0)
    Cf1, Cf2, Cp1, Cp2 = flow_gains(params, P1o, P2o, 0.0)
    g, R, T, A, al = params.gamma, params.R, params.T, params.A, params.alpha
    s = 1j * np.array([0.3, 3.0, 30.0, 45.0, 300.0])
    a1 = g * R * T * Cp1 + V1o * s
    a2 = g * R * T * Cp2 + V2o * s
    G1 = g * R * T * params.kv * A * (Cf1 * a2 + Cf2 * a1) / ((params.tau_v * s + 1) * a1 * a2)
    D = s * (params.M * s + params.b) * a1 * a2 + al * g * A**2 * s * (
        g * R * T * (P1o * Cp2 + P2o * Cp1) + (P1o * V2o + P2o * V1o) * s)
    G2 = a1 * a2 / D
    gu, gd = lin.position_transfer(s)
    np.testing.assert_allclose(gu, G1 * G2, rtol=1e-6)
    np.testing.assert_allclose(gd, -G2, rtol=1e-6)


# ---------------------------------------------------------------------------
# bookkeeping identity of eq. (1)
# ---------------------------------------------------------------------------

def test_polytropic_bookkeeping_identity():
    # Eq. (1) gives V dP + alpha*gamma*P dV = gamma R T mdot dt, hence exactly
    #   d(P1 V1^n)/dt =  gamma R T V1^(n-1) m1dot,
    #   d(P2 V2^n)/dt = -gamma R T V2^(n-1) m2dot,   n = alpha*gamma  (docs, "Bookkeeping").
    # Integrate the right-hand sides as extra states along an open-loop run.
    p = P_DEFAULT
    n = p.alpha * p.gamma
    gRT = p.gamma * p.R * p.T

    def u(t):
        return 2.5 * math.sin(2 * math.pi * 1.5 * t) + 0.5

    def rhs(t, z):
        x = z[:5]
        m1, m2 = mass_flows(x, p)
        V1, V2 = p.volumes(x[0])
        return np.concatenate([derivatives(t, x, u(t), 30.0, p),
                               [gRT * V1 ** (n - 1) * m1, -gRT * V2 ** (n - 1) * m2]])

    x0, _ = equilibrium(p, 0.0, 0.0)
    V10, V20 = p.volumes(0.0)
    z0 = np.concatenate([x0, [x0[2] * V10**n, x0[3] * V20**n]])
    sol = solve_ivp(rhs, (0, 1.0), z0, method="LSODA", rtol=1e-10,
                    atol=[1e-12, 1e-10, 1e-4, 1e-4, 1e-13, 1e-10, 1e-10])
    assert sol.success
    x = sol.y[:5]
    V1, V2 = p.volumes(x[0])
    assert np.ptp(x[0]) > 0.02  # the piston really moved
    np.testing.assert_allclose(x[2] * V1**n, sol.y[5], rtol=1e-6)
    np.testing.assert_allclose(x[3] * V2**n, sol.y[6], rtol=1e-6)


def test_sealed_chambers_are_polytropic():
    # x_v = 0, u = 0: no flow, so P_i V_i^(alpha*gamma) is constant (same identity, mdot = 0).
    p = P_DEFAULT
    n = p.alpha * p.gamma
    x0, _ = equilibrium(p, 0.0, 0.0)
    res = simulate(p, lambda t, x: 0.0, (0.0, 0.5), x0=x0, disturbance=Step(0.01, 150.0))
    V1, V2 = p.volumes(res.x_p)
    assert np.ptp(res.x_p) > 1e-3
    np.testing.assert_allclose(res.P1 * V1**n, x0[2] * p.V10**n, rtol=1e-6)
    np.testing.assert_allclose(res.P2 * V2**n, x0[3] * p.V20**n, rtol=1e-6)
    assert np.all(res.m1dot == 0.0) and np.all(res.m2dot == 0.0)


# ---------------------------------------------------------------------------
# closed-loop simulation
# ---------------------------------------------------------------------------

def test_controller_transfer_functions():
    # u = Gc (F r - x_p) - H P_L, Gc = (Kp s + Ki)/s, H = K_PL tau s/(tau s + 1), F = (16)
    c = pi_pressure_feedback_controller(**HAND)
    for w in (0.5, 5.0, 50.0):
        s = 1j * w
        G = c.C @ np.linalg.solve(s * np.eye(c.n_states) - c.A, c.B) + c.D
        Gc = (20 * s + 26) / s
        F = 8.6 * (s + 5.8) / ((s + 2.5) * (s + 20))
        H = 0.5e-5 * s / 15 / (s / 15 + 1)
        np.testing.assert_allclose(G[0], [Gc * F, -Gc, -H], rtol=1e-10)


@pytest.mark.parametrize("params", [P_DEFAULT, P_TABLE1])
def test_small_step_matches_linear_model(params):
    # 1 mm reference step, hand design.  The spool opening stays ~1.3 um and the
    # chamber pressures move ~0.04-0.05 %, so the neglected terms (products of
    # deviations) are O(1e-4) of the response; measured 0.8e-4 / 1.1e-4 of the
    # step, growing linearly with the step (0.7e-3 / 1.1e-3 at 1 cm).
    # Tolerance 0.2 % of the step.
    amp, t_step = 1e-3, 0.05
    ctrl = pi_pressure_feedback_controller(**HAND)
    te = np.linspace(0.0, 3.0, 601)
    res = simulate(params, ctrl, (0.0, 3.0), reference=Step(t_step, amp), t_eval=te)
    assert res.success
    lin = linearize(params, 0.0, 0.0)
    Acl, Bcl, Ccl, Dcl = linear_closed_loop(lin, ctrl)
    # linear response to the step, on the grid shifted to the step time (lsim
    # interpolates inputs linearly between samples, so start it at the step)
    k0 = int(np.searchsorted(te, t_step))
    tl = te[k0:] - t_step
    _, y, _ = lsim(StateSpace(Acl, Bcl, Ccl, Dcl), np.column_stack([np.full_like(tl, amp), 0 * tl]), tl)
    assert np.all(np.abs(res.x_p[:k0]) < 1e-12)  # at rest before the step
    err = np.max(np.abs(res.x_p[k0:] - y[:, 0]))
    assert err < 2e-3 * amp
    assert res.x_p[-1] == pytest.approx(amp, rel=0.01)  # F(0) = 0.9976, type-1 loop
    assert np.max(np.abs(res.x_v)) < 0.01 * params.xv_max  # linear regime indeed


def test_large_step_saturates_and_pressures_stay_positive():
    # 0.3 m step without prefilter: u = Kp*0.3 = 6 V at the step, kv*6 V = 1.5 mm
    # > xv_max = 1 mm (spool limit) and > u_max = 5 V (voltage limit set here).
    p = PneumaticParams.from_mapping({"u_max": 5.0})
    ctrl = pi_pressure_feedback_controller(Kp=20.0, Ki=26.0, K_PL=0.5e-5, tau_HP=1 / 15)
    x0, _ = equilibrium(p, -0.15)
    res = simulate(p, ctrl, (0.0, 2.0), x0=x0, reference=Step(0.05, 0.3, -0.15))
    assert res.success
    assert np.max(res.u_cmd) > p.u_max and np.max(res.u) == pytest.approx(p.u_max)
    assert np.all(np.abs(res.u) <= p.u_max)
    assert np.max(res.x_v) == pytest.approx(p.xv_max, rel=1e-6)
    assert np.all(np.abs(res.x_v) <= p.xv_max * (1 + 1e-9))
    assert np.all(res.x[:, 2:4] > 0.5 * p.Pa)        # no negative (or absurd) pressure
    assert np.all(res.x[:, 2:4] < p.Ps * (1 + 1e-6))
    assert any(name.startswith("spool cmd") for _, name in res.events)
    # pneumatic servo reaches the target neighbourhood
    assert abs(res.x_p[-1] - 0.15) < 0.01


def test_end_stop_contains_piston():
    # open loop, valve held open: piston runs into the stop at x_max = 0.24 m and
    # stays there; penetration <= (A*(Ps - Pa) + M v^2 k)... bounded by a few 0.1 mm
    p = P_DEFAULT
    res = simulate(p, lambda t, x: 3.0, (0.0, 0.6))
    assert res.success
    assert np.max(res.x_p) < p.x_max + 1e-3
    assert res.x_p[-1] == pytest.approx(p.x_max + p.A * (p.Ps - p.Pa) / p.k_stop, abs=1e-6)
    assert res.P1[-1] == pytest.approx(p.Ps, rel=1e-4) and res.P2[-1] == pytest.approx(p.Pa, rel=1e-4)
    assert np.all(res.x[:, 2:4] > 0)


# ---------------------------------------------------------------------------
# the simulation's fast paths give what the plain formulas give
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("params", [P_DEFAULT, PneumaticParams.from_mapping({"x_leak": 2e-7, "r_lin": 0.97})])
def test_scalar_right_hand_side_matches_the_vectorized_orifice_law(params):
    # eq. (1) written out from mass_flows (the vectorized orifice law (2)), the stop force and
    # the saturated spool command: the scalar right-hand side agrees on random states,
    # across the choked/subsonic/linearized regimes, both valve directions and the stops
    p = params
    rng = np.random.default_rng(3)
    for _ in range(300):
        x = np.array([rng.uniform(-0.3, 0.3), rng.normal() * 0.2, rng.uniform(0.3 * p.Pa, p.Ps),
                      rng.uniform(0.3 * p.Pa, p.Ps), rng.normal() * 1e-3])
        u, F = rng.normal() * 15, rng.normal() * 50
        m1, m2 = mass_flows(x, p)
        V1 = max(p.V10 + p.A * x[0], p.V_min)
        V2 = max(p.V20 - p.A * x[0], p.V_min)
        stop = 0.0
        if x[0] > p.x_max:
            stop = min(0.0, -p.k_stop * (x[0] - p.x_max) - p.c_stop * x[1])
        elif x[0] < p.x_min:
            stop = max(0.0, p.k_stop * (p.x_min - x[0]) - p.c_stop * x[1])
        gRT = p.gamma * p.R * p.T
        want = [x[1], (-p.b * x[1] + p.A * (x[2] - x[3]) - F + stop) / p.M,
                gRT / V1 * m1 - p.alpha * p.gamma * x[2] * p.A / V1 * x[1],
                -gRT / V2 * m2 + p.alpha * p.gamma * x[3] * p.A / V2 * x[1],
                (np.clip(p.kv * np.clip(u, -p.u_max, p.u_max), -p.xv_max, p.xv_max) - x[4]) / p.tau_v]
        np.testing.assert_allclose(derivatives(0.0, x, u, F, p), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_controller_evaluations_agree():
    ctrl = pi_pressure_feedback_controller(**HAND)
    rng = np.random.default_rng(4)
    XC = rng.normal(size=(50, ctrl.n_states))
    W = rng.normal(size=(50, 3)) * [1e-2, 1e-2, 1e4]
    for xc, w in zip(XC, W):
        u, dxc = ctrl.evaluate(xc, w)
        assert u == ctrl.output(xc, w)
        np.testing.assert_array_equal(dxc, ctrl.deriv(xc, w))
    np.testing.assert_allclose(ctrl.outputs(XC, W), [ctrl.output(xc, w) for xc, w in zip(XC, W)], rtol=1e-13,
                               atol=1e-13)


def test_recorded_command_is_the_controller_output_at_each_sample():
    # u_cmd is computed for all samples at once after the integration: it must be the
    # controller's output for the recorded states and the reference at each sample
    # (right-continuous: after the step at its time)
    p = P_DEFAULT
    ctrl = pi_pressure_feedback_controller(**HAND)
    te = np.linspace(0.0, 0.5, 101)  # the step at 0.05 s is a sample
    res = simulate(p, ctrl, (0.0, 0.5), reference=Step(0.05, 2e-3), t_eval=te)
    assert res.success
    want = [ctrl.output(xc, [r, x[0], x[2] - x[3]]) for xc, r, x in zip(res.xc, res.reference, res.x)]
    np.testing.assert_allclose(res.u_cmd, want, rtol=1e-12, atol=1e-12)
    assert res.reference[10] == 2e-3 and res.reference[9] == 0.0
