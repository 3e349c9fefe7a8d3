"""Closed-loop stability inside the optimization: the Liénard–Chipart rows, their agreement
with the checker's poles, a stabilizing start, structural cancellations, and the modes."""

import casadi as ca
import numpy as np
import pytest

import qftopt
from qftopt.spec import members as mem
from qftopt.cli import main
from qftopt.synthesis.nlp import Scaling
from qftopt.synthesis.nlp_stability import StabilityModel, StabilitySet, lienard_chipart, shifted
from qftopt.spec.format import load_spec


def _lc(n: int) -> ca.Function:
    b = ca.SX.sym("b", n + 1)
    return ca.Function("lc", [b], [ca.vertcat(*lienard_chipart([b[i] for i in range(n + 1)]))])


def _random_roots(rng, n: int) -> list:
    roots = []
    while len(roots) < n:
        if len(roots) < n - 1 and rng.uniform() < 0.5:
            re, im = 0.6 * rng.normal() - 0.2, 2 * rng.normal()
            roots += [re + 1j * im, re - 1j * im]
        else:
            roots.append(0.6 * rng.normal() - 0.2)
    return roots


def test_lienard_chipart_rows_are_positive_exactly_for_hurwitz_polynomials():
    # Liénard–Chipart criterion (Gantmacher, The Theory of Matrices II, ch. XV): with q_n > 0,
    # the roots are in Re < 0 iff every coefficient and Δ_{n-1}, Δ_{n-3}, ... are positive.
    rng = np.random.default_rng(7)
    for n in range(1, 10):
        f = _lc(n)
        for _ in range(400):
            roots = _random_roots(rng, n)
            q = np.real(np.poly(roots))[::-1] * rng.uniform(0.1, 10.0)
            rows = np.asarray(f(q)).ravel()
            assert (rows.min() > 0) == (max(np.real(roots)) < 0), (n, roots)


def test_shift_moves_every_root_by_sigma():
    b = ca.SX.sym("b", 4)
    t = ca.SX.sym("t")
    f = ca.Function("sh", [b, t], [ca.vertcat(*shifted([b[i] for i in range(4)], t))])
    roots = np.array([-1.0, -2.0 + 3j, -2.0 - 3j])
    q = np.real(np.poly(roots))[::-1]
    moved = np.roots(np.asarray(f(q, 0.5)).ravel()[::-1])
    np.testing.assert_allclose(np.sort_complex(moved), np.sort_complex(roots + 0.5), atol=1e-12)


def _gain_spec(objective="-K", extra_blocks=None, expr="T", kmax=10.0):
    # Unity feedback of K/(s(s+1)(s+2)): characteristic polynomial s^3 + 3s^2 + 2s + K, stable
    # exactly for 0 < K < 6 (Routh: 3·2 > K). The magnitude spec sits on [0.01, 0.1] rad/s, far
    # below the crossing at sqrt(2) rad/s, so only stability can stop K.
    blocks = {"P": "1/(s*(s + 1)*(s + 2))", "L": "K*P", "T": "L/(1 + L)"}
    blocks.update(extra_blocks or {})
    return {
        "name": "routh-cubic",
        "parameters": {"c": 1.0},
        "tunables": {"K": {"min": 0.1, "max": kmax, "initial": 1.0}},
        "blocks": blocks,
        "specs": [{"name": "low", "kind": "upper", "expr": expr, "bound": 1000, "omega": {"min": 0.01, "max": 0.1}}],
        "objective": objective,
        "check": {"random_members": 0},
    }


def _rows(spec, design, sigma=0.0):
    sc = Scaling(spec)
    model = StabilityModel(spec, sc)
    x = sc.to_x(design)
    return StabilitySet(model, mem.design_members(spec), x, sigma, []), x


@pytest.mark.parametrize("k, stable", [(0.5, True), (5.9, True), (6.1, False), (9.0, False)])
def test_rows_and_degree_agree_with_routh_and_the_checker(k, stable):
    spec = load_spec(_gain_spec())
    sset, x = _rows(spec, {"K": k})
    assert (sset.degree(x) > 0) == stable
    report = qftopt.check(spec, {"K": k})
    assert report.stable == stable
    # the degree is minus the checker's largest closed-loop pole real part
    assert sset.degree(x) == pytest.approx(-report.stability.max_real_pole, rel=1e-9, abs=1e-12)


