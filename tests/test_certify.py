"""The certifier: enclosures never below a sampled value, zero exclusion on cases with known
answers, a counterexample inside a narrow pocket, an honest undecided answer, and the same
answer on a dask cluster as in this process."""

import dataclasses
import math
import pathlib

import numpy as np
import pytest

from qftopt.certify import certify
from qftopt.certify.delay import DelayStabilitySearch, DelayTarget, quasi_form
from qftopt.certify.bisect import split_dimension
from qftopt.certify.enclose import MarginTarget, Scope
from qftopt.certify.hurwitz import positive_polynomials
from qftopt.certify.intervals import Complex, Interval, cexp, cos, log10, sin, sqr
from qftopt.certify.polynomial import normal_form, routh_stable
from qftopt.certify.separable import _slack
from qftopt.certify.stability import StabilitySearch, ZeroTarget
from qftopt.evaluate.response import db, frequency_response
from qftopt.spec import members as mem
from qftopt.spec.format import CertifySettings, load_spec

SPECS = pathlib.Path(__file__).resolve().parents[1] / "specs"


def _points_inside(rng, lo, hi, n):
    return lo + rng.random((n, len(lo))) * (hi - lo)


def test_interval_operations_enclose_sampled_values():
    rng = np.random.default_rng(0)
    a = np.sort(rng.uniform(-3, 3, (2, 500)), axis=0)
    b = np.sort(rng.uniform(0.5, 3, (2, 500)), axis=0)
    x, y = Interval(a[0], a[1]), Interval(b[0], b[1])
    t = rng.random((200, 1))
    xs, ys = a[0] + t * (a[1] - a[0]), b[0] + t[::-1] * (b[1] - b[0])
    for iv, vals in ((x * y, xs * ys), (x / y, xs / ys), (x - y, xs - ys), (sqr(x), xs ** 2),
                     (log10(y), np.log10(ys)), (cos(x * 3.0), np.cos(3 * xs)), (sin(x * 3.0), np.sin(3 * xs))):
        assert np.all(iv.lo <= vals) and np.all(vals <= iv.hi)
    z = Complex(x, y)
    e = cexp(z)
    ze = np.exp(xs + 1j * ys)
    assert np.all((e.re.lo <= ze.real) & (ze.real <= e.re.hi) & (e.im.lo <= ze.imag) & (ze.imag <= e.im.hi))


@pytest.mark.parametrize("index", [0, 1, 2])
def test_margin_enclosures_are_never_above_sampled_margins(index):
    """On random boxes of the paper's family, the proven lower bound of each spec's margin is
    at most the margin of every member sampled in the box, evaluated by the checker's numpy
    path (qftopt.evaluate.response), and the bound at the evaluated point is at least it."""
    spec = load_spec(SPECS / "paper.yaml")
    design = spec.reference_designs["hand"]
    item = spec.specs[index]
    scen = spec.scenario_names
    scopes = [Scope(spec, design, s) for s in ([scen[1], scen[0]] if item.kind == "spread" else [scen[1]])]
    target = MarginTarget(item, scopes, [normal_form(spec, design, s.scenario, item.expr) for s in scopes])
    lo, hi = target.box()
    rng = np.random.default_rng(1)
    centres = _points_inside(rng, lo, hi, 24)
    width = (hi - lo) * rng.uniform(0.002, 0.05, (24, 1))
    blo, bhi = np.maximum(centres - width, lo), np.minimum(centres + width, hi)
    bhi[:, -1] = blo[:, -1] * 1.02
    r = target.enclose(blo, bhi)
    k = target.k
    for i in range(len(blo)):
        pts = _points_inside(rng, blo[i], bhi[i], 40)
        pts = np.vstack([pts, r["point"][i]])
        f = []
        for j, scope in enumerate(scopes):
            table = {n: pts[:, j * k + m] for m, n in enumerate(spec.uncertain)}
            fam = mem.from_uncertain(spec, scope.scenario, table, "test")
            resp = frequency_response(spec, fam, design, {item.expr_name: item.expr}, pts[:, -1])
            f.append(np.diag(db(resp[item.expr_name])))
        w = pts[:, -1]
        fam0 = mem.from_uncertain(spec, scopes[0].scenario, {}, "test")
        if item.kind == "spread":
            bnd = frequency_response(spec, fam0, design, {"u": item.bounds["upper"], "l": item.bounds["lower"]}, w)
            margin = db(bnd["u"])[0] - db(bnd["l"])[0] - (f[0] - f[1])
        else:
            margin = db(frequency_response(spec, fam0, design, {"b": item.bounds["bound"]}, w)["b"])[0] - f[0]
        assert np.all(r["lb"][i] <= margin + 1e-9)
        assert r["ub"][i] >= margin[-1] - 1e-9


