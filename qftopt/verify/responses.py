"""The checker's judgement of the response kinds (``margins``, ``step``) of one design.

For every checked member:

- ``margins``: every gain and phase crossover of ``loop.L`` from its exact zero/pole/gain form
  (:func:`qftopt.verify.margins.member_margins`: the dense grid, then root finding on
  ``log ω``; a factor delay included), each requirement judged on the crossing nearest the
  critical point;
- ``step``: the exact unit step response (:mod:`qftopt.evaluate.steps`: matrix exponentials of
  a cascade realization, exact propagation on a uniform grid of :data:`GRID_POINTS` points over
  the horizon), each requirement's worst time refined between grid points with a bounded 1-D
  search on the exact response, the rise time's 10 % and 90 % crossings by root finding. A
  closed loop with a delay inside is judged on its Padé models
  (:data:`qftopt.evaluate.steps.PADE_ORDERS`): the higher order's response, every margin
  lowered by the largest difference between the two (the error estimate, reported).

Each requirement reports its worst member, where (rad/s or s), its margin in its own unit and
the member's value; the critical points (member, frequency or time) of each NLP channel go to
the exchange. No CasADi.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from qftopt.errors import SpecError
from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.evaluate.steps import GRID_POINTS, PADE_ORDERS, StepResponses
from qftopt.expressions.zpk import NotRational
from qftopt.kinds import kind_of
from qftopt.kinds.margins import MARGINS
from qftopt.kinds.step import RISE_HIGH, RISE_LOW
from qftopt.verify.margins import member_margins

CRITICAL_MEMBERS = 4
"""Members per requirement whose worst points are refined and given to the exchange."""

HORIZON_DECAY = 12.0
"""Without a horizon from the entry: this many time constants of the slowest closed-loop pole
of the checked members (the response is then within about e^-12 ≈ 6e-6 of its final value)."""


@dataclass
class RequirementResult:
    """One requirement of a response spec, judged over the checked members.

    Attributes
    ----------
    name : str
        Its key (``phase_margin_deg``, ``overshoot``, ...).
    meaning : str
    limit : float
        What the spec asks, in ``unit``.
    unit : str
        ``deg``, ``dB``, ``s`` or ``""`` (a value of the response, per unit step).
    margin : float
        The worst member's margin: degrees or dB (margins), a value of the response (step).
    margin_unit : str
    met : bool
        ``margin ≥ −tolerance`` (the checker's tolerance of that unit).
    value : float
        The worst member's own figure: its phase or gain margin, its overshoot (fraction),
        peak, settling time (s), rise time (s) or final value.
    where : float
        Frequency (rad/s) or time (s) of the worst point.
    where_unit : str
    member : dict
    scaled_margin : float
        The margin in the NLP's units (dB for margins, percent of the reference for steps).
    tolerance : float
        The checker's tolerance for it, in ``margin_unit``.
    """

    name: str
    meaning: str
    limit: float
    unit: str
    margin: float
    margin_unit: str
    met: bool
    value: float
    where: float
    where_unit: str
    member: dict
    scaled_margin: float
    tolerance: float = 0.0


@dataclass
class ResponseCritical:
    """A point of an NLP channel the exchange may add.

    Attributes
    ----------
    channel : str
    point : float
        Frequency (rad/s) or time (s).
    member : dict
    scaled_margin : float
        The requirement's margin there in the NLP's units.
    """

    channel: str
    point: float
    member: dict
    scaled_margin: float


@dataclass
class ResponseResult:
    """The checker's finding for one spec of a response kind.

    Attributes
    ----------
    name, label, kind : str
    met : bool
        Every requirement met.
    requirements : list of RequirementResult
    critical : list of ResponseCritical
        For the exchange, worst first.
    horizon : float or None
        The time range judged, s (step).
    error_estimate : float
        The Padé error estimate of a delayed closed loop (0 when exact), per unit step.
    note : str
    """

    name: str
    label: str
    kind: str
    met: bool
    requirements: list = field(default_factory=list)
    critical: list = field(default_factory=list)
    horizon: float | None = None
    error_estimate: float = 0.0
    note: str = ""

    @property
    def worst(self) -> RequirementResult | None:
        """The requirement with the smallest scaled margin."""
        return min(self.requirements, key=lambda r: r.scaled_margin, default=None)


def judge_responses(spec, design: dict, family, describe, settings) -> list:
    """:class:`ResponseResult` of every response spec of ``spec`` at ``design`` over ``family``.

    Parameters
    ----------
    spec : Spec
    design : dict
    family : Family
    describe : callable
        Member index → dict.
    settings : CheckSettings
        Its ``tolerance_db``, ``tolerance_deg`` and ``tolerance_step``.
    """
    out = []
    for item in spec.responses:
        judge = _judge_margins if kind_of(item) is MARGINS else _judge_step
        out.append(judge(spec, item, design, family, describe, settings))
    return out


def _tolerance(settings, unit: str) -> float:
    return {"dB": settings.tolerance_db, "deg": settings.tolerance_deg}.get(unit, settings.tolerance_step)


def _worst_members(margins: np.ndarray, count: int = CRITICAL_MEMBERS) -> np.ndarray:
    order = np.argsort(np.where(np.isnan(margins), -np.inf, margins), kind="stable")
    return order[:count]


# --------------------------------------------------------------------------------------- margins


def _judge_margins(spec, item, design, family, describe, settings) -> ResponseResult:
    kind = kind_of(item)
    try:
        tf = transfer_functions(spec, family, design, {"L": item.expr})["L"]
    except NotRational:
        raise SpecError("the margins need an exact form of loop.L; it is a sum of differently delayed terms",
                        "loop.L") from None
    gm, w_gm, pm, w_pm = member_margins(tf)
    margins = kind.member_margins(item, gm, pm)
    where = {"gain_margin_db": w_gm, "phase_margin_deg": w_pm}
    value = {"gain_margin_db": gm, "phase_margin_deg": pm}
    reqs, critical = [], []
    failing: dict = {}  # member index → frequencies of its failing crossings
    for r in kind.requirements(item):
        m = margins[r.name]
        i = int(_worst_members(m, 1)[0])
        finite = bool(np.isfinite(m[i]))
        margin = float(m[i]) if finite else float("inf")
        scaled = float(kind.scaled(item, r.name, margin))
        tol = _tolerance(settings, r.unit)
        reqs.append(RequirementResult(
            r.name, r.meaning, r.limit, r.unit, margin, r.unit, bool(margin >= -tol),
            float(value[r.name][i]), float(where[r.name][i]) if finite else float("nan"), "rad/s",
            describe(i), scaled, tol))
        for j in _worst_members(m):
            if np.isfinite(m[j]) and np.isfinite(where[r.name][j]):
                scaled_j = float(kind.scaled(item, r.name, m[j]))
                critical.append(ResponseCritical("nichols", float(where[r.name][j]), describe(int(j)), scaled_j))
                if scaled_j < 0:
                    failing.setdefault(int(j), []).append(float(where[r.name][j]))
    critical += _region_minima(spec, item, design, family, describe, failing)
    critical.sort(key=lambda c: c.scaled_margin)
    return ResponseResult(item.name, item.label, item.kind, all(r.met for r in reqs), reqs, critical)


REGION_PPD = 200
"""Points per decade of the grid on which the NLP region's entries are looked for."""


def _region_minima(spec, item, design, family, describe, failing: dict) -> list:
    """Where the failing members' Nichols curves are deepest inside the NLP's exclusion diamond
    (local minima of ``D`` below 0 within a decade of their failing crossings): more points for
    the exchange, which otherwise adds one crossing per round.

    ``failing``: member index → the frequencies (rad/s) of its failing crossings.
    """
    kind = kind_of(item)
    out = []
    for i, points in failing.items():
        lo, hi = min(points) / 10.0, max(points) * 10.0
        w = np.logspace(np.log10(lo), np.log10(hi), int(REGION_PPD * np.log10(hi / lo)) + 1)
        d = kind.nichols_exact(item, nichols_family(spec, item, design, family.take([i]), w)[0])
        left, right = np.r_[np.inf, d[:-1]], np.r_[d[1:], np.inf]
        member = describe(i)
        for j in np.flatnonzero((d <= left) & (d <= right) & (d < 0)):
            out.append(ResponseCritical("nichols", float(w[j]), member, float(d[j])))
    return out


# ------------------------------------------------------------------------------------------ step


def _horizon(kind, item, tf) -> float:
    """The entry's horizon, else :data:`HORIZON_DECAY` time constants of the slowest pole."""
    h = kind.horizon(item)
    if h is not None:
        return h
    with np.errstate(invalid="ignore"):
        real = np.where(np.isnan(tf.poles), -np.inf, tf.poles.real)
    slowest = -np.max(real, axis=1) if real.shape[1] else np.full(len(tf), np.inf)
    slowest = slowest[np.isfinite(slowest) & (slowest > 0)]
    if not len(slowest):
        raise SpecError("give a horizon (s): the closed loop has no pole to take a time scale from",
                        f"{item.origin.path}.horizon")
    return float(HORIZON_DECAY / slowest.min() + np.max(tf.delay, initial=0.0))


class _Evaluation:
    """The step responses of one step spec over the members, with their exact evaluation."""

    def __init__(self, spec, item, design, family):
        self.kind = kind_of(item)
        self.item = item
        tf = transfer_functions(spec, family, design, {"f": item.expr}, rational_only=False)["f"]
        self.error_estimate = 0.0
        self.note = ""
        if tf is None:  # a delay inside the closed loop: its Padé models
            low, high = (transfer_functions(spec, family, design, {"f": item.expr}, pade_order=n)["f"]
                         for n in PADE_ORDERS)
            self.horizon = _horizon(self.kind, item, high)
            self.sr = StepResponses(high, self.horizon, GRID_POINTS)
            other = StepResponses(low, self.horizon, GRID_POINTS)
            self.error_estimate = float(np.max(np.abs(self.sr.y - other.y)))
            self.note = (f"a delay inside the closed loop: judged on its Padé model of order {PADE_ORDERS[1]}, every "
                         f"margin lowered by {self.error_estimate:.2e} (the largest difference from order "
                         f"{PADE_ORDERS[0]}, an error estimate)")
        else:
            self.horizon = _horizon(self.kind, item, tf)
            self.sr = StepResponses(tf, self.horizon, GRID_POINTS)
        self.target = np.broadcast_to(np.asarray(self.kind.target(item, self.sr.final), dtype=float),
                                      self.sr.final.shape)

    def at(self, i: int, t: float) -> float:
        return float(self.sr.at(np.array([i]), np.array([t]))[0])


def _judge_step(spec, item, design, family, describe, settings) -> ResponseResult:
    ev = _Evaluation(spec, item, design, family)
    kind, sr = ev.kind, ev.sr
    tol = _tolerance(settings, "")
    reqs, critical = [], []
    for r in kind.requirements(item):
        if r.name == "rise_time":
            res, crit = _rise(ev, r, describe)
        elif r.name == "final":
            res, crit = _final(ev, r, describe)
        else:
            res, crit = _pointwise(ev, r, describe)
        res.margin -= ev.error_estimate
        res.scaled_margin = kind.unit_scale * res.margin / float(np.max(kind.reference(ev.target), initial=1.0))
        res.met = bool(res.margin >= -tol)
        res.tolerance = tol
        reqs.append(res)
        critical += crit
    critical.sort(key=lambda c: c.scaled_margin)
    return ResponseResult(item.name, item.label, item.kind, all(r.met for r in reqs), reqs, critical, ev.horizon,
                          ev.error_estimate, ev.note)


_CHANNEL = {"overshoot": "overshoot", "peak": "peak", "settling_time": "settling", "rise_time": "rise",
            "final": "final", "upper_envelope": "upper_envelope", "lower_envelope": "lower_envelope"}


def _pointwise(ev: _Evaluation, r, describe) -> tuple:
    """A requirement that holds at every time: its worst time per member, refined."""
    kind, sr, item = ev.kind, ev.sr, ev.item
    m = kind.pointwise(item, r.name, sr.t, sr.y, ev.target)
    j = np.argmin(m, axis=1)
    per_member = m[np.arange(len(m)), j]
    best = None
    crit = []
    ref = kind.reference(ev.target)
    for i in _worst_members(per_member):
        i = int(i)
        t_best, m_best = float(sr.t[j[i]]), float(per_member[i])
        lo, hi = sr.t[max(j[i] - 1, 0)], sr.t[min(j[i] + 1, len(sr.t) - 1)]
        if hi > lo:
            def at(t, i=i):
                v = kind.pointwise(item, r.name, np.array([t]), np.array([[ev.at(i, t)]]), ev.target[i:i + 1])[0, 0]
                return float(v) if np.isfinite(v) else 1e300
            res = minimize_scalar(at, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * max(hi, 1.0)})
            if res.fun < m_best:
                t_best, m_best = float(res.x), float(res.fun)
        crit.append(ResponseCritical(_CHANNEL[r.name], t_best, describe(i),
                                     kind.unit_scale * m_best / float(ref[i])))
        if best is None or m_best < best[1]:
            best = (i, m_best, t_best)
    i, margin, t = best
    value = _figure(ev, r.name, i, t)
    return RequirementResult(r.name, r.meaning, r.limit, r.unit, margin, "", True, value, t, "s", describe(i),
                             0.0), crit


