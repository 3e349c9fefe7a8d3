"""Load and validate a QFT problem from YAML or a Python mapping into a :class:`Spec`.

Every check here raises :class:`~qftopt.errors.SpecError` with the key path of the
offending entry. The spec format is documented key by key in ``docs/spec.md``.
"""

from __future__ import annotations

import difflib
import enum
import functools
import math
import os
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import yaml

from qftopt.expressions import expr as ex
from qftopt.spec import mimo
from qftopt.spec import sampled
from qftopt.spec import structures as st
from qftopt.kinds import KINDS, RESPONSE_KINDS, is_response
from qftopt.kinds import loop as loop_kinds
from qftopt.kinds.loop import Origin
from qftopt.errors import SpecError

TOP_KEYS = (
    "name", "description", "source", "parameters", "scenarios", "nominal_scenario", "sampling",
    "blocks", "tunables", "specs", "objective", "reference_designs", "check", "solve",
    "views", "simulation", "controller", "loop", "certify", "plant", "prefilter",
) + sampled.KEYS
REQUIRED_TOP = ("blocks", "tunables", "specs", "objective")  # a plant of numbers only needs no parameters

MEASURED_KEY = "measured:member"
"""The family's value column holding each member's index into :attr:`Spec.measured_labels`
(not a valid name, so it never meets one)."""

MEASURED_BLOCK_KEYS = ("frd", "rhp_poles", "origin_poles", "sampled")