def test_the_largest_stable_gain_is_found_and_verified():
    # Maximizing K: without stability in the NLP it ends at the bound K = 10 (unstable);
    # with it, just below the Routh limit 6 (the default stability degree, 1e-3 of 0.01 rad/s,
    # costs K a few 1e-5).
    r = qftopt.solve(_gain_spec(), parallel=False)
    assert r.status == "verified" and r.stable
    assert 5.99 < r.design["K"] < 6.0


def test_an_unstable_start_is_stabilized_first():
    # The only start (K = 9, outside 0 < K < 6) is unstable; minimizing K from a stabilized one.
    raw = _gain_spec(objective="K")
    raw["tunables"]["K"]["initial"] = 9.0
    raw["specs"] = [{"name": "sens", "kind": "upper", "expr": "1/(1 + L)", "bound": 2.0,
                     "omega": {"min": 0.01, "max": 100}}]
    r = qftopt.solve(raw, starts=0, parallel=False)
    assert r.status == "verified" and r.stable
    assert r.design["K"] < 6.0


def test_a_structural_cancellation_is_exact():
    # C = K (s+1)/s against P = 1/((s+1)(s+5)): the factor s + 1 is the same sub-expression in
    # both, so it cancels and T = K/(s^2 + 5s + K): one characteristic factor of degree 2.
    raw = _gain_spec()
    raw["blocks"] = {"C": "K*(s + 1)/s", "P": "1/((s + 1)*(s + 5))", "L": "C*P", "T": "L/(1 + L)"}
    spec = load_spec(raw)
    model = StabilityModel(spec, Scaling(spec))
    assert [len(c) - 1 for _, c, dep in model.factors if dep] == [2]
    sset, x = _rows(spec, {"K": 3.0})
    roots = np.roots([1, 5, 3])
    assert sset.degree(x) == pytest.approx(-roots.real.max(), rel=1e-12)


def test_an_unstable_plant_pole_cancelled_by_a_fixed_zero_has_no_stabilizer(tmp_path, capsys):
    # C = K (s-1)/s cancels the unstable plant pole s = 1 in L, but the input-disturbance loop
    # P/(1+L) = s/((s-1)(s^2 + 5s + K)) keeps it: no K stabilizes that (internal stability).
    raw = _gain_spec(objective="K")
    raw["blocks"] = {"C": "K*(s - 1)/s", "P": "1/((s - 1)*(s + 5))", "L": "C*P", "T": "L/(1 + L)",
                     "Ti": "P/(1 + L)"}
    raw["specs"].append({"name": "id", "kind": "upper", "expr": "Ti", "bound": 1000, "omega": {"min": 0.01, "max": 0.1}})
    r = qftopt.solve(raw, parallel=False)
    assert r.status == "infeasible" and not r.verified
    assert r.binding and r.binding[0]["condition"] == "no stabilizing controller in this structure"
    assert "no stabilizing controller in this structure" in r.message and "+1 1/s" in r.message
    import yaml
    path = tmp_path / "cancel.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["solve", str(path), "--quiet"]) == 1
    assert "no stabilizing controller in this structure" in capsys.readouterr().out


def test_a_pole_at_the_origin_stays_only_when_the_loop_cannot_cancel_it():
    # An integrating disturbance path Gd = 1/s into the loop output: TD = Gd/(1 + L). With an
    # integrator in the loop, 1 + L = (s·D' + N)/(s·D') and the s cancels: TD is stable. Without
    # one, TD keeps the pole at 0 for every K: the checker calls it marginal, no K helps.
    with_integrator = _gain_spec(objective="K", extra_blocks={"TD": "(1/s)/(1 + L)"}, expr="TD")
    spec = load_spec(with_integrator)
    sset, x = _rows(spec, {"K": 1.0})
    assert not sset.fixed_unstable and sset.degree(x) > 0
    assert qftopt.check(spec, {"K": 1.0}).stable
    without = _gain_spec(objective="K", extra_blocks={"P": "1/((s + 1)*(s + 2))", "TD": "(1/s)/(1 + L)"}, expr="TD")
    spec = load_spec(without)
    sset, x = _rows(spec, {"K": 1.0})
    assert sset.fixed_unstable == [0] and sset.fixed_max_real[0] == 0.0
    assert not qftopt.check(spec, {"K": 1.0}).stable
    r = qftopt.solve(without, parallel=False)
    assert r.status == "infeasible" and "no stabilizing controller in this structure" in r.message


