"""Which tunables of a design sit at a limit of their box (``tunables.<name>.min``/``max``).

A tunable at its limit means the box, not the specs, decided its value: the answer would
change with a wider box. :func:`at_box_limits` names them, for the result and the text.
"""

from __future__ import annotations

import math
from typing import Mapping

BOX_RTOL = 1e-3
"""A tunable within this fraction of its range (of ``log10`` of it for a log-scaled tunable)
of a limit counts as at that limit."""


def at_box_limits(spec, design: Mapping[str, float], rtol: float = BOX_RTOL) -> list:
    """The free tunables of ``design`` at (or within ``rtol`` of the range of) a box limit.

    Parameters
    ----------
    spec : Spec
    design : mapping
        Tunable → value (SI).
    rtol : float
        Fraction of the range ``max − min`` (of ``log10 max − log10 min`` for ``log: true``).

    Returns
    -------
    list of dict
        ``{"name", "value", "limit": "min" | "max", "bound", "unit"}`` in spec order.
    """
    out = []
    for name, t in spec.tunables.items():
        if t.fixed is not None or name not in design:
            continue
        v = float(design[name])
        if t.log and t.min > 0 and v > 0:
            x, lo, hi = math.log10(v), math.log10(t.min), math.log10(t.max)
        else:
            x, lo, hi = v, t.min, t.max
        tol = rtol * (hi - lo)
        for limit, bound, at in (("min", t.min, x - lo <= tol), ("max", t.max, hi - x <= tol)):
            if at:
                out.append({"name": name, "value": v, "limit": limit, "bound": bound, "unit": t.unit})
                break
    return out
