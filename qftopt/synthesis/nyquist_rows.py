"""Closed-loop stability rows without a rational model: the Nyquist count kept frequency-wise.

A loop with a measured block has no polynomial to put Liénard–Chipart rows on, and a delayed
loop only a Padé one. What the checker judges is the Nyquist count of ``1 + L`` along ``jω``
(:func:`qftopt.verify.stability.nyquist_loop`). Around a design ``x_ref`` whose count is the
required one for a member, the count stays the same for every design ``x`` with

    Re{(1 + L(jω, x)) · conj(1 + L(jω, x_ref))} > 0        for every ω,

because ``(1 + L)/(1 + L_ref)`` then stays in the open right half plane and adds no
encirclement of the origin (the open-loop right-half-plane poles are the plant's, the same
for both). This is the linearized stability condition of the data-driven frequency-domain
designs of A. Karimi and C. Kammer, "A data-driven approach to robust control of multivariable
systems by convex optimization", Automatica 85 (2017) 227–233, and A. Karimi, A. Nicoletti,
Y. Zhu, "Robust H∞ controller design using frequency-domain data via convex optimization",
Int. J. Robust Nonlinear Control 28 (2018) 3766–3783, where the reference is the previous
iterate; here it is the last design the count accepted, renewed at each re-solve.

On measured data the checker reads the phase change between measured frequencies only, so the
condition must hold in that discrete sense. Two more rows per member make it so:

* every step of ``1 + L`` between neighbouring measured frequencies below π/2,
  ``Re{(1 + L_k) conj(1 + L_{k+1})} > 0`` (the checker's own resolution condition; with it
  and the ratio rows no step of ``1 + L`` wraps differently from the reference's);
* ``|L| < 1/2`` at the highest measured frequency (the data decide the tail), when the
  reference meets it (else the data cannot decide at any design near it, and the answer says
  so instead of being forced to a different problem).

A delayed rational loop has no measured grid; the rows sit on a dense grid (logarithmic plus
linear steps of a fraction of ``π/τ``) and a member the checker still finds with another count
adds the frequencies where the condition fails between grid points.

Rows enter :class:`~qftopt.synthesis.active_nlp.ActiveNLP` as a pattern like the
Liénard–Chipart ones (normalized to 1 at the reference, asked ``≥ ROW_FLOOR``), each kind of a
member's rows as one smooth minimum over its frequencies (:func:`_soft_min`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from qftopt.expressions import expr as ex
from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.spec.members import Family
from qftopt.synthesis.nlp import SpecModel
from qftopt.verify.stability import NYQUIST_TAIL, StabilityResult, _wrapped_steps, nyquist_loop

LOG_PPD = 20
"""Points per decade of a delayed loop's row grid."""

DELAY_STEP = np.pi / 8
"""A delayed loop's row grid also steps linearly by ``DELAY_STEP/τ`` (the delay turns by at most
this much between grid points) up to ten times the frequency where ``|L|`` falls below 1/2 at
the first design the rows are built for."""

SOFT_MIN_GAP = 0.05
"""The rows of a member over its frequencies enter as one smooth minimum, at most this much
below the true minimum (normalized rows are 1 at the reference): one row per member and kind
instead of one per frequency (on fopdt's 729 measured plants, 254 rows per member made the
NLPs of 24 members 6000 rows and the solve 51 s)."""

LINEAR_POINTS = 400
"""At most this many linearly spaced points in a delayed loop's row grid (the step grows beyond
``DELAY_STEP/τ`` when the loop stays large up to high frequencies)."""

REFINE = 20
"""A grid interval searched for a failure of the condition between grid points is split into this many."""

COUNTS_KEPT = 4096
"""Counts memoized per (family, design)."""

REFERENCES_KEPT = 6
"""Designs with the required count kept as references for members a later design loses."""


def has_delay(spec, node) -> bool:
    """Whether an expression reaches ``exp(...)`` through its blocks."""
    stack, seen = [node], set()
    while stack:
        nd = stack.pop()
        if isinstance(nd, ex.Exp):
            return True
        if isinstance(nd, ex.Name):
            if nd.id in spec.blocks and nd.id not in seen:
                seen.add(nd.id)
                stack.append(spec.blocks[nd.id])
        elif isinstance(nd, ex.Bin):
            stack += [nd.left, nd.right]
        elif isinstance(nd, ex.Neg):
            stack.append(nd.operand)
        elif isinstance(nd, ex.Pow):
            stack.append(nd.base)
    return False


