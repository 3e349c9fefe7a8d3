"""The response kinds' channels in the sampled NLP: CasADi models of one (member, point) sample.

Each channel of a response spec (:meth:`qftopt.kinds.response.ResponseKind.channels`) is a
sample set of the exchange like a frequency spec's: members × points, one row ``value ≥ 0`` per
active sample (the rows of ``lower`` with bound 0). Its model gives the value and its exact
first and second derivatives in the scaled tunables ``x`` (SX), as
:class:`~qftopt.synthesis.nlp.SpecModel` does for ``20·log10|f|``:

- :class:`NicholsModel` (``margins``): the smoothed diamond ``D(L(jω))`` of
  :meth:`qftopt.kinds.margins.Margins.nichols`, from ``L``'s tunable-free parts at ``jω``
  (the data slots of :class:`~qftopt.synthesis.nlp.SpecModel`);
- :class:`StepModel` (``step``): the channel value of
  :meth:`qftopt.kinds.step.Step.channel_value` from the exact step response of the member's
  closed loop at the sample's time. The closed loop is a ratio of polynomials in ``s`` whose
  coefficients are CasADi expressions of ``x`` and the member's parameters
  (:class:`~qftopt.synthesis.nlp_stability.FactoredEvaluator`; a delay is its Padé model of
  :data:`STEP_PADE_ORDER`); with ``s`` scaled by the member's ``ω₀`` (the geometric mean of its
  poles' magnitudes at the reference design) it is a companion-form state space, and
  ``y(t) = [C D]·exp(M ω₀t)·e`` with ``M = [[A, B], [0, 0]]``: a [9/9] Padé approximant of the
  exponential after :attr:`StepModel.squarings` halvings, then as many squarings (the scaled
  argument stays below 1.5, where the [9/9] approximant is accurate to double precision).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from qftopt.errors import SpecError
from qftopt.evaluate.response import transfer_functions
from qftopt.expressions import expr as ex
from qftopt.kinds import kind_of
from qftopt.kinds.margins import DEFAULT_OMEGA
from qftopt.kinds.response import Arithmetic
from qftopt.spec.members import Family
from qftopt.synthesis.nlp import Scaling, SpecModel
from qftopt.synthesis.nlp_stability import FactoredEvaluator, mapped

STEP_PADE_ORDER = 8
"""The Padé order of a delay in the NLP's step responses (the checker's is 12)."""

NICHOLS_DENSITY = 4
"""The margins channel's first grid is this many times as dense as the frequency specs' (a
Nichols curve may enter the diamond between samples; the candidates cost little, and only the
near-active ones enter the NLP)."""

TIME_POINTS = 24
"""Times of a step channel's first samples, evenly spread over its span."""

PADE_THETA = 1.5
"""The largest size of the scaled argument of the [9/9] Padé approximant (Higham's θ₉)."""

SIZE_ROOM = 4.0
"""The exponential's argument may grow this much from the reference design before the
approximant's accuracy is at stake (each doubling costs one squaring)."""

HORIZON_DECAY = 12.0
"""Without a horizon from the entry: this many time constants of the slowest closed-loop pole
of the design members at the reference design (as the checker does)."""

_PADE9 = [17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0, 2162160.0, 110880.0, 3960.0, 90.0,
          1.0]
"""Coefficients of the [9/9] Padé approximant of ``exp`` (Higham, *Functions of Matrices*, §10.3)."""


CASADI = Arithmetic(ca.sqrt, ca.atan2, ca.log10, ca.fabs, ca.if_else)
"""CasADi's :class:`~qftopt.kinds.response.Arithmetic` (symbolic values of the NLP)."""


class NicholsModel(SpecModel):
    """The margins' exclusion-region value ``D(L(jω))`` (dB) of one sample (see the module docstring)."""

    def __init__(self, spec, item, scaling: Scaling):
        self.kind = kind_of(item)
        super().__init__(spec, item, scaling)

    def _value(self, re, im):
        return self.kind.nichols(self.item, re, im, CASADI)

    def sample_value(self, f: np.ndarray) -> np.ndarray:
        return self.kind.nichols(self.item, f.real, f.imag)

    def bound_db(self, omega: np.ndarray) -> np.ndarray:
        """The bound of every sample: 0 (the diamond value must be ≥ 0)."""
        return np.zeros(len(np.atleast_1d(omega)))

    def where(self) -> str:
        return "loop.L"


