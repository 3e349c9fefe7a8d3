"""The ``simulation:`` section of a spec: nonlinear closed-loop validation runs.

Parsed from ``spec.raw["simulation"]`` by :func:`parse_simulation`; every problem raises
:class:`~qftopt.errors.SpecError` with a key path ``simulation.…``. The format is documented
key by key in ``docs/simulation.md``; the model in ``docs/nonlinear_model.md``.

What the model takes (its controller gains, the member keys, the parameters assumed unless the
section sets them) comes from :mod:`qftopt.servo.model` (:data:`~qftopt.servo.model.SIMULATION_CONTROLLER`,
:data:`~qftopt.servo.model.SIMULATION_MEMBER_KEYS`, :data:`~qftopt.servo.model.SIMULATION_DEFAULTS`). The
report and the CLI reach this parser through :mod:`qftopt.validation` (``model: pneumatic``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from qftopt.errors import SpecError
from qftopt.spec.format import ParameterKind

MODEL = "pneumatic"
"""The ``simulation.model`` this section is read for."""
SCENARIO_KINDS = ("reference_step", "disturbance_step", "staircase")
SECTION_KEYS = ("model", "parameters", "controller", "prefilter", "sample_time", "output_step",
                "tolerance", "report", "members", "scenarios", "description")
PREFILTER_WORDS = ("fitted", "reference", "none")
"""``reference``: the spec's ``views.reference_prefilter``, held fixed."""
SCENARIO_KEYS = {
    "reference_step": ("kind", "size", "position", "t_step", "duration", "members", "prefilter", "description"),
    "disturbance_step": ("kind", "force", "load", "position", "t_step", "duration", "members", "prefilter",
                         "description"),
    "staircase": ("kind", "positions", "dwell", "t_step", "members", "prefilter", "description"),
}

#: Defaults of the section (documented in docs/simulation.md).
DEFAULT_T_STEP = 0.1
DEFAULT_DURATION = 3.0
DEFAULT_DWELL = 1.5
DEFAULT_OUTPUT_STEP = 1.0e-3
DEFAULT_TOLERANCE = 5.0e-3


@dataclass(frozen=True)
class Member:
    """One plant member to simulate: mass, friction, spool time constant, piston position.

    ``x_p`` is measured from mid-stroke (``V1o = V10 + A x_p``).
    """

    name: str
    M: float
    b: float
    tau_v: float
    x_p: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Scenario:
    """One simulation scenario.

    Attributes
    ----------
    name, kind : str
        ``kind`` is ``reference_step``, ``disturbance_step`` or ``staircase``.
    size : float
        Reference step size, m (``reference_step``).
    force : float
        Disturbance-force step, N (``disturbance_step``); ``load`` the force before it.
    position : float or None
        Piston position the run starts at, m; ``None``: each member's ``x_p``.
    positions : tuple of float
        Staircase levels, m (the run starts at rest at the first).
    dwell : float
        Time per stair, s.
    t_step : float
        Time of the (first) step, s.
    duration : float
        Simulated time, s.
    members : tuple of str
        Member names this scenario runs on.
    prefilter : str or tuple or None
        Overrides the section's ``prefilter`` for this scenario (``None``: the section's).
    """

    name: str
    kind: str
    t_step: float
    duration: float
    members: tuple
    size: float = 0.0
    force: float = 0.0
    load: float = 0.0
    position: float | None = None
    positions: tuple = ()
    dwell: float = 0.0
    prefilter: Any = None
    description: str = ""

    def start_position(self, member: Member) -> float:
        if self.kind == "staircase":
            return self.positions[0]
        return member.x_p if self.position is None else self.position

    def step_times(self) -> list:
        """Times at which the input changes, s."""
        if self.kind == "staircase":
            return [self.t_step + k * self.dwell for k in range(len(self.positions) - 1)]
        return [self.t_step]

    def to_dict(self) -> dict:
        d = {"name": self.name, "kind": self.kind, "t_step": self.t_step, "duration": self.duration,
             "members": list(self.members)}
        if self.kind == "reference_step":
            d.update(size=self.size, position=self.position)
        elif self.kind == "disturbance_step":
            d.update(force=self.force, load=self.load, position=self.position)
        else:
            d.update(positions=list(self.positions), dwell=self.dwell)
        if self.prefilter is not None:
            d["prefilter"] = _prefilter_data(self.prefilter)
        return d


