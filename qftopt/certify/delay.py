"""Robust stability of a delayed closed loop by zero exclusion of its quasi-polynomial.

A closed loop built from a loop that is rational in ``s`` and in delay factors
``E_i = e^{−τ_i(θ) s}`` (``L = G(s, θ)·e^{−τs}``, ``T = L/(1 + L)``, …) is, with every ``E_i`` a
symbol, a rational function of ``s`` and the ``E_i``; the denominator of its cancelled normal
form is the characteristic quasi-polynomial

    ``P(s) = Σ_α Q_α(s, θ)·Π_i E_i^{α_i}``,  ``Q_α(s, θ) = Σ_k c_{k,α}(θ) s^k``,

for ``L = G·E`` with ``G = N/D``: ``P = D(s) + N(s)·E``. Write ``a_k = c_{k,0}`` (the delay-free
part) and ``n`` for the highest power of ``s`` in ``P``.

**The family proved.** The delays are scaled by a homotopy parameter ``λ ∈ [0, 1]``,
``E_i = e^{−λ τ_i(θ) s}``. The set proved is ``S = ({θ_0} × [0, 1]) ∪ (Θ × {1})``: the nominal
member ``θ_0`` with its delays from 0 to their value, and the whole box ``Θ`` at its own delays.
``S`` is connected (both pieces hold ``(θ_0, 1)``) and holds every member of the spec
(``λ = 1``). It is conservative only on the first piece: the nominal member must stay stable
while its delays grow from 0.

**Theorem.** Suppose, with ``τ_i(θ) ≥ 0`` on ``Θ``,

1. ``A = inf_Θ |a_n| − Σ_{α≠0} sup_Θ |c_{n,α}| > 0`` (retarded type, no delayed term of
   degree ``n``: ``inf |a_n| > 0``; neutral type: the delayed share of ``s^n`` is smaller than
   the delay-free one; advanced type, ``a_n ≡ 0``, is refused);
2. the delay-free nominal polynomial ``P(s, θ_0, λ = 0) = Σ_α Q_α(s, θ_0)`` is Hurwitz (exact
   Routh–Hurwitz, :func:`qftopt.certify.polynomial.routh_stable`);
3. ``P(jω, θ, λ) ≠ 0`` for every ``(θ, λ) ∈ S`` and ``0 ≤ ω ≤ R``.

Then every member has all its characteristic roots in the open left half-plane.

*Root bound.* For ``Re s ≥ 0`` and ``λτ_i ≥ 0``, ``|E_i| ≤ 1``, so with
``C_k = Σ_α sup_Θ |c_{k,α}|`` (``k < n``)

    ``|P(s)| ≥ A|s|^n − Σ_{k<n} C_k |s|^k``.

Let ``ρ = max_{k<n} (C_k/A)^{1/(n−k)}`` and ``R = 2ρ``. For ``|s| ≥ R``,
``C_k ≤ A ρ^{n−k}`` gives ``Σ_k C_k |s|^k ≤ A|s|^n Σ_{j=1}^{n} (ρ/|s|)^j ≤ A|s|^n (1 − 2^{−n})
< A|s|^n``: no root with ``Re s ≥ 0`` has ``|s| ≥ R``, for any member of ``S`` (this is
Fujiwara's bound of the rational case with ``|a_k| + |b_k|`` in place of ``|a_k|``).

*Proof.* Let ``Ω = {Re s > 0, |s| < R}``. By 3, by the root bound and since the coefficients
are real (``P(s̄) = conj P(s)``, so ``ω ≤ 0`` follows from ``ω ≥ 0``), ``P`` has no zero on
``∂Ω`` for any member of ``S``. ``P`` is analytic in ``s`` and continuous in ``(θ, λ)``
uniformly on the compact ``∂Ω``, so the number of zeros in ``Ω`` (the argument principle) is
locally constant on ``S``, hence constant on the connected ``S``. At ``(θ_0, 0)`` it is 0 by
2, so no member has a zero in ``Ω``, on the axis, or (the bound) beyond ``R`` with ``Re s ≥ 0``.
The same bound with ``Re s ≥ −δ`` (``|E_i| ≤ e^{λτ_i δ}``, ``A`` still positive for a small
``δ``) leaves each member finitely many roots there, so its roots stay a positive distance left
of the axis (for a neutral loop too). This is the zero exclusion condition for quasi-polynomials: M. Fu,
A. W. Olbrot and M. P. Polis, "Robust stability for time-delay systems: the edge theorem and
graphical tests", IEEE Trans. Automatic Control 34(8), 1989; for the rational case B. R.
Barmish, *New Tools for Robustness of Linear Systems*, Macmillan, 1994, ch. 7.

Condition 3 is proved by branch and bound over boxes ``(θ, λ, ω)`` (the first piece has
``θ = θ_0``, the second ``λ = 1``): a box is done when the interval enclosure of ``Re P`` or
of ``Im P`` (plain value intersected with the mean-value form) excludes 0; ``e^{−jωλτ}`` is
enclosed by interval sine and cosine.

**Counterexamples.** At the centre ``θ_c`` of open boxes of the second piece (true members),
the rightmost root of the Padé-8 model is refined by Newton's method on the exact
quasi-polynomial; a root with ``Re s > 0`` is then proved by the Krawczyk test for an analytic
function on a small rectangle ``Z ⊂ {Re s > 0}``: with ``Y ≈ 1/P'(z̃)``,
``K = z̃ − Y·P(z̃) + (1 − Y·P'(Z))(Z − z̃) ⊂ int Z`` implies a zero in ``Z`` (``z ↦ z − Y·P(z)``
maps the convex ``Z`` into itself: the mean value of ``P'`` on a segment lies in the convex
enclosure ``P'(Z)``; Brouwer). Only a proved root is reported, with the lower end of
``Re Z`` as its real part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from math import factorial

import numpy as np

from qftopt.common.verdicts import Status
from qftopt.expressions import expr as ex
from qftopt.certify.certificate import OpenBoxes
from qftopt.certify.enclose import Scope, _tighten
from qftopt.certify.intervals import Complex, Interval, down
from qftopt.certify.jets import JETS, Jet, jw_leaf, real_leaf
from qftopt.certify.polynomial import NotPolynomial, _convert, _rational, _tree, routh_stable, sympy_value
from qftopt.certify.stability import CELLS_PER_DECADE, LOW_CELL, StabilitySearch

S = ex.S
LAMBDA = "_lambda"
"""The leaf name of the homotopy parameter ``λ`` that scales every delay."""

PADE_ORDER = 8
"""Order of the Padé model of each delay whose rightmost root starts Newton's method."""

