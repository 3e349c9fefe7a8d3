"""The global phase's batches: distinct minima, the Bayesian stopping rule, the next starts."""

import numpy as np

from qftopt.synthesis import basins
from qftopt.synthesis import global_search as gs


def test_distinct_minima_merge_values_within_the_tolerance():
    assert basins.distinct_minima([]) == 0
    assert basins.distinct_minima([14.263793, 14.2637931, 14.263794]) == 1  # within 1e-6 of each other
    assert basins.distinct_minima([70.594006, 70.599422, 708.3]) == 3
    assert basins.distinct_minima([1.0, 1.0 + 5e-6], rtol=1e-5) == 1


def test_the_stopping_rule_of_boender_and_rinnooy_kan():
    # w(n - 1)/(n - w - 2) >= w + 1/2 goes on (Math. Programming 37, 1987):
    assert not basins.more_minima_likely(14, 1)  # 13/11 = 1.18 < 1.5: the paper's first batch
    assert basins.more_minima_likely(14, 5)  # 5*13/7 = 9.3: maglev-upper-extended's first batch
    assert basins.more_minima_likely(14, 3)  # 3*13/9 = 4.33 >= 3.5
    assert not basins.more_minima_likely(40, 3)  # 3*39/35 = 3.34 < 3.5
    assert basins.more_minima_likely(4, 2)  # too few searches to estimate: go on
    assert not basins.more_minima_likely(6, 0)  # no minimum: the least-violation search takes over


def test_the_batches_grow_with_the_dimension():
    assert [basins.max_batches(d) for d in (1, 2, 3, 4, 5, 6)] == [1, 1, 2, 3, 4, 5]


def test_the_next_starts_are_stable_least_violating_and_away_from_the_used_ones():
    lo, hi = np.zeros(2), np.ones(2)
    x = np.array([[0.1, 0.1], [0.15, 0.12], [0.6, 0.6], [0.9, 0.1], [0.5, 0.9], [0.62, 0.58]])
    sc = gs.Screen(x, degree=np.array([1.0, 1.0, 1.0, -1.0, 1.0, 1.0]),
                   violation=np.array([0.0, 0.0, 0.2, 0.0, 0.5, 0.1]),
                   objective=np.array([1.0, 0.5, 1.0, 0.1, 1.0, 2.0]))
    used = [np.array([0.12, 0.1])]  # the first two points are within a quarter of the box of it
    picked = basins._away_from(sc, lo, hi, 2, 0.5, used)
    # x[3] is unstable; of the rest, x[5] (violation 0.1) before x[2] (0.2), which is too close to it
    np.testing.assert_array_equal(np.array(picked), x[[5, 4]])
