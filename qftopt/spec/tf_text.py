"""python-control transfer functions given in a dict spec, as expression strings.

In a dict spec, a block or a spec bound (``bound``, ``upper``, ``lower``, ``prefilter``) may be
a ``control.TransferFunction``; :func:`tf_to_expr` turns it into an expression string at load
time (continuous-time SISO only). The export the other way is :mod:`qftopt.evaluate.interop`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qftopt.errors import SpecError


def _poly_text(coeffs) -> str:
    coeffs = [float(c) for c in np.atleast_1d(np.asarray(coeffs, dtype=float))]
    while len(coeffs) > 1 and coeffs[0] == 0:
        coeffs = coeffs[1:]
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0:
            continue
        power = n - i
        term = repr(c) if power == 0 else (f"{c!r}*s" if power == 1 else f"{c!r}*s**{power}")
        terms.append(term)
    return "(" + (" + ".join(terms) if terms else "0.0") + ")"


def tf_to_expr(tf: Any, path: str = "") -> str:
    """A continuous-time SISO ``control.TransferFunction`` as an expression string in ``s``.

    Raises
    ------
    SpecError
        For a MIMO or discrete-time system, or non-finite coefficients.
    """
    if getattr(tf, "ninputs", 1) != 1 or getattr(tf, "noutputs", 1) != 1:
        raise SpecError("expected a SISO transfer function", path)
    dt = getattr(tf, "dt", 0)
    if dt not in (0, None):
        raise SpecError(f"expected a continuous-time transfer function (dt = 0), got dt = {dt}", path)
    num = np.asarray(tf.num[0][0], dtype=float)
    den = np.asarray(tf.den[0][0], dtype=float)
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))) or not np.any(den):
        raise SpecError("the transfer function has non-finite coefficients or a zero denominator", path)
    return f"{_poly_text(num)}/{_poly_text(den)}"
