"""The independent checker: does a design meet every spec for every member?

It never imports CasADi and shares nothing with the optimizer but the spec loader and the
expression parser. For one design it

1. evaluates every spec on a dense logarithmic grid over the spec's range (default 200
   points per decade) for the design members plus seeded random members of every scenario;
2. locates every member's own worst points between grid points (:mod:`qftopt.verify.peaks`):
   its local minima on the grid, and samples about its lightly damped zeros and poles at a
   spacing of ``ζ·ω_n/4``, refined by golden-section search, so a sharp resonance of a sampled
   member is found wherever it falls between grid points; the envelope's local worst points
   are refined too (a bounded 1-D search over all members);
3. searches the continuous parameter box locally (box faces included), started from the worst
   of those points, for a worse member (vertices are not enough: in the paper's family the
   softest member has V1o = V2o, inside the volume range);
4. checks closed-loop stability of every checked member (:mod:`qftopt.verify.stability`).

The verdict is *verified* only if every worst margin is ≥ −tolerance, every member is
stable, and the two stability counts agree. A second verdict, ``design_frequency_verdict``,
judges the same members at each spec's design frequencies only (what a published QFT design
states); a design can pass it and still fail the dense check, and the report says where.
With a ``loop`` description the report also carries the worst gain and phase margins of
``L`` over the members (:mod:`qftopt.verify.margins`).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import wait as futures_wait
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from qftopt.spec import members as mem
from qftopt.spec.members import Family
from qftopt.evaluate.response import allowed_db, bound_response, db, frequency_response, transfer_functions
from qftopt.kinds import kind_of
from qftopt.expressions.zpk import NotRational, Zpk, concat as zpk_concat, magnitude_db, magnitude_extremes
from qftopt.errors import SpecError
from qftopt.spec.format import MEASURED_KEY, CheckSettings, ParameterKind, Spec, SpecItem, load_spec
from qftopt.verify.instability import InstabilitySearch, search_instability
from qftopt.verify.stability import StabilityResult, check_stability
from qftopt.verify import sampled as sampled_checks
from qftopt.common.threads import single_blas_thread
from qftopt.common.verdicts import counterexample_text
from qftopt.verify.margins import MarginResult, loop_margins
from qftopt.verify.peaks import MemberPeaks, row_magnitude_db
from qftopt.verify.responses import judge_responses

CRITICAL_POINTS = 4
"""Local worst points refined and reported per spec."""

ZPK_AGREEMENT_DB = 1e-6
"""Largest allowed gap between the exact-form and the direct evaluation, dB."""

CHUNK_ELEMENTS = 2_000_000
"""Members are evaluated on the dense grid in chunks of at most this many member × frequency
values (16 MB of float64 per array), so memory stays bounded for large families and grids."""


@dataclass
class CriticalPoint:
    """A local worst point of one spec.

    Attributes
    ----------
    omega : float
        Frequency, rad/s.
    margin_db : float
        Margin there (positive = met), dB.
    member : dict
        The member that binds (the highest ``|f|`` for upper and spread specs).
    member_low : dict or None
        For a spread spec, the member with the lowest ``|f|``.
    """

    omega: float
    margin_db: float
    member: dict
    member_low: dict | None = None


@dataclass
class SpecResult:
    """The checker's finding for one spec.

    Attributes
    ----------
    name, label, kind : str
    worst_margin_db : float
        Smallest margin found anywhere, dB (positive = met).
    omega : float
        Where, rad/s.
    member, member_low : dict
        Which member(s).
    met : bool
        ``worst_margin_db ≥ −tolerance``.
    critical : list of CriticalPoint
        Local worst points, worst first.
    design_frequencies : list of float
        The frequencies of the design-frequency verdict (rad/s): the spec's
        ``design_frequencies``, or its design grid if it lists none.
    design_frequency_margin_db : float
        Worst margin over the same members at those frequencies only, dB.
    design_frequency_omega : float
        Where, rad/s.
    design_frequency_met : bool
        ``design_frequency_margin_db ≥ −tolerance``.
    design_frequency_critical : list of CriticalPoint
        Per design frequency, the margin and the binding member(s), worst first.
    """

    name: str
    label: str
    kind: str
    worst_margin_db: float
    omega: float
    member: dict
    met: bool
    member_low: dict | None = None
    critical: list = field(default_factory=list)
    design_frequencies: list = field(default_factory=list)
    design_frequency_margin_db: float = float("nan")
    design_frequency_omega: float = float("nan")
    design_frequency_met: bool = True
    design_frequency_critical: list = field(default_factory=list)


@dataclass
class CheckReport:
    """The verdict on one design.

    Attributes
    ----------
    design : dict
        Tunable → value (SI).
    verified : bool
        All specs met within the tolerance, every member stable, stability counts agree.
    stable : bool
    specs : list of SpecResult
    stability : StabilityResult
    tolerance_db : float
    members_checked : int
    grid_points : int
        Dense grid points over all specs.
    seconds : float
    design_frequency_verdict : bool
        Every spec met (within the tolerance) at its design frequencies, for the same members;
        stability is not part of this verdict. ``verified`` is the other verdict: the dense
        range plus closed-loop stability.
    design_frequency_mode : bool
        Some spec lists explicit ``design_frequencies``.
    margins : MarginResult or None
        Worst gain and phase margins of the loop ``L`` over the members (``None`` without a
        ``loop`` description).
    certificate : object or None
        The certifier's answer (:class:`qftopt.certify.Certificate`) when asked for
        (``qftopt.check(..., certify=True)``).
    seed : int
        Seed of the random members.
    random_members : int
        Random members per scenario (0 without uncertain parameters).
    evaluation : dict
        ``zpk_gap_db``: the largest gap found between the exact zero/pole/gain forms and the
        direct evaluation (dB); ``direct``: the expressions evaluated directly everywhere
        (grid, refinement, design frequencies) because that gap exceeded
        :data:`ZPK_AGREEMENT_DB`.
    instability_search : dict
        What the instability search did (:class:`qftopt.verify.instability.InstabilitySearch`).
    responses : list of ResponseResult
        The specs of a response kind (``margins``, ``step``): :mod:`qftopt.verify.responses`.
    """

    design: dict
    verified: bool
    stable: bool
    specs: list
    stability: StabilityResult
    tolerance_db: float
    members_checked: int
    grid_points: int
    seconds: float
    design_frequency_verdict: bool = True
    design_frequency_mode: bool = False
    margins: MarginResult | None = None
    certificate: Any = None
    seed: int = 0
    random_members: int = 0
    evaluation: dict = field(default_factory=dict)
    instability_search: dict = field(default_factory=dict)
    responses: list = field(default_factory=list)

    @property
    def worst_margin_db(self) -> float:
        """The smallest margin over all specs, dB (the response specs' in the NLP's units: dB for
        margins, percent of the reference for steps; ``inf`` without specs)."""
        scaled = [r.worst.scaled_margin for r in self.responses if r.worst is not None]
        return min([s.worst_margin_db for s in self.specs] + scaled, default=float("inf"))

    def __repr__(self) -> str:
        from qftopt.common.notebook import report_repr

        return report_repr(self)

    def _repr_html_(self) -> str:
        from qftopt.common.notebook import report_html

        return report_html(self)

    @property
    def design_frequency_margin_db(self) -> float:
        """The smallest margin at the design frequencies over all specs, dB."""
        return min((s.design_frequency_margin_db for s in self.specs), default=float("inf"))

    @property
    def refuted(self) -> bool:
        """The certifier found a failing member (:attr:`certificate` status ``counterexample``)."""
        return self.certificate is not None and self.certificate.status == "counterexample"

    @property
    def verdict(self) -> str:
        """The one verdict in effect: ``CERTIFIED`` or ``COUNTEREXAMPLE`` when a certificate
        decided, else the sampled ``VERIFIED`` or ``NOT VERIFIED`` (an undecided certificate
        leaves the sampled verdict)."""
        if self.verdict_level == "certified":
            return "CERTIFIED"
        if self.refuted:
            return "COUNTEREXAMPLE"
        return "VERIFIED" if self.verified else "NOT VERIFIED"

    @property
    def verdict_level(self) -> str:
        """The strongest verdict level reached: ``"certified"`` (a proof over the continuous box
        and frequency range, :attr:`certificate`), ``"sampled"`` (verified on the sampled
        members, and no counterexample of the certifier), ``"design_frequencies"`` (met at the
        design frequencies only) or ``"none"``."""
        if self.verified and self.certificate is not None and self.certificate.status == "certified":
            return "certified"
        if self.verified and not self.refuted:
            return "sampled"
        return "design_frequencies" if self.design_frequency_verdict else "none"

    def certificate_agreement(self) -> list:
        """Per spec the certificate judged, its worst evaluated margin beside the checker's worst,
        and why they differ by more than the tolerance.

        Returns
        -------
        list of dict
            ``spec``, ``worst_evaluated_db`` (the certifier's smallest margin at a member it
            evaluated: an upper bound of the worst), ``checker_worst_db``, ``checker_omega``
            (rad/s), ``agrees`` and ``why`` (empty when they agree); none without a certificate.
        """
        out = []
        cert_specs = self.certificate.specs if self.certificate is not None else {}
        for r in self.specs:
            entry = cert_specs.get(r.name)
            if entry is None or entry.get("worst_evaluated_db") is None:
                continue
            ev = float(entry["worst_evaluated_db"])
            why = ""
            if ev > r.worst_margin_db + self.tolerance_db:
                why = (f"the certifier has not evaluated the checker's worst member ({r.worst_margin_db:+.3f} dB at "
                       f"{r.omega:.6g} rad/s): its worst evaluated is an upper bound of the worst, not the worst")
            elif ev < r.worst_margin_db - self.tolerance_db:
                why = ("the certifier evaluated a member worse than every sampled one: the sampled members miss "
                       "the worst of the box")
            out.append({"spec": r.name, "worst_evaluated_db": ev, "checker_worst_db": float(r.worst_margin_db),
                        "checker_omega": float(r.omega), "agrees": not why, "why": why})
        return out

    @property
    def sampling(self) -> str:
        """Which members the verdict judged, in words."""
        if not self.random_members:
            return f"{self.members_checked} sampled members"
        return (f"{self.members_checked} sampled members ({self.random_members} random per scenario, "
                f"seed {self.seed})")

    @property
    def verdict_summary(self) -> str:
        """The verdicts in one sentence, with where the dense check fails; a certificate's
        counterexample comes before the sampled verdict."""
        first = "met at the design frequencies" if self.design_frequency_verdict else \
            "NOT met at the design frequencies"
        if self.refuted:
            first += f"; COUNTEREXAMPLE by the certifier: {counterexample_text(self.certificate.counterexample)}"
            if self.verified:
                return (f"{first}; the {self.sampling} all pass over the dense range with closed-loop stability "
                        "(the failing member is not among them)")
        elif self.certificate is not None and self.verdict_level != "certified":
            first += f"; certification {self.certificate.status.upper()}"
        if self.verified:
            if self.verdict_level == "certified":
                return (f"{first}; VERIFIED on {self.sampling} over the dense range with closed-loop "
                        f"stability; {self.certificate.describe()}")
            return (f"{first}; VERIFIED on {self.sampling} over the dense range with closed-loop stability "
                    "(sampled, not certified)")
        why = []
        for r in self.specs:
            if not r.met:
                where = f"{r.name} fails by {r.worst_margin_db:+.3f} dB at {r.omega:.4g} rad/s"
                if r.design_frequencies and r.design_frequency_met:
                    w = np.asarray(r.design_frequencies)
                    below, above = w[w <= r.omega], w[w >= r.omega]
                    if len(below) and len(above) and below[-1] != r.omega:
                        where += f" (between the design frequencies {below[-1]:g} and {above[0]:g} rad/s)"
                    elif not len(below) or not len(above):
                        where += " (outside the design frequencies)"
                why.append(where)
        for resp in self.responses:
            why += [f"{resp.name} fails: {_requirement_failure(resp, q)}" for q in resp.requirements if not q.met]
        undecided = getattr(self.stability, "undecided_count", 0)
        if undecided:
            why.append(f"closed-loop stability undecided from the data for {undecided} members")
        if not self.stable and self.stability.unstable_count > undecided:
            why.append(f"{self.stability.unstable_count - undecided} members closed-loop unstable")
        elif not self.stability.nyquist_agrees:
            why.append("the stability counts disagree")
        return f"{first}; NOT VERIFIED on the dense range with stability: " + "; ".join(why)

    def to_dict(self) -> dict:
        """The report as plain data (the JSON of ``qftopt check``)."""
        cert, self.certificate = self.certificate, None
        try:
            out = asdict(self)
        finally:
            self.certificate = cert
        out.pop("certificate")
        if cert is not None:
            out["certificate"] = cert.to_dict()
            out["certificate"]["agreement"] = self.certificate_agreement()
        out["worst_margin_db"] = self.worst_margin_db
        out["design_frequency_margin_db"] = self.design_frequency_margin_db
        out["verdict"] = self.verdict
        out["verdict_summary"] = self.verdict_summary
        out["verdict_level"] = self.verdict_level
        return out


class _Extremes:
    """Per-frequency maximum and minimum of ``20log|f|`` over members, with the members."""

    def __init__(self, f_db: np.ndarray, offset: int = 0):
        # nan and +inf are rejected before (division by zero); -inf (|f| = 0) orders correctly.
        self.imax = np.argmax(f_db, axis=0)
        self.imin = np.argmin(f_db, axis=0)
        cols = np.arange(f_db.shape[1])
        self.fmax = f_db[self.imax, cols]
        self.fmin = f_db[self.imin, cols]
        self.imax = self.imax + offset
        self.imin = self.imin + offset

    @classmethod
    def of_zpk(cls, tf: Zpk, omega: np.ndarray, offset: int = 0, visit=None) -> "_Extremes | None":
        """The extremes of exact forms, reduced block by block; ``None`` if not finite somewhere.

        ``visit(members, block)`` sees each block of members (their indices offset)."""
        seen = None if visit is None else (lambda rows, *block: visit(rows + offset, *block))
        fmax, imax, fmin, imin, finite = magnitude_extremes(tf, omega, seen)
        if not finite:
            return None
        ext = cls.__new__(cls)
        ext.fmax, ext.fmin = fmax, fmin
        ext.imax, ext.imin = imax + offset, imin + offset
        return ext

    def merge(self, other: "_Extremes") -> "_Extremes":
        """Combine with the extremes of other members (their indices already offset)."""
        up = other.fmax > self.fmax
        down = other.fmin < self.fmin
        self.fmax = np.where(up, other.fmax, self.fmax)
        self.imax = np.where(up, other.imax, self.imax)
        self.fmin = np.where(down, other.fmin, self.fmin)
        self.imin = np.where(down, other.imin, self.imin)
        return self


class _Evaluator:
    """Worst-over-members margins of every spec at given frequencies, for one design."""

    def __init__(self, spec: Spec, design: dict):
        self.spec = spec
        self.design = design

    def bound_db(self, item: SpecItem, omega: np.ndarray) -> np.ndarray:
        """The allowed level (dB) of the item's kind: ``20log|B|``, or the allowed spread."""
        return allowed_db(self.spec, item, omega)

    def response_db(self, family: Family, omega: np.ndarray, exprs: dict) -> dict:
        """``20log|f|`` of the given expressions, shape ``(members, len(omega))``."""
        resp = frequency_response(self.spec, family, self.design, exprs, omega)
        return {k: db(v) for k, v in resp.items()}

    def extremes(self, family: Family, omega: np.ndarray, exprs: dict, offset: int = 0) -> dict:
        """Expression name → :class:`_Extremes` over the members at ``omega``."""
        return {k: _Extremes(v, offset) for k, v in self.response_db(family, omega, exprs).items()}

    @staticmethod
    def margin(item: SpecItem, bound: np.ndarray, ext: _Extremes) -> tuple:
        """Worst margin over members at each frequency, and the binding member indices."""
        return kind_of(item).worst(bound, ext.fmax, ext.fmin, ext.imax, ext.imin)

    def margin_function(self, item: SpecItem, tf, family: Family):
        """``omega → (margin, hi, lo)`` over the members: from their exact forms ``tf``, or by
        evaluating the expression directly when it has none (``tf`` is ``None``: a delayed loop
        closed)."""
        if tf is not None:
            return lambda omega: self.margin_at(item, tf, omega)

        def direct(omega):
            ext = self.extremes(family, omega, {item.expr_name: item.expr})[item.expr_name]
            return self.margin(item, self.bound_db(item, omega), ext)

        return direct

    def margin_at(self, item: SpecItem, tf, omega: np.ndarray) -> tuple:
        """:meth:`margin` of one spec at ``omega`` from the members' exact forms ``tf``."""
        ext = None
        for start, stop in _chunks(len(tf), len(omega)):
            part = _Extremes.of_zpk(_zpk_rows(tf, start, stop), omega, start)
            if part is None:
                part = _Extremes(magnitude_db(_zpk_rows(tf, start, stop), omega), start)
            ext = part if ext is None else ext.merge(part)
        return self.margin(item, self.bound_db(item, omega), ext)


