"""Zero-order-hold equivalents in the w-plane (qftopt/evaluate/hold.py) against independent references.

- python-control: ``sample_system(ss(P), T, method='zoh')`` (scipy's ``cont2discrete`` on a
  state-space model) and ``c2d(tf(P), T, 'zoh')``, evaluated at ``z = e^{jωT}``;
- mpmath at 50 digits (its own ``expm`` and solve) for a stiff member sampled fast;
- closed forms: ``ZOH{1/s²} = T²(z + 1)/(2(z − 1)²)``, ``ZOH{a/(s + a)} = (1 − e^{−aT})/(z − e^{−aT})``;
- a delay that is not a whole number of samples (the modified z-transform): the sampled
  response of the continuous plant, integrated by scipy's ``solve_ivp`` (rtol 1e-12) with the
  delayed staircase input.
"""

import control
import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from qftopt.evaluate.hold import split_delay, unwarp, warp, zoh_forms
from qftopt.expressions.zpk import Zpk


def form(k, zeros, poles, T, delay=0.0, extra=0):
    tf = Zpk([k], np.array([zeros], dtype=complex).reshape(1, -1), np.array([poles], dtype=complex).reshape(1, -1),
             [delay])
    return zoh_forms(tf, T, extra)


def on_circle(wf, omega, T):
    return wf(1j * warp(omega, T))[0]


PLANTS = [
    (2.0, [], [-1.0]),
    (3.0, [-2.0], [0.0, -1 + 5j, -1 - 5j, -240.0]),      # an integrator, a resonance, a fast pole
    (5.0, [-3.0], [-1.0, -2.0, -50.0]),
    (1.0, [1.0], [-1.0, -3.0]),                          # a right-half-plane zero
    (4.0, [-1.0, -2.0], [-0.5, -7.0]),                   # biproper
    (1.5, [], [0.7, -4.0]),                              # an unstable pole
]


@pytest.mark.parametrize("T", [1e-4, 1e-3, 0.05])
@pytest.mark.parametrize("plant", PLANTS)
def test_matches_python_control_state_space_sampling(plant, T):
    k, z, p = plant
    wf = form(k, z, p, T)
    ref = control.sample_system(control.ss(control.zpk(z, p, k)), T, method="zoh")
    omega = np.logspace(-2, np.log10(0.99 * np.pi / T), 40)
    expected = np.array([complex(np.squeeze(ref(np.exp(1j * w * T)))) for w in omega])
    got = on_circle(wf, omega, T)
    np.testing.assert_allclose(got, expected, rtol=1e-8, atol=0)


@pytest.mark.parametrize("plant", [PLANTS[0], PLANTS[2], PLANTS[3], PLANTS[5]])
def test_matches_c2d_of_the_transfer_function(plant):
    """``control.c2d(tf, T, 'zoh')`` samples the transfer function's own realization: a second,
    independent path to the same discrete plant."""
    k, z, p = plant
    T = 2e-3
    wf = form(k, z, p, T)
    ref = control.c2d(control.tf(k * np.poly(z) if z else [k], np.poly(p)), T, method="zoh")
    omega = np.logspace(-2, np.log10(0.99 * np.pi / T), 40)
    expected = np.array([complex(np.squeeze(ref(np.exp(1j * w * T)))) for w in omega])
    np.testing.assert_allclose(on_circle(wf, omega, T), expected, rtol=1e-8, atol=0)


def test_poles_are_the_mapped_continuous_poles_exactly():
    T = 0.01
    wf = form(3.0, [-2.0], [0.0, -1 + 5j, -1 - 5j, -240.0], T)
    _, _, poles = wf.member(0)
    mapped = (2 / T) * np.tanh(np.array([0.0, -1 + 5j, -1 - 5j, -240.0]) * T / 2)
    np.testing.assert_array_equal(np.sort_complex(poles), np.sort_complex(mapped))
    assert 0.0 in poles   # the integrator stays exactly at z = 1


def _mp_zoh(k, zeros, poles, T, omegas):
    """The hold equivalent at z = e^{jωT} at 50 digits: controllable form, mpmath expm."""
    mp.mp.dps = 50

    def poly(roots, lead):
        c = [mp.mpf(lead)]
        for r in roots:
            c = [c[i] - (mp.mpc(r) * c[i - 1] if i else 0) for i in range(len(c))] + [-mp.mpc(r) * c[-1]]
        return [mp.re(x) for x in c]

    q = len(poles)
    a = poly(poles, 1)[::-1]
    b = ([mp.mpf(0)] * (q + 1 - len(zeros) - 1) + poly(zeros, k))[::-1]
    d = b[q]
    A = mp.zeros(q, q)
    for i in range(q - 1):
        A[i, i + 1] = 1
    for j in range(q):
        A[q - 1, j] = -a[j]
    M = mp.zeros(2 * q, 2 * q)
    for i in range(q):
        for j in range(q):
            M[i, j] = A[i, j]
        M[i, q + i] = 1
    E = mp.expm(M * T)
    phi, gamma = E[:q, :q], E[:q, q:] * mp.matrix([0] * (q - 1) + [1])
    C = mp.matrix([[b[j] - d * a[j] for j in range(q)]])
    return np.array([complex((C * mp.lu_solve(mp.exp(1j * mp.mpf(w) * T) * mp.eye(q) - phi, gamma))[0, 0] + d)
                     for w in omegas])