SUBBOXES = 4096
"""At most this many sub-boxes of the parameter box enclose the coefficients and the delays."""

CANDIDATES_PER_CHUNK = 4
"""Open boxes of a chunk whose centre is searched for a right half-plane root."""


@dataclass
class QuasiForm:
    """The characteristic quasi-polynomial ``P = Σ_α Q_α(s, θ)·Π_i E_i^{α_i}`` of one scenario.

    Attributes
    ----------
    powers : list of tuple
        The exponents ``α`` of the delay factors, one per ``Q_α``.
    coeffs : list of list of Node
        Per ``α``, the coefficients of ``s^0 … s^n`` (trees in the uncertain parameters and
        ``_q<i>``; zeros where ``Q_α`` has a lower degree).
    delays : list of Node
        ``τ_i(θ)`` as trees.
    constants : dict
        ``_q<i>`` → ``(lo, hi)``, float intervals enclosing the exact rationals.
    exact : list of list
        The sympy coefficients, as ``coeffs``.
    symbols : list of str
    key : str
        The exact quasi-polynomial as text (two closed loops with the same key share it).
    """

    powers: list
    coeffs: list
    delays: list
    constants: dict = field(default_factory=dict)
    exact: list = field(default_factory=list)
    symbols: list = field(default_factory=list)
    key: str = ""

    @property
    def degree(self) -> int:
        """``n``, the highest power of ``s``."""
        return len(self.coeffs[0]) - 1

    def factor(self, i: int) -> ex.Node:
        """``E_i = exp(−λ·τ_i·s)``."""
        return ex.Exp(ex.Neg(ex.Bin("*", ex.Bin("*", ex.Name(LAMBDA), self.delays[i]), ex.Name(S))))

    def tree(self) -> ex.Node:
        """``P(s, θ, λ)`` as a tree (each ``Q_α`` in Horner form)."""
        total = None
        for alpha, cs in zip(self.powers, self.coeffs):
            term = cs[-1]
            for c in reversed(cs[:-1]):
                term = ex.Bin("+", ex.Bin("*", term, ex.Name(S)), c)
            for i, a in enumerate(alpha):
                if a:
                    e = self.factor(i)
                    term = ex.Bin("*", term, e if a == 1 else ex.Pow(e, a))
            total = term if total is None else ex.Bin("+", total, term)
        return total


