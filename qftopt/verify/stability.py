"""Closed-loop stability of members: exact poles, cross-checked by the argument principle;
the Nyquist criterion on the loop where a delay leaves no finite pole list.

The poles come from :mod:`qftopt.expressions.zpk` (exact common factors cancelled). The cross-check
counts ``P_R - Z_R`` (right-half-plane poles minus zeros) from the frequency response alone:
along ``s = jω``, ``Δarg f = π·[(n_z - n_p) + 2·(P_R - Z_R)]`` with ``n_z - n_p`` read off the
high-frequency slope, after dividing out the ``s^k`` factor at the origin. The two counts must
agree; a disagreement is reported, never hidden.

A closed loop with a delay, ``L/(1 + L)`` with ``L = P·exp(-tau*s)``, has infinitely many
poles. Its stability is decided by the Nyquist criterion on the spec's ``loop.L``:
``Z_R(1 + L) = P_R(L) − (2Δ/π − k)/2``, with ``P_R(L)`` the right-half-plane poles of ``L``
(exact: the delay is a factor of its zero/pole/gain form), ``k`` its poles at the origin and
``Δ`` the phase change of ``1 + L`` along ``s = jω``, ``ω`` from three decades below the
loop's smallest root up to where ``|L| < 1/2`` for good (the tail then turns ``1 + L`` by its
principal argument to 1). See :func:`nyquist_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions.zpk import NotRational, Zpk
from qftopt.spec.members import Family
from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.spec.format import Spec, stability_degree
from qftopt.verify.margins import _Rows

SWEEP_PPD = 10
"""Points per decade of the argument-principle sweep."""

SUBDIVISIONS = 10
"""A sweep interval whose phase step is π/4 or more is split into this many, recursively."""

REFINE_LEVELS = 3
"""Subdivision levels (10 → 100 → 1000 → 10 000 points per decade locally); the steps of the
last level are taken as resolved."""

HIDDEN_DAMPING = 0.05
"""A root of damping ratio below this turns the phase by nearly ±π within a few per cent of its
natural frequency: two of them in one sweep interval can hide a full turn (two −π read as one
wrapped step near 0), so an interval with two such roots within one interval's width of it is
subdivided like a step of π/4 or more, at every level."""

AXIS_RTOL = 1e-10
"""A root with ``|Re| ≤ AXIS_RTOL·max(|root|, 1)`` is on the imaginary axis (marginal)."""

CHUNK_ELEMENTS = 2_000_000
"""The argument-principle sweep evaluates members in chunks of at most this many
member × frequency values, so memory stays bounded for large families."""

NYQUIST_TAIL = 0.5
"""Above the last frequency where ``|L| ≥ NYQUIST_TAIL``, ``1 + L`` cannot circle the origin:
its argument is within ±30° (arcsin 0.5). (A biproper delayed ``L`` uses ``(1 + |k|)/2``.)"""

NYQUIST_PPD = 20
"""Points per decade of the loop's Nyquist sweep (besides the delay's linear spacing)."""

NYQUIST_MAX_POINTS = 200_000
"""The delay's linear spacing is capped at this many points (``ω_max·tau ≤ 80 000 rad``)."""

