"""Plain-text rendering of designs and check reports (units beside every value)."""

from __future__ import annotations

import numpy as np

from qftopt.common.verdicts import short_verdict
from qftopt.spec.box import at_box_limits
from qftopt.kinds import kind_of
from qftopt.verify.check import CheckReport
from qftopt.spec.format import Spec


def fmt_value(value: float, unit: str = "") -> str:
    """A number with 4 significant digits and its unit."""
    text = f"{value:.4g}"
    return f"{text} {unit}".rstrip()


PREFIXABLE = ("m", "N", "V", "A", "Pa", "W", "rad")
"""Units :func:`scaled_unit` may give a milli or micro prefix."""


def scaled_unit(largest: float, unit: str) -> tuple:
    """A factor and the prefixed unit that show values up to ``largest`` (in ``unit``) as numbers
    of at least 0.1: ``(1e3, "mm/N")`` for 3.2e-4 m/N. Units not in :data:`PREFIXABLE` (in the
    numerator) stay as they are."""
    head, sep, tail = unit.partition("/")
    if head not in PREFIXABLE or not np.isfinite(largest) or largest <= 0:
        return 1.0, unit
    for factor, prefix in ((1.0, ""), (1e3, "m"), (1e6, "µ")):
        if abs(largest) * factor >= 0.1:
            break
    return factor, f"{prefix}{head}{sep}{tail}"


def format_design(spec: Spec, design: dict) -> str:
    """``Kp = 20 V/m, Ki = 26 V/(m s), ...``."""
    return ", ".join(f"{k} = {fmt_value(v, spec.tunables[k].unit)}" for k, v in design.items())


def format_member(spec: Spec, member: dict) -> str:
    """A member as ``scenario M=2.01 kg b=80 N s/m ...`` (uncertain parameters only)."""
    parts = [member["scenario"]] if member.get("scenario") else []
    if member.get("measured"):
        parts.append(f"measured {member['measured']}")
    for name in spec.uncertain:
        if name in member:
            p = spec.parameters[name]
            parts.append(f"{name}={member[name]:.4g}" + (f" {p.unit}" if p.unit else ""))
    if member.get("origin"):
        parts.append(f"({member['origin']})")
    return " ".join(parts)