def _expand(ev: FactoredEvaluator, exps: dict) -> list:
    out = [ca.SX(1)]
    for k, e in sorted(exps.items()):
        for _ in range(e):
            b = ev.polys[k]
            prod = [ca.SX(0)] * (len(out) + len(b) - 1)
            for i, ai in enumerate(out):
                for j, bj in enumerate(b):
                    prod[i + j] = prod[i + j] + ai * bj
            out = prod
    return out


class _PadeEvaluator(FactoredEvaluator):
    """:class:`FactoredEvaluator` with the delays' Padé model of :data:`STEP_PADE_ORDER`."""

    def _pade(self, a):
        import control

        if a.exps != {0: 1}:
            raise ValueError("exp() of something other than -tau*s")
        tau = -a.c
        num, den = control.pade(1.0, STEP_PADE_ORDER)
        num = np.r_[np.zeros(len(den) - len(num)), num][::-1] / den[-1]
        den = np.asarray(den)[::-1] / den[-1]
        keys = []
        for coeffs in (num, den):
            key = len(self.polys)
            self.polys[key] = [ca.SX(float(c)) * tau ** j for j, c in enumerate(coeffs)]
            keys.append(key)
        from qftopt.synthesis.nlp_stability import _Rat

        return _Rat(ca.SX(1), {keys[0]: 1, keys[1]: -1})


def _expm(X, squarings: int):
    """``exp(X)`` of a symbolic square matrix: [9/9] Padé of ``X/2^q``, then ``q`` squarings."""
    n = X.shape[0]
    Y = X / (2.0 ** squarings)
    even = [ca.SX.eye(n), ca.mtimes(Y, Y)]  # I, Y², Y⁴, Y⁶, Y⁸: the odd part is Y times even powers
    even.append(ca.mtimes(even[1], even[1]))
    even.append(ca.mtimes(even[2], even[1]))
    even.append(ca.mtimes(even[2], even[2]))
    U = ca.mtimes(Y, sum((_PADE9[2 * j + 1] * even[j] for j in range(5)), ca.SX.zeros(n, n)))
    V = sum((_PADE9[2 * j] * even[j] for j in range(5)), ca.SX.zeros(n, n))
    E = ca.solve(V - U, V + U)
    for _ in range(squarings):
        E = ca.mtimes(E, E)
    return E


