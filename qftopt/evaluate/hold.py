"""Zero-order-hold equivalents of continuous members, exact, in the w-plane.

A plant driven through a zero-order hold and sampled every ``T`` seconds is, at the sampling
instants, the discrete system ``G(z) = (1 − z⁻¹)·Z{P(s)/s}``. This module computes it per
member from the state-space form of the member's exact zero/pole/gain form, and gives it in
the *w-plane*, ``w = (2/T)·(z − 1)/(z + 1)``: the unit circle ``z = e^{jωT}`` is the imaginary
axis ``w = jν`` with ``ν = (2/T)·tan(ωT/2)`` (:func:`warp`), the inside of the unit circle is the
left half plane, and as ``T → 0`` the w-plane form tends to the continuous one. A sampled loop
is then a rational function of ``w`` whose closed-loop roots are stable exactly when their real
parts are negative (``|z| < 1``), and the Hurwitz machinery of the continuous loops applies.

How each form is computed (:func:`zoh_forms`):

- the realization: the controllable canonical form of the member in the frequency-scaled
  variable ``s/R`` (``R`` the geometric mean of its pole magnitudes), so its coefficients are of
  order one;
- the hold: ``expm([[A, I], [0, 0]]·t)`` gives ``Φ(t) = e^{At}`` and ``Ψ(t) = ∫₀ᵗ e^{Aσ}dσ``, with
  ``Φ(T) − I = A·Ψ(T)`` computed without cancellation (``T → 0`` keeps its digits);
- a delay ``τ = ℓT + τ'`` (``0 ≤ τ' < T``): the modified z-transform, the state augmented by the
  input one sample back, ``x⁺ = Φ x + Φ(T − τ')Ψ(τ')B·v₋₁ + Ψ(T − τ')B·v``, ``y = Cx + D·v₋₁``,
  and ``z^{−ℓ}`` as the exact factor ``(−(w − 2/T)/(w + 2/T))^ℓ``;
- the poles: ``(2/T)·tanh(pT/2)`` of every continuous pole ``p`` (``e^{pT}`` in the w-plane, exact:
  a pole at the origin stays exactly at 0), ``−2/T`` for the augmented state (``z = 0``);
- the zeros and gain: the numerator ``N(w) = G·Π(w − w_p)`` sampled at ``n + 1`` points on a
  circle of the w-plane and interpolated by a discrete Fourier transform (well conditioned in
  the scaled basis); a continuous zero at the origin stays an exact zero at ``z = 1``.

``tests/test_hold.py`` checks the forms against python-control's ``sample_system(…, 'zoh')``,
against the aliasing sum ``Σₖ P(jωₖ)(1 − e^{−jωₖT})/(jωₖT)`` (delays included) and against a
50-digit mpmath evaluation.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from qftopt.common.threads import single_blas_thread
from qftopt.expressions.zpk import Zpk, _poly, roots_batched

NEGLIGIBLE = 1e-11
"""A numerator coefficient below this fraction of the largest, in the circle's scaled basis,
is zero (a zero at ``z = −1``, ``w = ∞``, such as a double integrator's)."""

WHOLE_SAMPLE_RTOL = 1e-9
"""A delay within this relative distance of a whole number of samples is that number."""


def warp(omega, T: float) -> np.ndarray:
    """The w-plane frequency ``ν = (2/T)·tan(ωT/2)`` of the frequency ``ω`` (rad/s), ``0 ≤ ω < π/T``."""
    return (2.0 / T) * np.tan(np.asarray(omega, dtype=float) * (T / 2.0))


def unwarp(nu, T: float) -> np.ndarray:
    """The frequency ``ω = (2/T)·atan(νT/2)`` (rad/s) of the w-plane frequency ``ν``."""
    return (2.0 / T) * np.arctan(np.asarray(nu, dtype=float) * (T / 2.0))


def z_of_w(w, T: float):
    """``z = (1 + wT/2)/(1 − wT/2)``, the inverse of ``w = (2/T)(z − 1)/(z + 1)``."""
    w = np.asarray(w, dtype=complex)
    return (1.0 + w * (T / 2.0)) / (1.0 - w * (T / 2.0))


def w_of_z(z, T: float):
    """``w = (2/T)(z − 1)/(z + 1)``."""
    z = np.asarray(z, dtype=complex)
    return (2.0 / T) * (z - 1.0) / (z + 1.0)


def split_delay(delay: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Whole samples ``ℓ`` and the fraction ``τ'`` (s, ``0 ≤ τ' < T``) of delays ``τ = ℓT + τ'``."""
    ratio = np.asarray(delay, dtype=float) / T
    near = np.round(ratio)
    snapped = np.abs(ratio - near) <= WHOLE_SAMPLE_RTOL * np.maximum(1.0, near)
    whole = np.where(snapped, near, np.floor(ratio))
    frac = np.where(snapped, 0.0, (ratio - whole) * T)
    return whole.astype(int), np.clip(frac, 0.0, T)


def delay_factor(n: int, count: np.ndarray, T: float) -> Zpk:
    """``z^{−count}`` per member in the w-plane: ``count`` zeros at ``2/T``, poles at ``−2/T``, gain ``(−1)^count``."""
    count = np.asarray(count, dtype=int)
    width = int(count.max()) if count.size else 0
    cols = np.arange(width)[None, :] < count[:, None]
    zeros = np.where(cols, 2.0 / T, np.nan).astype(complex)
    poles = np.where(cols, -2.0 / T, np.nan).astype(complex)
    return Zpk(np.where(count % 2, -1.0, 1.0), zeros, poles)


def zoh_forms(tf: Zpk, T: float, extra_delay: int = 0) -> Zpk:
    """The zero-order-hold equivalents of the members of ``tf`` in the w-plane.

    Parameters
    ----------
    tf : Zpk
        Continuous members, proper, a delay as each member's ``delay`` (s).
    T : float
        Sampling time (s).
    extra_delay : int
        Whole samples of delay added to every member (a computation delay).

    Returns
    -------
    Zpk
        The w-plane forms, ``G(z)`` at ``z = (1 + wT/2)/(1 − wT/2)``, without a delay.

    Raises
    ------
    ValueError
        For an improper member (more zeros than poles): no hold equivalent.
    """
    n = len(tf)
    whole, frac = split_delay(tf.delay, T)
    parts: list = []
    with single_blas_thread():
        for rows, zeros, poles in tf.groups():
            for fractional in (False, True):
                sel = rows[(frac[rows] > 0) == fractional]
                if not len(sel):
                    continue
                pick = np.searchsorted(rows, sel)
                parts.append((sel, _group(tf.k[sel], zeros[pick], poles[pick], frac[sel] if fractional else None, T)))
    width_z = max((p[1][1].shape[1] for p in parts), default=0)
    width_p = max((p[1][2].shape[1] for p in parts), default=0)
    k = np.zeros(n)
    z = np.full((n, width_z), np.nan, dtype=complex)
    p = np.full((n, width_p), np.nan, dtype=complex)
    for sel, (kg, zg, pg) in parts:
        k[sel] = kg
        z[sel, :zg.shape[1]] = zg
        p[sel, :pg.shape[1]] = pg
    out = Zpk(k, z, p)
    count = whole + int(extra_delay)
    if np.any(count):
        from qftopt.expressions.zpk import ZpkOps

        out = ZpkOps(n).mul(out, delay_factor(n, count, T))
    return out


def _group(k: np.ndarray, zeros: np.ndarray, poles: np.ndarray, frac: np.ndarray | None, T: float) -> tuple:
    """``(k, zeros, poles)`` in the w-plane of members with the same root layout (dense roots)."""
    m, r = zeros.shape
    q = poles.shape[1]
    if r > q:
        raise ValueError(f"an improper plant path ({r} zeros, {q} poles) has no zero-order-hold equivalent")
    wp = (2.0 / T) * np.tanh(poles * (T / 2.0))
    if frac is not None:
        wp = np.concatenate([wp, np.full((m, 1), -2.0 / T, dtype=complex)], axis=1)
    if q == 0:  # a gain: k, or k·z⁻¹ when the fraction of a sample delays it
        if frac is None:
            return k.copy(), np.zeros((m, 0), complex), np.zeros((m, 0), complex)
        return -k, np.full((m, 1), 2.0 / T, dtype=complex), wp
    A, B, C, D = _realization(k, zeros, poles)
    if frac is None:
        phi, psi = _hold(A, np.full(m, T))
        minus_one = A @ psi                      # Φ(T) − I, without cancellation
        gamma = psi @ B
        system = (minus_one, gamma, C, D)
    else:
        phi1, psi1 = _hold(A, T - frac)
        phi2, psi2 = _hold(A, frac)
        psi_T = psi1 + phi1 @ psi2
        top = np.concatenate([A @ psi_T, phi1 @ psi2 @ B], axis=2)
        bottom = np.concatenate([np.zeros((m, 1, q)), -np.ones((m, 1, 1))], axis=2)
        minus_one = np.concatenate([top, bottom], axis=1)
        gamma = np.concatenate([psi1 @ B, np.ones((m, 1, 1))], axis=1)
        system = (minus_one, gamma, np.concatenate([C, D[:, :, None]], axis=2), np.zeros((m, 1)))
    origin_zero = np.any(zeros == 0, axis=1)
    return _w_roots(system, wp, T, origin_zero)


def _realization(k, zeros, poles) -> tuple:
    """Controllable canonical form of ``k·Π(s − z)/Π(s − p)`` in ``s/R`` (batched, real).

    Returns ``A (m, q, q), B (m, q, 1), C (m, 1, q), D (m, 1)`` in ``s``.
    """
    m, q = poles.shape
    r = zeros.shape[1]
    mags = np.abs(poles)
    logs = np.where(mags > 0, np.log(np.where(mags > 0, mags, 1.0)), np.nan)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # every pole at the origin: R = 1
        R = np.exp(np.nanmean(logs, axis=1)) if q else np.ones(m)
    R = np.where(np.isfinite(R) & (R > 0), R, 1.0)
    a = _poly(poles / R[:, None]).real                 # monic, highest first, degree q
    b = _poly(zeros / R[:, None]).real * (k * R ** (r - q))[:, None]
    b = np.concatenate([np.zeros((m, q - r)), b], axis=1)   # degree q, highest first
    a_asc, b_asc = a[:, ::-1], b[:, ::-1]
    d = b_asc[:, q]
    A = np.zeros((m, q, q))
    A[:, np.arange(q - 1), np.arange(1, q)] = 1.0
    A[:, q - 1, :] = -a_asc[:, :q]
    Bm = np.zeros((m, q, 1))
    Bm[:, q - 1, 0] = 1.0
    Cm = (b_asc[:, :q] - d[:, None] * a_asc[:, :q])[:, None, :]
    return A * R[:, None, None], Bm, Cm * R[:, None, None], d[:, None]


def _hold(A: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Φ = e^{At}`` and ``Ψ = ∫₀ᵗ e^{Aσ}dσ`` per member (``t`` per member, s)."""
    m, q, _ = A.shape
    M = np.zeros((m, 2 * q, 2 * q))
    M[:, :q, :q] = A
    M[:, :q, q:] = np.eye(q)
    E = scipy.linalg.expm(M * np.asarray(t, dtype=float)[:, None, None])
    return E[:, :q, :q], E[:, :q, q:]


def _w_roots(system: tuple, wp: np.ndarray, T: float, origin_zero: np.ndarray, passes: int = 2) -> tuple:
    """Gain, zeros and poles in the w-plane of discrete systems given by ``(Φ − I, Γ, C, D)``."""
    lead, zeros = _numerator(system, wp, T, origin_zero, wp)
    for _ in range(passes - 1):
        lead, zeros = _numerator(system, wp, T, origin_zero, np.concatenate([wp, zeros], axis=1))
    # G(z → ∞) = D: a strictly proper member (or a delayed one) has its zero at z = ∞, w = 2/T, exactly
    strict = system[3][:, 0] == 0
    if strict.any() and zeros.shape[1]:
        dist = np.abs(np.where(np.isnan(zeros), np.inf, zeros) - 2.0 / T)
        j = np.argmin(dist, axis=1)
        rows = np.flatnonzero(strict & (dist[np.arange(len(j)), j] <= 1e-6 * (2.0 / T)))
        zeros[rows, j[rows]] = 2.0 / T
    return lead, zeros, wp


def _numerator(system: tuple, wp: np.ndarray, T: float, origin_zero: np.ndarray, roots: np.ndarray) -> tuple:
    """Leading coefficient and roots of the w-plane numerator, sampled on the circle whose radius
    is the geometric mean of the magnitudes of ``roots`` (the poles, then poles and zeros)."""
    minus_one, gamma, C, D = system
    m, dim, _ = minus_one.shape
    Q = wp.shape[1]
    mags = np.abs(roots)
    logs = np.where(mags > 0, np.log(np.where(mags > 0, mags, 1.0)), np.nan)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # no nonzero root: the default radius
        rho = np.exp(np.nanmean(logs, axis=1))
    rho = np.where(np.isfinite(rho) & (rho > 0), rho, 2.0 / T)
    count = Q + 1
    theta = 2 * np.pi * np.arange(count) / count + 0.5 * np.pi / count + 0.1
    for _ in range(8):  # keep the circle's points off the poles
        w = rho[:, None] * np.exp(1j * theta)[None, :]
        near = np.min(np.abs(w[:, :, None] - wp[:, None, :]), axis=(1, 2)) if Q else np.full(m, np.inf)
        bad = near < 1e-6 * rho
        if not bad.any():
            break
        rho = np.where(bad, rho * 1.37, rho)
    zm1 = w * T / (1.0 - w * (T / 2.0))                           # z − 1 at each point
    eye = np.eye(dim)
    lhs = zm1[:, :, None, None] * eye[None, None] - minus_one[:, None]
    x = np.linalg.solve(lhs, np.broadcast_to(gamma[:, None], (m, count, dim, 1)))
    g = (C[:, None] @ x)[:, :, 0, 0] + D[:, :1]
    den = np.prod(w[:, :, None] - wp[:, None, :], axis=2) if Q else np.ones_like(w)
    values = g * den
    j = np.arange(count)
    scaled = (values[:, None, :] * np.exp(-1j * np.outer(j, theta))[None]).mean(axis=2)  # c_j ρ^j
    big = np.abs(scaled).max(axis=1)
    leading = np.ones(m, dtype=bool)
    for top in range(count - 1, 0, -1):  # leading coefficients that vanish: a lower degree
        leading &= np.abs(scaled[:, top]) <= NEGLIGIBLE * big
        if not leading.any():
            break
        scaled[leading, top] = 0.0
    scaled[origin_zero, 0] = 0.0                                  # G(1) = P(0) = 0 exactly
    coeffs = (scaled / rho[:, None] ** j[None, :]).real          # ascending powers of w
    return roots_batched(coeffs[:, ::-1])


def z_coefficients(k: float, zeros: np.ndarray, poles: np.ndarray, T: float) -> tuple:
    """``(b, a)`` in powers of ``z⁻¹`` of the proper w-plane function ``k·Π(w − zᵢ)/Π(w − pⱼ)``.

    Each factor is ``(w − r)(z + 1) = (2/T − r)·z − (2/T + r)``, a polynomial in ``z`` computed
    without dividing by ``1 − rT/2`` (a root near ``w = 2/T``, ``z = ∞``, keeps its digits; one at
    ``2/T`` is a delay); the numerator takes ``(z + 1)`` for every pole beyond the zeros.

    Raises
    ------
    ValueError
        For a function with more zeros than poles in ``w``, or a pole at ``w = 2/T`` (``z = ∞``).
    """
    zeros = np.asarray(zeros, dtype=complex)
    poles = np.asarray(poles, dtype=complex)
    if len(zeros) > len(poles):
        raise ValueError("improper: more zeros than poles")
    two = 2.0 / T

    def product(roots, extra: int):
        out = np.array([1.0 + 0j])
        for r in roots:
            out = np.polymul(out, [two - r, -(two + r)])
        for _ in range(extra):
            out = np.polymul(out, [1.0, 1.0])
        return out

    num = complex(k) * product(zeros, len(poles) - len(zeros))
    den = product(poles, 0)
    if den[0] == 0:
        raise ValueError("a pole at z = ∞ (w = 2/T)")
    b, a = (num / den[0]).real, (den / den[0]).real
    b = np.concatenate([np.zeros(len(a) - len(b)), b])
    return tuple(float(x) for x in b), tuple(float(x) for x in a)
