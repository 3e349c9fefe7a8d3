"""The global phase: screened starts from the whole tunable box, for users without a design."""

import os

import numpy as np
import pytest

import qftopt
from qftopt.synthesis import global_search as gs
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.starts import Starts

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_sobol_points_are_seeded_inside_the_box_and_some_on_its_faces():
    lo, hi = np.array([-2.0, 0.0, 1.0]), np.array([8.0, 3.0, 2.0])
    a = gs.sobol_points(lo, hi, 256, seed=0)
    assert a.shape == (256, 3) and np.all(a >= lo) and np.all(a <= hi)
    np.testing.assert_array_equal(a, gs.sobol_points(lo, hi, 256, seed=0))
    assert not np.array_equal(a, gs.sobol_points(lo, hi, 256, seed=1))
    # the widened, clipped sequence puts OVERSHOOT/(1 + 2 OVERSHOOT) of the points on each face
    share = gs.OVERSHOOT / (1 + 2 * gs.OVERSHOOT)
    on_low = np.mean(a == lo, axis=0)
    assert np.all(np.abs(on_low - share) < 0.03), on_low


def test_spread_members_start_at_a_vertex_and_cover_each_group():
    u = np.stack(np.meshgrid(np.linspace(0, 1, 9), np.linspace(0, 1, 9)), -1).reshape(-1, 2)
    u = np.concatenate([u, u])
    groups = np.array(["a"] * 81 + ["b"] * 81)
    idx = gs.spread_members(u, groups, 8)
    assert len(idx) == 8 and set(groups[idx]) == {"a", "b"}
    corners = {(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)}
    # farthest-point order from a corner takes the four corners first in each group
    assert {tuple(p) for p in u[idx]} == corners
    np.testing.assert_array_equal(gs.spread_members(u[:5], groups[:5], 8), np.arange(5))


def test_select_takes_stable_points_least_violating_first_and_apart():
    x = np.array([[0.0], [0.05], [0.6], [0.9], [0.3]])
    sc = gs.Screen(x, degree=np.array([1.0, 1.0, 1.0, -1.0, 1.0]), violation=np.array([0.0, 0.0, 2.0, 0.0, 1.0]),
                   objective=np.array([5.0, 4.0, 1.0, 0.1, 3.0]))
    stable, unstable = gs.select(sc, np.array([0.0]), np.array([1.0]), 3, sigma=0.5)
    # 0.05 first (feasible, lower objective), 0.0 too close to it (DISTANCE = 0.25), then 0.3
    # (1 dB), then 0.6 (2 dB)
    assert [float(s[0]) for s in stable] == [0.05, 0.3, 0.6] and unstable == []
    stable, unstable = gs.select(sc, np.array([0.0]), np.array([1.0]), 6, sigma=0.5)
    assert [float(s[0]) for s in unstable] == [0.9]  # the unstable point, to be stabilized


def test_a_stabilizing_start_is_found_where_the_box_centre_is_unstable():
    # fopdt (QFTbx): a biproper loop with the first-order Padé delay, L(inf) = -kc*k, so every
    # closed loop with kc*k >= 1 is unstable; the box centre has kc = 1000. The screened points
    # with kc < 1/3 stabilize every member.
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "literature", "fopdt.yaml"))
    solver = Exchange(spec, SolveOptions(reference_starts=False))
    x0 = solver.scaling.to_x(solver.initial_design())
    assert solver.stability_set(x0).degree(x0) < 0
    stable, _ = Starts(solver).screened()
    assert stable and all(solver.stability_set(x).degree(x) > 0 for x in stable)


@pytest.mark.slow
def test_the_reference_designs_are_never_used_without_reference_starts(monkeypatch):
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "literature", "dcm-T33.yaml"))
    solver = Exchange(spec, SolveOptions(reference_starts=False))
    refs = [solver.scaling.to_x(d) for d in spec.reference_designs.values()]
    for x in Starts(solver).all():
        assert not any(np.allclose(x, r) for r in refs)
    with_refs = Exchange(spec, SolveOptions())
    assert any(np.allclose(x, refs[0]) for x in Starts(with_refs).all())


@pytest.mark.slow
@pytest.mark.parametrize("name, mode, best", [
    # best gains known: docs/literature.md (the run with reference starts)
    ("fopdt", "dense", 0.0658906),
    ("toolbox-1", "dense", 1645.93),
])
def test_new_user_solves_reach_the_best_known_gain(name, mode, best):
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "literature", name + ".yaml"))
    r = qftopt.solve(spec, mode=mode, reference_starts=False, parallel=False)
    assert r.status == "verified"
    assert r.objective <= best * 1.01


def test_the_batched_stability_degrees_are_the_degrees_one_design_at_a_time():
    from servo_spec import SMALL

    spec = qftopt.load_spec(dict(SMALL, sampling={"vertices": True, "grid": {"K": 3, "tau": 3}}))
    solver = Exchange(spec, SolveOptions(parallel=False))
    lo, hi = solver.scaling.bounds()
    xs = gs.sobol_points(lo, hi, 64, seed=0)
    sset = solver.stability_set(solver.scaling.to_x(solver.initial_design()))
    one_by_one = np.array([sset.degree(x) for x in xs])
    assert np.isfinite(one_by_one).all() and (one_by_one > 0).any() and (one_by_one < 0).any()
    np.testing.assert_array_equal(sset.degrees(xs), one_by_one)
    screened = gs.screen(xs, sset.degree, lambda x: 0.0, lambda x: 1.0, sset.degrees)
    np.testing.assert_array_equal(screened.degree, one_by_one)


def test_the_batched_sampled_margins_are_the_margins_one_design_at_a_time():
    from servo_spec import SMALL
    from qftopt.synthesis.nlp import worst_margins

    spec = qftopt.load_spec(dict(SMALL, sampling={"vertices": True, "grid": {"K": 3, "tau": 3}}))
    solver = Exchange(spec, SolveOptions(parallel=False))
    lo, hi = solver.scaling.bounds()
    xs = gs.sobol_points(lo, hi, 64, seed=0)  # some on the faces: Kp = 0 or Ki = 0
    with np.errstate(all="ignore"):
        one_by_one = np.array([solver.worst_margin(x) for x in xs])
        np.testing.assert_array_equal(worst_margins(solver.samples.sets, xs), one_by_one)
    assert np.isfinite(one_by_one).all() and np.ptp(one_by_one) > 10.0  # designs far apart (dB)
    for ss in solver.samples.sets:
        np.testing.assert_array_equal(ss.values_db_many(xs[:5]), np.stack([ss.values_db(x) for x in xs[:5]]))
