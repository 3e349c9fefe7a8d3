"""Closed-loop stability of the sampled members as smooth NLP constraints.

Every spec expression is evaluated once symbolically as a *factored rational function*:
a gain times integer powers of polynomial factors in ``s`` whose coefficients are CasADi
expressions of the scaled tunables ``x`` and the member parameters ``p``. Products and
quotients only add exponents, so a factor that appears above and below (``Z1·Z2`` in
``G1·G2``, ``D_L`` in ``L/(1 + L)``) cancels exactly, by identity; a sum pulls out the factors
its terms share and expands the rest into one new polynomial. What is left below the line
are the expression's characteristic factors: ``1 + L`` cleared of its denominators for a
``loop:`` spec, ``1 + LO + LI`` for the paper.

A factor whose coefficients do not depend on ``x`` is a fixed pole set (a plant pole no
controller moves, e.g. one cancelled by a structural controller zero); its roots are
computed per member, cancelled numerically against fixed zeros as the checker does, and a
remaining root with ``Re ≥ 0`` means no controller of the structure stabilizes that member.
Roots at the origin that no tunable can move (coefficients identically zero for a member)
are treated the same way.

For a tunable-dependent factor ``a(s)`` of degree ``n`` (per member: identically zero
leading or trailing coefficients lower it), stability with degree ``σ`` (every root left of
``−σ``) is the Liénard–Chipart condition on ``q(s) = a(s − σ)``: every coefficient positive
and the Hurwitz determinants ``Δ_{n−1}, Δ_{n−3}, …`` positive. These are polynomials in the
coefficients, hence smooth in ``x``, and necessary and sufficient. Conditioning: ``s`` is
scaled by ``ω₀``, the geometric mean of the member's root magnitudes at a reference design,
and each row is divided by its own value at the reference design when that is positive (so
Ipopt's absolute tolerance is relative to where the design is), else by its value for the
polynomial with the same leading coefficient and root magnitudes but every root on the
negative real axis (positive by construction). The synthesis normalizes again at each
re-solve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import casadi as ca
import numpy as np

from qftopt.expressions import expr as ex
from qftopt.spec.members import Family
from qftopt.expressions.zpk import MATCH_RTOL, _poly, roots_batched
from qftopt.synthesis import sampled_rows

PADE_ORDER = 4
"""Order of the Padé model of each delay ``exp(-tau*s)`` in the stability constraints only (the
checker judges the exact loop). With order 4, ``K·exp(-s)/s`` closes stable up to
K = 1.5707985 against the exact π/2 (relative error 1.4e-6; order 3: 1.4e-4)."""

FLOOR = 1e-3
"""Root magnitudes below ``FLOOR·ω₀`` are raised to it when computing the row scales."""

ROW_FLOOR = 1e-5
"""The NLP asks every normalized row ≥ ROW_FLOOR, not ≥ 0: the non-strict set {rows ≥ 0} is
larger than the closure of the stable set (a root pair ``±a`` makes ``Δ_{n−1} = 0``), and Ipopt
does land on such points; a positive floor keeps every accepted point strictly inside."""


MAX_ROW_DEGREE = 16
"""A tunable-dependent factor of higher degree gets no rows: its Hurwitz determinants have
``k·2^k`` terms (degree 14, qftex15's at the published order, builds its rows in 6.3 s; degree
18, a 2 × 2 loop with four delays in their Padé models of order 4, would take 16 times as
many); the checker judges its members, and the exchange adds the unstable ones."""


GAUGE_EXPONENT = 256
"""A factor's rows are computed on coefficients rescaled by a power of two when its scaled
leading coefficient's binary exponent times ``n − 1`` exceeds this (the largest Hurwitz
determinant would be beyond ``2**256``, a quarter of float64's range in exponent)."""


_MAPPED: dict = {}


def mapped(fn: ca.Function, n: int, summed: bool = False) -> ca.Function:
    """``fn.map(n)``, built once per function and count (building a map costs about 1 ms); with
    ``summed``, the map whose first input is shared and whose first output is summed over the
    ``n`` calls (a weighted sum of per-sample Hessians)."""
    key = (id(fn), n, summed)
    hit = _MAPPED.get(key)
    if hit is None or hit[0] is not fn:
        if len(_MAPPED) > 512:
            _MAPPED.clear()
        made = fn.map(f"{fn.name()}_sum", "serial", n, [0], [0]) if summed else fn.map(n)
        hit = _MAPPED[key] = (fn, made)
    return hit[1]


