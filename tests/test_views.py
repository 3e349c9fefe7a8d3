"""QFT views: bounds B(ω), prefilter fit, time responses, plots, report, and their CLI.

Reference values and where they come from:
- the paper (shared/paper/qft-pi-pressure-feedback-pneumatic.md): B(35), B(45) penetrated by
  the PI-only loop (Fig. 3 text); T_L 90 % rise time 0.7 s, T_U 2 % overshoot (text after (13));
  the PI-only disturbance response oscillates, the pressure loop removes it (Fig. 8 text);
- docs/paper.md: the paper's F (16) held fixed misses T_L by ≈ 0.5 dB near 3 rad/s
  for the nominal member with the hand loop;
- closed forms: the M-circle on the Nichols chart; a first-order lag's 90 % rise time τ·ln 10;
  a second-order step's overshoot exp(−πζ/√(1−ζ²)).
"""

import argparse

import control
import numpy as np
import pytest

import qftopt
from qftopt.views import bounds as bd
from qftopt.spec import members as mem
from qftopt.views import plot
from qftopt.views import prefilter as pf
from qftopt import report as rp
from qftopt.views import timedomain as td
from qftopt.cli.views import add_subcommands
from qftopt.errors import OutputError, SpecError
from qftopt.evaluate.response import db, frequency_response
from qftopt.views.settings import ViewSettings, evaluate_with, nominal_loop, resolve


@pytest.fixture(scope="module")
def hand(paper_spec):
    return paper_spec.reference_designs["hand"]


@pytest.fixture(scope="module")
def pi_only(paper_spec):
    return paper_spec.reference_designs["pi_only"]


@pytest.fixture(scope="module")
def bounds_hand(paper_spec, hand):
    return bd.compute_bounds(paper_spec, hand)


@pytest.fixture(scope="module")
def bounds_pi(paper_spec, pi_only):
    return bd.compute_bounds(paper_spec, pi_only)


@pytest.fixture(scope="module")
def analyses(paper_spec, paper_reports):
    return {n: rp.analyze(paper_spec, paper_spec.reference_designs[n], report=paper_reports[n])
            for n in ("hand", "pi_only")}


# ----------------------------------------------------------------------------- bounds


def test_robust_stability_bound_of_one_member_is_the_m_circle(paper_spec, hand):
    # |L/(1+L)| ≤ M  ⇔  (M²−1)r² + 2M²cosφ·r + M² ≥ 0: forbidden between the two roots (closed form).
    M = 1.24
    b = bd.compute_bounds(paper_spec, hand, ViewSettings(design_frequencies=(10.0,)), family=mem.nominal(paper_spec))
    bound = b.per_spec["robust_stability"][0]
    checked = 0
    for phi, iv in zip(bound.phase_deg, bound.intervals):
        c = np.cos(np.radians(phi))
        disc = M ** 4 * c ** 2 - M ** 2 * (M ** 2 - 1)
        if disc <= 1e-9 or c >= 0:
            assert iv == [(-np.inf, np.inf)]
            continue
        r1, r2 = sorted(np.roots([M ** 2 - 1, 2 * M ** 2 * c, M ** 2]).real)
        assert len(iv) == 2 and iv[0][0] == -np.inf and iv[1][1] == np.inf
        np.testing.assert_allclose([iv[0][1], iv[1][0]], 20 * np.log10([r1, r2]), atol=1e-7)
        checked += 1
    assert checked > 50  # phases near −180° have a forbidden interval


