"""Instability search: an unstable member of the continuous box that the sampled ones miss.

Sampled members can miss a small unstable region of the parameter box: two lightly damped
modes that coalesce (``specs/flexible_pocket.yaml``: unstable on 1.8e-4 of its box, away from
every vertex), or two modes whose frequencies coincide where a gain is largest (coupling
splits their real parts, flutter-like). The search is a batched local ascent in the members'
unit coordinates, started from

- the :data:`LEAST_STABLE` least stable sampled members by the spectral abscissa (the largest
  real part of any exact closed-loop pole, :func:`abscissa`) and the :data:`NEAREST` to which
  their neighbours' abscissa rises most steeply (nearest ``α = 0`` by a linear estimate),
  ascending the abscissa;
- the same by a surrogate, :func:`coalescence`, and a scrambled Sobol' set
  (:data:`SOBOL_POINTS` per scenario, :func:`sobol_starts`: the check's seed picks consecutive
  blocks of one stored scrambled sequence), ascending the surrogate.

The spectral abscissa is not smooth where roots collide, and it is flat where two modes
approach each other at equal real parts, so it cannot lead a local search to a pocket where
modes coincide. :func:`coalescence` is minus the logarithm of the normalized Hurwitz
determinant ``H_{n-1}`` (Orlando's formula, ``|H_{n-1}| = |a_0|^{n-1}·∏_{i<j}|λ_i + λ_j|``):
it grows as a lightly damped pair nears the axis *and* as two modes near each other in
frequency, and it is infinite where a complex pair crosses the axis.

Each iterate is one batched evaluation of the exact closed-loop poles
(:func:`qftopt.evaluate.response.transfer_functions`) for every live start: a few step lengths
along the projected gradient, each with its forward differences. The step lengths come from
the estimated distance to the stability boundary (``1/|∇ψ|`` for the surrogate ``ψ = −log h``,
``−α/|∇α|`` for the abscissa ``α``; the Newton step on ``h`` or on ``α``); a start whose
estimate exceeds the box (:data:`REACH`) or that stops improving is dropped, and every
:data:`HALVING` iterates only the half nearest a crossing go on. The search stops at the first
evaluation with a pole clearly right of the axis (:func:`clearance`); those members are
returned for the stability check to judge and report like any other.

Closed loops with a delay (no finite pole list) and specs over measured data are not
searched: the Nyquist count judges their sampled members only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from qftopt.common.sobol_table import unit_points
from qftopt.errors import SpecError
from qftopt.evaluate.response import transfer_functions
from qftopt.expressions.zpk import NotRational
from qftopt.spec import members as mem
from qftopt.spec.members import Family
from qftopt.spec.format import Spec
from qftopt.verify.stability import AXIS_RTOL

LEAST_STABLE = 2
"""Sampled members the search starts from, by the abscissa and again by the surrogate."""

NEAREST = 4
"""Sampled members the search starts from, nearest a crossing as their neighbours estimate it,
by the abscissa and again by the surrogate."""

NEIGHBOURS = 8
"""Nearest sampled members that estimate a member's distance to a crossing."""

SOBOL_POINTS = 16
"""Scrambled Sobol' starts per scenario (a power of 2 keeps the set balanced)."""

ITERATIONS = 16
"""Batched evaluations after the starts', at most."""

HALVING = 2
"""Every this many iterates, only the half of the live starts nearest a crossing go on."""

REACH = 1.0
"""A start whose estimated distance to the stability boundary exceeds this (unit box
coordinates: the width of the box) is dropped."""

STEPS = (0.25, 1.0, 2.0)
"""Trial step lengths, in estimated distances to the boundary (2: past it, into the pocket)."""

STEP = 1e-6
"""Forward-difference step in unit box coordinates."""

SEPARATION = 0.15
"""Sampled starts are at least this far apart (unit box coordinates, largest coordinate)."""

DISTINCT = 1e-4
"""Members the search ends on closer than this (unit box coordinates) count as one."""

ORIGIN = "instability search"
"""The ``origin`` of the members the search adds."""


