"""Spec kinds (qftopt/kinds): each kind's margin, as the checker, the NLP and the certifier use
it; a new kind with its own keys that is one object and one registry line; the QFT expansion's
origins; and no kind name compared outside the kinds."""

import ast
import pathlib

import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.kinds import KINDS, RESPONSE_KINDS, kind_of
from qftopt.kinds.base import read_number
from qftopt.kinds.bound import MagnitudeBound
from qftopt.kinds.loop import QFT_KINDS
from qftopt.spec.format import ParameterKind, load_spec
from servo_spec import SMALL


@pytest.mark.parametrize("name", sorted(KINDS))
def test_a_kind_margin_is_linear_and_its_parts_and_back_off_agree(name):
    """The margin is linear in the allowed level and the responses (so one formula serves
    arrays, intervals and gradients); a back-off of b dB lowers every margin by exactly b; a
    separable kind's parts sum to its margin; the worst over members is the minimum of the
    per-sample margins."""
    kind = KINDS[name]
    rng = np.random.default_rng(3)
    a = rng.normal(size=7)
    f = rng.normal(size=(5, 7))  # members × frequencies, dB
    r = [rng.normal(size=7) for _ in range(kind.responses)]
    a2, r2 = rng.normal(size=7), [rng.normal(size=7) for _ in range(kind.responses)]
    mix = kind.margin(0.3 * a + 0.7 * a2, [0.3 * x + 0.7 * y for x, y in zip(r, r2)])  # affine
    np.testing.assert_allclose(mix, 0.3 * kind.margin(a, r) + 0.7 * kind.margin(a2, r2), atol=1e-12)
    a_pos = np.abs(a) + 1.0  # a spread's back-off never takes more than half the allowed spread
    np.testing.assert_allclose(kind.margin(kind.tightened(a_pos, 0.25), r), kind.margin(a_pos, r) - 0.25, atol=1e-12)
    if kind.parts:
        total = sum(kind.part(p, a, x) for p, x in zip(kind.parts, r))
        np.testing.assert_allclose(total, kind.margin(a, r), atol=1e-12)
    worst, _, _ = kind.worst(a, f.max(axis=0), f.min(axis=0), f.argmax(axis=0), f.argmin(axis=0))
    per = kind.sample_margins(a, f)
    np.testing.assert_allclose(worst, per.min(axis=0) if per.ndim == 2 else per, atol=1e-12)


class Ceiling(MagnitudeBound):
    """A kind with its own bound key and its own setting: ``|f| ≤ |ceiling|·10^(−headroom_db/20)``,
    that is ``headroom_db`` dB below the ceiling (a test kind; not registered by the package)."""

    bound_keys = ("ceiling",)
    option_keys = ("headroom_db",)

    def __init__(self):
        super().__init__("ceiling", 1.0, "|f| ≤ |ceiling| with headroom_db dB to spare")

    def read_options(self, item, path):
        return {"headroom_db": read_number(item.get("headroom_db", 0.0), f"{path}.headroom_db", 0.0, 20.0, "dB")}

    def bound_nodes(self, item):
        factor = 10.0 ** (-item.options["headroom_db"] / 20.0)
        return [ex.parse(f"({ex.to_text(item.bounds['ceiling'])})*{factor!r}")]


HEADROOM_DB = 1.0
CEILED = dict(SMALL, specs=[SMALL["specs"][0], {"name": "sensitivity", "kind": "ceiling", "expr": "S",
                                                "ceiling": "2*s/(s + 3)", "headroom_db": HEADROOM_DB,
                                                "omega": {"min": 0.1, "max": 100}}])


def test_a_new_kind_is_one_object_and_one_registry_line(monkeypatch):
    """A kind with its own bound key (``ceiling``) and setting (``headroom_db``), registered by one
    line, is loaded, checked and solved with nothing else changed. Its margin is the upper
    bound's on the same ceiling minus the headroom (20log|c·10^(−h/20)| = 20log|c| − h), and its
    optimum is that of ``upper`` with the lowered bound written out."""
    monkeypatch.setitem(KINDS, "ceiling", Ceiling())
    spec = load_spec(CEILED)
    item = spec.specs[1]
    assert kind_of(item).name == "ceiling" and list(item.bounds) == ["ceiling"]
    assert item.options == {"headroom_db": HEADROOM_DB}
    design = SMALL["reference_designs"]["guess"]
    plain, ceiled = qftopt.check(SMALL, design), qftopt.check(CEILED, design)  # SMALL: upper, bound 2s/(s+3)
    assert ceiled.specs[1].worst_margin_db == pytest.approx(plain.specs[1].worst_margin_db - HEADROOM_DB, abs=1e-9)
    assert ceiled.specs[0].worst_margin_db == plain.specs[0].worst_margin_db
    lowered = f"(2*s/(s + 3))*{10.0 ** (-HEADROOM_DB / 20.0)!r}"
    written = dict(SMALL, specs=[SMALL["specs"][0], dict(SMALL["specs"][1], bound=lowered)])
    ra, rb = qftopt.solve(written, parallel=False), qftopt.solve(CEILED, parallel=False)
    assert ra.status == rb.status == "verified"
    assert rb.objective == pytest.approx(ra.objective, rel=1e-9)
    assert qftopt.check(CEILED, rb.design).specs[1].worst_margin_db >= -spec.check.tolerance_db