def format_report(spec: Spec, report: CheckReport, title: str = "") -> str:
    """The checker's table: one row per spec, then stability and the verdict."""
    lines = []
    if title:
        lines.append(title)
    lines.append(f"  design: {format_design(spec, report.design)}")
    rnd = report.random_members
    drawn = f" ({rnd} random per scenario, seed {report.seed})" if rnd else ""
    lines.append(
        f"  checked {report.members_checked} members{drawn} on {report.grid_points} dense grid points, "
        f"tolerance {report.tolerance_db:g} dB"
    )
    evaluation = report.evaluation
    if evaluation.get("direct"):
        lines.append(f"  evaluation: the zero/pole/gain forms of {', '.join(evaluation['direct'])} disagree with the "
                     f"direct evaluation by up to {evaluation['zpk_gap_db']:.3g} dB: direct values on the grid, in "
                     "the refinement and at the design frequencies")
    if spec.sampled is not None:
        lines.append(f"  {sampled_line(spec)}")
    if spec.measured:
        lines.append(f"  family: {len(spec.measured_labels)} measured plants ({', '.join(spec.measured_labels[:6])}"
                     f"{', ...' if len(spec.measured_labels) > 6 else ''}) x the parametric members; measured blocks "
                     f"{', '.join(spec.measured)} known at their measured frequencies only")
    for note in spec.notes:
        lines.append(f"  note: {note}")
    header = (f"  {'spec':<28} {'kind':<7} {'worst margin':>13}  {'at':>13}  {'verdict':<8} "
              f"{'at design ω':>13}  {'at':>13}  {'':<8} member")
    if report.specs:
        lines.append(header)
    for r in report.specs:
        name = f"{r.label} {r.name}".strip()
        where = format_member(spec, r.member)
        if r.member_low is not None:
            where = f"high: {where}; low: {format_member(spec, r.member_low)}"
        lines.append(
            f"  {name:<28} {r.kind:<7} {r.worst_margin_db:>+10.3f} dB  {r.omega:>8.4g} rad/s  "
            f"{'met' if r.met else 'FAILED':<8} {r.design_frequency_margin_db:>+10.3f} dB  "
            f"{r.design_frequency_omega:>8.4g} rad/s  {'met' if r.design_frequency_met else 'FAILED':<8} {where}"
        )
    if report.specs:
        lines.append("  (design ω: each spec's design_frequencies, or its design grid if it lists none; same members)")
    lines += response_lines(spec, report)
    st = report.stability
    method = st.method
    decided = {"poles": "exact closed-loop poles", "nyquist": "the Nyquist criterion on loop.L (a delayed or measured loop)",
               "poles and nyquist": "exact poles, and the Nyquist criterion on loop.L for the delayed loops",
               "discrete poles (|z| < 1)": "the exact discrete closed-loop poles (|z| < 1)",
               "multivariable nyquist": "the multivariable Nyquist criterion on det(I + PG) (a delayed or measured "
                                        "plant)"}[method]
    if st.stable:
        largest = (f"largest closed-loop pole real part {st.max_real_pole:.4g} 1/s"
                   if np.isfinite(st.max_real_pole) else "no finite pole list")
        if np.isfinite(getattr(st, "max_pole_radius", None) or np.nan):
            largest = f"largest closed-loop |z| {st.max_pole_radius:.6g}, w-plane real part {st.max_real_pole:.4g} 1/s"
        lines.append(f"  stability: all {st.members_checked} members stable ({largest}); decided by {decided}")
    elif st.undecided_count:
        rest = st.unstable_count - st.undecided_count
        lines.append(f"  stability: UNDECIDED for {st.undecided_count} of {st.members_checked} members"
                     + (f", UNSTABLE for {rest}" if rest else "") + f"; by {decided}")
    else:
        lines.append(f"  stability: UNSTABLE for {st.unstable_count} of {st.members_checked} members; decided by "
                     f"{decided}")
    if not st.stable:
        for u in st.unstable_members[:3]:
            if "max_real_pole" in u:
                what = f"pole real part {u['max_real_pole']:+.4g} 1/s"
            elif "undecided" in u:
                what = f"not decidable ({u['undecided']})"
            elif "reason" in u:
                what = u["reason"]
            else:
                what = f"{u['rhp_zeros']} zeros of 1 + L in the right half plane"
            lines.append(f"    {u['function']}: {what} for {format_member(spec, u['member'])}")
    lines.extend(damping_lines(spec, st))
    search = report.instability_search
    if search.get("searched"):
        found = (f"{search['unstable_found']} unstable members found (judged above)" if search["unstable_found"]
                 else "no unstable member found")
        lines.append(f"  instability search from {search['starts']} starts (the least stable sampled members and "
                     f"{search['sobol_points']} scrambled Sobol' points), {search['evaluated']} members evaluated: "
                     f"largest closed-loop pole real part reached {search['max_real_pole']:.4g} 1/s; {found}")
    elif search.get("reason") and spec.uncertain:
        lines.append(f"  instability search: not run ({search['reason']})")
    if method == "nyquist":
        if not st.nyquist_agrees:
            hint = st.disagreements[0].get("hint") if st.disagreements else None
            lines.append(f"  WARNING: the Nyquist count is not an integer for {len(st.disagreements)}+ members"
                         + (f" ({hint})" if hint else ""))
    elif st.nyquist_agrees:
        lines.append(f"  argument-principle count agrees with the poles ({st.nyquist_skipped} members not applicable)")
    else:
        lines.append(f"  WARNING: argument-principle count disagrees with the poles for {len(st.disagreements)}+ members")
    mg = report.margins
    if mg is not None:
        gm = "none (no phase crossover)" if mg.gain_margin_omega is None else (
            f"{mg.gain_margin_db:+.3f} dB at {mg.gain_margin_omega:.4g} rad/s, {format_member(spec, mg.gain_margin_member)}")
        which = "gain margin"
        if mg.gain_margin_omega is not None and mg.gain_margin_db < 0:  # the gain may shrink, not grow, by it
            which = "lower gain margin"
            gm += f" (stable down to {10 ** (mg.gain_margin_db / 20):.3g} x the gain)"
        pm = "none (no gain crossover)" if mg.phase_margin_omega is None else (
            f"{mg.phase_margin_deg:.2f} deg at {mg.phase_margin_omega:.4g} rad/s, "
            f"{format_member(spec, mg.phase_margin_member)}")
        lines.append(f"  loop L = {mg.loop}: worst {which} {gm}")
        lines.append(f"  {'':>{len(mg.loop) + 10}}worst phase margin {pm}")
    if report.specs:
        lines.append(f"  verdict at the design frequencies: {'met' if report.design_frequency_verdict else 'NOT MET'} "
                     f"(worst {report.design_frequency_margin_db:+.3f} dB)")
    if report.design_frequency_verdict and not report.verified:
        lines.append("  passes at the design frequencies but NOT on the dense range with stability: "
                     + report.verdict_summary.split("NOT VERIFIED on the dense range with stability: ", 1)[-1])
    cert = report.certificate
    if cert is not None:  # the certificate before the one verdict line, which is its verdict
        lines.extend(certificate_lines(report))
    lines.append(f"  verdict: {verdict_line(report, spec)}")
    return "\n".join(lines)


