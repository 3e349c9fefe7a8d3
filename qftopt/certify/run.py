"""Certification of one design: every spec's proven worst margin and robust stability.

:func:`certify` sets up one branch and bound per spec (:mod:`qftopt.certify.branch`, or
:mod:`qftopt.certify.separable` for a separable margin) and one zero exclusion per closed loop
and scenario (:mod:`qftopt.certify.stability`, :mod:`qftopt.certify.delay`), every one a
:class:`~qftopt.certify.search.Search`, kept in a :class:`CertifierState`. It runs them in
rounds: each round gathers the next batch of every open search, hands all their tasks to the
executor at once (:mod:`qftopt.certify.executor`), and gives each search its results back in
order. The budget (boxes, seconds) is checked between rounds. The answer is a
:class:`~qftopt.certify.certificate.Certificate`.

Each spec must be proven at or above a floor: ``−check.tolerance_db`` (at most
:data:`MAX_TOLERANCE_DB`), or 0 with ``strict``.

A counterexample is re-checked with the sampled checker's own numpy evaluation
(:func:`qftopt.evaluate.response.frequency_response` for a margin, the exact poles of
:func:`qftopt.evaluate.response.transfer_functions` for stability) before it is reported.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.evaluate.response import allowed_db, db, frequency_response, transfer_functions
from qftopt.kinds import kind_of
from qftopt.spec import members as mem
from qftopt.spec.format import CertifySettings, load_spec
from qftopt.common.verdicts import Status
from qftopt.certify.branch import MarginSearch
from qftopt.certify.certificate import (Certificate, Counterexample, LoopCertificate, Member, SpecCertificate,
                                        StabilityCertificate, finite_or_none, format_db)
from qftopt.certify.separable import SeparableSearch
from qftopt.certify.enclose import MarginTarget, Scope
from qftopt.certify.executor import make_executor
from qftopt.certify.polynomial import NotPolynomial, normal_form
from qftopt.certify.stability import StabilitySearch, ZeroTarget
from qftopt.certify.delay import DelayStabilitySearch, DelayTarget, quasi_form

MAX_TOLERANCE_DB = 0.1
"""The largest ``check.tolerance_db`` a certificate accepts: a certified design meets every spec
within it, so a larger one would let *certified* stand for a clear miss."""


def certification_tolerance(spec, tolerance_db: float | None = None) -> float:
    """The tolerance a certificate of ``spec`` proves every margin against (``−tolerance``).

    Parameters
    ----------
    spec : Spec
    tolerance_db : float, optional
        Instead of the spec's ``check.tolerance_db``.

    Returns
    -------
    float
        dB.

    Raises
    ------
    SpecError
        Above :data:`MAX_TOLERANCE_DB`, naming ``check.tolerance_db`` (or ``tolerance_db`` for
        one given here); for a sampled spec, which the certifier does not cover.
    """
    if getattr(spec, "sampled", None) is not None:
        raise SpecError(SAMPLED_NOTE, "sampling_time", file=spec.file)
    tol = spec.check.tolerance_db if tolerance_db is None else float(tolerance_db)
    if tol > MAX_TOLERANCE_DB:
        path = "check.tolerance_db" if tol == spec.check.tolerance_db else "tolerance_db"
        raise SpecError(f"expected a tolerance ≤ {MAX_TOLERANCE_DB:g} dB for certification (a certificate proves "
                        f"every margin ≥ −tolerance), got {tol:g} dB", path, file=spec.file)
    return tol

RESPONSES_NOT_CERTIFIED = ("the certifier does not cover the {kind!r} kind yet (no enclosures of loop crossings or "
                           "step responses): judged by the sampled checker only")


@dataclass(frozen=True)
class ClosedLoop:
    """A closed loop besides the specs' own: one only the response specs have (``L/(1 + L)``
    of a margins spec), or a multivariable loop's characteristic function; its stability is
    certified as a spec's closed loop is.

    Attributes
    ----------
    expr_name : str
    expr : Node
    """

    expr_name: str
    expr: Any


@dataclass
class LoopSearch:
    """The zero exclusion of one closed loop on one scenario.

    Attributes
    ----------
    item : SpecItem
        The first spec whose closed loop it is.
    scenario : str
    search : StabilitySearch
    """

    item: Any
    scenario: str
    search: StabilitySearch


@dataclass
class CertifierState:
    """Every search of one certification and what is known beside them (what
    :attr:`Certificate.state` keeps to resume).

    Attributes
    ----------
    design : dict
    tolerance_db : float
    strict : bool
    margin_searches : dict
        Spec name → :class:`~qftopt.certify.branch.MarginSearch` or
        :class:`~qftopt.certify.separable.SeparableSearch`.
    spec_notes : dict
        Spec name → why it is not searched (measured data).
    loops : dict
        Label (closed loop and scenario) → :class:`LoopSearch`.
    loop_notes : dict
        Label → why the closed loop is not searched.
    confirmed : set
        Labels whose counterexample was checked against the exact poles.
    notes : list of str
        Why the run stopped early, if it did.
    """

    design: dict
    tolerance_db: float
    strict: bool
    margin_searches: dict = field(default_factory=dict)
    spec_notes: dict = field(default_factory=dict)
    loops: dict = field(default_factory=dict)
    loop_notes: dict = field(default_factory=dict)
    confirmed: set = field(default_factory=set)
    notes: list = field(default_factory=list)

    @property
    def floor_db(self) -> float:
        """The margin a spec must be proven to reach: 0 when strict, else ``−tolerance``."""
        return 0.0 if self.strict else -self.tolerance_db

    def searches(self) -> list:
        """Every search (:class:`~qftopt.certify.search.Search`), the specs' first."""
        return list(self.margin_searches.values()) + [ls.search for ls in self.loops.values()]

    @property
    def boxes(self) -> int:
        """Boxes enclosed by every search so far."""
        return sum(m.boxes for m in self.margin_searches.values()) + sum(ls.search.boxes for ls in self.loops.values())


