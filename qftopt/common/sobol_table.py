"""SciPy's scrambled Sobol' points for the default seed, stored, so a solve need not import ``scipy.stats``.

The global phase draws ``qmc.Sobol(d, scramble=True, seed=0)`` points (at most 256 of them), and
importing ``scipy.stats`` costs more CPU than screening them: its import builds the docstrings of
every distribution (``python -X importtime``; ``docs/benchmarks.md`` has the figures). The first
:data:`POINTS` points of that sequence for ``d = 1 … MAX_DIMENSION`` are stored in
``sobol_seed0.npz`` as the integers SciPy scales by ``2**-BITS``, so :func:`unit_points` returns
bit for bit what SciPy draws. Other seeds, dimensions or counts come from SciPy itself.

Regenerate the file with ``python -m qftopt.common.sobol_table`` (``tests/test_sobol_table.py``
compares it with SciPy).
"""

from __future__ import annotations

import os

import numpy as np

POINTS = 256
"""Points stored per dimension: the default screen (:data:`~qftopt.synthesis.global_search.SCREEN_POINTS`)."""

MAX_DIMENSION = 12
"""Largest number of free tunables with stored points."""

SEED = 0
"""The seed of the stored sequences (:attr:`~qftopt.synthesis.options.SolveOptions.seed`'s default)."""

BITS = 30
"""SciPy's default number of bits of a Sobol' point: each coordinate is an integer times ``2**-BITS``."""

PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sobol_seed0.npz")

_TABLE: dict = {}


def scipy_points(d: int, n: int, seed: int) -> np.ndarray:
    """The first ``n`` points of ``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed)``, shape ``(n, d)``."""
    from scipy.stats import qmc

    m = int(np.ceil(np.log2(max(n, 1))))
    return qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)[:n]


def unit_points(d: int, n: int, seed: int) -> np.ndarray:
    """The first ``n`` scrambled Sobol' points in ``[0, 1)^d``: stored ones for the default seed,
    else SciPy's (the same numbers either way)."""
    if seed != SEED or n > POINTS or not 1 <= d <= MAX_DIMENSION or not os.path.exists(PATH):
        return scipy_points(d, n, seed)
    if not _TABLE:
        with np.load(PATH) as data:
            _TABLE.update({int(key[1:]): data[key] for key in data.files})
    return _TABLE[d][:n].astype(float) * 2.0 ** -BITS


def write_table(path: str = PATH) -> None:
    """Write the stored points from SciPy (``d = 1 … MAX_DIMENSION``, :data:`POINTS` each)."""
    arrays = {}
    for d in range(1, MAX_DIMENSION + 1):
        scaled = scipy_points(d, POINTS, SEED) * 2.0 ** BITS
        ints = np.round(scaled).astype(np.uint32)
        if not np.array_equal(ints.astype(float), scaled):
            raise ValueError(f"SciPy's Sobol' points in {d} dimensions are not multiples of 2**-{BITS}")
        arrays[f"d{d}"] = ints
    np.savez_compressed(path, **arrays)


if __name__ == "__main__":
    write_table()
    print(f"wrote {PATH}")
