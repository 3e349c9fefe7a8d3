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

The arithmetic is the certifier's (:mod:`qftopt.certify.intervals`: outward-rounded real and
rectangular complex intervals; :mod:`qftopt.certify.jets`: their gradients), on the tunables
of each box with the plant data of each sample as points; each value is the better of the
plain interval value and the mean-value form around the box centre. Enclosures of a rational
function overestimate on wide boxes (the dependency problem); subdivision makes them tight, so
the budget (boxes, :data:`MAX_BOXES`, and sample enclosures) decides how close to the
feasibility border a proof can reach. Moore, Kearfott and Cloud, *Introduction to Interval Analysis* (SIAM 2009), ch. 2–3
and 5 (outward rounding, the inclusion property, branch and bound).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from qftopt.certify.intervals import Complex, Interval, down, up
from qftopt.certify.jets import JETS, Jet, real_leaf
from qftopt.expressions import expr as ex
from qftopt.kinds import kind_of

MAX_BOXES = 20000
"""Boxes examined at most."""

BATCH_ELEMENTS = 1 << 20
"""Boxes × samples evaluated at once (memory)."""


def _value_box(scaling, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """Tunable-value boxes (boxes × free tunables) of scaled boxes, rounded outward."""
    vlo, vhi = np.empty_like(lo), np.empty_like(hi)
    for j, t in enumerate(scaling.tunables):
        if t.log:
            a, b = down(10.0 ** lo[:, j]), up(10.0 ** hi[:, j])
        else:
            a, b = down(t.scale * lo[:, j]), up(t.scale * hi[:, j])
        vlo[:, j], vhi[:, j] = np.minimum(a, b), np.maximum(a, b)
    return vlo, vhi


def _tree_values(model, data: np.ndarray, leaves: dict, ops, point):
    """A spec expression on the ops' values: tunables from ``leaves``, data slots per sample."""
    slots = {ex.to_text(node): i for i, node in enumerate(model.slots)}
    memo: dict = {}

    def walk(node):
        if not model.depends(node):
            i = slots[ex.to_text(node)]
            return point(data[:, 2 * i], data[:, 2 * i + 1])
        if isinstance(node, ex.Name):
            if node.id in leaves:
                return leaves[node.id]
            if node.id not in memo:
                memo[node.id] = walk(model.spec.blocks[node.id])
            return memo[node.id]
        if isinstance(node, ex.Neg):
            return ops.neg(walk(node.operand))
        if isinstance(node, ex.Pow):
            return ops.power(walk(node.base), node.exponent)
        left, right = walk(node.left), walk(node.right)
        return {"+": ops.add, "-": ops.sub, "*": ops.mul, "/": ops.div}[node.op](left, right)

    return walk(model.item.expr)


def enclose_db(model, data: np.ndarray, scaling, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """Enclosure of ``20·log10|f|`` (dB) of one spec over boxes × samples.

    The better of the plain interval value and the mean-value form around the box centre
    (:mod:`qftopt.certify.jets`), part by part.

    Parameters
    ----------
    model : SpecModel
        Its data slots are evaluated per sample.
    data : array, shape (samples, 2·slots)
    scaling : Scaling
    lo, hi : arrays, shape (boxes, free tunables)
        Scaled boxes.

    Returns
    -------
    lower, upper : arrays, shape (boxes, samples)
    """
    n_box, n_s = len(lo), len(data)
    vlo, vhi = _value_box(scaling, lo, hi)
    d = len(scaling.names)
    rep = lambda a: np.repeat(a, n_s)  # noqa: E731  (box-major flattening)
    tile = lambda a: np.tile(a, n_box)  # noqa: E731
    fixed = {n: t.fixed for n, t in scaling.spec.tunables.items() if t.fixed is not None}

    def point(re, im):
        return Complex(Interval.point(tile(re)), Interval.point(tile(im)))

    def jet_point(re, im):
        return Jet(point(re, im))

    leaves = {n: Jet(Complex.point(v)) for n, v in fixed.items()}
    for j, name in enumerate(scaling.names):
        leaves[name] = real_leaf(rep(vlo[:, j]), rep(vhi[:, j]), j, d)
    jet = _tree_values(model, data, leaves, JETS, jet_point)
    mid = 0.5 * vlo + 0.5 * vhi
    centre = {n: Complex.point(v) for n, v in fixed.items()}
    for j, name in enumerate(scaling.names):
        m = rep(mid[:, j])
        centre[name] = Complex(Interval.point(m), Interval.point(np.zeros_like(m)))
    fc = _tree_values(model, data, centre, _COMPLEX, point)
    value = jet.v
    if jet.g is not None:
        spread = Complex(Interval.point(np.zeros(n_box * n_s)), Interval.point(np.zeros(n_box * n_s)))
        for j in range(d):
            dx = Interval(down(rep(vlo[:, j] - mid[:, j])), up(rep(vhi[:, j] - mid[:, j])))
            gj = Complex(Interval(jet.g.re.lo[j], jet.g.re.hi[j]), Interval(jet.g.im.lo[j], jet.g.im.hi[j]))
            spread = spread + gj.scale(dx)
        centred = fc + spread
        value = Complex(value.re.intersect(centred.re), value.im.intersect(centred.im))
    m2 = value.abs2()
    with np.errstate(divide="ignore", invalid="ignore"):
        f_lo = down(10.0 * np.log10(m2.lo)) - DB_SLACK
        f_hi = up(10.0 * np.log10(m2.hi)) + DB_SLACK
    f_lo = np.where(np.isnan(f_lo), -np.inf, f_lo)
    f_hi = np.where(np.isnan(f_hi), np.inf, f_hi)
    return f_lo.reshape(n_box, n_s), f_hi.reshape(n_box, n_s)


class _ComplexOps(ex.OperatorOps):
    """Expression backend on :class:`~qftopt.certify.intervals.Complex` values."""

    def const(self, value):
        return Complex.point(value)


_COMPLEX = _ComplexOps()

DB_SLACK = 1e-9
"""Widening of every dB bound (numpy's log10 is accurate to a few units in the last place;
this covers it at any magnitude a spec meets)."""


def violation_bounds(sets: list, scaling, lo: np.ndarray, hi: np.ndarray, rows: list | None = None) -> tuple:
    """Per box, a proven lower bound on the largest violation (dB) over the samples of ``sets``.

    Positive: every design of the box violates some sample by at least that much.

    Parameters
    ----------
    rows : list of int arrays or None
        Per set, the sample rows (or frequency columns) its kind's
        :meth:`~qftopt.kinds.base.Kind.violation_bound` takes; all when ``None``.

    Returns
    -------
    bound : array, shape (boxes,)
    witness : list of (set index, row) per box
        The sample that gives the bound.
    """
    proven = np.full(len(lo), -np.inf)
    witness = np.full((len(lo), 2), -1, dtype=int)
    for k, ss in enumerate(sets):
        v, where = kind_of(ss.model.item).violation_bound(
            ss.bound, lambda idx, ss=ss: enclose_db(ss.model, ss.data[idx], scaling, lo, hi),
            ss.n_members, len(ss.omega), None if rows is None else rows[k])
        if v is None:
            continue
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
    enclosures : int
        Sample enclosures evaluated (one sample's margin over one box): the work done.
    timed_out : bool
        The safety limit in seconds ended the search before its work budget (an answer that
        depends on the machine's speed).
    max_seconds : float or None
        That safety limit (s).
    """

    proven: bool
    least_violation_bound_db: float | None
    boxes: int
    open_boxes: int
    samples: int
    enclosures: int = 0
    timed_out: bool = False
    max_seconds: float | None = None


def prove_infeasible(sets: list, scaling, max_boxes: int = MAX_BOXES, max_enclosures: int | None = None,
                     max_seconds: float | None = None) -> Proof:
    """Branch and bound over the scaled tunable box: is every design violated on ``sets``?

    The budgets that decide are work: boxes and sample enclosures, checked between batches
    (a batch's size depends only on the samples), so the answer is the same on any machine.

    Parameters
    ----------
    sets : list of SampleSet
    scaling : Scaling
    max_boxes : int
        Boxes examined at most.
    max_enclosures : int or None
        Sample enclosures (one sample over one box) at most.
    max_seconds : float or None
        A safety limit: the search stops (unproven, :attr:`Proof.timed_out`) when it has run
        this long.
    """
    started = time.perf_counter()
    lo0, hi0 = scaling.bounds()
    width0 = np.where(hi0 > lo0, hi0 - lo0, 1.0)
    n_samples = int(sum(len(ss.data) for ss in sets))
    open_lo, open_hi = lo0[None, :].copy(), hi0[None, :].copy()
    seen, least, work, timed_out = 0, np.inf, 0, False
    work_limit = np.inf if max_enclosures is None else max_enclosures
    # The samples that discarded a box so far: tried first on every batch, the whole set only
    # on the boxes they leave (most boxes fall to a few samples).
    witnesses = [np.zeros(0, dtype=int) for _ in sets]
    while len(open_lo):
        if seen >= max_boxes or work >= work_limit:
            break
        if max_seconds is not None and time.perf_counter() - started >= max_seconds:
            timed_out = True
            break
        w_count = sum(len(w) for w in witnesses)
        batch = max(1, BATCH_ELEMENTS // max(w_count or n_samples, 1))
        take = min(batch, len(open_lo), max_boxes - seen)
        if np.isfinite(work_limit):  # no more boxes than the work left pays for at the most a box costs
            take = min(take, max(1, int((work_limit - work) // max(n_samples, 1))))
        lo, hi = open_lo[:take], open_hi[:take]
        open_lo, open_hi = open_lo[take:], open_hi[take:]
        seen += take
        v = np.full(take, -np.inf)
        if w_count:
            v, _ = violation_bounds(sets, scaling, lo, hi, witnesses)
            work += take * w_count
        rest = np.flatnonzero(v <= 0)
        chunk = max(1, BATCH_ELEMENTS // max(n_samples, 1))
        for start in range(0, len(rest), chunk):
            part = rest[start:start + chunk]
            vp, wp = violation_bounds(sets, scaling, lo[part], hi[part])
            work += len(part) * n_samples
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
    return Proof(proven, least if proven else None, seen, len(open_lo), n_samples, work, timed_out, max_seconds)
