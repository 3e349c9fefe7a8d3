"""What a first problem of one's own runs into: a product's high-frequency gain as the objective,
a plant without uncertain parameters, exit codes, lower gain margins, legible Nichols charts
and step figures."""

import copy
import itertools
import os
import re

import control
import numpy as np
import pytest
import yaml
from matplotlib.contour import ContourSet
from matplotlib.path import Path

import qftopt
from qftopt.cli.commands import solve_exit_code
from qftopt.errors import SpecError
from qftopt.evaluate.interop import closed_loops
from qftopt.views import plot
from qftopt.views.bounds import compute_bounds
from qftopt.views.settings import resolve
from qftopt.views.text import format_report
from qftopt.views.timedomain import step_figures

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOICE_COIL = os.path.join(ROOT, "specs", "voice_coil.yaml")


def _voice_coil_raw():
    with open(VOICE_COIL, encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def test_the_objective_may_be_the_high_frequency_gain_of_a_product_of_controllers():
    spec = qftopt.load_spec(VOICE_COIL)  # objective: {hf_gain: Lead*N}
    d = spec.validate_design(spec.reference_designs["hand"])
    value = qftopt.expressions.expr.evaluate(spec.objective, qftopt.expressions.expr.NUMPY, lambda n: d[n])
    # Lead = k(s/z1 + 1)(s/z2 + 1)/((s/p1 + 1)(s/p2 + 1)) tends to k·p1·p2/(z1·z2); the notch
    # (s²/wz² + ...)/(s²/wp² + ...) to wp²/wz²: 0.2084·1500·10/(200·30) · 4000²/4000² = 0.521
    assert float(value) == pytest.approx(0.2084 * 1500 * 10 / (200 * 30), rel=1e-12)
    single = _voice_coil_raw()
    single["objective"] = {"hf_gain": "Lead"}
    assert qftopt.load_spec(single).objective_text == "Lead_k*Lead_p1*Lead_p2/(Lead_z1*Lead_z2)"
    bad = _voice_coil_raw()
    bad["objective"] = {"hf_gain": "Lead*Q"}
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(bad)
    assert err.value.path == "objective.hf_gain" and "a product of them" in str(err.value)


NUMBERS_ONLY = {
    "tunables": {"Kc": {"min": 0.1, "max": 2}},
    "blocks": {"P": "1/(s + 1)", "T": "Kc*P/(1 + Kc*P)"},
    "specs": [{"name": "rs", "kind": "upper", "expr": "T", "bound": 1.2, "omega": {"min": 0.1, "max": 10}}],
    "objective": "Kc",
}


def test_a_plant_of_numbers_loads_without_parameters():
    r = qftopt.check(copy.deepcopy(NUMBERS_ONLY), {"Kc": 1.0})
    # |T| = 1/|jω + 2| at Kc = 1: largest at ω = 0.1, 1/sqrt(4.01); margin 20·log10(1.2·sqrt(4.01))
    assert r.specs[0].worst_margin_db == pytest.approx(20 * np.log10(1.2 * np.sqrt(4.01)), abs=1e-6)
    assert r.members_checked == 1 and r.verified


def test_an_empty_parameters_mapping_says_what_is_missing():
    data = dict(copy.deepcopy(NUMBERS_ONLY), parameters={})
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(data)
    assert err.value.path == "parameters"
    assert "no parameter given" in str(err.value) and "leave 'parameters' out" in str(err.value)


def test_solve_exit_codes_follow_the_status_table_of_the_docs():
    # docs/spec.md: "exit code 0 for the first two, 1 otherwise; with --certify, 0 for certified only"
    with open(os.path.join(ROOT, "docs", "spec.md"), encoding="utf-8") as fh:
        text = fh.read()
    assert "exit code 0 for the first two, 1 otherwise" in text
    table = text[text.index("| `status` | meaning |"):].split("\n\n")[0]
    statuses = []
    for row in table.splitlines()[2:]:
        statuses += re.findall(r"`([a-z_]+)`", row.split("|")[1])
    assert statuses[:2] == ["verified", "certified"] and "met_at_design_frequencies" in statuses
    for i, status in enumerate(statuses):
        assert solve_exit_code(status) == (0 if i < 2 else 1), status
        assert solve_exit_code(status, certify=True) == (0 if status == "certified" else 1), status


def test_a_negative_gain_margin_of_an_unstable_plant_is_named_a_lower_gain_margin():
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "literature", "unstable.yaml"))
    design = spec.reference_designs["qftbx"]
    r = qftopt.check(spec, design)
    mg = r.margins
    assert mg.gain_margin_db < 0 and mg.gain_margin_side == "lower"
    assert r.to_dict()["margins"]["gain_margin_side"] == "lower"
    # python-control on the same member: the gain margin is the factor 10^(gm/20) < 1
    member = {k: v for k, v in mg.gain_margin_member.items() if k in spec.uncertain}
    (_, L), = closed_loops(spec, design, "L", members=[member])
    gm, _, wg, _ = control.margin(L)
    assert 20 * np.log10(gm) == pytest.approx(mg.gain_margin_db, abs=1e-3)
    line = next(x for x in format_report(spec, r).splitlines() if x.startswith("  loop L"))
    assert "worst lower gain margin" in line and f"stable down to {gm:.3g} x the gain" in line