@dataclass(frozen=True)
class SimulationSpec:
    """The validated ``simulation:`` section.

    Attributes
    ----------
    model : str
        ``"pneumatic"`` (:mod:`qftopt.servo.model`).
    overrides : dict
        Model parameter overrides as given, merged over the model's ``SIMULATION_DEFAULTS``.
    params : PneumaticParams
        The base model parameters (members change ``M, b, tau_v``).
    controller : dict
        Controller gain (the model's ``SIMULATION_CONTROLLER``) → tunable name (or a number).
    prefilter : str or tuple
        ``"fitted"``, ``"reference"``, ``"none"`` or ``(num, den)``.
    sample_time : float or None
        Controller sample time Ts, s (zero-order hold); ``None``: continuous.
    output_step : float
        Output grid, s.
    tolerance : float
        Small-signal agreement tolerance: max |nonlinear − linear| ≤ tolerance × scale.
    report : bool
        Whether the HTML report includes the section.
    members : dict of Member
    scenarios : dict of Scenario
    """

    model: str
    overrides: dict
    params: Any
    controller: dict
    prefilter: Any
    sample_time: float | None
    output_step: float
    tolerance: float
    report: bool
    members: dict
    scenarios: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        pre = _prefilter_data(self.prefilter)
        return {"model": self.model, "parameters": dict(self.overrides), "controller": dict(self.controller),
                "prefilter": pre, "sample_time": self.sample_time, "output_step": self.output_step,
                "tolerance": self.tolerance, "supply_pressure_Pa_abs": self.params.Ps,
                "valve_gain_Kf_m": self.params.Kf,
                "members": {n: m.to_dict() for n, m in self.members.items()},
                "scenarios": {n: s.to_dict() for n, s in self.scenarios.items()}}


def parse_simulation(spec) -> SimulationSpec | None:
    """Validate ``spec.raw["simulation"]``.

    Returns
    -------
    SimulationSpec or None
        ``None`` if the spec has no section.

    Raises
    ------
    SpecError
        With the key path ``simulation.…`` and the spec's file.
    """
    data = spec.raw.get("simulation")
    if data is None:
        return None
    try:
        return _parse(spec, data)
    except SpecError as err:
        raise err.with_file(spec.file) from None


# --------------------------------------------------------------------------- helpers


def _typename(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(type(value),
                                                                                       type(value).__name__)


def _keys(data: Any, path: str, allowed: tuple, required: tuple = ()) -> Mapping:
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping, got {_typename(data)}", path)
    for key in data:
        if not isinstance(key, str):
            raise SpecError(f"keys must be strings, got {key!r}", path)
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(allowed)}"
            raise SpecError(f"unknown key {key!r}{hint}", f"{path}.{key}")
    for key in required:
        if key not in data:
            raise SpecError(f"missing required key {key!r}", path)
    return data


def _number(value: Any, path: str, positive: bool = False, nonzero: bool = False) -> float:
    from qftopt.expressions import expr as ex

    if isinstance(value, bool) or value is None or isinstance(value, (list, dict)):
        raise SpecError(f"expected a number, got {_typename(value)}", path)
    v = float(ex.constant_value(value, path))
    if not math.isfinite(v):
        raise SpecError(f"expected a finite number, got {v}", path)
    if positive and v <= 0:
        raise SpecError(f"expected a positive number, got {v:g}", path)
    if nonzero and v == 0:
        raise SpecError("expected a nonzero number", path)
    return v


def _name(value: Any, path: str) -> str:
    if not isinstance(value, str) or not value.isidentifier():
        raise SpecError(f"expected a name (letters, digits, _), got {value!r}", path)
    return value


def _within_stops(x: float, params, path: str, what: str = "position") -> float:
    if not params.x_min <= x <= params.x_max:
        raise SpecError(f"{what} {x:g} m is outside the end stops [{params.x_min:g}, {params.x_max:g}] m", path)
    return x