def _is_zero(c) -> bool:
    if isinstance(c, (int, float)):
        return c == 0
    return bool(c.is_zero())


def _poly_mul(a: list, b: list) -> list:
    out = [ca.SX(0)] * (len(a) + len(b) - 1)
    for i, ai in enumerate(a):
        if _is_zero(ai):
            continue
        for j, bj in enumerate(b):
            if not _is_zero(bj):
                out[i + j] = out[i + j] + ai * bj
    return out


def _poly_add(a: list, b: list) -> list:
    n = max(len(a), len(b))
    a = list(a) + [ca.SX(0)] * (n - len(a))
    b = list(b) + [ca.SX(0)] * (n - len(b))
    return [x + y for x, y in zip(a, b)]


class _Rat:
    """``c · Π factor_k ** exps[k]`` (exps may be negative)."""

    __slots__ = ("c", "exps")

    def __init__(self, c, exps=None):
        self.c = c
        self.exps = {k: e for k, e in (exps or {}).items() if e}


class FactoredEvaluator:
    """Evaluate expression trees to factored rational functions with CasADi coefficients.

    Parameters
    ----------
    spec : Spec
    tunables : dict
        Tunable name → CasADi expression (of the scaled decision vector).
    params : dict
        Parameter name → CasADi symbol.
    """

    def __init__(self, spec, tunables: dict, params: dict):
        self.spec, self.tunables, self.params = spec, tunables, params
        self.polys: dict = {0: [ca.SX(0), ca.SX(1)]}  # factor key → coefficients; key 0 is s
        self.leaves: dict = {}  # name → its value, for names no block or parameter defines
        self._memo: dict = {}
        self._keep: list = []  # the nodes whose identities key the memo stay alive

    def __call__(self, node) -> _Rat:
        hit = self._memo.get(id(node))
        if hit is not None:
            return hit
        if isinstance(node, ex.Num):
            out = _Rat(ca.SX(node.value))
        elif isinstance(node, ex.Name):
            out = self._leaf(node.id)
        elif isinstance(node, ex.Neg):
            a = self(node.operand)
            out = _Rat(-a.c, a.exps)
        elif isinstance(node, ex.Pow):
            out = self._power(self(node.base), node.exponent)
        elif isinstance(node, ex.Exp):
            out = self._pade(self(node.argument))
        elif node.op in ("*", "/"):
            a, b = self(node.left), self(node.right)
            sign = 1 if node.op == "*" else -1
            exps = dict(a.exps)
            for k, e in b.exps.items():
                exps[k] = exps.get(k, 0) + sign * e
            out = _Rat(a.c * b.c if sign > 0 else a.c / b.c, exps)
        else:
            out = self._add(self(node.left), self(node.right), node.op == "-")
        self._memo[id(node)] = out
        self._keep.append(node)
        return out

    def _leaf(self, name: str) -> _Rat:
        if name == ex.S:
            return _Rat(ca.SX(1), {0: 1})
        if name in self.tunables:
            return _Rat(ca.SX(self.tunables[name]))
        if name in self.params:
            return _Rat(self.params[name])
        if name in self.leaves:
            return self.leaves[name]
        return self(self.spec.blocks[name])

    def _pade(self, a: _Rat) -> _Rat:
        """The Padé model (:data:`PADE_ORDER`) of ``exp(a)``, ``a = -tau·s``: two new factors."""
        import control

        if a.exps != {0: 1}:
            raise ValueError("exp() of something other than -tau*s")
        tau = -a.c
        num, den = control.pade(1.0, PADE_ORDER)
        num = np.r_[np.zeros(len(den) - len(num)), num][::-1] / den[-1]  # ascending powers, constant 1
        den = np.asarray(den)[::-1] / den[-1]
        keys = []
        for coeffs in (num, den):
            key = len(self.polys)
            self.polys[key] = [ca.SX(float(c)) * tau ** j for j, c in enumerate(coeffs)]
            keys.append(key)
        return _Rat(ca.SX(1), {keys[0]: 1, keys[1]: -1})

    def _power(self, a: _Rat, n: int) -> _Rat:
        c = a.c ** n if n >= 0 else 1 / (a.c ** (-n))
        return _Rat(c, {k: e * n for k, e in a.exps.items()})

    def _expand(self, exps: dict) -> list:
        out = [ca.SX(1)]
        for k, e in sorted(exps.items()):
            for _ in range(e):
                out = _poly_mul(out, self.polys[k])
        return out

    def _add(self, a: _Rat, b: _Rat, subtract: bool) -> _Rat:
        keys = sorted(set(a.exps) | set(b.exps))  # creation order: the same arithmetic in every process
        common, lcm = {}, {}
        for k in keys:
            ea, eb = a.exps.get(k, 0), b.exps.get(k, 0)
            common[k] = min(max(ea, 0), max(eb, 0))
            lcm[k] = max(max(-ea, 0), max(-eb, 0))
        term_a = self._expand({k: a.exps.get(k, 0) - common[k] + lcm[k] for k in keys})
        term_b = self._expand({k: b.exps.get(k, 0) - common[k] + lcm[k] for k in keys})
        cb = -b.c if subtract else b.c
        poly = _poly_add([a.c * t for t in term_a], [cb * t for t in term_b])
        poly = [ca.simplify(c) for c in poly]
        exps = {k: common[k] - lcm[k] for k in keys}
        low = 0
        while low < len(poly) - 1 and _is_zero(poly[low]):
            low += 1  # structural roots at the origin: a power of the factor s
        poly = poly[low:]
        while len(poly) > 1 and _is_zero(poly[-1]):
            poly = poly[:-1]
        if low:
            exps[0] = exps.get(0, 0) + low
        if len(poly) == 1:
            return _Rat(poly[0], exps)
        key = len(self.polys)
        self.polys[key] = poly
        exps[key] = exps.get(key, 0) + 1
        return _Rat(ca.SX(1), exps)


