"""Fuzzing: hostile mutations of specs/paper.yaml never crash qftopt.

Every mutation of the paper's spec (loaded as a dict) must give either a valid result —
``load_spec`` succeeds and ``check`` returns a report or raises :class:`SpecError` — or a
:class:`SpecError` whose ``.path`` names a key path that exists in the mutated structure
(or whose parent does, for a missing key), on one line. Any other exception is a bug.

Mutations: deleting keys and list items, swapping types, zero/negative/NaN/inf/huge
numbers, broken and non-rational expressions, empty lists and mappings, duplicate and
colliding names, renamed keys (unicode junk, non-strings, ``s``), cyclic derived parameters
and blocks, wrong nesting (subtrees moved or wrapped), unknown keys.

The hypothesis profile is fixed (derandomized, bounded examples, no deadline, no example
database) so CI runs the same inputs every time. ``QFTOPT_FUZZ_SCALE=10`` runs ten times
as many examples locally.
"""

from __future__ import annotations

import copy
import os
import re
import subprocess
import sys

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import event as _hypothesis_event
from hypothesis.control import currently_in_test_context
from hypothesis import strategies as st

import qftopt
from qftopt.verify.check import CheckReport
from qftopt.errors import SpecError
from qftopt.spec.format import CheckSettings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "specs", "paper.yaml")
with open(PAPER, encoding="utf-8") as _fh:
    RAW = yaml.safe_load(_fh)

SCALE = float(os.environ.get("QFTOPT_FUZZ_SCALE", "1"))
FAST = CheckSettings(points_per_decade=20, random_members=5, worst_case_search=False)
FAST_YAML = {"points_per_decade": 20, "random_members": 5, "seed": 0, "worst_case_search": False}

PROFILE = settings(
    derandomize=True,
    deadline=None,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)


def _n(count: int) -> int:
    return max(1, int(count * SCALE))


def event(label: str) -> None:
    """Record an outcome for ``--hypothesis-show-statistics`` (a no-op outside hypothesis)."""
    if currently_in_test_context():
        _hypothesis_event(label)


# ----------------------------------------------------------------------------- junk pools

NAMES = sorted(
    set(RAW["parameters"]) | set(RAW["tunables"]) | set(RAW["blocks"])
    | set(RAW["scenarios"]["centred"]) | set(RAW["scenarios"])
)
BLOCKS = list(RAW["blocks"])

JUNK_NUMBERS = [
    0, -1, 1, 2, 0.0, -0.0, -1e-300, 5e-324, 1e-300, 1e300, -1e300, 1.7976931348623157e308,
    -1.7976931348623157e308, float("nan"), float("inf"), float("-inf"), 2**63, -(2**63),
    10**400, -(10**400), 1000, 100001, 10**7, 0.5, 1e-12,
]
JUNK_EXPRESSIONS = [
    "", "   ", "nan", "inf", "-inf", "1e400", "-1e400", "1/0", "0/0", "0*s", "1/(s-s)", "s/s",
    "s**0.5", "s**s", "s**65", "s**-65", "s**-1", "(s+1)**-3", "2**64", "(1e200)**2", "1e10**64",
    "0**-1", "(1/3)**64", "9" * 5000, "1" * 400, "1e308*10", "sqrt(s)", "abs(s)", "exp(-s)",
    "s.real", "s[0]", "s < 1", "s == 1", "1 if s else 2", "lambda: 0", "s @ s", "s // 2", "s % 2",
    "__import__('os').system('false')", "(", ")", "s +", "* s", "1j", "2j*s", "'text'", "b'x'",
    "True", "None", "[1, 2]", "{1: 2}", "x := 1", "not s", "s and 1", "~s", "s << 1", "-(-(-s))",
    "Kp", "T", "s", "ℌ", "Ｋｐ", "ｓ", "Kp\u200b", "K\u0301p", "\x00", "\ud800", "\u202eKp", "💥",
    "a\nb", "s\r\n+1", "#comment", "s # comment", "+".join(["s"] * 3000), "(" * 150 + "s" + ")" * 150,
    "-" * 2000 + "s", "((s+1)*" * 90 + "1" + ")" * 90, "unknown_name", "1e-5", "5e-5", "1/15",
    "T/T", "T - T", "1/(T - T)", "Gc/0", "G1*0", "LO/(1 + LO + LI) + 1/s", "s**64 + 1",
]
JUNK_NAMES = [
    "s", "", " ", "1abc", "a b", "a.b", "a[0]", "Kp\n", "a\nb", "é", "ℌ", "ｓ", "Ｋｐ", "K\u0301p",
    "💥", "\u202eKp", "\x00", "__class__", "None", "True", "lambda", "if", "x" * 300,
    1, 0, -1, 1.5, None, True, False,
] + NAMES
JUNK_CONTAINERS = [
    [], {}, [[]], [{}], {"": None}, [1, 2], ["a", None], {"a": 1}, {"min": 1, "max": 0},
    {"min": 0, "max": 1}, {"min": "nan", "max": 1}, {"value": "x"}, {"expr": "s"},
    {"expr": "V1o"}, {"min": 1, "nominal": 5, "max": 2}, {"name": "x", "kind": "upper"},
    {"points_per_decade": 0}, {"min": 1e-300, "max": 1e300}, [0.5, 1, 2], [0, -1], [float("nan")],
]
JUNK_STRINGS = ["", "x", "upper", "lower", "spread", "nominal", "hand", "centred", "offset", "Upper",
                "ünïcödé", "\u0000", "\t", "😀" * 3, "yes", "no", "null", "~"]
