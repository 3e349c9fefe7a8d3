"""Enclosures of one spec's margin over batches of parameter × frequency boxes.

Each spec kind has its margin (as in the checker, :mod:`qftopt.verify.check`) as a function on
a box, and an enclosure of it from interval jets (:mod:`qftopt.certify.jets`):

- ``upper``: ``m = 20log10|B(jω)| − 20log10|f(θ, jω)|`` on ``(θ, ω)``;
- ``lower``: ``m = 20log10|f| − 20log10|B|``;
- ``spread``: ``m = 20log10|T_U/T_L| − 20log10|f(θ_p)| + 20log10|f(θ_q)|`` on the pairs
  ``(θ_p, θ_q, ω)``, ``θ_p`` and ``θ_q`` in any two scenarios: the spread over the family at
  ``ω`` is the largest such difference.

The lower bound on a box is the larger of the plain interval value and Baumann's optimal
centred form ``m(c) + Σ_i inf g_i·(X_i − c_i)``, ``g`` the gradient enclosure, with the centre
``c`` chosen per coordinate from the sign of ``g_i`` (a box end where ``m`` is monotone)
(E. Baumann, "Optimal centered forms", BIT 28, 1988). The margin at ``c`` (a member and a
frequency) is evaluated too: it bounds the minimum from above and is the candidate
counterexample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.kinds import kind_of
from qftopt.spec.format import ParameterKind
from qftopt.certify.intervals import DB_PER_LN, Complex, Interval, log10
from qftopt.certify.jets import JETS, Jet, jw_leaf, real_leaf


class NotCertifiable(SpecError):
    """The certifier cannot enclose this expression (measured data)."""


@dataclass
class Scope:
    """What a member of one scenario is made of: the spec, the design and the scenario.

    Attributes
    ----------
    spec : Spec
    design : dict
        Tunable → value.
    scenario : str
    """

    spec: object
    design: dict
    scenario: str

    @property
    def uncertain(self) -> list:
        """The box coordinates (uncertain parameter names)."""
        return self.spec.uncertain

    def box(self) -> tuple:
        """The uncertain box: ``(lo, hi)`` arrays of shape ``(k,)``."""
        ps = [self.spec.parameters[n] for n in self.uncertain]
        return np.array([p.min for p in ps], dtype=float), np.array([p.max for p in ps], dtype=float)

    def point_leaf(self, theta, constants: dict):
        """``leaf(name)`` for :func:`qftopt.expressions.expr.evaluate` with ``ex.NUMPY`` at members
        ``theta`` (rows: the uncertain parameters; floats or arrays), the normal form's rationals
        ``constants`` at their enclosures' midpoints."""
        names = self.uncertain
        consts = {c: 0.5 * (a + b) for c, (a, b) in constants.items()}
        scen = self.spec.scenarios.get(self.scenario, {})

        def leaf(name):
            if name in consts:
                return consts[name]
            if name in names:
                return theta[names.index(name)]
            return float(self.design.get(name, scen.get(name, self.spec.parameters[name].value)))

        return leaf

    def enclose_real(self, trees: list, constants: dict, lo: np.ndarray, hi: np.ndarray) -> tuple:
        """Enclosures of real trees in the uncertain parameters alone (a normal form's
        coefficients, a Hurwitz determinant) on boxes ``lo, hi`` of shape ``(k, n)``: the plain
        value intersected with the mean-value form about each box's midpoint. Returns
        ``(lo, hi)`` of shape ``(n, len(trees))`` (not a number: the whole line)."""
        k, n = lo.shape
        zero = np.zeros(n)
        out_lo, out_hi = [], []
        with np.errstate(all="ignore"):
            mid = 0.5 * lo + 0.5 * hi
            leaf = self.leaf(lo, hi, zero, zero, k, 0, None, constants)
            mleaf = self.leaf(mid, mid, zero, zero, 0, None, None, constants)
            for t in trees:
                j = ex.evaluate(t, JETS, leaf)
                if j.g is not None and k:
                    j = _tighten(j, ex.evaluate(t, JETS, mleaf), [(lo, hi, mid, i) for i in range(k)],
                                 (zero, zero, zero, 0))
                out_lo.append(np.broadcast_to(np.where(np.isnan(j.v.re.lo), -np.inf, j.v.re.lo), (n,)))
                out_hi.append(np.broadcast_to(np.where(np.isnan(j.v.re.hi), np.inf, j.v.re.hi), (n,)))
        return np.stack(out_lo, axis=1), np.stack(out_hi, axis=1)

    def leaf(self, lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray, d: int,
             theta_index: int | None, omega_index: int | None, constants: dict | None = None):
        """``leaf(name)`` for :func:`qftopt.expressions.expr.evaluate` on boxes ``θ ∈ [lo, hi]``
        (shape ``(k, n)``), ``ω ∈ [w_lo, w_hi]``; gradients over ``d`` coordinates, the
        parameters from ``theta_index`` on and ω at ``omega_index`` (``None``: no gradient);
        ``constants`` are the enclosed rationals of a normal form
        (:class:`qftopt.certify.polynomial.Form`)."""
        spec = self.spec
        scen = spec.scenarios.get(self.scenario, {})
        index = {name: j for j, name in enumerate(self.uncertain)}
        cache: dict = {}
        subtrees: dict = {}

        def leaf(name: str):
            if name in cache:
                return cache[name]
            if name == ex.S:
                out = jw_leaf(w_lo, w_hi, omega_index, d)
            elif constants and name in constants:
                out = Jet(Complex(Interval(*constants[name]), Interval.point(0.0)))
            elif name in spec.measured:
                raise NotCertifiable(f"block {name!r} is measured data: known at its measured frequencies "
                                     "only, it has no enclosure between them", f"blocks.{name}")
            elif name in index:
                j = index[name]
                out = real_leaf(lo[j], hi[j], None if theta_index is None else theta_index + j, d)
            elif name in self.design:
                out = JETS.const(float(self.design[name]))
            elif name in scen:
                out = JETS.const(float(scen[name]))
            elif name in spec.parameters:
                p = spec.parameters[name]
                if p.kind is ParameterKind.FIXED:
                    out = JETS.const(float(p.value))
                elif p.kind is ParameterKind.UNCERTAIN:  # min == max is fixed; kept for completeness
                    out = JETS.const(float(p.nominal))
                else:
                    out = ex.evaluate(p.expr, JETS, leaf, subtrees)
            else:
                out = ex.evaluate(spec.blocks[name], JETS, leaf, subtrees)
            cache[name] = out
            return out

        return leaf


