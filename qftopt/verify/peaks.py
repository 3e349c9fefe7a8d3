"""Each member's own worst points of a spec's margin, located between grid points.

The dense grid's worst over members at each frequency misses a sharp peak of one member
between two grid points: a lightly damped mode 0.3 % wide falls between points 1.2 % apart at
200 points per decade. Here every checked member is judged on its own. A kind's margin compares
one or two member extremes (:attr:`qftopt.kinds.base.Kind.extremes`); its *slot* margin puts
one member's response ``20·log10|f_m|`` in one of those places and the envelope of the others
in the rest, so the spec's margin at a frequency is the smallest slot margin over members
and slots, and each of its local minima is a local minimum of some member's slot margin.

1. **On the dense grid**, each member's local minima of its margin are bracketed by their
   neighbours (:meth:`MemberPeaks.visit_grid`, called on each block of members as the dense
   grid is evaluated; for a one-response kind: a spread's grid minima are the envelope's, which
   the checker refines between grid points).
2. **Near each lightly damped zero or pole** ``r`` of a member's exact form (``|Re r|`` below
   :data:`LIGHT_SPACINGS` grid spacings at ``ω = Im r``: a damping below 0.093 at 200 points
   per decade) the member is sampled at offsets ``t·|Re r|`` about ``Im r``
   (:data:`WINDOW_OFFSETS`, spacing ``ζ·ω_n/4`` at the root), out to where the grid is as
   fine, and the local minima there are bracketed the same way (:meth:`MemberPeaks.add_windows`).
3. **Refinement.** The brackets whose sampled margin is within :data:`GRID_SLACK_DB` (grid) or
   :data:`REFINE_SLACK_DB` (root samples) of the spec's worst (at most :data:`MAX_REFINED`,
   worst first) are refined together by golden-section search on ``log10 ω``
   (:func:`golden_section`, numpy over the brackets). Which grid samples are kept does not
   depend on how the members came in blocks: they are judged against the final envelope.

A member's response at its own frequencies comes from its exact zero/pole/gain form
(:func:`row_magnitude_db`) or, for an expression without one, from the direct evaluation; the
other slots of a spread take the dense envelope interpolated in ``log ω`` (the checker
re-evaluates the spec's worst points over all members exactly).
"""

from __future__ import annotations

import numpy as np

from qftopt.expressions.zpk import Zpk

LIGHT_SPACINGS = 8.0
"""A complex root ``r`` gets its own samples when ``|Re r|`` is below this many grid spacings
at ``ω = Im r`` (the grid spacing there is ``Im r·(10^(1/ppd) − 1)``)."""

WINDOW_GRID_SPACINGS = 4.0
"""A root's samples reach out to this many grid spacings from ``Im r`` (and at least ``|Re r|``);
beyond, the dense grid is finer than they would be."""

WINDOW_OFFSETS = np.unique(np.concatenate([
    np.arange(0.0, 1.0, 0.25), 1.25 ** np.arange(0, 61)]))
"""Offsets ``t`` (units of ``|Re r|``) of a root's samples on each side of ``Im r``: spacing
``|Re r|/4`` within one half-width, then growing by 1.25 (up to 1.25^60 ≈ 6.5e5 half-widths; a
window takes those within its reach)."""

REFINE_SLACK_DB = 0.25
"""Local minima of the root samples within this much of the spec's worst sampled margin (dB)
are refined: more than such a bracket can hide (10·log10(1 + 1/64) ≈ 0.07 dB at the quarter
half-width spacing next to a root)."""

GRID_SLACK_DB = 0.05
"""A grid sample is kept only within this much (dB) of its slot's envelope at its frequency
(and of the worst margin so far, for a one-response kind): between two grid points a member
whose roots are not light rises at most about 1.09/LIGHT_SPACINGS² ≈ 0.017 dB above the higher
of them (the curvature ``8.69/ζ²`` dB per (ln ω)² of a pair with damping ζ, over spacings
``h ≤ ζ/LIGHT_SPACINGS``, times ``h²/8``)."""

MAX_REFINED = 128
"""At most this many brackets per spec are refined in one call, the lowest sampled first."""