LOW_DAMPING = 0.01
"""A stable closed-loop pole with a damping ratio ``−Re λ/|λ|`` below this is warned of."""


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
        Members where the count does not apply (roots on the imaginary axis, or a delay).
    method : str
        What decided: ``"poles"`` (exact closed-loop poles), or ``"nyquist"`` (the Nyquist
        criterion on ``loop.L``, for closed loops with a delay or a measured block), or
        ``"poles and nyquist"``.
    undecided_count : int
        Of ``unstable_count``, the members whose stability the criterion cannot decide (for
        measured data: the data end before the loop rolls off, or are too sparse), listed
        first in ``unstable_members`` with ``undecided`` saying why and what to measure.
    stability_degree : float
        The smallest distance of any closed-loop pole from the imaginary axis over the members,
        ``−max_real_pole`` (1/s; negative when a member is unstable).
    degree_asked : float
        The stability degree a solve asks for (:func:`qftopt.spec.format.stability_degree`, 1/s):
        a stable pole right of ``−degree_asked`` lies within it of the axis.
    least_damped : dict or None
        The closed-loop pole with the smallest damping ratio over the members (:func:`damping`
        gives its keys); ``None`` without a finite pole list (a delayed or measured loop).
    warnings : list of dict
        Stable members with a closed-loop pole of damping ratio below :data:`LOW_DAMPING`
        (``kind: "low damping"``) or within ``degree_asked`` of the axis (``kind: "near the
        axis"``): ``members`` (how many), ``threshold`` and the worst pole's :func:`damping`
        keys.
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
    method: str = "poles"
    undecided_count: int = 0
    stability_degree: float = float("inf")
    degree_asked: float = 0.0
    least_damped: dict | None = None
    warnings: list = field(default_factory=list)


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
    tfs = tfs if tfs is not None else transfer_functions(spec, family, design, nodes, rational_only=False)
    result = StabilityResult(stable=True, functions=list(nodes), members_checked=n)
    bad_any = np.zeros(n, dtype=bool)
    delayed = [name for name, tf in tfs.items() if tf is None]
    tfs = {name: tf for name, tf in tfs.items() if tf is not None}
    if delayed:
        result.method = "poles and nyquist" if tfs else "nyquist"
        if spec.mimo is not None:  # the multivariable count on det(I + PG)
            from qftopt.verify.mimo_stability import nyquist_mimo as count
        else:
            count = nyquist_loop
        bad_any |= count(spec, family, design, describe, result, delayed)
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
    if tfs:
        _nyquist(spec, family, design, nodes, tfs, result, describe)
    result.unstable_count = int(bad_any.sum())
    result.stable = not bad_any.any()
    result.stability_degree = -result.max_real_pole
    result.degree_asked = stability_degree(spec)
    _damping_warnings(tfs, describe, result, bad_any)
    return result


def damping(pole: complex, member: dict, function: str) -> dict:
    """One closed-loop pole as the report gives it.

    Returns
    -------
    dict
        ``member``, ``function``, ``pole_real`` (1/s), ``pole_imag`` (rad/s, ``≥ 0``: the upper
        one of a pair), ``damping_ratio`` (``−Re λ/|λ|``) and ``natural_frequency`` (``|λ|``, rad/s).
    """
    return {"member": member, "function": function, "pole_real": float(pole.real), "pole_imag": abs(float(pole.imag)),
            "damping_ratio": float(-pole.real / abs(pole)) if pole != 0 else float("nan"),
            "natural_frequency": float(abs(pole))}


def _damping_warnings(tfs: dict, describe, result: StabilityResult, unstable: np.ndarray) -> None:
    """The least damped pole over every member and function, and the warnings of the stable
    members (a pole of damping ratio below :data:`LOW_DAMPING`, or right of ``−degree_asked``)."""
    least, worst = None, {"low damping": None, "near the axis": None}  # (score, member, function, pole)
    hit = {kind: np.zeros(len(unstable), dtype=bool) for kind in worst}
    for name, tf in tfs.items():
        poles = tf.poles
        if not poles.shape[1]:
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = -poles.real / np.abs(poles)  # nan for padding and a pole at 0
        stable = (poles.real < 0) & ~unstable[:, None]  # nan → False
        masks = {"low damping": stable & (zeta < LOW_DAMPING), "near the axis": stable & (poles.real > -result.degree_asked)}
        least = _lowest(least, zeta, np.isfinite(zeta), name, poles)
        for kind, mask in masks.items():
            hit[kind] |= mask.any(axis=1)
            worst[kind] = _lowest(worst[kind], zeta if kind == "low damping" else -poles.real, mask, name, poles)
    if least is not None:
        result.least_damped = damping(least[3], describe(least[1]), least[2])
    for kind, threshold in (("low damping", LOW_DAMPING), ("near the axis", result.degree_asked)):
        if worst[kind] is not None:
            _, i, name, pole = worst[kind]
            result.warnings.append(dict(kind=kind, members=int(hit[kind].sum()), threshold=float(threshold),
                                        **damping(pole, describe(i), name)))


def _lowest(best, score: np.ndarray, mask: np.ndarray, name: str, poles: np.ndarray):
    """``best`` or the pole of lowest ``score`` where ``mask``, as ``(score, member, function, pole)``."""
    if not mask.any():
        return best
    i, j = np.unravel_index(int(np.argmin(np.where(mask, score, np.inf))), score.shape)
    if best is not None and not score[i, j] < best[0]:
        return best
    return float(score[i, j]), int(i), name, complex(poles[i, j])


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

    All functions are swept together on one grid (:data:`SWEEP_PPD`), so their shared blocks
    are evaluated once; only the intervals where the phase steps by π/4 or more are
    subdivided (:func:`_phase_change`), not the whole sweep.
    """
    lo, hi = _sweep_span(tfs)
    omega = np.logspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * SWEEP_PPD) + 1)
    todo, k_origin, count_zpk = {}, {}, {}
    for name, tf in tfs.items():
        zeros, poles = tf.zeros, tf.poles
        applicable = _applicable_mask(tf) & (tf.delay == 0)
        result.nyquist_skipped += int((~applicable).sum())
        k_origin[name] = (zeros == 0).sum(axis=1) - (poles == 0).sum(axis=1)
        count_zpk[name] = (np.nan_to_num(poles.real, nan=-1.0) > 0).sum(axis=1) - (
            np.nan_to_num(zeros.real, nan=-1.0) > 0).sum(axis=1)
        todo[name] = applicable
    count_freq = {name: np.zeros(len(family), dtype=int) for name in tfs}
    rows = np.flatnonzero(np.any(np.stack(list(todo.values())), axis=0)) if todo else np.zeros(0, int)
    step = max(1, CHUNK_ELEMENTS // (len(omega) * max(len(tfs), 1)))
    for start in range(0, len(rows), step):  # chunks of members: memory stays bounded
        part = rows[start:start + step]
        sub = family.take(part)
        resp = frequency_response(spec, sub, design, {name: nodes[name] for name in tfs}, omega)
        for name in tfs:
            mine = todo[name][part]
            f = resp[name][mine]
            members = sub.take(np.flatnonzero(mine))

            def evaluate(rows, w, members=members, name=name):
                return frequency_response(spec, members.take(rows), design, {name: nodes[name]}, w)[name]

            rows_here = part[mine]
            delta = _phase_change(evaluate, omega, f, _resonances(tfs[name].zeros[rows_here], tfs[name].poles[rows_here]))
            count_freq[name][part[mine]] = _count(f, omega, delta, k_origin[name][part[mine]])
    for name in tfs:
        differ = np.flatnonzero((count_freq[name] != count_zpk[name]) & todo[name])
        if len(differ):
            result.nyquist_agrees = False
            for i in differ[: max(0, 10 - len(result.disagreements))]:
                result.disagreements.append(
                    {"member": describe(int(i)), "function": name,
                     "poles_minus_zeros_rhp_exact": int(count_zpk[name][i]),
                     "poles_minus_zeros_rhp_frequency": int(count_freq[name][i])}
                )


def _wrapped_steps(phase: np.ndarray) -> np.ndarray:
    """Phase increments along the last axis, wrapped to [−π, π)."""
    return (np.diff(phase, axis=-1) + np.pi) % (2 * np.pi) - np.pi


def _resonances(zeros: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """``log10`` of the natural frequencies of each member's roots (rows of ``zeros`` and
    ``poles``) in the upper half plane of damping ratio below :data:`HIDDEN_DAMPING`, for members
    with two or more of them (one alone turns the phase by at most π, which the π/4 rule sees);
    ``nan`` elsewhere."""
    roots = np.concatenate([zeros, poles], axis=1)
    mag = np.abs(roots)
    with np.errstate(divide="ignore", invalid="ignore"):
        light = (roots.imag > 0) & (np.abs(roots.real) < HIDDEN_DAMPING * mag)  # nan → False
        light &= (light.sum(axis=1) >= 2)[:, None]
        return np.where(light, np.log10(np.where(light, mag, 1.0)), np.nan)


def _near(resonances: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether two or more of a row's lightly damped roots lie within one interval width of
    ``[a, b]`` (``log10 ω``, shape ``(rows, intervals)``; ``resonances`` one row per row of ``a``)."""
    out = np.zeros(a.shape, dtype=bool)
    rows = np.flatnonzero(np.isfinite(resonances).any(axis=1))
    if len(rows):
        r, lo, hi = resonances[rows][:, None, :], a[rows][..., None], b[rows][..., None]
        out[rows] = ((r >= 2 * lo - hi) & (r <= 2 * hi - lo)).sum(axis=-1) >= 2
    return out