def _tighten(j: Jet, mid: Jet, coords: list, omega: tuple) -> Jet:
    """``j`` with its value intersected with the mean-value form ``j(mid) + Σ g_i·(X_i − mid_i)``.

    ``coords`` are ``(lo, hi, mid, index)`` of the parameter coordinates (rows of ``lo``,
    ``hi``), ``omega`` the same for ω."""
    if j.g is None:
        return j
    re, im = mid.v.re, mid.v.im
    t_lo, t_hi, t_mid, _ = coords[0] if coords else (None, None, None, None)
    for c_lo, c_hi, c_mid, index in [(t_lo[r], t_hi[r], t_mid[r], idx) for r, (_, _, _, idx) in
                                      enumerate(coords)] + [omega]:
        dx = Interval(np.nextafter(c_lo - c_mid, -np.inf), np.nextafter(c_hi - c_mid, np.inf))
        g = Interval(j.g.re.lo[index], j.g.re.hi[index]), Interval(j.g.im.lo[index], j.g.im.hi[index])
        re = re + g[0] * dx
        im = im + g[1] * dx
    return Jet(Complex(j.v.re.intersect(re), j.v.im.intersect(im)), j.g)


def _slope_gradient(g: Interval, form, nd: Complex, leaf, names: list, first: int, omega_row: int) -> Interval:
    """The gradient ``g`` of ``20log10|N/D|`` intersected with its quotient form
    ``(20/ln 10)·Re((∂N·D − N·∂D)/(N·D))`` (ω: ``−Im`` of the same with ``∂/∂s``, as
    ``∂/∂ω = j·∂/∂s``), whose numerator :attr:`~qftopt.certify.polynomial.Form.slopes` holds
    with the common variation of ``N`` and ``D`` cancelled exactly."""
    lo, hi = np.array(g.lo, dtype=float, copy=True), np.array(g.hi, dtype=float, copy=True)
    two = DB_PER_LN * 2.0
    rows = [(first + j, name) for j, name in enumerate(names) if name in form.slopes]
    rows += [(omega_row, ex.S)] if ex.S in form.slopes else []
    for row, name in rows:
        q = ex.evaluate(form.slope(name), JETS, leaf).v / nd
        part = (q.re * two) if name != ex.S else -(q.im * two)
        plo = np.broadcast_to(part.lo, lo[row].shape)
        phi = np.broadcast_to(part.hi, hi[row].shape)
        ok = ~np.isnan(plo) & ~np.isnan(phi)
        lo[row] = np.where(ok, np.fmax(lo[row], plo), lo[row])
        hi[row] = np.where(ok, np.fmin(hi[row], phi), hi[row])
    return Interval(lo, hi)