MINIMA_PER_ROW = 8
"""At most this many local minima per member, slot and block are kept (the lowest): a response
flat to rounding error would otherwise make every sample a local minimum."""

GOLDEN_STEPS = 24
"""Golden-section steps per bracket: the bracket shrinks by 0.618^24 ≈ 1e-5 (a grid bracket of
0.01 decade to 1e-7 decade, where a minimum of curvature 10^4 dB per decade² is 1e-10 dB off)."""

_INVPHI = (np.sqrt(5.0) - 1.0) / 2.0


def row_magnitude_db(tf: Zpk, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``20·log10|f_r(jω_r)|``: member ``rows[i]`` of ``tf`` at its own frequency ``omega[i]``.

    Parameters
    ----------
    tf : Zpk
        Exact forms of all members (the delay factor has modulus 1 and is left out).
    rows : array of int, shape (p,)
        The member of each point.
    omega : array, shape (p,)
        Frequencies, rad/s.

    Returns
    -------
    numpy.ndarray, shape (p,)
    """
    rows = np.asarray(rows, dtype=np.int64)
    omega = np.asarray(omega, dtype=float)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 20.0 * np.log10(np.abs(tf.k[rows]))
        for roots, sign in ((tf.zeros, 10.0), (tf.poles, -10.0)):
            if roots.shape[1]:
                r = roots[rows]
                d = omega - r.imag
                sq = r.real * r.real + d * d  # |jω − r|², nan for an absent root
                out += sign * np.sum(np.log10(sq), axis=1, where=~np.isnan(r))
    return out


def light_windows(tf: Zpk, lo: float, hi: float, points_per_decade: int) -> tuple:
    """Samples about the lightly damped roots of every member, inside ``[lo, hi]`` rad/s.

    Parameters
    ----------
    tf : Zpk
        Exact forms of the members.
    lo, hi : float
        The spec's frequency range, rad/s.
    points_per_decade : int
        Density of the dense grid beside them.

    Returns
    -------
    members : array of int, shape (w,)
        The member of each window (one per light root with ``Im r > 0``).
    omega : array, shape (w, q)
        Its sample frequencies, ascending (rad/s); ``nan`` where a window has no sample.
    """
    spacing = 10.0 ** (1.0 / points_per_decade) - 1.0
    roots = np.concatenate([tf.zeros, tf.poles], axis=1)
    with np.errstate(invalid="ignore"):
        im = np.where(np.isnan(roots), 0.0, roots.imag)
        width = np.abs(np.where(np.isnan(roots), np.inf, roots.real))
        light = (im > 0) & (width < LIGHT_SPACINGS * spacing * im) & (im >= 0.5 * lo) & (im <= 2.0 * hi)
    members, col = np.nonzero(light)
    if not len(members):
        return members, np.zeros((0, 0))
    centre = im[members, col]
    half = np.maximum(width[members, col], 1e-7 * centre)  # a root on the axis: a narrow window
    reach = np.maximum(WINDOW_GRID_SPACINGS * spacing * centre, half)
    t = WINDOW_OFFSETS[:int(np.searchsorted(WINDOW_OFFSETS, (reach / half).max(), side="right")) + 1]
    t = np.concatenate([-t[:0:-1], t])
    offset = half[:, None] * t[None, :]
    omega = centre[:, None] + offset
    # out to the first sample at or past the reach on each side, inside the range
    keep = (np.abs(offset) <= reach[:, None] * 1.25) & (omega >= lo) & (omega <= hi)
    return members, np.where(keep, omega, np.nan)


def interior_minima(g: np.ndarray) -> np.ndarray:
    """Boolean mask of each row's local minima of ``g`` with a finite neighbour on each side
    (at most :data:`MINIMA_PER_ROW` per row, the lowest): a window's ends are not minima, the
    grid covers beyond them.

    Parameters
    ----------
    g : array, shape (rows, m)
    """
    mins = np.zeros(g.shape, dtype=bool)
    if g.shape[1] > 2:
        finite = np.isfinite(g)
        mid = g[:, 1:-1]
        mins[:, 1:-1] = (mid <= g[:, :-2]) & (mid <= g[:, 2:]) & finite[:, :-2] & finite[:, 2:] & finite[:, 1:-1]
    counts = mins.sum(axis=1)
    crowded = np.flatnonzero(counts > MINIMA_PER_ROW)
    if len(crowded):
        sub = np.where(mins[crowded], g[crowded], np.inf)
        keep = np.argpartition(sub, MINIMA_PER_ROW - 1, axis=1)[:, :MINIMA_PER_ROW]
        mins[crowded] = False
        mins[crowded[:, None], keep] = True
    return mins


def _lowest_per_row(rows: np.ndarray, g: np.ndarray, count: int) -> np.ndarray:
    """Indices of the ``count`` lowest ``g`` of each row (ties: first)."""
    order = np.lexsort((g, rows))
    r = rows[order]
    start = np.r_[True, r[1:] != r[:-1]]
    position = np.arange(len(r))
    rank = position - np.maximum.accumulate(np.where(start, position, 0))
    return np.sort(order[rank < count])


def golden_section(fun, a: np.ndarray, b: np.ndarray, steps: int = GOLDEN_STEPS) -> tuple:
    """Local minima of ``fun`` in the brackets ``[a_i, b_i]``, all brackets at once.

    Parameters
    ----------
    fun : callable
        ``fun(x)``: the value in each bracket at its point ``x[i]``.
    a, b : array, shape (n,)
        Bracket ends.
    steps : int
        Golden-section steps.

    Returns
    -------
    x, fx : arrays of shape (n,)
        The best point met in each bracket and its value.
    """
    a, b = np.array(a, dtype=float), np.array(b, dtype=float)
    c = b - _INVPHI * (b - a)
    d = a + _INVPHI * (b - a)
    fc, fd = fun(c), fun(d)
    best_x, best_f = np.where(fc <= fd, c, d), np.minimum(fc, fd)
    for _ in range(steps):
        left = ~(fc > fd)  # the minimum is in [a, d] (a nan goes left)
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _INVPHI * (b - a), a + _INVPHI * (b - a))
        fnew = fun(new)
        c, fc, d, fd = (np.where(left, new, d), np.where(left, fnew, fd),
                        np.where(left, c, new), np.where(left, fc, fnew))
        better = fnew < best_f
        best_x, best_f = np.where(better, new, best_x), np.where(better, fnew, best_f)
    return best_x, best_f


class MemberPeaks:
    """Per-member local minima of one spec's slot margins: sampled, then refined.

    Parameters
    ----------
    kind : qftopt.kinds.base.Kind
        The spec's kind (its :meth:`~qftopt.kinds.base.Kind.margin` and extremes).
    grid : array
        The spec's dense grid, rad/s.
    allowed_grid : array
        The allowed level (dB) on ``grid``.
    points_per_decade : int
        Density of the dense grid.
    columns : array of int, optional
        Where ``grid`` lies in the blocks :meth:`visit_grid` sees (the union of the grids of the
        specs on the same expression); the identity by default.
    """

    def __init__(self, kind, grid: np.ndarray, allowed_grid: np.ndarray, points_per_decade: int,
                 columns: np.ndarray | None = None):
        self.kind = kind
        self.grid = np.asarray(grid, dtype=float)
        self.allowed_grid = np.asarray(allowed_grid, dtype=float)
        self.points_per_decade = points_per_decade
        self.columns = np.arange(len(self.grid)) if columns is None else np.asarray(columns, dtype=np.int64)
        contiguous = len(self.columns) and self.columns[-1] - self.columns[0] + 1 == len(self.columns)
        self._span = slice(int(self.columns[0]), int(self.columns[-1]) + 1) if contiguous else self.columns
        self.lo, self.hi = float(self.grid[0]), float(self.grid[-1])
        self._pending: list = []  # member, slot, omega, bracket lo, hi, response dB, 0 grid / 1 root samples
        self.refined = np.zeros((0, 6))  # member, slot, omega, margin dB, bracket lo, hi
        # per slot, the envelope of the members seen so far (for a one-response kind also the
        # worst margin so far): a sample far from both cannot bind
        self._envelope = [np.full(len(self.grid), -np.inf if e == "max" else np.inf) for e in kind.extremes]
        self._best = np.inf

    def _slot(self, slot: int, allowed, response, envelope=None, omega=None):
        """The slot margin: ``response`` in place ``slot``, the envelope (or 0) elsewhere."""
        parts = []
        for j, extreme in enumerate(self.kind.extremes):
            if j == slot:
                parts.append(response)
            else:
                parts.append(0.0 if envelope is None else envelope(extreme, omega))
        return self.kind.margin(allowed, parts)

    def visit_grid(self, members: np.ndarray, f: np.ndarray, f_max: np.ndarray, f_min: np.ndarray) -> None:
        """Record the grid's local minima of each member's slot margins that can bind.

        A sample binds only within :data:`GRID_SLACK_DB` of the envelope of its slot at its
        frequency (and, for a one-response kind, of the worst margin so far): the columns where
        the block reaches that far are found from its extremes, and only those are read.

        Parameters
        ----------
        members : array of int, shape (rows,)
            The members (global indices) of the rows of ``f``.
        f : array, shape (rows, union columns)
            Their ``20·log10|f|`` (may be a reused buffer: read here only).
        f_max, f_min : array, shape (union columns,)
            The block's largest and smallest value at each column.
        """
        if len(self.kind.extremes) != 1:
            return
        last = len(self.grid) - 1
        single = True
        for slot, extreme in enumerate(self.kind.extremes):
            block_ext = (f_max if extreme == "max" else f_min)[self._span]
            env = self._envelope[slot]
            if extreme == "max":
                np.maximum(env, block_ext, out=env)
                level = env - GRID_SLACK_DB
                near = block_ext >= level
            else:
                np.minimum(env, block_ext, out=env)
                level = env + GRID_SLACK_DB
                near = block_ext <= level
            if single:
                with np.errstate(invalid="ignore"):
                    m = self._slot(slot, self.allowed_grid, block_ext)
                self._best = min(self._best, float(np.min(m)))
                near &= m <= self._best + GRID_SLACK_DB
            cols = np.flatnonzero(near)
            if not len(cols):
                continue
            sub = f[:, self.columns[cols]]
            hit = sub >= level[cols] if extreme == "max" else sub <= level[cols]
            if single:
                with np.errstate(invalid="ignore"):
                    hit &= self._slot(slot, self.allowed_grid[cols], sub) <= self._best + GRID_SLACK_DB
            r, c = np.nonzero(hit)
            if not len(r):
                continue
            i = cols[c]
            left, right = np.maximum(i - 1, 0), np.minimum(i + 1, last)
            g = self._slot(slot, self.allowed_grid[i], sub[r, c])
            gl = self._slot(slot, self.allowed_grid[left], f[r, self.columns[left]])
            gr = self._slot(slot, self.allowed_grid[right], f[r, self.columns[right]])
            ok = (g <= gl) & (g <= gr)
            r, i, left, right, g = r[ok], i[ok], left[ok], right[ok], g[ok]
            if len(r) > MINIMA_PER_ROW and np.bincount(r).max() > MINIMA_PER_ROW:
                keep = _lowest_per_row(r, g, MINIMA_PER_ROW)  # a response flat to rounding error
                r, i, left, right = r[keep], i[keep], left[keep], right[keep]
            if len(r):
                self._pending.append(np.stack([
                    members[r].astype(float), np.full(len(r), float(slot)), self.grid[i],
                    self.grid[left], self.grid[right], f[r, self.columns[i]], np.zeros(len(r))], axis=1))

    def add_windows(self, tf: Zpk, offset: int, responses, allowed) -> None:
        """Sample each member of ``tf`` about its lightly damped roots; record the local minima.

        Parameters
        ----------
        tf : Zpk
            Exact forms of a batch of members.
        offset : int
            Global index of its first member.
        responses : callable
            ``responses(members, omega)``: ``20·log10|f|`` of global members at their own
            frequencies (1-D arrays of the same length).
        allowed : callable
            ``allowed(omega)``: the allowed level (dB) at frequencies ``omega``.
        """
        rows, omega = light_windows(tf, self.lo, self.hi, self.points_per_decade)
        if not len(rows):
            return
        valid = ~np.isnan(omega)
        r, j = np.nonzero(valid)
        f = np.full(omega.shape, np.nan)
        f[r, j] = responses(offset + rows[r], omega[r, j])
        a = np.full(omega.shape, np.nan)
        a[r, j] = allowed(omega[r, j])
        for slot in range(len(self.kind.extremes)):
            g = np.where(valid, self._slot(slot, a, f), np.inf)
            rr, jj = np.nonzero(interior_minima(g))
            if len(rr):
                self._pending.append(np.stack([
                    (offset + rows[rr]).astype(float), np.full(len(rr), float(slot)), omega[rr, jj],
                    omega[rr, jj - 1], omega[rr, jj + 1], f[rr, jj], np.ones(len(rr))], axis=1))

    def refine(self, responses, allowed, envelope) -> None:
        """Refine the pending sampled minima near the spec's worst; keep them in :attr:`refined`.

        Parameters
        ----------
        responses, allowed : callable
            As in :meth:`add_windows`.
        envelope : callable
            ``envelope(extreme, omega)``: the dense envelope (``"max"`` or ``"min"`` of
            ``20·log10|f|`` over members) at ``omega``, for the other slots of a spread.
        """
        if not self._pending:
            return
        cand = np.concatenate(self._pending)
        self._pending = []
        slot = cand[:, 1].astype(int)
        omega = cand[:, 2]
        # The grid's samples were kept against the envelope of the members seen so far; against
        # the final one the same samples remain however the members came in blocks.
        grid = cand[:, 6] == 0
        near_envelope = np.ones(len(cand), dtype=bool)
        for s, extreme in enumerate(self.kind.extremes):
            on = grid & (slot == s)
            if on.any():
                env = envelope(extreme, omega[on])
                near_envelope[on] = (cand[on, 5] >= env - GRID_SLACK_DB) if extreme == "max" else \
                    (cand[on, 5] <= env + GRID_SLACK_DB)
        cand, slot, omega = cand[near_envelope], slot[near_envelope], omega[near_envelope]
        if not len(cand):
            return
        al = allowed(omega)
        value = np.empty(len(cand))
        for s in np.unique(slot):
            on = slot == s
            value[on] = self._slot(int(s), al[on], cand[on, 5], envelope, omega[on])
        best = min(float(np.min(value)), float(np.min(self.refined[:, 3])) if len(self.refined) else np.inf)
        # a grid sample as the grid visit kept it (within GRID_SLACK_DB), root samples wider
        slack = np.where(cand[:, 6] == 0, GRID_SLACK_DB if len(self.kind.extremes) == 1 else np.inf, REFINE_SLACK_DB)
        near = np.flatnonzero(value <= best + slack)
        near = near[np.lexsort((omega[near], cand[near, 0], value[near]))][:MAX_REFINED]  # ties: member, ω
        cand, value, slot = cand[near], value[near], slot[near]
        members = cand[:, 0].astype(np.int64)
        lo, hi = np.log10(cand[:, 3]), np.log10(cand[:, 4])

        def fun(x):
            w = 10.0 ** x
            f = responses(members, w)
            out = np.empty(len(w))
            al = allowed(w)
            for s in np.unique(slot):
                on = slot == s
                out[on] = self._slot(int(s), al[on], f[on], envelope, w[on])
            return np.where(np.isnan(out), np.inf, out)

        x, fx = golden_section(fun, lo, hi)
        better = fx < value
        w = np.where(better, 10.0 ** x, cand[:, 2])
        m = np.where(better, fx, value)
        new = np.stack([cand[:, 0], slot.astype(float), w, m, cand[:, 3], cand[:, 4]], axis=1)
        self.refined = np.concatenate([self.refined, new])

    def worst(self, count: int, separation: float) -> np.ndarray:
        """The ``count`` worst refined points at least ``separation`` decades apart, worst first.

        Returns
        -------
        numpy.ndarray, shape (≤ count, 6)
            Rows of member, slot, ω (rad/s), margin (dB), bracket lo, bracket hi (rad/s).
        """
        order = np.argsort(self.refined[:, 3], kind="stable")
        chosen: list = []
        for i in order:
            lw = np.log10(self.refined[i, 2])
            if all(abs(lw - np.log10(self.refined[j, 2])) > separation for j in chosen):
                chosen.append(i)
            if len(chosen) == count:
                break
        return self.refined[chosen]