def applies(spec) -> bool:
    """Whether the spec's stability is decided by the Nyquist count on ``loop.L`` (a measured
    block or a delay in it) and its loop depends on a tunable."""
    if "L" not in spec.loop:
        return False
    node = spec.loop["L"]
    return bool(spec.measured_in(node)) or has_delay(spec, node)


class LoopModel(SpecModel):
    """``L`` of the spec's loop as a CasADi function of the scaled tunables and its data slots.

    Attributes
    ----------
    item : None
        The loop is no spec item: it has no kind and no bound.
    pair : casadi.Function
        ``pair(x, d) → [Re L, Im L]`` at one sample, ``d`` the slots' [re, im].
    """

    def __init__(self, spec, scaling):
        node = spec.loop["L"]
        self.spec, self.scaling = spec, scaling
        self.item = None
        self.slots, self._slot_index, self._depends = [], {}, {}
        self.x = ca.SX.sym("x", len(scaling.names))
        self._tunables = scaling.symbols(self.x)
        self._collect(node, set())
        self._d = ca.SX.sym("d", 2 * len(self.slots))
        self._memo = {}
        re, im = self._build(node) if self.depends(node) else self._slot(node)
        self.pair = ca.Function("loop_pair", [self.x, self._d], [ca.vertcat(re, im)])

    def where(self) -> str:
        """The key path of the loop, for messages."""
        return "loop.L"

    def response(self, family: Family, design: dict, omega: np.ndarray) -> np.ndarray:
        """``L`` of every member at ``omega`` (the numpy evaluator)."""
        return frequency_response(self.spec, family, design, {"L": self.spec.loop["L"]}, omega)["L"]


def _soft_min(r):
    """A smooth lower bound of ``min(r)``, within :data:`SOFT_MIN_GAP` of it:
    ``m − log Σ exp(−β (r − m))/β`` with ``m = min(r)`` (the shift cancels in the value and the
    derivatives) and ``β = log(len(r))/SOFT_MIN_GAP``."""
    n = r.shape[0]
    if n <= 1:
        return r
    beta = max(np.log(n), 1.0) / SOFT_MIN_GAP
    m = ca.mmin(r)
    return m - ca.log(ca.sum1(ca.exp(-beta * (r - m)))) / beta


@dataclass
class NyquistPattern:
    """The Nyquist rows of a family's members, shaped like a Liénard–Chipart pattern.

    ``fn(x, d)`` gives one member's rows (ratio rows, step rows, the tail row), ``d`` =
    [slots at every grid frequency, the reference weights, the step scales, the tail scale and
    its switch].
    """

    factor: str
    low: int
    high: int
    members: np.ndarray
    fn: ca.Function
    jac: ca.Function
    hess: ca.Function
    n_rows: int
    data: np.ndarray = field(default=None)
    physical: np.ndarray = field(default=None)