def check(spec: Any, design: Mapping[str, Any], settings: CheckSettings | None = None,
          extra_members: Family | None = None) -> CheckReport:
    """Judge a design against every spec, for every member, between grid points too.

    Parameters
    ----------
    spec : Spec or str or mapping
        The problem (loaded with :func:`qftopt.load_spec` if needed).
    design : mapping
        Tunable → value (SI); fixed tunables may be omitted.
    settings : CheckSettings, optional
        Overrides the spec's ``check`` section.
    extra_members : Family, optional
        Members to check besides the design and random members.

    Returns
    -------
    CheckReport
    """
    with single_blas_thread():
        return _check(spec, design, settings, extra_members)


def _check(spec, design, settings, extra_members) -> CheckReport:
    t0 = time.perf_counter()
    spec = load_spec(spec)
    settings = settings or spec.check
    design = spec.validate_design(design)
    parts = [mem.design_members(spec)]
    rnd = mem.random_members(spec, settings.random_members, settings.seed)
    if rnd is not None:
        parts.append(rnd)
    if extra_members is not None and len(extra_members):
        parts.append(extra_members)
    family = mem.concat(parts)
    sampled = len(family)
    margin_job = None
    if "L" in spec.loop and getattr(settings, "loop_margins", True):
        # The loop margins do not depend on the rest of the check: a second thread computes
        # them for the sampled members meanwhile (numpy releases the GIL in its array loops).
        margin_job = _background().submit(_margins_of, spec, design, family)
    try:
        ev = _Evaluator(spec, design)
        grids = [item.omega.grid(settings.points_per_decade) for item in spec.specs]
        grids = [np.union1d(g, item.omega.values) if item.omega.values is not None else g
                 for g, item in zip(grids, spec.specs)]
        dense = _Dense(spec, ev, grids, settings.points_per_decade)
        dense.add(family)
        separation = 3.0 / settings.points_per_decade
        if settings.worst_case_search and spec.uncertain and not spec.measured:
            found = []
            tfs = {name: (None if None in parts else zpk_concat(parts)) for name, parts in dense.tfs.items()}
            for k, (item, (margin, hi, lo, omega)) in enumerate(zip(spec.specs, dense.margins())):
                tf = None if item.expr_name in dense.fallback else tfs[item.expr_name]
                # a start needs its member(s): a spread's low member comes from all members
                margin_at = None if kind_of(item).responses == 1 else ev.margin_function(item, tf, family)
                own = _member_points(dense.member_peaks(k), margin_at, False, separation, 2)
                seeds = _seeds(margin, hi, lo, omega, own, settings.points_per_decade)
                found.extend(_search(spec, ev, item, family, seeds, settings.points_per_decade))
            if found:
                extra = mem.concat(found)
                dense.add(extra, offset=len(family))
                family = mem.concat([family, extra])
        closed_loops = spec.stability_functions()
        own_forms = spec.mimo is not None  # a loop's characteristic function, not the specs' expressions
        if spec.sampled is not None:  # the closed-loop poles of a sampled loop are those of its w-plane forms
            closed_loops = {name: spec.sampled.characteristic[name] for name in closed_loops}
        instability = InstabilitySearch(reason="off (check.instability_search)")
        if getattr(settings, "instability_search", True):
            forms = {name: (None if None in parts else zpk_concat(parts)) for name, parts in dense.tfs.items()}
            forms.update(_response_forms(spec, family, design, closed_loops, forms))
            if own_forms:
                forms = {k: forms[k] for k in closed_loops}
            if spec.sampled is not None:
                forms = sampled_checks.forms(spec, family, design)
            instability = search_instability(spec, family, design, closed_loops, forms, seed=settings.seed)
            if instability.members:
                extra = mem.concat(instability.members)
                dense.add(extra, offset=len(family))
                family = mem.concat([family, extra])
        describe = _describer(spec, family)
        tfs = {name: (None if None in parts else zpk_concat(parts)) for name, parts in dense.tfs.items()}
        tfs.update(_response_forms(spec, family, design, closed_loops, tfs))
        # where the exact forms and the direct evaluation disagree, every magnitude is direct
        magnitude_tfs = {name: (None if name in dense.fallback else tf) for name, tf in tfs.items()}
        results = []
        for k, (item, (margin, hi, lo, omega)) in enumerate(zip(spec.specs, dense.margins())):
            margin_at = ev.margin_function(item, magnitude_tfs[item.expr_name], family)
            single = kind_of(item).responses == 1
            own = _member_points(dense.member_peaks(k), margin_at, not single, separation)
            # one response: the envelope's local minima are its members' own, found already
            covered = [p[0] for p in own] if single else []
            points = own + _envelope_points(margin_at, margin, hi, lo, omega, item.omega.data is None,
                                            covered, separation)
            results.append(_spec_result(item, _distinct(points, separation, CRITICAL_POINTS), describe,
                                        settings.tolerance_db))
        if spec.sampled is not None:
            stability = sampled_checks.check_stability(spec, family, design, describe)
        else:
            stability = check_stability(spec, family, design, closed_loops, describe,
                                        {k: tfs[k] for k in closed_loops} if own_forms else tfs)
        responses = judge_responses(spec, design, family, describe, settings)
        verified = (all(r.met for r in results) and all(r.met for r in responses) and stability.stable
                    and stability.nyquist_agrees)
        for item, r in zip(spec.specs, results):
            _design_frequency_margin(item, ev.margin_function(item, magnitude_tfs[item.expr_name], family), r,
                                     describe, settings.tolerance_db)
        margins = None
        if margin_job is not None:
            # the search's members are judged apart and merged, so the result cannot depend on timing
            margins = margin_job.result()
            if len(family) > sampled and margins is not None:
                margins = _merge_margins(margins, _margins_of(spec, design, family.take(np.arange(sampled, len(family)))))
    except BaseException:
        if margin_job is not None:  # the check failed: its margins are not wanted, and must not
            margin_job.cancel()     # run on (or warn) into the caller's next call
            futures_wait([margin_job])
        raise
    return CheckReport(
        design=design,
        verified=bool(verified),
        stable=bool(stability.stable),
        specs=results,
        stability=stability,
        tolerance_db=settings.tolerance_db,
        members_checked=len(family),
        grid_points=int(sum(len(g) for g in grids)),
        seconds=time.perf_counter() - t0,
        design_frequency_verdict=bool(all(r.design_frequency_met for r in results) and all(r.met for r in responses)),
        design_frequency_mode=any(item.design_frequencies is not None for item in spec.specs),
        margins=margins,
        seed=int(settings.seed),
        random_members=int(settings.random_members) if spec.uncertain else 0,
        evaluation={"zpk_gap_db": float(dense.zpk_gap_db), "direct": sorted(dense.fallback)},
        instability_search=instability.to_dict(),
        responses=responses,
    )