def test_bounds_agree_with_brute_force_on_a_grid_of_loops(paper_spec, hand, bounds_hand):
    # Independent of the Möbius fit and the quadratic: evaluate T and TD themselves with Gc = L0/Pe_nom.
    st = resolve(paper_spec)
    fam = bounds_hand.template.family
    rng = np.random.default_rng(1)
    for j in (2, 6, 7):  # 2, 35, 45 rad/s
        w = bounds_hand.omega[j:j + 1]
        ph = rng.uniform(-360, 0, 400).round()  # on the 1° phase grid
        mg = rng.uniform(-30, 40, 400)
        L0 = 10 ** (mg / 20) * np.exp(1j * np.radians(ph))
        pe = bounds_hand.template.pe_nom[j]
        ok = np.ones(len(L0), dtype=bool)
        for item in paper_spec.specs:
            f = evaluate_with(paper_spec, fam, hand, {"f": item.expr}, np.repeat(w, len(L0)),
                              {st.controller: (L0 / pe)[None, :]})["f"]
            fdb = db(f)
            if item.kind == "upper":
                bound = db(qftopt.evaluate.response.bound_response(paper_spec, item.bounds["bound"], w))[0]
                ok &= fdb.max(axis=0) <= bound
            else:
                allowed = db(qftopt.evaluate.response.bound_response(paper_spec, item.bounds["upper"], w) /
                             qftopt.evaluate.response.bound_response(paper_spec, item.bounds["lower"], w))[0]
                ok &= fdb.max(axis=0) - fdb.min(axis=0) <= allowed
        dist = np.array([bounds_hand.intersection[j].distance_db(np.array([m]))[int(p + 360), 0] for p, m in zip(ph, mg)])
        clear = np.abs(dist) > 1e-6
        assert clear.sum() > 390
        np.testing.assert_array_equal(bounds_hand.intersection[j].allowed(ph, mg)[clear], ok[clear])
        assert (~ok).sum() > 10 and ok.sum() > 10  # both sides are exercised


def test_hand_loop_is_allowed_at_every_design_frequency_as_the_checker_says(
        paper_spec, hand, bounds_hand, paper_reports):
    assert paper_reports["hand"].verified  # the checker's verdict (checker test suite: margins +0.34/+0.36/+0.06 dB)
    lm = bounds_hand.loop_margins(paper_spec, hand)
    st = resolve(paper_spec)
    loop = nominal_loop(paper_spec, hand, st, bounds_hand.omega)
    # the same margins straight from the design's own closed loops on the template members
    direct = frequency_response(paper_spec, bounds_hand.template.family, hand,
                                {it.name: it.expr for it in paper_spec.specs}, bounds_hand.omega)
    for k, item in enumerate(paper_spec.specs):
        f = db(direct[item.name])
        if item.kind == "upper":
            expect = db(qftopt.evaluate.response.bound_response(paper_spec, item.bounds["bound"], bounds_hand.omega)) - f.max(axis=0)
        else:
            expect = bounds_hand.template.level[k] - (f.max(axis=0) - f.min(axis=0))
        inside = ~np.isnan(lm[item.name])
        np.testing.assert_allclose(lm[item.name][inside], expect[inside], atol=1e-6)
        assert np.all(lm[item.name][inside] > 0)
    assert np.isnan(lm["tracking_spread"][0])  # 0.5 rad/s is outside the spread spec's range (1–100 rad/s)
    for j, b in enumerate(bounds_hand.intersection):
        assert b.allowed(np.degrees(np.angle(loop[j])), db(loop[j]))


def test_pi_only_loop_penetrates_b35_or_b45(paper_spec, pi_only, bounds_pi, paper_reports):
    # The paper (Fig. 3): "L_O,nom is observed to penetrate the high-frequency bounds B(35) and B(45)".
    lm = bounds_pi.loop_margins(paper_spec, pi_only)
    loop = nominal_loop(paper_spec, pi_only, resolve(paper_spec), bounds_pi.omega)
    j35, j45 = list(bounds_pi.omega).index(35.0), list(bounds_pi.omega).index(45.0)
    inside = [bounds_pi.intersection[j].allowed(np.degrees(np.angle(loop[j])), db(loop[j])) for j in (j35, j45)]
    assert not all(inside)
    assert lm["disturbance"][j45] < 0  # measured −0.12 dB on the 33 design members
    # the checker agrees: (14) fails between 35 and 45 rad/s (measured −1.32 dB at 38.5 rad/s)
    dist = next(r for r in paper_reports["pi_only"].specs if r.name == "disturbance")
    assert not dist.met and 30 < dist.omega < 50


