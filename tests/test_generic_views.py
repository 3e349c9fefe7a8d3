"""The views of a spec that is not the paper's: from its own loop and specs, and never losing a result.

Problems used: a servo ``P = k/(s(s + a))`` with a designed prefilter and a ``tracking`` spec
(built here), a delayed integrator ``P = K·exp(-tau·s)/s`` (closed forms in test_delay.py),
and QFTbx's toolbox-1 (specs/literature/toolbox-1.yaml) with a partial ``views:`` section.
"""

import json
import os
import re

import numpy as np
import pytest
import yaml

import qftopt
from qftopt.cli import main
from qftopt.errors import SpecError
from qftopt.spec import members as mem

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _servo():
    """A type-1 servo, lead controller, designed first-order prefilter, QFT kinds only."""
    return {
        "name": "servo",
        "parameters": {"k": {"min": 1.0, "max": 4.0}, "a": {"min": 0.5, "max": 2.0, "unit": "rad/s"}},
        "tunables": {"kc": {"min": 0.1, "max": 100.0}, "z": {"min": 0.1, "max": 50.0},
                     "p": {"min": 1.0, "max": 500.0}, "f": {"min": 0.1, "max": 100.0}},
        "blocks": {"P": "k/(s*(s + a))", "C": "kc*(s + z)/(s + p)", "F": "1/(s/f + 1)"},
        "loop": {"C": "C", "P": "P", "F": "F"},
        "specs": [
            {"name": "rs", "kind": "robust_stability", "bound": 1.3, "omega": {"min": 0.05, "max": 100}},
            {"name": "trk", "kind": "tracking", "upper": "1.05/(s/3 + 1)", "lower": "0.9/(s/0.5 + 1)**2",
             "omega": {"min": 0.05, "max": 5}},
            {"name": "id", "kind": "input_disturbance", "bound": 0.5, "omega": {"min": 0.05, "max": 10}},
        ],
        "objective": "kc",
        "reference_designs": {"lead": {"kc": 20.0, "z": 1.0, "p": 20.0, "f": 2.0}},
        "check": {"random_members": 20, "worst_case_search": False},
    }


def _delayed(tau=0.5):
    return {
        "name": "delayed-integrator",
        "parameters": {"K": 1.0, "tau": tau},
        "tunables": {"g": {"min": 0.01, "max": 10.0, "initial": 0.5}},
        "blocks": {"P": "K*exp(-tau*s)/s", "C": "g*(s + 1)/(s + 1)"},
        "loop": {"C": "C", "P": "P"},
        "specs": [{"name": "rs", "kind": "robust_stability", "bound": 1.5, "omega": {"min": 0.01, "max": 20}}],
        "objective": "g",
        "check": {"random_members": 0, "worst_case_search": False},
    }