JUNK_ANY = JUNK_NUMBERS + JUNK_EXPRESSIONS + JUNK_CONTAINERS + JUNK_STRINGS + [None, True, False]

SUFFIXES = ["**0.5", "**s", ")", "(", " + unknown_name", "/0", "*0", "**64", "**-1", ".real", "(s)",
            "[0]", " if s else 1", "@s", " + T", " + G1", " - LO", "*Gc", "**2", "**65", "//2", "<1",
            " + M", " + Kp", ",", ";", "\n", "é", "💥"]
WRAPPERS = ["sqrt({})", "({})**0.5", "abs({})", "({})**65", "({})**3", "1/({})", "({})-({})", "({})/({})",
            "({})*0", "-({})", "[{}]", "{}.conj()", "({}) if 1 else 0", "(({})"]
JUNK_CHARS = list("()+-*/.,;:[]{}<>=!@#$%^&|~`'\"\\ \t\n0123456789eEsjJ_") + ["é", "ℌ", "ｓ", "\x00", "💥"]
OPTIONAL_KEYS = ["nominal", "fixed", "initial", "scale", "log", "unit", "description", "label",
                 "design_frequencies", "points_per_decade", "bound", "upper", "lower", "levels", "grid",
                 "vertices", "include_nominal", "seed", "tolerance_db", "worst_case_search", "starts",
                 "value", "expr", "min", "max", "nominal_scenario", "scenarios", "sampling", "check",
                 "solve", "reference_designs", "name", "kind", "omega", "unknown_key", "Kp", "M"]
IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


# ----------------------------------------------------------------------------- structure walking

