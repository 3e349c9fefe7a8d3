"""The stored Sobol' points are SciPy's, bit for bit, and a solve does not import ``scipy.stats``."""

import subprocess
import sys

import numpy as np
import pytest

from qftopt.common import sobol_table as st
from qftopt.synthesis import global_search as gs


@pytest.mark.parametrize("d", range(1, st.MAX_DIMENSION + 1))
def test_stored_points_equal_scipys_draw(d):
    # the reference is scipy.stats.qmc.Sobol itself (random_base2 of the next power of two, cut)
    for n in (1, 5, 64, 200, st.POINTS):
        np.testing.assert_array_equal(st.unit_points(d, n, st.SEED), st.scipy_points(d, n, st.SEED))


def test_other_seeds_counts_and_dimensions_come_from_scipy():
    from scipy.stats import qmc

    assert np.array_equal(st.unit_points(3, 32, 7), qmc.Sobol(d=3, scramble=True, seed=7).random_base2(5))
    big = st.unit_points(2, 2 * st.POINTS, st.SEED)
    assert big.shape == (2 * st.POINTS, 2)
    np.testing.assert_array_equal(big[:st.POINTS], st.unit_points(2, st.POINTS, st.SEED))
    wide = st.unit_points(st.MAX_DIMENSION + 1, 16, st.SEED)
    np.testing.assert_array_equal(wide, qmc.Sobol(d=st.MAX_DIMENSION + 1, scramble=True, seed=0).random_base2(4))


def test_screening_points_do_not_import_scipy_stats():
    code = ("import sys, numpy as np; from qftopt.synthesis import global_search as gs; "
            "gs.sobol_points(np.zeros(4), np.ones(4), 256, 0); print('scipy.stats' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    lo, hi = np.array([0.0, -1.0]), np.array([2.0, 1.0])
    u = np.clip(-gs.OVERSHOOT + (1 + 2 * gs.OVERSHOOT) * st.scipy_points(2, 256, 0), 0.0, 1.0)
    np.testing.assert_array_equal(gs.sobol_points(lo, hi, 256, 0), lo + u * (hi - lo))