# --------------------------------------------------------------------------- parsing


def _prefilter_data(pre):
    return pre if isinstance(pre, str) else {"num": list(pre[0]), "den": list(pre[1])}


def _prefilter(pre: Any, ppath: str):
    if isinstance(pre, str):
        if pre not in PREFILTER_WORDS:
            raise SpecError(f"expected one of {', '.join(PREFILTER_WORDS)} or {{num: [...], den: [...]}}, "
                            f"got {pre!r}", ppath)
        return pre
    _keys(pre, ppath, ("num", "den"), ("num", "den"))
    coeffs = []
    for key in ("num", "den"):
        v = pre[key]
        if not isinstance(v, list) or not v:
            raise SpecError(f"expected a non-empty list of coefficients (highest power first), got "
                            f"{_typename(v)}", f"{ppath}.{key}")
        coeffs.append(tuple(_number(c, f"{ppath}.{key}[{i}]") for i, c in enumerate(v)))
    num, den = coeffs
    if den[0] == 0:
        raise SpecError("the leading denominator coefficient must be nonzero", f"{ppath}.den[0]")
    if len(num) > len(den):
        raise SpecError("the prefilter must be proper (len(num) <= len(den))", ppath)
    if den[-1] == 0:
        raise SpecError("F(0) must be finite (the constant denominator coefficient is 0)", f"{ppath}.den")
    return (num, den)


def _parse(spec, data: Any) -> SimulationSpec:
    from qftopt.servo import model as module
    from qftopt.validation import model_named

    path = "simulation"
    model = data.get("model", MODEL) if isinstance(data, Mapping) else MODEL
    if model != MODEL:  # another model's section, with that model's keys
        other = model_named(model, f"{path}.model")  # an unknown name: the registry's error
        raise SpecError(f"{model!r} is {other.title}; this parser reads the section of {MODEL!r} "
                        "(qftopt.validation.spec_validation picks the model's own)", f"{path}.model")
    _keys(data, path, SECTION_KEYS, ("scenarios",))
    PneumaticParams = module.PneumaticParams

    # model parameters
    given = data.get("parameters") or {}
    if not isinstance(given, Mapping):
        raise SpecError(f"expected a mapping of model parameter → value, got {_typename(given)}",
                        f"{path}.parameters")
    names = [f.name for f in dataclasses.fields(PneumaticParams) if f.init]
    overrides = dict(module.SIMULATION_DEFAULTS)
    for key, value in given.items():
        kpath = f"{path}.parameters.{key}"
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; model parameters: {', '.join(names)}"
            raise SpecError(f"unknown model parameter {key!r}{hint}", kpath)
        overrides[key] = None if (key == "Kf" and value is None) else _number(value, kpath)
    try:
        params = PneumaticParams.from_mapping(overrides)
    except ValueError as exc:
        msg = str(exc)
        bad = next((k for k in given if f".{k} " in msg or f"{k!r}" in msg), None)
        raise SpecError(msg, f"{path}.parameters" + (f".{bad}" if bad else "")) from None

    # controller mapping: gain -> tunable (or a number)
    ctrl_raw = data.get("controller") or {}
    _keys(ctrl_raw, f"{path}.controller", module.SIMULATION_CONTROLLER)
    controller = {}
    for key in module.SIMULATION_CONTROLLER:
        value = ctrl_raw.get(key, key)
        kpath = f"{path}.controller.{key}"
        if isinstance(value, str) and value.isidentifier():
            if value not in spec.tunables:
                raise SpecError(f"{value!r} is not a tunable; tunables: {', '.join(spec.tunables)}", kpath)
            controller[key] = value
        else:
            controller[key] = _number(value, kpath)

    prefilter = _prefilter(data.get("prefilter", "fitted"), f"{path}.prefilter")

    ts = data.get("sample_time")
    if ts is not None:
        ts = _number(ts, f"{path}.sample_time", positive=True)
        if ts > 0.1:
            raise SpecError(f"a sample time of {ts:g} s is far slower than the loop (at most 0.1 s)",
                            f"{path}.sample_time")
    out_step = _number(data.get("output_step", DEFAULT_OUTPUT_STEP), f"{path}.output_step", positive=True)
    if not 1e-6 <= out_step <= 0.1:
        raise SpecError(f"expected an output step in [1e-6, 0.1] s, got {out_step:g}", f"{path}.output_step")
    if ts is not None:
        out_step = ts
    tol = _number(data.get("tolerance", DEFAULT_TOLERANCE), f"{path}.tolerance", positive=True)
    if tol >= 1:
        raise SpecError(f"expected a relative tolerance below 1, got {tol:g}", f"{path}.tolerance")
    report = data.get("report", True)
    if not isinstance(report, bool):
        raise SpecError(f"expected true or false, got {_typename(report)}", f"{path}.report")

    members = _members(spec, data.get("members"), params, f"{path}.members", module.SIMULATION_MEMBER_KEYS)
    scenarios = _scenarios(data.get("scenarios"), members, params, out_step, f"{path}.scenarios")
    return SimulationSpec(model, overrides, params, controller, prefilter, ts, out_step, tol, report,
                          members, scenarios)


