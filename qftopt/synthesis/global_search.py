"""Global phase of the synthesis: screen the tunable box before any local solve.

The controller has few tunables (3–10), and the local solves (Ipopt) find the optimum of the
basin they start in. Without a design to start from, the starts must come from the whole
box. :func:`screen` draws a scrambled Sobol' sequence in the scaled box (log-uniform for
``log`` tunables) and scores every point by three cheap numbers on the sampled problem (the
design members at the coarse frequencies): the stability degree of every sampled member
(from the roots of the characteristic factors), the largest sampled violation (dB) and the
objective. :func:`select` then keeps a few diverse points, the best by a filter on
(violation, objective) among the points that stabilize every sampled member: the scatter
search + filter multistart of Ugray et al., "Scatter Search and Local NLP Solvers: A
Multistart Framework for Global Optimization", INFORMS J. Computing 19(3), 2007, with the
stability degree as a hard screen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qftopt.common.sobol_table import unit_points

SCREEN_POINTS = 256
"""Sobol' points screened by default (a power of two keeps the sequence balanced)."""

OVERSHOOT = 0.05
"""The screened sequence fills the box widened by this fraction of its width on each side,
clipped back: 1/12 of the points on each face of each coordinate."""

DISTANCE = 0.25
"""Two selected starts are at least this far apart (scaled box, each axis on [0, 1], max norm)."""


@dataclass
class Screen:
    """Scores of the screened points.

    Attributes
    ----------
    x : array, shape (n, d)
        The scaled designs.
    degree : array
        Stability degree (1/s) over the sampled members: minus the largest real part of a
        tunable-dependent closed-loop root.
    violation : array
        Largest sampled violation (dB, ≥ 0; 0 where every sample is met).
    objective : array
    """

    x: np.ndarray
    degree: np.ndarray
    violation: np.ndarray
    objective: np.ndarray


def sobol_points(lo: np.ndarray, hi: np.ndarray, n: int, seed: int) -> np.ndarray:
    """``n`` scrambled Sobol' points in the box ``[lo, hi]`` (seeded, deterministic).

    The sequence fills the box widened by :data:`OVERSHOOT` on every side and is clipped back
    to it, so that a fraction of the points lies on the faces: minimum-gain optima often have a
    tunable at a limit (a pole at its lowest frequency, a zero at its highest), and a local
    solve from the interior rarely reaches a face it has no reason to approach.
    """
    if n <= 0:
        return np.zeros((0, len(lo)))
    u = unit_points(len(lo), n, seed)  # scipy.stats.qmc.Sobol's, without importing scipy.stats
    u = np.clip(-OVERSHOOT + (1 + 2 * OVERSHOOT) * u, 0.0, 1.0)
    return lo + u * (hi - lo)


def screen(xs: np.ndarray, degree, violation, objective, degrees=None, violations=None) -> Screen:
    """Score every point of ``xs`` with the three given functions of a scaled design;
    ``degrees`` and ``violations`` (optional) give ``degree`` and ``violation`` of every row of
    ``xs`` at once."""
    xs = np.asarray(xs, dtype=float)
    deg = (np.asarray(degrees(xs), dtype=float) if degrees is not None
           else np.array([degree(x) for x in xs], dtype=float))
    if violations is not None:
        with np.errstate(all="ignore"):
            many = np.asarray(violations(xs), dtype=float)
    vio = np.full(len(xs), np.inf)
    obj = np.full(len(xs), np.inf)
    for i, x in enumerate(xs):
        with np.errstate(all="ignore"):
            v = violation(x) if violations is None else many[i]
            f = objective(x)
        vio[i] = max(0.0, v) if np.isfinite(v) else np.inf
        obj[i] = f if np.isfinite(f) else np.inf
    return Screen(np.asarray(xs, dtype=float), deg, vio, obj)


def select(sc: Screen, lo: np.ndarray, hi: np.ndarray, count: int, sigma: float) -> tuple[list, list]:
    """The starts for the local solves, and the unstable points worth stabilizing.

    Among the points stable with degree ``sigma`` (every sampled member), take the least
    violating first (ties by objective), skipping points within :data:`DISTANCE` of one
    already taken, until ``count`` starts are taken.
    Without such points, the ``count`` points of highest degree are returned second, for the
    degree maximization.

    Returns
    -------
    stable : list of arrays
    unstable : list of arrays
        The least unstable points, best first (empty when ``stable`` is full).
    """
    span = np.where(hi > lo, hi - lo, 1.0)
    u = (sc.x - lo) / span
    ok = np.flatnonzero((sc.degree >= sigma) & np.isfinite(sc.violation) & np.isfinite(sc.objective))
    taken: list = []

    def far(i: int) -> bool:
        return all(np.max(np.abs(u[i] - u[j])) >= DISTANCE for j in taken)

    for i in ok[np.lexsort((sc.objective[ok], sc.violation[ok]))]:
        if len(taken) >= count:
            break
        if far(i):
            taken.append(int(i))
    stable = [sc.x[i] for i in taken]
    unstable = []
    if len(stable) < count:
        rest = np.setdiff1d(np.arange(len(sc.x)), ok)
        order = rest[np.argsort(-sc.degree[rest], kind="stable")]
        picked: list = []
        for i in order:
            if len(picked) >= count - len(stable):
                break
            if np.isfinite(sc.degree[i]) and all(np.max(np.abs(u[i] - u[j])) >= DISTANCE for j in picked):
                picked.append(int(i))
        unstable = [sc.x[i] for i in picked]
    return stable, unstable


GLOBAL_MEMBERS = 16
"""Design members of the global phase's reduced problem (at most; per scenario at least 2)."""


def spread_members(unit: np.ndarray, groups: np.ndarray, count: int) -> np.ndarray:
    """Positions of at most ``count`` members spread over the family (farthest-point order).

    Parameters
    ----------
    unit : array, shape (n, k)
        The members' uncertain parameters on [0, 1]^k.
    groups : array, shape (n,)
        Members of different groups (scenarios, measured plants) are different plants: each
        group gets its share, at least two members where it has them.
    count : int

    Returns
    -------
    array of int
        Sorted positions; every member when ``n <= count``.
    """
    n = len(unit)
    if n <= count:
        return np.arange(n)
    names = list(dict.fromkeys(groups.tolist()))
    share = max(2, count // len(names))
    out = []
    for g in names:
        idx = np.flatnonzero(groups == g)
        if len(idx) <= share:
            out += idx.tolist()
            continue
        u = unit[idx]
        # the member farthest from the group's centre first (a vertex), then farthest-point
        first = int(np.argmax(np.sum((u - u.mean(axis=0)) ** 2, axis=1))) if u.shape[1] else 0
        picked = [first]
        dist = np.max(np.abs(u - u[first]), axis=1) if u.shape[1] else np.zeros(len(idx))
        while len(picked) < share:
            nxt = int(np.argmax(dist))
            if dist[nxt] <= 0:
                break
            picked.append(nxt)
            dist = np.minimum(dist, np.max(np.abs(u - u[nxt]), axis=1))
        out += idx[picked].tolist()
    return np.array(sorted(out), dtype=int)
