"""Transcription of the sampled QFT problem into a CasADi NLP.

Only the controller parts of a spec expression depend on the tunables. :class:`SpecModel`
splits each expression into *data slots* (maximal sub-expressions free of tunables, e.g.
``G1``, ``G2`` or ``s``; numbers at each (member, frequency) sample, computed by the numpy
evaluator) and a symbolic remainder built with CasADi in real/imaginary pairs (CasADi has no
complex type). The constraint of one sample is a ``casadi.Function`` of the scaled decision
variables and that sample's data row, and is ``map``-ped over the samples.

Constraints are in the checker's dB sense: ``20log10|f| − 20log10|B| ≤ 0`` for upper bounds,
the reverse for lower bounds, and for a tracking spread epigraph variables per frequency,
``lo_ω ≤ 20log10|f_m| ≤ hi_ω`` for every member and ``hi_ω − lo_ω ≤ allowed_ω``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from qftopt.expressions import expr as ex
from qftopt.errors import SpecError
from qftopt.spec.members import Family
from qftopt.evaluate.response import allowed_db, db, frequency_response, responses_at_designs
from qftopt.kinds import kind_of
from qftopt.spec.format import Spec, SpecItem
from qftopt.synthesis.nlp_stability import mapped


class _PairOps(ex.Ops):
    """Complex arithmetic on (re, im) pairs of CasADi expressions."""

    def const(self, value):
        return (value, 0.0)

    def add(self, a, b):
        return (a[0] + b[0], a[1] + b[1])

    def sub(self, a, b):
        return (a[0] - b[0], a[1] - b[1])

    def mul(self, a, b):
        return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])

    def div(self, a, b):
        den = b[0] * b[0] + b[1] * b[1]
        return ((a[0] * b[0] + a[1] * b[1]) / den, (a[1] * b[0] - a[0] * b[1]) / den)

    def neg(self, a):
        return (-a[0], -a[1])


PAIR = _PairOps()


class Scaling:
    """Map between tunable values (SI) and the scaled decision vector Ipopt sees.

    ``value = scale·x`` (or ``10**x`` for a ``log`` tunable), for the free tunables only.
    """

    def __init__(self, spec: Spec):
        self.spec = spec
        self.names = spec.free_tunables
        self.tunables = [spec.tunables[n] for n in self.names]

    def to_x(self, design: dict) -> np.ndarray:
        """Scaled vector of a design."""
        return np.array([np.log10(design[t.name]) if t.log else design[t.name] / t.scale for t in self.tunables])

    def to_design(self, x) -> dict:
        """Complete design (fixed tunables included) of a scaled vector."""
        x = np.asarray(x, dtype=float).ravel()
        out = {}
        free = dict(zip(self.names, x))
        for name, t in self.spec.tunables.items():
            if t.fixed is not None:
                out[name] = t.fixed
            else:
                v = 10.0 ** free[name] if t.log else free[name] * t.scale
                out[name] = float(min(max(v, t.min), t.max))
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the scaled vector."""
        lo = [np.log10(t.min) if t.log else t.min / t.scale for t in self.tunables]
        hi = [np.log10(t.max) if t.log else t.max / t.scale for t in self.tunables]
        return np.array(lo), np.array(hi)

    def symbols(self, x) -> dict:
        """Tunable name → CasADi expression (fixed tunables as constants)."""
        out = {}
        for name, t in self.spec.tunables.items():
            if t.fixed is not None:
                out[name] = t.fixed
            else:
                xi = x[self.names.index(name)]
                out[name] = 10.0 ** xi if t.log else t.scale * xi
        return out