MEASURED_NOTE = "measured data: certification covers rational and delayed models only"
"""Why a spec over measured data is not certified (its answer comes at once, 0 boxes)."""

SAMPLED_NOTE = ("the certifier does not yet cover sampled loops (sampling_time): its enclosures are of "
                "continuous plants, not of their zero-order-hold equivalents; the checker's verdict on the "
                "discrete loop (sampled members) is the strongest one given")
"""Why a sampled spec is not certified (refused before any work)."""


def certify(spec: Any, design: Mapping[str, Any], settings: CertifySettings | None = None, executor=None,
            tolerance_db: float | None = None, progress=None, resume: Certificate | None = None) -> Certificate:
    """Prove (or refute) that a design meets every spec for every member and frequency.

    Parameters
    ----------
    spec : Spec or str or mapping
    design : mapping
        Tunable → value.
    settings : CertifySettings, optional
        Overrides the spec's ``certify`` section (``strict``: prove every margin ≥ 0).
    executor : str or distributed.Client, optional
        Overrides ``settings.executor`` (see :func:`qftopt.certify.executor.make_executor`).
    tolerance_db : float, optional
        A margin ≥ −tolerance is met (default: the spec's ``check.tolerance_db``); at most
        :data:`MAX_TOLERANCE_DB`.
    progress : callable, optional
        Called with a one-line string after every round.
    resume : Certificate, optional
        An undecided certificate of the same spec and design: its searches go on from where
        they stopped, with this call's budget on top of what they spent (``boxes`` and
        ``seconds`` of the answer count both).

    Returns
    -------
    Certificate

    Raises
    ------
    SpecError
        A tolerance above :data:`MAX_TOLERANCE_DB` (:func:`certification_tolerance`).
    """
    t0 = time.perf_counter()
    spec = load_spec(spec)
    settings = settings or spec.certify
    design = spec.validate_design(design)
    tol = certification_tolerance(spec, tolerance_db)
    if resume is not None and resume.state is not None:
        state = resume.state
        if state.design != design or state.tolerance_db != tol or state.strict != settings.strict:
            raise ValueError("a certificate resumes on its own design, tolerance and strictness only")
        return _run(spec, settings, executor, progress, t0 - resume.seconds, state, t0 + settings.max_seconds)
    state = CertifierState(design, tol, settings.strict)
    if spec.measured:  # nothing to search: the answer at once
        state.notes.append(MEASURED_NOTE)
    scopes = {s: Scope(spec, design, s) for s in spec.scenario_names}
    forms: dict = {}

    def form(name, node, scen):
        key = (name, scen)
        if key not in forms:
            try:
                forms[key] = normal_form(spec, design, scen, node)
            except NotPolynomial:
                forms[key] = None
        return forms[key]

    for item in spec.specs:
        if spec.measured_in(item.expr):
            state.spec_notes[item.name] = ("measured data is known at its measured frequencies only: not certified "
                                           "between them (the sampled checker judges the measured frequencies)")
            continue
        fs = {s: form(item.expr_name, item.expr, s) for s in scopes}
        # one target per tuple of scenarios the kind compares (a spread: the high and the low member's)
        kind = kind_of(item)
        targets = [MarginTarget(item, [scopes[a] for a in combo],
                                [fs[a] for a in combo] if all(fs[a] for a in combo) else None)
                   for combo in itertools.product(scopes, repeat=kind.responses)]
        if len(kind.parts) == 2:  # a separable margin: each term over one member's box
            terms = [[MarginTarget(item, [scopes[a]], [fs[a]] if fs[a] else None, part=p) for a in scopes]
                     for p in kind.parts]
            state.margin_searches[item.name] = SeparableSearch(item.name, terms, targets, gap=settings.gap_db,
                                                               floor=state.floor_db)
        else:
            state.margin_searches[item.name] = MarginSearch(item.name, targets, gap=settings.gap_db,
                                                            floor=state.floor_db)
    seen: dict = {}
    if spec.mimo is not None:  # a multivariable loop: its characteristic function χ
        stability_items = [ClosedLoop(k, v) for k, v in spec.stability_functions().items()]
    else:
        names = {it.expr_name for it in spec.specs}
        loops = [ClosedLoop(k, v) for k, v in spec.response_loops().items() if k not in names]
        stability_items = list(spec.specs) + loops
    for item in stability_items:
        for scen in scopes:
            label = f"{item.expr_name} [{scen}]" if scen else item.expr_name
            if spec.measured_in(item.expr):
                state.loop_notes[label] = "measured data: the certifier has no characteristic polynomial"
                continue
            if ex.has_delay(item.expr, spec.blocks):  # a characteristic quasi-polynomial
                try:
                    q = quasi_form(spec, design, scen, item.expr)
                except NotPolynomial as err:
                    state.loop_notes[label] = f"a delayed closed loop: {err}"
                    continue
                if (scen, q.key) not in seen:
                    seen[(scen, q.key)] = label
                    state.loops[label] = LoopSearch(item, scen, DelayStabilitySearch(DelayTarget(scopes[scen], q)))
                continue
            f = form(item.expr_name, item.expr, scen)
            key = (scen, tuple(str(c) for c in f.exact_den))
            if key in seen:
                continue
            seen[key] = label
            state.loops[label] = LoopSearch(item, scen, StabilitySearch(ZeroTarget(scopes[scen], f)))
    return _run(spec, settings, executor, progress, t0, state, t0 + settings.max_seconds)