def _segments_one_phase_at_a_time(margin_fn, phase_deg, edges):
    """The allowed intervals by their definition: per phase, one loop value inside each
    segment between consecutive distinct edges (20 dB beyond the outer ones) decides it."""
    out = []
    for i, e in enumerate(edges):
        e = np.unique(e[np.isfinite(e)])
        pts = np.concatenate([[-np.inf], e, [np.inf]])
        mids = np.concatenate([[e[0] - 20.0] if len(e) else [0.0], (e[1:] + e[:-1]) / 2,
                               [e[-1] + 20.0] if len(e) else []])
        ok = margin_fn(10 ** (mids / 20) * np.exp(1j * np.radians(phase_deg[i]))) >= 0
        iv = []
        for s, good in enumerate(ok):
            if good and iv and iv[-1][1] == pts[s]:
                iv[-1] = (iv[-1][0], float(pts[s + 1]))
            elif good:
                iv.append((float(pts[s]), float(pts[s + 1])))
        out.append(iv)
    return out


@pytest.mark.parametrize("chunk", [bd._CHUNK, 5000])  # one block per width, and many blocks
def test_segments_of_all_phases_at_once_equal_one_phase_at_a_time(bounds_hand, paper_spec, monkeypatch, chunk):
    monkeypatch.setattr(bd, "_CHUNK", chunk)
    tpl = bounds_hand.template
    phase = bounds_hand.phase_deg
    st = resolve(paper_spec)
    checked = 0
    for k, item in enumerate(paper_spec.specs):
        for j in (0, 4, 7):
            if item.kind == "spread":
                edges = bd._spread_edges(tpl, k, j, phase, st.magnitude_range_db)
            else:
                edges = bd._quadratic_edges(tpl, k, j, phase)
            fn = (lambda loop, k=k, j=j: bd.margins(tpl, k, j, loop))
            got = bd._segments(fn, phase, edges, len(tpl.family))
            assert got == _segments_one_phase_at_a_time(fn, phase, edges)
            checked += sum(len(iv) != 1 or iv[0] != (-np.inf, np.inf) for iv in got)
    assert checked > 500  # phases with a bound, not only the all-allowed ones


def test_template_margins_are_the_worst_member_in_db(bounds_hand, paper_spec):
    tpl = bounds_hand.template
    rng = np.random.default_rng(2)
    loop = 10 ** (rng.uniform(-30, 40, (7, 11)) / 20) * np.exp(1j * rng.uniform(-2 * np.pi, 0, (7, 11)))
    for k, item in enumerate(paper_spec.specs):
        j = 5
        a, b, c, d = (x[:, j][:, None, None] for x in tpl.coeffs[k])
        f = 20 * np.log10(np.abs((a + b * loop) / (c + d * loop)))  # each member's |f| in dB
        lv = tpl.level[k][j]  # the allowed level in dB: 20log|W|, or the allowed spread
        want = {"upper": lambda: lv - f.max(axis=0), "lower": lambda: f.min(axis=0) - lv,
                "spread": lambda: lv - (f.max(axis=0) - f.min(axis=0))}[item.kind]()
        np.testing.assert_allclose(bd.margins(tpl, k, j, loop), want, rtol=0, atol=1e-12)


def test_bounds_reject_a_spec_not_bilinear_in_the_controller(raw, hand):
    raw["blocks"]["Tsq"] = "T*T"
    raw["specs"].append({"name": "sq", "kind": "upper", "expr": "Tsq", "bound": 2, "omega": {"min": 1, "max": 10}})
    spec = qftopt.load_spec(raw)
    with pytest.raises(SpecError, match="bilinear"):
        bd.template(spec, hand, ViewSettings(design_frequencies=(2.0,)))


# ----------------------------------------------------------------------------- prefilter


