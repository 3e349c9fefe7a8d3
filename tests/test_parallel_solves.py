"""The global phase's independent local solves in worker processes: the same answer for any number."""

import numpy as np
import pytest

import qftopt
from qftopt.synthesis import basins
from servo_spec import SMALL
from test_budgets import _without_timings

# 20 grid members and the nominal: more than the global phase's 16, so it solves a reduced problem
GRID = dict(SMALL, sampling={"grid": {"K": 4, "tau": 5}}, solve={"starts": 2, "screen_points": 64})


def test_one_and_three_workers_give_the_same_json(monkeypatch):
    pools = []
    real = basins.Forked

    def counting(fn, items, workers=None):
        pools.append(workers)
        return real(fn, items, workers)

    monkeypatch.setattr(basins, "Forked", counting)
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