def _run(spec, settings, executor, progress, t0, state: CertifierState, budget_end) -> Certificate:
    """The rounds of :func:`certify` on its searches (``state``), until they are decided or the
    clock passes ``budget_end`` (``settings.max_boxes`` more boxes at most); ``t0`` is when
    the certification began (its ``seconds``)."""
    ex_obj = make_executor(executor if executor is not None else settings.executor)
    boxes = state.boxes
    max_boxes = boxes + settings.max_boxes if boxes else settings.max_boxes
    try:
        while True:
            open_searches = [s for s in state.searches() if not s.done]
            if not open_searches:
                break
            if boxes >= max_boxes or time.perf_counter() > budget_end:
                break
            groups = [(s, s.tasks()) for s in open_searches]
            flat = [t for _, ts in groups for t in ts]
            results = ex_obj.run(flat)
            i = 0
            for search, ts in groups:
                search.absorb(results[i:i + len(ts)])
                i += len(ts)
            boxes = state.boxes
            if progress is not None:
                lbs = [m.lower_bound for m in state.margin_searches.values()]
                progress(f"certify: {boxes} boxes, {time.perf_counter() - t0:.1f} s, proven worst margin ≥ "
                         f"{format_db(min(lbs) if lbs else math.nan)} dB")
            stop = _decided_by_counterexample(spec, settings, state)
            if stop:
                state.notes.append(stop)
                break
    finally:
        ex_obj.close()
    cert = _answer(spec, state, boxes, time.perf_counter() - t0, ex_obj.name)
    searching = any(not s.done for s in state.searches())
    if cert.status is Status.UNDECIDED and not state.notes and searching:
        cert.state = state  # its searches can go on (certify(..., resume=cert))
    return cert


