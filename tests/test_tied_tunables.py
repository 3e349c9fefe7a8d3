"""Tied (``tie: G1_kp``) and derived (``expr: 2*G1_ki``) tunables: loaded as blocks of the
tunables they name, no optimizer variable, the same verdicts as the design written out."""

import copy

import numpy as np
import pytest

import qftopt
from qftopt.errors import SpecError
from qftopt.spec.format import load_spec
from servo_spec import SMALL


def _tied(**tunables):
    data = copy.deepcopy(SMALL)
    data["tunables"].update(tunables)
    data.pop("reference_designs")
    return data


def test_a_tied_and_a_derived_tunable_are_no_optimizer_variables():
    spec = load_spec(_tied(Ki={"expr": "2*Kp"}))
    assert list(spec.tunables) == ["Kp"] and spec.free_tunables == ["Kp"]
    assert spec.derived_tunables == {"Ki": "2*Kp"}
    assert spec.validate_design({"Kp": 3.0}) == {"Kp": 3.0}
    assert spec.validate_design({"Kp": 3.0, "Ki": 6.0}) == {"Kp": 3.0}  # a consistent value is accepted
    assert spec.derived_values({"Kp": 3.0}) == {"Ki": 6.0}
    with pytest.raises(SpecError) as err:
        spec.validate_design({"Kp": 3.0, "Ki": 5.0})
    assert err.value.path == "design.Ki" and "2*Kp = 6" in err.value.message


@pytest.mark.parametrize("entry, path, words", [
    ({"tie": "Kq"}, "tunables.Ki.tie", "unknown or not allowed: ['Kq']"),
    ({"tie": "Ki"}, "tunables.Ki.tie", "cannot be defined by itself"),
    ({"expr": "2*K"}, "tunables.Ki.expr", "expression of tunables only"),
    ({"tie": "Kp", "expr": "Kp"}, "tunables.Ki", "not both"),
    ({"tie": "Kp", "min": 0}, "tunables.Ki.min", "unknown key 'min'"),
    ({"tie": 3}, "tunables.Ki.tie", "expected the name of another tunable"),
])
def test_bad_ties_name_the_key(entry, path, words):
    with pytest.raises(SpecError) as err:
        load_spec(_tied(Ki=entry))
    assert err.value.path == path and words in err.value.message


def test_a_cycle_of_derived_tunables_is_refused():
    with pytest.raises(SpecError) as err:
        load_spec(_tied(Ki={"expr": "2*Kd"}, Kd={"tie": "Ki"}))
    assert err.value.path == "tunables.Ki" and "circular definition: Ki -> Kd -> Ki" in err.value.message


def test_a_tied_design_is_judged_as_the_design_written_out():
    """The checker's every margin of Ki = 0.3·Kp is that of the explicit design (Kp, 0.3·Kp)."""
    tied = qftopt.check(load_spec(_tied(Ki={"expr": "0.3*Kp"})), {"Kp": 4.0})
    explicit = qftopt.check(load_spec(_tied()), {"Kp": 4.0, "Ki": 1.2})
    for a, b in zip(tied.specs, explicit.specs):
        assert a.worst_margin_db == pytest.approx(b.worst_margin_db, abs=1e-12)
        assert a.omega == pytest.approx(b.omega, rel=1e-12)
    assert tied.verified == explicit.verified


def test_equal_gain_loops_of_controller_structures():
    """Two PI controllers from the ``controller`` structures with ``G2_kp: {tie: G1_kp}``: G2's
    proportional gain follows G1's, and only G1_kp, G1_ki and G2_ki are free."""
    data = {
        "name": "two-loops", "parameters": {"k": {"min": 1, "max": 2}},
        "controller": [{"name": "G1", "structure": "pi"}, {"name": "G2", "structure": "pi"}],
        "tunables": {"G2_kp": {"tie": "G1_kp"}},
        "blocks": {"P": "k/(s + 1)", "L": "(G1 + G2)*P"}, "loop": {"L": "L"},
        "specs": [{"name": "rs", "kind": "robust_stability", "bound": 1.5, "omega": {"min": 0.1, "max": 100}}],
        "objective": "G1_kp",
    }
    spec = load_spec(data)
    assert sorted(spec.free_tunables) == ["G1_ki", "G1_kp", "G2_ki"]
    design = {"G1_kp": 2.0, "G1_ki": 1.0, "G2_ki": 3.0}
    explicit = copy.deepcopy(data)
    explicit.pop("tunables")
    a = qftopt.check(spec, design)
    b = qftopt.check(load_spec(explicit), dict(design, G2_kp=2.0))
    assert a.specs[0].worst_margin_db == pytest.approx(b.specs[0].worst_margin_db, abs=1e-12)


def test_a_solve_with_a_derived_tunable_is_tight_along_its_one_free_direction():
    """Ki = 1e-4·Kp leaves Kp free: the optimum is verified, and the checker rejects a Kp 1 %
    lower (the optimum is not loose along the only direction the optimizer had)."""
    spec = load_spec(_tied(Ki={"expr": "1e-4*Kp"}))
    result = qftopt.solve(spec)
    assert result.verified and set(result.design) == {"Kp"}
    lower = qftopt.check(spec, {"Kp": 0.99 * result.design["Kp"]})
    assert not lower.verified
    assert np.isfinite(result.objective)