class StepModel:
    """One step channel's value at a (member, time) sample (see the module docstring).

    Parameters
    ----------
    spec : Spec
    item : SpecItem
        A ``step`` spec.
    channel : Channel
    scaling : Scaling
    x_ref : array
        The reference design (scaled): each member's ``ω₀`` and the final value's sign are
        taken there, and the horizon when the entry gives none.
    family : Family
        The members whose time scales set :attr:`squarings`.

    Attributes
    ----------
    item, scaling, spec
    channel : Channel
    horizon : float
        s.
    squarings : int
    f_db, f_db_grad, f_db_hess : casadi.Function
        The value, with its gradient, and its weighted Hessian in ``x`` at one sample (the
        names of :class:`~qftopt.synthesis.nlp.SpecModel`'s functions, which the NLP maps).
    """

    def __init__(self, spec, item, channel, scaling: Scaling, x_ref: np.ndarray, family: Family):
        self.spec, self.item, self.channel, self.scaling = spec, item, channel, scaling
        self.kind = kind_of(item)
        if spec.measured_in(item.expr):
            raise SpecError("a step spec needs a rational model of its expression", f"{item.origin.path}.expr")
        x = ca.SX.sym("x", len(scaling.names))
        used = _parameters_of(spec, item.expr)
        self.param_names = [n for n in spec.parameters if n in used]
        p = ca.SX.sym("p", len(self.param_names))
        ev = _PadeEvaluator(spec, scaling.symbols(x), {n: p[i] for i, n in enumerate(self.param_names)})
        r = ev(item.expr)
        num = [r.c * c for c in _expand(ev, {k: e for k, e in r.exps.items() if e > 0})]
        den = _expand(ev, {k: -e for k, e in r.exps.items() if e < 0})
        if len(num) > len(den):
            raise SpecError(f"the step response needs a proper closed loop; {item.expr_name} has more zeros than "
                            "poles", f"{item.origin.path}.expr")
        self.order = len(den) - 1
        self._coef = ca.Function("step_coefficients", [x, p], [ca.vertcat(*num, *den)])
        self._n_num = len(num)
        self.x_ref = np.asarray(x_ref, dtype=float)
        self.horizon = self._horizon(family)
        channel_span = channel.span if channel.span and channel.span[1] is not None else (0.0, self.horizon)
        self.span = (float(channel_span[0]), float(channel_span[1] if channel_span[1] is not None else self.horizon))
        w0, _ = self.member_scales(family)
        reach = self.horizon + (item.options.get("rise_time", 0.0) if channel.name == "rise" else 0.0)
        size = self._size_bound(family, w0, reach)
        self.squarings = max(0, math.ceil(math.log2(max(SIZE_ROOM * size, 1e-300) / PADE_THETA)))
        d = ca.SX.sym("d", len(self.param_names) + 4)  # p, ω₀, t, envelope(t), sign
        pd, w0s, ts, env, sgn = d[:len(self.param_names)], d[-4], d[-3], d[-2], d[-1]
        coeffs = ca.substitute(ca.vertcat(*num, *den), p, pd)
        nb, nd = self._n_num, self.order + 1
        b = [coeffs[i] for i in range(nb)] + [ca.SX(0)] * (nd - nb)
        a = [coeffs[nb + i] for i in range(nd)]
        final = b[0] / a[0]
        n = self.order
        lead = a[n] * w0s ** n
        ah = [a[i] * w0s ** i / lead for i in range(n + 1)]
        bh = [b[i] * w0s ** i / lead for i in range(n + 1)]
        dff = bh[n]
        M = ca.SX.zeros(n + 1, n + 1)
        for i in range(n - 1):
            M[i, i + 1] = 1.0
        for i in range(n):
            M[n - 1, i] = -ah[i]
        if n:
            M[n - 1, n] = 1.0
        c = ca.vertcat(*[bh[i] - dff * ah[i] for i in range(n)], dff)

        def response(tau):
            return ca.dot(c, _expm(M * tau, self.squarings)[:, n])

        y = response(w0s * ts)
        later = response(w0s * (ts + item.options["rise_time"])) if channel.name == "rise" else ca.SX(0)
        value = self.kind.channel_value(item, channel.name, y, later, final, env, sgn, CASADI)
        tag = f"{item.name}_{channel.name}"
        self.f_db = ca.Function(f"step_{tag}", [x, d], [value])
        self.f_db_grad = ca.Function(f"step_grad_{tag}", [x, d], [value, ca.gradient(value, x)])
        weight = ca.SX.sym("c")
        self.f_db_hess = ca.Function(f"step_hess_{tag}", [x, d, weight], [weight * ca.hessian(value, x)[0]])

    # -- the reference design ------------------------------------------------------------------

    def _coefficients(self, family: Family) -> tuple:
        pv = self.param_values(family)
        out = np.asarray(mapped(self._coef, len(pv))(self.x_ref, pv.T)).T.reshape(len(pv), -1)
        return out[:, :self._n_num], out[:, self._n_num:]

    def member_scales(self, family: Family) -> tuple:
        """Per member at the reference design: ``ω₀`` (rad/s) and the final value's sign."""
        num, den = self._coefficients(family)
        w0 = np.ones(len(den))
        for i, a in enumerate(den):
            roots = np.roots(a[::-1]) if self.order else np.zeros(0)
            mags = np.abs(roots[np.abs(roots) > 0])
            if len(mags):
                w0[i] = float(np.exp(np.mean(np.log(mags))))
        with np.errstate(divide="ignore", invalid="ignore"):
            final = num[:, 0] / den[:, 0]
        sign = np.where(np.nan_to_num(final) < 0, -1.0, 1.0)
        return w0, sign

    def _size_bound(self, family: Family, w0: np.ndarray, reach: float) -> float:
        """The largest ``‖(M ω₀ t)^8‖₁^(1/8)`` over ``family`` at the reference design and
        ``t ≤ reach``: the size of the exponential's argument that the Padé approximant's error
        depends on (Al-Mohy and Higham's ``α₈``, ≤ the norm for the non-normal companion form)."""
        _, den = self._coefficients(family)
        n = self.order
        if not n:
            return 0.0
        scaled = den * w0[:, None] ** np.arange(n + 1)[None, :]
        scaled = scaled / scaled[:, -1:]
        M = np.zeros((len(den), n + 1, n + 1))
        M[:, :n - 1, 1:n] = np.eye(n - 1)
        M[:, n - 1, :n] = -scaled[:, :n]
        M[:, n - 1, n] = 1.0
        X = M * (w0 * reach)[:, None, None]
        X8 = np.linalg.matrix_power(X, 8)
        return float(np.max(np.abs(X8).sum(axis=1).max(axis=1) ** 0.125))

    def _horizon(self, family: Family) -> float:
        h = self.kind.horizon(self.item)
        if h is not None:
            return float(h)
        design = self.scaling.to_design(self.x_ref)
        tf = transfer_functions(self.spec, family, design, {"f": self.item.expr}, pade_order=STEP_PADE_ORDER)["f"]
        with np.errstate(invalid="ignore"):
            real = np.where(np.isnan(tf.poles), -np.inf, tf.poles.real)
        slowest = -np.max(real, axis=1) if real.shape[1] else np.full(len(tf), np.inf)
        slowest = slowest[np.isfinite(slowest) & (slowest > 0)]
        if not len(slowest):
            raise SpecError("give a horizon (s): the closed loop has no pole to take a time scale from",
                            f"{self.item.origin.path}.horizon")
        return float(HORIZON_DECAY / slowest.min())

    def param_values(self, family: Family) -> np.ndarray:
        """Parameter matrix (members × the parameters the expression uses)."""
        if not self.param_names:
            return np.zeros((len(family), 0))
        return np.stack([np.asarray(family.values[n], dtype=float) for n in self.param_names], axis=1)

    # -- what a sample set asks of a model -------------------------------------------------------

    def first_points(self) -> np.ndarray:
        """The channel's first sample times (s)."""
        lo, hi = self.span
        return np.array([lo]) if hi <= lo else np.linspace(lo, hi, TIME_POINTS)

    def data(self, family: Family, t: np.ndarray) -> np.ndarray:
        """Data rows of the samples ``family × t``, member-major: ``[p, ω₀, t, envelope(t), sign]``."""
        pv = self.param_values(family)
        w0, sign = self.member_scales(family)
        t = np.asarray(t, dtype=float)
        env = (self.kind.envelope(self.item, self.channel.name, t) if self.channel.name.endswith("_envelope")
               else np.zeros(len(t)))
        env = np.nan_to_num(env)
        n, m = len(family), len(t)
        return np.column_stack([np.repeat(pv, m, axis=0), np.repeat(w0, m), np.tile(t, n), np.tile(env, n),
                                np.repeat(sign, m)])

    def bound_db(self, t: np.ndarray) -> np.ndarray:
        """The bound of every sample: 0 (the channel's value must be ≥ 0)."""
        return np.zeros(len(np.atleast_1d(t)))

    def where(self) -> str:
        """The key path of the modelled spec, for messages."""
        return f"{self.item.origin.path}.expr"