def _phase_change(evaluate, omega: np.ndarray, f: np.ndarray, resonances: np.ndarray | None = None) -> np.ndarray:
    """Total phase change (rad) of each row of ``f`` along ``omega``, resolved locally.

    ``evaluate(rows, w)`` gives the function of the rows ``rows`` at their own frequencies
    ``w`` (shape ``(len(rows), points)``).

    Each step of the sweep is read as the wrapped increment; a step of π/4 or more may hide
    a full turn, and so may a step near a lightly damped root (``resonances``, per row, from
    :func:`_resonances`), so its interval is split into :data:`SUBDIVISIONS` (log-spaced,
    evaluated at each member's own frequencies) and its increment replaced by the sum of the
    parts, recursively for :data:`REFINE_LEVELS` levels.
    """
    if resonances is None:
        resonances = np.full((len(f), 0), np.nan)
    steps = _wrapped_steps(np.angle(f))
    logw = np.log10(omega)
    coarse = (np.abs(steps) >= np.pi / 4) | _near(resonances, np.broadcast_to(logw[:-1], steps.shape),
                                                   np.broadcast_to(logw[1:], steps.shape))
    delta = np.where(coarse, 0.0, steps).sum(axis=1)
    rows, cols = np.nonzero(coarse)
    a, b = logw[cols], logw[cols + 1]
    fa, fb = f[rows, cols], f[rows, cols + 1]
    t = np.linspace(0.0, 1.0, SUBDIVISIONS + 1)[1:-1]
    for level in range(REFINE_LEVELS):
        if len(rows) == 0:
            break
        inner = np.empty((len(rows), len(t)), dtype=complex)
        chunk = max(1, CHUNK_ELEMENTS // len(t))
        for start in range(0, len(rows), chunk):
            sl = slice(start, start + chunk)
            w = 10.0 ** (a[sl, None] + (b[sl] - a[sl])[:, None] * t[None, :])
            inner[sl] = evaluate(rows[sl], w)
        seq = np.concatenate([fa[:, None], inner, fb[:, None]], axis=1)
        parts = _wrapped_steps(np.angle(seq))
        last = level == REFINE_LEVELS - 1
        edges = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, SUBDIVISIONS + 1)[None, :]
        coarse = np.zeros_like(parts, dtype=bool) if last else (
            (np.abs(parts) >= np.pi / 4) | _near(resonances[rows], edges[:, :-1], edges[:, 1:]))
        np.add.at(delta, rows, np.where(coarse, 0.0, parts).sum(axis=1))
        r, j = np.nonzero(coarse)
        a, b = edges[r, j], edges[r, j + 1]
        fa, fb = seq[r, j], seq[r, j + 1]
        rows = rows[r]
    return delta