def test_paper_prefilter_misses_absolute_tracking_by_half_a_db_near_3_rad_s(paper_spec, hand):
    # docs/paper.md: the hand design with F (16) misses absolute tracking by 0.512 dB on the nominal member at 2.85 rad/s.
    data = pf.tracking_data(paper_spec, hand, family=mem.nominal(paper_spec))
    m = pf.tracking_margins(pf.reference_prefilter(paper_spec), data)
    assert m.min() == pytest.approx(-0.512, abs=0.01)  # measured −0.512 dB
    assert data["omega"][np.argmin(m)] == pytest.approx(2.85, abs=0.05)  # measured 2.851 rad/s
    # the lower bound binds: |F·T| < |T_L| there
    i = np.argmin(m)
    assert db(pf.reference_prefilter(paper_spec)(1j * data["omega"][i])) + data["tmin_db"][i] < data["tl_db"][i]


def test_fitted_prefilter_meets_absolute_tracking_for_every_checked_member(paper_spec, analyses):
    a = analyses["hand"]
    f = a["prefilter"]
    assert abs(f(0.0) - 1.0) < 1e-12  # F(0) = 1 by construction
    assert len(f.num) == 2 and len(f.den) == 3 and f.den[0] == 1.0
    np.testing.assert_allclose(np.polyval(f.num, 2j) / np.polyval(f.den, 2j),
                               f.k * (2j + f.zeros[0]) / ((2j + f.poles[0]) * (2j + f.poles[1])), rtol=1e-12)
    # best possible is half the spread margin at 1 rad/s (checker: +0.062 dB) → +0.031 dB
    assert f.margin_db == pytest.approx(0.031, abs=0.002)
    report = a["prefilter_check"]
    assert report.verified, [(s.name, s.worst_margin_db) for s in report.specs]
    assert [s.name for s in report.specs] == ["tracking_upper", "tracking_lower"]
    # the paper's F on the checker's members: worse than −0.5 dB (measured −0.552 dB at 2.92 rad/s)
    assert a["reference_f"]["margin_db"] < -0.5 and 2 < a["reference_f"]["omega"] < 4
    assert a["reference_f"]["nominal_margin_db"] == pytest.approx(-0.512, abs=0.01)


def test_paper_prefilter_fails_the_checker(paper_spec, hand):
    report = pf.verify_absolute_tracking(paper_spec, hand, pf.reference_prefilter(paper_spec))
    low = next(s for s in report.specs if s.name == "tracking_lower")
    assert not report.verified and low.worst_margin_db < -0.5 and 2 < low.omega < 4
    assert report.margins is None  # F is outside the loop: the design's own check has its margins


# ----------------------------------------------------------------------------- time domain


def test_first_order_rise_time_is_tau_ln10():
    tau = 0.3
    t = np.linspace(0, 3, 30001)
    y = td.step(td.tf_from_zpk(1 / tau, np.array([]), np.array([-1 / tau])), t)
    assert td.rise_time(t, y, 1.0) == pytest.approx(tau * np.log(10), rel=1e-5)
    assert td.overshoot(y, 1.0) == 0.0
    # e^{−t/τ} falls below 2 % of its peak at τ·ln 50
    assert td.settling_time(t, np.exp(-t / tau)) == pytest.approx(tau * np.log(50), rel=1e-4)


def test_second_order_overshoot_closed_form():
    zeta, wn = 0.5, 4.0
    t = np.linspace(0, 6, 60001)
    y = td.step(control.TransferFunction([wn ** 2], [1, 2 * zeta * wn, wn ** 2]), t)
    assert td.overshoot(y, 1.0) == pytest.approx(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2)), rel=1e-4)


