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
- its budget runs out first (``undecided``, with the proven bound and what is left open, on
  the cheapest design left undecided: room that did not lead to a proof is given back). The
  budget that decides is in boxes (:class:`CertificationBudget`), so the answer is the same on
  an idle machine and a loaded one; ``certify.max_seconds`` over every certification of the
  run is only a safety limit, and the message and the JSON say when it ended the run;
- the re-solve finds no design that meets the samples, or :data:`CERTIFY_ROUNDS`
  certifications all end in a counterexample (``not_found``, with the last counterexample).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass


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
"""The first certification may use this fraction of the run's boxes; a later one the rest."""


@dataclass
class CertificationBudget:
    """The work every certification of one certified synthesis may do together.

    Attributes
    ----------
    boxes : int
        Boxes over every certification (the budget that decides): the first at most
        :data:`FIRST_SLICE` of them, each at most ``per_certification``.
    per_certification : int
        ``certify.max_boxes``.
    seconds : float
        ``certify.max_seconds`` over every certification: a safety limit only. When it ends a
        certification before its boxes, :attr:`timed_out` says so (and so do the message and
        the JSON): that answer depends on the machine's speed.
    boxes_spent : int
    seconds_spent : float
    timed_out : bool
    """

    boxes: int
    per_certification: int
    seconds: float
    boxes_spent: int = 0
    seconds_spent: float = 0.0
    timed_out: bool = False

    @property
    def exhausted(self) -> bool:
        """No box left, or the safety limit has ended a certification."""
        return self.timed_out or self.boxes_spent >= self.boxes

    def allowed(self, first: bool) -> int:
        """Boxes the next certification may examine."""
        left = max(self.boxes - self.boxes_spent, 1)
        return max(1, min(self.per_certification, int(FIRST_SLICE * left) if first else left))

    def settings(self, settings, boxes: int):
        """``settings`` with this budget's ``max_boxes`` and the seconds left of the safety limit."""
        return dataclasses.replace(settings, max_boxes=boxes,
                                   max_seconds=max(self.seconds - self.seconds_spent, 1e-3))

    def spend(self, cert, boxes: int, before=None) -> None:
        """Count a certificate's work (``before``: the certificate it resumed); ``boxes`` was allowed."""
        new_boxes = cert.boxes - (before.boxes if before is not None else 0)
        new_seconds = cert.seconds - (before.seconds if before is not None else 0.0)
        allowed_seconds = max(self.seconds - self.seconds_spent, 1e-3)
        self.boxes_spent += new_boxes
        self.seconds_spent += new_seconds
        if cert.status == "undecided" and cert.state is not None and new_boxes < boxes \
                and new_seconds >= allowed_seconds:
            self.timed_out = True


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