@pytest.mark.parametrize("change, path, words", [
    ({"headroom_db": -1}, "specs[1].headroom_db", "expected a value in [0, 20] dB, got -1"),
    ({"headroom_db": [1]}, "specs[1].headroom_db", "expected a number, got a list"),
    ({"celing": 1}, "specs[1].celing", "did you mean 'ceiling'?"),
    ({"bound": 1}, "specs[1].bound", "a 'ceiling' spec takes ceiling, not 'bound'"),
    ({"bound_db": -3}, "specs[1].bound_db", "a 'ceiling' spec takes ceiling, not 'bound_db'"),
    ({"prefilter": "F"}, "specs[1].prefilter", "a 'ceiling' spec does not take 'prefilter' (a key of tracking)"),
])
def test_a_kind_validates_its_own_keys_with_their_key_paths(monkeypatch, change, path, words):
    monkeypatch.setitem(KINDS, "ceiling", Ceiling())
    data = dict(CEILED, specs=[CEILED["specs"][0], {**CEILED["specs"][1], **change}])
    with pytest.raises(SpecError) as err:
        load_spec(data)
    assert err.value.path == path and words in err.value.message


def test_the_loader_knows_a_key_only_once_its_kind_is_registered(monkeypatch):
    """The loader's keys come from the registry: without the kind, ``ceiling`` is nobody's key."""
    with pytest.raises(SpecError) as err:
        load_spec(CEILED)
    assert err.value.path == "specs[1].kind" and "got 'ceiling'" in err.value.message
    on_upper = dict(SMALL, specs=[dict(SMALL["specs"][0], ceiling=2)])
    with pytest.raises(SpecError) as err:
        load_spec(on_upper)
    assert err.value.path == "specs[0].ceiling" and "unknown key 'ceiling'" in err.value.message
    monkeypatch.setitem(KINDS, "ceiling", Ceiling())
    with pytest.raises(SpecError) as err:
        load_spec(on_upper)
    assert err.value.path == "specs[0].ceiling" and "a 'upper' spec takes bound, not 'ceiling'" in err.value.message


def _servo_loop(specs: list) -> dict:
    """SMALL with a loop description (and a prefilter F) and the given specs."""
    return dict(SMALL, blocks=dict(SMALL["blocks"], F="1/(s/5 + 1)"), loop={"L": "L", "P": "P", "C": "C", "F": "F"},
                specs=specs)


def test_the_qft_expansion_records_each_item_origin():
    omega = {"min": 0.1, "max": 100}
    spec = load_spec(_servo_loop([
        {"name": "rs", "kind": "robust_stability", "bound_db": 2.3, "omega": omega},
        {"name": "tr", "kind": "tracking", "upper": "1.1/(s/4 + 1)", "lower": "0.9/(s/3 + 1)**2", "omega": omega},
        {"name": "id", "kind": "input_disturbance", "bound": 0.5, "omega": omega},
        {"name": "s", "kind": "upper", "expr": "S", "bound": 2, "omega": omega},
    ]))
    got = [(it.name, it.kind, it.origin.path, it.origin.kind, it.origin.name, it.origin.part) for it in spec.specs]
    assert got == [("rs", "upper", "specs[0]", "robust_stability", "rs", ""),
                   ("tr_upper", "upper", "specs[1]", "tracking", "tr", "upper"),
                   ("tr_lower", "lower", "specs[1]", "tracking", "tr", "lower"),
                   ("id", "upper", "specs[2]", "input_disturbance", "id", ""),
                   ("s", "upper", "specs[3]", "upper", "s", "")]
    assert spec.specs[1].origin.key_path("bound") == "specs[1].upper"
    # 10**(2.3/20) = 1.30317 (bound_db as a magnitude)
    assert ex.constant_value(ex.to_text(spec.specs[0].bounds["bound"])) == pytest.approx(1.3031668, rel=1e-6)
    # the views read the origins: the tracking pair is the band, the input disturbance the disturbance
    assert spec.views.nodes["band"] == (1, 2)
    assert spec.views.disturbance == spec.specs[3].expr_name == "(P)/(1 + (L))"
    assert [ex.to_text(b) for b in spec.views.nodes["tracking_bounds"]] == [
        ex.to_text(spec.specs[1].bounds["bound"]), ex.to_text(spec.specs[2].bounds["bound"])]