def _cubic(q2: str, q1: str, q0: str, params: dict) -> dict:
    return {"parameters": params, "tunables": {"K": {"min": 0, "max": 1}},
            "blocks": {"T": f"1/(s**3 + ({q2})*s**2 + ({q1})*s + ({q0}))"},
            "specs": [{"name": "any", "kind": "upper", "expr": "T", "bound": 1e6, "omega": {"min": 0.1, "max": 10}}],
            "objective": "K"}


def _stability(spec_dict: dict, boxes: int = 200_000) -> StabilitySearch:
    spec = load_spec(spec_dict)
    design = {"K": 0.5}
    search = StabilitySearch(ZeroTarget(Scope(spec, design, ""), normal_form(spec, design, "", spec.specs[0].expr)))
    while not search.done and search.boxes < boxes:
        search.absorb([fn(*args) for fn, args in search.tasks()])
    return search


@pytest.fixture
def zero_exclusion_only(monkeypatch):
    """The stability search without its Liénard–Chipart shortcut (qftopt/certify/hurwitz.py)."""
    monkeypatch.setattr("qftopt.certify.stability.certify_hurwitz", lambda *args, **kw: (False, 0))


@pytest.mark.parametrize("shortcut", [True, False])
def test_zero_exclusion_proves_a_robustly_stable_interval_polynomial(shortcut, monkeypatch):
    """s³ + q2 s² + q1 s + q0 is Hurwitz iff q2·q1 > q0 > 0 (Routh). With q2, q1 ∈ [1, 2],
    q0 ∈ [0.5, 0.9] Kharitonov's four polynomials are Hurwitz (the worst, q2 = q1 = 1,
    q0 = 0.9), so the whole family is (V. L. Kharitonov, Differential'nye Uravneniya 14, 1978):
    by Liénard–Chipart, and by zero exclusion alone."""
    if not shortcut:
        monkeypatch.setattr("qftopt.certify.stability.certify_hurwitz", lambda *args, **kw: (False, 0))
    params = {"a": {"min": 1, "max": 2}, "b": {"min": 1, "max": 2}, "c": {"min": 0.5, "max": 0.9}}
    s = _stability(_cubic("a", "b", "c", params))
    assert s.status == "certified"
    assert ("Liénard" in s.reason) == shortcut


def test_the_hurwitz_polynomials_of_a_cubic_are_its_coefficients_and_routh_product():
    """For a3 s³ + a2 s² + a1 s + a0, Liénard–Chipart asks a0, a1, a2, a3 > 0 and
    Δ2 = a2·a1 − a3·a0 > 0 (Gantmacher, vol. 2, ch. XV §13)."""
    import sympy as sp

    a0, a1, a2, a3 = sp.symbols("a0 a1 a2 a3")
    polys = positive_polynomials([a0, a1, a2, a3])
    assert polys[:4] == [a0, a1, a2, a3]
    assert len(polys) == 5 and sp.expand(polys[4] - (a2 * a1 - a3 * a0)) == 0


def test_zero_exclusion_alone_stalls_on_a_loop_stable_by_a_tiny_difference(zero_exclusion_only):
    """(s² − a)(s + p) + c·k·(s + z), maglev-upper's loop at its optimum (c = 708.4887,
    p − z = 3.5e-4, k ∈ [1021, 1106], a ∈ [382, 478.5]): Δ2 = c·k·(p − z) > 0 on the whole
    box, exactly, while near the closed-loop resonance (about 867 rad/s) |D(jω)| is that
    difference of terms of 6e8. Zero exclusion alone leaves it open after 20 000 boxes."""
    assert _stability(_maglev_cubic(), boxes=20_000).status is None  # still open


def _maglev_cubic() -> dict:
    params = {"k": {"min": 1021, "max": 1106}, "a": {"min": 382, "max": 478.5}}
    return _cubic("850.5796", "708.4887*k - a", "708.4887*k*850.57925 - a*850.5796", params)