class SpecModel:
    """One spec expression split into numeric data slots and a CasADi remainder.

    Attributes
    ----------
    item : SpecItem
    slots : list of Node
        The tunable-free sub-expressions, evaluated numerically per sample.
    f_db : casadi.Function
        ``f_db(x, d) → 20log10|f|`` for one sample, ``d`` = [re, im of each slot].
    f_db_grad : casadi.Function
        ``f_db_grad(x, d) → (20log10|f|, its gradient in x)``, exact (SX).
    f_db_hess : casadi.Function
        ``f_db_hess(x, d, c) → c·∇²ₓ 20log10|f|``, exact (SX); mapped with the output summed, it
        gives a weighted sum of per-sample Hessians (the Hessian of the Lagrangian).
    """

    def __init__(self, spec: Spec, item: SpecItem, scaling: Scaling):
        self.spec, self.item, self.scaling = spec, item, scaling
        self.slots: list = []
        self._slot_index: dict = {}
        self._depends: dict = {}
        x = ca.SX.sym("x", len(scaling.names))
        self._tunables = scaling.symbols(x)
        self._collect(item.expr, set())
        self._d = ca.SX.sym("d", 2 * len(self.slots))
        self._memo = {}
        re, im = self._build(item.expr)
        value = self._value(re, im)
        self.f_db = ca.Function(f"f_db_{item.name}", [x, self._d], [value])
        self.f_db_grad = ca.Function(f"f_db_grad_{item.name}", [x, self._d], [value, ca.gradient(value, x)])
        weight = ca.SX.sym("c")
        self.f_db_hess = ca.Function(f"f_db_hess_{item.name}", [x, self._d, weight],
                                     [weight * ca.hessian(value, x)[0]])

    def _value(self, re, im):
        """The sample's value from the expression's real and imaginary parts: ``20·log10|f|``."""
        return 10.0 * ca.log10(re * re + im * im)

    def sample_value(self, f: np.ndarray) -> np.ndarray:
        """:meth:`_value` of complex values ``f`` (numpy)."""
        return db(f)

    def depends(self, node) -> bool:
        """Whether a sub-expression depends on any tunable (memoized per block)."""
        if isinstance(node, ex.Num):
            return False
        if isinstance(node, ex.Name):
            if node.id in self.spec.tunables:
                return True
            if node.id in self.spec.blocks:
                if node.id not in self._depends:
                    self._depends[node.id] = self.depends(self.spec.blocks[node.id])
                return self._depends[node.id]
            return False
        if isinstance(node, ex.Bin):
            return self.depends(node.left) or self.depends(node.right)
        if isinstance(node, ex.Neg):
            return self.depends(node.operand)
        if isinstance(node, ex.Exp):
            return self.depends(node.argument)
        return self.depends(node.base)

    def _collect(self, node, seen: set) -> None:
        """Register the data slots of an expression, in evaluation order."""
        if not self.depends(node):
            key = ex.to_text(node)
            if key not in self._slot_index:
                self._slot_index[key] = len(self.slots)
                self.slots.append(node)
        elif isinstance(node, ex.Name):
            if node.id in self.spec.blocks and node.id not in seen:
                seen.add(node.id)
                self._collect(self.spec.blocks[node.id], seen)
        elif isinstance(node, ex.Bin):
            self._collect(node.left, seen)
            self._collect(node.right, seen)
        elif isinstance(node, ex.Neg):
            self._collect(node.operand, seen)
        elif isinstance(node, ex.Pow):
            self._collect(node.base, seen)

    def _slot(self, node):
        i = self._slot_index[ex.to_text(node)]
        return (self._d[2 * i], self._d[2 * i + 1])

    def _build(self, node):
        if not self.depends(node):
            return self._slot(node)
        if isinstance(node, ex.Name):
            if node.id in self.spec.tunables:
                return (self._tunables[node.id], 0.0)
            if node.id not in self._memo:
                self._memo[node.id] = self._build(self.spec.blocks[node.id])
            return self._memo[node.id]
        if isinstance(node, ex.Neg):
            return PAIR.neg(self._build(node.operand))
        if isinstance(node, ex.Pow):
            return PAIR.power(self._build(node.base), node.exponent)
        a, b = self._build(node.left), self._build(node.right)
        return {"+": PAIR.add, "-": PAIR.sub, "*": PAIR.mul, "/": PAIR.div}[node.op](a, b)

    def data(self, family: Family, omega: np.ndarray) -> np.ndarray:
        """Data rows of the samples ``family × omega``, shape ``(members·frequencies, 2·slots)``.

        Row order is member-major: row ``i·len(omega) + j`` is member ``i`` at ``omega[j]``.
        """
        nodes = {str(i): node for i, node in enumerate(self.slots)}
        values = frequency_response(self.spec, family, {}, nodes, omega)
        bad = np.zeros(len(family) * len(omega), dtype=bool)
        for v in values.values():
            bad |= ~np.isfinite(v.reshape(-1))
        if bad.any():
            # A plant part is infinite at a sample (a jw-axis pole exactly on the grid): evaluate
            # those samples a hair off the axis frequency instead; the checker judges the exact point.
            shifted = frequency_response(self.spec, family, {}, nodes, omega * (1 + 1e-7))
            for k in values:
                v = values[k].reshape(-1)
                v[bad] = shifted[k].reshape(-1)[bad]
                values[k] = v.reshape(len(family), len(omega))
        cols = []
        for i in range(len(self.slots)):
            v = values[str(i)].reshape(-1)
            if not np.all(np.isfinite(v)):
                raise SpecError(f"the plant part {ex.to_text(self.slots[i])} is not finite at a sampled "
                                "point (division by zero?)", self.where())
            cols += [v.real, v.imag]
        return np.stack(cols, axis=1) if cols else np.zeros((len(family) * len(omega), 0))

    def where(self) -> str:
        """The key path of the modelled expression, for messages."""
        return f"specs[{self.spec.specs.index(self.item)}].expr"

    def bound_db(self, omega: np.ndarray) -> np.ndarray:
        """The allowed level (dB) of the item's kind at ``omega``: ``20log10|B|``, or the allowed spread."""
        return allowed_db(self.spec, self.item, omega)