def _locations(obj, prefix=()):
    """Every location (tuple of keys / indices) in a nested structure, the root included."""
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _locations(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _locations(v, prefix + (i,))
    return out


def _get(obj, loc):
    for k in loc:
        obj = obj[k]
    return obj


def _set(root, loc, value):
    if not loc:
        return value
    _get(root, loc[:-1])[loc[-1]] = value
    return root


def _path_strings(obj, prefix=""):
    """Key paths in qftopt's notation (``specs[2].bound``) of every location."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _path_strings(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _path_strings(v, f"{prefix}[{i}]")


_LAST = re.compile(r"^(.*?)(?:\[\d+\]|\.[^.\[\]]*|^[^.\[\]]*)$", re.S)


def _parent(path: str) -> str:
    m = _LAST.match(path)
    return m.group(1) if m else ""


def _is_one_line(text: str) -> bool:
    return "\n" not in text and "\r" not in text


def assert_sensible(err: SpecError, data) -> None:
    """A SpecError must be one line and name a key path of ``data`` (or of its parent)."""
    assert isinstance(err, SpecError)
    assert _is_one_line(str(err)), f"SpecError is not one line: {str(err)!r}"
    if not isinstance(data, dict):
        return  # the top is not a mapping: there is no key path to name
    path = err.path
    assert path, f"SpecError without a key path: {err}"
    if path == "<top>":
        return
    paths = set(_path_strings(data))
    assert path in paths or _parent(path) in paths, f"path {path!r} is not in the mutated spec: {err}"


# ----------------------------------------------------------------------------- mutations

def _text_mutation(data, text: str) -> str:
    kind = data.draw(st.sampled_from(["insert", "delete", "suffix", "wrap", "rename", "replace"]))
    if kind == "insert":
        i = data.draw(st.integers(0, len(text)))
        return text[:i] + data.draw(st.sampled_from(JUNK_CHARS)) + text[i:]
    if kind == "delete" and text:
        i = data.draw(st.integers(0, len(text) - 1))
        j = data.draw(st.integers(i + 1, len(text)))
        return text[:i] + text[j:]
    if kind == "suffix":
        return text + data.draw(st.sampled_from(SUFFIXES))
    if kind == "wrap":
        return data.draw(st.sampled_from(WRAPPERS)).replace("{}", text)
    if kind == "rename":
        found = IDENT.findall(text)
        if found:
            old = data.draw(st.sampled_from(found))
            new = data.draw(st.sampled_from(NAMES + ["s", "unknown", "ℌ", "Ｋｐ", "s1", "S"]))
            return re.sub(rf"\b{re.escape(old)}\b", new, text)
    return data.draw(st.sampled_from(JUNK_EXPRESSIONS))


def _junk_value(data):
    return data.draw(st.one_of(
        st.sampled_from(JUNK_ANY),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(10**30), max_value=10**30),
        st.text(max_size=12),
    ))


def _mutate_at(data, root, loc):
    """Apply one random mutation at ``loc``; returns the new root."""
    value = _get(root, loc)
    parent = _get(root, loc[:-1]) if loc else None
    ops = ["replace", "wrap", "container"]
    if loc:
        ops += ["delete", "delete", "move"]
    if isinstance(parent, dict):
        ops += ["rename", "rename"]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        ops += ["number", "number", "number", "to_string"]
    if isinstance(value, str):
        ops += ["text", "text", "text", "to_number"]
    if isinstance(value, dict):
        ops += ["add_key", "add_key", "to_list", "unwrap", "empty"]
    if isinstance(value, list):
        ops += ["duplicate", "duplicate", "to_dict", "unwrap", "empty", "append"]
    op = data.draw(st.sampled_from(ops))

    if op == "replace":
        return _set(root, loc, _junk_value(data))
    if op == "wrap":
        how = data.draw(st.sampled_from(["list", "value", "expr", "min", "other"]))
        wrapped = {"list": [value], "value": {"value": value}, "expr": {"expr": value},
                   "min": {"min": value, "max": value}, "other": {"x": value}}[how]
        return _set(root, loc, wrapped)
    if op == "container":
        return _set(root, loc, copy.deepcopy(data.draw(st.sampled_from(JUNK_CONTAINERS))))
    if op == "delete":
        del parent[loc[-1]]
        return root
    if op == "move":  # wrong nesting: put another subtree here
        others = [l for l in _locations(root) if l and l[:len(loc)] != loc]
        if others:
            src = data.draw(st.sampled_from(others))
            return _set(root, loc, copy.deepcopy(_get(root, src)))
        return root
    if op == "rename":
        new = data.draw(st.sampled_from(JUNK_NAMES + list(parent)))
        items = [(new if k == loc[-1] else k, v) for k, v in parent.items()]
        parent.clear()
        parent.update(items)
        return root
    if op == "number":
        how = data.draw(st.sampled_from(["neg", "zero", "huge", "tiny", "nan", "inf", "bigint", "junk"]))
        big = abs(value) > 1e300
        new = {"neg": -value, "zero": 0, "huge": 10**400 if big else value * 1e300 if value else 1e300,
               "tiny": 0 if big else value * 1e-300, "nan": float("nan"), "inf": float("inf"), "bigint": 10**400,
               "junk": data.draw(st.sampled_from(JUNK_NUMBERS))}[how]
        return _set(root, loc, new)
    if op == "to_string":
        return _set(root, loc, data.draw(st.sampled_from([str(value), repr(value), f"{value}*s", f"({value}"])))
    if op == "text":
        return _set(root, loc, _text_mutation(data, value))
    if op == "to_number":
        return _set(root, loc, data.draw(st.sampled_from(JUNK_NUMBERS)))
    if op == "add_key":
        key = data.draw(st.sampled_from(OPTIONAL_KEYS + JUNK_NAMES))
        value[key] = _junk_value(data)
        return root
    if op == "to_list":
        return _set(root, loc, list(value.values()))
    if op == "to_dict":
        return _set(root, loc, {str(i): v for i, v in enumerate(value)})
    if op == "unwrap":
        children = list(value.values()) if isinstance(value, dict) else list(value)
        if children:
            return _set(root, loc, data.draw(st.sampled_from(children)))
        return root
    if op == "empty":
        return _set(root, loc, type(value)())
    if op == "duplicate":
        if value:
            value.append(copy.deepcopy(data.draw(st.sampled_from(value))))
        return root
    if op == "append":
        value.append(_junk_value(data))
        return root
    raise AssertionError(op)  # pragma: no cover


def _structural(data, root):
    """Targeted mutations: cycles, duplicates and collisions of names."""
    kind = data.draw(st.sampled_from([
        "derived_cycle", "derived_self", "block_cycle", "block_self", "spec_duplicate",
        "tunable_is_parameter", "block_is_scenario", "scenario_param_is_tunable", "scenario_is_parameter",
        "scenario_mismatch", "derived_of_tunable", "bound_of_tunable", "objective_of_parameter",
        "nominal_scenario_junk", "fixed_tunable", "derived_division_by_zero", "levels_grid",
    ]))
    p, b = root["parameters"], root["blocks"]
    if kind == "derived_cycle":
        p["V2o"] = {"expr": "5.28e-4 - V1o + W", "unit": "m^3"}
        p["W"] = data.draw(st.sampled_from(["2*V2o", "V2o - V1o", {"expr": "X*V2o"}]))
        p["X"] = "W + 1"
    elif kind == "derived_self":
        p["V2o"] = data.draw(st.sampled_from(["V2o", {"expr": "V2o + 1"}, "1/V2o"]))
    elif kind == "block_cycle":
        name = data.draw(st.sampled_from(BLOCKS))
        b[name] = f"({b[name]}) + {data.draw(st.sampled_from(['T', 'LO', 'D', 'G2', 'TD']))}"
    elif kind == "block_self":
        name = data.draw(st.sampled_from(BLOCKS))
        b[name] = f"{name}*s"
    elif kind == "spec_duplicate":
        i = data.draw(st.integers(0, len(root["specs"]) - 1))
        j = data.draw(st.integers(0, len(root["specs"]) - 1))
        root["specs"][i]["name"] = root["specs"][j]["name"]
        if i == j:
            root["specs"].append(copy.deepcopy(root["specs"][i]))
    elif kind == "tunable_is_parameter":
        new = data.draw(st.sampled_from(["M", "A", "V2o", "gamma", "P1o"]))
        root["tunables"] = {(new if k == "Kp" else k): v for k, v in root["tunables"].items()}
    elif kind == "block_is_scenario":
        b["P1o"] = "s"
    elif kind == "scenario_param_is_tunable":
        for scen in root["scenarios"].values():
            scen[data.draw(st.sampled_from(["Kp", "T", "M", "s", "a b", "Kp\n", "ℌ"]))] = 1.0
    elif kind == "scenario_is_parameter":
        p["P1o"] = 3.7e5
    elif kind == "scenario_mismatch":
        del root["scenarios"]["offset"][data.draw(st.sampled_from(list(root["scenarios"]["offset"])))]
    elif kind == "derived_of_tunable":
        p["V2o"] = {"expr": data.draw(st.sampled_from(["Kp*V1o", "s*V1o", "T", "5.28e-4 - V1o + unknown"]))}
    elif kind == "bound_of_tunable":
        root["specs"][0]["bound"] = data.draw(st.sampled_from(["Kp", "G1", "1.24*M", "TL/TL", "1/s", "s**2"]))
    elif kind == "objective_of_parameter":
        root["objective"] = data.draw(st.sampled_from(["M", "T", "s", "Kp + Ki", "1/Kp", "0", 0, "Kp/0"]))
    elif kind == "nominal_scenario_junk":
        root["nominal_scenario"] = data.draw(st.sampled_from([["centred"], {"a": 1}, 1, None, "", "Centred"]))
    elif kind == "fixed_tunable":
        t = root["tunables"][data.draw(st.sampled_from(list(root["tunables"])))]
        t["fixed"] = data.draw(st.sampled_from([t["min"], t["max"], -1, 1e300, "nan", "1/15", "1/0"]))
    elif kind == "derived_division_by_zero":
        p["V2o"] = {"expr": data.draw(st.sampled_from(["1/(V1o - V1o)", "V1o/0", "(V1o*1e300)**3",
                                                        "5.28e-4 - V1o*1e6"]))}
    elif kind == "levels_grid":
        root.setdefault("sampling", {})[data.draw(st.sampled_from(["levels", "grid"]))] = data.draw(
            st.sampled_from([{"M": [1.9]}, {"M": ["nominal"]}, {"M": 3}, {"M": 1}, {"M": 1.5}, {"A": 3},
                             {"M": []}, {"M": [3.0]}, [1, 2], "M", {"M": "nominal"}, {"M": [None]}]))
    return root


@st.composite
def mutated_specs(draw, allow_check_section=True):
    """The paper's spec with 1-3 random mutations (and the locations they hit)."""
    root = copy.deepcopy(RAW)
    data = _Drawer(draw)
    if draw(st.integers(0, 4)) == 0:
        root = _structural(data, root)
    for _ in range(draw(st.integers(1, 3))):
        locs = _locations(root) if isinstance(root, (dict, list)) else [()]
        if not allow_check_section:
            locs = [l for l in locs if not (l and l[0] == "check")]
        # the root itself only rarely; deeper locations as often as shallow ones
        locs = [l for l in locs if l] or [()]
        loc = draw(st.sampled_from(locs))
        root = _mutate_at(data, root, loc)
        if not isinstance(root, (dict, list)):
            break
    return root


MILD_SUFFIXES = [" + 1", "*0", "**2", "**-2", "/s", "*s", " - s", "*s**10", " + T", " + LO", "/(s + 1)",
                 "*1e300", "*1e-300", "/(s - 1)", "/(s**2 + 1)", "/(s**2 + 100)", " - 1", "*(s - 2)", "/1e-300"]
MILD_EXTRAS = [
    ("specs", 0, "design_frequencies", [1, 10]), ("specs", 1, "omega", [0.5, 1, 2, 1000]),
    ("specs", 2, "omega", {"min": 1e-300, "max": 1e300}), ("specs", 0, "omega", {"min": 5, "max": 5.000001}),
    ("sampling", "grid", {"M": 3, "b": 2}), ("sampling", "levels", {"V1o": ["nominal", 2.0e-4]}),
    ("sampling", "vertices", False), ("sampling", "include_nominal", False), ("tunables", "Kp", "fixed", 20),
    ("tunables", "Ki", "log", True), ("parameters", "M", "nominal", 2.01), ("parameters", "b", "max", 60),
    ("nominal_scenario", "offset"), ("specs", 0, "kind", "lower"), ("specs", 1, "kind", "lower"),
    ("specs", 0, "expr", "TD"), ("specs", 2, "expr", "LO"), ("specs", 0, "bound", "TU"), ("objective", "Kp + Ki"),
    ("blocks", "H", "0"), ("blocks", "Gc", "Kp"), ("blocks", "TL", "TU"), ("blocks", "MD", "1"),
]


@st.composite
def mild_specs(draw):
    """Mutations that often still load, so the checker sees degenerate but valid families."""
    root = copy.deepcopy(RAW)
    data = _Drawer(draw)
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.integers(0, 3)) == 0:
            *loc, value = draw(st.sampled_from(MILD_EXTRAS))
            _get(root, loc[:-1])[loc[-1]] = copy.deepcopy(value)
            continue
        leaves = [l for l in _locations(root) if l and l[0] not in ("name", "description", "source", "check")
                  and isinstance(_get(root, l), (int, float, str)) and not isinstance(_get(root, l), bool)]
        loc = draw(st.sampled_from(leaves))
        value = _get(root, loc)
        if isinstance(value, str) and not (loc[-1] in ("name", "label", "kind", "unit") or loc[0] == "nominal_scenario"):
            op = draw(st.sampled_from(["suffix", "rename", "delete"]))
            found = IDENT.findall(value)
            if op == "suffix" or not found:
                new = f"({value}){draw(st.sampled_from(MILD_SUFFIXES))}"
            elif op == "rename":
                old = draw(st.sampled_from(found))
                new = re.sub(rf"\b{re.escape(old)}\b", draw(st.sampled_from(NAMES + ["s"])), value)
            else:
                del _get(root, loc[:-1])[loc[-1]]
                continue
            _set(root, loc, new)
        elif isinstance(value, (int, float)):
            k = draw(st.sampled_from([-300, -30, -6, -1, 1, 6, 30, 300]))
            how = draw(st.sampled_from(["scale", "neg", "zero", "nudge"]))
            new = {"scale": value * 10.0**k, "neg": -value, "zero": 0, "nudge": value * (1 + 1e-15) + 1e-300}[how]
            _set(root, loc, new)
        else:
            _mutate_at(data, root, loc)
    return root