def test_time_figures_hand_against_pi_only(paper_spec, analyses):
    hand, pi = analyses["hand"]["time"], analyses["pi_only"]["time"]
    b = hand["bounds"]
    assert b["rise_time_lower"] == pytest.approx(0.7, abs=0.01)  # paper: T_L 90 % rise time 0.7 s
    assert b["overshoot_upper"] == pytest.approx(2.0, abs=0.1)  # paper: T_U 2 % overshoot
    assert 0.15 < b["rise_time_upper"] < 0.21  # paper says 0.2 s; measured 0.166 s
    for s in (hand, pi):  # every member's rise time between those of T_U and T_L
        assert b["rise_time_upper"] < s["rise_time_90"]["min"] <= s["rise_time_90"]["max"] < b["rise_time_lower"]
    # measured: hand 1.74 %, pi_only 3.01 % worst overshoot with the fitted F
    assert hand["overshoot"]["value"] < pi["overshoot"]["value"]
    # Fig. 8: without the pressure loop the disturbance response oscillates
    def extrema(y):
        return max(int(np.sum(np.diff(np.sign(np.diff(r))) != 0)) for r in y)

    assert extrema(analyses["hand"]["steps"].disturbance) <= 2 < extrema(analyses["pi_only"]["steps"].disturbance)
    # neither meets "< 2 % of peak after 0.8 s" for every member (measured 1.64 s and 1.47 s)
    assert hand["disturbance_settling_2pct"]["value"] > 0.8 and pi["disturbance_settling_2pct"]["value"] > 0.8


# ----------------------------------------------------------------------------- plots and report


def test_a_figure_gives_the_same_bytes_in_another_process():
    # no time stamp and fixed SVG element ids: the same figure is the same file
    import hashlib
    import subprocess
    import sys

    code = ("import hashlib; from qftopt.views import plot; f, ax = plot.plt.subplots(); "
            "ax.semilogx([1, 10, 100], [3, 1, 2], label='L'); ax.fill_between([1, 10, 100], [0, 1, 0], [1, 2, 1]); "
            "ax.legend(); ax.set_title('t'); r = plot.render(f); "
            "print(*(hashlib.sha256(r[k]).hexdigest() for k in ('png', 'svg')))")
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
            for _ in range(2)]
    assert runs[0] == runs[1] and len(runs[0].split()) == 2


def test_plots_write_png_and_svg_with_checked_data(paper_spec, hand, analyses, tmp_path):
    a = analyses["hand"]
    fig, data = plot.nichols(paper_spec, hand, a["bounds"])
    loop = nominal_loop(paper_spec, hand, resolve(paper_spec), a["bounds"].omega)
    np.testing.assert_allclose([m[2] for m in data["markers"]], db(loop), atol=1e-9)
    assert all(-360 <= m[1] <= 0 for m in data["markers"])
    paths = plot.save(fig, str(tmp_path / "n"))
    fig, fam = plot.families(paper_spec, hand, mem.design_members(paper_spec), a["prefilter"])
    rs = fam["robust_stability"]
    assert np.all(rs["max_db"] <= rs["bound_db"])  # hand meets (11)
    assert np.all(fam["absolute_tracking"]["max_db"] <= db(qftopt.evaluate.response.bound_response(
        paper_spec, paper_spec.specs[2].bounds["upper"], fam["absolute_tracking"]["omega"])) + 1e-9)
    paths += plot.save(fig, str(tmp_path / "f"))
    paths += plot.save(plot.steps(paper_spec, {n: x["steps"] for n, x in analyses.items()}), str(tmp_path / "s"))
    for p in paths:
        content = open(p, "rb").read()
        assert len(content) > 5000
        assert content.startswith(b"\x89PNG") if p.endswith(".png") else b"<svg" in content[:2000]


@pytest.mark.slow
def test_report_is_html_with_every_design_and_margin(paper_spec, analyses, tmp_path):
    from html.parser import HTMLParser

    page = rp.render(paper_spec, analyses, optimum_name="hand", extra={"solver": "test, 0 s"})
    tags = []

    class P(HTMLParser):
        def handle_starttag(self, tag, attrs):
            tags.append(tag)

    P().feed(page)
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert tags.count("img") == 5  # 2 Nichols + 2 families + 1 steps, embedded
    assert "data:image/png;base64," in page and "src=\"http" not in page
    for name in ("hand", "pi_only", "(optimum)", "VERIFIED", "NOT VERIFIED", "rad/s", "mm/N"):
        assert name in page
    r = analyses["pi_only"]["check"].specs[1]
    assert f"{r.worst_margin_db:+.3f} dB" in page  # the checker's (14) margin of pi_only
    out = rp.write_report(paper_spec, {}, str(tmp_path / "r.html"), analyses=analyses)
    assert open(out, encoding="utf-8").read().count("<h2>Design ") == 2