def _decided_by_counterexample(spec, settings, state: CertifierState) -> str:
    """Why the run may stop now, or ``""``: a confirmed unstable member (margins of an unstable
    loop mean nothing), or, when only a decision is asked (``gap_db`` infinite), a confirmed
    failing member of a spec."""
    for label, ls in state.loops.items():
        if ls.search.status is Status.COUNTEREXAMPLE and label not in state.confirmed:
            cx = _stability_counterexample(spec, state.design, ls)
            state.confirmed.add(label)  # not confirmed: judged in the answer, not stopped for
            if cx.pole_real is not None and cx.pole_real > 0:
                return (f"stopped at the first confirmed unstable member ({label}, closed-loop pole real part "
                        f"{cx.pole_real:+.4g} 1/s): the other searches were not finished")
    if math.isinf(settings.gap_db):
        floor = state.floor_db
        for item in spec.specs:
            m = state.margin_searches.get(item.name)
            if m is not None and m.best_ub < floor and m.best_point is not None:
                cx = _margin_counterexample(spec, state.design, item, m)
                if cx.margin_db < floor:
                    return (f"stopped at the first confirmed failing member ({item.name} {cx.margin_db:+.3f} dB): "
                            "the other searches were not finished")
    return ""


def _answer(spec, state: CertifierState, boxes: int, seconds: float, executor_name: str) -> Certificate:
    floor = state.floor_db
    specs, fractions = {}, [0.0]
    counterexamples = []
    lower = []
    for item in spec.specs:
        if item.name in state.spec_notes:
            specs[item.name] = SpecCertificate(Status.UNDECIDED, None, None, 0, reason=state.spec_notes[item.name])
            lower.append(-math.inf)
            continue
        m = state.margin_searches[item.name]
        lb = m.lower_bound
        lower.append(lb)
        entry = SpecCertificate(Status.UNDECIDED, finite_or_none(lb), finite_or_none(m.best_ub), m.boxes)
        cx = None
        if m.best_ub < floor and m.best_point is not None:
            cx = _margin_counterexample(spec, state.design, item, m)
        if cx is not None and cx.margin_db < floor:
            entry.status = Status.COUNTEREXAMPLE
            counterexamples.append(cx)
        elif lb >= floor:
            entry.status = Status.CERTIFIED
        if entry.status is Status.UNDECIDED:
            entry.left = m.left()
            fractions.append(entry.left.volume_fraction)
        specs[item.name] = entry
    for item in spec.responses:  # no enclosures of crossings or step responses yet: never certified
        specs[item.name] = SpecCertificate(Status.UNDECIDED, None, None, 0,
                                           reason=RESPONSES_NOT_CERTIFIED.format(kind=item.kind))
    loops, stab_cx = {}, []
    for label, ls in state.loops.items():
        s = ls.search
        entry = LoopCertificate(s.status if s.status is not None else Status.UNDECIDED, s.boxes, finite_or_none(s.radius),
                                reason=s.reason)
        if s.status is Status.COUNTEREXAMPLE:
            cx = _stability_counterexample(spec, state.design, ls)
            if cx.pole_real is not None and cx.pole_real > 0:
                stab_cx.append(cx)
            else:
                entry.status = Status.UNDECIDED
                entry.reason = "the exact poles do not confirm the unstable member"
        if entry.status is Status.UNDECIDED and s.status is None:
            entry.left = s.left()
            fractions.append(entry.left.volume_fraction)
        loops[label] = entry
    for label, why in state.loop_notes.items():
        loops[label] = LoopCertificate(Status.UNDECIDED, 0, reason=why)
    stability = StabilityCertificate.of(loops)
    if any(v.status is Status.COUNTEREXAMPLE for v in specs.values()) or stab_cx:
        status = Status.COUNTEREXAMPLE
    elif all(v.status is Status.CERTIFIED for v in specs.values()) and stability.status is Status.CERTIFIED:
        status = Status.CERTIFIED
    else:
        status = Status.UNDECIDED
    counterexamples.sort(key=lambda c: c.margin_db)
    cx = counterexamples[0] if counterexamples else (stab_cx[0] if stab_cx else None)
    return Certificate(status=status, worst_margin_lower_bound_db=min(lower) if lower else math.nan,
                       specs=specs, stability=stability, counterexample=cx, boxes=int(boxes), seconds=float(seconds),
                       undecided_fraction=float(max(fractions)), tolerance_db=float(state.tolerance_db),
                       executor=executor_name, notes=list(state.notes), strict=state.strict)