class NyquistModel:
    """The loop, its row grid and the references with the required count, for one solve.

    Parameters
    ----------
    spec : Spec
    scaling : Scaling
    """

    def __init__(self, spec, scaling):
        self.spec, self.scaling = spec, scaling
        self.loop = LoopModel(spec, scaling)
        self.measured = bool(spec.measured_in(spec.loop["L"]))
        self.references: list = []   # scaled designs with the required count on some members
        self._functions: dict = {}
        self._counts: dict = {}
        self._slot_data: dict = {}
        self.extra = None  # frequencies added where a delayed loop's rows failed between grid points
        self.grid = spec.measured_omega() if self.measured else None

    # --- the count -------------------------------------------------------------------------

    def counts_ok(self, family: Family, x: np.ndarray, grid: np.ndarray | None = None) -> np.ndarray:
        """Per member: the Nyquist count of ``1 + L`` at ``x`` is the required one (no closed-loop
        right-half-plane zero), judged as the checker judges it. On measured data a loop still
        at ``|L| ≥ 1/2`` at the highest measured frequency counts by its data (the answer is
        then undecided, which the checker reports)."""
        key = (id(family), len(family), np.asarray(x, dtype=float).tobytes())
        hit = self._counts.get(key)
        if hit is not None and hit[0] is family:
            return hit[1]
        design = self.scaling.to_design(x)
        if not self.measured:
            ok = self._delayed_count(family, x, grid)
        else:
            ok, _ = self._measured_count(family, design)
        if len(self._counts) > COUNTS_KEPT:
            self._counts.clear()
        self._counts[key] = (family, ok)
        return ok

    def _delayed_count(self, family: Family, x: np.ndarray, grid: np.ndarray | None = None) -> np.ndarray:
        """The count of a delayed loop on its row grid at ``x``; members whose phase steps by π/4
        or more between grid points, or whose ``|L|`` has not fallen below 1/2 at the grid's end,
        are counted by the checker's own sweep (:func:`~qftopt.verify.stability.nyquist_loop`)."""
        design = self.scaling.to_design(x)
        omega = self.row_grid(family, x) if grid is None else grid
        ok, coarse = self._grid_count(family, design, omega, measured=False)
        if coarse.any():
            sub = family.take(np.flatnonzero(coarse))
            result = StabilityResult(stable=True, functions=["L"], members_checked=len(sub))
            ok[coarse] = ~nyquist_loop(self.spec, sub, design, lambda i: {}, result, ["L"])
        return ok

    def _measured_count(self, family: Family, design: dict) -> tuple[np.ndarray, np.ndarray]:
        ok, undecided = self._grid_count(family, design, self.grid, measured=True)
        return ok, ~undecided

    def _grid_count(self, family: Family, design: dict, omega: np.ndarray, measured: bool):
        """The count read between grid frequencies; the members the grid cannot decide (measured:
        the loop not rolled off at the top; delayed: that, or a phase step of π/4 or more)."""
        node = self.spec.loop["L"]
        tf = transfer_functions(self.spec, family, design, {"L": node}, measured_as_one=measured)["L"]
        f = 1.0 + self.loop.response(family, design, omega)
        zeros, poles = tf.zeros, tf.poles
        k = np.maximum((poles == 0).sum(axis=1) - (zeros == 0).sum(axis=1), 0)
        p_rhp = (np.nan_to_num(poles.real, nan=-1.0) > 0).sum(axis=1) + sum(
            self.spec.measured[m].rhp_poles for m in self.spec.measured_in(node))
        steps = _wrapped_steps(np.angle(f))
        if not measured:
            count = np.round((2 * (steps.sum(axis=1) + np.angle(1.0 / f[:, -1])) / np.pi - k) / 2)
            coarse = (np.abs(steps).max(axis=1) >= np.pi / 4) | ~(np.abs(f[:, -1] - 1.0) < NYQUIST_TAIL)
            return (p_rhp - count == 0) & (np.abs(f).min(axis=1) > 1e-12), coarse
        sparse = np.abs(steps).max(axis=1) >= np.pi / 2
        value = (2 * (steps.sum(axis=1) + np.angle(1.0 / f[:, -1])) / np.pi - k) / 2
        with np.errstate(invalid="ignore"):
            count = np.round(np.nan_to_num(value, nan=1e9)).astype(int)
        ok = (p_rhp - count == 0) & ~sparse & np.isfinite(value) & (np.abs(f).min(axis=1) > 1e-12)
        return ok, ~(np.abs(f[:, -1] - 1.0) < NYQUIST_TAIL)

    # --- the rows --------------------------------------------------------------------------

    def _delay_grid(self, family: Family, x_ref: np.ndarray) -> np.ndarray:
        """A row grid for a delayed loop at the reference design (rad/s)."""
        lows = [item.omega.min for item in self.spec.specs]
        highs = [item.omega.max for item in self.spec.specs]
        lo, hi = 1e-2 * min(lows), 1e3 * max(highs)
        design = self.scaling.to_design(x_ref)
        probe = np.logspace(np.log10(lo), np.log10(hi), int(np.log10(hi / lo) * LOG_PPD) + 1)
        big = np.abs(self.loop.response(family, design, probe)) >= NYQUIST_TAIL
        top = probe[np.flatnonzero(big.any(axis=0))[-1]] if big.any() else probe[0]
        tf = transfer_functions(self.spec, family, design, {"L": self.spec.loop["L"]})["L"]
        tau = float(np.max(tf.delay)) if len(family) else 0.0
        omega = probe
        if tau > 0:
            upper = min(10 * top, hi)
            step = max(DELAY_STEP / tau, upper / LINEAR_POINTS)
            omega = np.union1d(omega, np.arange(step, upper, step))
        return omega

    def row_grid(self, family: Family, x: np.ndarray) -> np.ndarray:
        """The frequencies of the rows (rad/s): the measured ones, or for a delayed loop the grid at
        the first design asked (kept, so that the rows' functions are built once) with the
        frequencies added by :meth:`add_failures`."""
        if self.grid is None:
            grid = self._delay_grid(family, x)
            if not self.counts_ok(family, x, grid).any():
                return grid  # not kept: the grid of a design that stabilizes no member
            self.grid = grid
        return self.grid if self.extra is None else np.union1d(self.grid, self.extra)

    def _slots(self, family: Family, omega: np.ndarray) -> np.ndarray:
        """The slots' data of every member at ``omega`` (members × (frequencies·2·slots)), memoized."""
        key = (id(family), len(family), omega.tobytes())
        hit = self._slot_data.get(key)
        if hit is None or hit[0] is not family:
            if len(self._slot_data) >= 4:
                self._slot_data.pop(next(iter(self._slot_data)))
            n = len(family)
            data = self.loop.data(family, omega).reshape(n, -1) if self.loop.slots else np.zeros((n, 0))
            hit = self._slot_data[key] = (family, data)
        return hit[1]

    def _function(self, n_freq: int, with_steps: bool) -> tuple:
        key = (n_freq, with_steps)
        hit = self._functions.get(key)
        if hit is not None:
            return hit
        n_slot = 2 * len(self.loop.slots)
        n_step = n_freq - 1 if with_steps else 0
        d = ca.SX.sym("d", n_slot * n_freq + 2 * n_freq + n_step + 2)
        x = self.loop.x
        slots = ca.reshape(d[:n_slot * n_freq], n_slot, n_freq) if n_slot else ca.SX(0, n_freq)
        pairs = self.loop.pair.map(n_freq)(x, slots)
        re, im = 1.0 + pairs[0, :].T, pairs[1, :].T
        at = n_slot * n_freq
        w_re, w_im = d[at:at + n_freq], d[at + n_freq:at + 2 * n_freq]
        rows = [_soft_min(re * w_re + im * w_im)]
        at += 2 * n_freq
        if with_steps:
            step_scale = d[at:at + n_step]
            rows.append(_soft_min((re[:-1] * re[1:] + im[:-1] * im[1:]) / step_scale))
            at += n_step
        tail_scale, tail_on = d[at], d[at + 1]
        l_re, l_im = re[-1] - 1.0, im[-1]
        rows.append(tail_on * (NYQUIST_TAIL ** 2 - l_re * l_re - l_im * l_im) / tail_scale + (1 - tail_on))
        out = ca.vertcat(*rows)
        n_rows = out.shape[0]
        fn = ca.Function(f"ny_{n_freq}", [x, d], [out])
        jac = ca.Function(f"ny_jac_{n_freq}", [x, d], [out, ca.jacobian(out, x)])
        wv = ca.SX.sym("w", n_rows)
        hess = ca.Function(f"ny_hess_{n_freq}", [x, d, wv], [ca.hessian(ca.dot(wv, out), x)[0]])
        hit = self._functions[key] = (fn, jac, hess, n_rows)
        return hit

    def pattern(self, family: Family, refs: np.ndarray, omega: np.ndarray) -> NyquistPattern:
        """The rows of every member of ``family`` around its own reference design ``refs[i]``."""
        n, n_freq = len(family), len(omega)
        fn, jac, hess, n_rows = self._function(n_freq, self.measured)
        slot_data = self._slots(family, omega)
        f_ref = np.empty((n, n_freq), dtype=complex)
        for key in np.unique(refs, axis=0):
            which = np.flatnonzero(np.all(refs == key, axis=1))
            f_ref[which] = 1.0 + self.loop.response(family.take(which), self.scaling.to_design(key), omega)
        w = f_ref / np.abs(f_ref) ** 2
        cols = [slot_data, w.real, w.imag]
        if self.measured:
            step = (f_ref[:, :-1] * np.conj(f_ref[:, 1:])).real
            cols.append(np.where(step > 0, step, np.abs(f_ref[:, :-1] * f_ref[:, 1:])))
        tail = NYQUIST_TAIL ** 2 - np.abs(f_ref[:, -1] - 1.0) ** 2
        cols += [np.where(tail > 0, tail, 1.0)[:, None], (tail > 0).astype(float)[:, None]]
        data = np.column_stack(cols)
        return NyquistPattern("nyquist", 0, n_freq, np.arange(n), fn, jac, hess, n_rows, data,
                              np.ones((n, n_rows)))

    def remember(self, x: np.ndarray) -> None:
        """Keep ``x`` as a reference (most recent first)."""
        x = np.asarray(x, dtype=float)
        self.references = [x] + [r for r in self.references if not np.array_equal(r, x)][:REFERENCES_KEPT - 1]

    def set_at(self, family: Family, x: np.ndarray) -> "NyquistSet":
        """The rows of ``family`` linearized at ``x`` where ``x`` has the required count, else at
        the most recent reference that has it for that member (a member no reference
        stabilizes keeps ``x``: its rows hold, and the stabilizing start deals with it)."""
        x = np.asarray(x, dtype=float)
        ok = self.counts_ok(family, x)
        refs = np.tile(x, (len(family), 1))
        if ok.any():
            self.remember(x)
        todo = np.flatnonzero(~ok)
        for r in self.references:
            if not len(todo):
                break
            if np.array_equal(r, x):
                continue
            good = self.counts_ok(family.take(todo), r)
            refs[todo[good]] = r
            todo = todo[~good]
        omega = self.row_grid(family, x)
        return NyquistSet(self, family, x, ok, self.pattern(family, refs, omega), omega, refs)

    def add_failures(self, family: Family, x: np.ndarray, refs: np.ndarray, omega: np.ndarray) -> int:
        """Frequencies where the condition fails between grid points, for a delayed loop's members
        whose count differs at ``x`` though every grid row holds; added to the grid. Returns how
        many were added."""
        design = self.scaling.to_design(x)
        fine = np.unique(np.concatenate([np.linspace(a, b, REFINE + 1) for a, b in zip(omega[:-1], omega[1:])]))
        added = []
        for key in np.unique(refs, axis=0):
            which = np.flatnonzero(np.all(refs == key, axis=1))
            sub = family.take(which)
            f = 1.0 + self.loop.response(sub, design, fine)
            f_ref = 1.0 + self.loop.response(sub, self.scaling.to_design(key), fine)
            ratio = (f * np.conj(f_ref)).real / np.abs(f_ref) ** 2
            worst = np.argmin(ratio, axis=1)
            added += [fine[j] for i, j in enumerate(worst) if ratio[i, j] < 0]
        if not added:
            return 0
        self.extra = np.union1d(np.zeros(0) if self.extra is None else self.extra, added)
        return len(np.setdiff1d(added, omega))


