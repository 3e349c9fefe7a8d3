"""The infeasibility proof: interval branch and bound over the tunable box on the samples."""

import numpy as np
import pytest

import qftopt
from qftopt.synthesis import infeasibility as inf
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions


def _pi_spec(t_bound: float, s_bound: float) -> dict:
    # Unity feedback of a PI law on 1/(s + 1); T + S = 1, so |T| + |S| >= 1 at every frequency:
    # |T| <= t_bound and |S| <= s_bound together are impossible when t_bound + s_bound < 1.
    return {
        "name": "contradiction",
        "parameters": {"a": {"min": 0.5, "max": 2.0}},
        "tunables": {"Kp": {"min": 0.01, "max": 100.0, "log": True},
                     "Ki": {"min": 0.01, "max": 100.0, "log": True}},
        "blocks": {"P": "1/(s + a)", "C": "(Kp*s + Ki)/s", "L": "C*P", "T": "L/(1 + L)", "S": "1/(1 + L)"},
        "loop": {"L": "L", "P": "P", "C": "C"},
        "specs": [
            {"name": "t", "kind": "upper", "expr": "T", "bound": t_bound, "omega": {"min": 0.5, "max": 2.0}},
            {"name": "s", "kind": "upper", "expr": "S", "bound": s_bound, "omega": {"min": 0.5, "max": 2.0}},
        ],
        "objective": "Kp",
        "check": {"random_members": 20},
    }


def test_enclosures_hold_every_sampled_value():
    # Inclusion property: on random sub-boxes, the proven violation bound is never above the
    # sampled violation of any design inside the box (here 50 boxes × 20 points each).
    spec = qftopt.load_spec(_pi_spec(0.8, 1.2))
    solver = Exchange(spec, SolveOptions(reference_starts=False))
    lo, hi = solver.scaling.bounds()
    rng = np.random.default_rng(3)
    c = lo + rng.uniform(size=(50, len(lo))) * (hi - lo)
    w = rng.uniform(0.001, 0.05, size=c.shape) * (hi - lo)
    blo, bhi = np.maximum(c - w, lo), np.minimum(c + w, hi)
    bound, _ = inf.violation_bounds(solver.samples.sets, solver.scaling, blo, bhi)
    for b in range(len(blo)):
        for x in blo[b] + rng.uniform(size=(20, len(lo))) * (bhi[b] - blo[b]):
            sampled = -solver.samples.worst_margin(x)
            assert bound[b] <= sampled + 1e-9, (b, bound[b], sampled)
    # at a point the enclosure is the value itself (to rounding)
    point, _ = inf.violation_bounds(solver.samples.sets, solver.scaling, c, c)
    sampled = np.array([-solver.samples.worst_margin(x) for x in c])
    np.testing.assert_allclose(point, sampled, atol=1e-8)


def test_contradictory_specs_are_proven_infeasible():
    r = qftopt.solve(_pi_spec(0.3, 0.3), parallel=False, reference_starts=False)
    assert r.status == "infeasible" and not r.verified
    assert "proven by interval branch and bound" in r.message
    # |T| + |S| >= 1 and both bounds are 0.3: some sample is violated by at least
    # 20 log10(0.5/0.3) = 4.44 dB for every design; the proven bound lies at or below it.
    assert 0 < r.least_violation_db


def test_a_feasible_problem_is_never_proven_infeasible():
    spec = qftopt.load_spec(_pi_spec(1.5, 1.5))
    solver = Exchange(spec, SolveOptions(reference_starts=False))
    proof = inf.prove_infeasible(solver.samples.sets, solver.scaling, max_boxes=2000)
    assert not proof.proven and proof.open_boxes > 0
    assert qftopt.solve(spec, parallel=False, reference_starts=False).status == "verified"