def _figure(ev: _Evaluation, name: str, i: int, t: float) -> float:
    """The member's own figure for a requirement (overshoot fraction, peak, settling time s...)."""
    sr, item, kind = ev.sr, ev.item, ev.kind
    y, target = sr.y[i], ev.target[i]
    ref, sg = float(kind.reference(target)), float(kind.sign(target))
    if name == "overshoot":
        return max(0.0, max(float(np.max(sg * (y - target))), sg * (ev.at(i, t) - target)) / ref)
    if name == "peak":
        return max(float(np.max(np.abs(y))), abs(ev.at(i, t)))
    if name == "settling_time":
        band = item.options["settling_band"] * ref
        out = np.flatnonzero(np.abs(y - target) > band)
        if not len(out):
            return 0.0
        k = int(out[-1])
        if k == len(y) - 1:
            return float("inf")
        f = lambda tt: abs(ev.at(i, tt) - target) - band  # noqa: E731
        a, b = sr.t[k], sr.t[k + 1]
        return float(brentq(f, a, b, xtol=1e-12 * max(b, 1.0))) if f(a) * f(b) < 0 else float(b)
    return float(ev.at(i, t))


def _crossing(ev: _Evaluation, i: int, level: float) -> float:
    """The first time ``σ·y`` reaches ``level`` (refined by root finding); ``inf`` if never."""
    sr = ev.sr
    sg = float(ev.kind.sign(ev.target[i]))
    above = np.flatnonzero(sg * sr.y[i] >= level)
    if not len(above):
        return float("inf")
    k = int(above[0])
    if k == 0:
        return 0.0
    f = lambda tt: sg * ev.at(i, tt) - level  # noqa: E731
    a, b = sr.t[k - 1], sr.t[k]
    return float(brentq(f, a, b, xtol=1e-13 * max(b, 1.0))) if f(a) < 0 < f(b) else float(b)