def test_stability_rows_match_the_checker_on_the_paper(paper_spec, paper_reports):
    # Every design member's characteristic factor 1 + LO + LI: the degree from the NLP's
    # symbolic coefficients equals the checker's largest pole real part on the same members.
    fam = mem.design_members(paper_spec)
    sc = Scaling(paper_spec)
    model = StabilityModel(paper_spec, sc)
    for name, d in paper_spec.reference_designs.items():
        x = sc.to_x(d)
        sset = StabilitySet(model, fam, x, 0.0, [])
        report = qftopt.check(paper_spec, d, qftopt.spec.format.CheckSettings(random_members=0, worst_case_search=False,
                                                                        loop_margins=False))
        assert sset.degree(x) == pytest.approx(-report.stability.max_real_pole, rel=1e-9)


def test_mode_is_validated_and_reaches_the_solver(tmp_path, capsys):
    import yaml
    raw = _gain_spec(objective="K")
    raw["solve"] = {"mode": "sparse"}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["check", str(path), "--set", "K=1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "solve.mode" in err and "dense, design" in err
    raw["solve"] = {"stability_degree": -1}
    path.write_text(yaml.safe_dump(raw))
    assert main(["check", str(path), "--set", "K=1"]) == 2
    assert "solve.stability_degree" in capsys.readouterr().err
    with pytest.raises(qftopt.SpecError, match="mode"):
        qftopt.solve(_gain_spec(), mode="both")


def test_a_design_stopped_by_the_round_limit_says_what_fails_and_why():
    # QFT Toolbox example 1 needs 5 exchange rounds; with one, the answer is not verified and the
    # message gives the failing spec with its margin and frequency, and the round limit.
    import os
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "specs", "literature",
                        "qft-toolbox-ex1.yaml")
    r = qftopt.solve(path, max_rounds=1, parallel=False)
    assert r.status == "not_verified"
    failing = [s for s in r.report.specs if not s.met]
    assert failing
    worst = min(failing, key=lambda s: s.worst_margin_db)
    assert f"{worst.name} fails by {worst.worst_margin_db:+.3f} dB at {worst.omega:.4g} rad/s" in r.message
    assert "round limit (solve.max_rounds = 1)" in r.message
    assert "raise solve.max_rounds or the coarse grid density" not in r.message


def test_members_the_checker_finds_unstable_enter_the_samples():
    # K k/(s(s+1)(s+2)) with k in [1, 3] at K = 2.5: unstable exactly for k > 6/2.5 = 2.4 (Routh).
    # The checker's random members with k in (2.4, 3) are unstable; the exchange adds them.
    from qftopt.synthesis.exchange import Exchange
    from qftopt.synthesis.options import SolveOptions

    raw = _gain_spec(objective="K")
    raw["parameters"] = {"k": {"min": 1, "max": 3}}
    raw["blocks"]["L"] = "K*k*P"
    raw["check"] = {"random_members": 50, "worst_case_search": False}
    spec = load_spec(raw)
    solver = Exchange(spec, SolveOptions(parallel=False))
    before = set(np.round(solver.samples.family.values["k"], 12))
    report = qftopt.check(spec, {"K": 2.5})
    assert not report.stable
    unstable_k = [m["member"]["k"] for m in report.stability.unstable_members]
    assert unstable_k and all(k > 2.4 for k in unstable_k)
    assert solver.add_critical(report, 0.02) >= 1
    after = set(np.round(solver.samples.family.values["k"], 12))
    assert {round(k, 12) for k in unstable_k} <= after and after - before
    sset = solver.stability_set(solver.scaling.to_x({"K": 2.5}))
    assert sset.degree(solver.scaling.to_x({"K": 2.5})) < 0  # the NLP now sees the instability