def _db_jet(j: Jet, d: int, n: int):
    """``10·log10|f|²`` (dB) of a jet on ``n`` boxes: the value interval and the gradient
    intervals (zeros for a constant)."""
    a = j.v.abs2()
    val = log10(a) * 10.0
    if j.g is None:
        return val, Interval.point(np.zeros((d, n)))
    da = (j.v.re * j.g.re + j.v.im * j.g.im) * 2.0
    grad = (da / a) * DB_PER_LN
    return val, grad


@dataclass
class MarginTarget:
    """One spec's margin on one scenario (``upper``, ``lower``) or scenario pair (``spread``).

    Box coordinates: the uncertain parameters of the first scenario, for a spread those of the
    second, then ω (rad/s).

    Attributes
    ----------
    item : SpecItem
    scopes : list of Scope
        One (``upper``, ``lower``) or two (``spread``).
    forms : list of Form or None
        The expression's normal form ``N/D`` per scope (:mod:`qftopt.certify.polynomial`),
        evaluated as ``20log10|N| − 20log10|D|``; ``None``: the expression tree itself (a
        delayed expression has no normal form).
    """

    item: object
    scopes: list
    forms: list | None = None
    part: str | None = None
    """One term of a separable margin (:meth:`qftopt.kinds.base.Kind.part`) on one scope, or
    ``None``: the whole margin."""

    @property
    def k(self) -> int:
        """Uncertain parameters per scenario."""
        return len(self.scopes[0].uncertain)

    @property
    def dims(self) -> int:
        """Box coordinates."""
        return self.k * len(self.scopes) + 1

    def label(self) -> str:
        """The scenario (or ``high/low`` pair) of the target."""
        return "/".join(s.scenario for s in self.scopes)

    def box(self) -> tuple:
        """The whole box ``(lo, hi)``, shape ``(dims,)``."""
        parts = [s.box() for s in self.scopes]
        lo = np.concatenate([p[0] for p in parts] + [[self.item.omega.min]])
        hi = np.concatenate([p[1] for p in parts] + [[self.item.omega.max]])
        return lo, hi

    def _margin(self, lo: np.ndarray, hi: np.ndarray, grad: bool):
        """The margin interval (and its gradient over the ``dims`` coordinates) on boxes
        ``lo, hi`` of shape ``(dims, n)``."""
        k, d = self.k, (self.dims if grad else 0)
        n = lo.shape[1]
        w_lo, w_hi = lo[-1], hi[-1]
        w_index = self.dims - 1 if grad else None
        item = self.item
        fs = []
        for i, scope in enumerate(self.scopes):
            form = self.forms[i] if self.forms else None
            leaf = scope.leaf(lo[i * k:(i + 1) * k], hi[i * k:(i + 1) * k], w_lo, w_hi, d,
                              i * k if grad else None, w_index, form.constants if form else None)
            if form is None:
                fs.append(_db_jet(ex.evaluate(item.expr, JETS, leaf), d, n))
                continue
            jets = [ex.evaluate(form.numerator, JETS, leaf), ex.evaluate(form.denominator, JETS, leaf)]
            if grad:  # the mean-value form of N and D themselves, about the box's midpoint
                t_lo, t_hi = lo[i * k:(i + 1) * k], hi[i * k:(i + 1) * k]
                t_mid, w_mid = 0.5 * t_lo + 0.5 * t_hi, 0.5 * w_lo + 0.5 * w_hi
                mleaf = scope.leaf(t_mid, t_mid, w_mid, w_mid, 0, None, None, form.constants)
                mids = [ex.evaluate(form.numerator, JETS, mleaf), ex.evaluate(form.denominator, JETS, mleaf)]
                coords = [(t_lo, t_hi, t_mid, i * k + j) for j in range(k)] if k else []
                jets = [_tighten(j, m, coords, (w_lo, w_hi, w_mid, d - 1)) for j, m in zip(jets, mids)]
            num, den = _db_jet(jets[0], d, n), _db_jet(jets[1], d, n)
            g = num[1] - den[1]
            if grad and form.slopes:
                g = _slope_gradient(g, form, jets[0].v * jets[1].v,
                                    scope.leaf(lo[i * k:(i + 1) * k], hi[i * k:(i + 1) * k], w_lo, w_hi, 0, None,
                                               None, form.constants), scope.uncertain, i * k, self.dims - 1)
            fs.append((num[0] - den[0], g))
        bleaf = self.scopes[0].leaf(lo[:0], hi[:0], w_lo, w_hi, d, None, w_index)
        kind = kind_of(item)
        bs = [_db_jet(ex.evaluate(node, JETS, bleaf), d, n) for node in kind.bound_nodes(item)]
        allowed = kind.allowed([b[0] for b in bs])
        if self.part is not None:
            val = kind.part(self.part, allowed, fs[0][0])
            if not grad:
                return val, None
            return val, kind.part(self.part, kind.allowed([b[1] for b in bs]), fs[0][1])
        val = kind.margin(allowed, [f[0] for f in fs])
        if not grad:
            return val, None
        return val, kind.margin(kind.allowed([b[1] for b in bs]), [f[1] for f in fs])

    def value_at(self, points: np.ndarray) -> np.ndarray:
        """The margin at ``points`` (shape ``(n, dims)``), as the upper end of its enclosure (dB)."""
        p = np.ascontiguousarray(points.T)
        with np.errstate(all="ignore"):
            val, _ = self._margin(p, p, False)
        return np.where(np.isnan(val.hi), np.inf, _bcast(val.hi, p.shape[1:]))

    def enclose(self, lo: np.ndarray, hi: np.ndarray) -> dict:
        """Bounds of the margin on ``n`` boxes.

        Parameters
        ----------
        lo, hi : ndarray, shape (n, dims)

        Returns
        -------
        dict
            ``lb`` (n,): a proven lower bound of the margin on each box (dB);
            ``ub`` (n,): an upper bound of the margin at ``point`` (dB);
            ``point`` (n, dims): the member and frequency evaluated;
            ``smear`` (n, dims): ``sup|g_i|·width_i``, how much each coordinate costs the bound.
        """
        lo_t, hi_t = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
        with np.errstate(all="ignore"):
            val, g = self._margin(lo_t, hi_t, True)
            gl, gh = _bcast(g.lo, lo_t.shape), _bcast(g.hi, lo_t.shape)
            # Baumann's centre for the lower bound: per coordinate, where the gradient's sign says
            c = np.where(gl >= 0, lo_t, np.where(gh <= 0, hi_t, (gh * lo_t - gl * hi_t) / (gh - gl)))
            c = np.where(np.isfinite(c), c, 0.5 * (lo_t + hi_t))
            c = np.clip(c, lo_t, hi_t)
            mc, _ = self._margin(c, c, False)
            offset = Interval(gl, gh) * Interval(np.nextafter(lo_t - c, -np.inf), np.nextafter(hi_t - c, np.inf))
            total = Interval(np.zeros(lo_t.shape[1]), np.zeros(lo_t.shape[1]))
            for i in range(lo_t.shape[0]):
                total = total + Interval(offset.lo[i], offset.hi[i])
            lb_mv = (mc + total).lo
            lb_plain = _bcast(val.lo, lo_t.shape[1:])
            lb = np.fmax(np.where(np.isnan(lb_mv), -np.inf, lb_mv), np.where(np.isnan(lb_plain), -np.inf, lb_plain))
            ub = np.where(np.isnan(mc.hi), np.inf, _bcast(mc.hi, lo_t.shape[1:]))
            mag = np.maximum(np.abs(gl), np.abs(gh))
            smear = mag * (hi_t - lo_t)
        return {"lb": lb, "ub": ub, "point": c.T.copy(), "smear": smear.T.copy()}


def _bcast(x, shape):
    return np.broadcast_to(np.asarray(x, dtype=float), shape)