def _harness():
    parser = argparse.ArgumentParser()
    add_subcommands(parser.add_subparsers(dest="command"))
    return parser


def test_cli_views_reject_bad_input(tmp_path):
    from conftest import PAPER

    p = _harness()
    args = p.parse_args(["report", PAPER, "--design", "nope", "--out", str(tmp_path / "r.html")])
    with pytest.raises(SpecError, match="unknown design 'nope'"):
        args.func(args)
    args = p.parse_args(["report", PAPER, "--design", "hand", "--out", str(tmp_path / "r.txt")])
    with pytest.raises(OutputError, match="html"):
        args.func(args)
    f = tmp_path / "file"
    f.write_text("x")
    args = p.parse_args(["plot", PAPER, "--design", "hand", "--out", str(f)])
    with pytest.raises(OutputError, match="folder"):
        args.func(args)
    args = p.parse_args(["plot", PAPER, "--out", str(tmp_path)])
    with pytest.raises(SpecError, match="--design"):
        args.func(args)


@pytest.mark.slow
def test_cli_plot_and_report_end_to_end(tmp_path):
    from conftest import PAPER

    p = _harness()
    args = p.parse_args(["plot", PAPER, "--design", "hand", "--out", str(tmp_path / "plots")])
    assert args.func(args) == 0
    assert sorted(x.name for x in (tmp_path / "plots").iterdir()) == [
        "families_hand.png", "families_hand.svg", "nichols_hand.png", "nichols_hand.svg", "steps.png", "steps.svg"]
    args = p.parse_args(["report", PAPER, "--design", "hand", "--design", "pi_only", "--out", str(tmp_path / "r.html")])
    assert args.func(args) == 1  # pi_only is not verified
    assert "pi_only" in (tmp_path / "r.html").read_text(encoding="utf-8")


def test_batched_step_responses_equal_one_system_at_a_time():
    # qftopt.views.timedomain.steps simulates STEP_BATCH systems as one block-diagonal system; each
    # output must be that system's own step response (python-control, one at a time), for
    # systems of different orders, with feedthrough, lightly damped, and over several batches.
    rng = np.random.default_rng(3)
    systems = [control.tf([2.0], [1.0]), control.tf([1.0, 3.0], [1.0, 2.0]),
               control.tf([25.0], [1.0, 0.1, 25.0])]
    systems += [control.tf([rng.uniform(1, 5)], np.poly(-rng.uniform(0.5, 8.0, size=k)))
                for k in rng.integers(1, 5, size=2 * td.STEP_BATCH)]
    t = np.linspace(0.0, 6.0, 1201)
    batched = td.steps(systems, t)
    assert batched.shape == (len(systems), len(t))
    for sys, y in zip(systems, batched):
        alone = td.step(sys, t)
        assert np.max(np.abs(y - alone)) <= 1e-10 * np.max(np.abs(alone))


def test_the_prefilter_check_takes_the_spread_s_own_bounds_whatever_precedes_it(paper_spec):
    """A ``tracking`` QFT kind expands into two specs, so raw and expanded positions differ
    after it: the prefilter's check spec takes the tracking spread's bounds from the spread
    itself (here a tracking kind on L with prefilter 1 is put first)."""
    from qftopt.expressions.expr import to_text
    from qftopt.views.prefilter import Prefilter, with_prefilter_spec

    raw = dict(paper_spec.raw)
    extra = {"name": "loose", "kind": "tracking", "prefilter": "1", "upper": 10, "lower": 0.001,
             "omega": {"min": 0.1, "max": 10}}
    raw["specs"] = [extra] + list(raw["specs"])
    spec = qftopt.load_spec(raw)
    spread = next(item for item in spec.specs if item.kind == "spread")
    derived = with_prefilter_spec(spec, Prefilter(k=1.0, zeros=(), poles=()))
    assert [to_text(item.bounds["bound"]) for item in derived.specs] == [to_text(spread.bounds["upper"]), to_text(spread.bounds["lower"])]
