"""Spec kinds (qftopt/kinds): each kind's margin, as the checker, the NLP and the certifier use
it, and a new kind that is one object and one registry line."""

import numpy as np
import pytest

import qftopt
from qftopt.kinds import KINDS, kind_of
from qftopt.kinds.bound import MagnitudeBound
from qftopt.spec.format import load_spec
from servo_spec import SMALL


@pytest.mark.parametrize("name", sorted(KINDS))
def test_a_kind_margin_is_linear_and_its_parts_and_back_off_agree(name):
    """The margin is linear in the allowed level and the responses (so one formula serves
    arrays, intervals and gradients); a back-off of b dB lowers every margin by exactly b; a
    separable kind's parts sum to its margin; the worst over members is the minimum of the
    per-sample margins."""
    kind = KINDS[name]
    rng = np.random.default_rng(3)
    a = rng.normal(size=7)
    f = rng.normal(size=(5, 7))  # members × frequencies, dB
    r = [rng.normal(size=7) for _ in range(kind.responses)]
    a2, r2 = rng.normal(size=7), [rng.normal(size=7) for _ in range(kind.responses)]
    mix = kind.margin(0.3 * a + 0.7 * a2, [0.3 * x + 0.7 * y for x, y in zip(r, r2)])  # affine
    np.testing.assert_allclose(mix, 0.3 * kind.margin(a, r) + 0.7 * kind.margin(a2, r2), atol=1e-12)
    a_pos = np.abs(a) + 1.0  # a spread's back-off never takes more than half the allowed spread
    np.testing.assert_allclose(kind.margin(kind.tightened(a_pos, 0.25), r), kind.margin(a_pos, r) - 0.25, atol=1e-12)
    if kind.parts:
        total = sum(kind.part(p, a, x) for p, x in zip(kind.parts, r))
        np.testing.assert_allclose(total, kind.margin(a, r), atol=1e-12)
    worst, _, _ = kind.worst(a, f.max(axis=0), f.min(axis=0), f.argmax(axis=0), f.argmin(axis=0))
    per = kind.sample_margins(a, f)
    np.testing.assert_allclose(worst, per.min(axis=0) if per.ndim == 2 else per, atol=1e-12)


def test_a_new_kind_is_one_object_and_one_registry_line(monkeypatch):
    """A kind registered under a new name (here the upper bound again, as ``cap``) is loaded,
    checked and solved with nothing else changed: the same margins and the same optimum as
    ``upper`` on the shared PI servo."""
    monkeypatch.setitem(KINDS, "cap", MagnitudeBound("cap", 1.0, "|f| ≤ |bound|, under another name"))
    capped = dict(SMALL, specs=[dict(s, kind="cap") for s in SMALL["specs"]])
    spec = load_spec(capped)
    assert [kind_of(item).name for item in spec.specs] == ["cap", "cap"]
    design = SMALL["reference_designs"]["guess"]
    a, b = qftopt.check(SMALL, design), qftopt.check(capped, design)
    assert [r.worst_margin_db for r in a.specs] == [r.worst_margin_db for r in b.specs]
    ra, rb = qftopt.solve(SMALL, parallel=False), qftopt.solve(capped, parallel=False)
    assert ra.status == rb.status == "verified"
    assert rb.objective == pytest.approx(ra.objective, rel=1e-9)


def test_a_spread_back_off_never_takes_more_than_half_the_allowed_spread():
    """Where the allowed spread vanishes (|T_U/T_L| → 1 as ω → 0) so does every member's: a
    constant back-off there would leave no design (dcm-T33's tracking at 0.001 rad/s)."""
    kind = KINDS["spread"]
    allowed = np.array([1e-5, 0.004, 0.02, 3.0])
    np.testing.assert_allclose(kind.tightened(allowed, 0.005), [0.5e-5, 0.002, 0.015, 2.995], rtol=1e-12)