def _hurwitz_minor(c: list, k: int):
    """Leading principal minor ``Δ_k`` of the Hurwitz matrix of ``c`` (highest power first).

    Laplace expansion along the rows with the minors of the remaining columns memoized:
    ``k·2^k`` products, fine for the degrees of controller design (≤ 12).
    """
    n = len(c) - 1

    def h(i, j):  # 0-based Hurwitz matrix entry: c[2(j+1) - (i+1)]
        idx = 2 * j - i + 1
        return c[idx] if 0 <= idx <= n else 0

    memo = {}

    def det(row: int, cols: tuple):
        if row == k:
            return ca.SX(1)
        key = (row, cols)
        if key in memo:
            return memo[key]
        total = ca.SX(0)
        sign = 1
        for pos, j in enumerate(cols):
            entry = h(row, j)
            if not _is_zero(entry):
                sub = det(row + 1, cols[:pos] + cols[pos + 1:])
                total = total + sign * entry * sub
            sign = -sign
        memo[key] = total
        return total

    return det(0, tuple(range(k)))


def lienard_chipart(q: list) -> list:
    """Liénard–Chipart rows of ``q`` (ascending coefficients, degree n): all must be > 0.

    The coefficients ``q_0 … q_n`` (with ``q_n > 0``) and the Hurwitz determinants
    ``Δ_{n−1}, Δ_{n−3}, …`` down to ``Δ_2`` (``Δ_1 = q_{n−1}`` is a coefficient row).
    """
    n = len(q) - 1
    desc = list(reversed(q))
    rows = list(q)
    for k in range(n - 1, 1, -2):
        rows.append(_hurwitz_minor(desc, k))
    return rows


def shifted(b: list, t) -> list:
    """Coefficients (ascending) of ``b(s − t)``."""
    n = len(b) - 1
    return [sum((b[i] * comb(i, k) * (-t) ** (i - k) for i in range(k, n + 1)), ca.SX(0)) for k in range(n + 1)]


@dataclass
class _Pattern:
    """The rows of one characteristic factor for the members where it has one (low, high) layout."""

    factor: int
    low: int
    high: int
    members: np.ndarray
    fn: ca.Function          # fn(x, d) → normalized rows (column), d = [p, ω₀, sign, σ, scales]
    jac: ca.Function         # jac(x, d) → (rows, ∂rows/∂x)
    hess: ca.Function        # hess(x, d, w) → ∇²ₓ (wᵀ rows)
    raw: ca.Function         # raw(b, t̃) → unnormalized rows of b(s̃ − t̃)
    n_rows: int
    data: np.ndarray = field(default=None)  # (len(members), len(d))
    physical: np.ndarray = field(default=None)  # per member and row: the reference-polynomial scale / the scale used


