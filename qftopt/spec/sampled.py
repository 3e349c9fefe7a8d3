"""The sampled loop: ``sampling_time``, the hold, and each controller's discretization map.

A spec with ``sampling_time: T`` describes a digital loop: a zero-order hold at the plant input,
a sampler at every measured output, and controllers that run as difference equations. Its
closed-loop elements are derived here, exactly, once, when the spec is loaded, and every stage
(the checker, the optimizer, the exports) consumes them.

**The derivation.** Each spec expression (and ``loop.L``) is written as a rational function of
its *controller symbols*: the controller blocks (blocks of tunables and ``s`` or ``z`` only) and
tunables written outside them. With the plant blocks, parameters and ``s`` as opaque symbols
(sympy), ``f = N/D``; dividing both by ``D₀``, the part of ``D`` free of controllers, gives

    f = (U + Σ_α c^α·N_α) / (1 + Σ_β c^β·D_β)

where every product of controllers ``c^α`` is followed by one hold and a plant path ``N_α`` (or
``D_β``) to a sampler, and ``U`` holds the paths from an input outside the loop (a disturbance)
that pass no controller: they stay continuous, evaluated at ``s = jω``. Each held path is
replaced by its exact zero-order-hold equivalent, member by member
(:mod:`qftopt.evaluate.hold`), times ``z^{-d}`` for a computation delay of ``d`` samples; each
controller by its discretization. Everything that passes the hold is then a rational function
of ``w = (2/T)(z − 1)/(z + 1)`` (the w-plane), evaluated on the unit circle ``z = e^{jωT}``,
``w = j·(2/T)·tan(ωT/2)``, and stable exactly when every closed-loop root has ``Re w < 0``
(``|z| < 1``).

**The discretization maps** of a controller block (its ``s`` written in ``w``):

- ``tustin``: ``s = (2/T)(z − 1)/(z + 1)``, so ``C_d(z) = C(w)``: the block itself in ``w``;
- ``prewarp: w₀``: ``s = (w₀/tan(w₀T/2))·(z − 1)/(z + 1)``, so ``C_d = C(α·w)`` with
  ``α = (w₀T/2)/tan(w₀T/2)`` (the continuous and the discrete controller agree at ``w₀``);
- a block in ``z`` (``structure: z_gain_zero_pole``, ``z_pi``, or a hand-written block using the
  reserved name ``z``): already discrete, ``z = (1 + wT/2)/(1 − wT/2)``. A block in ``z`` without
  tunables is a fixed discrete element: ``V: z/z``, a discrete unit, puts a disturbance added to
  the controller's output (in discrete time) through the hold, where a path without a
  controller is otherwise continuous.

The synthetic names of the rewritten expressions (:data:`W`, the held and continuous paths)
are not identifiers a spec can use; the evaluators (:mod:`qftopt.evaluate.discrete`) give them
their values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from qftopt.errors import SpecError, typename
from qftopt.expressions import expr as ex

KEYS = ("sampling_time", "computation_delay", "discretization")
"""Top-level keys of a sampled spec."""

METHODS = ("tustin", "prewarp", "zoh", "matched")
"""Discretization maps a controller entry may name (``prewarp`` as ``{prewarp: w₀}``)."""

SUPPORTED = ("tustin", "prewarp")
"""The maps implemented in every stage (``zoh`` and ``matched`` are refused with the key path)."""

Z = "z"
"""The shift operator's reserved name in the blocks of a sampled spec."""

W = "w·"
"""The w-plane variable of the rewritten expressions."""

HELD = "hold·"
"""Prefix of the held paths (a hold, a plant path, a sampler) of the rewritten expressions."""

CONTINUOUS = "continuous·"
"""Prefix of the continuous paths (from an input outside the loop, through no controller)."""


@dataclass(frozen=True)
class Discretization:
    """How one controller block is implemented.

    Attributes
    ----------
    method : str
        ``tustin``, ``prewarp`` or ``z`` (a block written in ``z``: no map).
    frequency : float or None
        The prewarp frequency ``w₀`` (rad/s).
    """

    method: str
    frequency: float | None = None

    def describe(self) -> str:
        """The map in words (``tustin``, ``prewarp at 10 rad/s``, ``written in z``)."""
        if self.method == "prewarp":
            return f"prewarp at {self.frequency:g} rad/s"
        return "written in z" if self.method == "z" else self.method


