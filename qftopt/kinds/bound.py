"""The ``upper`` and ``lower`` kinds: a bound on ``|f(jω)|`` that every member must meet.

``upper``: ``|f| ≤ |B|`` (margin ``20log|B| − 20log|f|``); ``lower``: ``|f| ≥ |B|`` (margin
``20log|f| − 20log|B|``). In the sampled NLP each (member, frequency) sample is one row
``±(20log10|f| − 20log10|B|) ≤ 0``.
"""

from __future__ import annotations

import numpy as np

from qftopt.kinds.base import ROWS_PER_FREQUENCY, Kind, local_minima_rows


class MagnitudeBound(Kind):
    """A one-sided bound on ``|f|``: ``sign = +1`` from above (upper), ``−1`` from below (lower)."""

    bound_keys = ("bound",)
    takes_bound_db = True

    def __init__(self, name: str, sign: float, meaning: str):
        self.name, self.sign, self.meaning = name, sign, meaning
        self.extremes = ("max",) if sign > 0 else ("min",)

    def allowed(self, bounds: list):
        return bounds[0]

    def envelope(self, item) -> dict:
        return {"upper" if self.sign > 0 else "lower": self.bound_nodes(item)[0]}

    def margin(self, allowed, responses: list):
        return allowed - responses[0] if self.sign > 0 else responses[0] - allowed

    def tightened(self, allowed, backoff):
        return allowed - backoff if self.sign > 0 else allowed + backoff

    def sample_margins(self, allowed: np.ndarray, f: np.ndarray) -> np.ndarray:
        return self.margin(allowed[None, :], [f])

    def nlp_rows(self, builder, k: int, ss, act: np.ndarray, q: np.ndarray) -> None:
        cols = act % len(ss.omega)
        r = builder.rows.add(len(act), -self.sign * ss.bound[cols])
        builder.rows.on_sample(r, q, self.sign)
        if builder.least_violation:
            builder.rows.on_variable(r, -1, -1.0)
        builder.keys += [("f", k, int(i)) for i in act]

    def select(self, ss, f: np.ndarray, near_db: float, lv: float, spread_k: int) -> np.ndarray:
        # each member's local worst frequencies, within 1 dB of the worst member there
        m = self.sample_margins(ss.bound, f) + lv
        rows = local_minima_rows(m, near_db)
        close = (m <= m.min(axis=0, keepdims=True) + 1.0).ravel()
        rows = rows[close[rows]]
        # At most ROWS_PER_FREQUENCY members per frequency: the worst ones.
        cols = rows % m.shape[1]
        order = np.lexsort((m.ravel()[rows], cols))
        rows, cols = rows[order], cols[order]
        rank = np.arange(len(rows)) - np.searchsorted(cols, cols)
        return np.sort(rows[rank < ROWS_PER_FREQUENCY])

    def proof_rows(self, n_omega: int, rows: np.ndarray, margins: np.ndarray, limit: int,
                   members: int) -> tuple:
        # the most violated rows, as one member at their own frequencies
        rows = rows[np.argsort(margins.ravel()[rows], kind="stable")[:limit]]
        return rows % n_omega, 1, rows

    def violation_bound(self, allowed: np.ndarray, enclose, n_members: int, n_omega: int, rows) -> tuple:
        idx = np.arange(n_members * n_omega) if rows is None else np.asarray(rows, dtype=int)
        if not len(idx):
            return None, None
        f_lo, f_hi = enclose(idx)
        b = allowed[idx % n_omega][None, :]
        return (f_lo - b if self.sign > 0 else b - f_hi), idx


UPPER = MagnitudeBound("upper", 1.0, "|f| ≤ |bound| for every member")
LOWER = MagnitudeBound("lower", -1.0, "|f| ≥ |bound| for every member")