class StabilityModel:
    """The characteristic factors of every spec expression, symbolic in ``x`` and ``p``.

    Parameters
    ----------
    spec : Spec
    scaling : Scaling
    """

    def __init__(self, spec, scaling):
        self.spec, self.scaling = spec, scaling
        self.x = ca.SX.sym("x", len(scaling.names))
        # a measured block has no rational model: no stability rows (the checker's Nyquist count judges)
        exprs = {} if spec.measured else spec.stability_functions()
        self.held = None
        if spec.sampled is not None and not spec.measured:  # rows in w: |z| < 1 is Re w < 0
            exprs = sampled_rows.closed_loops(spec)
            self.held = sampled_rows.HeldCoefficients(spec)
        used = set()
        for node in exprs.values():
            used |= _names_deep(node, spec.blocks)
        self.param_names = [n for n in spec.parameters if n in used]
        self.param_names += self.held.names if self.held is not None else []
        self.p = ca.SX.sym("p", len(self.param_names))
        params = {n: self.p[i] for i, n in enumerate(self.param_names)}
        ev = FactoredEvaluator(spec, scaling.symbols(self.x), params)
        if self.held is not None:
            ev.leaves = self.held.leaves(params, ev)
        den: dict = {}
        num: dict = {}
        for node in exprs.values():
            r = ev(node)
            for k, e in sorted(r.exps.items()):
                (den if e < 0 else num)[k] = True
        self.factors = []   # (key, coefficient list, depends on x)
        self.too_large = []  # tunable-dependent factors without rows: their degrees
        for k in den:
            coeffs = ev.polys[k]
            dep = bool(ca.depends_on(ca.vertcat(*coeffs), self.x))
            if dep and len(coeffs) - 1 > MAX_ROW_DEGREE:
                self.too_large.append(len(coeffs) - 1)
                continue
            self.factors.append((k, coeffs, dep))
        self.fixed_zeros = [ev.polys[k] for k in num if not ca.depends_on(ca.vertcat(*ev.polys[k]), self.x)]
        self.free_zeros = [ev.polys[k] for k in num if ca.depends_on(ca.vertcat(*ev.polys[k]), self.x)]
        self._coef_fns = [ca.Function(f"coef{i}", [self.x, self.p], [ca.vertcat(*c)])
                          for i, (_, c, _) in enumerate(self.factors)]
        self._fixed_zero_fns = [ca.Function("zc", [self.p], [ca.vertcat(*c)]) for c in self.fixed_zeros]
        self._free_zero_fns = [ca.Function("fz", [self.x, self.p], [ca.vertcat(*c)]) for c in self.free_zeros]
        self._patterns: dict = {}
        self._families: dict = {}

    def family_data(self, family: Family, probes: list) -> "_FamilyData":
        """The design-independent part of a stability set of ``family`` (the last few families kept)."""
        key = (id(family), tuple(np.asarray(z, dtype=float).tobytes() for z in probes))
        hit = self._families.get(key)
        if hit is None or hit[0] is not family:
            if len(self._families) >= 4:
                self._families.pop(next(iter(self._families)))
            hit = self._families[key] = (family, _FamilyData(self, family, probes))
        return hit[1]

    def param_values(self, family: Family) -> np.ndarray:
        """Parameter matrix (members × parameters) in the model's order."""
        if not self.param_names:
            return np.zeros((len(family), 0))
        values = family.values if self.held is None else {**family.values, **self.held.values(family)}
        return np.stack([np.asarray(values[n], dtype=float) for n in self.param_names], axis=1)

    def coefficients(self, i: int, x: np.ndarray, pv: np.ndarray) -> np.ndarray:
        """Ascending coefficients of factor ``i`` for every member (rows), at scaled design ``x``."""
        f = mapped(self._coef_fns[i], len(pv))
        return np.asarray(f(x, pv.T)).T.reshape(len(pv), -1)

    def pattern(self, i: int, low: int, high: int) -> _Pattern:
        """Rows of factor ``i`` with coefficients ``low … high`` kept (the rest identically zero)."""
        key = (i, low, high)
        if key in self._patterns:
            return self._patterns[key]
        coeffs = self.factors[i][1][low:high + 1]
        n = high - low
        b = ca.SX.sym("b", n + 1)
        tt = ca.SX.sym("t")
        raw_rows = lienard_chipart(shifted([b[j] for j in range(n + 1)], tt))
        raw = ca.Function(f"lc_raw_{i}_{low}_{high}", [b, tt], [ca.vertcat(*raw_rows)])
        n_rows = len(raw_rows)
        d = ca.SX.sym("d", len(self.param_names) + 3 + n_rows)
        p = d[:len(self.param_names)]
        w0, sgn, sigma = d[len(self.param_names)], d[len(self.param_names) + 1], d[len(self.param_names) + 2]
        scales = d[len(self.param_names) + 3:]
        sub = ca.substitute(ca.vertcat(*coeffs), self.p, p)
        bs = ca.vertcat(*[sgn * sub[j] * w0 ** j for j in range(n + 1)])
        rows = raw(bs, sigma / w0) / scales
        x = self.x
        fn = ca.Function(f"lc_{i}_{low}_{high}", [x, d], [rows])
        jac = ca.Function(f"lc_jac_{i}_{low}_{high}", [x, d], [rows, ca.jacobian(rows, x)])
        w = ca.SX.sym("w", n_rows)
        hess = ca.Function(f"lc_hess_{i}_{low}_{high}", [x, d, w], [ca.hessian(ca.dot(w, rows), x)[0]])
        pat = _Pattern(i, low, high, np.zeros(0, int), fn, jac, hess, raw, n_rows)
        self._patterns[key] = pat
        return pat


