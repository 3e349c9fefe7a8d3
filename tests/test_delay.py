"""Time delays ``exp(-tau*s)``: exact frequency responses, margins and Nyquist stability.

Closed forms for the loop ``L = g·K·exp(-tau*s)/s`` (a delayed integrator): ``1 + L`` has no
right-half-plane zero exactly for ``g·K·tau < π/2``; the phase crossover is at
``ω = π/(2·tau)`` with gain margin ``π/(2·g·K·tau)``; the gain crossover is at ``ω = g·K``
with phase margin ``90° − g·K·tau`` (in degrees, ``g·K·tau·180/π``).
"""

import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError
from qftopt.evaluate.response import frequency_response
from qftopt.expressions import expr as ex
from qftopt.spec import members as mem
from qftopt.synthesis.nlp_stability import PADE_ORDER


def _integrator(K, tau, g=None, random=0, seed=0, objective="g", spec_bound=1000.0, omega=(0.01, 0.1)):
    return {
        "name": "delayed-integrator",
        "parameters": {"K": K, "tau": tau},
        "tunables": {"g": {"min": 0.01, "max": 10.0, "initial": 0.1 if g is None else g}},
        "blocks": {"P": "K*exp(-tau*s)/s", "L": "g*P", "T": "L/(1 + L)"},
        "loop": {"L": "L"},
        "specs": [{"name": "low", "kind": "upper", "expr": "T", "bound": spec_bound,
                   "omega": {"min": omega[0], "max": omega[1]}}],
        "objective": objective,
        "check": {"random_members": random, "seed": seed, "worst_case_search": False},
    }


def test_the_response_is_exact():
    spec = qftopt.load_spec(_integrator(2.0, 0.3))
    w = np.logspace(-1, 3, 9)
    got = frequency_response(spec, mem.design_members(spec), {"g": 1.0}, {"P": spec.blocks["P"]}, w)["P"][0]
    np.testing.assert_allclose(got, 2.0 * np.exp(-0.3j * w) / (1j * w), rtol=1e-14)