def _member(spec, scen: str, theta) -> tuple:
    table = {n: np.array([float(v)]) for n, v in zip(spec.uncertain, theta)}
    return mem.from_uncertain(spec, scen, table, "certify"), {n: float(v) for n, v in zip(spec.uncertain, theta)}


def _margin_counterexample(spec, design, item, m) -> Counterexample:
    """The best point of a spec's search, its margin re-evaluated by the checker's numpy path."""
    _, point = m.best_point
    target = m.best_target()
    k = target.k
    w = np.array([float(point[-1])])
    resp = []
    members = []
    for j, scope in enumerate(target.scopes):
        fam, params = _member(spec, scope.scenario, point[j * k:(j + 1) * k])
        resp.append(float(db(frequency_response(spec, fam, design, {item.expr_name: item.expr}, w)[item.expr_name])[0, 0]))
        members.append(Member(scope.scenario, params))
    kind = kind_of(item)
    margin = float(kind.margin(float(allowed_db(spec, item, w)[0]), resp))
    return Counterexample(members[0].parameters, members[0].scenario, float(w[0]), spec=item.name, margin_db=margin,
                          low_member=members[1] if kind.responses == 2 else None)


def _stability_counterexample(spec, design, ls: LoopSearch) -> Counterexample:
    """An unstable member of a zero exclusion, confirmed by the exact poles of the closed loop."""
    cx = ls.search.counterexample
    item = ls.item
    fam, params = _member(spec, ls.scenario, cx.theta)
    if cx.proved:  # a delayed loop: a root enclosed by the certifier's own interval test
        return Counterexample(params, ls.scenario, float(cx.omega), function=item.expr_name,
                              pole_real=float(cx.pole_real), pole_real_certifier=float(cx.pole_real))
    try:
        tf = transfer_functions(spec, fam, design, {item.expr_name: item.expr})[item.expr_name]
        poles = np.asarray(tf.poles)[0]
        poles = poles[np.isfinite(poles)]
        pole_real = float(np.max(poles.real)) if len(poles) else None
    except (SpecError, ValueError):
        pole_real = None
    return Counterexample(params, ls.scenario, float(cx.omega), function=item.expr_name, pole_real=pole_real,
                          pole_real_certifier=float(cx.pole_real))