def test_the_hurwitz_shortcut_certifies_the_tiny_difference():
    """The same loop with the shortcut: Liénard–Chipart proves it on a few parameter boxes."""
    s = _stability(_maglev_cubic(), boxes=1)
    assert s.status == "certified" and "Liénard" in s.reason and s.boxes < 100


def test_zero_exclusion_finds_the_unstable_kharitonov_vertex():
    """q0 up to 1.1: the Kharitonov polynomial s³ + s² + s + 1.1 has q2·q1 = 1 < 1.1."""
    params = {"a": {"min": 1, "max": 2}, "b": {"min": 1, "max": 2}, "c": {"min": 0.5, "max": 1.1}}
    s = _stability(_cubic("a", "b", "c", params))
    assert s.status == "counterexample"
    a, b, c = s.counterexample.theta
    assert a * b < c  # Routh: the member found is unstable
    assert s.counterexample.pole_real > 0


def test_zero_exclusion_finds_an_interior_instability_the_vertices_miss():
    """q2 = 1 + (q − 0.5)², q1 = 1, q0 = 1.05: unstable iff |q − 0.5| < √0.05 (Routh), so both
    vertices q = 0, 1 are stable; the dependence is not affine, so the edge theorem (Bartlett,
    Hollot and Huang, Math. Control Signals Systems 1, 1988) does not apply, and zero
    exclusion on the whole box must find the interior."""
    params = {"q": {"min": 0, "max": 1, "nominal": 0}}
    for q in (0.0, 1.0):
        assert routh_stable([1.05, 1, 1 + (q - 0.5) ** 2, 1]) is True
    s = _stability(_cubic("1 + (q - 0.5)**2", "1", "1.05", params))
    assert s.status == "counterexample"
    assert abs(s.counterexample.theta[0] - 0.5) < np.sqrt(0.05)


@pytest.mark.slow
def test_a_counterexample_inside_a_narrow_pocket_confirmed_by_exact_poles():
    """specs/flexible_pocket.yaml: unstable only inside an ellipse of 1.8e-4 of the box (its
    header); the counterexample lies inside it and its exact closed-loop poles (numpy roots of
    the characteristic polynomial) have a positive real part."""
    spec = load_spec(SPECS / "flexible_pocket.yaml")
    cert = certify(spec, spec.reference_designs["small_gain"], CertifySettings(max_seconds=math.inf, max_boxes=60_000, executor="serial"))
    assert cert.status == "counterexample"
    # the run ends at the confirmed unstable member, before its budget (36 499 boxes when measured)
    assert cert.boxes < 60_000 and any("first confirmed unstable member" in n for n in cert.notes)
    cx = cert.counterexample
    assert cx["pole_real"] is not None and cx["pole_real"] > 0
    w1, w2 = cx["parameters"]["w1"], cx["parameters"]["w2"]
    assert ((w1 - w2) / 0.003) ** 2 + ((w1 + w2 - 2.14) / 0.006) ** 2 < 1
    zeta1 = 0.02 - 0.04 / (1 + ((w1 - w2) / 0.003) ** 2 + ((w1 + w2 - 2.14) / 0.006) ** 2)
    d1, d2 = np.array([1, 2 * zeta1 * w1, w1 ** 2]), np.array([1, 2 * 0.02 * w2, w2 ** 2])
    char = np.polyadd(np.polymul(d1, d2), 0.01 * np.polyadd(d2, 0.5 * d1))
    assert np.max(np.roots(char).real) > 0


@pytest.mark.slow
def test_a_tiny_budget_gives_an_undecided_answer_with_what_is_left():
    spec = load_spec(SPECS / "paper.yaml")
    cert = certify(spec, spec.reference_designs["hand"], CertifySettings(max_seconds=math.inf, max_boxes=300, executor="serial"))
    assert cert.status == "undecided"
    undecided = [s for s in cert.specs.values() if s["status"] == "undecided"]
    assert undecided and all(s["left"]["boxes"] > 0 and 0 < s["left"]["volume_fraction"] <= 1 for s in undecided)
    assert 0 < cert.undecided_fraction <= 1
    d = cert.to_dict()
    assert set(d) >= {"status", "worst_margin_lower_bound_db", "specs", "stability", "counterexample", "boxes",
                      "seconds", "undecided_fraction"}