@pytest.mark.parametrize("item, path, words", [
    # an expanded item's error names the key as written, not the generic item's
    ({"name": "tr", "kind": "tracking", "upper": -1, "lower": 0.5}, "specs[0].upper", "expected a magnitude > 0"),
    ({"name": "tr", "kind": "tracking", "upper": 1}, "specs[0]", "missing required key 'lower' for a 'tracking'"),
    ({"name": "tr", "kind": "tracking", "upper": 1, "lower": 0.5, "bound": 1}, "specs[0].bound",
     "a 'tracking' spec takes upper and lower, not 'bound'"),
    ({"name": "rs", "kind": "robust_stability", "bound": 1, "prefilter": "F"}, "specs[0].prefilter",
     "a 'robust_stability' spec does not take 'prefilter'"),
    ({"name": "rs", "kind": "robust_stability"}, "specs[0]", "missing required key 'bound' for a 'robust_stability'"),
    ({"name": "rs", "kind": "robust_stability", "bound": 1, "bound_db": 2}, "specs[0].bound_db",
     "give bound (a magnitude) or bound_db (dB), not both"),
    ({"name": "sp", "kind": "tracking_spread", "upper": 1, "lower": 0.5, "bound_db": 2}, "specs[0].bound_db",
     "a 'tracking_spread' spec takes upper and lower, not 'bound_db'"),
])
def test_a_qft_kind_owns_its_keys_as_written(item, path, words):
    with pytest.raises(SpecError) as err:
        load_spec(_servo_loop([{**item, "omega": {"min": 0.1, "max": 100}}]))
    assert err.value.path == path and words in err.value.message


def _kind_comparisons(tree: ast.AST, names: set) -> list:
    """Lines where a ``kind`` (an attribute, a name, a ``["kind"]`` or ``.get("kind")``) is compared
    with, or passed as ``kind=``, one of ``names``."""
    def is_kind(node) -> bool:
        return ((isinstance(node, ast.Attribute) and node.attr == "kind") or (isinstance(node, ast.Name)
                and node.id == "kind") or (isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant)
                and node.slice.value == "kind") or (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "get" and node.args and isinstance(node.args[0], ast.Constant)
                and node.args[0].value == "kind"))

    def constants(node) -> set:
        return {n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)}

    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(is_kind(x) for x in sides) and set().union(*(constants(x) for x in sides)) & names:
                out.append(node.lineno)
        elif isinstance(node, ast.keyword) and node.arg == "kind" and constants(node.value) & names:
            out.append(node.value.lineno)
    return out


def test_no_code_outside_the_kinds_compares_kind_names():
    """Spec kinds and parameter kinds are asked, not named: no comparison of a ``kind`` with a
    spec kind's name or a parameter kind's string outside ``qftopt/kinds/``."""
    names = set(KINDS) | set(RESPONSE_KINDS) | set(QFT_KINDS) | {k.value for k in ParameterKind}
    package = pathlib.Path(qftopt.__file__).parent
    found = [f"{path.relative_to(package)}:{line}" for path in sorted(package.rglob("*.py"))
             if path.parent.name != "kinds" for line in _kind_comparisons(ast.parse(path.read_text()), names)]
    assert found == []
    caught = _kind_comparisons(ast.parse('if it.kind == "spread" or p["kind"] in ("upper",):\n    f(kind="lower")\n'),
                               names)
    assert caught == [1, 1, 2]


def test_a_spread_back_off_never_takes_more_than_half_the_allowed_spread():
    """Where the allowed spread vanishes (|T_U/T_L| → 1 as ω → 0) so does every member's: a
    constant back-off there would leave no design (dcm-T33's tracking at 0.001 rad/s)."""
    kind = KINDS["spread"]
    allowed = np.array([1e-5, 0.004, 0.02, 3.0])
    np.testing.assert_allclose(kind.tightened(allowed, 0.005), [0.5e-5, 0.002, 0.015, 2.995], rtol=1e-12)