class _Drawer:
    """Adapter so helpers can call ``data.draw`` inside a composite strategy."""

    def __init__(self, draw):
        self.draw = draw


# ----------------------------------------------------------------------------- the properties

def _load(mutated):
    """load_spec on a mutated dict: the Spec, or None after checking the SpecError."""
    before = repr(mutated)
    try:
        spec = qftopt.load_spec(mutated)
    except SpecError as err:
        assert err.file == "<dict>" or not isinstance(mutated, dict)
        assert_sensible(err, mutated)
        event("load_spec: SpecError")
        spec = None
    else:
        event("load_spec: valid")
    assert repr(mutated) == before, "load_spec modified its input"
    return spec


def _design(spec):
    if spec.reference_designs:
        return next(iter(spec.reference_designs.values()))
    return {t.name: (t.fixed if t.fixed is not None else 0.5 * (t.min + t.max)) for t in spec.tunables.values()}


@settings(PROFILE, max_examples=_n(300))
@given(mutated_specs())
def test_load_spec_gives_a_spec_or_a_spec_error_with_a_path(mutated):
    _load(mutated)


@pytest.mark.slow
@settings(PROFILE, max_examples=_n(40))
@given(st.one_of(mild_specs(), mild_specs(), mutated_specs(allow_check_section=False)))
def test_load_and_check_give_a_report_or_a_spec_error_with_a_path(mutated):
    spec = _load(mutated)
    if spec is None:
        return
    try:
        report = qftopt.check(spec, _design(spec), FAST)
    except SpecError as err:
        assert_sensible(err, mutated)
        event("check: SpecError")
        return
    event("check: report")
    assert isinstance(report, CheckReport)
    assert isinstance(report.verified, bool)