_MARGIN_UNITS = {"deg": "°", "dB": " dB", "s": " s", "": ""}


def response_lines(spec: Spec, report: CheckReport) -> list:
    """One line per requirement of the response specs (margins, step): the worst member's figure,
    the margin in the requirement's unit, where, the verdict and the member."""
    responses = report.responses
    if not responses:
        return []
    lines = ["  response specs (each requirement's worst member; a step response's values are per unit step):"]
    for resp in responses:
        kind = kind_of(resp)
        name = f"{resp.label} {resp.name}".strip()
        for q in resp.requirements:
            where = f" at {q.where:.4g} {q.where_unit}" if np.isfinite(q.where) else ""
            lines.append(f"  {name:<28} {resp.kind:<7} {q.meaning}: {kind.figure(q.name, q.value)}, margin "
                         f"{q.margin:+.4g}{_MARGIN_UNITS.get(q.margin_unit, '')}{where}, "
                         f"{'met' if q.met else 'FAILED'} (tolerance {q.tolerance:g}"
                         f"{_MARGIN_UNITS.get(q.margin_unit, '')}), {format_member(spec, q.member)}")
        if resp.horizon is not None:
            lines.append(f"  {'':<28} {'':<7} judged on [0, {resp.horizon:.4g}] s")
        if resp.note:
            lines.append(f"  {'':<28} {'':<7} {resp.note}")
    return lines


def certificate_lines(report: CheckReport) -> list:
    """The certificate's lines, with a note per spec where its worst evaluated margin and the
    checker's worst differ by more than the tolerance, saying why."""
    lines = report.certificate.lines()
    notes = [f"  certify {a['spec']}: worst evaluated {a['worst_evaluated_db']:+.3f} dB, the checker's worst "
             f"{a['checker_worst_db']:+.3f} dB: {a['why']}" for a in report.certificate_agreement() if not a["agrees"]]
    return lines[:-1] + notes + lines[-1:]


def format_pole(pole: dict) -> str:
    """A closed-loop pole (:func:`qftopt.verify.stability.damping`) as ``−0.0001 ± 850.3j 1/s
    (damping ratio 1.1e-07, natural frequency 850.3 rad/s)``."""
    where = f"{pole['pole_real']:.4g} ± {pole['pole_imag']:.4g}j" if pole["pole_imag"] else f"{pole['pole_real']:.4g}"
    return (f"{where} 1/s (damping ratio {pole['damping_ratio']:.3g}, natural frequency "
            f"{pole['natural_frequency']:.4g} rad/s)")


def damping_lines(spec: Spec, st) -> list:
    """The least damped closed-loop pole, the stability degree, and the warnings of nearly
    undamped or nearly marginal stable members (:class:`~qftopt.verify.stability.StabilityResult`)."""
    if st.least_damped is None:
        return []
    least = st.least_damped
    lines = [f"  least damped closed-loop pole {format_pole(least)} in {least['function']} for "
             f"{format_member(spec, least['member'])}; stability degree {st.stability_degree:.4g} 1/s"]
    for w in st.warnings:
        if w["kind"] == "low damping":
            what = f"a closed-loop pole with damping ratio below {w['threshold']:g}"
        else:
            what = (f"a closed-loop pole within the stability degree {w['threshold']:.4g} 1/s of the imaginary axis "
                    "(solve.stability_degree, or 1e-3 times the lowest spec frequency)")
        lines.append(f"  WARNING: {w['members']} stable members have {what}; the worst: {format_pole(w)} in "
                     f"{w['function']} for {format_member(spec, w['member'])}")
    return lines