def test_dask_cluster_gives_the_same_answer_as_this_process():
    distributed = pytest.importorskip("distributed")
    # the PI servo with a tracking spread (below): margins of both kinds, the term-by-term
    # spread and a stability search, with a budget that ends it undecided (it needs 984 boxes)
    spec = load_spec(_spread_servo())
    design = {"Kp": 8.0, "Ki": 6.0}
    settings = CertifySettings(max_seconds=math.inf, max_boxes=200, executor="serial")
    local = certify(spec, design, settings)
    assert local.boxes >= 200 and local.status == "undecided"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = certify(spec, design, settings, executor=client)
    a, b = local.to_dict(), remote.to_dict()
    for d in (a, b):
        d.pop("seconds")
        d.pop("executor")
    assert a == b


@pytest.mark.slow
def test_the_paper_hand_design_is_certified_near_its_sampled_margin():
    """docs/certification.md: the sampled worst margin is +0.062 dB (qftopt check)."""
    spec = load_spec(SPECS / "paper.yaml")
    cert = certify(spec, spec.reference_designs["hand"], CertifySettings(max_seconds=math.inf, executor="serial"))
    assert cert.status == "certified"
    assert 0.062 - 0.05 <= cert.worst_margin_lower_bound_db <= 0.062


def _spread_servo() -> dict:
    """The shared PI servo with a tracking spread on T: its allowed spread 20log|U/L| from
    U = 1.6/(s/3 + 1), L = 1/(s/1.5 + 1)² is about 4 dB at low frequency and grows above 1.5 rad/s."""
    from servo_spec import SMALL

    spec = dict(SMALL, specs=[{"name": "spread", "kind": "spread", "expr": "T", "upper": "1.6/(s/3 + 1)",
                               "lower": "1/(s/1.5 + 1)**2", "omega": {"min": 0.1, "max": 10}}])
    spec["certify"] = {"executor": "serial", "gap_db": 0.02}
    return spec


def test_a_spread_is_certified_term_by_term_within_the_gap_of_dense_sampling():
    """The separable search (qftopt/certify/separable.py) bounds a spread from one member's box
    per term: its proven bound is never above the spread margin of a dense sample of the family
    (every pair of 21 x 21 members, including the vertices, on 400 frequencies), and ends within
    the gap (0.02 dB) plus the sampling's own coarseness (0.03 dB) of it."""
    spec = load_spec(_spread_servo())
    design = {"Kp": 8.0, "Ki": 6.0}
    cert = certify(spec, design)
    s = cert.specs["spread"]
    k, tau = np.meshgrid(np.linspace(1, 4, 21), np.linspace(0.05, 0.2, 21))
    fam = mem.from_uncertain(spec, spec.scenario_names[0], {"K": k.ravel(), "tau": tau.ravel()}, "test")
    w = np.geomspace(0.1, 10, 400)
    f = db(frequency_response(spec, fam, design, {"T": spec.specs[0].expr}, w)["T"])
    allowed = db(frequency_response(spec, fam, design, {"u": spec.specs[0].bounds["upper"]}, w)["u"])[0] \
        - db(frequency_response(spec, fam, design, {"l": spec.specs[0].bounds["lower"]}, w)["l"])[0]
    sampled = float(np.min(allowed - (f.max(axis=0) - f.min(axis=0))))
    assert cert.status == "certified" and s["status"] == "certified"
    assert s["lower_bound_db"] <= sampled + 1e-9
    assert s["lower_bound_db"] >= sampled - 0.05
    assert s["worst_evaluated_db"] >= s["lower_bound_db"]


def test_a_spread_cell_refines_only_the_term_with_slack():
    """Of a cell's binding pair, a box whose bound is already within a quarter of the other's
    slack of a value it takes is not cut (qftopt/certify/separable.py, SLACK_SHARE)."""
    b = {"ub": np.array([1.0, 5.0, 2.0, np.inf]), "lb": np.array([0.999, 3.0, 1.0, 0.0])}
    assert _slack([0, 1], b) == [1]          # slack 0.001 against 2.0
    assert _slack([1, 2], b) == [1, 2]       # 2.0 and 1.0: both worth a cut
    assert _slack([0, 3], b) == [3]          # an uninformative centred value comes first
    assert _slack([2], b) == [2]


def test_a_spread_is_certified_within_a_budget_the_whole_cell_cuts_did_not_meet():
    """The spread servo's bound (+4.101 dB) with cells cut lazily and only the slack term refined
    takes 585 boxes (560 for the spread); cutting both binding boxes and re-enclosing every box of
    a halved cell took 1009 (984), measured on this servo with qftopt.certify.certify. A budget
    of 800 boxes is therefore met now and was not before."""
    spec = load_spec(_spread_servo())
    cert = certify(spec, {"Kp": 8.0, "Ki": 6.0}, dataclasses.replace(spec.certify, max_boxes=800))
    assert cert.status == "certified"
    assert abs(cert.specs["spread"]["lower_bound_db"] - 4.1008) < 5e-4


