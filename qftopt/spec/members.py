"""The plant family: members as arrays of parameter values.

A :class:`Family` holds ``n`` members; every parameter (fixed, uncertain, scenario and
derived) is an array of length ``n``. Design members are the vertices of the uncertain box
(optionally with extra levels, or a parameter grid) in every scenario, plus the nominal
member; checking adds seeded random members drawn uniformly from the box. With measured
blocks, every parametric member is taken with every measured plant (the product), the
index of the measured plant in the value column :data:`~qftopt.spec.format.MEASURED_KEY`;
the nominal member takes the first measured plant.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.errors import SpecError
from qftopt.spec.format import MEASURED_KEY, ParameterKind, Spec


@dataclass
class Family:
    """A set of plant members.

    Attributes
    ----------
    values : dict
        Parameter name → float array of shape ``(n,)``.
    scenario : numpy.ndarray
        Scenario name of each member (object array).
    origin : numpy.ndarray
        How each member was made: ``"nominal"``, ``"vertex"``, ``"random"``, ``"search"``...
    """

    values: dict
    scenario: np.ndarray
    origin: np.ndarray

    def __len__(self) -> int:
        return len(self.scenario)

    def member(self, i: int, names: list[str] | None = None) -> dict:
        """Member ``i`` as {"scenario": ..., name: value} for the given names (all by default)."""
        keys = names if names is not None else list(self.values)
        out = {"scenario": str(self.scenario[i])} if self.scenario[i] else {}
        out.update({k: float(self.values[k][i]) for k in keys})
        return out

    def take(self, index) -> "Family":
        """A sub-family with the members at ``index``."""
        index = np.asarray(index, dtype=int)
        return Family({k: v[index] for k, v in self.values.items()}, self.scenario[index], self.origin[index])


def concat(families: list[Family]) -> Family:
    """Join families (with the same parameters) into one."""
    families = [f for f in families if len(f)]
    keys = list(families[0].values)
    return Family(
        {k: np.concatenate([f.values[k] for f in families]) for k in keys},
        np.concatenate([f.scenario for f in families]),
        np.concatenate([f.origin for f in families]),
    )


def from_uncertain(spec: Spec, scenario: str, table: dict, origin: str, measured: str = "all") -> Family:
    """Build members of one scenario from arrays of the uncertain parameters.

    Parameters
    ----------
    spec : Spec
    scenario : str
        Scenario name (``""`` if the spec has none).
    table : dict
        Uncertain parameter name → array (all the same length); missing ones take nominal.
    origin : str
        Label stored per member.
    measured : {"all", "first"}
        With measured blocks: each member with every measured plant, or with the first only.
    """
    n = len(next(iter(table.values()))) if table else 1
    if spec.measured_labels and measured == "all":
        count = len(spec.measured_labels)
        table = {k: np.repeat(np.asarray(v, dtype=float), count) for k, v in table.items()}
        fam = from_uncertain(spec, scenario, table, origin, measured="first") if table else concat(
            [from_uncertain(spec, scenario, table, origin, measured="first")] * count)
        fam.values[MEASURED_KEY] = np.tile(np.arange(count, dtype=float), n)
        return fam
    values: dict = {}
    scen_values = spec.scenarios.get(scenario, {})
    for p in spec.parameters.values():
        if p.kind is ParameterKind.FIXED:
            values[p.name] = np.full(n, p.value)
        elif p.kind is ParameterKind.UNCERTAIN:
            values[p.name] = np.asarray(table.get(p.name, np.full(n, p.nominal)), dtype=float)
        elif p.kind is ParameterKind.SCENARIO:
            values[p.name] = np.full(n, scen_values[p.name])
    derived = [p for p in spec.parameters.values() if p.kind is ParameterKind.DERIVED]
    pending = list(derived)
    while pending:
        progress = False
        for p in list(pending):
            refs = ex.names(p.expr)
            if refs <= set(values):
                with np.errstate(all="ignore"):
                    v = ex.evaluate(p.expr, ex.NUMPY, lambda name: values[name])
                v = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
                if not np.all(np.isfinite(v)):
                    raise SpecError("evaluates to a non-finite value (division by zero?) for some member",
                                    f"parameters.{p.name}")
                values[p.name] = v
                pending.remove(p)
                progress = True
        if not progress:  # pragma: no cover - cycles are rejected at load time
            raise SpecError("circular derived parameters", "parameters")
    ordered = {name: values[name] for name in spec.parameters}
    if spec.measured_labels:
        ordered[MEASURED_KEY] = np.zeros(n)
    return Family(ordered, np.full(n, scenario, dtype=object), np.full(n, origin, dtype=object))


def nominal(spec: Spec) -> Family:
    """The nominal member (nominal values, nominal scenario)."""
    return from_uncertain(spec, spec.nominal_scenario or "", {}, "nominal", measured="first")


def design_members(spec: Spec) -> Family:
    """The members the optimizer starts from: nominal, then the vertex/level/grid product per scenario."""
    parts = [nominal(spec)] if spec.sampling.include_nominal else []
    levels = {}
    for p in (spec.parameters[n] for n in spec.uncertain):
        if p.name in spec.sampling.grid:
            n = spec.sampling.grid[p.name]
            lv = list(np.geomspace(p.min, p.max, n) if p.name in spec.sampling.grid_log
                      else np.linspace(p.min, p.max, n))
        elif spec.sampling.vertices:
            lv = [p.min, p.max]
        else:
            lv = []
        lv += list(spec.sampling.levels.get(p.name, ()))
        if not lv:
            lv = [p.nominal]
        levels[p.name] = sorted(set(lv))
    if spec.uncertain:
        combos = np.array(list(itertools.product(*levels.values())), dtype=float)
        table = {name: combos[:, j] for j, name in enumerate(levels)}
    else:
        table = {}
    for scenario in spec.scenario_names:
        parts.append(from_uncertain(spec, scenario, table, "vertex"))
    if not parts:
        raise SpecError("sampling gives no members", "sampling")
    return dedupe(concat(parts))


def random_members(spec: Spec, n: int, seed: int) -> Family | None:
    """``n`` members per scenario drawn uniformly from the uncertain box (seeded).

    Returns ``None`` when there is nothing to draw (no uncertain parameter, or ``n = 0``).
    """
    if n == 0 or not spec.uncertain:
        return None
    rng = np.random.default_rng(seed)
    parts = []
    for scenario in spec.scenario_names:
        table = {}
        for name in spec.uncertain:
            p = spec.parameters[name]
            table[name] = rng.uniform(p.min, p.max, n)
        parts.append(from_uncertain(spec, scenario, table, "random"))
    return concat(parts)


def dedupe(family: Family) -> Family:
    """Drop repeated members (same scenario and parameter values), keeping the first."""
    keys = list(family.values)
    seen = {}
    keep = []
    for i in range(len(family)):
        key = (family.scenario[i],) + tuple(float(family.values[k][i]) for k in keys)
        if key not in seen:
            seen[key] = i
            keep.append(i)
    return family.take(keep)


def unit_coordinates(spec: Spec, family: Family) -> np.ndarray:
    """Uncertain parameters mapped to [0, 1]^k, shape ``(n, k)``."""
    cols = []
    for name in spec.uncertain:
        p = spec.parameters[name]
        cols.append((family.values[name] - p.min) / (p.max - p.min))
    return np.stack(cols, axis=1) if cols else np.zeros((len(family), 0))


def from_unit(spec: Spec, scenario: str, u: np.ndarray, origin: str) -> Family:
    """Members of one scenario from unit coordinates ``u`` of shape ``(n, k)``."""
    u = np.clip(np.atleast_2d(u), 0.0, 1.0)
    table = {}
    for j, name in enumerate(spec.uncertain):
        p = spec.parameters[name]
        table[name] = p.min + u[:, j] * (p.max - p.min)
    if not table:
        table = {}
    fam = from_uncertain(spec, scenario, table, origin)
    if not spec.uncertain and len(u) > 1:
        fam = concat([fam] * len(u))
    return fam