def _response_forms(spec: Spec, family: Family, design: dict, closed_loops: dict, known: dict) -> dict:
    """Exact forms of the closed loops only the response specs have (``None`` for a delayed one)."""
    missing = {k: v for k, v in closed_loops.items() if k not in known}
    return transfer_functions(spec, family, design, missing, rational_only=False) if missing else {}


def _requirement_failure(resp, q) -> str:
    """One failed requirement of a response spec, with its worst member and where."""
    unit = {"deg": "°", "dB": " dB", "s": " s", "": ""}
    where = f" at {q.where:.4g} {q.where_unit}" if np.isfinite(q.where) else ""
    return (f"{kind_of(resp).figure(q.name, q.value)} ({q.meaning}; margin {q.margin:+.4g}"
            f"{unit.get(q.margin_unit, '')}){where} for member {q.member}")


_BACKGROUND = None


def _background():
    """The background thread for the loop margins, which do not depend on the rest of a check;
    numpy releases the GIL in its array loops, so they overlap with the dense-grid work on a
    second core. (Stability in a second such thread was measured slower inside ``solve``,
    where the reference worker already uses the other core: median 3.11 s vs 2.86 s.)"""
    global _BACKGROUND
    # A forked child inherits the executor but not its threads: it makes its own.
    if _BACKGROUND is None or _BACKGROUND[0] != os.getpid():
        from concurrent.futures import ThreadPoolExecutor

        _BACKGROUND = (os.getpid(), ThreadPoolExecutor(max_workers=1, thread_name_prefix="qftopt-margins"))
    return _BACKGROUND[1]