def _member_value(spec, key: str, value: Any, params, path: str) -> float:
    if key == "x_p":
        lim = _xp_range(spec, params)
        if isinstance(value, str) and value in ("min", "nominal", "max"):
            if lim is None:
                raise SpecError("'min'/'max' positions need an uncertain V1o in the spec's parameters", path)
            return {"min": lim[0], "nominal": lim[1], "max": lim[2]}[value]
        return _within_stops(_number(value, path), params, path)
    p = spec.parameters.get(key)
    if isinstance(value, str) and value in ("min", "nominal", "max"):
        if p is None or p.kind not in (ParameterKind.UNCERTAIN, ParameterKind.FIXED):
            raise SpecError(f"{value!r} needs {key!r} among the spec's parameters", path)
        return float(p.value if p.kind is ParameterKind.FIXED else getattr(p, value))
    v = _number(value, path, positive=(key != "b"))
    if p is not None and p.kind is ParameterKind.UNCERTAIN:
        slack = 1e-9 * max(abs(p.min), abs(p.max))
        if not p.min - slack <= v <= p.max + slack:
            raise SpecError(f"{v:g} is outside the family's range [{p.min:g}, {p.max:g}] {p.unit}".rstrip(), path)
    if key == "b" and v < 0:
        raise SpecError(f"expected a number >= 0, got {v:g}", path)
    return v


def _xp_range(spec, params):
    """Piston positions of the spec's V1o range (min, nominal, max), m, or None."""
    p = spec.parameters.get("V1o")
    if p is None or p.kind is not ParameterKind.UNCERTAIN:
        return None
    return tuple((v - params.V10) / params.A for v in (p.min, p.nominal, p.max))


def _members(spec, data: Any, params, path: str, keys: tuple) -> dict:
    defaults = {"M": params.M, "b": params.b, "tau_v": params.tau_v, "x_p": 0.0}
    if data is None:
        return {"nominal": Member("nominal", **defaults)}
    if not isinstance(data, Mapping) or not data:
        raise SpecError(f"expected a non-empty mapping of member name → values, got {_typename(data)}", path)
    out = {}
    for name, values in data.items():
        mpath = f"{path}.{name}"
        _name(name, path)
        values = {} if values is None else values
        _keys(values, mpath, keys)
        vals = dict(defaults)
        for key, value in values.items():
            vals[key] = _member_value(spec, key, value, params, f"{mpath}.{key}")
        out[name] = Member(name, **vals)
    return out