@pytest.fixture(scope="module")
def paper_nichols(paper_spec):
    design = paper_spec.validate_design(paper_spec.reference_designs["hand"])
    bounds = compute_bounds(paper_spec, design, resolve(paper_spec))
    return plot.nichols(paper_spec, design, bounds, "hand: QFT bounds and nominal loop") + (bounds,)


def test_the_nichols_bound_labels_do_not_overlap(paper_nichols):
    fig, data, bounds = paper_nichols
    ax = fig.axes[0]
    fig.canvas.draw()
    texts = [t for t in ax.texts if t.get_text().startswith("B(")]
    assert len(texts) == len(data["labels"]) >= 8  # every bound in view is labelled (9 design ω)
    boxes = [t.get_window_extent() for t in texts]
    for a, b in itertools.combinations(range(len(boxes)), 2):
        assert not boxes[a].overlaps(boxes[b]), (texts[a].get_text(), texts[b].get_text())
    legend = ax.get_legend().get_window_extent()
    assert not any(b.overlaps(legend) for b in boxes)


def test_the_nichols_shading_lies_on_each_bounds_forbidden_side(paper_nichols, paper_spec):
    # Each bound's strip is the band of width forbidden_band_db just inside its forbidden side,
    # so where forbidden regions overlap each bound still shows which side it forbids.
    fig, data, bounds = paper_nichols
    st = resolve(paper_spec)
    mags = np.linspace(st.magnitude_range_db[0], st.magnitude_range_db[1], 481)
    fills = [c for c in fig.axes[0].collections if isinstance(c, ContourSet) and c.filled]
    assert data["phase_window"] == (-360.0, 0.0)  # one period: one strip per bound
    drawn = [b for b in bounds.intersection if not np.all(b.distance_db(mags) > 0)]
    assert len(fills) == len(drawn)
    band = data["forbidden_band_db"]
    for b, fill in zip(drawn, fills):
        dist = b.distance_db(mags)  # positive where allowed (qftopt.views.bounds.Bound.distance_db)
        (path,) = fill.get_paths()
        P, M = np.meshgrid(b.phase_deg, mags, indexing="ij")
        pts = np.column_stack([P.ravel(), M.ravel()])
        d = dist.ravel()
        # inside the filled region: inside an odd number of its rings (a strip round a closed
        # bound is an annulus, its inner ring a hole)
        rings = [Path(ring) for ring in path.to_polygons()]
        inside = np.sum([ring.contains_points(pts) for ring in rings], axis=0) % 2 == 1
        allowed = d > 0.5  # clear of the contour's interpolation
        strip = (d < -0.5) & (d > -band + 0.5)
        deep = d < -band - 0.5  # far inside the forbidden region: left to the bounds drawn over it
        assert not inside[allowed].any()
        assert inside[strip].mean() > 0.95
        assert not inside[deep].any()


def test_each_design_in_the_steps_figure_has_its_own_time_axis():
    data = {
        "parameters": {"k": {"min": 1.0, "max": 1.5}},
        "tunables": {"Kc": {"min": 0.05, "max": 20}},
        "blocks": {"P": "k/(s + 1)", "C": "Kc"},
        "loop": {"C": "C", "P": "P"},
        "specs": [{"name": "rs", "kind": "robust_stability", "bound": 1.3, "omega": {"min": 0.05, "max": 100}}],
        "objective": "Kc",
    }
    spec = qftopt.load_spec(data)
    # closed-loop pole s = −(1 + k·Kc): slowest at k = 1, 1.1 1/s for Kc = 0.1 and 10 1/s for
    # Kc = 9; the simulated time is 8 slowest time constants within [2, 30] s (7.27 s and 2 s)
    figures = {"slow": step_figures(spec, {"Kc": 0.1}), "fast": step_figures(spec, {"Kc": 9.0})}
    assert figures["slow"].t[-1] == pytest.approx(8 / 1.1) and figures["fast"].t[-1] == pytest.approx(2.0)
    fig = plot.steps(spec, figures)
    axes = np.array(fig.axes).reshape(2, 2)
    for row in axes:
        assert row[0].get_xlim() == pytest.approx((0, 8 / 1.1))
        assert row[1].get_xlim() == pytest.approx((0, 2.0))
