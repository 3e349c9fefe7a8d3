"""The ``spread`` kind: the spread of ``20·log10|f|`` over the members within an allowed band.

The tracking spec of QFT: at each frequency the largest minus the smallest ``20log|f|`` over
the members may be at most ``20log|U| − 20log|L|`` (margin: that difference minus the
spread). In the sampled NLP it takes epigraph variables per frequency,
``lo_ω ≤ 20log10|f_m| ≤ hi_ω`` for every member and ``hi_ω − lo_ω ≤ allowed_ω``.
"""

from __future__ import annotations

import numpy as np

from qftopt.kinds.base import Kind, local_minima_rows


ROOM_SHARE = 0.5
"""A back-off takes at most this share of the allowed spread (see :meth:`Spread.tightened`)."""


class Spread(Kind):
    """The spread over members of ``20·log10|f|``, bounded by ``|upper|/|lower|``."""

    name = "spread"
    bound_keys = ("upper", "lower")
    extremes = ("max", "min")
    meaning = "max − min of 20log|f| over members ≤ 20log(|upper|/|lower|)"
    parts = ("high", "low")
    fits_prefilter = True

    def allowed(self, bounds: list):
        return bounds[0] - bounds[1]

    def envelope(self, item) -> dict:
        upper, lower = self.bound_nodes(item)
        return {"upper": upper, "lower": lower}

    def margin(self, allowed, responses: list):
        return allowed - (responses[0] - responses[1])

    def part(self, name: str, allowed, response):
        # allowed − (r_high − r_low) = (allowed − r_high) + r_low
        return allowed - response if name == "high" else response

    def tightened(self, allowed, backoff):
        # at most half the allowed spread: where it vanishes (|T_U/T_L| → 1 at low frequency)
        # so does every member's spread, and a constant back-off would leave no design there
        return allowed - np.minimum(backoff, ROOM_SHARE * np.maximum(allowed, 0.0))

    def sample_margins(self, allowed: np.ndarray, f: np.ndarray) -> np.ndarray:
        return self.margin(allowed, [f.max(axis=0), f.min(axis=0)])

    def nlp_rows(self, builder, k: int, ss, act: np.ndarray, q: np.ndarray) -> None:
        rows = builder.rows
        cols = act % len(ss.omega)
        freqs = np.unique(cols)
        lo = builder.new_variables(2 * len(freqs))
        hi = lo + len(freqs)
        builder.epi_layout.append((k, freqs))
        where = np.searchsorted(freqs, cols)
        r = rows.add(len(act), 0.0)             # f − hi ≤ 0
        rows.on_sample(r, q, 1.0)
        rows.on_variable(r, hi + where, -1.0)
        r = rows.add(len(act), 0.0)             # lo − f ≤ 0
        rows.on_sample(r, q, -1.0)
        rows.on_variable(r, lo + where, 1.0)
        r = rows.add(len(freqs), -ss.bound[freqs])  # hi − lo − allowed − t ≤ 0
        rows.on_variable(r, hi + np.arange(len(freqs)), 1.0)
        rows.on_variable(r, lo + np.arange(len(freqs)), -1.0)
        if builder.least_violation:
            rows.on_variable(r, -1, -1.0)
        builder.keys += ([("hi", k, int(i)) for i in act] + [("lo", k, int(i)) for i in act]
                         + [("sp", k, int(j)) for j in freqs])

    def select(self, ss, f: np.ndarray, near_db: float, lv: float, spread_k: int) -> np.ndarray:
        # at the local minima over frequency of the margin and their neighbours, the spread_k
        # highest and lowest members
        margin = self.sample_margins(ss.bound, f) + lv
        cols = local_minima_rows(margin[None, :], near_db)
        cols = np.unique(np.clip(np.concatenate([cols - 1, cols, cols + 1]), 0, len(margin) - 1))
        order = np.argsort(f[:, cols], axis=0)
        k = min(spread_k, f.shape[0])
        members = np.concatenate([order[:k], order[-k:]], axis=0)  # (2k, len(cols))
        # Every frequency keeps its current extremes, so the spread cannot escape elsewhere.
        everywhere = np.stack([f.argmax(axis=0), f.argmin(axis=0)]) * f.shape[1] + np.arange(f.shape[1])
        return np.unique(np.concatenate([(members * f.shape[1] + cols[None, :]).ravel(), everywhere.ravel()]))

    def proof_rows(self, n_omega: int, rows: np.ndarray, margins: np.ndarray, limit: int,
                   members: int) -> tuple:
        # the extreme members at the binding frequencies
        cols = np.unique(rows % n_omega)
        cols = cols[np.argsort(margins[cols], kind="stable")[:limit // (2 * members)]]
        chosen = np.unique(rows // n_omega)
        return cols, len(chosen), (chosen[:, None] * n_omega + cols[None, :]).ravel()

    def violation_bound(self, allowed: np.ndarray, enclose, n_members: int, n_omega: int, rows) -> tuple:
        cols = np.arange(n_omega) if rows is None else np.asarray(rows, dtype=int)
        if not len(cols):
            return None, None
        idx = (np.arange(n_members)[:, None] * n_omega + cols[None, :]).ravel()
        f_lo, f_hi = enclose(idx)
        f_lo = f_lo.reshape(len(f_lo), n_members, len(cols))
        f_hi = f_hi.reshape(len(f_hi), n_members, len(cols))
        return f_lo.max(axis=1) - f_hi.min(axis=1) - allowed[cols][None, :], cols


SPREAD = Spread()
