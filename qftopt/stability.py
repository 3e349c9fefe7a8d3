"""Closed-loop stability of members: exact poles, cross-checked by the argument principle.

The poles come from :mod:`qftopt.zpk` (exact common factors cancelled). The cross-check
counts ``P_R - Z_R`` (right-half-plane poles minus zeros) from the frequency response alone:
along ``s = jω``, ``Δarg f = π·[(n_z - n_p) + 2·(P_R - Z_R)]`` with ``n_z - n_p`` read off the
high-frequency slope, after dividing out the ``s^k`` factor at the origin. The two counts must
agree; a disagreement is reported, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .members import Family
from .response import frequency_response, transfer_functions
from .spec import Spec

NYQUIST_DENSITIES = (20, 200, 2000)
"""Points per decade of the argument-principle sweep: members whose phase steps exceed π/4
are swept again at the next density (the last one is taken as resolved)."""

AXIS_RTOL = 1e-10
"""A root with ``|Re| ≤ AXIS_RTOL·max(|root|, 1)`` is on the imaginary axis (marginal)."""

CHUNK_ELEMENTS = 2_000_000
"""The argument-principle sweep evaluates members in chunks of at most this many
member × frequency values, so memory stays bounded for large families."""


@dataclass
class StabilityResult:
    """Stability of every checked member for every closed-loop function the specs use.

    Attributes
    ----------
    stable : bool
        Every pole of every function has a negative real part, for every member.
    functions : list of str
        The expressions examined.
    members_checked : int
    unstable_members : list of dict
        Up to 10 unstable members: ``member``, ``function``, ``max_real_pole``.
    unstable_count : int
    max_real_pole : float
        Largest real part of any pole over all members (rad/s).
    nyquist_agrees : bool
        The argument-principle count matches the poles for every member where it applies.
    disagreements : list of dict
        Members where the two counts differ (up to 10).
    nyquist_skipped : int
        Members where the count does not apply (roots on the imaginary axis).
    """

    stable: bool
    functions: list
    members_checked: int
    unstable_members: list = field(default_factory=list)
    unstable_count: int = 0
    max_real_pole: float = float("-inf")
    nyquist_agrees: bool = True
    disagreements: list = field(default_factory=list)
    nyquist_skipped: int = 0


def _on_axis(roots: np.ndarray) -> np.ndarray:
    scale = np.maximum(np.abs(roots), 1.0)
    return np.abs(roots.real) <= AXIS_RTOL * scale  # nan → False


def check_stability(spec: Spec, family: Family, design: dict, nodes: dict, describe,
                    tfs: dict | None = None) -> StabilityResult:
    """Check closed-loop stability of every member.

    Parameters
    ----------
    nodes : dict
        Function name → expression tree (the closed-loop functions the specs use).
    describe : callable
        ``describe(i)`` gives member ``i`` as a dict for the report.
    tfs : dict, optional
        The exact forms of ``nodes`` for ``family`` if already computed.
    """
    n = len(family)
    tfs = tfs if tfs is not None else transfer_functions(spec, family, design, nodes)
    result = StabilityResult(stable=True, functions=list(nodes), members_checked=n)
    bad_any = np.zeros(n, dtype=bool)
    for name, tf in tfs.items():
        poles = tf.poles
        re = np.where(np.isnan(poles), -np.inf, poles.real)
        max_re = re.max(axis=1) if poles.shape[1] else np.full(n, -np.inf)
        marginal = _on_axis(poles).any(axis=1)
        unstable = (max_re >= 0) | marginal
        result.max_real_pole = max(result.max_real_pole, float(np.max(max_re)) if n else -np.inf)
        for i in np.where(unstable & ~bad_any)[0][: 10 - len(result.unstable_members)]:
            result.unstable_members.append(
                {"member": describe(int(i)), "function": name, "max_real_pole": float(max_re[i])}
            )
        bad_any |= unstable
    _nyquist(spec, family, design, nodes, tfs, result, describe)
    result.unstable_count = int(bad_any.sum())
    result.stable = not bad_any.any()
    return result


def _sweep_span(tfs: dict) -> tuple[float, float]:
    """Frequencies (rad/s) three decades beyond the smallest and largest nonzero root of all ``tfs``."""
    mags = np.concatenate([np.abs(np.concatenate([tf.zeros, tf.poles], axis=1)).ravel() for tf in tfs.values()])
    mags = mags[np.isfinite(mags) & (mags > 0)]
    if len(mags) == 0:
        return 1e-3, 1e3
    lo, hi = mags.min() * 1e-3, mags.max() * 1e3
    if hi / lo > 1e16:  # degenerate families: keep the sweep bounded (16 decades)
        mid = np.sqrt(lo * hi)
        lo, hi = mid * 1e-8, mid * 1e8
    return float(lo), float(hi)


def _nyquist(spec, family, design, nodes: dict, tfs: dict, result, describe) -> None:
    """Cross-check every function's right-half-plane count by the argument principle.

    The first (coarsest) sweep evaluates all functions together on one grid, so their shared
    blocks are evaluated once; members a sweep does not resolve are swept again, denser.
    """
    lo, hi = _sweep_span(tfs)
    todo, k_origin, count_zpk = {}, {}, {}
    for name, tf in tfs.items():
        zeros, poles = tf.zeros, tf.poles
        applicable = ~(_on_axis(zeros) & (zeros != 0)).any(axis=1) & ~_on_axis(poles).any(axis=1)
        applicable &= tf.k != 0
        result.nyquist_skipped += int((~applicable).sum())
        k_origin[name] = (zeros == 0).sum(axis=1) - (poles == 0).sum(axis=1)
        count_zpk[name] = (np.nan_to_num(poles.real, nan=-1.0) > 0).sum(axis=1) - (
            np.nan_to_num(zeros.real, nan=-1.0) > 0).sum(axis=1)
        todo[name] = np.flatnonzero(applicable)
    count_freq = {name: np.zeros(len(family), dtype=int) for name in tfs}
    for level, ppd in enumerate(NYQUIST_DENSITIES):
        omega = np.logspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * ppd) + 1)
        last = level == len(NYQUIST_DENSITIES) - 1
        groups = [list(todo)] if level == 0 else [[name] for name in todo]  # later: per function
        for names in groups:
            rows = np.unique(np.concatenate([todo[name] for name in names]))
            unresolved = {name: np.zeros(len(family), dtype=bool) for name in names}
            step = max(1, CHUNK_ELEMENTS // (len(omega) * len(names)))
            for start in range(0, len(rows), step):  # chunks of members: memory stays bounded
                part = rows[start:start + step]
                resp = frequency_response(spec, family.take(part), design, {nm: nodes[nm] for nm in names}, omega)
                for name in names:
                    mine = np.isin(part, todo[name], assume_unique=True)
                    counts, resolved = _argument_count(resp[name][mine], omega, k_origin[name][part[mine]], ppd, last)
                    count_freq[name][part[mine]] = counts
                    unresolved[name][part[mine][~resolved]] = True
            for name in names:
                todo[name] = np.flatnonzero(unresolved[name])
        todo = {name: rows for name, rows in todo.items() if len(rows)}
        if not todo:
            break
    for name in tfs:
        differ = np.flatnonzero((count_freq[name] != count_zpk[name]) & _applicable_mask(tfs[name]))
        if len(differ):
            result.nyquist_agrees = False
            for i in differ[: max(0, 10 - len(result.disagreements))]:
                result.disagreements.append(
                    {"member": describe(int(i)), "function": name,
                     "poles_minus_zeros_rhp_exact": int(count_zpk[name][i]),
                     "poles_minus_zeros_rhp_frequency": int(count_freq[name][i])}
                )


def _applicable_mask(tf) -> np.ndarray:
    """Members where the argument principle applies: no roots on the jω axis but zeros at 0."""
    zeros, poles = tf.zeros, tf.poles
    return ~(_on_axis(zeros) & (zeros != 0)).any(axis=1) & ~_on_axis(poles).any(axis=1) & (tf.k != 0)


def _argument_count(f: np.ndarray, omega: np.ndarray, k_origin: np.ndarray, ppd: float, last: bool) -> tuple:
    """``P_R - Z_R`` of each row of the response ``f`` from its phase change along ``omega``.

    The ``s^k`` factor at the origin is divided out analytically: it shifts the phase by the
    constant ``k·π/2`` (no effect on the change) and the high-frequency slope by ``k``.
    Returns the counts and whether the grid resolved the phase (steps below π/4; the finest
    grid, ``last``, is taken as resolved).
    """
    phase = np.unwrap(np.angle(f), axis=1)
    resolved = np.abs(np.diff(phase, axis=1)).max(axis=1, initial=0.0) < np.pi / 4
    if last:
        resolved[:] = True
    delta = phase[:, -1] - phase[:, 0]
    top = slice(-int(ppd) - 1, None)  # the last decade: least-squares slope of log10|f| over log10 ω
    x = np.log10(omega[top])
    x = x - x.mean()
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log10(np.abs(f[:, top]))
    slope = (y @ x) / (x @ x) - k_origin
    counts = np.round((2 * delta / np.pi - np.round(slope)) / 2).astype(int)
    return counts, resolved
