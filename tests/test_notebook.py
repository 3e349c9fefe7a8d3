"""Readable repr and Jupyter HTML of specs, check reports and results."""

import qftopt
from test_solve import SMALL


def test_spec_report_and_result_show_their_facts(paper_spec, paper_reports):
    text = repr(paper_spec)
    assert text.startswith("Spec('pneumatic-servo-pi-pressure-feedback'") and "Kp, Ki, K_PL, tau_HP" in text
    html = paper_spec._repr_html_()
    assert html.count("<tr>") == 1 + 4 + 1 + 3  # two header rows, 4 tunables, 3 specs
    report = paper_reports["hand"]
    # a sampled verdict says so, with its members; only a certificate says CERTIFIED
    assert repr(report) == (f"CheckReport(VERIFIED on {report.members_checked} sampled members, worst margin "
                            f"{report.worst_margin_db:+.3f} dB, stable)")
    html = report._repr_html_()
    assert f"VERIFIED on {report.members_checked} sampled members" in html and "CERTIFIED" not in html
    for item in report.specs:
        assert f"<td>{item.name}</td>" in html and f"{item.worst_margin_db:+.3f} dB" in html
    r = qftopt.solve(SMALL, parallel=False)
    assert repr(r).startswith(f"Result(status={r.status!r}, objective={r.objective:.6g}")
    assert f"<b>{r.status}</b>" in r._repr_html_() and "<td>Kp</td>" in r._repr_html_()