@dataclass
class InstabilitySearch:
    """What the instability search did.

    Attributes
    ----------
    searched : bool
        Whether it ran (``reason`` says why not).
    starts : int
        Starts of the local ascent: least stable sampled members and Sobol' points.
    sobol_points : int
        Of ``starts``, the scrambled Sobol' points (all scenarios).
    evaluated : int
        Members it evaluated (starts, trial steps and their forward differences).
    max_real_pole : float
        The largest closed-loop pole real part it reached (1/s); ``-inf`` if it did not run.
    unstable_found : int
        Members it found with a pole clearly right of the axis (added to the checked members).
    reason : str
    members : list of Family
        The unstable members found, one-member families (not in :meth:`to_dict`).
    """

    searched: bool = False
    starts: int = 0
    sobol_points: int = 0
    evaluated: int = 0
    max_real_pole: float = float("-inf")
    unstable_found: int = 0
    reason: str = ""
    members: list = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        """Plain data (the ``instability_search`` of the JSON report), without the members."""
        return {"searched": self.searched, "starts": self.starts, "sobol_points": self.sobol_points,
                "evaluated": self.evaluated, "max_real_pole": self.max_real_pole,
                "unstable_found": self.unstable_found, "reason": self.reason}


def abscissa(tfs: dict, n: int) -> np.ndarray:
    """Per member, the largest real part of any pole of the exact forms ``tfs`` (1/s).

    Parameters
    ----------
    tfs : dict
        Name → :class:`~qftopt.expressions.zpk.Zpk` of ``n`` members (``nan``-padded poles).
    n : int

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``; ``-inf`` for a member without poles.
    """
    return _largest_over_poles(tfs, n, lambda poles: poles.real)


def clearance(tfs: dict, n: int) -> np.ndarray:
    """Per member, how far its rightmost pole lies clearly right of the imaginary axis:
    ``max(Re λ − AXIS_RTOL·max(|λ|, 1))`` over the poles of ``tfs`` (1/s), with the stability
    check's on-axis tolerance (:data:`~qftopt.verify.stability.AXIS_RTOL`).

    The search counts a member unstable only where this is positive: a pole computed at
    ``Re = 0`` is where a stable pole tends to the axis as a parameter tends to a face of the
    box at which it cancels exactly (a pole and a zero at ``−c·p`` as ``p → 0``), not a crossing.

    Parameters
    ----------
    tfs : dict
        Name → :class:`~qftopt.expressions.zpk.Zpk` of ``n`` members.
    n : int

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``; ``-inf`` for a member without poles.
    """
    return _largest_over_poles(tfs, n, lambda poles: poles.real - AXIS_RTOL * np.maximum(np.abs(poles), 1.0))


def _largest_over_poles(tfs: dict, n: int, value) -> np.ndarray:
    """Per member, the largest ``value(poles)`` over every pole of ``tfs`` (``nan`` padding
    skipped); ``-inf`` for a member without poles."""
    out = np.full(n, -np.inf)
    for tf in tfs.values():
        poles = tf.poles
        if poles.shape[1]:
            v = value(poles)
            out = np.maximum(out, np.where(np.isnan(v), -np.inf, v).max(axis=1))
    return out