def _margins_of(spec: Spec, design: dict, family: Family) -> MarginResult | None:
    """Worst loop margins of ``L`` over ``family`` (``None`` when ``L`` has no exact form)."""
    with single_blas_thread():
        if spec.sampled is not None:
            return sampled_checks.margins(spec, family, design, _describer(spec, family))
        try:
            tf_loop = transfer_functions(spec, family, design, {"L": spec.loop["L"]})["L"]
        except NotRational:
            return None  # L is a sum of differently delayed terms: no margins from an exact form
        return loop_margins(tf_loop, spec.loop_text["L"], _describer(spec, family))


def _merge_margins(a: MarginResult, b: MarginResult) -> MarginResult:
    """The worst loop margins over two disjoint sets of members (``a`` on ties)."""
    g = a if abs(a.gain_margin_db) <= abs(b.gain_margin_db) else b
    p = a if abs(a.phase_margin_deg) <= abs(b.phase_margin_deg) else b
    return MarginResult(
        loop=a.loop,
        gain_margin_db=g.gain_margin_db, gain_margin_omega=g.gain_margin_omega,
        gain_margin_member=g.gain_margin_member,
        phase_margin_deg=p.phase_margin_deg, phase_margin_omega=p.phase_margin_omega,
        phase_margin_member=p.phase_margin_member,
        members=a.members + b.members,
    )


