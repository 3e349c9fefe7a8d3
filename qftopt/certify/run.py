"""Certification of one design: every spec's proven worst margin and robust stability.

:func:`certify` sets up one branch and bound per spec (:mod:`qftopt.certify.branch`) and one
zero exclusion per closed loop and scenario (:mod:`qftopt.certify.stability`), then runs them
in rounds: each round gathers the next batch of every open search, hands all their tasks to
the executor at once (:mod:`qftopt.certify.executor`), and gives each search its results back
in order. The budget (boxes, seconds) is checked between rounds.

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
from qftopt.certify.branch import MarginSearch
from qftopt.certify.separable import SeparableSearch
from qftopt.certify.enclose import MarginTarget, Scope
from qftopt.certify.executor import make_executor
from qftopt.certify.polynomial import NotPolynomial, normal_form
from qftopt.certify.stability import StabilitySearch, ZeroTarget
from qftopt.certify.delay import DelayStabilitySearch, DelayTarget, quasi_form

STATUSES = ("certified", "counterexample", "undecided")


@dataclass
class Certificate:
    """The certifier's answer on one design.

    Attributes
    ----------
    status : str
        ``certified``: every spec's proven worst margin is ≥ −tolerance and every member is
        stable, over the whole box and frequency range; ``counterexample``: a member (and
        frequency) fails, re-checked; ``undecided``: the budget ran out first (or a part cannot
        be certified, see ``notes``).
    worst_margin_lower_bound_db : float
        The smallest proven lower bound over the specs, dB.
    specs : dict
        Spec name → ``status``, ``lower_bound_db``, ``worst_evaluated_db`` (the smallest margin
        evaluated at a member, an upper bound of the worst), ``boxes``, and for an undecided
        spec ``left``: boxes open, their fraction of the parameter × frequency volume, their
        frequency span (rad/s).
    stability : dict
        ``status`` and, per scenario and closed loop, its result (``root_bound``: every
        characteristic root has ``|s|`` below it, rad/s).
    counterexample : dict or None
        ``parameters`` (name → value), ``scenario``, ``omega`` (rad/s), ``margin_db`` (a failing
        margin, re-evaluated by the checker's numpy path) or ``pole_real`` (the rightmost exact
        closed-loop pole's real part, 1/s), ``spec`` or ``function``.
    boxes : int
    seconds : float
    undecided_fraction : float
        Of the undecided searches, the largest fraction of their parameter × frequency volume
        still open (0 when decided).
    tolerance_db : float
    executor : str
    notes : list of str
    """

    status: str
    worst_margin_lower_bound_db: float
    specs: dict
    stability: dict
    counterexample: dict | None
    boxes: int
    seconds: float
    undecided_fraction: float
    tolerance_db: float
    executor: str = "serial"
    notes: list = field(default_factory=list)
    state: dict | None = field(default=None, repr=False, compare=False)
    """An undecided answer's searches, to go on with (``certify(..., resume=...)``); not part of
    the report."""

    def to_dict(self) -> dict:
        """Plain data (the ``certificate`` of the JSON report)."""
        return {
            "status": self.status,
            "worst_margin_lower_bound_db": _num(self.worst_margin_lower_bound_db),
            "specs": self.specs,
            "stability": self.stability,
            "counterexample": self.counterexample,
            "boxes": self.boxes,
            "seconds": self.seconds,
            "undecided_fraction": self.undecided_fraction,
            "tolerance_db": self.tolerance_db,
            "executor": self.executor,
            "notes": list(self.notes),
        }

    def lines(self) -> list:
        """The text report: one line per spec, one for stability, one for the answer."""
        out = []
        for name, s in self.specs.items():
            lb = "none" if s["lower_bound_db"] is None else f"{s['lower_bound_db']:+.3f} dB"
            ev = "" if s.get("worst_evaluated_db") is None else f" (worst evaluated {s['worst_evaluated_db']:+.3f} dB)"
            extra = ""
            if s["status"] == "undecided" and s.get("left"):
                left = s["left"]
                span = "" if left["omega"] is None else f", {left['omega'][0]:.4g}–{left['omega'][1]:.4g} rad/s"
                extra = f"; {left['boxes']} boxes open, {left['volume_fraction']:.2e} of the volume{span}"
            if s.get("reason"):
                extra += f"; {s['reason']}"
            out.append(f"  certify {name:<22} {s['status']:<15} proven worst margin ≥ {lb}{ev}{extra}")
        st = self.stability
        detail = "; ".join(f"{k}: {v['status']}" + (f" ({v['reason']})" if v.get("reason") else "")
                           for k, v in st.get("loops", {}).items())
        out.append(f"  certify {'stability':<22} {st['status']:<15} every scenario's whole box (zero exclusion on "
                   f"the jω axis, or Liénard–Chipart)" + (f" — {detail}" if detail else ""))
        cx = self.counterexample
        if cx is not None:
            who = ", ".join(f"{k}={v:.6g}" for k, v in cx["parameters"].items())
            what = (f"margin {cx['margin_db']:+.3f} dB at {cx['omega']:.6g} rad/s" if cx.get("margin_db") is not None
                    else f"closed-loop pole real part {cx['pole_real']:+.4g} 1/s near {cx['omega']:.4g} rad/s")
            out.append(f"  counterexample ({cx.get('spec') or cx.get('function')}): {cx['scenario'] or '-'} {who}: {what}")
        for note in self.notes:
            out.append(f"  certify note: {note}")
        out.append(f"  certificate: {self.status.upper()} (proven worst margin ≥ "
                   f"{_fmt(self.worst_margin_lower_bound_db)} dB; {self.boxes} boxes, {self.seconds:.1f} s, "
                   f"executor {self.executor})")
        return out


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _fmt(x) -> str:
    return "none" if x is None or not math.isfinite(x) else f"{x:+.3f}"


def certify(spec: Any, design: Mapping[str, Any], settings: CertifySettings | None = None, executor=None,
            tolerance_db: float | None = None, progress=None, resume: Certificate | None = None) -> Certificate:
    """Prove (or refute) that a design meets every spec for every member and frequency.

    Parameters
    ----------
    spec : Spec or str or mapping
    design : mapping
        Tunable → value.
    settings : CertifySettings, optional
        Overrides the spec's ``certify`` section.
    executor : str or distributed.Client, optional
        Overrides ``settings.executor`` (see :func:`qftopt.certify.executor.make_executor`).
    tolerance_db : float, optional
        A margin ≥ −tolerance is met (default: the spec's ``check.tolerance_db``).
    progress : callable, optional
        Called with a one-line string after every round.
    resume : Certificate, optional
        An undecided certificate of the same spec and design: its searches go on from where
        they stopped, with this call's budget on top of what they spent (``boxes`` and
        ``seconds`` of the answer count both).

    Returns
    -------
    Certificate
    """
    t0 = time.perf_counter()
    spec = load_spec(spec)
    settings = settings or spec.certify
    design = spec.validate_design(design)
    tol = spec.check.tolerance_db if tolerance_db is None else tolerance_db
    if resume is not None and resume.state is not None:
        state = resume.state
        if state["design"] != design or state["tolerance_db"] != tol:
            raise ValueError("a certificate resumes on its own design and tolerance only")
        return _run(spec, design, tol, settings, executor, progress, t0 - resume.seconds, state,
                    t0 + settings.max_seconds)
    notes: list = []
    scopes = {s: Scope(spec, design, s) for s in spec.scenario_names}
    margin_searches, spec_notes = {}, {}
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
            spec_notes[item.name] = ("measured data is known at its measured frequencies only: not certified "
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
            margin_searches[item.name] = SeparableSearch(item.name, terms, targets, gap=settings.gap_db,
                                                         floor=-tol)
        else:
            margin_searches[item.name] = MarginSearch(item.name, targets, gap=settings.gap_db, floor=-tol)
    stab_searches: dict = {}
    stab_notes: dict = {}
    seen: dict = {}
    for name, node in spec.stability_functions().items():  # the specs' expressions, or a loop's χ
        item = StabilityFunction(name, node)
        for scen in scopes:
            label = f"{item.expr_name} [{scen}]" if scen else item.expr_name
            if spec.measured_in(item.expr):
                stab_notes[label] = "measured data: the certifier has no characteristic polynomial"
                continue
            if ex.has_delay(item.expr, spec.blocks):  # a characteristic quasi-polynomial
                try:
                    q = quasi_form(spec, design, scen, item.expr)
                except NotPolynomial as err:
                    stab_notes[label] = f"a delayed closed loop: {err}"
                    continue
                if (scen, q.key) not in seen:
                    seen[(scen, q.key)] = label
                    stab_searches[label] = (item, scen, DelayStabilitySearch(DelayTarget(scopes[scen], q)))
                continue
            f = form(item.expr_name, item.expr, scen)
            key = (scen, tuple(str(c) for c in f.exact_den))
            if key in seen:
                continue
            seen[key] = label
            stab_searches[label] = (item, scen, StabilitySearch(ZeroTarget(scopes[scen], f)))
    state = {"design": design, "tolerance_db": tol, "margin_searches": margin_searches, "spec_notes": spec_notes,
             "stab_searches": stab_searches, "stab_notes": stab_notes, "confirmed": set(), "notes": notes}
    return _run(spec, design, tol, settings, executor, progress, t0, state, t0 + settings.max_seconds)


def _run(spec, design, tol, settings, executor, progress, t0, state, budget_end) -> Certificate:
    """The rounds of :func:`certify` on its searches (``state``), until they are decided or the
    clock passes ``budget_end`` (``settings.max_boxes`` more boxes at most); ``t0`` is when
    the certification began (its ``seconds``)."""
    margin_searches, spec_notes = state["margin_searches"], state["spec_notes"]
    stab_searches, stab_notes = state["stab_searches"], state["stab_notes"]
    notes, confirmed = state["notes"], state["confirmed"]
    ex_obj = make_executor(executor if executor is not None else settings.executor)
    boxes = sum(m.boxes for m in margin_searches.values()) + sum(s.boxes for _, _, s in stab_searches.values())
    max_boxes = boxes + settings.max_boxes if boxes else settings.max_boxes
    try:
        while True:
            open_m = [m for m in margin_searches.values() if not m.done]
            open_s = [s for _, _, s in stab_searches.values() if not s.done]
            if not open_m and not open_s:
                break
            if boxes >= max_boxes or time.perf_counter() > budget_end:
                break
            groups = [(m, m.tasks()) for m in open_m] + [(s, s.tasks()) for s in open_s]
            flat = [t for _, ts in groups for t in ts]
            results = ex_obj.run(flat)
            i = 0
            for search, ts in groups:
                search.absorb(results[i:i + len(ts)])
                i += len(ts)
            boxes = sum(m.boxes for m in margin_searches.values()) + sum(s.boxes for _, _, s in stab_searches.values())
            if progress is not None:
                lbs = [m.lower_bound for m in margin_searches.values()]
                progress(f"certify: {boxes} boxes, {time.perf_counter() - t0:.1f} s, proven worst margin ≥ "
                         f"{_fmt(min(lbs) if lbs else math.nan)} dB")
            stop = _decided_by_counterexample(spec, design, tol, settings, margin_searches, stab_searches, confirmed)
            if stop:
                notes.append(stop)
                break
    finally:
        ex_obj.close()
    cert = _answer(spec, design, tol, margin_searches, spec_notes, stab_searches, stab_notes, boxes,
                   time.perf_counter() - t0, ex_obj.name, list(notes))
    if cert.status == "undecided" and not notes:
        cert.state = state  # its searches can go on (certify(..., resume=cert))
    return cert


def _decided_by_counterexample(spec, design, tol, settings, margin_searches, stab_searches, confirmed) -> str:
    """Why the run may stop now, or ``""``: a confirmed unstable member (margins of an unstable
    loop mean nothing), or, when only a decision is asked (``gap_db`` infinite), a confirmed
    failing member of a spec."""
    for label, (item, scen, s) in stab_searches.items():
        if s.status == "counterexample" and label not in confirmed:
            cx = _stability_counterexample(spec, design, item, scen, s)
            if cx["pole_real"] is not None and cx["pole_real"] > 0:
                confirmed.add(label)
                return (f"stopped at the first confirmed unstable member ({label}, closed-loop pole real part "
                        f"{cx['pole_real']:+.4g} 1/s): the other searches were not finished")
            confirmed.add(label)  # not confirmed: judged in the answer, not stopped for
    if math.isinf(settings.gap_db):
        for item in spec.specs:
            m = margin_searches.get(item.name)
            if m is not None and m.best_ub < -tol and m.best_point is not None:
                cx = _margin_counterexample(spec, design, item, m)
                if cx["margin_db"] < -tol:
                    return (f"stopped at the first confirmed failing member ({item.name} {cx['margin_db']:+.3f} dB): "
                            "the other searches were not finished")
    return ""


def _answer(spec, design, tol, margin_searches, spec_notes, stab_searches, stab_notes, boxes, seconds,
            executor_name, notes) -> Certificate:
    specs, fractions = {}, [0.0]
    counterexamples = []
    lower = []
    for item in spec.specs:
        if item.name in spec_notes:
            specs[item.name] = {"status": "undecided", "lower_bound_db": None, "worst_evaluated_db": None,
                                "boxes": 0, "reason": spec_notes[item.name]}
            lower.append(-math.inf)
            continue
        m = margin_searches[item.name]
        lb = m.lower_bound
        lower.append(lb)
        entry = {"status": "undecided", "lower_bound_db": _num(lb), "worst_evaluated_db": _num(m.best_ub),
                 "boxes": m.boxes}
        cx = None
        if m.best_ub < -tol and m.best_point is not None:
            cx = _margin_counterexample(spec, design, item, m)
        if cx is not None and cx["margin_db"] < -tol:
            entry["status"] = "counterexample"
            counterexamples.append(cx)
        elif lb >= -tol:
            entry["status"] = "certified"
        if entry["status"] == "undecided":
            entry["left"] = m.left()
            fractions.append(entry["left"]["volume_fraction"])
        specs[item.name] = entry
    loops, stab_cx = {}, []
    for label, (item, scen, s) in stab_searches.items():
        entry = {"status": s.status if s.status != "open" else "undecided", "boxes": s.boxes,
                 "root_bound": _num(s.radius)}
        if s.reason:
            entry["reason"] = s.reason
        if s.status == "counterexample":
            cx = _stability_counterexample(spec, design, item, scen, s)
            if cx["pole_real"] is not None and cx["pole_real"] > 0:
                stab_cx.append(cx)
            else:
                entry["status"] = "undecided"
                entry["reason"] = "the exact poles do not confirm the unstable member"
        if entry["status"] == "undecided" and s.status == "open":
            entry["left"] = s.left()
            fractions.append(entry["left"]["volume_fraction"])
        loops[label] = entry
    for label, why in stab_notes.items():
        loops[label] = {"status": "undecided", "reason": why, "boxes": 0}
    statuses = [v["status"] for v in loops.values()]
    st_status = ("counterexample" if "counterexample" in statuses else
                 "certified" if statuses and all(x == "certified" for x in statuses) else
                 "certified" if not statuses else "undecided")
    stability = {"status": st_status, "loops": loops}
    if "counterexample" in [v["status"] for v in specs.values()] or stab_cx:
        status = "counterexample"
    elif all(v["status"] == "certified" for v in specs.values()) and st_status == "certified":
        status = "certified"
    else:
        status = "undecided"
    counterexamples.sort(key=lambda c: c["margin_db"])
    cx = counterexamples[0] if counterexamples else (stab_cx[0] if stab_cx else None)
    return Certificate(status=status, worst_margin_lower_bound_db=min(lower) if lower else math.nan,
                       specs=specs, stability=stability, counterexample=cx, boxes=int(boxes), seconds=float(seconds),
                       undecided_fraction=float(max(fractions)), tolerance_db=float(tol),
                       executor=executor_name, notes=notes)


@dataclass(frozen=True)
class StabilityFunction:
    """A closed-loop function whose poles the certifier proves stable (:meth:`Spec.stability_functions`).

    Attributes
    ----------
    expr_name : str
    expr : Node
    """

    expr_name: str
    expr: Any


def _member(spec, scen: str, theta) -> tuple:
    table = {n: np.array([float(v)]) for n, v in zip(spec.uncertain, theta)}
    return mem.from_uncertain(spec, scen, table, "certify"), {n: float(v) for n, v in zip(spec.uncertain, theta)}


def _margin_counterexample(spec, design, item, m: MarginSearch) -> dict:
    """The best point of a spec's search, its margin re-evaluated by the checker's numpy path."""
    i, point = m.best_point
    target = m.targets[i]
    k = target.k
    w = np.array([float(point[-1])])
    resp = []
    members = []
    for j, scope in enumerate(target.scopes):
        fam, params = _member(spec, scope.scenario, point[j * k:(j + 1) * k])
        resp.append(float(db(frequency_response(spec, fam, design, {item.expr_name: item.expr}, w)[item.expr_name])[0, 0]))
        members.append((scope.scenario, params))
    fam0 = members[0]
    kind = kind_of(item)
    margin = float(kind.margin(float(allowed_db(spec, item, w)[0]), resp))
    out = {"spec": item.name, "parameters": fam0[1], "scenario": fam0[0], "omega": float(w[0]),
           "margin_db": margin, "pole_real": None}
    if kind.responses == 2:
        out["low_member"] = {"scenario": members[1][0], "parameters": members[1][1]}
    return out


def _stability_counterexample(spec, design, item, scen: str, s: StabilitySearch) -> dict:
    """An unstable member of a zero exclusion, confirmed by the exact poles of the closed loop."""
    cx = s.counterexample
    fam, params = _member(spec, scen, cx["theta"])
    if cx.get("proved"):  # a delayed loop: a root enclosed by the certifier's own interval test
        return {"function": item.expr_name, "parameters": params, "scenario": scen, "omega": float(cx["omega"]),
                "margin_db": None, "pole_real": float(cx["pole_real"]), "pole_real_certifier": float(cx["pole_real"])}
    try:
        tf = transfer_functions(spec, fam, design, {item.expr_name: item.expr})[item.expr_name]
        poles = np.asarray(tf.poles)[0]
        poles = poles[np.isfinite(poles)]
        pole_real = float(np.max(poles.real)) if len(poles) else None
    except (SpecError, ValueError):
        pole_real = None
    return {"function": item.expr_name, "parameters": params, "scenario": scen, "omega": float(cx["omega"]),
            "margin_db": None, "pole_real": pole_real, "pole_real_certifier": float(cx["pole_real"])}


def command_line_settings(spec, args, seconds: bool = True) -> CertifySettings:
    """The spec's ``certify:`` settings with the command line's ``--max-boxes``,
    ``--executor`` and (with ``seconds``) ``--max-seconds``."""
    import dataclasses

    changes = {}
    if args.max_boxes is not None:
        if args.max_boxes < 1:
            raise SpecError(f"expected a whole number ≥ 1, got {args.max_boxes}", "--max-boxes", file="<command line>")
        changes["max_boxes"] = args.max_boxes
    if seconds and args.max_seconds is not None:
        if not args.max_seconds > 0:
            raise SpecError(f"expected a time > 0 s, got {args.max_seconds:g}", "--max-seconds", file="<command line>")
        changes["max_seconds"] = args.max_seconds
    if args.executor is not None:
        if args.executor.startswith("dask://") or args.executor in ("local", "serial") or \
                args.executor.startswith("local:"):
            changes["executor"] = args.executor
        else:
            raise SpecError(f"expected local, local:N, serial or dask://HOST:PORT, got {args.executor!r}",
                            "--executor", file="<command line>")
    return dataclasses.replace(spec.certify, **changes)


def certify_report(spec, design: Mapping, report, args) -> None:
    """Certify for the command line (``qftopt check --certify``): the spec's ``certify:``
    settings with the budget and executor of the command line, into ``report.certificate``."""
    settings = command_line_settings(spec, args)
    try:
        cert = certify(spec, design, settings, tolerance_db=report.tolerance_db)
    except SpecError as err:
        if args.executor is not None and err.path == "certify.executor":
            raise SpecError(err.message, "--executor", file="<command line>") from None
        raise
    if cert.status == "certified" and not report.verified:
        cert.status = "undecided"
        cert.notes.append("the sampled checker found a failing member: the certificate is withdrawn")
    report.certificate = cert
