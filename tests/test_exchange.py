"""The exchange engine's moves on a small servo: counterexamples, room for a proof, local solves."""

import numpy as np
import pytest

import qftopt
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.local_solve import LocalSolution
from qftopt.synthesis.options import SolveOptions
from test_solve import SMALL


@pytest.fixture()
def exchange():
    return Exchange(qftopt.load_spec(SMALL), SolveOptions(parallel=False))


def test_a_counterexample_adds_its_member_everywhere_and_its_frequency_to_its_spec(exchange):
    samples = exchange.samples
    members, omegas = len(samples.family), [len(w) for w in samples.omegas]
    cx = {"parameters": {"K": 3.3, "tau": 0.17}, "scenario": "", "spec": "sensitivity", "omega": 7.77}
    assert exchange.add_counterexample(cx) == 2  # one member, one frequency
    assert len(samples.family) == members + 1
    assert [len(w) for w in samples.omegas] == [omegas[0], omegas[1] + 1]
    assert 7.77 in samples.omegas[1] and 7.77 not in samples.omegas[0]
    assert all(ss.n_members == members + 1 for ss in samples.sets)
    assert exchange.add_counterexample(cx) == 0  # already sampled


def test_back_off_asks_room_then_doubles_it(exchange):
    samples = exchange.samples
    before = [ss.bound.copy() for ss in samples.sets]
    assert exchange.back_off(["sensitivity"], 0.05) == {1: 0.05}
    assert exchange.back_off(["sensitivity"], 0.05) == {1: 0.1}
    # an upper bound asks 0.1 dB more margin: its allowed level 0.1 dB lower; the other spec untouched
    np.testing.assert_allclose(samples.sets[1].bound, before[1] - 0.1, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(samples.sets[0].bound, before[0])


def test_a_local_solve_returns_a_typed_solution_and_the_engine_counts_its_work(exchange):
    x0 = exchange.scaling.to_x(SMALL["reference_designs"]["guess"])
    sol = exchange.local_solve(x0)
    assert isinstance(sol, LocalSolution) and sol.t is None
    assert sol.iterations > 0 and exchange.iterations == sol.iterations
    assert exchange.last_status == sol.status and exchange.last_size == sol.size
    # feasible means what it says, on the engine's own samples
    assert sol.feasible == (exchange.worst_margin(sol.x) >= -1e-4 and sol.stability_row > 0)
    assert sol.objective == pytest.approx(float(exchange.objective(sol.x)), rel=0, abs=0)