def _design_frequency_margin(item: SpecItem, margin_at, result: SpecResult, describe, tol: float) -> None:
    """Fill in the design-frequency view of one spec: the same members, its design frequencies only.

    ``margin_at(omega)`` gives the worst margin over the members at ``omega`` and the binding
    members (:meth:`_Evaluator.margin_at`)."""
    w = np.asarray(item.design_frequencies if item.design_frequencies is not None else item.omega.grid(),
                   dtype=float)
    margin, hi, lo = margin_at(w)
    i = int(np.argmin(margin))
    order = np.argsort(margin, kind="stable")
    result.design_frequency_critical = [
        CriticalPoint(float(w[j]), float(margin[j]), describe(int(hi[j])),
                      describe(int(lo[j])) if lo is not None else None) for j in order]
    result.design_frequencies = [float(x) for x in w]
    result.design_frequency_margin_db = float(margin[i])
    result.design_frequency_omega = float(w[i])
    result.design_frequency_met = bool(margin[i] >= -tol)


def _describer(spec: Spec, family: Family):
    keys = spec.uncertain + [p.name for p in spec.parameters.values() if p.kind is ParameterKind.DERIVED]

    def describe(i: int) -> dict:
        out = family.member(i, keys)
        if spec.measured_labels:
            out["measured"] = spec.measured_labels[int(family.values[MEASURED_KEY][i])]
        out["origin"] = str(family.origin[i])
        return out

    return describe


def _require_finite(spec: Spec, name: str, f_db: np.ndarray, omega: np.ndarray, family: Family) -> None:
    bad = np.isnan(f_db) | (f_db == np.inf)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        k = next(n for n, it in enumerate(spec.specs) if it.expr_name == name)
        member = family.member(int(i), spec.uncertain)
        raise SpecError(f"{name} is not finite at {omega[j]:.6g} rad/s for member {member} "
                        "(division by zero at a sampled point?)", f"specs[{k}].expr")


