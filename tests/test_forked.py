"""Independent calls in forked workers: the results of the calls made here, in order."""

import os

import numpy as np
import pytest

from qftopt import load_spec
from qftopt.common.workers import Forked, fork_map
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.starts import Starts

from servo_spec import SMALL

STATE = {"calls": 0}


def _square_and_count(x):
    STATE["calls"] += 1  # seen only by the process that runs the call
    return x * x, os.getpid()


def _fails_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_results_come_in_call_order_from_other_processes(workers):
    out = Forked(_square_and_count, list(range(7)), workers=workers).results()
    assert [v for v, _ in out] == [x * x for x in range(7)]
    assert all(pid != os.getpid() for _, pid in out)
    assert len({pid for _, pid in out}) <= workers
    assert STATE["calls"] == 0  # the workers' copies counted, not this process


def test_an_exception_of_a_call_is_raised_by_results_and_no_items_is_fine():
    with pytest.raises(ValueError, match="three"):
        Forked(_fails_on_three, [1, 2, 3, 4]).results()
    assert Forked(_fails_on_three, []).results() == []


def _dies_in_a_worker(x):
    if os.getpid() != PARENT:
        os._exit(1)  # the worker process is lost, as to a crash or a kill
    return -x


PARENT = os.getpid()


def test_an_exception_in_a_worker_is_not_run_again_here():
    calls = []

    def fails(x):
        calls.append(x)  # seen here only when the call runs here
        raise ValueError(f"item {x}")

    with pytest.raises(ValueError, match="item 0"):
        Forked(fails, [0, 1], workers=2).results()
    assert calls == []


def test_a_lost_worker_is_reported_and_its_calls_run_here():
    with pytest.warns(RuntimeWarning, match="worker process was lost"):
        out = Forked(_dies_in_a_worker, [1, 2, 3], workers=2).results()
    assert out == [-1, -2, -3]


def test_fork_map_with_one_worker_runs_here_and_forked_with_one_runs_beside():
    assert fork_map(lambda x: os.getpid(), [1, 2], workers=1) == [os.getpid()] * 2
    assert Forked(lambda x: os.getpid(), [1, 2], workers=1).results()[0] != os.getpid()


@pytest.mark.slow
def test_the_global_phase_is_the_same_in_forked_workers_and_here():
    # 5 x 5 grid of the servo's (K, tau) box: 25 design members, more than the global phase's 16
    spec = dict(SMALL, sampling={"vertices": True, "grid": {"K": 5, "tau": 5}})
    here = Exchange(load_spec(spec), SolveOptions(parallel=False))
    apart = Exchange(load_spec(spec), SolveOptions(parallel=True))
    assert len(here.samples.family) > 16
    a, b = Starts(here).global_starts(), Starts(apart).global_starts()
    assert a is not None and len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert here.iterations == apart.iterations > 0
