"""The global phase's independent local solves in worker processes: the same answer for any number."""

import numpy as np
import pytest

import qftopt
from qftopt.synthesis import parallel
from servo_spec import SMALL
from test_budgets import _without_timings

# 20 grid members and the nominal: more than the global phase's 16, so it solves a reduced problem
GRID = dict(SMALL, sampling={"grid": {"K": 4, "tau": 5}}, solve={"starts": 2, "screen_points": 64})


def test_one_and_three_workers_give_the_same_json(monkeypatch):
    pools = []
    real = parallel.ProcessPoolExecutor

    def counting(*args, **kwargs):
        pools.append(kwargs.get("max_workers"))
        return real(*args, **kwargs)

    monkeypatch.setattr(parallel, "ProcessPoolExecutor", counting)
    serial = qftopt.solve(GRID, reference_starts=False, workers=1)
    assert pools == []
    forked = qftopt.solve(GRID, reference_starts=False, workers=3)
    assert pools == [2]  # the global phase's two workers besides this process, for its 3 starts
    assert serial.status == "verified"
    assert _without_timings(forked) == _without_timings(serial)


@pytest.mark.parametrize("workers", [0, 1.5])
def test_workers_must_be_a_whole_number_of_processes(workers):
    with pytest.raises(qftopt.SpecError) as info:
        qftopt.solve(SMALL, workers=workers)
    assert info.value.path == "solve.workers"


def test_the_screening_in_parts_gives_the_scores_of_one_process():
    from qftopt.synthesis import global_search as gs
    from qftopt.synthesis.exchange import Exchange
    from qftopt.synthesis.options import SolveOptions

    ex = Exchange(qftopt.load_spec(SMALL), SolveOptions(reference_starts=False))
    lo, hi = ex.scaling.bounds()
    xs = gs.sobol_points(lo, hi, 2 * parallel.SCREEN_PART + 7, seed=0)
    degree = ex.stability_set(ex.scaling.to_x(ex.initial_design())).degree

    def violation(x):
        return -ex.worst_margin(x)

    def objective(x):
        return float(ex.objective(x))

    one = gs.screen(xs, degree, violation, objective)
    cut = parallel.screen_in_workers(xs, degree, violation, objective, workers=2)
    for field in ("x", "degree", "violation", "objective"):
        np.testing.assert_array_equal(getattr(cut, field), getattr(one, field))