def test_a_spec_without_views_gets_them_from_its_loop_and_specs():
    spec = qftopt.load_spec(_servo())
    v = spec.views
    assert (v.controller, v.plant, v.inner_loop) == ("C", "P", None)
    # tracking expands to trk_upper, trk_lower on F*L/(1+L): the band is that pair
    names = [it.name for it in spec.specs]
    assert v.nodes["band"] == (names.index("trk_upper"), names.index("trk_lower"))
    assert v.reference == spec.specs[names.index("trk_upper")].expr_name
    assert v.disturbance == spec.specs[names.index("id")].expr_name  # (P)/(1 + (L))
    # round frequencies 1-2-5 per decade inside the union of the ranges [0.05, 100] rad/s
    assert v.design_frequencies == (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
    assert v.output_name == "output" and v.settling_time is None and v.reference_prefilter is None


def test_step_responses_of_a_tracking_spec_with_a_designed_prefilter():
    from qftopt.views import plot
    from qftopt.views.timedomain import step_figures

    spec = qftopt.load_spec(_servo())
    design = spec.reference_designs["lead"]
    fig = step_figures(spec, design)
    assert fig.reference is not None and fig.disturbance is not None and fig.y_upper is not None
    # T_U = 1.05/(s/3 + 1): a first-order step to 1.05, 90 % at ln(10)/3 s; T_L ends at 0.9
    assert fig.bounds["rise_time_upper"] == pytest.approx(np.log(10) / 3, rel=2e-3)
    assert fig.y_lower[-1] == pytest.approx(0.9, abs=1e-3)
    # the prefilter F is inside the reference: its final value is F(0)·T(0) = 1 (type-1 loop)
    assert fig.reference[:, -1] == pytest.approx(1.0, abs=1e-3)
    svg = plot.render(plot.steps(spec, {"lead": fig}), formats=("svg",))["svg"].decode()
    assert "paper" not in svg and "x_p" not in svg and "mm per N" not in svg
    assert "output (per unit step)" in svg and "output (per unit disturbance)" in svg


def test_the_report_of_a_spec_without_views_mentions_no_paper(tmp_path):
    from qftopt import report as rp

    spec = qftopt.load_spec(_servo())
    a = rp.analyze(spec, spec.reference_designs["lead"])
    page = re.sub(r"<img[^>]*>", "", rp.render(spec, {"lead": a}))  # the text, not the embedded images
    assert "paper" not in page and "nan" not in page
    assert "T_U 0.768 s" in page  # ln(10)/3 = 0.7675 s, as above


def test_a_delayed_loop_keeps_its_markers_on_the_nichols_chart():
    from qftopt.views import plot
    from qftopt.views.bounds import compute_bounds

    spec = qftopt.load_spec(_delayed())
    design = {"g": 0.5}
    bounds = compute_bounds(spec, design)
    assert bounds.omega[-1] == 20.0
    _, data = plot.nichols(spec, design, bounds)
    lo, hi = data["phase_window"]
    phases = [p for _, p, _ in data["markers"]]
    # closed form: phase of g·exp(-0.5 jω)/(jω) is -90° - 0.5·ω·180/π: -663° at 20 rad/s
    assert min(phases) == pytest.approx(-90 - 0.5 * 20 * 180 / np.pi, abs=0.5)
    assert lo <= min(phases) < lo + 60 and hi == 0.0 and lo < -360


def test_a_bad_views_entry_is_refused_at_load_time(tmp_path):
    raw = _servo()
    raw["views"] = {"controller": "Gc"}
    with pytest.raises(SpecError) as err:
        qftopt.load_spec(raw)
    assert err.value.path == "views.controller" and "'Gc' is not a block" in str(err.value)
    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["solve", str(path), "--quiet", "--json", str(tmp_path / "r.json")]) == 2
    assert not (tmp_path / "r.json").exists()  # refused before any solve


@pytest.fixture(scope="module")
def toolbox_partial(tmp_path_factory):
    """toolbox-1 with a views section that sets only the design frequencies."""
    with open(os.path.join(ROOT, "specs", "literature", "toolbox-1.yaml"), encoding="utf-8") as fh:
        raw = yaml.safe_load(fh)
    raw["views"] = {"design_frequencies": [0.1, 1, 10, 100]}
    path = tmp_path_factory.mktemp("toolbox") / "toolbox-1-views.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return str(path)


def test_a_partial_views_section_keeps_the_spec_s_loop(toolbox_partial):
    spec = qftopt.load_spec(toolbox_partial)
    assert (spec.views.controller, spec.views.plant) == ("C", "P")
    assert spec.views.design_frequencies == (0.1, 1.0, 10.0, 100.0)


@pytest.mark.slow
def test_the_json_is_written_before_the_views(toolbox_partial, tmp_path, monkeypatch, capsys):
    from qftopt import report as rp

    def broken(*args, **kwargs):
        raise SpecError("the views failed", "views")

    monkeypatch.setattr(rp, "analyze_all", broken)
    out = tmp_path / "result.json"
    code = main(["solve", toolbox_partial, "--quiet", "--json", str(out), "--plots", str(tmp_path / "plots")])
    text = capsys.readouterr()
    assert code == 2 and "views: the views failed" in text.err
    data = json.loads(out.read_text())
    # the dense-mode optimum of toolbox-1: C_k = 1645.93 (docs/literature.md, qftopt.solve of the
    # file); rel 1e-3: Ipopt's convergence
    assert data["status"] == "verified" and data["objective"] == pytest.approx(1645.93, rel=1e-3)
    # the text came first too (its head names the verdict level: sampled members, not certified)
    assert "optimum (verified on" in text.out and "sampled members by the checker; not certified)" in text.out
    assert data["at_box_limits"] == []