def quasi_form(spec, design: dict, scenario: str, node) -> QuasiForm:
    """The characteristic quasi-polynomial of a delayed closed loop for one scenario.

    Every delay ``exp(-tau*s)`` becomes a symbol ``E_i`` (one per distinct ``tau``), and the
    denominator of the cancelled ``sympy`` normal form, as a polynomial in ``s`` and the
    ``E_i``, is ``P``; a common factor ``Π E_i^{β_i}`` (never zero) is divided out. ``P`` is
    scaled by an exact power of two so its largest coefficient at the nominal member is about 1.

    Raises
    ------
    NotPolynomial
        A measured block, or a delay whose time depends on ``s``.
    """
    import sympy as sp

    if spec.measured_in(node):
        raise NotPolynomial("measured data has no polynomial form")
    s = sp.Symbol(S)
    taus: dict = {}

    def delay(argument):
        tau = sp.cancel(-argument / s)
        if s in tau.free_symbols:
            raise NotPolynomial("a delay time depends on s")
        if tau not in taus:
            taus[tau] = sp.Symbol(f"_E{len(taus)}")
        return taus[tau]

    value, symbols = sympy_value(spec, design, scenario, node, delay)
    _, d = sp.fraction(sp.cancel(sp.together(value)))
    es = list(taus.values())
    terms = sp.Poly(d, s, *es).terms()
    low = [min(mon[1 + i] for mon, _ in terms) for i in range(len(es))]
    n = max(mon[0] for mon, _ in terms)
    table: dict = {}
    for mon, c in terms:
        alpha = tuple(mon[1 + i] - low[i] for i in range(len(es)))
        table.setdefault(alpha, [sp.Integer(0)] * (n + 1))[mon[0]] = c
    zero = tuple(0 for _ in es)
    lead = table.get(zero, [0] * (n + 1))[n]
    sign = -1 if (sp.sympify(lead).is_number and lead < 0) else 1
    nominal = {sp.Symbol(k): _rational(spec.parameters[k].nominal) for k in symbols}
    big = max(abs(float(sp.sympify(c).subs(nominal))) for cs in table.values() for c in cs)
    scale = sp.Integer(2) ** (-int(np.floor(np.log2(big)))) if big > 0 and np.isfinite(big) else sp.Integer(1)
    powers = sorted(table)
    exact = [[sp.expand(sign * scale * c) for c in table[a]] for a in powers]
    constants: dict = {}
    coeffs = [[_tree(c, constants) for c in cs] for cs in exact]
    delays = []
    for tau in taus:
        try:
            delays.append(_tree(tau, constants))
        except (sp.PolynomialError, NotPolynomial):
            delays.append(_convert(tau, constants))
    key = str([(a, [str(c) for c in cs]) for a, cs in zip(powers, exact)]) + str(list(taus))
    return QuasiForm(powers, coeffs, delays, constants, exact, sorted(str(x) for x in symbols.values()), key)