class NyquistSet:
    """The Nyquist rows of the sampled members at one design, with the count there.

    Attributes
    ----------
    ok : array of bool
        Members with the required count at the design.
    pattern : NyquistPattern
    """

    def __init__(self, model: NyquistModel, family: Family, x: np.ndarray, ok: np.ndarray,
                 pattern: NyquistPattern, omega: np.ndarray, refs: np.ndarray):
        self.model, self.family, self.x, self.ok = model, family, x, ok
        self.pattern, self.omega, self.refs = pattern, omega, refs
        self._memo = (None, None)

    def values(self, x: np.ndarray) -> np.ndarray:
        """Rows of every member at ``x`` (members × rows)."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._memo[0] != key:
            pat = self.pattern
            vals = np.asarray(pat.fn.map(len(pat.data))(x, pat.data.T)).T
            self._memo = (key, vals)
        return self._memo[1]

    def bad_count(self, x: np.ndarray) -> int:
        """Members without the required count at ``x``."""
        if np.array_equal(np.asarray(x, dtype=float), self.x):
            return int((~self.ok).sum())
        return int((~self.model.counts_ok(self.family, x)).sum())


class CombinedStability:
    """A :class:`~qftopt.synthesis.nlp_stability.StabilitySet` (Liénard–Chipart rows, Padé for a
    delay) with the Nyquist rows beside it; the interface the synthesis rounds use.

    ``degree(x)`` is the Liénard–Chipart degree when every member has the required Nyquist
    count at ``x`` (or when that degree is negative already), else minus the number of members
    without the count (a score: more negative is worse), so that screening and the stabilizing
    start rank designs by it.
    """

    def __init__(self, lc, ny: NyquistSet):
        self.lc, self.ny = lc, ny
        self.patterns = list(lc.patterns) + [ny.pattern]
        self.family = lc.family
        self.fixed_unstable, self.fixed_max_real = lc.fixed_unstable, lc.fixed_max_real
        self.sigma = lc.sigma

    def values(self, x: np.ndarray, sigma: float | None = None) -> list:
        """Normalized rows per pattern (members × rows)."""
        return self.lc.values(x, sigma) + [self.ny.values(x)]

    def physical(self, x: np.ndarray) -> list:
        """Rows per pattern for choosing which members enter the NLP."""
        return self.lc.physical(x) + [self.ny.values(x)]

    def worst(self, x: np.ndarray) -> float:
        """Smallest normalized row over every member and pattern."""
        v = self.ny.values(x)
        return float(min(self.lc.worst(x), v.min() if v.size else np.inf))

    def pattern_degrees(self, x: np.ndarray) -> list:
        """Per Liénard–Chipart pattern, each member's stability degree (1/s)."""
        return self.lc.pattern_degrees(x)

    def degree(self, x: np.ndarray) -> float:
        """The stability degree, or minus the members with another Nyquist count."""
        degree = self.lc.degree(x)
        if self.lc.patterns and degree < 0:
            return degree  # unstable with the Padé model of the delay already: no count needed
        bad = self.ny.bad_count(x)
        return degree if bad == 0 else -float(bad)