def _names_deep(node, blocks) -> set:
    out, stack, seen = set(), [node], set()
    while stack:
        nd = stack.pop()
        for name in ex.names(nd):
            if name in blocks:
                if name not in seen:
                    seen.add(name)
                    stack.append(blocks[name])
            else:
                out.add(name)
    return out


class _FamilyData:
    """What no design changes in a family's stability set: the parameter values, the
    coefficients that vanish at every probe design, the fixed poles and zeros, and which fixed
    poles are left after cancellation (per count of roots at the origin).

    Parameters
    ----------
    model : StabilityModel
    family : Family
    probes : list of arrays
        Scaled designs at which identically-zero coefficients are recognized.
    """

    def __init__(self, model: StabilityModel, family: Family, probes: list):
        n = len(family)
        self.pv = pv = model.param_values(family)
        probes = [np.asarray(z, dtype=float) for z in probes]
        anywhere = np.zeros(model.x.numel())  # the fixed factors do not depend on the design

        def probe_zero(values_at) -> np.ndarray:
            if not probes:
                return np.ones_like(values_at(anywhere), dtype=bool)
            return _identically_zero(np.stack([values_at(z) for z in probes]))

        self.origin_poles = np.zeros(n, dtype=int)
        self.probe_zero: dict = {}
        fixed_roots = []
        for i, (key, _, dep) in enumerate(model.factors):
            if key == 0:  # s itself
                self.origin_poles += 1
            elif dep:
                self.probe_zero[i] = probe_zero(lambda z, i=i: model.coefficients(i, z, pv))
            else:
                fixed_roots.append(_roots_ascending(model.coefficients(i, anywhere, pv)))
        self.free_zero_probe_zero = [
            probe_zero(lambda z, f=f: np.asarray(mapped(f, n)(z, pv.T)).T.reshape(n, -1))
            for f in model._free_zero_fns]
        zero_roots = [_roots_ascending(np.asarray(f(pv.T)).T.reshape(n, -1)) for f in model._fixed_zero_fns]
        self.poles = np.concatenate(fixed_roots + [np.zeros((n, 0), complex)], axis=1)
        self.zeros = np.concatenate(zero_roots + [np.zeros((n, 0), complex)], axis=1)
        self._cancelled: dict = {}

    def cancelled(self, origin_poles: np.ndarray, origin_zeros: np.ndarray) -> np.ndarray:
        """Per member, the largest real part of the fixed poles (with ``origin_poles`` at 0) left
        after cancelling fixed zeros (with ``origin_zeros`` at 0) as the checker does; ``-inf``
        if none is left."""
        key = (origin_poles.tobytes(), origin_zeros.tobytes())
        hit = self._cancelled.get(key)
        if hit is not None:
            return hit.copy()
        poles, zeros = self.poles, self.zeros
        n = len(origin_poles)
        out = np.full(n, -np.inf)
        for m in (range(n) if poles.shape[1] or origin_poles.any() else ()):
            p = poles[m][np.isfinite(poles[m])]
            z = list(zeros[m][np.isfinite(zeros[m])]) + [0.0] * int(origin_zeros[m])
            p = list(p) + [0.0] * int(origin_poles[m])
            left = []
            for root in p:
                hit = next((j for j, zr in enumerate(z) if abs(zr - root) <= MATCH_RTOL * max(abs(root), abs(zr), 1e-300)
                            or (root == 0 and zr == 0)), None)
                if hit is None:
                    left.append(root)
                else:
                    z.pop(hit)
            if left:
                out[m] = max(np.real(left))
        if len(self._cancelled) >= 4:
            self._cancelled.pop(next(iter(self._cancelled)))
        self._cancelled[key] = out
        return out.copy()