def certify_result(run, result):
    """Certify a verified optimum, re-solving on counterexamples.

    Parameters
    ----------
    run : qftopt.synthesis.rounds.Rounds
        The rounds that produced ``result``; their exchange (samples and all) carries over to
        the re-solves.
    result : qftopt.synthesis.rounds.Result

    Returns
    -------
    Result
        The final answer, with ``certificate`` and ``certification_rounds``.
    """
    from qftopt.certify import certify

    spec, opts, exchange = run.spec, run.opts, run.exchange
    settings = decision_settings(opts.certify_settings or spec.certify)
    if result.status != "verified":
        result.message = (result.message + "; " if result.message else "") + \
            "not certified: the sampled checker does not verify the design"
        return result
    budget = CertificationBudget(opts.certify_boxes, settings.max_boxes, settings.max_seconds)
    history: list = []
    undecided: list = []  # (objective, order, result, certificate) of each undecided certification
    while True:
        t0 = time.perf_counter()
        boxes = budget.allowed(first=not history)
        cert = certify(spec, result.design, budget.settings(settings, boxes), tolerance_db=result.report.tolerance_db)
        budget.spend(cert, boxes)
        while cert.status == "undecided" and cert.state is not None and not _tighter(cert, budget, exchange) \
                and not budget.exhausted and exchange.time_left() > 0:
            # nothing to give room to (a closed loop's zero exclusion is what is open): the same
            # searches go on with the rest of the budget
            before, boxes = cert, budget.allowed(first=False)
            cert = certify(spec, result.design, budget.settings(settings, boxes),
                           tolerance_db=result.report.tolerance_db, resume=cert)
            budget.spend(cert, boxes, before)
        cert.state = None  # the searches are not kept with the answer
        cert.withdraw_if_contradicted(result.report)
        entry = {"round": len(history) + 1, "design": dict(result.design), "objective": result.objective,
                 "status": str(cert.status), "worst_margin_lower_bound_db": _num(cert.worst_margin_lower_bound_db),
                 "counterexample": None if cert.counterexample is None else cert.counterexample.to_dict(),
                 "boxes": cert.boxes, "seconds": cert.seconds,
                 "stopped_by_time_limit": budget.timed_out and cert.status == "undecided"}
        history.append(entry)
        if opts.progress is not None:
            opts.progress(dict(entry, mode="certify", samples=exchange.samples.candidates,
                               nlp_constraints=exchange.last_size.get("constraints", 0),
                               worst_margin_db=result.report.worst_margin_db,
                               members_checked=result.report.members_checked, seconds=time.perf_counter() - t0))
        tighter = _tighter(cert, budget, exchange) if cert.status != "certified" else []
        if cert.status == "undecided" or tighter:
            undecided.append((result.objective, len(undecided), result, cert))
        if tighter and len(history) < CERTIFY_ROUNDS:
            room = exchange.back_off(tighter, BACKOFF_TOLERANCES * spec.check.tolerance_db)
            entry["backoff_db"] = {spec.specs[k].name: v for k, v in room.items()}
            x = run.minimize(exchange.scaling.to_x(result.design), local=True)
            if x is None:
                _, _, result, cert = min(undecided, key=lambda u: u[:2])
                return _finish(run, result, cert, history, "undecided",
                               f"no design meets the samples with room for the proof of {', '.join(tighter)}; "
                               f"undecided on the cheapest verified design: {_undecided(cert)}")
            result = run.result(x)
            if result.status != "verified":
                return _finish(run, result, None, history, result.status,
                               result.message + f"; certification stopped after {len(history)} certifications")
            continue
        if cert.status != "counterexample":
            break
        out_of_budget = budget.exhausted or exchange.time_left() <= 0
        if len(history) >= CERTIFY_ROUNDS or out_of_budget:
            return _finish(run, result, cert, history, "not_found", _still_failing(cert, history, out_of_budget, budget))
        exchange.add_counterexample(cert.counterexample)
        x = run.minimize(exchange.scaling.to_x(result.design), local=True)
        if x is None:
            return _finish(run, result, cert, history, "not_found",
                           f"after counterexample {len(history)} ({_describe(cert.counterexample)}) no design meets "
                           "the samples: a local search, not a proof that none exists")
        result = run.result(x)
        if result.status != "verified":
            return _finish(run, result, None, history, result.status,
                           result.message + f"; certification stopped after {len(history)} counterexamples")
    backoff = exchange.samples.backoff_db
    room = ("; room for the proof: " + ", ".join(f"{spec.specs[k].name} samples asked {v:.3g} dB beyond the spec"
                                                  for k, v in sorted(backoff.items()))) if backoff else ""
    if cert.status == "certified":
        message = (f"certified: every spec's proven worst margin ≥ {cert.worst_margin_lower_bound_db:+.3f} dB over the "
                   "whole parameter box and frequency range, every closed loop robustly stable "
                   f"({len(history)} certifications, {sum(h['boxes'] for h in history)} boxes){room}")
        return _finish(run, result, cert, history, "certified", message)
    # room for the proof that did not lead to one: the cheapest design left undecided is the answer
    _, _, result, cert = min(undecided, key=lambda u: u[:2])
    if cert.boxes == 0 and cert.notes:  # no search could run: a larger budget would not help
        return _finish(run, result, cert, history, "undecided",
                       f"verified on {result.report.members_checked} sampled members; not certified: "
                       + "; ".join(cert.notes))
    message = (f"verified on {result.report.members_checked} sampled members; certification undecided "
               f"({budget.boxes_spent} boxes over {len(history)} certifications): {_undecided(cert)}; "
               f"{_raise(budget)}{room}")
    return _finish(run, result, cert, history, "undecided", message)


def _undecided(cert) -> str:
    """What an undecided certificate left open, with numbers."""
    left = [f"{name} proven ≥ {_fmt(s['lower_bound_db'])} dB" + (f" ({s['reason']})" if s.get("reason") else "")
            for name, s in cert.specs.items() if s["status"] != "certified"]
    if cert.stability["status"] != "certified":
        left.append(f"stability {cert.stability['status']}")
    return (f"{'; '.join(left) or 'a part cannot be certified'} after {cert.boxes} boxes, "
            f"{cert.undecided_fraction:.2e} of the volume open")


def _raise(budget: CertificationBudget) -> str:
    """What to raise for a decision: the boxes, or, when the safety limit ended it, the seconds."""
    if budget.timed_out:
        return (f"the safety limit certify.max_seconds = {budget.seconds:g} s ended it before its {budget.boxes} "
                "boxes (an answer that depends on the machine's speed): raise certify.max_seconds")
    return f"raise --max-boxes (solve.certify_boxes = {budget.boxes})"


def _tighter(cert, budget: CertificationBudget, exchange) -> list:
    """The specs that more margin could prove (:meth:`qftopt.certify.Certificate.needs_room`),
    while the budget lasts."""
    if budget.exhausted or exchange.time_left() <= 0:
        return []
    return cert.needs_room()


def _finish(run, result, cert, history: list, status: str, message: str):
    result.certificate = cert
    result.report.certificate = cert if cert is not None and result.design == result.report.design else None
    result.certification_rounds = history
    result.status, result.message = status, message
    result.solve_seconds = time.perf_counter() - run.exchange.t0
    if status == "not_found" and cert is not None and cert.counterexample is not None \
            and cert.counterexample.get("margin_db") is not None:
        result.least_violation_db = max(0.0, -float(cert.counterexample["margin_db"]))
    return result


def _still_failing(cert, history: list, out_of_budget: bool, budget: CertificationBudget) -> str:
    if out_of_budget:
        why = ("the safety limit certify.max_seconds ended the certifications" if budget.timed_out
               else f"the certification budget of {budget.boxes} boxes ran out")
    else:
        why = f"{len(history)} certifications"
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
