"""Plain-text rendering of designs and check reports (units beside every value)."""

from __future__ import annotations

import numpy as np

from qftopt.spec.box import at_box_limits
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
    lines.append(
        f"  checked {report.members_checked} members on {report.grid_points} dense grid points, "
        f"tolerance {report.tolerance_db:g} dB"
    )
    if spec.measured:
        lines.append(f"  family: {len(spec.measured_labels)} measured plants ({', '.join(spec.measured_labels[:6])}"
                     f"{', ...' if len(spec.measured_labels) > 6 else ''}) x the parametric members; measured blocks "
                     f"{', '.join(spec.measured)} known at their measured frequencies only")
    for note in spec.notes:
        lines.append(f"  note: {note}")
    header = (f"  {'spec':<28} {'kind':<7} {'worst margin':>13}  {'at':>13}  {'verdict':<8} "
              f"{'at design ω':>13}  {'at':>13}  {'':<8} member")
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
    lines.append("  (design ω: each spec's design_frequencies, or its design grid if it lists none; same members)")
    st = report.stability
    method = getattr(st, "method", "poles")
    decided = {"poles": "exact closed-loop poles", "nyquist": "the Nyquist criterion on loop.L (a delayed or measured loop)",
               "poles and nyquist": "exact poles, and the Nyquist criterion on loop.L for the delayed loops"}[method]
    if st.stable:
        largest = (f"largest closed-loop pole real part {st.max_real_pole:.4g} 1/s"
                   if np.isfinite(st.max_real_pole) else "no finite pole list")
        lines.append(f"  stability: all {st.members_checked} members stable ({largest}); decided by {decided}")
    elif getattr(st, "undecided_count", 0):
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
    if method == "nyquist":
        if not st.nyquist_agrees:
            hint = st.disagreements[0].get("hint") if st.disagreements else None
            lines.append(f"  WARNING: the Nyquist count is not an integer for {len(st.disagreements)}+ members"
                         + (f" ({hint})" if hint else ""))
    elif st.nyquist_agrees:
        lines.append(f"  argument-principle count agrees with the poles ({st.nyquist_skipped} members not applicable)")
    else:
        lines.append(f"  WARNING: argument-principle count disagrees with the poles for {len(st.disagreements)}+ members")
    mg = getattr(report, "margins", None)
    if mg is not None:
        gm = "none (no phase crossover)" if mg.gain_margin_omega is None else (
            f"{mg.gain_margin_db:+.3f} dB at {mg.gain_margin_omega:.4g} rad/s, {format_member(spec, mg.gain_margin_member)}")
        pm = "none (no gain crossover)" if mg.phase_margin_omega is None else (
            f"{mg.phase_margin_deg:.2f} deg at {mg.phase_margin_omega:.4g} rad/s, "
            f"{format_member(spec, mg.phase_margin_member)}")
        lines.append(f"  loop L = {mg.loop}: worst gain margin {gm}")
        lines.append(f"  {'':>{len(mg.loop) + 10}}worst phase margin {pm}")
    lines.append(f"  verdict at the design frequencies: {'met' if report.design_frequency_verdict else 'NOT MET'} "
                 f"(worst {report.design_frequency_margin_db:+.3f} dB)")
    if report.design_frequency_verdict and not report.verified:
        lines.append("  passes at the design frequencies but NOT on the dense range with stability: "
                     + report.verdict_summary.split(": ", 1)[-1])
    lines.append(f"  verdict: {'VERIFIED' if report.verified else 'NOT VERIFIED'} (dense range + closed-loop stability)")
    return "\n".join(lines)


def objective_unit(spec: Spec) -> str:
    """The unit of the objective when it is a single tunable, else ``""``."""
    text = spec.objective_text.strip()
    return spec.tunables[text].unit if text in spec.tunables else ""


def format_round(spec: Spec, entry: dict) -> str:
    """One progress line of ``qftopt solve``."""
    unit = objective_unit(spec)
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
        if result.verified:
            head = "optimum (verified by the checker)"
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
                     f"{'VERIFIED' if rep.verified else 'not verified'}{'' if rep.stable else ' (UNSTABLE)'}")
    lines.append(f"solve time {result.solve_seconds:.2f} s, {len(result.rounds)} rounds, "
                 f"last NLP {result.nlp.get('variables', 0)} variables x {result.nlp.get('constraints', 0)} "
                 f"constraints, {result.nlp.get('ipopt_iterations', 0)} Ipopt iterations")
    return "\n".join(lines)
