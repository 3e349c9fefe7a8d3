"""A proof that no design of the tunable box meets the sampled specs.

``infeasible`` is a claim about every design of the structure in the box; the local searches
of the synthesis cannot make it. :func:`prove_infeasible` does, for the sampled problem (the
members and frequencies the optimizer sampled, each a true member of the family at a true
frequency, so a proof on them is a proof for the whole family): a branch and bound over boxes
of the scaled tunables, each box enclosing every spec value of every sample by interval
arithmetic. A box is discarded when some sample is violated by every design in it (the
enclosure of its margin lies below zero); a box that cannot be discarded is split in two
along its widest side (relative to the whole box). When no box is left the problem is
proven infeasible, and the least enclosure of the violation over the discarded boxes is a
proven lower bound on the least achievable violation on these samples.

The arithmetic: real intervals ``[lo, hi]`` for the tunables, rectangular complex intervals
(real and imaginary part intervals) for the expressions, every bound rounded outward by one
unit in the last place after each IEEE operation (each is correctly rounded, so the exact
result lies within it); division through ``z·conj(w)/|w|²``. Rectangular enclosures of a
rational function overestimate on wide boxes (the dependency problem); subdivision makes them
tight, so the budget (:data:`MAX_BOXES`) decides how close to the feasibility border a proof
can reach. Moore, Kearfott and Cloud, *Introduction to Interval Analysis* (SIAM 2009), ch. 2–3
and 5 (outward rounding, the inclusion property, branch and bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qftopt.expressions import expr as ex

MAX_BOXES = 20000
"""Boxes examined at most."""

BATCH_ELEMENTS = 1 << 20
"""Boxes × samples evaluated at once (memory)."""


def _down(a):
    return np.nextafter(a, -np.inf)


def _up(a):
    return np.nextafter(a, np.inf)


def _imul(al, ah, bl, bh):
    """Real interval product."""
    with np.errstate(invalid="ignore"):
        p = np.stack(np.broadcast_arrays(al * bl, al * bh, ah * bl, ah * bh))
    p = np.where(np.isnan(p), 0.0, p)  # 0·∞ inside a product: the factor that is 0 decides
    return _down(p.min(axis=0)), _up(p.max(axis=0))


def _isq(al, ah):
    """Real interval square (non-negative)."""
    lo = np.where((al <= 0) & (ah >= 0), 0.0, np.minimum(al * al, ah * ah))
    return np.maximum(_down(lo), 0.0), _up(np.maximum(al * al, ah * ah))


@dataclass
class CInterval:
    """A rectangular complex interval: ``re ∈ [rl, rh]``, ``im ∈ [il, ih]`` (arrays)."""

    rl: np.ndarray
    rh: np.ndarray
    il: np.ndarray
    ih: np.ndarray

    @staticmethod
    def point(z) -> "CInterval":
        z = np.asarray(z, dtype=complex)
        return CInterval(z.real, z.real, z.imag, z.imag)

    @staticmethod
    def real(lo, hi) -> "CInterval":
        zero = np.zeros_like(np.asarray(lo, dtype=float))
        return CInterval(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), zero, zero)

    def abs2(self) -> tuple:
        """Enclosure of ``|z|²``."""
        a, b = _isq(self.rl, self.rh)
        c, d = _isq(self.il, self.ih)
        return np.maximum(_down(a + c), 0.0), _up(b + d)


class IntervalOps(ex.Ops):
    """:class:`~qftopt.expressions.expr.Ops` on :class:`CInterval` values."""

    def const(self, value):
        return CInterval.point(value)

    def add(self, a, b):
        return CInterval(_down(a.rl + b.rl), _up(a.rh + b.rh), _down(a.il + b.il), _up(a.ih + b.ih))

    def sub(self, a, b):
        return CInterval(_down(a.rl - b.rh), _up(a.rh - b.rl), _down(a.il - b.ih), _up(a.ih - b.il))

    def neg(self, a):
        return CInterval(-a.rh, -a.rl, -a.ih, -a.il)

    def mul(self, a, b):
        p, q = _imul(a.rl, a.rh, b.rl, b.rh), _imul(a.il, a.ih, b.il, b.ih)
        r, t = _imul(a.rl, a.rh, b.il, b.ih), _imul(a.il, a.ih, b.rl, b.rh)
        return CInterval(_down(p[0] - q[1]), _up(p[1] - q[0]), _down(r[0] + t[0]), _up(r[1] + t[1]))

    def div(self, a, b):
        n = self.mul(a, CInterval(b.rl, b.rh, -b.ih, -b.il))
        dl, dh = b.abs2()
        bad = dl <= 0
        dl = np.where(bad, 1.0, dl)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_l, inv_h = _down(1.0 / dh), _up(1.0 / dl)
        rl, rh = _imul(n.rl, n.rh, inv_l, inv_h)
        il, ih = _imul(n.il, n.ih, inv_l, inv_h)
        inf = np.inf
        return CInterval(np.where(bad, -inf, rl), np.where(bad, inf, rh), np.where(bad, -inf, il),
                         np.where(bad, inf, ih))


INTERVAL = IntervalOps()


def db_bounds(z: CInterval) -> tuple:
    """Enclosure of ``20·log10|z|`` (dB)."""
    lo, hi = z.abs2()
    with np.errstate(divide="ignore"):
        return _down(10.0 * np.log10(lo)) - 1e-12, _up(10.0 * np.log10(hi)) + 1e-12


def tunable_intervals(scaling, lo: np.ndarray, hi: np.ndarray) -> dict:
    """Tunable name → real interval (arrays over boxes) of scaled boxes ``[lo, hi]`` (boxes × d)."""
    out = {}
    for name, t in scaling.spec.tunables.items():
        if t.fixed is not None:
            out[name] = CInterval.point(np.full(len(lo), t.fixed))
            continue
        j = scaling.names.index(name)
        if t.log:
            a, b = _down(10.0 ** lo[:, j]), _up(10.0 ** hi[:, j])
        else:
            a, b = _down(t.scale * lo[:, j]), _up(t.scale * hi[:, j])
        out[name] = CInterval.real(np.minimum(a, b), np.maximum(a, b))
    return out


def enclose(model, data: np.ndarray, tunables: dict) -> CInterval:
    """Enclosure of a spec expression over boxes × samples.

    Parameters
    ----------
    model : SpecModel
        Its data slots are evaluated per sample (``data``: samples × (re, im) of each slot).
    data : array, shape (samples, 2·slots)
    tunables : dict
        Name → :class:`CInterval` over boxes, shape ``(boxes,)``.

    Returns
    -------
    CInterval
        Shape ``(boxes, samples)``.
    """
    slots = {ex.to_text(node): i for i, node in enumerate(model.slots)}
    col = {name: CInterval(v.rl[:, None], v.rh[:, None], v.il[:, None], v.ih[:, None])
           for name, v in tunables.items()}
    memo: dict = {}

    def walk(node):
        if not model.depends(node):
            i = slots[ex.to_text(node)]
            return CInterval.point((data[:, 2 * i] + 1j * data[:, 2 * i + 1])[None, :])
        if isinstance(node, ex.Name):
            if node.id in col:
                return col[node.id]
            if node.id not in memo:
                memo[node.id] = walk(model.spec.blocks[node.id])
            return memo[node.id]
        if isinstance(node, ex.Neg):
            return INTERVAL.neg(walk(node.operand))
        if isinstance(node, ex.Pow):
            return INTERVAL.power(walk(node.base), node.exponent)
        a, b = walk(node.left), walk(node.right)
        return {"+": INTERVAL.add, "-": INTERVAL.sub, "*": INTERVAL.mul, "/": INTERVAL.div}[node.op](a, b)

    return walk(model.item.expr)


def violation_bounds(sets: list, scaling, lo: np.ndarray, hi: np.ndarray, rows: list | None = None) -> tuple:
    """Per box, a proven lower bound on the largest violation (dB) over the samples of ``sets``.

    Positive: every design of the box violates some sample by at least that much.

    Parameters
    ----------
    rows : list of int arrays or None
        Per set, the sample rows to use (upper and lower kinds) or the frequency columns
        (spread); all when ``None``.

    Returns
    -------
    bound : array, shape (boxes,)
    witness : list of (set index, row) per box
        The sample that gives the bound.
    """
    tun = tunable_intervals(scaling, lo, hi)
    proven = np.full(len(lo), -np.inf)
    witness = np.full((len(lo), 2), -1, dtype=int)
    for k, ss in enumerate(sets):
        kind = ss.model.item.kind
        n_w = len(ss.omega)
        if kind == "spread":
            cols = np.arange(n_w) if rows is None else np.asarray(rows[k], dtype=int)
            if not len(cols):
                continue
            idx = (np.arange(ss.n_members)[:, None] * n_w + cols[None, :]).ravel()
            f_lo, f_hi = db_bounds(enclose(ss.model, ss.data[idx], tun))
            f_lo = f_lo.reshape(len(lo), ss.n_members, len(cols))
            f_hi = f_hi.reshape(len(lo), ss.n_members, len(cols))
            v = f_lo.max(axis=1) - f_hi.min(axis=1) - ss.bound[cols][None, :]
            where = cols
        else:
            idx = np.arange(len(ss.data)) if rows is None else np.asarray(rows[k], dtype=int)
            if not len(idx):
                continue
            f_lo, f_hi = db_bounds(enclose(ss.model, ss.data[idx], tun))
            b = ss.bound[idx % n_w][None, :]
            v = f_lo - b if kind == "upper" else b - f_hi
            where = idx
        best = v.argmax(axis=1)
        value = v[np.arange(len(lo)), best]
        better = value > proven
        proven = np.where(better, value, proven)
        witness[better] = np.stack([np.full(int(better.sum()), k), where[best[better]]], axis=1)
    return proven, witness


@dataclass
class Proof:
    """The outcome of :func:`prove_infeasible`.

    Attributes
    ----------
    proven : bool
        Every box discarded: no design of the box meets the samples.
    least_violation_bound_db : float or None
        With ``proven``: every design violates some sample by at least this (dB).
    boxes : int
        Boxes examined.
    open_boxes : int
        Boxes left undecided when the budget ran out.
    samples : int
    """

    proven: bool
    least_violation_bound_db: float | None
    boxes: int
    open_boxes: int
    samples: int


def prove_infeasible(sets: list, scaling, max_boxes: int = MAX_BOXES, time_left=None) -> Proof:
    """Branch and bound over the scaled tunable box: is every design violated on ``sets``?

    Parameters
    ----------
    sets : list of SampleSet
    scaling : Scaling
    max_boxes : int
    time_left : callable or None
        Seconds left; the search stops (unproven) when it reaches 0.
    """
    lo0, hi0 = scaling.bounds()
    width0 = np.where(hi0 > lo0, hi0 - lo0, 1.0)
    n_samples = int(sum(len(ss.data) for ss in sets))
    open_lo, open_hi = lo0[None, :].copy(), hi0[None, :].copy()
    seen, least = 0, np.inf
    # The samples that discarded a box so far: tried first on every batch, the whole set only
    # on the boxes they leave (most boxes fall to a few samples).
    witnesses = [np.zeros(0, dtype=int) for _ in sets]
    while len(open_lo):
        if seen >= max_boxes or (time_left is not None and time_left() <= 0):
            break
        w_count = sum(len(w) for w in witnesses)
        batch = max(1, BATCH_ELEMENTS // max(w_count or n_samples, 1))
        take = min(batch, len(open_lo), max_boxes - seen)
        lo, hi = open_lo[:take], open_hi[:take]
        open_lo, open_hi = open_lo[take:], open_hi[take:]
        seen += take
        v = np.full(take, -np.inf)
        if w_count:
            v, _ = violation_bounds(sets, scaling, lo, hi, witnesses)
        rest = np.flatnonzero(v <= 0)
        for start in range(0, len(rest), max(1, BATCH_ELEMENTS // max(n_samples, 1))):
            part = rest[start:start + max(1, BATCH_ELEMENTS // max(n_samples, 1))]
            vp, wp = violation_bounds(sets, scaling, lo[part], hi[part])
            v[part] = np.maximum(v[part], vp)
            for k, row in wp[vp > 0]:
                witnesses[k] = np.union1d(witnesses[k], [row])
        done = v > 0
        if done.any():
            least = min(least, float(v[done].min()))
        lo, hi = lo[~done], hi[~done]
        if len(lo):
            j = np.argmax((hi - lo) / width0, axis=1)
            mid = 0.5 * (lo[np.arange(len(lo)), j] + hi[np.arange(len(lo)), j])
            left_hi, right_lo = hi.copy(), lo.copy()
            left_hi[np.arange(len(lo)), j] = mid
            right_lo[np.arange(len(lo)), j] = mid
            open_lo = np.concatenate([open_lo, lo, right_lo])
            open_hi = np.concatenate([open_hi, left_hi, hi])
    proven = len(open_lo) == 0
    return Proof(proven, least if proven else None, seen, len(open_lo), n_samples)