def _applicable_mask(tf) -> np.ndarray:
    """Members where the argument principle applies: no roots on the jω axis but zeros at 0."""
    zeros, poles = tf.zeros, tf.poles
    return ~(_on_axis(zeros) & (zeros != 0)).any(axis=1) & ~_on_axis(poles).any(axis=1) & (tf.k != 0)


def _count(f: np.ndarray, omega: np.ndarray, delta: np.ndarray, k_origin: np.ndarray) -> np.ndarray:
    """``P_R - Z_R`` of each row from its phase change ``delta`` along ``omega``.

    ``Δarg f = π·[(n_z − n_p) + 2·(P_R − Z_R)]``, with ``n_z − n_p`` read off the slope of
    ``log10|f|`` over the last decade. The ``s^k`` factor at the origin is divided out
    analytically: it shifts the phase by the constant ``k·π/2`` (no effect on the change)
    and the slope by ``k``.
    """
    top = slice(-SWEEP_PPD - 1, None)  # the last decade: least-squares slope of log10|f| over log10 ω
    x = np.log10(omega[top])
    x = x - x.mean()
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log10(np.abs(f[:, top]))
    slope = (y @ x) / (x @ x) - k_origin
    return np.round((2 * delta / np.pi - np.round(slope)) / 2).astype(int)