def test_an_undecided_certificate_resumes_where_its_searches_stopped():
    """certify(..., resume=cert) goes on with the same searches: 200 boxes leave the spread servo
    undecided, 2000 more certify it at the one-shot bound (+4.1008 dB, the test above) with the
    boxes of both calls counted, and a resumed search never restarts (more boxes, not fewer)."""
    spec = load_spec(_spread_servo())
    design = {"Kp": 8.0, "Ki": 6.0}
    first = certify(spec, design, dataclasses.replace(spec.certify, max_boxes=200))
    assert first.status == "undecided" and first.state is not None
    again = certify(spec, design, dataclasses.replace(spec.certify, max_boxes=2000), resume=first)
    assert again.status == "certified" and again.state is None
    assert abs(again.specs["spread"]["lower_bound_db"] - 4.1008) < 5e-4
    assert again.boxes > first.boxes and again.seconds >= first.seconds
    with pytest.raises(ValueError):
        certify(spec, {"Kp": 9.0, "Ki": 6.0}, resume=first)


def test_an_uninformative_box_is_cut_by_its_share_of_the_range_in_decades():
    """Where a box's bound is not finite, it is cut across its widest coordinate relative to the
    whole box, the frequency measured in decades (qftopt/certify/bisect.py, split_dimension):
    acc90-toolbox's range is 1e-4 to 1e6 rad/s, and a cell of 1.944–1.970 rad/s (0.0058
    decade, 5.8e-4 of the range) with e ∈ [1.913, 1.913 + 1.5e-7] (1e-7 of its range) is cut
    in frequency. Measured linearly, the frequency would be 2.6e-8 of the range and e would be
    cut, again and again, as its enclosure of |T| stayed unbounded."""
    lo = np.array([[1.913, 1.944]])
    hi = np.array([[1.913 + 1.5e-7, 1.970]])
    smear = np.array([[np.inf, np.inf]])
    full = np.array([1.5, 1e6 - 1e-4])
    assert split_dimension(lo, hi, smear, full, (1e-4, 1e6))[0] == 1
    wide = np.array([[1.913 + 0.1, 1.970]])  # e at 7 % of its range: e is cut
    assert split_dimension(lo, wide, smear, full, (1e-4, 1e6))[0] == 0


def _delayed_integrator(gain: float) -> dict:
    """L = K·e^{−τs}/s, τ ∈ [0.5, 1]: s + K·e^{−τs} is stable iff Kτ < π/2 (its roots are
    W(−Kτ)/τ, W Lambert's function)."""
    return {"parameters": {"tau": {"min": 0.5, "max": 1.0, "nominal": 0.75}}, "tunables": {"K": {"min": 0, "max": 10}},
            "blocks": {"L": "K*exp(-tau*s)/s"}, "loop": {"L": "L"},
            "specs": [{"name": "stability", "kind": "robust_stability", "bound": 1e3, "omega": {"min": 0.1, "max": 10}}],
            "objective": "K", "certify": {"executor": "serial", "max_boxes": 20_000}}


def test_a_delayed_loop_below_its_analytic_stability_limit_is_certified():
    """K·τ_max = 1.2 < π/2: the quasi-polynomial's zero exclusion certifies every delay in the box."""
    import qftopt

    report = qftopt.check(_delayed_integrator(1.2), {"K": 1.2}, certify=True)
    assert report.verified
    st = report.certificate.stability
    assert st["status"] == "certified"
    (loop,) = st["loops"].values()
    assert loop["status"] == "certified" and loop["root_bound"] == pytest.approx(2.4, rel=1e-6)


def test_a_delayed_loop_beyond_its_analytic_limit_gives_a_proved_unstable_member():
    """K·τ_max = 2: members with τ > π/4 are unstable; the certifier reports one, its root's real
    part proved positive (a lower bound of the exact root W(−Kτ)/τ), and the sampled checker
    fails the design too."""
    from scipy.special import lambertw

    import qftopt

    report = qftopt.check(_delayed_integrator(2.0), {"K": 2.0}, certify=True)
    assert not report.verified
    cert = report.certificate
    assert cert.status == "counterexample" and cert.stability["status"] == "counterexample"
    cx = cert.counterexample
    tau = cx["parameters"]["tau"]
    assert 2.0 * tau > np.pi / 2
    exact = lambertw(-2.0 * tau, 0) / tau
    assert 0 < cx["pole_real"] <= exact.real and exact.real - cx["pole_real"] < 1e-5
    assert cx["omega"] == pytest.approx(abs(exact.imag), rel=1e-9)