def _scenarios(data: Any, members: dict, params, out_step: float, path: str) -> dict:
    from qftopt.servo.model import equilibrium

    if not isinstance(data, Mapping) or not data:
        raise SpecError(f"expected a non-empty mapping of scenario name → settings, got {_typename(data)}", path)
    out = {}
    for name, item in data.items():
        spath = f"{path}.{name}"
        _name(name, path)
        if not isinstance(item, Mapping):
            raise SpecError(f"expected a mapping, got {_typename(item)}", spath)
        kind = item.get("kind")
        if kind not in SCENARIO_KINDS:
            close = difflib.get_close_matches(str(kind), SCENARIO_KINDS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise SpecError(f"expected one of {', '.join(SCENARIO_KINDS)}, got {kind!r}{hint}", f"{spath}.kind")
        _keys(item, spath, SCENARIO_KEYS[kind],
              {"reference_step": ("size",), "disturbance_step": ("force",), "staircase": ("positions",)}[kind])
        mnames = item.get("members")
        if mnames is None:
            mnames = tuple(members)
        else:
            if not isinstance(mnames, list) or not mnames:
                raise SpecError(f"expected a non-empty list of member names, got {_typename(mnames)}",
                                f"{spath}.members")
            for i, m in enumerate(mnames):
                if not isinstance(m, str) or m not in members:
                    raise SpecError(f"unknown member {m!r}; members: {', '.join(members)}", f"{spath}.members[{i}]")
            mnames = tuple(mnames)
        t_step = _number(item.get("t_step", DEFAULT_T_STEP), f"{spath}.t_step")
        if not 0 <= t_step <= 1e4:
            raise SpecError(f"expected a time in [0, 1e4] s, got {t_step:g}", f"{spath}.t_step")
        t_step = round(t_step / out_step) * out_step  # on the output grid (inputs change at grid points)
        kw: dict = {"description": str(item.get("description", ""))}
        if item.get("prefilter") is not None:
            kw["prefilter"] = _prefilter(item["prefilter"], f"{spath}.prefilter")
        if kind == "staircase":
            pos = item["positions"]
            if not isinstance(pos, list) or len(pos) < 2:
                raise SpecError(f"expected a list of at least two positions (m), got {_typename(pos)}",
                                f"{spath}.positions")
            levels = tuple(_within_stops(_number(v, f"{spath}.positions[{i}]"), params,
                                         f"{spath}.positions[{i}]") for i, v in enumerate(pos))
            dwell = _number(item.get("dwell", DEFAULT_DWELL), f"{spath}.dwell", positive=True)
            if dwell > 1e4:
                raise SpecError(f"expected a dwell of at most 1e4 s, got {dwell:g}", f"{spath}.dwell")
            dwell = max(round(dwell / out_step), 1) * out_step
            duration = t_step + (len(levels) - 1) * dwell
            if duration / out_step > 2e6:
                raise SpecError("too many output points (duration / output_step > 2e6)", f"{spath}.dwell")
            kw.update(positions=levels, dwell=dwell)
        else:
            duration = _number(item.get("duration", DEFAULT_DURATION), f"{spath}.duration", positive=True)
            if duration <= t_step:
                raise SpecError(f"duration {duration:g} s must exceed t_step {t_step:g} s", f"{spath}.duration")
            if duration / out_step > 2e6:
                raise SpecError("too many output points (duration / output_step > 2e6)", f"{spath}.duration")
            position = item.get("position")
            if position is not None:
                position = _within_stops(_number(position, f"{spath}.position"), params, f"{spath}.position")
            kw["position"] = position
            starts = [position] if position is not None else [members[m].x_p for m in mnames]
            if kind == "reference_step":
                size = _number(item["size"], f"{spath}.size", nonzero=True)
                for x in starts:
                    _within_stops(x + size, params, f"{spath}.size", "the step's target")
                kw["size"] = size
            else:
                force = _number(item["force"], f"{spath}.force", nonzero=True)
                load = _number(item.get("load", 0.0), f"{spath}.load")
                for f_, key in ((load, "load"), (load + force, "force")):
                    try:
                        equilibrium(params, 0.0, f_)
                    except ValueError:
                        raise SpecError(f"a load of {f_:g} N cannot be held by the chambers "
                                        f"(chamber pressures Pb ± F/(2A) must stay inside (Pa, Ps))", f"{spath}.{key}") from None
                kw.update(force=force, load=load)
        out[name] = Scenario(name, kind, t_step, duration, mnames, **kw)
    return out