def _nyquist_measured(spec, family: Family, design: dict, describe, result: StabilityResult,
                      measured: list) -> np.ndarray:
    """The Nyquist count for a loop with measured blocks, on the measured frequencies only.

    ``P_R(L)`` is that of the loop's rational part (every measured block taken as 1, times
    ``1/s**origin_poles``) plus the declared ``rhp_poles`` of the measured blocks in ``L``;
    ``k`` its poles at the origin (an integrator in the data is declared, ``origin_poles``, or
    written as a rational factor, ``Pm/s``). The
    phase change of ``1 + L`` is read between measured frequencies, so it needs steps below
    π/2 there (else the member is undecided: measured too sparsely) and ``|L| < 1/2`` at the
    highest measured frequency (above it the data says nothing; the loop is taken to stay
    small). Below the lowest measured frequency the phase is taken as settled.
    """
    tf = transfer_functions(spec, family, design, {"L": spec.loop["L"]}, measured_as_one=True,
                            plane="s" if spec.sampled is None else "w")["L"]   # a sampled loop's count is in w
    omega = spec.measured_omega()
    f = 1.0 + frequency_response(spec, family, design, {"L": spec.loop["L"]}, omega)["L"]
    zeros, poles = tf.zeros, tf.poles
    k = np.maximum((poles == 0).sum(axis=1) - (zeros == 0).sum(axis=1), 0)
    p_rhp = (np.nan_to_num(poles.real, nan=-1.0) > 0).sum(axis=1) + sum(spec.measured[m].rhp_poles for m in measured)
    steps = _wrapped_steps(np.angle(f))
    sparse = np.abs(steps).max(axis=1) >= np.pi / 2
    big_top = ~(np.abs(f[:, -1] - 1.0) < NYQUIST_TAIL)
    delta = steps.sum(axis=1) + np.angle(1.0 / f[:, -1])
    value = (2 * delta / np.pi - k) / 2
    count = np.round(value).astype(int)
    zero_rhp = p_rhp - count
    undecided = sparse | big_top | ~np.isfinite(value)
    result.nyquist_skipped += int(undecided.sum())
    for i in np.flatnonzero(~undecided & (np.abs(value - count) > 0.2))[:10]:
        result.nyquist_agrees = False
        result.disagreements.append({"member": describe(int(i)), "function": "1 + L (Nyquist, measured)",
                                     "count_not_integer": float(value[i]),
                                     "hint": f"the phase of 1 + L has not settled at the lowest measured frequency, "
                                             f"{omega[0]:.4g} rad/s, or the data are too sparse: measure lower"})
    bad = (zero_rhp != 0) | undecided | (np.abs(f).min(axis=1) <= 1e-12)
    result.undecided_count += int(undecided.sum())
    room = max(0, 10 - len(result.unstable_members))
    worst_first = np.flatnonzero(undecided)[np.argsort(-np.abs(f[undecided, -1] - 1.0), kind="stable")]
    order = np.concatenate([worst_first, np.flatnonzero(bad & ~undecided)])  # undecided first, largest |L| at the top
    for i in order[:room]:
        entry = {"member": describe(int(i)), "function": "1 + L (Nyquist, measured)", "rhp_zeros": int(zero_rhp[i])}
        if undecided[i]:
            entry["undecided"] = _why_undecided(f[i] - 1.0, omega, steps[i], bool(sparse[i]))
        result.unstable_members.append(entry)
    return bad


def _why_undecided(loop: np.ndarray, omega: np.ndarray, steps: np.ndarray, sparse: bool) -> str:
    """Why the measured Nyquist count of one member is undecided, with the numbers, and what to measure."""
    if sparse:
        j = int(np.argmax(np.abs(steps)))
        return (f"the phase of 1 + L steps by {np.degrees(abs(steps[j])):.0f} deg between the measured "
                f"{omega[j]:.4g} and {omega[j + 1]:.4g} rad/s (|L| = {abs(loop[j]):.3g} and "
                f"{abs(loop[j + 1]):.3g}): measure more frequencies between them")
    top, mag = omega[-1], abs(loop[-1])
    start = max(0, int(np.searchsorted(omega, top / 10.0)))
    seg = slice(min(start, len(omega) - 2), None)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.polyfit(np.log10(omega[seg]), np.log10(np.abs(loop[seg])), 1)[0]
    if np.isfinite(slope) and slope < -0.1:
        need = f"measure up to about {top * (mag / (0.5 * NYQUIST_TAIL)) ** (-1.0 / slope):.3g} rad/s " \
               f"(|L| falls {-20 * slope:.0f} dB/decade at the top of the data)"
    else:
        need = "measure higher, to where |L| < 1/2"
    return (f"|L| = {mag:.3g} ≥ {NYQUIST_TAIL} at the highest measured frequency, {top:.4g} rad/s: the loop has "
            f"not rolled off where the data end, so its encirclements above them are unknown; {need}")