@pytest.mark.parametrize("g", [0.5, 1.2, 1.5])
def test_margins_match_the_closed_forms(g):
    K, tau = 1.3, 0.4
    report = qftopt.check(_integrator(K, tau), {"g": g})
    m = report.margins
    assert m.gain_margin_db == pytest.approx(20 * np.log10(np.pi / (2 * g * K * tau)), abs=1e-6)
    assert m.gain_margin_omega == pytest.approx(np.pi / (2 * tau), rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(90.0 - np.degrees(g * K * tau), abs=1e-6)
    assert m.phase_margin_omega == pytest.approx(g * K, rel=1e-9)
    assert report.stable == (g * K * tau < np.pi / 2)
    assert report.stability.method == "nyquist"


def test_a_family_across_the_limit_is_unstable_exactly_at_the_right_members():
    # K in [1, 2], tau in [0.5, 1] s, g = 0.9: members with K·tau > π/(2g) = 1.745 are unstable
    raw = _integrator({"min": 1.0, "max": 2.0}, {"min": 0.5, "max": 1.0}, random=400, seed=3)
    g = 0.9
    spec = qftopt.load_spec(raw)
    report = qftopt.check(spec, {"g": g})
    family = mem.concat([mem.design_members(spec), mem.random_members(spec, 400, 3)])
    product = g * family.values["K"] * family.values["tau"]
    assert np.min(np.abs(product - np.pi / 2)) > 1e-3  # no member on the limit itself
    assert report.stability.members_checked == len(family)
    assert report.stability.unstable_count == int(np.sum(product >= np.pi / 2)) > 0
    for u in report.stability.unstable_members:
        assert g * u["member"]["K"] * u["member"]["tau"] > np.pi / 2
        assert u["rhp_zeros"] >= 2  # a pair of complex roots crosses first
    assert not report.verified


def test_a_family_below_the_limit_is_stable():
    raw = _integrator({"min": 1.0, "max": 2.0}, {"min": 0.5, "max": 1.0}, random=400, seed=3)
    report = qftopt.check(raw, {"g": 0.7})  # largest g·K·tau = 1.4 < π/2
    assert report.stable and report.stability.unstable_count == 0
    assert report.margins.gain_margin_db == pytest.approx(20 * np.log10(np.pi / 2 / 1.4), abs=1e-6)


def test_the_largest_stable_gain_is_found_and_verified():
    # Maximizing g with a loose magnitude spec: only stability stops it, at g·K·tau = π/2; the
    # NLP sees a Padé model of order PADE_ORDER (limit 1.5707985 for order 4), the checker the delay.
    K, tau = 2.0, 0.25
    r = qftopt.solve(_integrator(K, tau, objective="-g"), parallel=False)
    assert PADE_ORDER == 4
    assert r.status == "verified" and r.stable
    limit = np.pi / (2 * K * tau)
    assert limit * (1 - 1e-3) < r.design["g"] < limit


def test_delays_are_refused_where_they_have_no_meaning():
    base = _integrator(1.0, 0.1)
    with pytest.raises(SpecError, match="exp\\(\\) is allowed only as a time delay"):
        qftopt.load_spec({**base, "blocks": {**base["blocks"], "P": "exp(-s**2)/s"}})
    with pytest.raises(SpecError, match="depends on the tunable"):
        qftopt.load_spec({**base, "blocks": {**base["blocks"], "P": "K*exp(-g*s)/s"}})
    bad = {**base, "specs": [{**base["specs"][0], "bound": "exp(-0.1*s)"}]}
    with pytest.raises(SpecError, match="a bound must be rational"):
        qftopt.load_spec(bad)
    with pytest.raises(SpecError, match="negative delay"):
        qftopt.check({**base, "parameters": {"K": 1.0, "tau": -0.1}}, {"g": 0.5})


def test_a_delayed_closed_loop_needs_the_loop():
    raw = _integrator(1.0, 0.1)
    del raw["loop"]
    with pytest.raises(SpecError, match="give loop.L"):
        qftopt.check(raw, {"g": 0.5})


def test_the_delay_round_trips_as_text():
    node = ex.parse("K*exp(-tau*s)/s")
    assert ex.parse(ex.to_text(node)) is node
    assert ex.names(node) == {"K", "tau", "s"}
    assert ex.has_delay(node)


def test_step_responses_of_a_delayed_loop_use_a_pade_model():
    from qftopt.views.timedomain import STEP_PADE_ORDER, step_figures

    raw = {
        "parameters": {"k": 1.5, "td": 0.2},
        "tunables": {"K": {"min": 0.01, "max": 10, "initial": 1.0}},
        "blocks": {"P": "k*exp(-td*s)/(s*(s + 1))", "C": "K", "L": "C*P", "T": "L/(1 + L)",
                   "TL": "4/(s**2 + 3*s + 4)", "TU": "9/(s**2 + 3*s + 9)"},
        "loop": {"L": "L", "P": "P", "C": "C"},
        "specs": [{"name": "tr", "kind": "tracking_spread", "upper": "TU", "lower": "TL",
                   "omega": {"min": 0.1, "max": 10}}],
        "objective": "K",
        "check": {"random_members": 0},
    }
    spec = qftopt.load_spec(raw)
    fig = step_figures(spec, {"K": 0.5}, t=np.linspace(0.0, 30.0, 3001))
    y = fig.reference[0]
    t = fig.t
    assert STEP_PADE_ORDER == 8
    # the dead time: nothing moves before td = 0.2 s (the order-8 model leaks below 1e-3 of the step)
    assert np.max(np.abs(y[t < 0.15])) < 1e-3
    assert y[-1] == pytest.approx(1.0, abs=1e-3)  # type 1: no steady-state error


def test_a_neutral_delayed_loop_agrees_with_a_high_order_pade_model():
    # QFTbx's fopdt controller is improper (2 zeros, 1 pole): L = C·k·exp(-td·s)/(s + a) is
    # biproper. Scaled up its gain, some members become unstable, and those with |L(j∞)| ≥ 1 have
    # a root chain in the right half plane. Reference: the poles of T with Padé order 12 (exact
    # to far below these members' distance from the limit).
    from qftopt.evaluate.response import transfer_functions
    from qftopt.verify.stability import StabilityResult, nyquist_loop

    spec = qftopt.load_spec("specs/literature/fopdt-delay.yaml")
    family = mem.concat([mem.design_members(spec), mem.random_members(spec, 150, 1)])
    for scale in (1.0, 3.0, 8.0):
        design = dict(spec.reference_designs["qftbx_pade"])
        design["C_k"] *= scale
        result = StabilityResult(stable=True, functions=["T"], members_checked=len(family))
        unstable = nyquist_loop(spec, family, design, lambda i: {}, result, ["T"])
        T = transfer_functions(spec, family, design, {"T": spec.specs[0].expr}, pade_order=12)["T"]
        reference = np.nanmax(np.where(np.isnan(T.poles), -np.inf, T.poles.real), axis=1) >= 0
        assert np.array_equal(unstable, reference), scale
        assert result.nyquist_agrees
    assert 0 < reference.sum()  # scale 8: unstable members, some of them neutral
