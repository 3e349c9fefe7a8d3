"""One BLAS thread per process while qftopt works.

qftopt parallelizes by processes (the reference designs are checked in a second process
while the optimizer runs), and its linear algebra is many small problems (8 × 8 companion
matrices, short matrix-vector products). OpenBLAS's own threads then only compete with the
other process and spin while waiting. Solving ``specs/paper.yaml`` five times each, interleaved
in one process, the median ``solve_seconds`` was 2.77 s with one BLAS thread and 3.61 s with
OpenBLAS's default of two (ratio 0.77). The limit is set with threadpoolctl and restored on
exit, so a caller's own BLAS settings are untouched.
"""

from __future__ import annotations

import contextlib

_CONTROLLER = None


@contextlib.contextmanager
def single_blas_thread():
    """Context manager: BLAS libraries loaded in this process use one thread inside it."""
    global _CONTROLLER
    try:
        if _CONTROLLER is None:
            from threadpoolctl import ThreadpoolController

            _CONTROLLER = ThreadpoolController()  # finds the loaded BLAS libraries once
        limiter = _CONTROLLER.limit(limits=1, user_api="blas")
    except Exception:  # no threadpoolctl support on this platform: run unlimited
        limiter = contextlib.nullcontext()
    with limiter:
        yield
