"""Gain and phase margins of the loop ``L`` for every member, from its exact zero/pole/gain form.

Crossings are bracketed on a logarithmic grid spanning the roots of each member's ``L``
(three decades beyond the smallest and largest root) and refined inside their brackets on
``log ω`` (the Illinois variant of regula falsi, which keeps the bracket):

- gain crossover ``|L(jω)| = 1``: phase margin ``∠(−L(jω))`` in degrees, in (−180°, 180°];
- phase crossover ``Im L(jω) = 0`` with ``Re L < 0``: gain margin ``−20·log10|L(jω)|`` dB
  (positive: the gain can grow by that much; negative: it can shrink by that much, a
  conditionally stable loop).

Per member the reported margins are those nearest 0 (the least room either way: ``|PM|`` is
the angle between ``L(jω_c)`` and −1), signed, as python-control's ``stability_margins``
reports them; the report gives the worst member of each. A member with
no crossover has an infinite margin. No CasADi, no python-control: this is the checker's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qftopt.expressions.zpk import Zpk

GRID_PPD = 100
"""Bracketing grid density (points per decade)."""
REFINE_STEPS = 64
"""At most this many Illinois steps per bracket (each at least halves it every third step)."""
REFINE_XTOL = 1e-13
"""A bracket is refined until it is this narrow in ``log10 ω`` (decades), or ``f`` is 0."""


@dataclass
class MarginResult:
    """Worst loop margins over the checked members.

    Attributes
    ----------
    loop : str
        The loop expression (``loop.L`` of the spec).
    gain_margin_db : float
        Smallest ``|gain margin|`` over members, signed (dB; ``inf`` if no phase crossover).
    gain_margin_omega : float or None
        Phase-crossover frequency of that member, rad/s.
    gain_margin_member : dict or None
    phase_margin_deg : float
        Smallest ``|phase margin|`` over members, signed, degrees (``inf`` if no gain crossover).
    phase_margin_omega : float or None
        Gain-crossover frequency of that member, rad/s.
    phase_margin_member : dict or None
    members : int
        Members examined.
    gain_margin_side : str
        ``"lower"`` (a negative gain margin: the gain may shrink by it), ``"upper"``, or ``""``.
    """

    loop: str
    gain_margin_db: float
    gain_margin_omega: float | None
    gain_margin_member: dict | None
    phase_margin_deg: float
    phase_margin_omega: float | None
    phase_margin_member: dict | None
    members: int
    gain_margin_side: str = ""
    """``"lower"`` for a negative gain margin (the loop stays stable as the gain shrinks by it, as an
    unstable plant's loop does), ``"upper"`` for a positive one, ``""`` without a phase crossover."""

    def __post_init__(self):
        if self.gain_margin_omega is not None and not self.gain_margin_side:
            self.gain_margin_side = "lower" if self.gain_margin_db < 0 else "upper"


class _Rows:
    """Selected members of a loop (one row per crossing bracket), ready for repeated evaluation."""

    def __init__(self, tf: Zpk, rows: np.ndarray):
        self.k = tf.k[rows]
        self.delay = tf.delay[rows]
        self.z, self.p = tf.zeros[rows], tf.poles[rows]
        self.z_absent, self.p_absent = np.isnan(self.z), np.isnan(self.p)
        self.z, self.p = np.nan_to_num(self.z), np.nan_to_num(self.p)

    def take(self, rows: np.ndarray) -> "_Rows":
        """The rows ``rows`` only."""
        out = _Rows.__new__(_Rows)
        out.k, out.z, out.p, out.delay = self.k[rows], self.z[rows], self.p[rows], self.delay[rows]
        out.z_absent, out.p_absent = self.z_absent[rows], self.p_absent[rows]
        return out

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """``L_row(s_row)`` for one point per row."""
        num = np.prod(np.where(self.z_absent, 1.0, s[:, None] - self.z), axis=1)
        den = np.prod(np.where(self.p_absent, 1.0, s[:, None] - self.p), axis=1)
        with np.errstate(all="ignore"):
            return self.k * num / den * np.exp(-self.delay * s)


def member_margins(tf: Zpk) -> tuple:
    """Per member: gain margin (dB), its frequency, phase margin (deg), its frequency.

    Parameters
    ----------
    tf : Zpk
        The loop ``L`` of ``n`` members.

    Returns
    -------
    gm, w_gm, pm, w_pm : arrays of shape (n,)
        ``inf`` / ``nan`` where there is no crossing.
    """
    n = len(tf)
    mags = np.abs(np.concatenate([tf.zeros, tf.poles], axis=1))
    mags = np.where(np.isnan(mags) | (mags == 0), np.nan, mags)
    lo = 1e-3 * (np.nanmin(mags) if np.isfinite(mags).any() else 1.0)
    hi = 1e3 * (np.nanmax(mags) if np.isfinite(mags).any() else 1.0)
    lo, hi = max(lo, 1e-8), min(hi, 1e10)
    logw = np.linspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * GRID_PPD) + 1)
    gain, phase = [], []  # brackets: (member rows, grid indices)
    chunk = max(1, 200_000 // len(logw))
    for start in range(0, n, chunk):
        rows = np.arange(start, min(n, start + chunk))
        L = tf.take(rows)(1j * 10.0 ** logw)
        finite = np.isfinite(L)
        with np.errstate(all="ignore"):
            g = np.sign(_squared_modulus_minus_one(L))
        # gain crossovers: sign change of |L|² − 1 (that of log|L|, without the logarithm)
        gi, gj = np.nonzero((g[:, :-1] != g[:, 1:]) & finite[:, :-1] & finite[:, 1:])
        gain.append((rows[gi], gj))
        # phase crossovers: sign change of Im L with Re L < 0 at both ends
        im = np.sign(L.imag)
        neg = (L.real < 0) & finite
        pi_, pj = np.nonzero((im[:, :-1] != im[:, 1:]) & neg[:, :-1] & neg[:, 1:])
        phase.append((rows[pi_], pj))
    gm, w_gm = np.full(n, np.inf), np.full(n, np.nan)
    pm, w_pm = np.full(n, np.inf), np.full(n, np.nan)
    rows, j = (np.concatenate(v) for v in zip(*gain))
    if len(rows):
        ev = _Rows(tf, rows)
        w = _refine(ev, logw[j], logw[j + 1], _squared_modulus_minus_one)
        val = ev(1j * 10.0 ** w)
        with np.errstate(all="ignore"):
            ok = np.abs(np.log(np.abs(val))) < 1e-6
        _keep_nearest_zero(pm, w_pm, rows[ok], np.degrees(np.angle(-val[ok])), 10.0 ** w[ok])
    rows, j = (np.concatenate(v) for v in zip(*phase))
    if len(rows):
        ev = _Rows(tf, rows)
        w = _refine(ev, logw[j], logw[j + 1], lambda v: v.imag)
        val = ev(1j * 10.0 ** w)
        ok = np.isfinite(val) & (np.abs(val.imag) <= 1e-6 * np.abs(val)) & (val.real < 0)
        with np.errstate(divide="ignore"):
            _keep_nearest_zero(gm, w_gm, rows[ok], -20.0 * np.log10(np.abs(val[ok])), 10.0 ** w[ok])
    return gm, w_gm, pm, w_pm


def _squared_modulus_minus_one(v: np.ndarray) -> np.ndarray:
    """``|v|² − 1``: the sign of ``log|v|`` in real arithmetic (no ``abs``, no logarithm)."""
    return v.real * v.real + v.imag * v.imag - 1.0


def _keep_nearest_zero(best: np.ndarray, where: np.ndarray, rows: np.ndarray, margin: np.ndarray,
                       omega: np.ndarray) -> None:
    """Per member, the margin nearest 0 among its crossings (first found on ties), in place."""
    if len(rows) == 0:
        return
    order = np.lexsort((np.abs(margin), rows))  # stable: ties keep the lower frequency first
    rows, margin, omega = rows[order], margin[order], omega[order]
    first = np.r_[True, rows[1:] != rows[:-1]]
    rows, margin, omega = rows[first], margin[first], omega[first]
    better = np.abs(margin) < np.abs(best[rows])
    best[rows[better]] = margin[better]
    where[rows[better]] = omega[better]


def _refine(ev: _Rows, a: np.ndarray, b: np.ndarray, f) -> np.ndarray:
    """The sign change of ``f(L)`` inside each (row, bracket) ``[a, b]`` of ``log10 ω``.

    Illinois steps: the regula-falsi point of the bracket, with the value at an end that was
    kept twice in a row halved, so that both ends move and the bracket shrinks superlinearly
    for a smooth ``f``. A step whose point is not strictly inside (a flat or non-finite ``f``)
    bisects instead. Rows stop when their bracket is :data:`REFINE_XTOL` wide or ``f`` is 0;
    the result is the end with the smaller ``|f|``.
    """
    a, b = a.copy(), b.copy()
    fa, fb = f(ev(1j * 10.0 ** a)), f(ev(1j * 10.0 ** b))
    kept = np.zeros(len(a), dtype=np.int8)  # +1: a was kept last step, −1: b was kept
    active = np.flatnonzero((b - a > REFINE_XTOL) & (fa != 0) & (fb != 0))
    for _ in range(REFINE_STEPS):
        if not len(active):
            break
        aa, bb, ffa, ffb = a[active], b[active], fa[active], fb[active]
        with np.errstate(all="ignore"):
            m = aa - ffa * (bb - aa) / (ffb - ffa)
        inside = np.isfinite(m) & (m > aa) & (m < bb)
        m = np.where(inside, m, 0.5 * (aa + bb))
        fm = f(ev.take(active)(1j * 10.0 ** m))
        same_as_a = np.sign(fm) == np.sign(ffa)
        # the end that stays: b if the new point replaces a, else a; halve it when kept twice
        k = kept[active]
        ffb = np.where(same_as_a & (k == -1), 0.5 * ffb, ffb)
        ffa = np.where(~same_as_a & (k == 1), 0.5 * ffa, ffa)
        a[active] = np.where(same_as_a, m, aa)
        fa[active] = np.where(same_as_a, fm, ffa)
        b[active] = np.where(same_as_a, bb, m)
        fb[active] = np.where(same_as_a, ffb, fm)
        kept[active] = np.where(same_as_a, -1, 1)
        done = (b[active] - a[active] <= REFINE_XTOL) | (fm == 0)
        active = active[~done]
    return np.where(np.abs(fa) <= np.abs(fb), a, b)


def loop_margins(tf: Zpk, loop_text: str, describe) -> MarginResult:
    """The worst gain and phase margins over members.

    Parameters
    ----------
    tf : Zpk
        The loop ``L`` of the checked members.
    loop_text : str
        Its expression, for the report.
    describe : callable
        ``describe(i)`` gives member ``i`` as a dict.
    """
    gm, w_gm, pm, w_pm = member_margins(tf)
    i_g = int(np.argmin(np.abs(gm))) if len(gm) else 0
    i_p = int(np.argmin(np.abs(pm))) if len(pm) else 0
    g_ok = len(gm) and np.isfinite(gm[i_g])
    p_ok = len(pm) and np.isfinite(pm[i_p])
    return MarginResult(
        loop=loop_text,
        gain_margin_db=float(gm[i_g]) if g_ok else float("inf"),
        gain_margin_omega=float(w_gm[i_g]) if g_ok else None,
        gain_margin_member=describe(i_g) if g_ok else None,
        phase_margin_deg=float(pm[i_p]) if p_ok else float("inf"),
        phase_margin_omega=float(w_pm[i_p]) if p_ok else None,
        phase_margin_member=describe(i_p) if p_ok else None,
        members=len(tf),
    )
