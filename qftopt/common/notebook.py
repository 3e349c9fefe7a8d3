"""Short text and HTML views of specs, check reports and results (``repr`` and Jupyter's
``_repr_html_``), as python-control shows its systems.

Only formatting: every value comes from the object shown.
"""

from __future__ import annotations

from html import escape

from qftopt.common.verdicts import short_verdict


def _table(header: list, rows: list) -> str:
    head = "".join(f"<th>{escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _verdict(report) -> str:
    return short_verdict(report)


def _stability(report) -> str:
    st = report.stability
    if st.stable:
        return f"all {st.members_checked} members stable (largest pole real part {st.max_real_pole:.4g} 1/s)"
    return f"{st.unstable_count} of {st.members_checked} members UNSTABLE"


def report_repr(report) -> str:
    """One line: verdict (with the members it judged), worst margin, stability."""
    return (f"CheckReport({_verdict(report)}, worst margin {report.worst_margin_db:+.3f} dB, "
            f"{'stable' if report.stable else 'UNSTABLE'})")


def _spec_rows(report) -> list:
    return [[r.name, r.kind, f"{r.worst_margin_db:+.3f} dB", f"{r.omega:.4g} rad/s", "met" if r.met else "FAILED",
             f"{r.design_frequency_margin_db:+.3f} dB"] for r in report.specs]


def report_html(report) -> str:
    """The spec table and the stability line."""
    table = _table(["spec", "kind", "worst margin", "at", "verdict", "at design ω"], _spec_rows(report))
    cert = report.certificate
    why = "the certificate's verdict" if report.verdict in ("CERTIFIED", "COUNTEREXAMPLE") else \
        "dense range + closed-loop stability" + (f"; certificate {cert.status.upper()}" if cert is not None else "")
    return (f"<div><b>{escape(_verdict(report))}</b> ({escape(why)}), "
            f"tolerance {report.tolerance_db:g} dB{table}"
            f"<p>stability: {escape(_stability(report))}</p></div>")


def result_repr(result) -> str:
    """One line: status, objective, design."""
    design = ", ".join(f"{k}={v:.4g}" for k, v in result.design.items())
    return f"Result(status={result.status!r}, objective={result.objective:.6g}, design={{{design}}})"


def result_html(result) -> str:
    """Status and message, the design, and the checker's table on it."""
    design = _table(["tunable", "value"], [[k, f"{v:.6g}"] for k, v in result.design.items()])
    message = f"<p>{escape(result.message)}</p>" if result.message else ""
    box = result.at_box_limits
    if box:  # the box, not the specs, decided these values
        message += "<p>the box decides: " + escape(", ".join(f"{b['name']} at its {b['limit']}" for b in box)) + "</p>"
    return (f"<div><b>{escape(result.status)}</b>, objective {result.objective:.6g}, "
            f"{len(result.rounds)} rounds, {result.solve_seconds:.2f} s{message}{design}"
            f"{report_html(result.report)}</div>")


def spec_repr(spec) -> str:
    """One line: name, tunables, specs, uncertain parameters."""
    return (f"Spec({spec.name!r}, tunables: {', '.join(spec.free_tunables) or 'none free'}; "
            f"specs: {', '.join(item.name for item in spec.specs)}; uncertain: {', '.join(spec.uncertain) or 'none'})")


def spec_html(spec) -> str:
    """Tunables with their bounds, and the specs with their ranges."""
    tunables = _table(["tunable", "min", "max", "unit", "fixed"],
                      [[t.name, f"{t.min:g}", f"{t.max:g}", t.unit, "" if t.fixed is None else f"{t.fixed:g}"]
                       for t in spec.tunables.values()])
    specs = _table(["spec", "kind", "expression", "ω range (rad/s)", "design frequencies"],
                   [[s.name, s.kind, s.expr_name, f"{s.omega.min:g} – {s.omega.max:g}",
                     "" if s.design_frequencies is None else ", ".join(f"{w:g}" for w in s.design_frequencies)]
                    for s in spec.specs])
    return f"<div><b>{escape(spec.name)}</b> ({escape(spec.file)}){tunables}{specs}</div>"