def _dumpable(mutated) -> str | None:
    try:
        text = yaml.safe_dump(mutated, allow_unicode=True, sort_keys=False)
        text.encode("utf-8")
    except (yaml.YAMLError, UnicodeError):
        return None
    return text


@pytest.mark.slow
@settings(PROFILE, max_examples=_n(15))
@given(st.one_of(mild_specs(), mutated_specs(allow_check_section=False)))
def test_cli_check_one_line_exit_2_or_a_verdict(tmp_path_factory, mutated):
    if isinstance(mutated, dict):
        mutated = dict(mutated, check=dict(FAST_YAML))  # keep the CLI fast; the check section is not mutated
    text = _dumpable(mutated)
    assume(text is not None)
    path = tmp_path_factory.mktemp("fuzz") / "spec.yaml"
    path.write_bytes(text.encode("utf-8"))
    stat = os.stat(path)
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "hand"],
                          capture_output=True, text=True, timeout=60)
    assert path.read_bytes() == text.encode("utf-8") and os.stat(path).st_mtime_ns == stat.st_mtime_ns
    assert "Traceback" not in proc.stderr, proc.stderr
    event(f"cli: exit {proc.returncode}")
    if proc.returncode == 2:
        lines = re.split(r"\r\n|\r|\n", proc.stderr.rstrip("\n"))
        assert len(lines) == 1 and lines[0].startswith("qftopt: error: "), proc.stderr
    else:
        assert proc.returncode in (0, 1), (proc.returncode, proc.stderr)
        assert "verdict:" in proc.stdout