def test_a_neutral_delayed_loop_is_certified_only_where_its_delayed_share_of_s_n_is_smaller():
    """L = K(s + 1)e^{−τs}/(s + 2): P = s + 2 + K(s + 1)e^{−τs}, neutral type. For K < 1
    |jω + 2| > K|jω + 1| rules out roots on the axis for every delay; K ≥ 1 is refused."""
    def spec(gain):
        return {"parameters": {"tau": {"min": 0.1, "max": 0.3}}, "tunables": {"K": {"min": 0, "max": 10}},
                "blocks": {"L": "K*(s + 1)*exp(-tau*s)/(s + 2)"},
                "specs": [{"name": "any", "kind": "upper", "expr": "1/(1 + L)", "bound": 1e6,
                           "omega": {"min": 0.1, "max": 10}}], "objective": "K"}

    for gain, status in ((0.5, "certified"), (1.5, "undecided")):
        s = load_spec(spec(gain))
        design = {"K": gain}
        search = DelayStabilitySearch(DelayTarget(Scope(s, design, ""), quasi_form(s, design, "", s.specs[0].expr)))
        while not search.done and search.boxes < 20_000:
            search.absorb([fn(*args) for fn, args in search.tasks()])
        assert search.status == status
        if status == "undecided":
            assert "neutral type" in search.reason


def test_the_fopdt_delay_optimum_is_certified_robustly_stable():
    """specs/literature/fopdt-delay.yaml at its dense optimum (qftopt solve, this code): the
    closed loop's quasi-polynomial (s + p1)(s + a) + C_k·k(s + z1)(s + z2)e^{−td·s}, neutral
    with |b_2/a_2| = C_k·k ≤ 0.25, is certified stable over the whole box (the margins are left
    to their own searches: the budget here is small)."""
    spec = load_spec(SPECS / "literature" / "fopdt-delay.yaml")
    design = {"C_k": 0.08120872459375893, "C_z1": 1.9781728310382594, "C_z2": 26.762659953854573,
              "C_p1": 0.010000002760902028}
    cert = certify(spec, design, CertifySettings(max_seconds=math.inf, max_boxes=500, executor="serial"))
    assert cert.stability["status"] == "certified"
    assert all(v["status"] == "certified" for v in cert.stability["loops"].values())


def test_two_delays_are_certified_or_refuted_as_newton_roots_say():
    """L = (0.5·e^{−τ1 s} + K·e^{−τ2 s})/s, τ1 ∈ [0.2, 0.4], τ2 ∈ [0.5, 1]: a quasi-polynomial in
    two delay factors. Newton's method from a grid of starts on a grid of members finds the
    rightmost root at −0.062 for K = 1.4 and +0.187 for K = 2 (measured with a script)."""
    def search(gain):
        spec = load_spec({"parameters": {"t1": {"min": 0.2, "max": 0.4}, "t2": {"min": 0.5, "max": 1.0}},
                          "tunables": {"K": {"min": 0, "max": 10}},
                          "blocks": {"L": "(0.5*exp(-t1*s) + K*exp(-t2*s))/s"},
                          "specs": [{"name": "any", "kind": "upper", "expr": "L/(1 + L)", "bound": 1e6,
                                     "omega": {"min": 0.1, "max": 10}}], "objective": "K"})
        design = {"K": gain}
        s = DelayStabilitySearch(DelayTarget(Scope(spec, design, ""), quasi_form(spec, design, "", spec.specs[0].expr)))
        while not s.done and s.boxes < 20_000:
            s.absorb([fn(*args) for fn, args in s.tasks()])
        return s

    assert search(1.4).status == "certified"
    s = search(2.0)
    assert s.status == "counterexample" and s.counterexample.pole_real > 0
    t1, t2 = s.counterexample.theta
    z = complex(s.counterexample.pole_real, s.counterexample.omega)
    assert abs(z + 0.5 * np.exp(-t1 * z) + 2.0 * np.exp(-t2 * z)) < 1e-3