@dataclass(frozen=True)
class MeasuredBlock:
    """A block given as measured frequency-response data.

    Attributes
    ----------
    name : str
    data : FrdData
        The measured members (:mod:`qftopt.spec.frd`).
    rhp_poles : int
        Its open-loop poles in the right half plane (declared; the data cannot tell them).
    file : str
        The CSV file, as resolved from the spec's folder.
    origin_poles : int
        Its poles at the origin (declared: an integrating plant measured as it is), the same
        as writing the measured block without them times ``1/s**origin_poles``.
    sampled : bool or None
        In a sampled spec: ``True`` when the data are the sampled plant's response (hold and
        sampler included), ``False`` when they are the continuous response (the hold is
        applied, :mod:`qftopt.evaluate.discrete`); ``None`` in a continuous spec.
    """

    name: str
    data: Any
    rhp_poles: int
    file: str
    origin_poles: int = 0
    sampled: bool | None = None

    @functools.cached_property
    def table(self) -> tuple:
        """The frequencies measured on every member (rad/s) and the values there, members × frequencies."""
        omega = self.data.common_omega()
        return omega, np.stack([m.values[np.searchsorted(m.omega, omega)] for m in self.data.members])

    def response(self, index: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """The values of members ``index`` (into the labels) at ``omega`` (rows per member, or
        shared), which must be frequencies measured on every member (no interpolation).

        Raises
        ------
        ValueError
            For a frequency that is not measured on every member.
        """
        known, values = self.table
        omega = np.asarray(omega, dtype=float)
        if omega.ndim == 2 and omega.shape[0] == 1:
            omega = omega[0]  # shared by every row: look the columns up once
        col = np.clip(np.searchsorted(known, omega), 0, len(known) - 1)
        below = np.clip(col - 1, 0, len(known) - 1)
        col = np.where(np.abs(known[below] - omega) < np.abs(known[col] - omega), below, col)
        off = np.abs(known[col] - omega) > 1e-12 * omega
        if off.any():
            w = float(omega[off][0])
            raise ValueError(f"{self.file}: {w:.6g} rad/s is not measured on every member; measured data is "
                             "never interpolated")
        index = np.asarray(index)
        return values[index][:, col] if col.ndim == 1 else values[index[:, None], col]


def _all_kinds() -> dict:
    """Kind name → kind as a spec entry may name it: the generic kinds (the registry
    :data:`qftopt.kinds.KINDS`, read when a spec loads) and the QFT kinds."""
    return {**KINDS, **RESPONSE_KINDS, **loop_kinds.QFT_KINDS}


class ParameterKind(enum.StrEnum):
    """What a plant parameter is: how a member gets its value.

    A ``StrEnum``: its members print and serialize as their names in the spec's vocabulary
    (``uncertain``), and code compares them by identity (``p.kind is ParameterKind.UNCERTAIN``).
    """

    FIXED = "fixed"
    """One value for every member (``value:``, a number, or ``min == max``)."""
    UNCERTAIN = "uncertain"
    """A range ``[min, max]`` the members sample."""
    DERIVED = "derived"
    """An expression of other parameters."""
    SCENARIO = "scenario"
    """Set by each scenario."""


@dataclass(frozen=True)
class Parameter:
    """A plant parameter.

    Attributes
    ----------
    name : str
    kind : ParameterKind
    value : float or None
        Fixed value (``fixed``).
    min, nominal, max : float or None
        Range (``uncertain``).
    expr : Node or None
        Definition (``derived``), in terms of other parameters.
    unit : str
    """

    name: str
    kind: ParameterKind
    value: float | None = None
    min: float | None = None
    nominal: float | None = None
    max: float | None = None
    expr: Any = None
    unit: str = ""


@dataclass(frozen=True)
class Tunable:
    """A controller parameter the optimizer chooses.

    Attributes
    ----------
    name : str
    min, max : float
        Bounds (SI units).
    unit : str
    fixed : float or None
        If set, the tunable is held at this value.
    initial : float or None
        Start value for the optimizer.
    scale : float
        Typical magnitude; the optimizer works with ``value / scale``.
    log : bool
        Optimize ``log10(value)`` instead (for quantities spanning decades).
    """

    name: str
    min: float
    max: float
    unit: str = ""
    fixed: float | None = None
    initial: float | None = None
    scale: float = 1.0
    log: bool = False


@dataclass(frozen=True)
class FrequencyRange:
    """The frequencies (rad/s) a spec applies to.

    Attributes
    ----------
    min, max : float
        Range of the continuous spec (rad/s).
    points_per_decade : int or None
        Design grid density (the optimizer's coarse grid).
    values : tuple of float or None
        An explicit list instead of a grid.
    data : tuple of float or None
        The measured frequencies inside the range, when the spec's expression holds a measured
        block: every grid is then a subset of them (measured data is never interpolated).
    """

    min: float
    max: float
    points_per_decade: int | None = None
    values: tuple | None = None
    data: tuple | None = None

    def grid(self, points_per_decade: int | None = None) -> np.ndarray:
        """A logarithmic grid over the range (or the explicit list), rad/s.

        The grid points are ``10**(k/ppd)`` for whole ``k`` (anchored at the decades, so the
        grids of different specs share their points), plus both ends of the range. Over
        measured data, the measured frequency nearest each of those points (every measured
        frequency when the data is sparser than the grid).
        """
        if self.data is not None:
            data = np.array(self.data, dtype=float)
            target = log_grid(self.min, self.max, points_per_decade or self.points_per_decade or 10)
            idx = np.abs(np.log(data)[None, :] - np.log(target)[:, None]).argmin(axis=1)
            return data[np.unique(np.r_[0, idx, len(data) - 1])]
        if self.values is not None and points_per_decade is None:
            return np.array(self.values, dtype=float)
        return log_grid(self.min, self.max, points_per_decade or self.points_per_decade or 10)


def log_grid(lo: float, hi: float, points_per_decade: int) -> np.ndarray:
    """Frequencies ``10**(k/ppd)`` inside ``[lo, hi]`` plus ``lo`` and ``hi``, ascending, rad/s."""
    a, b = math.log10(lo) * points_per_decade, math.log10(hi) * points_per_decade
    k = np.arange(math.ceil(a - 1e-9), math.floor(b + 1e-9) + 1)
    inner = 10.0 ** (k / points_per_decade)
    inner = inner[(inner > lo * (1 + 1e-12)) & (inner < hi * (1 - 1e-12))]
    return np.concatenate([[lo], inner, [hi]])


@dataclass(frozen=True)
class SpecItem:
    """One closed-loop specification.

    Attributes
    ----------
    name : str
    label : str
        Free text, e.g. the paper's equation number.
    kind : str
        The name of its generic kind in :data:`qftopt.kinds.KINDS`
        (:func:`qftopt.kinds.kind_of` gives the kind: ``upper``: ``|f| ≤ |bound|``; ``lower``:
        ``|f| ≥ |bound|``; ``spread``: the spread of ``20·log10|f|`` over members at most
        ``20·log10(|upper|/|lower|)``).
    expr_name : str
        The expression text (usually a block name).
    expr : Node
    omega : FrequencyRange
    bounds : dict
        The kind's bound key → bound expression (a Node in ``s``), in the order of its
        ``bound_keys``.
    options : dict
        The kind's own keys (``option_keys``) → their validated values.
    design_frequencies : tuple of float or None
        If given, the optimizer samples only these (design-frequency mode).
    origin : Origin or None
        The entry as written (:class:`qftopt.kinds.loop.Origin`): its key path, its kind
        (a QFT kind such as ``tracking`` that expanded into this item, or the generic kind)
        and name.
    """

    name: str
    label: str
    kind: str
    expr_name: str
    expr: Any
    omega: FrequencyRange
    bounds: dict = field(default_factory=dict, hash=False)
    options: dict = field(default_factory=dict, hash=False)
    design_frequencies: tuple | None = None
    origin: Origin | None = None


@dataclass(frozen=True)
class CheckSettings:
    """Settings of the independent checker.

    Attributes
    ----------
    points_per_decade : int
        Dense grid density (default 200).
    random_members : int
        Seeded random members drawn uniformly from the uncertain box, per scenario.
    seed : int
    tolerance_db : float
        A margin ≥ −tolerance counts as met.
    worst_case_search : bool
        Local search over the continuous parameters from the worst members.
    loop_margins : bool
        Report the worst gain and phase margins of ``loop.L`` (needs a ``loop``).
    instability_search : bool
        Search the continuous box for an unstable member from the least stable sampled ones
        (:mod:`qftopt.verify.instability`).
    tolerance_deg : float
        A phase margin (``margins`` kind) short by at most this many degrees counts as met.
    tolerance_step : float
        A step requirement (``step`` kind) missed by at most this much of the response (per
        unit step) counts as met.
    """

    points_per_decade: int = 200
    random_members: int = 2000
    seed: int = 0
    tolerance_db: float = 0.01
    worst_case_search: bool = True
    loop_margins: bool = True
    instability_search: bool = True
    tolerance_deg: float = 0.01
    tolerance_step: float = 1e-4


@dataclass(frozen=True)
class CertifySettings:
    """Settings of the certifier (:mod:`qftopt.certify`).

    Attributes
    ----------
    max_seconds : float
        Stop (undecided) after this long; checked between batches, so a run that this limit
        ends may end at another box on another machine.
    max_boxes : int
        Stop (undecided) after this many boxes: the deterministic budget.
    executor : str
        ``local`` (processes on this machine), ``local:N``, ``serial``, or ``dask://HOST:PORT``.
    gap_db : float
        Refine a spec until its proven bound is within this of its worst evaluated margin, dB.
    strict : bool
        Prove every margin ≥ 0 dB, not ≥ −``check.tolerance_db``.
    """

    max_seconds: float = 300.0
    max_boxes: int = 2_000_000
    executor: str = "local"
    gap_db: float = 0.02
    strict: bool = False


def _certify_settings(data: Any) -> CertifySettings:
    if data is None:
        return CertifySettings()
    path = "certify"
    _keys(data, path, ("max_seconds", "max_boxes", "executor", "gap_db", "strict"))
    out: dict = {}
    if "max_seconds" in data:
        v = _number(data["max_seconds"], f"{path}.max_seconds")
        if not v > 0:
            raise SpecError(f"expected a time > 0 s, got {v:g}", f"{path}.max_seconds")
        out["max_seconds"] = v
    if "max_boxes" in data:
        v = _number(data["max_boxes"], f"{path}.max_boxes")
        if v != int(v) or v < 1:
            raise SpecError(f"expected a whole number ≥ 1, got {v:g}", f"{path}.max_boxes")
        out["max_boxes"] = int(v)
    if "gap_db" in data:
        v = _number(data["gap_db"], f"{path}.gap_db")
        if not 0 < v <= 10:
            raise SpecError(f"expected a gap in (0, 10] dB, got {v:g}", f"{path}.gap_db")
        out["gap_db"] = v
    if "executor" in data:
        v = data["executor"]
        if not isinstance(v, str) or not (v in ("local", "serial") or v.startswith(("local:", "dask://"))):
            raise SpecError(f"expected local, local:N, serial or dask://HOST:PORT, got {v!r}", f"{path}.executor")
        out["executor"] = v
    if "strict" in data:
        if not isinstance(data["strict"], bool):
            raise SpecError(f"expected true or false, got {data['strict']!r}", f"{path}.strict")
        out["strict"] = data["strict"]
    return CertifySettings(**out)


@dataclass(frozen=True)
class Sampling:
    """How design members are drawn from the family.

    Attributes
    ----------
    vertices : bool
        All vertices of the uncertain box, in every scenario.
    levels : dict
        Extra levels per uncertain parameter (added to min and max).
    include_nominal : bool
        The nominal member (nominal scenario) is always included unless set false.
    grid : dict
        Number of evenly spaced levels per uncertain parameter (a parameter grid template).
    grid_log : tuple of str
        Parameters of ``grid`` whose levels are spaced logarithmically (needs ``min > 0``).
    """

    vertices: bool = True
    levels: dict = field(default_factory=dict)
    include_nominal: bool = True
    grid: dict = field(default_factory=dict)
    grid_log: tuple = ()


@dataclass
class Spec:
    """A validated QFT problem.

    Attributes
    ----------
    name, description, source : str
    file : str
        Where it was loaded from (``"<dict>"`` for a mapping).
    parameters : dict of Parameter
    scenarios : dict
        Scenario name → {parameter name → value}.
    nominal_scenario : str or None
    sampling : Sampling
    blocks : dict
        Block name → expression tree; ``block_text`` keeps the source strings.
    tunables : dict of Tunable
    specs : list of SpecItem
    objective : Node
    objective_text : str
    reference_designs : dict
        Name → {tunable → value}, complete (fixed tunables filled in).
    check : CheckSettings
    solve : dict
        Optimizer options (validated by :func:`qftopt.synthesis.rounds.solve`).
    raw : dict
        The mapping as given.
    loop : dict
        The ``loop`` description: ``L`` (and ``P``, ``C``, ``F`` if given) → expression tree.
    loop_text : dict
        The same as expression strings.
    measured : dict
        Measured block name → :class:`MeasuredBlock` (frequency-response data).
    measured_labels : tuple of str
        The measured plants, shared by every measured block; the family is their product
        with the parametric members (:data:`MEASURED_KEY` holds each member's index).
    notes : list of str
        What the user should know that is not an error (ranges cut to the measured range,
        design frequencies moved to measured ones, members measured at other frequencies).
    views : ViewSettings or None
        How the QFT views see the loop (:mod:`qftopt.spec.views`), checked at load time.
    certify : CertifySettings
        Settings of the certifier (``certify:``).
    sampled : SampledLoop or None
        The sampled loop of a spec with ``sampling_time`` (:mod:`qftopt.spec.sampled`); its
        items' expressions and ``loop.L`` are then the rewritten ones.
    responses : list of SpecItem
        The entries of a response kind (:data:`qftopt.kinds.RESPONSE_KINDS`: ``margins``,
        ``step``), judged on the loop's crossings or the step response rather than on a
        magnitude at each frequency; :attr:`specs` holds the others. Each item's ``expr`` is
        the expression its kind judges (``loop.L`` for ``margins``).
    derived_tunables : dict
        Tied (``tie: G1_kp``) or derived (``expr: 2*G1_ki``) tunable → its expression text. Each
        is also a block of that expression, so every stage evaluates it from the tunables; no
        optimizer variable, no entry of a design.
    mimo : MimoLoop or None
        The square multivariable loop of a spec with ``plant:`` (:mod:`qftopt.spec.mimo`).
    """

    name: str
    description: str
    source: str
    file: str
    parameters: dict
    scenarios: dict
    nominal_scenario: str | None
    sampling: Sampling
    blocks: dict
    block_text: dict
    tunables: dict
    specs: list
    objective: Any
    objective_text: str
    reference_designs: dict
    check: CheckSettings
    solve: dict
    raw: dict
    loop: dict = field(default_factory=dict)
    loop_text: dict = field(default_factory=dict)
    measured: dict = field(default_factory=dict)
    measured_labels: tuple = ()
    notes: list = field(default_factory=list)
    views: Any = field(default=None, repr=False)
    certify: CertifySettings = field(default_factory=CertifySettings)
    sampled: Any = None
    derived_tunables: dict = field(default_factory=dict)
    responses: list = field(default_factory=list)
    mimo: Any = None

    def __repr__(self) -> str:
        from qftopt.common.notebook import spec_repr

        return spec_repr(self)

    def _repr_html_(self) -> str:
        from qftopt.common.notebook import spec_html

        return spec_html(self)

    @property
    def uncertain(self) -> list[str]:
        """Names of the uncertain parameters, in spec order."""
        return [p.name for p in self.parameters.values() if p.kind is ParameterKind.UNCERTAIN]

    @property
    def scenario_names(self) -> list[str]:
        """Scenario names (one unnamed scenario ``""`` if the spec has none)."""
        return list(self.scenarios) or [""]

    def measured_omega(self) -> np.ndarray:
        """The frequencies measured on every member of every measured block, rad/s."""
        return _measured_omega(self.measured)

    def measured_in(self, node) -> list:
        """The measured blocks an expression reaches (through its blocks and, in a sampled
        spec, its held and continuous paths), sorted."""
        names = ex.reachable_names(node, self.blocks)
        if self.sampled is not None:
            for name in names & self.sampled.leaves:
                path = self.sampled.held.get(name, self.sampled.continuous.get(name))
                if path is not None:
                    names |= ex.reachable_names(path, self.blocks)
        return sorted(set(self.measured) & names)

    @property
    def delayed(self) -> bool:
        """Whether a spec expression or the loop holds a delay ``exp(-tau*s)``."""
        roots = [item.expr for item in self.specs + self.responses if item.expr is not None] + list(self.loop.values())
        return any(ex.has_delay(node, self.blocks) for node in roots)

    def response_loops(self) -> dict:
        """The closed loops whose stability the response specs presume: expression text → tree
        (a ``margins`` spec's ``L/(1 + L)``, a ``step`` spec's own expression)."""
        from qftopt.kinds import kind_of

        out = {}
        for item in self.responses:
            text = kind_of(item).closed_loop(item.expr_name)
            out.setdefault(text, ex.parse(text, f"{item.origin.path}.expr"))
        return out

    def stability_functions(self) -> dict:
        """Name → expression whose poles decide closed-loop stability: every spec expression and
        the response specs' closed loops (:meth:`response_loops`), or for a multivariable loop
        its characteristic function (:meth:`MimoLoop.stability_functions`)."""
        if self.mimo is not None:
            return self.mimo.stability_functions()
        out = {item.expr_name: item.expr for item in self.specs}
        out.update({k: v for k, v in self.response_loops().items() if k not in out})
        return out

    @property
    def free_tunables(self) -> list[str]:
        """Names of the tunables the optimizer chooses."""
        return [t.name for t in self.tunables.values() if t.fixed is None]

    def validate_design(self, design: Mapping[str, Any], where: str = "design") -> dict:
        """Complete and check a design (tunable → value).

        Fixed tunables are filled in; every free tunable must be given, finite and
        within its bounds.

        Returns
        -------
        dict
            Tunable name → float, in spec order.
        """
        return _validate_design(self, design, where)

    def derived_values(self, design: Mapping[str, float]) -> dict:
        """The tied and derived tunables' values at a complete design.

        Parameters
        ----------
        design : mapping
            Tunable → value (as :meth:`validate_design` returns it).

        Returns
        -------
        dict
            Tied or derived tunable → value, in spec order (empty without them).
        """
        return _derived_values(self, design)


# --------------------------------------------------------------------------- loading


def load_spec(source: Any) -> Spec:
    """Load a spec from a YAML file path or a mapping, and validate it.

    Parameters
    ----------
    source : str or os.PathLike or Mapping or Spec
        A path to a YAML file, or the same structure as a Python dict.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        On any invalid input, naming the file and the key path.
    """
    if isinstance(source, Spec):
        return source
    if isinstance(source, Mapping):
        file = "<dict>"
        data = source
    elif isinstance(source, (str, os.PathLike)):
        file = os.fspath(source)
        data = _read_yaml(file)
    else:
        raise SpecError(f"expected a file path or a mapping, got {type(source).__name__}", file="<spec>")
    try:
        return _build(data, file)
    except SpecError as err:
        raise err.with_file(file) from None
    except RecursionError:
        raise SpecError("expression nesting is too deep", file=file) from None


def _read_yaml(file: str) -> Any:
    try:
        with open(file, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror}", file=file) from None
    except UnicodeDecodeError:
        raise SpecError("the spec is not UTF-8 text", file=file) from None
    try:
        # libyaml's loader where PyYAML has it: it reads a deeply nested file without Python
        # recursion (5000 nested lists: 0.07 s, against a RecursionError after 0.86 s).
        data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except RecursionError:
        raise SpecError(f"the YAML is nested too deeply (Python's recursion limit, {sys.getrecursionlimit()}, "
                        "is reached reading it)", file=file) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        line = mark.line + 1 if mark is not None else None
        raise SpecError(f"YAML syntax error: {problem}", file=file, line=line) from None
    if not isinstance(data, Mapping):
        raise SpecError("expected a mapping at the top of the spec", file=file)
    return data


def _keys(data: Any, path: str, allowed: tuple, required: tuple = ()) -> Mapping:
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping, got {_typename(data)}", path)
    for key in data:
        if not isinstance(key, str):
            raise SpecError(f"keys must be strings, got {key!r}", path or "<top>")
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(allowed)}"
            raise SpecError(f"unknown key {key!r}{hint}", _join(path, key) or "<top>")
    for key in required:
        if key not in data:
            raise SpecError(f"missing required key {key!r}", path or "<top>")
    return data