_LEVELS = {"certified": "certified (a proof over the whole parameter box and frequency range, within the "
                        "certificate's floor)",
           "sampled": "verified on sampled members (not certified: solve --certify proves it)",
           "design_frequencies": "met at the design frequencies only",
           "none": "not verified"}


def certifiable(spec: Spec | None) -> bool:
    """Whether ``--certify`` can prove the spec: continuous rational and delayed models, not
    measured data or a sampled loop."""
    return spec is None or not (spec.measured or getattr(spec, "sampled", None) is not None)


def _not_certifiable(spec: Spec) -> str:
    """Why the certifier does not cover ``spec``, in a few words."""
    if getattr(spec, "sampled", None) is not None:
        return "a sampled loop: the certifier covers continuous loops only"
    return "measured data: certification covers rational and delayed models only"


def verdict_line(report: CheckReport, spec: Spec | None = None) -> str:
    """The one verdict and its level: the certificate's when it decided (certified, or a
    counterexample), else verified or not on N sampled members. ``--certify`` is offered only
    where it can prove (:func:`certifiable`)."""
    verdict = report.verdict
    sampled = f"{report.members_checked} sampled members"
    cert = report.certificate
    if verdict == "CERTIFIED":
        return (f"{cert.describe()} (over the whole parameter box and frequency range); VERIFIED on "
                f"{sampled} (dense range + closed-loop stability)")
    if verdict == "COUNTEREXAMPLE":
        from qftopt.common.verdicts import counterexample_text

        rest = ("the sampled members all pass: the failing member is not among them" if report.verified
                else f"NOT VERIFIED on {sampled} either")
        return f"COUNTEREXAMPLE by the certifier ({counterexample_text(cert.counterexample)}); {rest}"
    if cert is not None:
        return (f"{verdict} on {sampled} (dense range + closed-loop stability); not certified: the certificate is "
                f"{cert.status.upper()}")
    if report.verified:
        if certifiable(spec):
            offer = "sampled, not certified: --certify proves it over the whole box"
        elif spec.measured:
            offer = "sampled at the measured frequencies: measured data cannot be certified"
        else:
            offer = "sampled, not certified: the certifier does not cover sampled loops"
        return f"VERIFIED on {sampled} (dense range + closed-loop stability; {offer})"
    return f"NOT VERIFIED on {sampled} (dense range + closed-loop stability)"


def objective_unit(spec: Spec) -> str:
    """The unit of the objective when it is a single tunable, else ``""``."""
    text = spec.objective_text.strip()
    return spec.tunables[text].unit if text in spec.tunables else ""


def format_round(spec: Spec, entry: dict) -> str:
    """One progress line of ``qftopt solve``."""
    unit = objective_unit(spec)
    if entry["mode"] == "certify":
        bound = entry.get("worst_margin_lower_bound_db")
        cx = entry.get("counterexample")
        what = ""
        if cx is not None:
            what = (f"; counterexample {cx['spec']} {cx['margin_db']:+.3f} dB at {cx['omega']:.4g} rad/s"
                    if cx.get("margin_db") is not None else f"; unstable member, pole real part {cx['pole_real']:+.4g} 1/s")
        return (f"certify {entry['round']:>2}: objective {spec.objective_text} = {fmt_value(entry['objective'], unit)}, "
                f"{entry['status']}, proven worst margin ≥ {'none' if bound is None else f'{bound:+.3f} dB'}, "
                f"{entry['boxes']} boxes, {entry['seconds']:.1f} s{what}")
    return (f"round {entry['round']:>2} [{entry['mode']}]: {entry['samples']} samples, "
            f"{entry['nlp_constraints']} in the NLP, objective {spec.objective_text} = "
            f"{fmt_value(entry['objective'], unit)}, checker worst margin {entry['worst_margin_db']:+.3f} dB "
            f"({entry['members_checked']} members), {entry['seconds']:.2f} s")