@dataclass
class SampledLoop:
    """The sampled loop of a spec, derived once at load time.

    Attributes
    ----------
    sampling_time : float
        ``T`` (s).
    computation_delay : int
        Whole samples from the sampling instant to the controller's output.
    controllers : dict
        Controller block name → :class:`Discretization`.
    controller_w : dict
        Controller block name → its discrete form as an expression in :data:`W`.
    held : dict
        Held path name → its continuous plant path (an expression of plant blocks, parameters
        and ``s``) from the hold to a sampler.
    continuous : dict
        Continuous path name → its expression, evaluated at ``s = jω``.
    exprs : dict
        The rewritten expression of each spec expression (by ``expr_name``) and of ``loop.L``
        (key ``"loop.L"``), in controllers, :data:`W`, held and continuous paths.
    characteristic : dict
        By ``expr_name``: a rational function of ``w`` whose poles are that expression's
        closed-loop poles (the expression itself when it has no continuous path, else
        ``1/(1 + Σ c^β·D_β)``).
    measured : dict
        Held path name → whether its measured data are the sampled response (``True``: hold
        and sampler included) or the continuous one (``False``: the hold is applied), for the
        held paths through a measured block.
    cache : dict
        Numeric forms of the held paths per member (:mod:`qftopt.evaluate.discrete`).
    """

    sampling_time: float
    computation_delay: int
    controllers: dict
    controller_w: dict
    held: dict
    continuous: dict
    exprs: dict
    characteristic: dict
    measured: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def nyquist(self) -> float:
        """``π/T`` (rad/s): the specs' frequencies lie below it."""
        return math.pi / self.sampling_time

    @property
    def leaves(self) -> set:
        """Every synthetic name the rewritten expressions use."""
        return {W} | set(self.held) | set(self.continuous)


# --------------------------------------------------------------------------- settings


def sampling_time(data: Mapping) -> float | None:
    """The validated ``sampling_time`` (s) of a spec mapping, ``None`` if it has none."""
    if "sampling_time" not in data:
        for key in ("computation_delay", "discretization"):
            if key in data:
                raise SpecError(f"{key} needs sampling_time (the loop is continuous without it)", key)
        return None
    T = _number(data["sampling_time"], "sampling_time")
    if not (math.isfinite(T) and T > 0):
        raise SpecError(f"expected a sampling time > 0 s, got {T:g}", "sampling_time")
    return T


def _number(value: Any, path: str) -> float:
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict)):
        raise SpecError(f"expected a number, got {typename(value)}", path)
    return ex.constant_value(value, path)