def _join(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _typename(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )


def _number(value: Any, path: str) -> float:
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict)):
        raise SpecError(f"expected a number, got {_typename(value)}", path)
    return ex.constant_value(value, path)


def _name(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value.isidentifier():
        raise SpecError(f"expected a name (letters, digits, _), got {value!r}", path)
    if value == ex.S:
        raise SpecError("'s' is reserved for the Laplace variable", path)
    return value


MAX_NESTING = 64
"""Deepest nesting of mappings and lists a spec may have (the paper's is 4)."""


def _check_unicode(data: Any, path: str) -> None:
    """Reject text that is not valid Unicode (lone surrogates, e.g. from a YAML ``"\\ud800"`` escape).

    Iterative, and each mapping or list is visited once: YAML aliases are shared objects, so a
    file of nested aliases (a "billion laughs" file) costs its size, not its expansion. Also
    refuses nesting deeper than :data:`MAX_NESTING`, so no later walk can hit Python's
    recursion limit.
    """
    seen: set = set()
    stack = [(data, path, 0)]
    while stack:
        item, where, depth = stack.pop()
        if depth > MAX_NESTING:
            shown = where if len(where) <= 60 else where[:60] + "..."
            raise SpecError(f"nested deeper than {MAX_NESTING} levels", shown or "<top>")
        if isinstance(item, str):
            try:
                item.encode("utf-8")
            except UnicodeEncodeError:
                raise SpecError("the text is not valid Unicode (it holds a lone surrogate)", where or "<top>") from None
        elif isinstance(item, (Mapping, list)):
            if id(item) in seen:
                continue
            seen.add(id(item))
            if isinstance(item, Mapping):
                for key, value in item.items():
                    sub = f"{where}.{key}" if where else str(key)
                    stack.append((value, sub, depth + 1))
                    stack.append((key, sub, depth + 1))
            else:
                stack.extend((value, f"{where}[{i}]", depth + 1) for i, value in enumerate(item))


def _build(data: Mapping, file: str) -> Spec:
    _check_unicode(data, "")
    data = _convert_interop(data)
    mimo_plan = None
    if mimo.is_mimo(data):  # a matrix plant: its entries and elements become blocks (qftopt/spec/mimo.py)
        data, mimo_plan = mimo.expand(data)
    required = REQUIRED_TOP if "controller" not in data else tuple(k for k in REQUIRED_TOP if k not in ("blocks", "tunables"))
    has_measured = isinstance(data.get("blocks"), Mapping) and any(isinstance(v, Mapping) for v in data["blocks"].values())
    if has_measured:  # a wholly measured family needs no parameters
        required = tuple(k for k in required if k != "parameters")
    _keys(data, "", TOP_KEYS, required)
    discrete = {sampled.Z} if sampled.sampling_time(data) is not None else set()  # z: the shift operator
    data = _expand_controllers(data)
    if has_measured and data.get("parameters") is None:
        parameters, scenario_params = {}, {}
    else:
        parameters, scenario_params = _parameters(data.get("parameters"), data.get("scenarios"))
    scenarios = _scenarios(data.get("scenarios"), scenario_params)
    nominal_scenario = None
    if scenarios:
        nominal_scenario = data.get("nominal_scenario", next(iter(scenarios)))
        if not isinstance(nominal_scenario, str) or nominal_scenario not in scenarios:
            raise SpecError(
                f"unknown scenario {nominal_scenario!r}; known: {', '.join(scenarios)}", "nominal_scenario"
            )
    elif "nominal_scenario" in data:
        raise SpecError("there are no scenarios to choose from", "nominal_scenario")
    tunables, derived = _tunables(data.get("tunables"))
    for name in list(tunables) + list(derived):
        if name in parameters:
            raise SpecError(f"{name!r} is already a {parameters[name].kind} parameter", f"tunables.{name}")
    measured, labels, notes = _measured_blocks(data.get("blocks"), parameters, tunables, file)
    rational = {k: v for k, v in data["blocks"].items() if k not in measured} if measured else data.get("blocks")
    rational = _with_derived_tunables(rational, derived)
    blocks, block_text = _blocks(rational, parameters, tunables, measured, discrete)
    known = set(parameters) | set(tunables) | set(blocks) | set(measured) | {ex.S} | discrete
    loop_text = loop_kinds.loop_description(data.get("loop"))
    loop = {}
    for key, text in loop_text.items():
        loop[key] = ex.parse(text, f"loop.{key}")
        _known_names(loop[key], known, f"loop.{key}")
        _check_delays(loop[key], blocks, tunables, f"loop.{key}")
    _check_delay_signs(blocks, loop, parameters, scenarios)
    specs = _spec_items(data.get("specs"), known, blocks, tunables, loop_text)
    responses = [item for item in specs if is_response(item)]
    specs = [item for item in specs if not is_response(item)]
    if measured:
        for item in responses:
            if set(measured) & ex.reachable_names(item.expr, blocks):
                raise SpecError(f"a {item.kind!r} spec needs a rational model of its expression; it reaches the "
                                f"measured block(s) {sorted(set(measured) & ex.reachable_names(item.expr, blocks))}",
                                f"{item.origin.path}.kind")
        specs = _measured_ranges(specs, blocks, measured, notes)
    objective_text = data.get("objective")
    objective = _inline_derived(ex.parse(objective_text, "objective"), blocks, derived)
    unknown = ex.names(objective) - set(tunables)
    if unknown:
        raise SpecError(
            f"the objective may use tunables only; unknown {sorted(unknown)}; tunables: {', '.join(tunables)}",
            "objective",
        )
    spec = Spec(
        name=str(data.get("name", os.path.splitext(os.path.basename(file))[0])),
        description=str(data.get("description", "")),
        source=str(data.get("source", "")),
        file=file,
        parameters=parameters,
        scenarios=scenarios,
        nominal_scenario=nominal_scenario,
        sampling=_sampling(data.get("sampling"), parameters),
        blocks=blocks,
        block_text=block_text,
        tunables=tunables,
        specs=specs,
        objective=objective,
        objective_text=str(objective_text),
        reference_designs={},
        check=_check_settings(data.get("check")),
        solve=_solve_settings(data.get("solve")),
        raw=dict(data),
        loop=loop,
        loop_text=loop_text,
        measured=measured,
        measured_labels=labels,
        notes=notes,
        certify=_certify_settings(data.get("certify")),
        derived_tunables=dict(derived),
        responses=responses,
    )
    refs = data.get("reference_designs") or {}
    if not isinstance(refs, Mapping):
        raise SpecError(f"expected a mapping of design name → tunable values, got {_typename(refs)}",
                        "reference_designs")
    for name, values in refs.items():
        _name(name, "reference_designs")
        spec.reference_designs[name] = _validate_design(spec, values, f"reference_designs.{name}")
    from qftopt.spec.proper import check_proper
    from qftopt.spec.views import view_settings

    if mimo_plan is not None:
        spec.mimo = mimo_plan.finish(spec)
    check_proper(spec)
    spec.views = view_settings(spec)
    sampled.check_measured(spec, bool(discrete))
    if discrete:  # the sampled loop: derived once, the expressions rewritten (qftopt/spec/sampled.py)
        spec = sampled.apply(spec, data)
    return spec


SOLVE_KEYS = ("starts", "screen_points", "seed", "max_rounds", "coarse_points_per_decade", "max_seconds", "ipopt", "mode",
              "stability_degree", "certify_boxes")
SOLVE_MODES = ("dense", "design")


def _solve_settings(data: Any) -> dict:
    out = dict(_keys(data or {}, "solve", SOLVE_KEYS))
    if "mode" in out and out["mode"] not in SOLVE_MODES:
        raise SpecError(f"expected one of {', '.join(SOLVE_MODES)}, got {out['mode']!r}", "solve.mode")
    if "stability_degree" in out and out["stability_degree"] is not None:
        value = _number(out["stability_degree"], "solve.stability_degree")
        if value < 0:
            raise SpecError(f"expected a stability degree >= 0 (1/s), got {value:g}", "solve.stability_degree")
        out["stability_degree"] = value
    return out


DEFAULT_DEGREE_FRACTION = 1e-3
"""Default stability degree: this fraction of the lowest frequency any spec constrains."""

DEFAULT_LOWEST_FREQUENCY = 1e-2
"""The lowest frequency (rad/s) of a spec whose entries name none (step specs without a horizon)."""


def stability_degree(spec: "Spec") -> float:
    """The stability degree a solve asks of every closed-loop pole (1/s): the spec's
    ``solve.stability_degree``, or :data:`DEFAULT_DEGREE_FRACTION` times the lowest frequency of
    any spec range (a response spec's from its kind, else :data:`DEFAULT_LOWEST_FREQUENCY`)."""
    from qftopt.kinds import kind_of

    given = spec.solve.get("stability_degree")
    if given is not None:
        return float(given)
    lows = [item.omega.min for item in spec.specs]
    lows += [w for w in (kind_of(item).lowest_frequency(item) for item in spec.responses) if w is not None]
    return DEFAULT_DEGREE_FRACTION * min(lows, default=DEFAULT_LOWEST_FREQUENCY)


def _parameters(data: Any, scenario_data: Any) -> tuple[dict, dict]:
    if data is None:  # left out: the blocks hold numbers (and scenario values) only
        data = {}
    elif not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping of parameter name → value, got {_typename(data)}", "parameters")
    elif not data:
        raise SpecError("no parameter given: list the plant's parameters (name: value, or name: {min, max} for an "
                        "uncertain one), or leave 'parameters' out when the blocks hold numbers only", "parameters")
    scenario_params: dict = {}
    if scenario_data is not None:
        if not isinstance(scenario_data, Mapping) or not scenario_data:
            raise SpecError(f"expected a non-empty mapping of scenario name → values, got "
                            f"{_typename(scenario_data)}", "scenarios")
        for sname, values in scenario_data.items():
            if isinstance(values, Mapping):
                scenario_params.update(dict.fromkeys(k for k in values if isinstance(k, str)))
    params: dict = {}
    derived_src: dict = {}
    for name, value in data.items():
        path = f"parameters.{name}"
        _name(name, "parameters")
        if name in scenario_params:
            raise SpecError("a parameter is defined both here and in scenarios", path)
        if isinstance(value, Mapping):
            if "expr" in value:
                _keys(value, path, ("expr", "unit", "description"))
                derived_src[name] = (value["expr"], str(value.get("unit", "")))
                continue
            if "value" in value:
                _keys(value, path, ("value", "unit", "description"))
                params[name] = Parameter(name, ParameterKind.FIXED, value=_number(value["value"], f"{path}.value"),
                                         unit=str(value.get("unit", "")))
                continue
            _keys(value, path, ("min", "nominal", "max", "unit", "description"), ("min", "max"))
            lo = _number(value["min"], f"{path}.min")
            hi = _number(value["max"], f"{path}.max")
            if lo > hi:
                raise SpecError(f"min {lo:g} is greater than max {hi:g}", path)
            if not math.isfinite(hi - lo):
                raise SpecError(f"the range [{lo:g}, {hi:g}] is too wide (max - min overflows)", path)
            nom = _number(value.get("nominal", 0.5 * (lo + hi)), f"{path}.nominal")
            if not lo <= nom <= hi:
                raise SpecError(f"nominal {nom:g} is outside [min, max] = [{lo:g}, {hi:g}]", f"{path}.nominal")
            kind = ParameterKind.UNCERTAIN if hi > lo else ParameterKind.FIXED
            params[name] = Parameter(name, kind, value=nom if kind is ParameterKind.FIXED else None, min=lo, nominal=nom,
                                     max=hi, unit=str(value.get("unit", "")))
        elif isinstance(value, str) and _is_expression_with_names(value, path):
            derived_src[name] = (value, "")
        else:
            params[name] = Parameter(name, ParameterKind.FIXED, value=_number(value, path))
    for name in scenario_params:
        params[name] = Parameter(name, ParameterKind.SCENARIO)
    # Derived parameters: parse, check names, order topologically (cycles are errors).
    for name, (text, unit) in derived_src.items():
        params[name] = Parameter(name, ParameterKind.DERIVED, expr=ex.parse(text, f"parameters.{name}"), unit=unit)
    known = set(params)
    for name in derived_src:
        refs = ex.names(params[name].expr)
        if ex.S in refs:
            raise SpecError("a parameter cannot depend on s; put frequency-dependent parts in blocks",
                            f"parameters.{name}")
        unknown = refs - known
        if unknown:
            raise SpecError(f"unknown name(s) {sorted(unknown)} in a derived parameter; known parameters: "
                            f"{', '.join(sorted(known))}", f"parameters.{name}")
    _check_acyclic({n: ex.names(params[n].expr) & set(derived_src) for n in derived_src}, "parameters")
    return params, scenario_params


def _is_expression_with_names(text: str, path: str) -> bool:
    return bool(ex.names(ex.parse(text, path)))


def _check_acyclic(graph: Mapping[str, set], where: str) -> list[str]:
    order: list[str] = []
    state: dict = {}

    def visit(n: str, stack: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cycle = stack[stack.index(n):] + [n]
            raise SpecError(f"circular definition: {' -> '.join(cycle)}", f"{where}.{n}")
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            visit(m, stack + [n])
        state[n] = 2
        order.append(n)

    for n in graph:
        visit(n, [])
    return order


def _scenarios(data: Any, scenario_params: set) -> dict:
    if data is None:
        return {}
    out: dict = {}
    for sname, values in data.items():
        path = f"scenarios.{sname}"
        _name(sname, "scenarios")
        if not isinstance(values, Mapping) or not values:
            raise SpecError(f"expected a mapping of parameter name → value, got {_typename(values)}", path)
        missing = set(scenario_params) - set(values)
        if missing:
            raise SpecError(f"missing {sorted(missing)}: every scenario must set the same parameters", path)
        out[sname] = {_name(k, path): _number(v, f"{path}.{k}") for k, v in values.items()}
    return out


DERIVED_TUNABLE_KEYS = ("tie", "expr", "unit", "description")
"""Keys of a tied (``tie: G1_kp``) or derived (``expr: 2*G1_ki``) tunable."""


def _tunables(data: Any) -> tuple[dict, dict]:
    """The tunables with their bounds, and the tied or derived ones (name → expression text)."""
    if not isinstance(data, Mapping) or not data:
        raise SpecError(f"expected a non-empty mapping of tunable name → bounds, got {_typename(data)}",
                        "tunables")
    out: dict = {}
    derived: dict = {}
    for name, value in data.items():
        path = f"tunables.{name}"
        _name(name, "tunables")
        if isinstance(value, Mapping) and ("tie" in value or "expr" in value):
            derived[name] = _derived_tunable(value, path)
            continue
        _keys(value, path, ("min", "max", "unit", "fixed", "initial", "scale", "log", "description"),
              ("min", "max"))
        lo = _number(value["min"], f"{path}.min")
        hi = _number(value["max"], f"{path}.max")
        if lo >= hi:
            raise SpecError(f"min {lo:g} must be less than max {hi:g}", path)
        fixed = value.get("fixed")
        if fixed is not None:
            fixed = _number(fixed, f"{path}.fixed")
            if not lo <= fixed <= hi:
                raise SpecError(f"fixed value {fixed:g} is outside [min, max] = [{lo:g}, {hi:g}]", f"{path}.fixed")
        initial = value.get("initial")
        if initial is not None:
            initial = _number(initial, f"{path}.initial")
            if not lo <= initial <= hi:
                raise SpecError(f"initial value {initial:g} is outside [{lo:g}, {hi:g}]", f"{path}.initial")
        log = value.get("log", False)
        if not isinstance(log, bool):
            raise SpecError(f"expected true or false, got {_typename(log)}", f"{path}.log")
        if log and lo <= 0:
            raise SpecError("a log-scaled tunable needs min > 0", f"{path}.min")
        scale = value.get("scale")
        scale = _number(scale, f"{path}.scale") if scale is not None else max(abs(lo), abs(hi))
        if scale <= 0:
            raise SpecError("scale must be positive", f"{path}.scale")
        out[name] = Tunable(name, lo, hi, str(value.get("unit", "")), fixed, initial, scale, log)
    if not out:
        raise SpecError("every tunable is tied or derived; at least one needs bounds (min, max)", "tunables")
    _check_derived_tunables(derived, out)
    return out, derived


def _derived_tunable(value: Mapping, path: str) -> str:
    """The expression text of a tied (``tie: name``) or derived (``expr: ...``) tunable."""
    _keys(value, path, DERIVED_TUNABLE_KEYS)
    if "tie" in value and "expr" in value:
        raise SpecError("give tie (another tunable's name) or expr (an expression of tunables), not both", path)
    if "tie" in value:
        tie = value["tie"]
        if not isinstance(tie, str) or not tie.isidentifier():
            raise SpecError(f"expected the name of another tunable, got {tie!r}", f"{path}.tie")
        return tie
    text = value["expr"]
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise SpecError(f"expected an expression of tunables, e.g. 2*G1_ki, got {_typename(text)}", f"{path}.expr")
    return str(text)


def _check_derived_tunables(derived: dict, tunables: dict) -> None:
    """A tied or derived tunable names only tunables (with bounds, tied or derived), without cycles."""
    graph = {}
    for name, text in derived.items():
        key = "tie" if text.isidentifier() else "expr"
        path = f"tunables.{name}.{key}"
        node = ex.parse(text, path)
        used = ex.names(node)
        if name in used:
            raise SpecError(f"{name} cannot be defined by itself", path)
        unknown = used - set(tunables) - set(derived)
        if unknown:
            raise SpecError(f"a tied or derived tunable is an expression of tunables only; unknown or not allowed: "
                            f"{sorted(unknown)}; tunables: {', '.join(tunables)}", path)
        graph[name] = used & set(derived)
    _check_acyclic(graph, "tunables")


def _with_derived_tunables(blocks: Any, derived: dict) -> Any:
    """The blocks with each tied or derived tunable as one more block (its expression)."""
    if not derived:
        return blocks
    blocks = dict(blocks) if isinstance(blocks, Mapping) else {}
    for name, text in derived.items():
        if name in blocks:
            raise SpecError("this name is both a tied or derived tunable and a block", f"tunables.{name}")
        blocks[name] = text
    return blocks


def _inline_derived(node, blocks: dict, derived: dict):
    """``node`` with every tied or derived tunable replaced by its expression of tunables."""
    for _ in range(len(derived) + 1):
        used = ex.names(node) & set(derived)
        if not used:
            return node
        node = ex.substitute(node, {name: blocks[name] for name in used})
    return node


def _measured_blocks(data: Any, parameters: dict, tunables: dict, file: str) -> tuple[dict, tuple, list]:
    """The blocks given as ``{frd: file.csv, rhp_poles: n}``: read, with their shared member labels."""
    from qftopt.spec.frd import read_frd

    if not isinstance(data, Mapping):
        return {}, (), []
    base = os.path.dirname(os.path.abspath(file)) if file not in ("", "<dict>", "<spec>") else os.getcwd()
    out: dict = {}
    notes: list = []
    for name, value in data.items():
        if not isinstance(value, Mapping):
            continue
        path = f"blocks.{name}"
        _name(name, "blocks")
        if name in parameters or name in tunables:
            raise SpecError("this name is already a parameter or a tunable", path)
        _keys(value, path, MEASURED_BLOCK_KEYS, ("frd",))
        if not isinstance(value["frd"], str) or not value["frd"].strip():
            raise SpecError(f"expected the path of a CSV file, got {_typename(value['frd'])}", f"{path}.frd")
        counts = {}
        for key, what in (("rhp_poles", "right-half-plane poles"), ("origin_poles", "poles at the origin")):
            v = value.get(key, 0)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 8:
                raise SpecError(f"expected a whole number of {what} from 0 to 8, got {v!r}", f"{path}.{key}")
            counts[key] = v
        held = value.get("sampled")
        if held is not None and not isinstance(held, bool):
            raise SpecError(f"expected true (the sampled plant's response) or false (the continuous one), got "
                            f"{_typename(held)}", f"{path}.sampled")
        csv_file = os.path.join(base, value["frd"])
        frd = read_frd(csv_file, f"{path}.frd")
        out[name] = MeasuredBlock(name, frd, counts["rhp_poles"], csv_file, counts["origin_poles"], held)
        notes.extend(f"{path}: {note}" for note in frd.notes)
    if not out:
        return {}, (), []
    first = next(iter(out.values()))
    labels = tuple(first.data.labels)
    for block in out.values():
        if tuple(block.data.labels) != labels:
            raise SpecError(f"the measured members {list(block.data.labels)} differ from those of "
                            f"blocks.{first.name} ({list(labels)}); every measured block needs the same "
                            "members (one label per measured plant)", f"blocks.{block.name}.frd")
    return out, labels, notes


def _measured_omega(measured: dict) -> np.ndarray:
    """The frequencies measured on every member of every measured block, rad/s."""
    common = None
    for block in measured.values():
        w = block.table[0]
        common = w if common is None else np.intersect1d(common, w)
    return common


def _measured_ranges(items: list, blocks: dict, measured: dict, notes: list) -> list:
    """Spec ranges over measured blocks cut to the measured range, their grids the measured
    frequencies, their design frequencies moved to the nearest measured ones (with notes)."""
    data = _measured_omega(measured)
    if len(data) < 2:
        raise SpecError("fewer than 2 frequencies are measured on every member of every measured block",
                        "blocks")
    out = []
    for item in items:
        path = item.origin.path
        if item.expr is None or item.omega is None or not (ex.reachable_names(item.expr, blocks) & set(measured)):
            out.append(item)
            continue
        lo, hi = max(item.omega.min, data[0]), min(item.omega.max, data[-1])
        inside = data[(data >= lo * (1 - 1e-12)) & (data <= hi * (1 + 1e-12))]
        if len(inside) < 2:
            raise SpecError(f"the range [{item.omega.min:g}, {item.omega.max:g}] rad/s holds fewer than 2 measured "
                            f"frequencies (measured: {data[0]:g} to {data[-1]:g} rad/s)", f"{path}.omega")
        lo, hi = float(inside[0]), float(inside[-1])
        if lo > item.omega.min * (1 + 1e-9) or hi < item.omega.max * (1 - 1e-9):
            notes.append(f"{path} ({item.name}): range [{item.omega.min:g}, {item.omega.max:g}] rad/s cut to the "
                         f"measured [{lo:.6g}, {hi:.6g}] rad/s")
        omega = FrequencyRange(lo, hi, item.omega.points_per_decade, None, tuple(float(w) for w in inside))
        design = item.design_frequencies
        if design is not None:
            snapped = tuple(sorted({float(inside[np.abs(np.log(inside / w)).argmin()]) for w in design}))
            if snapped != tuple(design):
                notes.append(f"{path} ({item.name}): design frequencies moved to the nearest measured ones: "
                             + ", ".join(f"{w:.4g}" for w in snapped) + " rad/s")
            design = snapped
        out.append(replace(item, omega=omega, design_frequencies=design))
    return out


def _blocks(data: Any, parameters: dict, tunables: dict, measured: dict | None = None,
            reserved: set = frozenset()) -> tuple[dict, dict]:
    measured = measured or {}
    if measured and not data:
        return {}, {}
    if not isinstance(data, Mapping) or not data:
        raise SpecError(f"expected a non-empty mapping of block name → expression, got {_typename(data)}",
                        "blocks")
    blocks: dict = {}
    text: dict = {}
    for name, value in data.items():
        _name(name, "blocks")
        if name in parameters or name in tunables:
            raise SpecError("this name is already a parameter or a tunable", f"blocks.{name}")
        blocks[name] = ex.parse(value, f"blocks.{name}")
        text[name] = str(value)
    known = set(parameters) | set(tunables) | set(blocks) | set(measured) | {ex.S} | set(reserved)
    for name, node in blocks.items():
        unknown = ex.names(node) - known
        if unknown:
            raise SpecError(f"unknown name(s) {sorted(unknown)}; known: {', '.join(sorted(known - {ex.S}))}, s",
                            f"blocks.{name}")
    _check_acyclic({n: ex.names(b) & set(blocks) for n, b in blocks.items()}, "blocks")
    for name, node in blocks.items():
        _check_delays(node, blocks, tunables, f"blocks.{name}")
    return blocks, text


def _check_delays(node, blocks: dict, tunables: Mapping, path: str) -> None:
    """A delay ``exp(-tau*s)`` may depend on parameters, not on tunables (not through blocks either)."""
    for d in ex.delays(node):
        tuned = ex.reachable_names(ex.delay_time(d.argument), blocks) & set(tunables)
        if tuned:
            raise SpecError(f"the delay {ex.to_text(d)} depends on the tunable(s) {sorted(tuned)}; a delay "
                            "may depend on parameters only", path)


def _check_delay_signs(blocks: dict, loop: dict, parameters: dict, scenarios: dict) -> None:
    """A delay ``exp(-tau*s)`` needs ``tau >= 0``: a delay that is one parameter is checked at
    that parameter's entry (``parameters.td.min``, ``scenarios.slow.td``), any other at the
    corners of the parameter box (the block or loop key)."""
    roots = [(f"blocks.{k}", v) for k, v in blocks.items()] + [(f"loop.{k}", v) for k, v in loop.items()]
    for path, node in roots:
        for d in ex.delays(node):
            tau = ex.delay_time(d.argument)
            if tau is None:
                continue
            name = _plain_name(tau)
            if name in parameters:
                _check_delay_parameter(parameters[name], scenarios, ex.to_text(d))
                continue
            value = _corner_minimum(tau, parameters, scenarios)
            if value is not None and value < 0:
                raise SpecError(f"a negative delay: {ex.to_text(d)} is {value:g} s for some member; a delay "
                                "needs tau >= 0", path)


def _plain_name(node) -> str | None:
    """``td`` when ``node`` is ``td`` up to double negations and factors 1, else ``None``."""
    sign = 1
    while True:
        if isinstance(node, ex.Neg):
            sign, node = -sign, node.operand
        elif isinstance(node, ex.Bin) and node.op in "*/" and isinstance(node.right, ex.Num) and node.right.value == 1:
            node = node.left
        elif isinstance(node, ex.Bin) and node.op == "*" and isinstance(node.left, ex.Num) and node.left.value == 1:
            node = node.right
        else:
            return node.id if isinstance(node, ex.Name) and sign == 1 else None


def _check_delay_parameter(p: Parameter, scenarios: dict, text: str) -> None:
    path = f"parameters.{p.name}"
    what = f"a negative delay: {text} needs {p.name} >= 0 s"
    if p.kind is ParameterKind.UNCERTAIN and p.min < 0:
        raise SpecError(f"{what}; its range starts at {p.min:g}", f"{path}.min")
    if p.kind is ParameterKind.FIXED and p.value < 0:
        raise SpecError(f"{what}, got {p.value:g}", f"{path}.min" if p.min is not None else path)
    if p.kind is ParameterKind.SCENARIO:
        for name, values in scenarios.items():
            if values.get(p.name, 0.0) < 0:
                raise SpecError(f"{what}, got {values[p.name]:g}", f"scenarios.{name}.{p.name}")


def _corner_minimum(node, parameters: dict, scenarios: dict) -> float | None:
    """The least value of a parameter expression over the corners of the uncertain box and the
    scenarios (``None`` if it cannot be evaluated here)."""
    import itertools

    uncertain = [p for p in parameters.values() if p.kind is ParameterKind.UNCERTAIN and p.name in ex.names(node)]
    if len(uncertain) > 10:
        return None
    lowest = None
    for scenario in list(scenarios.values()) or [{}]:
        for corner in itertools.product(*[(p.min, p.max) for p in uncertain]):
            values = dict(zip([p.name for p in uncertain], corner))

            def leaf(name):
                if name in values:
                    return values[name]
                if name in scenario:
                    return scenario[name]
                p = parameters[name]
                if p.kind is ParameterKind.DERIVED:
                    return ex.evaluate(p.expr, ex.NUMPY, leaf)
                return p.value if p.value is not None else p.nominal

            try:
                v = float(ex.evaluate(node, ex.NUMPY, leaf))
            except (KeyError, TypeError, ValueError, ZeroDivisionError):
                return None
            lowest = v if lowest is None else min(lowest, v)
    return lowest


def _frequency_range(data: Any, path: str) -> FrequencyRange:
    if isinstance(data, list):
        if not data:
            raise SpecError("expected a non-empty list of frequencies (rad/s)", path)
        values = tuple(_number(v, f"{path}[{i}]") for i, v in enumerate(data))
        for i, v in enumerate(values):
            if v <= 0:
                raise SpecError(f"frequencies must be > 0 rad/s, got {v:g}", f"{path}[{i}]")
        return FrequencyRange(min(values), max(values), None, tuple(sorted(values)))
    _keys(data, path, ("min", "max", "points_per_decade"), ("min", "max"))
    lo = _number(data["min"], f"{path}.min")
    hi = _number(data["max"], f"{path}.max")
    if lo <= 0:
        raise SpecError(f"frequencies must be > 0 rad/s, got min = {lo:g}", f"{path}.min")
    if lo >= hi:
        raise SpecError(f"min {lo:g} rad/s must be less than max {hi:g} rad/s (empty range)", path)
    ppd = data.get("points_per_decade")
    if ppd is not None:
        ppd = _number(ppd, f"{path}.points_per_decade")
        if ppd != int(ppd) or not 1 <= ppd <= 100000:
            raise SpecError(f"expected a whole number between 1 and 100000, got {ppd:g}",
                            f"{path}.points_per_decade")
        ppd = int(ppd)
    return FrequencyRange(lo, hi, ppd)


def _keys_of_kinds() -> dict:
    """Every key some kind takes → the names of the kinds that take it (read when a spec loads)."""
    out: dict = {}
    for name, kind in _all_kinds().items():
        for key in kind.keys:
            out.setdefault(key, []).append(name)
    return out


def _written_kind(item: Any, path: str):
    """The kind (generic or QFT) an entry names, with a close match in the error otherwise."""
    if not isinstance(item, Mapping):
        raise SpecError(f"expected a mapping, got {_typename(item)}", path)
    if "kind" not in item:
        _keys(item, path, tuple(_keys_of_kinds()), ("name", "kind"))
    kinds = _all_kinds()
    name = item["kind"]
    if not isinstance(name, str) or name not in kinds:
        close = difflib.get_close_matches(str(name), list(kinds), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise SpecError(f"expected one of {', '.join(kinds)}, got {name!r}{hint}", f"{path}.kind")
    return kinds[name]


def _item_keys(item: Mapping, path: str, kind) -> None:
    """Check an entry's keys against those its kind owns (``kind.keys``, ``kind.required_keys``).

    A key of no kind is unknown (with a close match); a key of another kind names what this
    kind takes instead.
    """
    taken = kind.keys
    every = _keys_of_kinds()
    for key in item:
        if not isinstance(key, str):
            raise SpecError(f"keys must be strings, got {key!r}", path)
        if key in taken:
            continue
        if key not in every:
            close = difflib.get_close_matches(key, taken, n=1) or difflib.get_close_matches(key, list(every), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(taken)}"
            raise SpecError(f"unknown key {key!r}{hint}", f"{path}.{key}")
        bound_like = any(key in k.bound_keys or key in k.db_keys for k in _all_kinds().values())
        if kind.bound_keys and bound_like:
            raise SpecError(f"a {kind.name!r} spec takes {' and '.join(kind.bound_keys)}, not {key!r}", f"{path}.{key}")
        others = every[key][:3] + (["..."] if len(every[key]) > 3 else [])
        raise SpecError(f"a {kind.name!r} spec does not take {key!r} (a key of {', '.join(others)}); it takes "
                        f"{', '.join(taken)}", f"{path}.{key}")
    if "name" not in item:
        raise SpecError("missing required key 'name'", path)
    for key in kind.required_keys:
        if key not in item and f"{key}_db" not in item:
            raise SpecError(f"missing required key {key!r} for a {kind.name!r} spec", path)


def _spec_items(data: Any, known: set, blocks: dict, tunables: dict, loop: dict | None = None) -> list:
    if not isinstance(data, list) or not data:
        raise SpecError(f"expected a non-empty list of specs, got {_typename(data)}", "specs")
    expanded = []
    for i, item in enumerate(data):
        path = f"specs[{i}]"
        written = _written_kind(item, path)
        pairs = loop_kinds.expand_spec_item(item, loop or {}, path)
        _item_keys(item, path, written)
        expanded.extend(pairs)
    items: list = []
    seen: set = set()
    for item, origin in expanded:
        path = origin.path
        name = item["name"]
        if not isinstance(name, str) or not name:
            raise SpecError(f"expected a non-empty string, got {_typename(name)}", f"{path}.name")
        if name in seen:
            raise SpecError(f"duplicate spec name {name!r}", f"{path}.name")
        seen.add(name)
        kind = KINDS[item["kind"]] if item["kind"] in KINDS else RESPONSE_KINDS[item["kind"]]
        item = _bounds_from_db(item, kind, origin)
        node = None
        expr_text = str(item.get("expr", ""))
        if item["kind"] in RESPONSE_KINDS:
            expr_text = kind.expression(item, loop or {}, path)
            where = f"{path}.expr" if "expr" in item else "loop.L"
            node = ex.parse(expr_text, where)
            _known_names(node, known, where)
            _check_delays(node, blocks, tunables, where)
        elif "expr" in kind.frame_keys:
            node = ex.parse(item["expr"], f"{path}.expr")
            _known_names(node, known, f"{path}.expr")
            _check_delays(node, blocks, tunables, f"{path}.expr")
        bounds = {key: _bound(item[key], blocks, origin.key_path(key)) for key in kind.bound_keys}
        options = kind.read_options(item, path)
        omega = _frequency_range(item["omega"], f"{path}.omega") if "omega" in item else None
        design = item.get("design_frequencies")
        if design is not None:
            if not isinstance(design, list) or not design:
                raise SpecError("expected a non-empty list of frequencies (rad/s)", f"{path}.design_frequencies")
            design = tuple(sorted(_number(v, f"{path}.design_frequencies[{j}]") for j, v in enumerate(design)))
            for v in design:
                if omega is None or not omega.min <= v <= omega.max:
                    where = f"[{omega.min:g}, {omega.max:g}]" if omega is not None else "(none given)"
                    raise SpecError(f"design frequency {v:g} rad/s is outside the spec range {where}",
                                    f"{path}.design_frequencies")
        items.append(SpecItem(name, str(item.get("label", "")), kind.name, expr_text, node, omega,
                              bounds, options, design, origin))
    return items


def _bound(value: Any, blocks: dict, path: str):
    """A bound as an expression in ``s``: a proper, rational, positive magnitude of ``s`` and numbers."""
    b = ex.parse(value, path)
    _check_magnitude(value, b, path)
    refs = ex.reachable_names(b, blocks)
    bad = refs - {ex.S} - set(blocks)
    if bad:
        raise SpecError(f"a bound may use s and numbers (or a block of those) only; unknown or not "
                        f"allowed: {sorted(bad)}", path)
    if ex.has_delay(b, blocks):
        raise SpecError("a bound must be rational in s (no delay exp(-tau*s))", path)
    _check_proper(b, blocks, path)
    return b


def _bounds_from_db(item: Mapping, kind, origin: Origin) -> Mapping:
    """``<key>_db: x`` as ``<key>: 10**(x/20)`` (a constant magnitude given in dB)."""
    given = [k for k in kind.db_keys if k in item]
    if not given:
        return item
    out = {k: v for k, v in item.items() if k not in given}
    for db_key in given:
        key = kind.db_keys[db_key]
        path = origin.key_path(db_key)
        if key in item:
            raise SpecError(f"give {key} (a magnitude) or {db_key} (dB), not both", path)
        value = _number(item[db_key], path)
        if not math.isfinite(value):
            raise SpecError(f"expected a finite number of dB, got {value:g}", path)
        out[key] = repr(10.0 ** (value / 20.0))
    return out


def _check_magnitude(value: Any, node, path: str) -> None:
    """Refuse a constant bound that is not a positive magnitude (``bound: -6`` meant as dB)."""
    if ex.names(node):
        return
    c = ex.constant_value(value, path)
    if c > 0:
        return
    key = path.rsplit(".", 1)[-1]
    hint = (f"; for a bound in dB write {key}_db: {c:g} (|B| = {10.0 ** (c / 20.0):.4g})"
            if f"{key}_db" in _keys_of_kinds() else f"; a bound of x dB is the magnitude 10**(x/20) "
            f"({10.0 ** (c / 20.0):.4g} for {c:g} dB)")
    raise SpecError(f"expected a magnitude > 0 (the spec compares |f| with |bound|), got {c:g}{hint}", path)


def _known_names(node, known: set, path: str) -> None:
    unknown = ex.names(node) - known
    if unknown:
        listing = ", ".join(sorted(known - {ex.S}))
        raise SpecError(f"unknown name(s) {sorted(unknown)}; known: {listing}, s", path)


def _sampling(data: Any, parameters: dict) -> Sampling:
    if data is None:
        return Sampling()
    path = "sampling"
    _keys(data, path, ("vertices", "levels", "include_nominal", "grid", "grid_log"))
    for key in ("vertices", "include_nominal"):
        if key in data and not isinstance(data[key], bool):
            raise SpecError(f"expected true or false, got {_typename(data[key])}", f"{path}.{key}")
    uncertain = [p for p in parameters.values() if p.kind is ParameterKind.UNCERTAIN]
    names = [p.name for p in uncertain]
    levels: dict = {}
    for name, values in _mapping(data.get("levels"), f"{path}.levels").items():
        lpath = f"{path}.levels.{name}"
        if name not in names:
            raise SpecError(f"not an uncertain parameter; uncertain: {', '.join(names)}", lpath)
        if not isinstance(values, list) or not values:
            raise SpecError(f"expected a non-empty list of values, got {_typename(values)}", lpath)
        p = parameters[name]
        vals = []
        for j, v in enumerate(values):
            x = p.nominal if v == "nominal" else _number(v, f"{lpath}[{j}]")
            if not p.min <= x <= p.max:
                raise SpecError(f"level {x:g} is outside [{p.min:g}, {p.max:g}]", f"{lpath}[{j}]")
            vals.append(x)
        levels[name] = tuple(vals)
    grid: dict = {}
    for name, n in _mapping(data.get("grid"), f"{path}.grid").items():
        gpath = f"{path}.grid.{name}"
        if name not in names:
            raise SpecError(f"not an uncertain parameter; uncertain: {', '.join(names)}", gpath)
        k = _number(n, gpath)
        if k != int(k) or not 2 <= k <= 1000:
            raise SpecError(f"expected a whole number of levels between 2 and 1000, got {k:g}", gpath)
        grid[name] = int(k)
    grid_log = data.get("grid_log", [])
    if not isinstance(grid_log, list):
        raise SpecError(f"expected a list of parameter names, got {_typename(grid_log)}", f"{path}.grid_log")
    for j, name in enumerate(grid_log):
        if name not in grid:
            raise SpecError(f"{name!r} has no grid; grid_log lists parameters of sampling.grid "
                            f"({', '.join(grid) or 'none'})", f"{path}.grid_log[{j}]")
        if parameters[name].min <= 0:
            raise SpecError("logarithmic levels need min > 0", f"{path}.grid_log[{j}]")
    return Sampling(data.get("vertices", True), levels, data.get("include_nominal", True), grid, tuple(grid_log))


def _mapping(data: Any, path: str) -> Mapping:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping of parameter name → value, got {_typename(data)}", path)
    return data


def _check_settings(data: Any) -> CheckSettings:
    if data is None:
        return CheckSettings()
    path = "check"
    _keys(data, path, ("points_per_decade", "random_members", "seed", "tolerance_db", "worst_case_search",
                       "loop_margins", "instability_search", "tolerance_deg", "tolerance_step"))
    out = {}
    for key, lo, hi in (("points_per_decade", 10, 100000), ("random_members", 0, 10**7), ("seed", 0, 2**32 - 1)):
        if key in data:
            v = _number(data[key], f"{path}.{key}")
            if v != int(v) or not lo <= v <= hi:
                raise SpecError(f"expected a whole number in [{lo}, {hi}], got {v:g}", f"{path}.{key}")
            out[key] = int(v)
    if "tolerance_db" in data:
        v = _number(data["tolerance_db"], f"{path}.tolerance_db")
        if not 0 <= v <= 10:
            raise SpecError(f"expected a tolerance in [0, 10] dB, got {v:g}", f"{path}.tolerance_db")
        out["tolerance_db"] = v
    for key, hi, unit in (("tolerance_deg", 10.0, "degrees"), ("tolerance_step", 1.0, "of the response")):
        if key in data:
            v = _number(data[key], f"{path}.{key}")
            if not 0 <= v <= hi:
                raise SpecError(f"expected a tolerance in [0, {hi:g}] {unit}, got {v:g}", f"{path}.{key}")
            out[key] = v
    for key in ("worst_case_search", "loop_margins", "instability_search"):
        if key in data:
            if not isinstance(data[key], bool):
                raise SpecError("expected true or false", f"{path}.{key}")
            out[key] = data[key]
    return CheckSettings(**out)


def _validate_design(spec: Spec, design: Any, where: str) -> dict:
    if not isinstance(design, Mapping):
        raise SpecError(f"expected a mapping of tunable → value, got {_typename(design)}", where)
    out: dict = {}
    for key in design:
        if key in spec.derived_tunables:
            continue
        if key not in spec.tunables:
            close = difflib.get_close_matches(str(key), list(spec.tunables), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; tunables: {', '.join(spec.tunables)}"
            raise SpecError(f"unknown tunable {key!r}{hint}", f"{where}.{key}")
    for name, t in spec.tunables.items():
        path = f"{where}.{name}"
        if name in design:
            v = _number(design[name], path)
            if t.fixed is not None and v != t.fixed:
                raise SpecError(f"{name} is fixed at {t.fixed:g} {t.unit}".rstrip() + f", got {v:g}", path)
        elif t.fixed is not None:
            v = t.fixed
        else:
            raise SpecError(f"missing a value for the tunable {name!r}", where)
        if not t.min <= v <= t.max:
            raise SpecError(f"{v:g} is outside the bounds [{t.min:g}, {t.max:g}] {t.unit}".rstrip(), path)
        out[name] = v
    tied = _derived_values(spec, out)
    for key in design:
        if key in tied:
            v = _number(design[key], f"{where}.{key}")
            if not math.isclose(v, tied[key], rel_tol=1e-9, abs_tol=1e-300):
                raise SpecError(f"{key} is {spec.derived_tunables[key]} = {tied[key]:g}, got {v:g}", f"{where}.{key}")
    return out


def _derived_values(spec: Spec, design: Mapping) -> dict:
    """The tied and derived tunables' values at a design of the tunables (name → float)."""
    out: dict = {}

    def leaf(name):
        if name in design:
            return design[name]
        if name not in out:
            out[name] = float(ex.evaluate(spec.blocks[name], ex.NUMPY, leaf))
        return out[name]

    for name in spec.derived_tunables:
        leaf(name)
    return {name: out[name] for name in spec.derived_tunables}


def _check_proper(node, blocks: dict, path: str) -> None:
    """Reject a bound with more zeros than poles (it grows without limit with ω)."""
    from qftopt.expressions.zpk import ZpkOps, s_variable

    ops = ZpkOps(1)
    cache: dict = {}

    def leaf(name):
        if name == ex.S:
            return s_variable(1)
        if name not in cache:
            cache[name] = ex.evaluate(blocks[name], ops, leaf)
        return cache[name]

    try:
        with np.errstate(all="ignore"):
            z = ops.lift(ex.evaluate(node, ops, leaf))
    except ZeroDivisionError:
        raise SpecError("the bound divides by zero", path) from None
    except (ValueError, OverflowError, FloatingPointError, np.linalg.LinAlgError):
        return  # numerically degenerate: the checker's finiteness checks report it
    nz = int(np.sum(~np.isnan(z.zeros)))
    npo = int(np.sum(~np.isnan(z.poles)))
    if z.k[0] != 0 and nz > npo:
        raise SpecError(f"the bound is not proper ({nz} zeros, {npo} poles): it grows without limit with "
                        "frequency; add far-off poles, e.g. a factor 1/(s/1e6 + 1)", path)


def _convert_interop(data: Mapping) -> Mapping:
    """Replace python-control TransferFunction objects in blocks and spec entries (bounds, a
    prefilter) by expression strings."""
    def is_tf(v):
        return type(v).__module__.split(".")[0] == "control" and hasattr(v, "num") and hasattr(v, "den")

    blocks = data.get("blocks")
    specs = data.get("specs")
    hit = isinstance(blocks, Mapping) and any(is_tf(v) for v in blocks.values())
    hit = hit or (isinstance(specs, list) and any(isinstance(it, Mapping) and any(is_tf(v) for v in it.values())
                                                  for it in specs))
    if not hit:
        return data
    from qftopt.spec.tf_text import tf_to_expr

    out = dict(data)
    if isinstance(blocks, Mapping):
        out["blocks"] = {k: (tf_to_expr(v, f"blocks.{k}") if is_tf(v) else v) for k, v in blocks.items()}
    if isinstance(specs, list):
        new = []
        for i, it in enumerate(specs):
            if isinstance(it, Mapping):
                it = {k: (tf_to_expr(v, f"specs[{i}].{k}") if is_tf(v) else v) for k, v in it.items()}
            new.append(it)
        out["specs"] = new
    return out


def _expand_controllers(data: Mapping) -> Mapping:
    """Merge the blocks and tunables of the ``controller`` entries; expand ``objective: {hf_gain: name}``."""
    blocks, tunables, hf = st.expand_controllers(data.get("controller"), sampled.sampling_time(data))
    out = dict(data)
    if blocks:
        given_b = data.get("blocks") or {}
        given_t = data.get("tunables") or {}
        if not isinstance(given_b, Mapping):
            raise SpecError(f"expected a mapping of block name → expression, got {_typename(given_b)}", "blocks")
        if not isinstance(given_t, Mapping):
            raise SpecError(f"expected a mapping of tunable name → bounds, got {_typename(given_t)}", "tunables")
        for name in blocks:
            if name in given_b:
                raise SpecError(f"{name!r} is both a controller and a block", f"blocks.{name}")
        for name in tunables:
            tied = isinstance(given_t.get(name), Mapping) and ("tie" in given_t[name] or "expr" in given_t[name])
            if name in given_t and not tied:
                raise SpecError(f"{name!r} is generated by the controller structure; give its bounds in the "
                                "controller entry (or tie it: {tie: other_tunable})", f"tunables.{name}")
        out["blocks"] = {**blocks, **given_b}
        out["tunables"] = {**tunables, **given_t}
    obj = data.get("objective")
    if isinstance(obj, Mapping):
        _keys(obj, "objective", ("hf_gain",), ("hf_gain",))
        target = obj["hf_gain"]
        # a product of controller entries (Lead*N): the product of their high-frequency gains
        names = [n.strip() for n in target.split("*")] if isinstance(target, str) else [target]
        if not all(n in hf for n in names):
            raise SpecError(f"hf_gain needs the name of a controller entry, or a product of them (A*B); controllers: "
                            f"{', '.join(hf) or 'none'}", "objective.hf_gain")
        out["objective"] = hf[names[0]] if len(names) == 1 else "*".join(f"({hf[n]})" for n in names)
    return out