def test_matches_mpmath_at_50_digits_when_sampled_fast():
    """A member sampled 10 000 times faster than its slow pole: the w-plane form keeps its digits
    (python-control's tf route, measured: 4e-5 relative error on this member)."""
    k, z, p, T = 5.0, [-3.0], [-1.0, -2.0, -50.0], 1e-4
    omega = np.logspace(-2, np.log10(0.99 * np.pi / T), 12)
    got = on_circle(form(k, z, p, T), omega, T)
    np.testing.assert_allclose(got, _mp_zoh(k, z, p, T, omega), rtol=1e-10)


def test_closed_forms():
    T, a = 0.05, 3.0
    omega = np.logspace(-2, np.log10(0.99 * np.pi / T), 30)
    zz = np.exp(1j * omega * T)
    np.testing.assert_allclose(on_circle(form(1.0, [], [0.0, 0.0], T), omega, T),
                               T ** 2 * (zz + 1) / (2 * (zz - 1) ** 2), rtol=1e-12)
    np.testing.assert_allclose(on_circle(form(a, [], [-a], T), omega, T),
                               (1 - np.exp(-a * T)) / (zz - np.exp(-a * T)), rtol=1e-12)


def test_computation_delay_is_a_factor_z_inverse():
    T = 0.01
    omega = np.logspace(-1, np.log10(0.99 * np.pi / T), 25)
    base = on_circle(form(2.0, [], [-1.0, -8.0], T), omega, T)
    late = on_circle(form(2.0, [], [-1.0, -8.0], T, extra=2), omega, T)
    np.testing.assert_allclose(late, base * np.exp(-2j * omega * T), rtol=1e-12)


def test_whole_and_fractional_delays_split():
    whole, frac = split_delay(np.array([0.0, 0.02, 0.023, 0.0299999999999]), 0.01)
    np.testing.assert_array_equal(whole, [0, 2, 2, 3])
    np.testing.assert_allclose(frac, [0.0, 0.0, 0.003, 0.0], atol=1e-12)


@pytest.mark.parametrize("tau", [0.023, 0.5 * 0.01, 0.031])
def test_fractional_delay_is_the_modified_z_transform(tau):
    """The sampled response of ``e^{−τs}/((s + 1)(s + 3))`` to a held input sequence, integrated
    by scipy, against the w-plane form's response (python-control's forced_response in z)."""
    T = 0.01
    wf = form(1.0, [], [-1.0, -3.0], T, delay=tau)
    k, zeros, poles = wf.member(0)
    from qftopt.evaluate.hold import z_coefficients

    b, a = z_coefficients(k, zeros, poles, T)
    rng = np.random.default_rng(3)
    n = 60
    u = rng.normal(size=n)

    def u_at(t):
        j = int(np.floor((t - tau) / T + 1e-12))
        return u[j] if 0 <= j < n else 0.0

    def rhs(t, x):
        return [x[1], -3 * x[0] - 4 * x[1] + u_at(t)]

    breaks = sorted({i * T for i in range(n + 1)} | {i * T + tau for i in range(n) if i * T + tau < n * T})
    x, y = np.zeros(2), [0.0]
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        x = solve_ivp(rhs, (t0, t1), x, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        if abs(t1 / T - round(t1 / T)) < 1e-9:
            y.append(x[0])
    sim = np.array(y[:n])
    resp = control.forced_response(control.TransferFunction(list(b), list(a), T), np.arange(n) * T, u).outputs
    np.testing.assert_allclose(resp, sim, atol=1e-10 * np.max(np.abs(sim)))


def test_improper_path_is_refused():
    with pytest.raises(ValueError, match="improper"):
        form(1.0, [-1.0, -2.0], [-3.0], 0.01)


def test_warp_round_trip():
    T = 0.002
    omega = np.linspace(0.1, 0.999 * np.pi / T, 50)
    np.testing.assert_allclose(unwarp(warp(omega, T), T), omega, rtol=1e-13)