def computation_delay(data: Mapping) -> int:
    """The validated ``computation_delay`` (whole samples, default 0)."""
    value = data.get("computation_delay", 0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or not 0 <= value <= 8:
        raise SpecError(f"expected a whole number of samples from 0 to 8, got {value!r}", "computation_delay")
    return int(value)


def read_discretization(value: Any, path: str, T: float) -> Discretization:
    """A discretization map as written: ``tustin``, ``{prewarp: w₀}`` (``zoh`` and ``matched`` refused).

    Raises
    ------
    SpecError
        With ``path`` for an unknown map, a prewarp frequency not in ``(0, π/T)``, or a map
        the stages do not implement.
    """
    if isinstance(value, Mapping):
        if list(value) != ["prewarp"]:
            raise SpecError(f"expected tustin or {{prewarp: w0}} (rad/s), got {dict(value)!r}", path)
        w0 = _number(value["prewarp"], f"{path}.prewarp")
        if not 0 < w0 < math.pi / T:
            raise SpecError(f"the prewarp frequency must lie in (0, π/T) = (0, {math.pi / T:.6g}) rad/s, got {w0:g}",
                            f"{path}.prewarp")
        return Discretization("prewarp", w0)
    if value == "prewarp":
        raise SpecError("give the prewarp frequency: {prewarp: w0} (rad/s)", path)
    if value not in METHODS:
        raise SpecError(f"expected one of tustin, zoh, matched or {{prewarp: w0}}, got {value!r}", path)
    if value not in SUPPORTED:
        raise SpecError(f"the {value} map is not implemented for a designed controller (its coefficients are "
                        "transcendental in the tunables); use tustin or {prewarp: w0}, or write the controller "
                        "in z (structure: z_gain_zero_pole or z_pi)", path)
    return Discretization(value)


# --------------------------------------------------------------------------- derivation


def apply(spec, data: Mapping):
    """The spec with its sampled loop derived and its expressions rewritten (in place).

    Parameters
    ----------
    spec : Spec
        Loaded as a continuous spec (blocks in ``s``, ``z`` allowed in controller blocks).
    data : mapping
        The spec as written (``sampling_time``, ``discretization``, the controller entries).

    Returns
    -------
    Spec
        ``spec`` with :attr:`Spec.sampled` set, its items' expressions and ``loop.L`` rewritten.

    Raises
    ------
    SpecError
        A spec range reaching ``π/T``, a plant or a tunable where a sampled loop has none, an
        expression that is not a closed loop of the sampled loop.
    """
    from dataclasses import replace

    T = sampling_time(data)
    delay = computation_delay(data)
    for item in spec.responses:
        raise SpecError(f"the {item.kind} kind is judged on a continuous loop's crossings or step response; a sampled "
                        "loop (sampling_time) takes the frequency-response kinds only", f"{item.origin.path}.kind")
    _check_ranges(spec, T)
    controllers = _controllers(spec, data, T)
    controller_w = {name: _discretized(spec, name, controllers, T) for name in controllers}
    derivation = _Derivation(spec, controllers, controller_w)
    for item in spec.specs:
        if item.expr is not None and item.expr_name not in derivation.exprs:
            derivation.rewrite(item.expr_name, item.expr, f"{item.origin.path}.expr")
    if "L" in spec.loop:
        derivation.rewrite("loop.L", spec.loop["L"], "loop.L")
    spec.sampled = SampledLoop(T, delay, controllers, controller_w, derivation.held, derivation.continuous,
                               derivation.exprs, derivation.characteristic,
                               _measured_paths(spec, derivation.held, derivation.continuous))
    spec.specs = [replace(item, expr=derivation.exprs[item.expr_name]) if item.expr is not None else item
                  for item in spec.specs]
    if "L" in spec.loop:
        spec.loop = {**spec.loop, "L": derivation.exprs["loop.L"]}
    return spec


def derive(spec, node, path: str = "expr"):
    """The rewritten form of another expression of a sampled spec (its closed-loop poles' form),
    its new held and continuous paths added to :attr:`Spec.sampled`.

    Returns
    -------
    (expression, characteristic)
        As :attr:`SampledLoop.exprs` and :attr:`SampledLoop.characteristic` hold them.
    """
    loop = spec.sampled
    derivation = _Derivation(spec, loop.controllers, loop.controller_w)
    derivation.held, derivation.continuous = dict(loop.held), dict(loop.continuous)
    derivation._held_text = {ex.to_text(v): k for k, v in loop.held.items()}
    derivation._continuous_text = {ex.to_text(v): k for k, v in loop.continuous.items()}
    key = f"derived:{len(loop.exprs)}"
    derivation.rewrite(key, node, path)
    new = set(derivation.held) - set(loop.held)
    loop.held.update(derivation.held)
    loop.continuous.update(derivation.continuous)
    loop.measured.update({k: v for k, v in _measured_paths(spec, derivation.held, {}).items() if k in new})
    if new:
        loop.cache.clear()   # the stores hold every held path of a member at once
    return derivation.exprs[key], derivation.characteristic[key]


def check_measured(spec, sampled_spec: bool) -> None:
    """A measured block says ``sampled: true|false`` exactly when the spec is sampled.

    Raises
    ------
    SpecError
        ``blocks.<name>.sampled`` missing in a sampled spec, or given in a continuous one.
    """
    for name, block in spec.measured.items():
        if sampled_spec and block.sampled is None:
            raise SpecError("say whether the data are the sampled plant's response, hold and sampler included "
                            "(sampled: true), or its continuous response, to which the hold is applied "
                            "(sampled: false)", f"blocks.{name}.sampled")
        if not sampled_spec and block.sampled is not None:
            raise SpecError("sampled: says how measured data are sampled; it needs sampling_time",
                            f"blocks.{name}.sampled")


def _measured_paths(spec, held: dict, continuous: dict) -> dict:
    """Held path → its data's ``sampled`` flag, for the paths through measured blocks (checked:
    sampled data are a whole path, up to constant factors; they never stand in a continuous path)."""
    out = {}
    for name, node in held.items():
        blocks = sorted(ex.reachable_names(node, spec.blocks) & set(spec.measured))
        if not blocks:
            continue
        flags = {spec.measured[b].sampled for b in blocks}
        if flags == {True}:
            rest = ex.reachable_names(node, spec.blocks) - set(blocks)
            dynamic = "s" in rest or any("s" in ex.reachable_names(spec.blocks[b], spec.blocks) for b in rest if b in spec.blocks)
            if len(blocks) > 1 or dynamic:
                raise SpecError(f"the sampled data of {', '.join(blocks)} are the response of a whole path from "
                                f"the hold to a sampler, but the path {ex.to_text(node)} has more dynamics; measure "
                                "that path, or give the continuous response (sampled: false)",
                                f"blocks.{blocks[0]}.sampled")
        elif len(flags) > 1:
            raise SpecError(f"the path {ex.to_text(node)} holds sampled and continuous data", f"blocks.{blocks[0]}.sampled")
        out[name] = flags == {True}
    for node in continuous.values():
        for b in sorted(ex.reachable_names(node, spec.blocks) & set(spec.measured)):
            if spec.measured[b].sampled:
                raise SpecError(f"{b} is measured as a sampled response, but it stands in a path that no "
                                "controller drives (continuous at s = jω)", f"blocks.{b}.sampled")
    return out


def _check_ranges(spec, T: float) -> None:
    """Every spec frequency below the Nyquist frequency ``π/T``."""
    nyquist = math.pi / T
    for item in spec.specs:
        if item.omega is None:
            continue
        path = item.origin.path
        if item.omega.max >= nyquist:
            key = "omega" if item.omega.values is not None else "omega.max"
            raise SpecError(f"{item.omega.max:g} rad/s is at or above the Nyquist frequency π/T = {nyquist:.6g} rad/s "
                            f"of sampling_time {T:g} s: a sampled loop repeats itself above it; give a range "
                            f"below {nyquist:.6g} rad/s", f"{path}.{key}")


def _controllers(spec, data: Mapping, T: float) -> dict:
    """Controller block → its discretization: the ``controller:`` entry's map, else the top-level
    ``discretization`` (default ``tustin``); ``z`` for a block written in ``z``."""
    top = read_discretization(data["discretization"], "discretization", T) if "discretization" in data \
        else Discretization("tustin")
    entries = {}
    for i, entry in enumerate(data.get("controller") or []):
        if isinstance(entry, Mapping) and "discretization" in entry:
            entries[entry.get("name")] = read_discretization(entry["discretization"], f"controller[{i}].discretization", T)
    out = {}
    for name in spec.blocks:
        names = ex.reachable_names(spec.blocks[name], spec.blocks)
        if not names & (set(spec.tunables) | {Z}) and name not in entries:
            continue
        if names & (set(spec.parameters) | set(spec.measured)):
            if name in entries:
                raise SpecError(f"the controller {name!r} depends on plant parameters "
                                f"{sorted(names & set(spec.parameters))}; a discretized controller holds tunables "
                                "and s only", f"blocks.{name}")
            continue
        if Z in names:
            if "s" in names:
                raise SpecError(f"the controller {name!r} mixes s and z; write a controller in one of them",
                                f"blocks.{name}")
            if name in entries:
                raise SpecError(f"the controller {name!r} is written in z: it is discrete already and takes no "
                                "discretization", f"{_entry_path(data, name)}.discretization")
            out[name] = Discretization("z")
        else:
            out[name] = entries.get(name, top)
    return out


def _entry_path(data: Mapping, name: str) -> str:
    for i, entry in enumerate(data.get("controller") or []):
        if isinstance(entry, Mapping) and entry.get("name") == name:
            return f"controller[{i}]"
    return f"blocks.{name}"


def _discretized(spec, name: str, controllers: dict, T: float):
    """A controller block in :data:`W`: its own ``s`` mapped by its discretization, ``z`` written in
    ``w``, the controller blocks it names discretized by their own maps."""
    d = controllers[name]
    w = ex.Name(W)
    if d.method == "prewarp":
        s_in_w = ex.Bin("*", ex.Num((d.frequency * T / 2) / math.tan(d.frequency * T / 2)), w)
    else:
        s_in_w = w
    half = ex.Bin("*", w, ex.Num(T / 2))
    z_in_w = ex.Bin("/", ex.Bin("+", ex.Num(1.0), half), ex.Bin("-", ex.Num(1.0), half))
    definitions = {"s": s_in_w, Z: z_in_w}
    for child in ex.names(spec.blocks[name]) & set(controllers):
        definitions[child] = _discretized(spec, child, controllers, T)
    return _substitute_once(spec.blocks[name], definitions)


def _substitute_once(node, definitions: Mapping):
    """``node`` with names replaced by their definitions (not substituted again)."""
    if isinstance(node, ex.Name):
        return definitions.get(node.id, node)
    if isinstance(node, ex.Bin):
        return ex.Bin(node.op, _substitute_once(node.left, definitions), _substitute_once(node.right, definitions))
    if isinstance(node, ex.Neg):
        return ex.Neg(_substitute_once(node.operand, definitions))
    if isinstance(node, ex.Pow):
        return ex.Pow(_substitute_once(node.base, definitions), node.exponent)
    if isinstance(node, ex.Exp):
        return ex.Exp(_substitute_once(node.argument, definitions))
    return node


def _sum(terms: list):
    out = terms[0]
    for t in terms[1:]:
        out = ex.Bin("+", out, t)
    return out


def _product(factors: list):
    out = factors[0]
    for f in factors[1:]:
        out = ex.Bin("*", out, f)
    return out


class _Derivation:
    """Rewrites expressions of the spec into the sampled loop's elements (sympy)."""

    def __init__(self, spec, controllers: dict, controller_w: dict):
        import sympy

        self.sp = sympy
        self.spec, self.controllers, self.controller_w = spec, controllers, controller_w
        self.held: dict = {}
        self.continuous: dict = {}
        self.exprs: dict = {}
        self.characteristic: dict = {}
        self._held_text: dict = {}
        self._continuous_text: dict = {}
        self._opaque: dict = {}          # sympy symbol name → the tree it stands for
        self._symbols: dict = {}

    def symbol(self, name: str, tree):
        if name not in self._symbols:
            self._symbols[name] = self.sp.Symbol(name)
            self._opaque[name] = tree
        return self._symbols[name]

    def to_sympy(self, node, path: str):
        sp, spec = self.sp, self.spec
        if isinstance(node, ex.Num):
            v = node.value
            return sp.Integer(int(v)) if v == int(v) and abs(v) < 2 ** 53 else sp.Rational(v)
        if isinstance(node, ex.Name):
            name = node.id
            if name == Z:
                raise SpecError("z (the shift operator) may appear in controller blocks only", path)
            if name in self.controllers or name in spec.tunables:
                return self.symbol(f"c:{name}", node)
            if name in spec.blocks:
                if ex.reachable_names(spec.blocks[name], spec.blocks) & set(spec.tunables):   # a mixed block: controllers and plant
                    return self.to_sympy(spec.blocks[name], path)
            return self.symbol(f"p:{name}", node)
        if isinstance(node, ex.Neg):
            return -self.to_sympy(node.operand, path)
        if isinstance(node, ex.Pow):
            return self.to_sympy(node.base, path) ** node.exponent
        if isinstance(node, ex.Exp):
            return self.symbol(f"e:{ex.to_text(node)}", node)
        a, b = self.to_sympy(node.left, path), self.to_sympy(node.right, path)
        return {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[node.op]

    def rewrite(self, key: str, node, path: str) -> None:
        sp = self.sp
        f = sp.together(self.to_sympy(node, path))
        num, den = sp.fraction(sp.cancel(f))
        gens = sorted((s for s in (num.free_symbols | den.free_symbols) if s.name.startswith("c:")), key=lambda s: s.name)
        pn = sp.Poly(sp.expand(num), *gens) if gens else None
        pd = sp.Poly(sp.expand(den), *gens) if gens else None
        d0 = (pd.as_expr().subs({g: 0 for g in gens}) if gens else den)
        if d0 == 0:
            raise SpecError("not a closed loop of the sampled loop: its denominator has no part free of the "
                            "controllers (no '1 + L')", path)
        terms_n = pn.terms() if gens else [((), num)]
        terms_d = pd.terms() if gens else [((), den)]
        top, bottom = [], []
        continuous = None
        for monomial, coeff in terms_n:
            part = sp.cancel(coeff / d0)
            if part == 0:
                continue
            if not any(monomial) and all(x.name[2:] in self.spec.parameters for x in part.free_symbols):
                continuous = ex.parse(self.printed(part, path), path)   # a constant: no path to sample
            elif not any(monomial):
                continuous = ex.Name(self.path(part, self._continuous_text, self.continuous, CONTINUOUS, path))
            else:
                top.append(self.term(gens, monomial, part, path))
        for monomial, coeff in terms_d:
            if any(monomial):
                bottom.append(self.term(gens, monomial, sp.cancel(coeff / d0), path))
        numerator = _sum(([continuous] if continuous is not None else []) + top) if (top or continuous) \
            else ex.Num(0.0)
        denominator = _sum([ex.Num(1.0)] + bottom)
        self.exprs[key] = ex.Bin("/", numerator, denominator) if bottom else numerator
        closed = ex.Bin("/", ex.Num(1.0), denominator)
        through = isinstance(continuous, ex.Name) and continuous.id in self.continuous
        self.characteristic[key] = closed if through else self.exprs[key]

    def term(self, gens, monomial, part, path: str):
        """``c^α·(held path)``: the controllers in ``w`` times the hold, path and sampler."""
        factors = []
        for g, e in zip(gens, monomial):
            name = g.name[2:]
            tree = self.controller_w.get(name, ex.Name(name))   # a bare tunable is a gain
            factors += [tree] * e
        held = ex.Name(self.path(part, self._held_text, self.held, HELD, path))
        return _product(factors + [held])

    def path(self, expr, index: dict, store: dict, prefix: str, path: str) -> str:
        """The synthetic name of a plant path (one per distinct path)."""
        text = self.printed(expr, path)
        if text not in index:
            name = f"{prefix}{len(index) + 1}"
            index[text] = name
            store[name] = ex.parse(text, path)
        return index[text]

    def printed(self, expr, path: str) -> str:
        """A sympy expression of opaque symbols as expression text (exact numbers)."""
        sp = self.sp
        if expr.is_Symbol:
            tree = self._opaque[expr.name]
            return f"({ex.to_text(tree)})"
        if expr.is_Integer:
            return f"({int(expr)!r}.0)" if abs(int(expr)) < 2 ** 53 else f"({float(expr)!r})"
        if expr.is_Rational:
            return f"({float(expr)!r})"
        if expr.is_Number:
            return f"({float(expr)!r})"
        if expr.is_Add:
            return "(" + " + ".join(self.printed(a, path) for a in expr.args) + ")"
        if expr.is_Mul:
            num, den = sp.fraction(expr)
            if den != 1:
                return f"({self.printed(num, path)}/{self.printed(den, path)})"
            return "(" + "*".join(self.printed(a, path) for a in expr.args) + ")"
        if expr.is_Pow and expr.exp.is_Integer:
            e = int(expr.exp)
            if e < 0:
                return f"(1/{self.printed(expr.base, path)}**{-e})"
            return f"({self.printed(expr.base, path)}**{e})"
        for s in expr.free_symbols:
            if s.name.startswith("c:"):
                raise SpecError(f"the controller {s.name[2:]} enters this expression other than as a factor of "
                                "a loop path", path)
        raise SpecError(f"cannot derive the sampled loop of this expression ({expr})", path)