def format_solve(spec: Spec, result) -> str:
    """The optimum, the checker's table for it, and the comparison with every reference design."""
    unit = objective_unit(spec)
    lines = []
    if result.status in ("infeasible", "not_found"):
        lines.append(("INFEASIBLE: " if result.status == "infeasible" else "NO DESIGN FOUND: ") + result.message)
        for b in result.binding:
            if b.get("condition"):
                where = f", e.g. {format_member(spec, b['member'])}" if b.get("member") else ""
                lines.append(f"  binding: {b['condition']}{where}")
                continue
            where = format_member(spec, b["member"])
            lines.append(f"  binding: {b['label']} {b['spec']} {b['margin_db']:+.3f} dB at {b['omega']:.4g} rad/s, {where}")
        lines.append("least-violation design:")
    else:
        if result.status == "certified":
            head = f"optimum ({result.certificate.describe()}, over the whole parameter box and frequency range)"
        elif result.verified:
            head = (f"optimum (verified on {result.report.members_checked} sampled members by the checker"
                    + ("; not certified" if result.certificate is None else "") + ")")
        elif result.status == "met_at_design_frequencies":
            head = "optimum of the design-frequency problem (met at the design frequencies and stable, by the checker)"
        else:
            head = f"optimum, NOT verified ({result.status})"
        lines.append(head + ":")
        if result.message:
            lines.append("  " + result.message)
    lines.append(f"  {format_design(spec, result.design)}")
    lines.append(f"  objective {spec.objective_text} = {fmt_value(result.objective, unit)}")
    box = at_box_limits(spec, result.design)
    if box:
        lines.append("  the box decides: " + ", ".join(
            f"{b['name']} = {fmt_value(b['value'], b['unit'])} at its {b['limit']} "
            f"(tunables.{b['name']}.{b['limit']} = {fmt_value(b['bound'], b['unit'])})" for b in box)
            + "; a wider box may give a better design")
    lines.append(format_report(spec, result.report, "checker on this design:"))
    lines.append("comparison (checker verdict on each design):")
    lines.append(f"  {'design':<20} {'objective':>16}  {'worst margin':>13}  verdict")
    name = "least violation" if result.status in ("infeasible", "not_found") else "optimum"
    rows = [(name, result.objective, result.report)] + [
        (n, obj, rep) for n, (rep, obj) in result.references.items()]
    for n, obj, rep in rows:
        lines.append(f"  {n:<20} {fmt_value(obj, unit):>16}  {rep.worst_margin_db:>+10.3f} dB  "
                     f"{short_verdict(rep)}{'' if rep.stable else ' (UNSTABLE)'}")
    cert = result.certificate
    if cert is not None and result.report.certificate is not cert:  # not in the table above
        lines.extend(cert.lines())
    rounds = result.certification_rounds
    if len(rounds) > 1:
        lines.append(f"  certifications: {len(rounds)} ({sum(r['status'] == 'counterexample' for r in rounds)} "
                     "counterexamples entered the exchange)")
    level = _LEVELS[result.report.verdict_level]
    if result.report.verdict_level == "sampled" and cert is not None:  # --certify ran and did not decide
        level = f"verified on sampled members (not certified: the certificate is {cert.status.upper()})"
    elif result.report.verdict_level == "sampled" and not certifiable(spec):
        level = f"verified on sampled members ({_not_certifiable(spec)})"
    lines.append(f"verdict level: {level} (status {result.status})")
    lines.append(f"solve time {result.solve_seconds:.2f} s, {len(result.rounds)} rounds, "
                 f"last NLP {result.nlp.get('variables', 0)} variables x {result.nlp.get('constraints', 0)} "
                 f"constraints, {result.nlp.get('ipopt_iterations', 0)} Ipopt iterations")
    return "\n".join(lines)


def sampled_line(spec) -> str:
    """What a sampled spec's loop is, in one line (sampling time, hold, delay, each controller's map)."""
    loop = spec.sampled
    T = loop.sampling_time
    maps = ", ".join(f"{name} {d.describe()}" for name, d in loop.controllers.items())
    delay = f", computation delay {loop.computation_delay} sample{'s' if loop.computation_delay != 1 else ''}" \
        if loop.computation_delay else ""
    return (f"sampled loop: T = {T:g} s ({1 / T:.6g} Hz), zero-order hold{delay}; controllers: {maps}; "
            f"specs at z = e^(jωT), ω < π/T = {loop.nyquist:.6g} rad/s")