def _identically_zero(values: np.ndarray) -> np.ndarray:
    """Coefficients exactly zero at every probe design (probes × members × coefficients)."""
    return np.all(values == 0.0, axis=0)


def _roots_ascending(coeffs: np.ndarray) -> np.ndarray:
    """Roots (rows, ``nan`` padded) of ascending real coefficient rows."""
    if coeffs.shape[1] <= 1:
        return np.zeros((len(coeffs), 0), dtype=complex)
    return roots_batched(coeffs[:, ::-1])[1]


def _degrees(roots: np.ndarray, count: int) -> np.ndarray:
    """Minus the largest real part of each row of ``roots`` (``inf`` without roots)."""
    return -np.nanmax(roots.real, axis=1) if roots.size else np.full(count, np.inf)


class StabilitySet:
    """The stability rows of a family of members, normalized at a reference design.

    Parameters
    ----------
    model : StabilityModel
    family : Family
    x_ref : array
        Scaled design where ``ω₀``, the signs and the row scales are taken.
    sigma : float
        Required stability degree (1/s).
    probes : list of arrays
        Scaled designs at which identically-zero coefficients are recognized.

    Attributes
    ----------
    patterns : list of _Pattern
        With their per-member data.
    fixed_unstable : list of int
        Members with a pole no tunable moves at ``Re ≥ 0`` (no controller of the structure
        stabilizes them).
    fixed_max_real : array
        Per member, the largest real part of the fixed poles (``-inf`` if none).
    """

    def __init__(self, model: StabilityModel, family: Family, x_ref: np.ndarray, sigma: float, probes: list):
        self.model, self.family, self.sigma = model, family, float(sigma)
        n = len(family)
        fixed = model.family_data(family, probes)
        self.pv = fixed.pv
        x_ref = np.asarray(x_ref, dtype=float)
        origin_poles = fixed.origin_poles.copy()
        self.patterns: list = []
        self._memo: dict = {}
        ref_degrees = []
        for i, (key, coeffs, dep) in enumerate(model.factors):
            if key == 0 or not dep:
                continue
            here = model.coefficients(i, x_ref, self.pv)
            zero = fixed.probe_zero[i] & (here == 0.0)  # zero at the reference design and every probe
            width = zero.shape[1]
            low = np.where(zero.all(axis=1), 0, np.argmax(~zero, axis=1))
            high = np.where(zero.all(axis=1), 0, width - 1 - np.argmax(~zero[:, ::-1], axis=1))
            origin_poles += low
            for lo_, hi_ in sorted(set(zip(low.tolist(), high.tolist()))):
                members = np.flatnonzero((low == lo_) & (high == hi_))
                if hi_ <= lo_:
                    continue  # a constant (or identically zero) factor: no root that could move
                pat = model.pattern(i, lo_, hi_)
                pat = _Pattern(pat.factor, lo_, hi_, members, pat.fn, pat.jac, pat.hess, pat.raw, pat.n_rows)
                pat.data, degrees = self._data(pat, here[members, lo_:hi_ + 1], members)
                self.patterns.append(pat)
                ref_degrees.append(degrees)
        # The degrees at the reference design come from the roots the scales were taken from.
        self._remember(("degrees", x_ref.tobytes()), ref_degrees)
        # Fixed zeros (and tunable-dependent zeros at the origin) cancel fixed poles, as in the checker.
        origin_zeros = np.zeros(n, dtype=int)
        for k, f in enumerate(model._free_zero_fns):
            zp = fixed.free_zero_probe_zero[k]
            rows = np.flatnonzero(zp[:, 0]) if zp.shape[1] else np.zeros(0, int)
            if not len(rows):
                continue  # no member's constant coefficient vanishes at the probes: no zero at the origin
            # only members whose constant coefficient vanishes at the probes can have a zero at the origin
            vals = np.asarray(mapped(f, len(rows))(x_ref, self.pv[rows].T)).T.reshape(len(rows), -1)
            zero = zp[rows] & (vals == 0.0)
            origin_zeros[rows] += np.where(zero.all(axis=1), 0, np.argmax(~zero, axis=1))
        self.fixed_max_real = fixed.cancelled(origin_poles, origin_zeros)
        self.fixed_unstable = [int(m) for m in np.flatnonzero(self.fixed_max_real >= 0)]

    def _remember(self, key: tuple, value: list) -> list:
        """Keep ``value`` (arrays made read-only) under ``key``; the last few are kept."""
        for v in value:
            v.setflags(write=False)
        if len(self._memo) >= 4:
            self._memo.pop(next(iter(self._memo)))
        self._memo[key] = value
        return value

    def _data(self, pat: _Pattern, coeffs: np.ndarray, members: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per member: parameters, ω₀, sign, σ and the row scales at the reference design; and
        each member's stability degree there (as :meth:`pattern_degrees`)."""
        roots = _roots_ascending(coeffs)
        degrees = _degrees(roots, len(coeffs))
        mags = np.abs(roots)
        with np.errstate(divide="ignore"):
            logm = np.where(np.isfinite(mags) & (mags > 0), np.log(np.where(mags > 0, mags, 1.0)), np.nan)
        w0 = np.exp(np.nanmean(logm, axis=1)) if logm.shape[1] else np.ones(len(coeffs))
        w0 = np.where(np.isfinite(w0) & (w0 > 0), w0, 1.0)
        lead = coeffs[:, -1]
        n = coeffs.shape[1] - 1
        # The sign, times a power of two that brings the scaled leading coefficient near 1 where
        # the Hurwitz determinants (degree up to n − 1 in the coefficients) would leave
        # float64's range: the rows are homogeneous in the coefficients, so this changes no
        # row's sign; elsewhere the rows are left exactly as they were.
        size = np.abs(lead) * w0 ** n
        exponent = np.where(np.isfinite(size) & (size > 0), np.round(np.log2(np.where(size > 0, size, 1.0))), 0.0)
        exponent = np.where(np.abs(exponent) * max(n - 1, 1) > GAUGE_EXPONENT, exponent, 0.0)
        gauge = np.ldexp(1.0, -exponent.astype(int))
        sgn = np.where(lead < 0, -1.0, 1.0) * gauge
        count = len(coeffs)
        r = np.where(np.isfinite(mags), mags, w0[:, None]) / w0[:, None]
        r = np.maximum(r, FLOOR)
        ref = _poly(-r.astype(complex))[:, ::-1].real * (size * gauge)[:, None]  # ascending, scaled s
        raw = mapped(pat.raw, count)
        reference = np.asarray(raw(ref.T, np.zeros((1, count)))).T.reshape(count, pat.n_rows)
        reference = np.where(np.abs(reference) > 0, np.abs(reference), 1.0)
        # Rows positive at the reference design are normalized to 1 there, so that Ipopt's
        # absolute tolerance and ROW_FLOOR are relative to where the design is; the others keep
        # the reference-polynomial scale.
        b = sgn[:, None] * coeffs * w0[:, None] ** np.arange(n + 1)[None, :]
        here = np.asarray(raw(b.T, (self.sigma / w0)[None, :])).T.reshape(count, pat.n_rows)
        used = np.where(here > 0, here, reference)
        pat.physical = used / reference
        return np.column_stack([self.pv[members], w0, sgn, np.full(len(coeffs), self.sigma), used]), degrees

    def values(self, x: np.ndarray, sigma: float | None = None) -> list:
        """Normalized rows per pattern, arrays of shape (members, rows); ≥ 0 is stable with degree σ.

        The arrays are read-only: the last few designs' rows are kept and returned again.
        """
        x = np.asarray(x, dtype=float)
        key = ("values", x.tobytes(), sigma)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        out = []
        for pat in self.patterns:
            d = pat.data.copy()
            if sigma is not None:
                d[:, len(self.model.param_names) + 2] = sigma
            out.append(np.asarray(mapped(pat.fn, len(d))(x, d.T)).T)
        return self._remember(key, out)

    def physical(self, x: np.ndarray) -> list:
        """Rows per pattern on the reference-polynomial scale (1: every root on the negative real
        axis; small: a root pair near the shifted axis), for choosing which members enter the NLP."""
        return [v * pat.physical for v, pat in zip(self.values(x), self.patterns)]

    def worst(self, x: np.ndarray) -> float:
        """Smallest normalized row over every member (≥ 0: stable with degree σ)."""
        vals = self.values(x)
        return float(min((v.min() for v in vals if v.size), default=np.inf))

    def pattern_degrees(self, x: np.ndarray) -> list:
        """Per pattern, each member's minus largest real part of the pattern's roots (1/s).

        Read-only arrays, kept for the last few designs (the reference design's from the roots
        computed for its scales).
        """
        x = np.asarray(x, dtype=float)
        key = ("degrees", x.tobytes())
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        out = []
        for pat in self.patterns:
            c = self.model.coefficients(pat.factor, x, self.pv[pat.members])[:, pat.low:pat.high + 1]
            out.append(_degrees(_roots_ascending(c), len(pat.members)))
        return self._remember(key, out)

    def degree(self, x: np.ndarray) -> float:
        """Stability degree at ``x``: minus the largest real part of any tunable-dependent root (1/s)."""
        return float(min((d.min() for d in self.pattern_degrees(x) if d.size), default=np.inf))

    def degrees(self, xs: np.ndarray) -> np.ndarray:
        """:meth:`degree` at every row of ``xs``, the same numbers, from one evaluation of the
        coefficients and one batch of companion matrices per pattern (the global phase screens
        hundreds of designs; one :meth:`degree` call per design cost 1.4 ms on the paper)."""
        xs = np.atleast_2d(np.asarray(xs, dtype=float))
        out = np.full(len(xs), np.inf)
        for pat in self.patterns:
            m = len(pat.members)
            if not m:
                continue
            pv = self.pv[pat.members]
            f = mapped(self.model._coef_fns[pat.factor], len(xs) * m)
            c = np.asarray(f(np.repeat(xs, m, axis=0).T, np.tile(pv, (len(xs), 1)).T)).T
            c = c.reshape(len(xs) * m, -1)[:, pat.low:pat.high + 1]
            d = _degrees(_roots_ascending(c), len(c)).reshape(len(xs), m)
            out = np.minimum(out, d.min(axis=1))
        return out


def maximize_degree(sset: StabilitySet, x0: np.ndarray, bounds: tuple, cap: float,
                    ipopt: dict | None = None, subset: list | None = None) -> tuple[np.ndarray, float, str]:
    """Maximize the stability degree ``t`` over the scaled tunables: every row of ``b(s − t)`` ≥ 0.

    The start is feasible by construction (``t`` just below the start's own degree, which may
    be negative), so Ipopt only climbs. ``t`` is capped at ``cap``: a degree beyond the one
    required is not worth pursuing. ``subset`` (per pattern, member positions) limits the
    rows to those members; the returned degree is over every member of the set.

    Returns
    -------
    x : array
        The scaled design, clipped to the bounds.
    degree : float
        Its stability degree over the set's members (from the roots, not from Ipopt).
    status : str
        Ipopt's return status.
    """
    n = len(x0)
    z = ca.MX.sym("z", n + 1)
    x, t = z[:n], z[n]
    k = len(sset.model.param_names)
    rows = []
    for j, pat in enumerate(sset.patterns):
        where = np.arange(len(pat.members)) if subset is None else np.asarray(subset[j], dtype=int)
        m = len(where)
        if m == 0:
            continue
        data = ca.DM(pat.data[where].T)
        with_t = ca.vertcat(data[:k + 2, :], ca.repmat(t, 1, m), data[k + 3:, :])
        rows.append(ca.reshape(pat.fn.map(m)(x, with_t), -1, 1))
    deg0 = sset.degree(x0)
    scale = max(abs(deg0), abs(cap), 1e-12)
    t0 = min(deg0 - 1e-3 * scale, cap)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
            "ipopt.max_iter": 300, "ipopt.hessian_approximation": "limited-memory"}
    opts.update({f"ipopt.{a}" if not a.startswith("ipopt.") else a: v for a, v in (ipopt or {}).items()})
    g = ca.vertcat(*rows) if rows else ca.MX(0, 1)
    solver = ca.nlpsol("degree", "ipopt", {"x": z, "f": -t / scale, "g": g}, opts)
    lo, hi = bounds
    sol = solver(x0=np.concatenate([x0, [t0]]), lbx=np.concatenate([lo, [-np.inf]]),
                 ubx=np.concatenate([hi, [cap]]), lbg=ROW_FLOOR, ubg=np.inf)
    xs = np.asarray(sol["x"]).ravel()[:n]
    if not np.all(np.isfinite(xs)):
        xs = np.asarray(x0, dtype=float)
    xs = np.clip(xs, lo, hi)
    return xs, sset.degree(xs), solver.stats().get("return_status", "unknown")