# ----------------------------------------------------------------------------- fixed regressions

def _regression_cases():
    def m(fn):
        root = copy.deepcopy(RAW)
        fn(root)
        return root

    yield "huge integer", m(lambda r: r["parameters"].update(A=10**400))
    yield "huge integer literal", m(lambda r: r["parameters"].update(A="9" * 400))
    yield "constant division by zero", m(lambda r: r["parameters"].update(A="1/0"))
    yield "constant overflow", m(lambda r: r["tunables"]["Kp"].update(max="1e10**64"))
    yield "zero to a negative power", m(lambda r: r["parameters"].update(A="0**-1"))
    yield "null byte", m(lambda r: r["blocks"].update(Gc="Kp\x00"))
    yield "surrogate", m(lambda r: r["blocks"].update(Gc="\ud800"))
    yield "deep expression", m(lambda r: r["blocks"].update(Gc="+".join(["s"] * 3000)))
    yield "nominal_scenario list", m(lambda r: r.update(nominal_scenario=["centred"]))
    yield "levels not a mapping", m(lambda r: r["sampling"].update(levels=[1, 2]))
    yield "grid not a mapping", m(lambda r: r["sampling"].update(grid="M"))
    yield "derived cycle", m(lambda r: r["parameters"].update(V2o="W", W="V2o*2"))
    yield "block cycle", m(lambda r: r["blocks"].update(G1="T*2"))
    yield "tunable named like a parameter", m(lambda r: r["tunables"].update(M=r["tunables"].pop("Kp")))
    yield "scenario parameter named like a tunable", m(lambda r: [v.update(Kp=1) for v in r["scenarios"].values()])
    yield "scenario parameter not a name", m(lambda r: [v.update({"a\nb": 1}) for v in r["scenarios"].values()])
    yield "range too wide", m(lambda r: r["parameters"].update(M={"min": -1e308, "max": 1e308}))
    yield "newline in a key", m(lambda r: r.update({"a\nb": 1}))
    yield "constant bound divides by zero", m(lambda r: r["specs"][0].update(bound="1.24/0"))
    yield "constant block divides by zero", m(lambda r: r["blocks"].update(TL="22500/0"))
    yield "lone surrogate in a unit", m(lambda r: r["tunables"]["Kp"].update(unit="\ud800"))
    yield "empty key at the top", m(lambda r: r.update({"": 1}))
    yield "integer key at the top", m(lambda r: r.update({1: 1}))


