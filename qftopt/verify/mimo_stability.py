"""Closed-loop stability of a multivariable loop without a finite pole list: the multivariable
Nyquist criterion on ``det(I + PG)``.

A delayed or measured plant has no characteristic polynomial. With ``φ = φ_P·φ_G`` the
open-loop pole polynomial (:attr:`qftopt.spec.mimo.MimoLoop.open_loop_poles`: delays and
measured data are factors without poles; a measured block's poles at the origin are its
declared ``origin_poles``), ``χ = φ·det(I + PG)`` holds the closed-loop poles, and the argument
principle along ``s = jω`` gives (C. A. Desoer and Y.-T. Wang, "On the generalized Nyquist
stability criterion", IEEE Trans. Autom. Control 25 (1980) 187–196; S. Skogestad and
I. Postlethwaite, *Multivariable Feedback Control*, Wiley, 2005, Theorem 4.9)

    Z_R(χ) = P_R(φ) − (2Δ/π − k)/2,

``P_R(φ)`` the roots of ``φ`` right of the axis (with the measured blocks' declared
``rhp_poles``), ``k`` its roots at the origin and ``Δ`` the phase change of ``det(I + PG)``
from three decades below the loop's smallest root to where ``|det(I + PG) − 1| < 1/2`` for good
(past it the determinant stays in a disc about 1 that misses the origin). The sweep and its
refinement are those of the single loop (:func:`qftopt.verify.stability.nyquist_loop`); on
measured data the count reads the measured frequencies only, with the same two conditions
(phase steps below π/2, ``|det(I + PG) − 1| < 1/2`` at the highest measured frequency), else the
member is undecided.
"""

from __future__ import annotations

import numpy as np

from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.expressions import expr as ex
from qftopt.spec.members import Family
from qftopt.spec.mimo import DETERMINANT
from qftopt.verify.stability import (CHUNK_ELEMENTS, NYQUIST_MAX_POINTS, NYQUIST_PPD, NYQUIST_TAIL, StabilityResult,
                                     _on_axis, _phase_change, _wrapped_steps)

FUNCTION = "det(I + PG) (Nyquist)"
"""How the count is named in the report."""

METHOD = "multivariable nyquist"
"""The :attr:`~qftopt.verify.stability.StabilityResult.method` of this count."""


def _open_loop(spec, family: Family, design: dict) -> tuple:
    """Per member: right-half-plane roots of ``φ``, roots at the origin, roots on the axis off the
    origin, and the root magnitudes (for the sweep)."""
    phi = transfer_functions(spec, family, design, {"phi": spec.mimo.open_loop_poles})["phi"]
    roots = phi.zeros
    origin = (roots == 0).sum(axis=1)
    axis = (_on_axis(roots) & (roots != 0)).any(axis=1)
    rhp = ((np.nan_to_num(roots.real, nan=-1.0) > 0) & ~_on_axis(roots)).sum(axis=1) + spec.mimo.rhp_poles
    return rhp, origin, axis, np.abs(roots)


def _sweep_span(spec, family: Family, design: dict, mags: np.ndarray) -> tuple:
    """Frequencies three decades beyond the roots of ``φ`` and of the plant's entries, and the
    largest total delay a term of the determinant can carry (s)."""
    names = [n for row in spec.mimo.plant + spec.mimo.controller for n in row if n is not None]
    tfs = transfer_functions(spec, family, design, {n: ex.Name(n) for n in names}, rational_only=False)
    parts = [mags]
    delay = np.zeros(len(family))
    for tf in tfs.values():
        if tf is None:
            continue
        parts.append(np.abs(np.concatenate([tf.zeros, tf.poles], axis=1)))
        delay = np.maximum(delay, tf.delay)
    all_mags = np.concatenate(parts, axis=1)
    finite = np.where(np.isfinite(all_mags) & (all_mags > 0), all_mags, np.nan)
    inv = np.where(delay > 0, 1.0 / np.where(delay > 0, delay, 1.0), np.nan)
    small = np.fmin(np.nanmin(np.where(np.isnan(finite).all(axis=1, keepdims=True), 1.0, finite), axis=1), inv)
    large = np.fmax(np.nanmax(np.where(np.isnan(finite).all(axis=1, keepdims=True), 1.0, finite), axis=1), inv)
    return 1e-3 * float(np.min(small)), 1e3 * float(np.max(large)), spec.mimo.size * delay