def pade(order: int) -> np.ndarray:
    """Coefficients (lowest power first) of ``p`` with ``e^{−x} ≈ p(−x)/p(x)``, the Padé model."""
    q = order
    return np.array([factorial(2 * q - j) * factorial(q) / (factorial(2 * q) * factorial(j) * factorial(q - j))
                     for j in range(q + 1)])


@dataclass
class DelayTarget:
    """``P(jω, θ, λ)`` of one delayed closed loop on one scenario's box.

    Box coordinates: the uncertain parameters, ``λ``, then ω.

    Attributes
    ----------
    scope : Scope
    form : QuasiForm
    """

    scope: Scope
    form: QuasiForm

    def __post_init__(self):
        self._tree = self.form.tree()

    @property
    def k(self) -> int:
        """Uncertain parameters."""
        return len(self.scope.uncertain)

    @property
    def dims(self) -> int:
        """Box coordinates."""
        return self.k + 2

    def _leaf(self, lo, hi, lam_lo, lam_hi, s_value: Jet, d: int, grad: bool):
        """Leaves on boxes ``θ ∈ [lo, hi]`` (shape ``(k, n)``), ``λ ∈ [lam_lo, lam_hi]``, with
        ``s`` the jet ``s_value``; gradients over ``θ`` (from 0) and ``λ`` (at ``k``) when
        ``grad``."""
        z = np.zeros(lo.shape[1:])
        inner = self.scope.leaf(lo, hi, z, z, d, 0 if grad else None, None, self.form.constants)
        lam = real_leaf(lam_lo, lam_hi, self.k if grad else None, d)

        def leaf(name):
            if name == S:
                return s_value
            if name == LAMBDA:
                return lam
            return inner(name)

        return leaf

    def exclude(self, lo: np.ndarray, hi: np.ndarray) -> dict:
        """Zero exclusion on ``n`` boxes (rows of ``lo``, ``hi``, shape ``(n, dims)``).

        Returns
        -------
        dict
            ``excluded`` (n,): ``P ≠ 0`` proved on the box; ``smear`` (n, dims); ``pole_real``
            (n,): a proven lower bound of the real part of a right half-plane root of the member
            at the box's centre (``-inf``: none proved); ``pole_imag`` (n,); ``centre``
            (n, k + 1): the member and ω.
        """
        lo_t, hi_t = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
        k, d = self.k, self.dims
        with np.errstate(all="ignore"):
            s = jw_leaf(lo_t[-1], hi_t[-1], d - 1, d)
            j = ex.evaluate(self._tree, JETS, self._leaf(lo_t[:k], hi_t[:k], lo_t[k], hi_t[k], s, d, True))
            mid = 0.5 * lo_t + 0.5 * hi_t
            sm = jw_leaf(mid[-1], mid[-1], None, 0)
            m = ex.evaluate(self._tree, JETS, self._leaf(mid[:k], mid[:k], mid[k], mid[k], sm, 0, False))
            coords = [(lo_t[:-1], hi_t[:-1], mid[:-1], i) for i in range(k + 1)]
            j = _tighten(j, m, coords, (lo_t[-1], hi_t[-1], mid[-1], d - 1))
            excluded = np.broadcast_to(j.v.excludes_zero(), (lo.shape[0],)).copy()
            g = np.maximum(np.maximum(np.abs(j.g.re.lo), np.abs(j.g.re.hi)),
                           np.maximum(np.abs(j.g.im.lo), np.abs(j.g.im.hi)))
            smear = np.broadcast_to(g * (hi_t - lo_t), lo_t.shape).T.copy()
        n = lo.shape[0]
        pole_real, pole_imag = np.full(n, -np.inf), np.zeros(n)
        family = ~excluded & (lo[:, k] == 1.0)
        for i in np.flatnonzero(family)[:CANDIDATES_PER_CHUNK]:
            root = self.unstable_root(mid[:k, i])
            if root is not None:
                pole_real[i], pole_imag[i] = root
        centre = np.concatenate([mid[:k], mid[-1:]]).T.copy()
        return {"excluded": excluded, "smear": smear, "pole_real": pole_real, "pole_imag": pole_imag,
                "centre": centre}

    def values(self, theta: np.ndarray) -> tuple:
        """Float coefficients ``c[α][k]`` and delays ``τ_i`` at one member ``theta`` (shape ``(k,)``)."""
        leaf = self.scope.point_leaf(np.asarray(theta, dtype=float), self.form.constants)
        with np.errstate(all="ignore"):
            cs = np.array([[float(ex.evaluate(c, ex.NUMPY, leaf)) for c in row] for row in self.form.coeffs])
            taus = np.array([float(ex.evaluate(t, ex.NUMPY, leaf)) for t in self.form.delays])
        return cs, taus

    def candidate_roots(self, theta: np.ndarray) -> np.ndarray:
        """Right half-plane roots of the member ``theta`` (floats, not proved): the Padé model's
        roots with ``Re > 0``, each refined by Newton's method on the exact quasi-polynomial."""
        P = np.polynomial.polynomial
        cs, taus = self.values(theta)
        if not np.all(np.isfinite(cs)) or not np.all(np.isfinite(taus)):
            return np.zeros(0, complex)
        p = pade(PADE_ORDER)
        top = [max(a[i] for a in self.form.powers) for i in range(len(taus))]
        total = np.zeros(1)
        for alpha, c in zip(self.form.powers, cs):
            term = c
            for i, tau in enumerate(taus):
                num, den = p * (-tau) ** np.arange(len(p)), p * tau ** np.arange(len(p))
                term = P.polymul(term, P.polymul(P.polypow(num, alpha[i]), P.polypow(den, top[i] - alpha[i])))
            total = P.polyadd(total, term)
        total = np.trim_zeros(total, "b")
        if len(total) < 2:
            return np.zeros(0, complex)
        with np.errstate(all="ignore"):
            roots = P.polyroots(total)
        out = []
        for z in roots[np.isfinite(roots) & (roots.real > 0)]:
            z = self._newton(complex(z), cs, taus)
            if z is not None and z.real > 0:
                out.append(z)
        return np.array(out, complex)

    def _newton(self, z: complex, cs: np.ndarray, taus: np.ndarray, steps: int = 40):
        for _ in range(steps):
            f, df = 0j, 0j
            for alpha, c in zip(self.form.powers, cs):
                q = np.polynomial.polynomial.polyval(z, c)
                dq = np.polynomial.polynomial.polyval(z, np.polynomial.polynomial.polyder(c)) if len(c) > 1 else 0j
                e = np.exp(-z * float(np.dot(alpha, taus))) if len(taus) else 1.0
                f += q * e
                df += (dq - q * float(np.dot(alpha, taus))) * e
            if not np.isfinite(df) or df == 0:
                return None
            step = f / df
            z -= step
            if abs(step) <= 1e-14 * (1 + abs(z)):
                break
        return z if np.isfinite(z) else None

    def prove_root(self, theta: np.ndarray, z: complex):
        """A rectangle ``Z`` around ``z`` proved to hold a root of the member ``theta``, by the
        Krawczyk test; ``(lower end of Re Z, centre of Im Z)``, or ``None``."""
        k = self.k
        t = np.asarray(theta, dtype=float).reshape(k, 1)
        one = np.ones(1)
        zt = Complex(Interval.point(np.array([z.real])), Interval.point(np.array([z.imag])))
        for r in (1e-7, 1e-5, 1e-9, 1e-3):
            h = r * (1 + abs(z))
            if z.real - h <= 0:
                continue
            zre = Interval(np.array([z.real - h]), np.array([z.real + h]))
            zim = Interval(np.array([z.imag - h]), np.array([z.imag + h]))
            with np.errstate(all="ignore"):
                pz = ex.evaluate(self._tree, JETS, self._leaf(t, t, one, one, Jet(zt), 0, False)).v
                box = Jet(Complex(zre, zim), Complex(Interval.point(np.ones((1, 1))), Interval.point(np.zeros((1, 1)))))
                dp = ex.evaluate(self._tree, JETS, self._leaf(t, t, one, one, box, 1, False)).g
                if dp is None:
                    return None
                dpz = Complex(Interval(dp.re.lo[0], dp.re.hi[0]), Interval(dp.im.lo[0], dp.im.hi[0]))
                y = 1.0 / complex(0.5 * (dpz.re.lo[0] + dpz.re.hi[0]), 0.5 * (dpz.im.lo[0] + dpz.im.hi[0]))
                yc = Complex(Interval.point(np.array([y.real])), Interval.point(np.array([y.imag])))
                onec = Complex(Interval.point(np.ones(1)), Interval.point(np.zeros(1)))
                kz = zt - yc * pz + (onec - yc * dpz) * (Complex(zre, zim) - zt)
            inside = (kz.re.lo > zre.lo) & (kz.re.hi < zre.hi) & (kz.im.lo > zim.lo) & (kz.im.hi < zim.hi)
            if bool(np.all(inside)) and zre.lo[0] > 0:
                return float(zre.lo[0]), float(abs(z.imag))
        return None

    def unstable_root(self, theta: np.ndarray):
        """The rightmost proved right half-plane root of the member ``theta``:
        ``(lower bound of its real part, |imaginary part|)``, or ``None``."""
        for z in sorted(self.candidate_roots(theta), key=lambda c: -c.real):
            proved = self.prove_root(theta, z)
            if proved is not None:
                return proved
        return None

    def enclose_over_box(self, trees: list) -> tuple:
        """Enclosures of real trees in the uncertain parameters over the box, on a grid of at
        most :data:`SUBBOXES` sub-boxes (plain value intersected with the mean-value form):
        ``(lo, hi)`` of shape ``(sub-boxes, len(trees))``."""
        blo, bhi = self.scope.box()
        k = len(blo)
        g = max(1, int(math.floor(SUBBOXES ** (1.0 / k)))) if k else 1
        g = min(g, 16)
        axes = [np.linspace(a, b, g + 1) for a, b in zip(blo, bhi)]
        idx = np.array(np.meshgrid(*[np.arange(g)] * k, indexing="ij")).reshape(k, -1) if k else np.zeros((0, 1), int)
        lo = np.array([axes[i][idx[i]] for i in range(k)]).reshape(k, -1)
        hi = np.array([axes[i][idx[i] + 1] for i in range(k)]).reshape(k, -1)
        return self.scope.enclose_real(trees, self.form.constants, lo, hi)


