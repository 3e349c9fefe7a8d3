"""Robust stability of a whole parameter box by zero exclusion on the imaginary axis.

The closed loop ``f = N/D`` (:mod:`qftopt.certify.polynomial`) has the characteristic
polynomial ``D(s, θ) = Σ a_k(θ) s^k`` with real coefficients, continuous in ``θ``. If

1. the leading coefficient ``a_n(θ)`` keeps one strict sign on the box (the degree never drops,
   so the ``n`` roots move continuously and none comes from infinity),
2. one member is stable (exact Routh–Hurwitz test at the nominal member, in rational
   arithmetic), and
3. ``D(jω, θ) ≠ 0`` for every ``θ`` in the box and every ``ω ≥ 0``,

then every member is stable: a root can only reach the right half-plane by crossing the
imaginary axis (the boundary crossing theorem, R. A. Frazer and W. J. Duncan, "On the criteria
for the stability of small motions", Proc. R. Soc. A 124, 1929; as the zero exclusion
condition, B. R. Barmish, *New Tools for Robustness of Linear Systems*, Macmillan, 1994,
ch. 7). Roots come in conjugate pairs, so ``ω ≥ 0`` suffices, and every root has
``|s| < R = 2·max_k |a_{n−k}/a_n|^{1/k}`` (Fujiwara's bound, 1916), so ``ω ≤ R`` does too.

Condition 3 is proved by branch and bound over boxes ``θ × [ω_lo, ω_hi]``: a box is done when
the interval enclosure of ``Re D`` or of ``Im D`` (the plain value intersected with the
mean-value form) excludes 0. At the centre of every box still open the roots of ``D`` are
computed: one in the right half-plane is a counterexample, an unstable member.

Before the zero exclusion, the Liénard–Chipart criterion on the exact Hurwitz determinants is
tried over the parameter box alone (:mod:`qftopt.certify.hurwitz`); where it proves every
member stable, no frequency is searched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.common.verdicts import Status
from qftopt.certify.bisect import SmearBisector, halve_widest
from qftopt.certify.certificate import NOTHING_OPEN, OpenBoxes
from qftopt.certify.search import BoxQueue, BoxSearch
from qftopt.certify.enclose import Scope, _tighten
from qftopt.certify.jets import JETS
from qftopt.certify.hurwitz import certify_hurwitz
from qftopt.certify.polynomial import Form, routh_stable

LOW_CELL = 1e-6
"""The lowest frequency cell is ``[0, LOW_CELL·R]``; log-spaced cells follow up to ``R``."""

CELLS_PER_DECADE = 4



@dataclass
class ZeroTarget:
    """``D(jω, θ)`` of one closed loop on one scenario's box.

    Attributes
    ----------
    scope : Scope
    form : Form
    """

    scope: Scope
    form: Form

    @property
    def dims(self) -> int:
        """Box coordinates: the uncertain parameters, then ω."""
        return len(self.scope.uncertain) + 1

    def coefficients(self, theta: np.ndarray) -> np.ndarray:
        """``a_0 … a_n`` at points ``theta`` (shape ``(k, n)``), floats, shape ``(n, deg + 1)``."""
        n = theta.shape[1]
        leaf = self.scope.point_leaf(theta, self.form.constants)
        cols = [np.broadcast_to(np.asarray(ex.evaluate(c, ex.NUMPY, leaf), dtype=float), (n,)) for c in self.form.den]
        return np.stack(cols, axis=1)

    def max_real_root(self, theta: np.ndarray) -> tuple:
        """The rightmost root of ``D`` at points ``theta``: real parts and imaginary parts."""
        a = self.coefficients(theta)
        deg = a.shape[1] - 1
        if deg == 0:
            return np.full(a.shape[0], -np.inf), np.zeros(a.shape[0])
        comp = np.zeros((a.shape[0], deg, deg))
        comp[:, 0, :] = -a[:, -2::-1] / a[:, -1:]
        comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
        with np.errstate(all="ignore"):
            roots = np.linalg.eigvals(comp)
        i = np.argmax(roots.real, axis=1)
        r = roots[np.arange(len(i)), i]
        return r.real, np.abs(r.imag)

    def exclude(self, lo: np.ndarray, hi: np.ndarray) -> dict:
        """Zero exclusion on ``n`` boxes (rows of ``lo``, ``hi``, shape ``(n, dims)``).

        Returns
        -------
        dict
            ``excluded`` (n,): ``D ≠ 0`` proved on the box; ``smear`` (n, dims); ``pole_real``,
            ``pole_imag`` (n,): the rightmost root at the box's centre; ``centre`` (n, dims).
        """
        lo_t, hi_t = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
        k, d = self.dims - 1, self.dims
        with np.errstate(all="ignore"):
            leaf = self.scope.leaf(lo_t[:k], hi_t[:k], lo_t[-1], hi_t[-1], d, 0, d - 1, self.form.constants)
            j = ex.evaluate(self.form.denominator, JETS, leaf)
            mid = 0.5 * lo_t + 0.5 * hi_t
            mleaf = self.scope.leaf(mid[:k], mid[:k], mid[-1], mid[-1], 0, None, None, self.form.constants)
            m = ex.evaluate(self.form.denominator, JETS, mleaf)
            coords = [(lo_t[:k], hi_t[:k], mid[:k], i) for i in range(k)]
            j = _tighten(j, m, coords, (lo_t[-1], hi_t[-1], mid[-1], d - 1))
            excluded = j.v.excludes_zero()
            g = np.maximum(np.maximum(np.abs(j.g.re.lo), np.abs(j.g.re.hi)),
                           np.maximum(np.abs(j.g.im.lo), np.abs(j.g.im.hi)))
            smear = (g * (hi_t - lo_t)).T
        pr, pi = self.max_real_root(mid[:k])
        return {"excluded": np.broadcast_to(excluded, (lo.shape[0],)).copy(), "smear": smear.copy(),
                "pole_real": pr, "pole_imag": pi, "centre": mid.T.copy()}

    def coefficient_bounds(self, max_boxes: int = 4096) -> tuple:
        """Enclosures of every coefficient over the box, on sub-boxes: halved (the widest
        coordinate first) where the leading coefficient's enclosure holds 0, up to
        ``max_boxes``. Returns ``(lo, hi)`` of shape ``(boxes, deg + 1)``; they cover the box."""
        blo, bhi = self.scope.box()
        k = len(blo)
        todo = (blo[:, None].copy(), bhi[:, None].copy())
        done_lo, done_hi = [], []
        while True:
            lo, hi = self._coefficients_on(*todo)
            bad = ~((lo[:, -1] > 0) | (hi[:, -1] < 0))
            count = sum(len(x) for x in done_lo) + len(lo)
            if not np.any(bad) or k == 0 or count + np.sum(bad) > max_boxes:
                done_lo.append(lo)
                done_hi.append(hi)
                break
            done_lo.append(lo[~bad])
            done_hi.append(hi[~bad])
            todo = halve_widest(todo[0][:, bad], todo[1][:, bad], bhi - blo)
        return np.concatenate(done_lo), np.concatenate(done_hi)

    def _coefficients_on(self, lo: np.ndarray, hi: np.ndarray) -> tuple:
        return self.scope.enclose_real(self.form.den, self.form.constants, lo, hi)


def exclude_task(target: ZeroTarget, lo, hi):
    """One task: :meth:`ZeroTarget.exclude` (module level, for worker processes)."""
    return target.exclude(lo, hi)


@dataclass
class UnstableMember:
    """A member of the box with a characteristic root in the right half-plane, as a search
    found it (the certificate re-checks it by the exact poles).

    Attributes
    ----------
    theta : list of float
        The uncertain parameters.
    pole_real : float
        The root's real part (1/s); for a delayed loop a proven lower bound of it.
    omega : float
        The root's imaginary part's magnitude (rad/s).
    proved : bool
        The root is proved by the certifier's own interval test (a delayed loop).
    """

    theta: list
    pole_real: float
    omega: float
    proved: bool = False


class StabilitySearch(BoxSearch):
    """Zero exclusion for one closed loop on one scenario.

    A :class:`~qftopt.certify.search.BoxSearch` over ``θ × ω`` boxes, first in, first out:
    the contractor (:func:`exclude_task`) proves ``D(jω, θ) ≠ 0`` on a box or not, the
    bisector is :class:`~qftopt.certify.bisect.SmearBisector`; a box proved leaves the queue,
    and a root with ``Re > 0`` at a box's centre decides the search.

    Parameters
    ----------
    target : ZeroTarget
    batch : int
        Boxes split per round.
    contractor : callable, optional
        Default :func:`exclude_task`.

    Attributes
    ----------
    status : Status or None
        ``None`` while open, then certified, counterexample or undecided.
    reason : str
        How it was decided (Liénard–Chipart), or why it cannot be.
    counterexample : UnstableMember or None
    radius : float
        Every characteristic root has ``|s|`` below it (rad/s; not a number before it is known).
    """

    def __init__(self, target, batch: int = 512, contractor=exclude_task):
        super().__init__([target], contractor, None, BoxQueue(), batch)
        self.target = target
        self.status: Status | None = None
        self.reason = ""
        self.counterexample: UnstableMember | None = None
        self.radius = float("nan")
        self._cells: tuple | None = None
        self._worst: tuple | None = None
        self._prepare()

    def _start(self, qlo: np.ndarray, qhi: np.ndarray, full: np.ndarray) -> None:
        """The first round's cells, and the bisector on the whole box ``full`` (widths)."""
        self._cells = (qlo, qhi)
        self._full = full
        self.bisector = SmearBisector([full], [(1.0, 10.0)])

    def _prepare(self) -> None:
        """The leading coefficient, the nominal member, the root bound, Liénard–Chipart; then
        the cells of the zero exclusion."""
        t = self.target
        lo, hi = t.coefficient_bounds()
        lead_lo, lead_hi = lo[:, -1], hi[:, -1]
        if not (np.all(lead_lo > 0) or np.all(lead_hi < 0)):
            self.status, self.reason = Status.UNDECIDED, "the leading coefficient of the characteristic polynomial " \
                "may vanish in the box (the degree could drop)"
            return
        blo, bhi = t.scope.box()
        nominal = {n: t.scope.spec.parameters[n].nominal for n in t.scope.uncertain}
        stable = self._routh(nominal)
        if stable is not True:
            theta = np.array([[nominal[n]] for n in t.scope.uncertain]).reshape(len(blo), 1)
            pr, pi = t.max_real_root(theta)
            if stable is False:
                self._found(theta[:, 0], float(pr[0]), float(pi[0]))
            else:
                self.status, self.reason = Status.UNDECIDED, "the Routh test at the nominal member is inconclusive"
            return
        inf_lead = np.min(np.minimum(np.abs(lead_lo), np.abs(lead_hi)))
        mags = np.max(np.maximum(np.abs(lo), np.abs(hi)), axis=0)
        deg = lo.shape[1] - 1
        ratios = [(mags[deg - j] / inf_lead) ** (1.0 / j) for j in range(1, deg + 1)]
        self.radius = float(2.0 * max(ratios) * (1 + 1e-12)) if deg else 0.0
        if deg == 0:
            self.status = Status.CERTIFIED
            return
        proved, used = certify_hurwitz(t.scope, t.form, 1.0 if np.all(lead_lo > 0) else -1.0)
        self.boxes += used
        if proved:
            self.status = Status.CERTIFIED
            self.reason = "Liénard–Chipart: every coefficient and Hurwitz determinant proved positive on the box"
            return
        r = self.radius
        n = max(1, math.ceil(-math.log10(LOW_CELL) * CELLS_PER_DECADE))
        edges = np.r_[0.0, np.geomspace(LOW_CELL * r, r, n + 1)]
        m = len(edges) - 1
        qlo, qhi = np.repeat(np.r_[blo, 0.0][None], m, 0), np.repeat(np.r_[bhi, 0.0][None], m, 0)
        qlo[:, -1], qhi[:, -1] = edges[:-1], edges[1:]
        self._start(qlo, qhi, np.r_[bhi - blo, r])

    def _routh(self, point: dict):
        import sympy as sp

        from qftopt.certify.polynomial import _rational

        subs = {sp.Symbol(n): _rational(v) for n, v in point.items()}
        return routh_stable([sp.sympify(c).subs(subs) for c in self.target.form.exact_den])

    def _found(self, theta, pole_real: float, pole_imag: float) -> None:
        self.status = Status.COUNTEREXAMPLE
        self.counterexample = UnstableMember([float(x) for x in theta], pole_real, pole_imag)

    @property
    def done(self) -> bool:
        """Decided one way or the other."""
        return self.status is not None

    def initial(self) -> list:
        """The frequency cells over the whole box."""
        return [(0, *self._cells)]

    def take(self, t: int, lo: np.ndarray, hi: np.ndarray, result: dict, carried: dict) -> None:
        """The boxes not proved stay queued; the rightmost root with ``Re > 0`` at a centre is kept."""
        keep = ~result["excluded"]
        self.queue.push(lo[keep], hi[keep], t=np.zeros(int(np.sum(keep)), dtype=int), smear=result["smear"][keep])
        j = int(np.argmax(result["pole_real"]))
        if result["pole_real"][j] > 0 and (self._worst is None or result["pole_real"][j] > self._worst[1]):
            self._worst = (result["centre"][j, :-1], float(result["pole_real"][j]), float(result["pole_imag"][j]))

    def settle(self) -> None:
        """An unstable centre decides the search; an empty queue certifies it."""
        worst, self._worst = self._worst, None
        if worst is not None:
            self._found(*worst)
        elif not len(self.queue):
            self.status = Status.CERTIFIED

    def left(self) -> OpenBoxes:
        """Boxes still open, their parameter-volume fraction and frequency span."""
        q = self.queue
        if self._cells is None or not len(q):
            return NOTHING_OPEN
        qlo, qhi = q["lo"], q["hi"]
        full = self._full[:-1]
        w = (qhi[:, :-1] - qlo[:, :-1]) / np.where(full > 0, full, 1.0)
        frac = float(np.sum(np.prod(np.where(full > 0, w, 1.0), axis=1) * (qhi[:, -1] - qlo[:, -1]) / self._full[-1]))
        return OpenBoxes(int(len(qlo)), frac, [float(np.min(qlo[:, -1])), float(np.max(qhi[:, -1]))])