def nichols_first_points(spec, item, points_per_decade: int) -> np.ndarray:
    """The margins channel's first sample frequencies (rad/s): the spec's ``omega`` grid, else
    one over the other specs' ranges (or :data:`~qftopt.kinds.margins.DEFAULT_OMEGA`)."""
    points_per_decade *= NICHOLS_DENSITY
    if item.omega is not None:
        return item.omega.grid(points_per_decade)
    from qftopt.spec.format import log_grid

    ranges = [it.omega for it in spec.specs if it.omega is not None]
    lo = min((r.min for r in ranges), default=DEFAULT_OMEGA[0])
    hi = max((r.max for r in ranges), default=DEFAULT_OMEGA[1])
    return log_grid(lo, hi, points_per_decade)


def _parameters_of(spec, node) -> set:
    out, stack, seen = set(), [node], set()
    while stack:
        nd = stack.pop()
        for name in ex.names(nd):
            if name in spec.blocks:
                if name not in seen:
                    seen.add(name)
                    stack.append(spec.blocks[name])
            else:
                out.add(name)
    return out


def channel_models(spec, scaling: Scaling, x_ref: np.ndarray, family: Family, points_per_decade: int) -> list:
    """The NLP channels of every response spec: ``(response index, channel name, model, first points)``.

    Parameters
    ----------
    spec : Spec
    scaling : Scaling
    x_ref : array
        The reference design (scaled), for the step models' time scales.
    family : Family
        The first sampled members.
    points_per_decade : int
        The margins channel's first grid density.

    Returns
    -------
    list of tuple
    """
    out = []
    for j, item in enumerate(spec.responses):
        kind = kind_of(item)
        for channel in kind.channels(item):
            if channel.domain == "frequency":
                out.append((j, channel.name, NicholsModel(spec, item, scaling),
                            nichols_first_points(spec, item, points_per_decade)))
            else:
                model = StepModel(spec, item, channel, scaling, x_ref, family)
                out.append((j, channel.name, model, model.first_points()))
    return out