class DelayStabilitySearch(StabilitySearch):
    """Zero exclusion for one delayed closed loop on one scenario (see the module's theorem).

    The queue holds the boxes of both pieces of the proved set: ``θ = θ_0`` with
    ``λ ∈ [0, 1]``, and the parameter box with ``λ = 1``.
    """

    def _prepare(self) -> None:
        """The delays' signs, the type (retarded or neutral), the delay-free nominal member, the
        root bound; then the cells of both pieces."""
        t = self.target
        f = t.form
        n = f.degree
        zero = tuple(0 for _ in f.delays)
        trees = [c for cs in f.coeffs for c in cs] + list(f.delays)
        lo, hi = t.enclose_over_box(trees)
        width = n + 1
        if f.delays and not np.all(lo[:, len(f.coeffs) * width:] >= 0):
            self.status, self.reason = Status.UNDECIDED, "a delay may be negative in the box"
            return
        mag = np.maximum(np.abs(lo), np.abs(hi))[:, :len(f.coeffs) * width].reshape(-1, len(f.coeffs), width)
        sup = np.max(mag, axis=0)  # (α, k)
        if zero not in f.powers or f.exact[f.powers.index(zero)][n] == 0:
            self.status, self.reason = Status.UNDECIDED, ("advanced type: a delayed term holds the highest power of s "
                                                      "(the roots are not bounded)")
            return
        i0 = f.powers.index(zero)
        lead_lo, lead_hi = lo[:, i0 * width + n], hi[:, i0 * width + n]
        mig = np.where(lead_lo > 0, lead_lo, np.where(lead_hi < 0, -lead_hi, 0.0))
        delayed_lead = float(sum(sup[a, n] for a in range(len(f.coeffs)) if a != i0))
        margin = float(down(np.min(mig) - delayed_lead * (1 + 1e-12)))
        if not margin > 0:
            self.status = Status.UNDECIDED
            self.reason = ("neutral type: the delayed terms' coefficient of the highest power of s is not proved "
                           "smaller than the delay-free one over the box" if delayed_lead > 0 else
                           "the leading coefficient of the characteristic quasi-polynomial may vanish in the box")
            return
        blo, bhi = t.scope.box()
        nominal = {p: t.scope.spec.parameters[p].nominal for p in t.scope.uncertain}
        stable = self._routh(nominal)
        if stable is not True:
            self.status = Status.UNDECIDED
            self.reason = ("the nominal member without its delays is unstable: no stable member to start from"
                           if stable is False else
                           "the Routh test at the nominal member without delays is inconclusive")
            theta = np.array([nominal[p] for p in t.scope.uncertain], dtype=float)
            root = t.unstable_root(theta)
            if root is not None:
                self._found(theta, *root)
            return
        total = np.sum(sup, axis=0)
        ratios = [(total[j] / margin) ** (1.0 / (n - j)) for j in range(n)]
        self.radius = float(2.0 * max(ratios) * (1 + 1e-9)) if n else 0.0
        if n == 0:
            self.status = Status.CERTIFIED
            return
        if not self.radius > 0:
            self.radius = 1.0
        r = self.radius
        cells = max(1, math.ceil(-math.log10(LOW_CELL) * CELLS_PER_DECADE))
        edges = np.r_[0.0, np.geomspace(LOW_CELL * r, r, cells + 1)]
        m = len(edges) - 1
        theta0 = np.array([nominal[p] for p in t.scope.uncertain], dtype=float)
        fam_lo, fam_hi = np.repeat(np.r_[blo, 1.0, 0.0][None], m, 0), np.repeat(np.r_[bhi, 1.0, 0.0][None], m, 0)
        path_lo = np.repeat(np.r_[theta0, 0.0, 0.0][None], m, 0)
        path_hi = np.repeat(np.r_[theta0, 1.0, 0.0][None], m, 0)
        qlo, qhi = np.concatenate([fam_lo, path_lo]), np.concatenate([fam_hi, path_hi])
        qlo[:, -1], qhi[:, -1] = np.tile(edges[:-1], 2), np.tile(edges[1:], 2)
        self._start(qlo, qhi, np.r_[bhi - blo, 1.0, r])

    def _routh(self, point: dict):
        import sympy as sp

        f = self.target.form
        subs = {sp.Symbol(p): _rational(v) for p, v in point.items()}
        coeffs = [sum((cs[j] for cs in f.exact), sp.Integer(0)).subs(subs) for j in range(f.degree + 1)]
        return routh_stable(coeffs)

    def _found(self, theta, pole_real: float, pole_imag: float) -> None:
        super()._found(theta, pole_real, pole_imag)
        self.counterexample.proved = True

    def left(self) -> OpenBoxes:
        """Boxes still open: the fraction of the parameter × frequency volume of those at
        ``λ = 1``, the frequency span, and how many are on the nominal member's delay path."""
        q = self.queue
        if self._cells is None or not len(q):
            return OpenBoxes(0, 0.0, None, 0)
        qlo, qhi = q["lo"], q["hi"]
        k = self.target.k
        fam = qlo[:, k] == 1.0
        full = self._full[:k]
        w = (qhi[fam, :k] - qlo[fam, :k]) / np.where(full > 0, full, 1.0)
        span = (qhi[fam, -1] - qlo[fam, -1]) / self._full[-1]
        frac = float(np.sum(np.prod(np.where(full > 0, w, 1.0), axis=1) * span))
        return OpenBoxes(int(len(qlo)), frac, [float(np.min(qlo[:, -1])), float(np.max(qhi[:, -1]))],
                         int(np.sum(~fam)))