def coalescence(tfs: dict, n: int) -> np.ndarray:
    """Per member, how near a pair of poles is to crossing the axis: ``−Σ_{i<j} log(|λ_i + λ_j| /
    (|λ_i| + |λ_j|))`` over each function's poles, the largest over the functions.

    By Orlando's formula (F. R. Gantmacher, *The Theory of Matrices*, vol. 2, ch. XV §7) the
    Hurwitz determinant of order ``n − 1`` of a polynomial with roots ``λ`` is
    ``±a_0^{n-1}·∏_{i<j}(λ_i + λ_j)``: a polynomial in the coefficients, smooth where roots
    collide, zero exactly where two roots are ``λ_i = −λ_j`` (a complex pair on the axis). The
    normalizer ``∏(|λ_i| + |λ_j|)`` makes it dimensionless. A pair ``λ, λ̄`` contributes
    ``−log ζ`` (its damping ratio), and two modes ``λ_i``, ``λ_j`` contribute a term that grows
    as their frequencies meet near the axis. Pairs with a padding ``nan`` contribute nothing.

    Parameters
    ----------
    tfs : dict
        Name → :class:`~qftopt.expressions.zpk.Zpk` of ``n`` members.
    n : int

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``, ``≥ 0``; ``inf`` where a pair sums to zero; ``-inf`` without poles.
    """
    out = np.full(n, -np.inf)
    for tf in tfs.values():
        poles = tf.poles
        if poles.shape[1] < 2:
            continue
        i, j = np.triu_indices(poles.shape[1], 1)
        a, b = poles[:, i], poles[:, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = -np.log(np.abs(a + b) / (np.abs(a) + np.abs(b)))
        out = np.maximum(out, np.where(np.isnan(terms), 0.0, terms).sum(axis=1))
    return out


def _spread_best(u: np.ndarray, scenario: np.ndarray, value: np.ndarray, count: int) -> list:
    """Up to ``count`` indices of the largest finite ``value``, at least :data:`SEPARATION` apart
    within a scenario, best first."""
    chosen: list = []
    for i in np.argsort(-value, kind="stable"):
        if not np.isfinite(value[i]) or len(chosen) == count:
            break
        if all(scenario[j] != scenario[i] or np.max(np.abs(u[i] - u[j])) > SEPARATION for j in chosen):
            chosen.append(int(i))
    return chosen


def _sampled_starts(u: np.ndarray, scenario: np.ndarray, value: np.ndarray, linear: bool) -> list:
    """The :data:`LEAST_STABLE` sampled members of the largest ``value``, then the :data:`NEAREST`
    others nearest a crossing by their neighbours (:func:`_nearest_crossing`)."""
    best = _spread_best(u, scenario, value, LEAST_STABLE)
    near = np.where(np.isin(np.arange(len(u)), best), np.inf, _nearest_crossing(u, scenario, value, linear))
    return best + _spread_best(u, scenario, -near, NEAREST)


def _nearest_crossing(u: np.ndarray, scenario: np.ndarray, value: np.ndarray, linear: bool = False) -> np.ndarray:
    """Per sampled member, the distance to a crossing estimated from its neighbours alone.

    ``slope`` is the steepest rise of ``value`` to a member from its :data:`NEIGHBOURS` nearest
    members of the same scenario (unit box coordinates); the distance is ``1/slope`` for the
    surrogate (``value = −log h``), ``−value/slope`` for the abscissa (``linear``), ``inf``
    where no neighbour is lower."""
    out = np.full(len(u), np.inf)
    for name in np.unique(scenario):
        rows = np.flatnonzero(scenario == name)
        count = min(NEIGHBOURS + 1, len(rows))
        if count < 2:
            continue
        dist, idx = cKDTree(u[rows]).query(u[rows], k=count)
        with np.errstate(invalid="ignore", divide="ignore"):
            rise = (value[rows][:, None] - value[rows][idx[:, 1:]]) / dist[:, 1:]
        slope = np.max(np.where(np.isfinite(rise), rise, -np.inf), axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = (-value[rows] if linear else 1.0) / slope
        out[rows] = np.where((slope > 0) & (dist > 0), dist, np.inf)
    return out


class _Evaluator:
    """The abscissa and the surrogate of members given by unit coordinates and scenarios."""

    def __init__(self, spec: Spec, design: dict, nodes: dict):
        self.spec, self.design, self.nodes = spec, design, nodes
        self.count = 0

    def __call__(self, u: np.ndarray, scenario: np.ndarray) -> tuple:
        """The :func:`abscissa`, :func:`coalescence` and :func:`clearance` of the members."""
        self.count += len(u)
        alpha, psi, right = np.full(len(u), -np.inf), np.full(len(u), -np.inf), np.full(len(u), -np.inf)
        rows = [np.flatnonzero(scenario == name) for name in self.spec.scenario_names]
        rows = [(name, r) for name, r in zip(self.spec.scenario_names, rows) if len(r)]
        family = mem.concat([mem.from_unit(self.spec, name, u[r], ORIGIN) for name, r in rows])
        try:
            # a sampled loop's closed-loop poles are in w: Re w < 0 is |z| < 1
            forms = transfer_functions(self.spec, family, self.design, self.nodes,
                                       plane="s" if self.spec.sampled is None else "w")
        except (SpecError, NotRational, ZeroDivisionError, FloatingPointError):
            return alpha, psi, right
        order = np.concatenate([r for _, r in rows])
        alpha[order], psi[order] = abscissa(forms, len(family)), coalescence(forms, len(family))
        right[order] = clearance(forms, len(family))
        return alpha, psi, right


def sobol_starts(dimension: int, scenarios: int, seed: int) -> np.ndarray:
    """:data:`SOBOL_POINTS` scrambled Sobol' points in ``[0, 1)^dimension`` per scenario, in
    scenario order: blocks ``seed·scenarios``, ``seed·scenarios + 1``, … of
    :data:`SOBOL_POINTS` points each of one scrambled sequence
    (:func:`qftopt.common.sobol_table.unit_points`, stored for small seeds, so a check need not
    import ``scipy.stats``). Each block of a power of two points is balanced on its own.

    Returns
    -------
    numpy.ndarray
        Shape ``(scenarios·SOBOL_POINTS, dimension)``.
    """
    first = max(int(seed), 0) * scenarios * SOBOL_POINTS
    return unit_points(dimension, first + scenarios * SOBOL_POINTS, 0)[first:]


def search_instability(spec: Spec, family: Family, design: dict, nodes: dict, tfs: dict,
                       seed: int = 0) -> InstabilitySearch:
    """Search the continuous box for an unstable member (see the module's description).

    Parameters
    ----------
    spec : Spec
    family : Family
        The sampled members.
    design : dict
    nodes : dict
        Closed-loop function name → expression (the functions the specs use).
    tfs : dict
        Their exact forms for ``family`` (``None`` for a delayed closed loop).
    seed : int
        Scrambling seed of the Sobol' starts.

    Returns
    -------
    InstabilitySearch
        ``members`` holds the unstable members found (a list of one-member families).
    """
    out = InstabilitySearch()
    names = [name for name, tf in tfs.items() if tf is not None]
    if not spec.uncertain:
        out.reason = "no uncertain parameter"
        return out
    if spec.measured:
        out.reason = "measured data: the Nyquist count judges the sampled members"
        return out
    if not names:
        out.reason = "delayed closed loops: the Nyquist count judges the sampled members"
        return out
    rational = {name: tfs[name] for name in names}
    alpha0 = abscissa(rational, len(family))
    if np.any(alpha0 >= 0):
        out.reason = "sampled members are already unstable"
        return out
    if not np.isfinite(alpha0).any():
        out.reason = "the closed loops have no poles"
        return out
    evaluate = _Evaluator(spec, design, {name: nodes[name] for name in names})
    u0, s0 = mem.unit_coordinates(spec, family), family.scenario.astype(object)
    by_alpha = _sampled_starts(u0, s0, alpha0, linear=True)
    by_psi = _sampled_starts(u0, s0, coalescence(rational, len(family)), linear=False)
    k = u0.shape[1]
    sobol = sobol_starts(k, len(spec.scenario_names), seed)
    x = np.concatenate([u0[by_alpha], u0[by_psi], sobol])
    scenario = np.concatenate([s0[by_alpha], s0[by_psi],
                               np.repeat(np.array(spec.scenario_names, dtype=object), SOBOL_POINTS)])
    ascent = _Ascent(evaluate, x, scenario, surrogate=np.arange(len(x)) >= len(by_alpha))
    ascent.run()
    out.searched, out.starts, out.sobol_points = True, len(x), len(sobol)
    out.evaluated = evaluate.count
    out.max_real_pole = max(float(np.max(alpha0)), ascent.best)
    found: list = []
    for name, u in ascent.unstable:
        if not any(s == name and np.allclose(u, v, rtol=0, atol=DISTINCT) for s, v in found):
            found.append((name, u))
            out.members.append(mem.from_unit(spec, name, u[None, :], ORIGIN))
    out.unstable_found = len(out.members)
    return out


class _Ascent:
    """The batched ascent of every start at once (one evaluation per iterate).

    Rows with ``surrogate`` ascend :func:`coalescence`, the others :func:`abscissa`.
    """

    def __init__(self, evaluate: _Evaluator, x: np.ndarray, scenario: np.ndarray, surrogate: np.ndarray):
        self.evaluate, self.x, self.scenario, self.surrogate = evaluate, x.copy(), scenario, surrogate
        self.best = float("-inf")
        self.unstable: list = []  # (scenario, unit coordinates) of members with a pole right of the axis

    def _measure(self, points: np.ndarray, rows: np.ndarray) -> tuple:
        """Objective and forward-difference gradient at ``points`` (shape ``(rows, c, k)``)."""
        m, c, k = points.shape
        steps = np.where(points + STEP <= 1.0, STEP, -STEP)  # stay inside the box
        batch = np.concatenate([points[:, :, None, :], points[:, :, None, :] + steps[:, :, :, None] * np.eye(k)],
                               axis=2)
        alpha, psi, right = self.evaluate(batch.reshape(-1, k), np.repeat(self.scenario[rows], c * (k + 1)))
        alpha, psi = alpha.reshape(m, c, k + 1), psi.reshape(m, c, k + 1)
        self._record(alpha, right.reshape(m, -1), batch, rows)
        f = np.where(self.surrogate[rows, None, None], psi, alpha)
        f = np.where(np.isnan(f), -np.inf, f)
        with np.errstate(invalid="ignore"):
            grad = (f[:, :, 1:] - f[:, :, :1]) / steps
        return f[:, :, 0], np.where(np.isfinite(grad), grad, 0.0)

    def _record(self, alpha: np.ndarray, right: np.ndarray, batch: np.ndarray, rows: np.ndarray) -> None:
        """Keep the largest abscissa, and per row the point evaluated with a pole clearly right of
        the axis (:func:`clearance`), the farthest, if any."""
        self.best = max(self.best, float(np.max(alpha)) if alpha.size else -np.inf)
        pts = batch.reshape(len(rows), -1, batch.shape[-1])
        for r in np.flatnonzero(np.max(right, axis=1) > 0):
            self.unstable.append((self.scenario[rows[r]], np.clip(pts[r, int(np.argmax(right[r]))], 0.0, 1.0)))

    def _distance(self, f: np.ndarray, grad: np.ndarray, rows: np.ndarray) -> tuple:
        """Projected ascent direction and the estimated distance to the stability boundary."""
        x = self.x[rows]
        free = ~(((x <= 0.0) & (grad < 0)) | ((x >= 1.0) & (grad > 0)))
        d = np.where(free, grad, 0.0)
        norm = np.linalg.norm(d, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = np.where(self.surrogate[rows], 1.0 / norm, -f / norm)
            direction = d / norm[:, None]
        return direction, np.where(np.isfinite(dist) & (dist > 0), dist, np.inf)

    def run(self) -> None:
        """Ascend until a pole right of the axis is found, no start is left, or :data:`ITERATIONS`."""
        n = len(self.x)
        rows = np.arange(n)
        f, grad = self._measure(self.x[:, None, :], rows)
        f, grad = f[:, 0], grad[:, 0]
        scale = np.ones(n)
        live = np.ones(n, dtype=bool)
        factors = np.asarray(STEPS)
        for it in range(ITERATIONS):
            if self.unstable:
                return
            rows = np.flatnonzero(live)
            direction, dist = self._distance(f[rows], grad[rows], rows)
            keep = dist <= REACH
            if it and it % HALVING == 0 and keep.sum() > 1:
                order = np.argsort(np.where(keep, dist, np.inf), kind="stable")[: int(np.ceil(keep.sum() / 2))]
                keep = np.isin(np.arange(len(rows)), order)
            live[rows[~keep]] = False
            rows, direction, dist = rows[keep], direction[keep], dist[keep]
            if not len(rows):
                return
            lengths = np.minimum(dist * scale[rows], 0.5)[:, None] * factors
            trial = np.clip(self.x[rows][:, None, :] + lengths[:, :, None] * direction[:, None, :], 0.0, 1.0)
            ft, gt = self._measure(trial, rows)
            j = np.argmax(ft, axis=1)
            pick = np.arange(len(rows))
            better = ft[pick, j] > f[rows]
            self.x[rows] = np.where(better[:, None], trial[pick, j], self.x[rows])
            grad[rows] = np.where(better[:, None], gt[pick, j], grad[rows])
            f[rows] = np.where(better, ft[pick, j], f[rows])
            scale[rows] = np.where(better, np.minimum(1.0, 2.0 * scale[rows]), scale[rows] / 16.0)
            live[rows[scale[rows] < 1e-6]] = False