def _chunks(n: int, m: int) -> list:
    """``(start, stop)`` member ranges with at most :data:`CHUNK_ELEMENTS` ``members × m`` values each."""
    step = max(1, CHUNK_ELEMENTS // max(m, 1))
    return [(a, min(n, a + step)) for a in range(0, n, step)]


def _zpk_rows(tf: Zpk, start: int, stop: int) -> Zpk:
    """Members ``start:stop`` of a batched exact form (``tf`` itself for all of them, so that
    its cached root layouts serve repeated evaluations, e.g. the refinement's)."""
    if start == 0 and stop >= len(tf):
        return tf
    return tf.take(slice(start, stop))


class _Dense:
    """Worst margins of every spec on its dense grid, accumulated over batches of members, and
    each member's own local worst points (:mod:`qftopt.verify.peaks`)."""

    def __init__(self, spec: Spec, ev: _Evaluator, grids: list, points_per_decade: int):
        self.spec, self.ev, self.grids = spec, ev, grids
        self.union: dict = {}
        for item, g in zip(spec.specs, grids):
            self.union[item.expr_name] = np.union1d(self.union.get(item.expr_name, g), g)
        self.ext: dict = {}
        self.tfs: dict = {}
        self.families: list = []
        self._joined: dict = {}
        self.zpk_gap_db = 0.0
        self.fallback: set = set()  # expressions evaluated directly everywhere (grid, refinement, design ω)
        # per spec, its members' own minima; none over measured data (known at its frequencies only)
        self.peaks = [MemberPeaks(kind_of(item), g, ev.bound_db(item, g), points_per_decade,
                                  np.searchsorted(self.union[item.expr_name], g))
                      if item.omega.data is None else None for item, g in zip(spec.specs, grids)]
        self.columns: dict = {}  # expression → the indices of the specs on it with member minima
        for k, item in enumerate(spec.specs):
            if self.peaks[k] is not None:
                self.columns.setdefault(item.expr_name, []).append(k)

    def _visitor(self, name: str):
        """``visit(members, f_db, f_max, f_min)`` on the union grid of ``name``: each spec's
        member minima (:meth:`MemberPeaks.visit_grid`)."""
        targets = self.columns.get(name)
        if not targets:
            return None

        def visit(members, f_db, f_max, f_min):
            for k in targets:
                self.peaks[k].visit_grid(members, f_db, f_max, f_min)

        return visit

    def _joined_forms(self, name: str):
        """The exact forms of every member so far (``None`` without one), and all members."""
        key = (name, len(self.families))
        if key not in self._joined:
            parts = self.tfs[name]
            tf = None if None in parts else (parts[0] if len(parts) == 1 else zpk_concat(parts))
            fam = self.families[0] if len(self.families) == 1 else mem.concat(self.families)
            self._joined = {k: v for k, v in self._joined.items() if k[0] != name}
            self._joined[key] = (tf, fam)
        return self._joined[key]

    def responses(self, name: str):
        """``responses(members, omega)``: ``20·log10|f|`` of global members at their own
        frequencies, from the exact forms (or directly, as the grid was evaluated)."""
        tf, fam = self._joined_forms(name)
        expr = next(item.expr for item in self.spec.specs if item.expr_name == name)
        if tf is not None and name not in self.fallback:
            return lambda members, omega: row_magnitude_db(tf, members, omega)

        def direct(members, omega):
            if not len(members):
                return np.zeros(0)
            f = self.ev.response_db(fam.take(members), np.asarray(omega, dtype=float)[:, None], {name: expr})
            return f[name][:, 0]

        return direct

    def envelope(self, name: str):
        """``envelope(extreme, omega)``: the dense grid's largest (``"max"``) or smallest
        (``"min"``) ``20·log10|f|`` over members, interpolated in ``log ω``."""
        logw = np.log10(self.union[name])
        e = self.ext[name]

        def at(extreme, omega):
            values = e.fmax if extreme == "max" else e.fmin
            return np.interp(np.log10(omega), logw, values)

        return at

    def member_peaks(self, k: int) -> "MemberPeaks | None":
        """Spec ``k``'s member minima, with the ones sampled since the last call refined."""
        peaks = self.peaks[k]
        if peaks is not None:
            item = self.spec.specs[k]
            peaks.refine(self.responses(item.expr_name), lambda w: self.ev.bound_db(item, w),
                         self.envelope(item.expr_name))
        return peaks

    def add(self, family: Family, offset: int = 0) -> None:
        """Evaluate more members and fold them into the extremes.

        The dense grid is evaluated from the exact zero/pole/gain forms (fast, real arithmetic);
        the direct expression evaluation on every 8th grid point must agree with it, or the
        direct values are used on the whole grid, for these members and every later batch
        (:attr:`fallback`; the refinement and the design-frequency verdict use them too).
        """
        exprs = {}
        for item in self.spec.specs:
            exprs.setdefault(item.expr_name, item.expr)
        tfs = transfer_functions(self.spec, family, self.ev.design, exprs, rational_only=False)  # roots: small
        for name, tf in tfs.items():
            self.tfs.setdefault(name, []).append(tf)
        self.families.append(family)
        n = len(family)
        gaps = self._agreement_gaps(family, exprs, tfs)
        for name, omega in self.union.items():
            tf = tfs[name]
            chunks = _chunks(n, len(omega))
            gap = gaps.get(name, 0.0)
            self.zpk_gap_db = max(self.zpk_gap_db, gap)
            use_direct = tf is None or name in self.fallback or not gap <= ZPK_AGREEMENT_DB
            if use_direct and tf is not None:
                self.fallback.add(name)
            visit = self._visitor(name)
            # pass 2: the dense grid, chunk by chunk, folded into the per-frequency extremes
            for start, stop in chunks:
                sub = family.take(np.arange(start, stop))
                if use_direct:
                    f_db = self.ev.response_db(sub, omega, {name: exprs[name]})[name]
                    _require_finite(self.spec, name, f_db, omega, sub)
                    ext = _Extremes(f_db, offset + start)
                    if visit is not None:
                        visit(np.arange(offset + start, offset + stop), f_db, f_db.max(axis=0), f_db.min(axis=0))
                else:
                    ext = _Extremes.of_zpk(_zpk_rows(tf, start, stop), omega, offset + start, visit)
                    if ext is None:  # not finite somewhere: find where, for the message
                        f_db = magnitude_db(_zpk_rows(tf, start, stop), omega)
                        _require_finite(self.spec, name, f_db, omega, sub)
                        ext = _Extremes(f_db, offset + start)
                self.ext[name] = ext if name not in self.ext else self.ext[name].merge(ext)
            for k in self.columns.get(name, ()):
                if tf is not None:  # lightly damped roots from the exact forms
                    item = self.spec.specs[k]
                    self.peaks[k].add_windows(tf, offset, self.responses(name),
                                              lambda w, item=item: self.ev.bound_db(item, w))
        for item, omega in zip(self.spec.specs, self.grids):
            for key, node in zip(kind_of(item).bound_keys, kind_of(item).bound_nodes(item)):
                if node is not None:
                    b = db(bound_response(self.spec, node, omega))
                    bad = np.isnan(b) | np.isinf(b)
                    if bad.any():
                        raise SpecError(f"the bound is not finite and nonzero at {omega[bad][0]:.6g} rad/s "
                                        "(a pole or zero on the jω axis inside the range?)", item.origin.key_path(key))

    def _agreement_gaps(self, family: Family, exprs: dict, tfs: dict) -> dict:
        """Per expression, the largest |direct − exact form| (dB) over every member at every 8th
        point of its grid (the probe deciding the fallback for all members).

        Expressions on the same grid are evaluated directly in one call, so the blocks they
        share (``1 + LO + LI`` of ``T`` and ``TD``) are computed once.
        """
        grids: dict = {}
        for name, omega in self.union.items():
            if tfs[name] is not None:
                grids.setdefault(omega.tobytes(), (omega, []))[1].append(name)
        gaps = {}
        for omega, names in grids.values():
            probe = np.unique(np.r_[np.arange(0, len(omega), 8), len(omega) - 1])
            gap = dict.fromkeys(names, 0.0)
            for start, stop in _chunks(len(family), len(omega)):
                sub = family.take(np.arange(start, stop))
                direct = self.ev.response_db(sub, omega[probe], {name: exprs[name] for name in names})
                for name in names:
                    _require_finite(self.spec, name, direct[name], omega[probe], sub)
                    exact = magnitude_db(_zpk_rows(tfs[name], start, stop), omega[probe])
                    with np.errstate(invalid="ignore"):  # -inf - -inf: |f| = 0 both ways, no gap
                        g = np.where(direct[name] == exact, 0.0, np.abs(direct[name] - exact))
                    if g.size:
                        gap[name] = max(gap[name], float(np.max(np.where(np.isfinite(g), g, np.inf))))
            gaps.update(gap)
        return gaps

    def margins(self) -> list:
        """Per spec: (margin, binding member, low member or None, grid)."""
        out = []
        for item, omega in zip(self.spec.specs, self.grids):
            full = self.union[item.expr_name]
            idx = np.searchsorted(full, omega)
            e = self.ext[item.expr_name]
            sub = _Extremes.__new__(_Extremes)
            sub.fmax, sub.imax, sub.fmin, sub.imin = e.fmax[idx], e.imax[idx], e.fmin[idx], e.imin[idx]
            margin, hi, lo = self.ev.margin(item, self.ev.bound_db(item, omega), sub)
            out.append((margin, hi, lo, omega))
        return out


def _local_minima(margin: np.ndarray, count: int) -> list[int]:
    """Indices of the ``count`` lowest local minima, worst first, at least a few points apart."""
    m = np.where(np.isnan(margin), -np.inf, margin)
    left = np.r_[np.inf, m[:-1]]
    right = np.r_[m[1:], np.inf]
    idx = np.where((m <= left) & (m <= right))[0]
    idx = idx[np.argsort(m[idx], kind="stable")]
    chosen: list[int] = []
    for i in idx:
        if all(abs(int(i) - j) > 3 for j in chosen):
            chosen.append(int(i))
        if len(chosen) == count:
            break
    return chosen


def _polish(margin_at, w: float, a: float, b: float) -> tuple:
    """The bounded 1-D minimum of ``margin_at`` over ``log10 ω ∈ [a, b]`` from ``ω = w``:
    ``(ω, margin, hi, lo)``, the start's own values when the search finds nothing lower."""
    m0, h0, l0 = margin_at(np.array([w]))
    best = (float(w), float(m0[0]), int(h0[0]), None if l0 is None else int(l0[0]))
    if b > a:
        def at(logw: float) -> float:
            return float(margin_at(np.array([10.0 ** logw]))[0][0])

        res = minimize_scalar(at, bounds=(a, b), method="bounded", options={"xatol": 1e-7})
        if res.fun < best[1]:
            x = np.array([10.0 ** res.x])
            mm, hh, ll = margin_at(x)
            best = (float(x[0]), float(mm[0]), int(hh[0]), None if ll is None else int(ll[0]))
    return best


def _envelope_points(margin_at, margin, hi, lo, omega, between: bool = True, covered=(),
                     separation: float = 0.0) -> list:
    """The envelope's local worst grid points, each refined between its neighbours:
    ``[(ω, margin, hi, lo), ...]``; none within ``separation`` decades of a ``covered`` frequency.

    ``margin_at(omega)`` as in :func:`_design_frequency_margin`. Without ``between`` (a spec
    over measured data, known at its frequencies only) the grid's points are the result."""
    points = []
    for i in _local_minima(margin, CRITICAL_POINTS):
        if any(abs(np.log10(omega[i]) - np.log10(w)) <= separation for w in covered):
            continue
        if between and 0 < i < len(omega) - 1:
            points.append(_polish(margin_at, omega[i], np.log10(omega[i - 1]), np.log10(omega[i + 1])))
        else:
            points.append((float(omega[i]), float(margin[i]), int(hi[i]), None if lo is None else int(lo[i])))
    return points


def _member_points(peaks, margin_at, polish: bool, separation: float, count: int = CRITICAL_POINTS) -> list:
    """The members' own worst points (:class:`~qftopt.verify.peaks.MemberPeaks`), judged over
    every member at their frequencies: ``[(ω, margin, hi, lo, bracket lo, bracket hi), ...]``.

    A spread's other extreme was interpolated: with ``polish`` each point is refined again
    on the exact margin inside its bracket. Without ``margin_at`` (``None``) a one-response
    point is its member's own margin."""
    if peaks is None or not len(peaks.refined):
        return []
    rows = peaks.worst(count, separation)
    if margin_at is None:
        return [(float(r[2]), float(r[3]), int(r[0]), None, float(r[4]), float(r[5])) for r in rows]
    out = []
    exact, hi, lo = margin_at(rows[:, 2])
    for j, row in enumerate(rows):
        if polish:
            point = _polish(margin_at, row[2], np.log10(row[4]), np.log10(row[5]))
        else:
            point = (float(row[2]), float(exact[j]), int(hi[j]), None if lo is None else int(lo[j]))
        out.append(point + (float(row[4]), float(row[5])))
    return out


def _distinct(points: list, separation: float, count: int) -> list:
    """The ``count`` lowest-margin points (``(ω, margin, ...)``) at least ``separation`` decades apart."""
    chosen: list = []
    for p in sorted(points, key=lambda q: q[1]):
        if all(abs(np.log10(p[0]) - np.log10(q[0])) > separation for q in chosen):
            chosen.append(p)
        if len(chosen) == count:
            break
    return chosen


def _spec_result(item, points: list, describe, tol: float) -> SpecResult:
    """The spec's result from its worst points ``(ω, margin, hi, lo, ...)``, worst first."""
    critical = [CriticalPoint(float(w), float(m), describe(h), None if l is None else describe(l))
                for w, m, h, l, *_ in points]
    worst = critical[0]
    return SpecResult(item.name, item.label, item.kind, worst.margin_db, worst.omega, worst.member,
                      bool(worst.margin_db >= -tol), worst.member_low, critical)


SEARCH_STEP = 1e-6
"""Forward-difference step of the worst-case search (unit box coordinates, scaled ``log10 ω``)."""


def _seeds(margin, hi, lo, omega, member_points: list, points_per_decade: int, count: int = 2) -> list:
    """Starts of the worst-case search: the ``count`` worst of the envelope's grid minima and the
    members' own worst points, at least 3 grid spacings apart: ``[(ω, margin, hi, lo, a, b)]``
    with ``a, b`` the bracket (``log10 ω``) whose half-width scales the search's ``ω``."""
    grid = []
    for i in _local_minima(margin, count):
        a, b = np.log10(omega[max(i - 1, 0)]), np.log10(omega[min(i + 1, len(omega) - 1)])
        grid.append((float(omega[i]), float(margin[i]), int(hi[i]), None if lo is None else int(lo[i]), a, b))
    own = [p[:4] + (np.log10(p[4]), np.log10(p[5])) for p in member_points]
    return _distinct(grid + own, 3.0 / points_per_decade, count)


def _search(spec, ev, item, family, seeds, points_per_decade: int) -> list:
    """Local worst-case search over the continuous parameters, from the worst members.

    L-BFGS-B over the members' unit coordinates (the box faces are bounds like any other) and
    ``log10 ω`` near each seed, the frequency scaled by the seed's bracket so that a sharp peak
    is as well conditioned as a smooth one, and allowed to move two grid spacings (or the
    bracket) either way; the objective and its forward-difference gradient are evaluated in
    one batched call per iterate (every perturbed point is a member of the batch).
    """
    found = []
    u_all = mem.unit_coordinates(spec, family)
    k = u_all.shape[1]
    for w0, _, h0, l0, a, b in seeds:
        scale = max((b - a) / 2.0, 1e-12)
        reach = max(2.0 / points_per_decade, b - a) / scale
        centre = np.log10(w0)
        x_lo = max(-reach, (np.log10(item.omega.min) - centre) / scale)  # inside the spec's range
        x_hi = min(reach, (np.log10(item.omega.max) - centre) / scale)
        starts = [h0] + ([l0] if l0 is not None else [])
        scen = [family.scenario[j] for j in starts]
        bounds = [(0.0, 1.0)] * (k * len(starts)) + [(min(x_lo, 0.0), max(x_hi, 0.0))]
        upper = np.array([hi_ for _, hi_ in bounds])

        def members_of(x):
            return [mem.from_unit(spec, scen[j], x[j * k:(j + 1) * k][None, :], "search") for j in range(len(starts))]

        def values(points: np.ndarray) -> np.ndarray:
            """The margin at each row of ``points`` (``-1e6`` where not finite)."""
            fams = [mem.from_unit(spec, scen[j], points[:, j * k:(j + 1) * k], "search") for j in range(len(starts))]
            w = 10.0 ** (centre + scale * points[:, -1])
            bound = ev.bound_db(item, w)
            vals = [ev.response_db(f, w[:, None], {item.expr_name: item.expr})[item.expr_name][:, 0] for f in fams]
            val = kind_of(item).margin(bound, vals)
            return np.where(np.isfinite(val), val, -1e6)

        def fun_and_grad(x):
            steps = np.where(x + SEARCH_STEP <= upper, SEARCH_STEP, -SEARCH_STEP)  # stay inside the box
            points = np.vstack([x, x + np.diag(steps)])
            v = values(points)
            return float(v[0]), (v[1:] - v[0]) / steps

        x0 = np.concatenate([u_all[j] for j in starts] + [[0.0]])
        f0 = fun_and_grad(x0)[0]
        res = minimize(fun_and_grad, x0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": 60})
        if res.fun < f0 - 1e-9:
            found.extend(members_of(res.x))
    return found


def check_many(spec: Any, designs: Mapping[str, Mapping], settings: CheckSettings | None = None) -> dict:
    """Check several named designs; name → CheckReport."""
    spec = load_spec(spec)
    return {name: check(spec, d, settings) for name, d in designs.items()}
