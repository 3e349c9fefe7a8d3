"""Certified synthesis: certify the verified optimum; re-solve on the certifier's counterexamples.

After the sampled optimum (:func:`qftopt.synthesis.rounds.solve`), :func:`certify_result`
asks the certifier (:func:`qftopt.certify.certify`) for a proof over the whole parameter box
and frequency range. A counterexample (a member and a frequency where a spec fails, or an
unstable member) enters the exchange as samples: the member on every spec's frequencies (so
its stability rows too) and the frequency for every member of the failing spec. The problem is
then re-solved from the current design, judged again by the sampled checker, and certified
again. A spec left undecided with its proven bound below −tolerance gets room instead: its
samples ask some margin beyond the spec (:data:`BACKOFF_TOLERANCES`), and the problem is
re-solved the same way. This goes on until

- the certifier proves the design (status ``certified``);
- its budget (the spec's ``certify:`` section: ``max_seconds`` over every certification of
  the run, the first one at most :data:`FIRST_SLICE` of it, ``max_boxes`` per certification)
  runs out first (``undecided``, with the proven bound and what is left open, on the
  cheapest design left undecided: room that did not lead to a proof is given back);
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

BACKOFF_TOLERANCES = 5.0
"""A spec that the certifier leaves undecided with its proven bound below −tolerance (and no
counterexample) gets room for the proof: its samples ask this many checker tolerances of
margin beyond the spec, doubled at each such certification. A sampled optimum sits at the
tolerance (the paper's at −0.003 dB against −0.01 dB), where the bound would have to come
within thousandths of a dB of the true worst margin; on dcm-T33 (dense, 120 s) room of 0.5
tolerance left the second certification undecided at −2.15 dB, room of 5 gave a certificate
at a 2.3 % higher gain (70.10 against 68.52)."""

FIRST_SLICE = 0.5
"""The first certification may use this fraction of ``certify.max_seconds``; a later one the rest."""


def decision_settings(settings):
    """The certifier's settings for a decision rather than a tight bound.

    Parameters
    ----------
    settings : CertifySettings

    Returns
    -------
    CertifySettings
        ``settings`` with ``gap_db`` infinite: a box leaves the queue once its proven bound is
        at least −tolerance, so the budget goes only to the boxes that could still hold a
        counterexample.
    """
    return dataclasses.replace(settings, gap_db=math.inf)


def _back_off(run, names: list) -> dict:
    """More room in the named specs' samples (see :data:`BACKOFF_TOLERANCES`); index → dB."""
    samples, tol = run.solver.samples, run.spec.check.tolerance_db
    for k, item in enumerate(run.spec.specs):
        if item.name in names:
            old = samples.backoff_db.get(k, 0.0)
            samples.backoff_db[k] = 2.0 * old if old else BACKOFF_TOLERANCES * tol
    samples._rebuild()
    return dict(samples.backoff_db)


def certify_result(run, result):
    """Certify a verified optimum, re-solving on counterexamples.

    Parameters
    ----------
    run : qftopt.synthesis.rounds._Run
        The run that produced ``result``; its samples and solver state carry over to the
        re-solves.
    result : qftopt.synthesis.rounds.Result

    Returns
    -------
    Result
        The final answer, with ``certificate`` and ``certification_rounds``.
    """
    from qftopt.certify import certify

    spec, opts, solver = run.spec, run.opts, run.solver
    settings = decision_settings(opts.certify_settings or spec.certify)
    if result.status != "verified":
        result.message = (result.message + "; " if result.message else "") + \
            "not certified: the sampled checker does not verify the design"
        return result
    history: list = []
    undecided: list = []  # (objective, order, result, certificate) of each undecided certification
    spent = 0.0
    while True:
        t0 = time.perf_counter()
        left = settings.max_seconds - spent
        budget = dataclasses.replace(settings, max_seconds=max(FIRST_SLICE * left if not history else left, 1e-3))
        cert = certify(spec, result.design, budget, tolerance_db=result.report.tolerance_db)
        spent += cert.seconds
        while cert.status == "undecided" and cert.state is not None and not _tighter(cert, settings, spent, solver) \
                and spent < settings.max_seconds and solver.time_left() > 0:
            # nothing to give room to (a closed loop's zero exclusion is what is open): the same
            # searches go on with the rest of the budget
            before = cert.seconds
            cert = certify(spec, result.design, dataclasses.replace(settings, max_seconds=settings.max_seconds - spent),
                           tolerance_db=result.report.tolerance_db, resume=cert)
            spent += cert.seconds - before
        cert.state = None  # the searches are not kept with the answer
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
        if cert.status == "undecided":
            undecided.append((result.objective, len(undecided), result, cert))
        tighter = _tighter(cert, settings, spent, solver) if cert.status == "undecided" else []
        if tighter and len(history) < CERTIFY_ROUNDS:
            entry["backoff_db"] = {run.spec.specs[k].name: v for k, v in _back_off(run, tighter).items()}
            x = run._minimize(solver.scaling.to_x(result.design), local=True)
            if x is None:
                _, _, result, cert = min(undecided, key=lambda u: u[:2])
                return _finish(run, result, cert, history, "undecided",
                               f"no design meets the samples with room for the proof of {', '.join(tighter)}; "
                               f"undecided on the cheapest verified design: {_undecided(cert)}")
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
    room = ("; room for the proof: " + ", ".join(f"{spec.specs[k].name} samples asked {v:.3g} dB beyond the spec"
                                                  for k, v in sorted(backoff.items()))) if backoff else ""
    if cert.status == "certified":
        message = (f"certified: every spec's proven worst margin ≥ {cert.worst_margin_lower_bound_db:+.3f} dB over the "
                   "whole parameter box and frequency range, every closed loop robustly stable "
                   f"({len(history)} certifications, {sum(h['boxes'] for h in history)} boxes, {spent:.1f} s){room}")
        return _finish(run, result, cert, history, "certified", message)
    # room for the proof that did not lead to one: the cheapest design left undecided is the answer
    _, _, result, cert = min(undecided, key=lambda u: u[:2])
    if cert.boxes == 0 and cert.notes:  # no search could run: a larger budget would not help
        return _finish(run, result, cert, history, "undecided",
                       f"verified on {result.report.members_checked} sampled members; not certified: "
                       + "; ".join(cert.notes))
    message = (f"verified on {result.report.members_checked} sampled members; certification undecided "
               f"({spent:.1f} s over {len(history)} certifications): {_undecided(cert)}; raise certify.max_seconds "
               f"or certify.max_boxes{room}")
    return _finish(run, result, cert, history, "undecided", message)


def _undecided(cert) -> str:
    """What an undecided certificate left open, with numbers."""
    left = [f"{name} proven ≥ {_fmt(s['lower_bound_db'])} dB" + (f" ({s['reason']})" if s.get("reason") else "")
            for name, s in cert.specs.items() if s["status"] != "certified"]
    if cert.stability["status"] != "certified":
        left.append(f"stability {cert.stability['status']}")
    return (f"{'; '.join(left) or 'a part cannot be certified'} after {cert.boxes} boxes and {cert.seconds:.1f} s, "
            f"{cert.undecided_fraction:.2e} of the volume open")


def _tighter(cert, settings, spent: float, solver) -> list:
    """The specs an undecided certificate leaves with a bound below −tolerance (none proven,
    or a lower one) and no reason, while the budget lasts: with more margin they can be proved."""
    if spent >= settings.max_seconds or solver.time_left() <= 0 or cert.stability["status"] == "counterexample":
        return []
    tol = cert.tolerance_db
    return [name for name, s in cert.specs.items() if s["status"] == "undecided" and not s.get("reason")
            and (s["lower_bound_db"] is None or s["lower_bound_db"] < -tol)]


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