def _rise(ev: _Evaluation, r, describe) -> tuple:
    """The 10–90 % rise time: ``max σ·y`` up to ``t10 + tr`` minus 90 % of ``|target|``."""
    sr, kind = ev.sr, ev.kind
    tr = r.limit
    sg = kind.sign(ev.target)
    high = sg * ev.target
    ys = sg[:, None] * sr.y
    reached = ys >= RISE_LOW * high[:, None]
    k10 = np.where(reached.any(axis=1), np.argmax(reached, axis=1), len(sr.t) - 1)
    t10 = sr.t[k10]
    within = sr.t[None, :] <= (t10 + tr)[:, None]
    grid_margin = np.max(np.where(within, ys, -np.inf), axis=1) - RISE_HIGH * high
    best, crit = None, []
    for i in _worst_members(grid_margin):
        i = int(i)
        level = float(high[i])
        if level <= 0:
            margin, t_10, rise = -float("inf"), float("nan"), float("inf")
        else:
            t_10 = _crossing(ev, i, RISE_LOW * level)
            t_90 = _crossing(ev, i, RISE_HIGH * level)
            rise = t_90 - t_10
            end = min(t_10 + tr, sr.t[-1])
            inside = sr.t <= end
            peak = max(float(np.max(sg[i] * sr.y[i][inside], initial=-np.inf)), float(sg[i]) * ev.at(i, end))
            margin = peak - RISE_HIGH * level
        crit.append(ResponseCritical("rise", t_10 if np.isfinite(t_10) else 0.0, describe(i),
                                     kind.unit_scale * margin / max(level, 1e-300)))
        if best is None or margin < best[1]:
            best = (i, margin, t_10, rise)
    i, margin, t_10, rise = best
    return RequirementResult(r.name, r.meaning, r.limit, r.unit, margin, "", True, rise, t_10, "s", describe(i),
                             0.0), crit


def _final(ev: _Evaluation, r, describe) -> tuple:
    """The final value ``f(0)`` against ``final``."""
    m = -np.abs(ev.sr.final - r.limit)
    i = int(_worst_members(m, 1)[0])
    ref = float(ev.kind.reference(r.limit))
    crit = [ResponseCritical("final", 0.0, describe(int(j)), ev.kind.unit_scale * float(m[j]) / ref)
            for j in _worst_members(m)]
    return RequirementResult(r.name, r.meaning, r.limit, r.unit, float(m[i]), "", True, float(ev.sr.final[i]), 0.0,
                             "s", describe(i), 0.0), crit


def step_family(spec, item, design, family) -> tuple:
    """The step responses of one step spec over ``family``: ``(t, y, target, horizon)`` (views)."""
    ev = _Evaluation(spec, item, design, family)
    return ev.sr.t, ev.sr.y, ev.target, ev.horizon


def nichols_family(spec, item, design, family, omega: np.ndarray) -> np.ndarray:
    """``L(jω)`` of a margins spec over ``family`` (views), members × frequencies."""
    return frequency_response(spec, family, design, {"L": item.expr}, omega)["L"]