MEMO_DESIGNS = 3
"""Designs whose sample values a :class:`SampleSet` keeps."""


@dataclass
class SampleSet:
    """The samples of one spec: members × frequencies, with their data rows.

    Attributes
    ----------
    model : SpecModel
    omega : array
        Frequencies, rad/s.
    n_members : int
    data : array, shape (n_members·len(omega), 2·slots)
    bound : array, shape (len(omega),)
        Bound (dB) or allowed spread (dB) per frequency.
    """

    model: SpecModel
    omega: np.ndarray
    n_members: int
    data: np.ndarray
    bound: np.ndarray

    family: Family | None = None
    _memo: dict = field(default_factory=dict, repr=False)
    _constants: dict = field(default_factory=dict, repr=False)

    def values_db(self, x: np.ndarray) -> np.ndarray:
        """``20log10|f|`` of every sample at the scaled design ``x``, shape (members, frequencies).

        Candidate screening evaluates many samples at one design; the numpy evaluator does that
        several times faster than a mapped CasADi function (the NLP itself uses CasADi). The
        values at the last :data:`MEMO_DESIGNS` designs are kept: a local solve asks again at its
        start and at each solution. The parts of the expression free of tunables (the plant) are
        evaluated at the first design only (``frequency_response``'s ``constants``).
        """
        key = np.asarray(x, dtype=float).tobytes()
        hit = self._memo.pop(key, None)
        if hit is not None:
            self._memo[key] = hit  # most recently used last
            return hit
        model = self.model
        if self.family is None:
            out = np.asarray(mapped(model.f_db, len(self.data))(x, self.data.T))
            out = out.reshape(self.n_members, len(self.omega))
        else:
            design = model.scaling.to_design(x)
            f = frequency_response(model.spec, self.family, design, {"f": model.item.expr}, self.omega,
                                   constants=self._constants)["f"]
            out = model.sample_value(f)
        if len(self._memo) >= MEMO_DESIGNS:
            self._memo.pop(next(iter(self._memo)))
        self._memo[key] = out
        return out

    def values_db_many(self, xs: np.ndarray) -> np.ndarray:
        """:meth:`values_db` at every row of ``xs`` (the same numbers), shape (designs, members,
        frequencies), in one evaluation of the expression (:func:`responses_at_designs`); the
        designs are not kept."""
        xs = np.atleast_2d(np.asarray(xs, dtype=float))
        if self.family is None:
            return np.stack([self.values_db(x) for x in xs])
        designs = [self.model.scaling.to_design(x) for x in xs]
        return db(responses_at_designs(self.model.spec, self.family, designs, self.model.item.expr, self.omega))

    def margins(self, x: np.ndarray) -> np.ndarray:
        """Margins (dB) per sample (a bound) or per frequency (a spread): the kind's
        :meth:`~qftopt.kinds.base.Kind.sample_margins`."""
        return kind_of(self.model.item).sample_margins(self.bound, self.values_db(x))


def worst_margins(sets: list, xs: np.ndarray) -> np.ndarray:
    """Per row of ``xs``, the smallest margin (dB) over every sample of ``sets``: the same
    numbers as ``min(np.min(ss.margins(x)) for ss in sets)`` one design at a time."""
    xs = np.atleast_2d(np.asarray(xs, dtype=float))
    out = None
    for ss in sets:
        kind = kind_of(ss.model.item)
        least = np.array([np.min(kind.sample_margins(ss.bound, v)) for v in ss.values_db_many(xs)])
        # Python's min over the sets, as one design at a time: a later nan does not replace a number
        out = least if out is None else np.where(least < out, least, out)
    return np.full(len(xs), np.inf) if out is None else out