def nyquist_loop(spec, family: Family, design: dict, describe, result: StabilityResult,
                 functions: list) -> np.ndarray:
    """Stability of ``1 + L`` for every member by the Nyquist criterion; the unstable ones.

    ``L`` (the spec's ``loop.L``) must have a zero/pole/gain form with its delay as a factor.
    The sweep is logarithmic (:data:`NYQUIST_PPD`) and, for a delayed member, also linear with
    steps of ``π/(8·tau)`` (the delay turns by at most π/8 between points), up to the last
    frequency with ``|L| ≥ 1/2``; steps of π/4 or more are subdivided as in :func:`_phase_change`.

    Returns
    -------
    array of bool
        The members whose ``1 + L`` has zeros in the closed right half plane, a biproper
        delayed ``L`` with ``|L(j∞)| ≥ 1`` among them, or that the criterion cannot decide (a
        jω-axis pole of ``L`` off the origin, an improper ``L``), recorded in ``result``.
    """
    if "L" not in spec.loop:
        raise SpecError(f"{', '.join(functions)}: a closed loop with a delay or a measured block has no finite "
                        "pole list; give loop.L so that stability is decided by the Nyquist criterion on L", "loop")
    measured = spec.measured_in(spec.loop["L"])
    if measured:
        return _nyquist_measured(spec, family, design, describe, result, measured)
    try:
        tf = transfer_functions(spec, family, design, {"L": spec.loop["L"]})["L"]
    except NotRational:
        raise SpecError("L must be a rational function times a delay for the Nyquist criterion (a sum of "
                        "differently delayed terms has no zero/pole/gain form)", "loop.L") from None
    n = len(family)
    zeros, poles = tf.zeros, tf.poles
    k = np.maximum((poles == 0).sum(axis=1) - (zeros == 0).sum(axis=1), 0)
    axis = _on_axis(poles) & (poles != 0)
    p_rhp = ((np.nan_to_num(poles.real, nan=-1.0) > 0) & ~axis).sum(axis=1)
    order = (~np.isnan(poles)).sum(axis=1) - (~np.isnan(zeros)).sum(axis=1)
    # A biproper delayed L tends to k·e^{-jωτ}: with |k| < 1 the count is exact (1 + L ends in a
    # disc about 1 that misses the origin, on the axis and on the large half circle); with |k| ≥ 1
    # the neutral loop has a chain of infinitely many roots at Re s → ln|k|/τ ≥ 0: not stable.
    neutral = (tf.delay > 0) & (order == 0) & ~(np.abs(tf.k) < 1.0)
    undecided = axis.any(axis=1) | ((order < 0) & (tf.k != 0))
    zero_rhp = np.zeros(n, dtype=int)
    todo = np.flatnonzero(~undecided & ~neutral & (tf.k != 0))
    step = max(1, CHUNK_ELEMENTS // 4000)  # members per sweep: the sweeps have a few thousand points
    for start in range(0, len(todo), step):
        rows = todo[start:start + step]
        zero_rhp[rows] = _nyquist_members(tf.take(rows), k[rows], p_rhp[rows], result, describe, rows)
    result.nyquist_skipped += int(undecided.sum())
    bad = (zero_rhp != 0) | undecided | neutral
    for i in np.flatnonzero(bad)[: max(0, 10 - len(result.unstable_members))]:
        entry = {"member": describe(int(i)), "function": "1 + L (Nyquist)", "rhp_zeros": int(zero_rhp[i])}
        if undecided[i]:
            entry["undecided"] = ("a pole of L on the jω axis off the origin" if axis[i].any()
                                  else "L is improper")
        elif neutral[i]:
            entry["reason"] = (f"|L(j∞)| = {abs(tf.k[i]):.4g} ≥ 1 with a delay: infinitely many closed-loop "
                                  "roots at or right of the axis")
        result.unstable_members.append(entry)
    return bad


def _nyquist_members(tf: Zpk, k: np.ndarray, p_rhp: np.ndarray, result: StabilityResult, describe,
                     index: np.ndarray) -> np.ndarray:
    """Right-half-plane zeros of ``1 + L`` of members (``tf`` their ``L``, ``index`` their
    numbers in the family), by the phase change of ``1 + L`` on one sweep for all of them.

    The sweep spans three decades beyond every member's roots and ``1/tau``, logarithmic at
    :data:`NYQUIST_PPD` plus linear steps of ``π/(8·tau_max)`` up to the highest top; each
    member's sweep ends at its own top (past the last frequency with ``|L| ≥ 1/2``, or the end
    of the sweep for a biproper delay-free ``L``), where the tail turns ``1 + L`` by its
    principal argument to ``1 + L(j∞)``. A count far from an integer is recorded; ``1 + L``
    zero on the sweep counts as a right-half-plane zero (not stable).
    """
    n = len(tf)
    mags = np.abs(np.concatenate([tf.zeros, tf.poles], axis=1))
    mags = np.where(np.isfinite(mags) & (mags > 0), mags, np.nan)
    tau = tf.delay
    inv_tau = np.where(tau > 0, 1.0 / np.where(tau > 0, tau, 1.0), np.nan)
    small = np.fmin(np.nanmin(np.where(np.isnan(mags).all(axis=1, keepdims=True), 1.0, mags), axis=1), inv_tau)
    large = np.fmax(np.nanmax(np.where(np.isnan(mags).all(axis=1, keepdims=True), 1.0, mags), axis=1), inv_tau)
    lo, hi = 1e-3 * float(np.min(small)), 1e3 * float(np.max(large))
    omega = np.logspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * NYQUIST_PPD) + 1)
    order = (~np.isnan(tf.poles)).sum(axis=1) - (~np.isnan(tf.zeros)).sum(axis=1)
    limit = (order == 0) & (tau == 0)  # biproper, no delay: L tends to its gain k

    # past the top, |L| stays below the threshold < 1 (for a biproper delayed L, between |k| and 1)
    threshold = np.where((order == 0) & (tau > 0), 0.5 * (1.0 + np.abs(tf.k)), NYQUIST_TAIL)[:, None]

    def tops(w, values):
        big = ~(np.abs(values) < threshold)
        last = np.where(big.any(axis=1), w.size - 1 - np.argmax(big[:, ::-1], axis=1), -1)
        return np.where(limit, w.size - 1, np.minimum(last + 1, w.size - 1))

    top = omega[tops(omega, tf(1j * omega))]
    if np.any(tau > 0):
        count = min(int(np.max(top[tau > 0]) / (np.pi / (8 * np.max(tau)))) + 1, NYQUIST_MAX_POINTS)
        omega = np.union1d(omega, np.linspace(lo, float(np.max(top[tau > 0])), count))
    values = tf(1j * omega)
    j_top = np.minimum(np.searchsorted(omega, top), omega.size - 1)
    beyond = np.arange(omega.size)[None, :] > j_top[:, None]
    f = 1.0 + np.where(beyond, values[np.arange(n), j_top][:, None], values)

    def evaluate(rows, w):
        ev = _Rows(tf, np.asarray(rows))
        return 1.0 + np.stack([ev(1j * w[:, c]) for c in range(w.shape[1])], axis=1)

    on_axis = np.min(np.where(beyond, np.inf, np.abs(f)), axis=1) <= 1e-12
    end = 1.0 + np.where(limit, tf.k, 0.0)
    tail = np.angle(end / f[np.arange(n), j_top])
    delta = _phase_change(evaluate, omega, f) + tail
    value = (2 * delta / np.pi - k) / 2
    count = np.round(value).astype(int)
    for i in np.flatnonzero(np.abs(value - count) > 0.2):
        result.nyquist_agrees = False
        if len(result.disagreements) < 10:
            result.disagreements.append({"member": describe(int(index[i])), "function": "1 + L (Nyquist)",
                                         "count_not_integer": float(value[i])})
    return np.where(on_axis, np.maximum(p_rhp - count, 1), p_rhp - count)