def test_fixed_regressions():
    for label, mutated in _regression_cases():
        spec = _load(mutated)
        if spec is not None:
            try:
                assert isinstance(qftopt.check(spec, _design(spec), FAST), CheckReport)
            except SpecError as err:
                assert_sensible(err, mutated)


CLI_REGRESSIONS = {
    "lone surrogate in a unit (YAML escape)": lambda r: r["tunables"]["Kp"].update(unit="\ud800"),
    "newline in a key": lambda r: r["parameters"].update({"a\nb": 1}),
    "integer beyond the float range": lambda r: r["parameters"].update(A=10**400),
    "bound divides by zero": lambda r: r["specs"][0].update(bound="1.24/0"),
}


@pytest.mark.parametrize("label", list(CLI_REGRESSIONS))
def test_cli_regressions_exit_2_with_one_line(tmp_path, label):
    mutated = copy.deepcopy(RAW)
    mutated["check"] = dict(FAST_YAML)
    CLI_REGRESSIONS[label](mutated)
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(mutated, sort_keys=False), encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "qftopt.cli", "check", str(path), "--design", "hand"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1 and "\r" not in proc.stderr, proc.stderr


# ----------------------------------------------------------------------------- found and fixed outside the loader
# Overflowing polynomial coefficients used to reach np.linalg.eigvals (LinAlgError) in
# zpk.roots_batched; response.transfer_functions now turns them into a SpecError.

def test_known_overflowing_coefficients_give_a_spec_error():
    mutated = copy.deepcopy(RAW)
    mutated["parameters"]["M"]["min"] = 1.81e-300  # finite parameters whose polynomial coefficients overflow
    mutated["parameters"]["tau_v"]["min"] = 0.00034
    spec = qftopt.load_spec(mutated)
    try:
        qftopt.check(spec, _design(spec), FAST)
    except SpecError as err:
        assert_sensible(err, mutated)

