"""Certified synthesis: certify the verified optimum; re-solve on the certifier's counterexamples.

After the sampled optimum (:func:`qftopt.synthesis.rounds.solve`), :func:`certify_result`
asks the certifier (:func:`qftopt.certify.certify`) for a proof over the whole parameter box
and frequency range. A counterexample (a member and a frequency where a spec fails, or an
unstable member) enters the exchange as samples: the member on every spec's frequencies (so
its stability rows too) and the frequency for every member of the failing spec. The problem is
then re-solved from the current design, judged again by the sampled checker, and certified
again, until

- the certifier proves the design (status ``certified``);
- its budget (the spec's ``certify:`` section: ``max_seconds`` over every certification of
  the run, ``max_boxes`` per certification) runs out first (``undecided``, with the proven
  bound and what is left open);
- the re-solve finds no design that meets the samples, or :data:`CERTIFY_ROUNDS`
  certifications all end in a counterexample (``not_found``, with the last counterexample).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from qftopt.spec import members as mem

CERTIFY_ROUNDS = 10
"""Certifications of one run at most (each counterexample costs a re-solve and a certification)."""

BACKOFF_TOLERANCES = 2.0
"""Certified synthesis asks every sample this many checker tolerances of margin beyond the
spec: a sampled optimum sits at the tolerance (the paper's at −0.003 dB against −0.01 dB),
where the proven bound would have to come within a few thousandths of a dB of the true worst
margin; the back-off leaves the proof room. It doubles after an undecided certification whose
bound stops below −tolerance with no counterexample."""


def prepare(run) -> None:
    """Set the samples' back-off before the first solve of a certified synthesis."""
    _set_backoff(run, BACKOFF_TOLERANCES * run.spec.check.tolerance_db)


def _set_backoff(run, value: float) -> None:
    samples = run.solver.samples
    samples.backoff_db = value
    samples._rebuild()


def certify_result(run, result):
    """Certify ``result`` (a :class:`~qftopt.synthesis.rounds.Result` of ``run``), re-solving
    on counterexamples; returns the final Result with its ``certificate``.

    ``run`` is the :class:`~qftopt.synthesis.rounds._Run` that produced ``result`` (its
    samples and solver state carry over to the re-solves).
    """
    from qftopt.certify import certify

    spec, opts, solver = run.spec, run.opts, run.solver
    settings = opts.certify_settings or spec.certify
    if result.status != "verified":
        result.message = (result.message + "; " if result.message else "") + \
            "not certified: the sampled checker does not verify the design"
        return result
    history: list = []
    spent = 0.0
    while True:
        t0 = time.perf_counter()
        budget = dataclasses.replace(settings, max_seconds=max(settings.max_seconds - spent, 1e-3))
        cert = certify(spec, result.design, budget, tolerance_db=result.report.tolerance_db)
        spent += cert.seconds
        if cert.status == "certified" and not result.report.verified:  # never over a failing sampled member
            cert.status = "undecided"
            cert.notes.append("the sampled checker found a failing member: the certificate is withdrawn")
        entry = {"round": len(history) + 1, "design": dict(result.design), "objective": result.objective,
                 "status": cert.status, "worst_margin_lower_bound_db": _num(cert.worst_margin_lower_bound_db),
                 "counterexample": cert.counterexample, "boxes": cert.boxes, "seconds": cert.seconds}
        history.append(entry)
        if opts.progress is not None:
            opts.progress(dict(entry, mode="certify", samples=solver.samples.candidates,
                               nlp_constraints=solver.last_size.get("constraints", 0),
                               worst_margin_db=result.report.worst_margin_db,
                               members_checked=result.report.members_checked, seconds=time.perf_counter() - t0))
        if (cert.status == "undecided" and len(history) < CERTIFY_ROUNDS
                and _tighter_helps(cert, settings, spent, solver)):
            _set_backoff(run, 2.0 * solver.samples.backoff_db)
            x = run._minimize(solver.scaling.to_x(result.design), local=True)
            if x is None:
                break
            result = run._result(x, "not_verified", "", None)
            if result.status != "verified":
                return _finish(run, result, None, history, result.status,
                               result.message + f"; certification stopped after {len(history)} certifications")
            continue
        if cert.status != "counterexample":
            break
        out_of_budget = spent >= settings.max_seconds or solver.time_left() <= 0
        if len(history) >= CERTIFY_ROUNDS or out_of_budget:
            return _finish(run, result, cert, history, "not_found", _still_failing(cert, history, out_of_budget))
        _add_counterexample(run, cert.counterexample)
        x = run._minimize(solver.scaling.to_x(result.design), local=True)
        if x is None:
            return _finish(run, result, cert, history, "not_found",
                           f"after counterexample {len(history)} ({_describe(cert.counterexample)}) no design meets "
                           "the samples: a local search, not a proof that none exists")
        result = run._result(x, "not_verified", "", None)
        if result.status != "verified":
            return _finish(run, result, None, history, result.status,
                           result.message + f"; certification stopped after {len(history)} counterexamples")
    backoff = solver.samples.backoff_db
    room = f"; every sample asked {backoff:.3g} dB beyond the specs, room for the proof" if backoff else ""
    if cert.status == "certified":
        message = (f"certified: every spec's proven worst margin ≥ {cert.worst_margin_lower_bound_db:+.3f} dB over the "
                   "whole parameter box and frequency range, every closed loop robustly stable "
                   f"({len(history)} certifications, {sum(h['boxes'] for h in history)} boxes, {spent:.1f} s){room}")
        return _finish(run, result, cert, history, "certified", message)
    left = [f"{name} ≥ {_fmt(s['lower_bound_db'])} dB" for name, s in cert.specs.items() if s["status"] != "certified"]
    if cert.stability["status"] != "certified":
        left.append(f"stability {cert.stability['status']}")
    message = (f"verified on {result.report.members_checked} sampled members; certification undecided after "
               f"{cert.boxes} boxes and {cert.seconds:.1f} s ({spent:.1f} s over {len(history)} certifications): "
               f"{'; '.join(left) or 'a part cannot be certified'}, {cert.undecided_fraction:.2e} of the volume "
               f"open; raise certify.max_seconds or certify.max_boxes{room}")
    return _finish(run, result, cert, history, "undecided", message)


def _tighter_helps(cert, settings, spent: float, solver) -> bool:
    """An undecided certificate whose margin bounds stop below −tolerance with the budget left:
    a design with more margin can be proved."""
    if spent >= settings.max_seconds or solver.time_left() <= 0 or cert.stability["status"] != "certified":
        return False
    tol = cert.tolerance_db
    return any(s["status"] == "undecided" and not s.get("reason") and s["lower_bound_db"] is not None
               and s["lower_bound_db"] < -tol for s in cert.specs.values())


def _finish(run, result, cert, history: list, status: str, message: str):
    result.certificate = cert
    result.report.certificate = cert if cert is not None and result.design == result.report.design else None
    result.certification_rounds = history
    result.status, result.message = status, message
    result.solve_seconds = time.perf_counter() - run.solver.t0
    if status == "not_found" and cert is not None and cert.counterexample is not None \
            and cert.counterexample.get("margin_db") is not None:
        result.least_violation_db = max(0.0, -float(cert.counterexample["margin_db"]))
    return result


def _add_counterexample(run, cx: dict) -> int:
    """The counterexample's member(s) into the samples, its frequency into its spec's."""
    members = [dict(cx["parameters"], scenario=cx["scenario"])]
    low = cx.get("low_member")
    if low:
        members.append(dict(low["parameters"], scenario=low["scenario"]))
    fam = mem.concat([run.solver._member_family(m) for m in members])
    freqs = {}
    if cx.get("spec") is not None:
        k = next(i for i, item in enumerate(run.spec.specs) if item.name == cx["spec"])
        freqs[k] = np.array([float(cx["omega"])])
    return run.solver.samples.add(fam, freqs)


def _still_failing(cert, history: list, out_of_budget: bool) -> str:
    why = "the certification budget ran out" if out_of_budget else f"{len(history)} certifications"
    return (f"no certified design found: {why}, each ending in a counterexample; the last: "
            f"{_describe(cert.counterexample)}")


def _describe(cx: dict) -> str:
    who = ", ".join(f"{k} = {v:.6g}" for k, v in cx["parameters"].items())
    where = f"{cx['scenario']} " if cx.get("scenario") else ""
    if cx.get("margin_db") is not None:
        return f"{cx['spec']} {cx['margin_db']:+.3f} dB at {cx['omega']:.6g} rad/s for {where}{who}"
    return f"closed-loop pole real part {cx['pole_real']:+.4g} 1/s for {where}{who}"


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _fmt(x) -> str:
    return "none" if x is None else f"{x:+.3f}"