def nyquist_mimo(spec, family: Family, design: dict, describe, result: StabilityResult, functions: list) -> np.ndarray:
    """Stability of every member by the Nyquist count on ``det(I + PG)``; the unstable ones.

    Returns
    -------
    array of bool
        The members with closed-loop poles in the closed right half plane, or that the count
        cannot decide (a pole of ``φ`` on the axis off the origin, a loop that has not rolled
        off at the top of the sweep or of the data, data too sparse), recorded in ``result``.
    """
    n = len(family)
    result.method = METHOD
    rhp, origin, axis, mags = _open_loop(spec, family, design)
    det = ex.parse(DETERMINANT)
    measured = bool(spec.measured_in(det))
    undecided = axis.copy()
    why = np.array([""] * n, dtype=object)
    why[axis] = "a pole of the open loop on the jω axis off the origin"
    if measured:
        omega = spec.measured_omega()
        f = frequency_response(spec, family, design, {"D": det}, omega)["D"]
        steps = _wrapped_steps(np.angle(f))
        sparse = np.abs(steps).max(axis=1) >= np.pi / 2
        top_big = ~(np.abs(f[:, -1] - 1.0) < NYQUIST_TAIL)
        delta = steps.sum(axis=1) + np.angle(1.0 / f[:, -1])
        for i in np.flatnonzero(sparse):
            why[i] = "the phase of det(I + PG) steps by π/2 or more between measured frequencies: measure more densely"
        for i in np.flatnonzero(top_big & ~sparse):
            why[i] = (f"|det(I + PG) − 1| = {abs(f[i, -1] - 1):.3g} ≥ {NYQUIST_TAIL} at the highest measured frequency, "
                      f"{omega[-1]:.4g} rad/s: measure higher, to where the loop has rolled off")
        undecided |= sparse | top_big
        low, low_omega = f[:, :2], omega[:2]
    else:
        lo, hi, tau = _sweep_span(spec, family, design, mags)
        omega = np.logspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * NYQUIST_PPD) + 1)
        f0 = frequency_response(spec, family, design, {"D": det}, omega)["D"]
        low, low_omega = f0[:, :2], omega[:2]
        big = ~(np.abs(f0 - 1.0) < NYQUIST_TAIL)
        last = np.where(big.any(axis=1), omega.size - 1 - np.argmax(big[:, ::-1], axis=1), 0)
        top = omega[np.minimum(last + 1, omega.size - 1)]
        if np.any(tau > 0):
            count = min(int(np.max(top) / (np.pi / (8 * np.max(tau)))) + 1, NYQUIST_MAX_POINTS)
            omega = np.union1d(omega, np.linspace(lo, float(np.max(top)), count))
        f = frequency_response(spec, family, design, {"D": det}, omega)["D"]
        j_top = np.minimum(np.searchsorted(omega, top), omega.size - 1)
        rolled = last < omega.size - 1
        for i in np.flatnonzero(~rolled):
            why[i] = f"|det(I + PG) − 1| ≥ {NYQUIST_TAIL} up to {omega[-1]:.4g} rad/s: the loop does not roll off"
        undecided |= ~rolled
        beyond = np.arange(omega.size)[None, :] > j_top[:, None]
        f = np.where(beyond, f[np.arange(n), j_top][:, None], f)

        def evaluate(rows, w):
            return frequency_response(spec, family.take(rows), design, {"D": det}, w)["D"]

        delta = np.zeros(n)
        step = max(1, CHUNK_ELEMENTS // max(omega.size, 1))
        for start in range(0, n, step):
            rows = np.arange(start, min(n, start + step))
            delta[rows] = _phase_change(lambda r, w, rows=rows: evaluate(rows[r], w), omega, f[rows])
        delta += np.angle(1.0 / f[np.arange(n), j_top])
    # the slope of |det(I + PG)| at the lowest frequency is −k unless a mode at the origin is fixed
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.diff(np.log(np.abs(low)), axis=1)[:, 0] / np.log(low_omega[1] / low_omega[0])
    fixed_origin = np.isfinite(slope) & (np.round(-slope) < origin)
    value = (2 * delta / np.pi - origin) / 2
    count = np.round(value).astype(int)
    zero_rhp = rhp - count
    for i in np.flatnonzero(~undecided & (np.abs(value - count) > 0.2))[:10]:
        result.nyquist_agrees = False
        result.disagreements.append({"member": describe(int(i)), "function": FUNCTION,
                                     "count_not_integer": float(value[i])})
    on_axis = np.abs(f).min(axis=1) <= 1e-12
    bad = (zero_rhp != 0) | undecided | on_axis | fixed_origin
    result.nyquist_skipped += int(undecided.sum())
    result.undecided_count += int(undecided.sum())
    order = np.concatenate([np.flatnonzero(undecided), np.flatnonzero(bad & ~undecided)])
    for i in order[: max(0, 10 - len(result.unstable_members))]:
        entry = {"member": describe(int(i)), "function": FUNCTION, "rhp_zeros": int(max(zero_rhp[i], 0))}
        if undecided[i]:
            entry["undecided"] = str(why[i])
        elif fixed_origin[i]:
            entry["reason"] = "a closed-loop pole at the origin: an open-loop integrator that no loop moves"
        result.unstable_members.append(entry)
    return bad
