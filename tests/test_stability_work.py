"""The work the stability rows cost: what a stability set computes once per family, what it
keeps per design, and that a solve builds no set twice; and the plant's part of the sample
values, evaluated once per sample set (counted, not timed)."""

import numpy as np
import pytest

import qftopt
from qftopt.spec import members as mem
from qftopt.spec.format import load_spec
from qftopt.synthesis import nlp, nlp_stability
from qftopt.synthesis.exchange import Exchange
from qftopt.synthesis.options import SolveOptions
from qftopt.synthesis.nlp import Scaling
from qftopt.synthesis.nlp_stability import StabilityModel, StabilitySet


def _counting(monkeypatch, module, name):
    """Replace ``module.name`` by a wrapper that counts its calls; returns the counter list."""
    calls = []
    original = getattr(module, name)

    def wrapper(*args, **kwargs):
        calls.append(args)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapper)
    return calls


def _paper_sets(spec):
    sc = Scaling(spec)
    lo, hi = sc.bounds()
    probes = [lo + 0.37 * (hi - lo), lo + 0.81 * (hi - lo)]  # as the synthesis probes
    xs = [sc.to_x(d) for d in spec.reference_designs.values()]
    return sc, probes, xs


def _same(a: StabilitySet, b: StabilitySet) -> bool:
    return (len(a.patterns) == len(b.patterns)
            and all(np.array_equal(p.members, q.members) and np.array_equal(p.data, q.data)
                    and np.array_equal(p.physical, q.physical) for p, q in zip(a.patterns, b.patterns))
            and np.array_equal(a.fixed_max_real, b.fixed_max_real) and a.fixed_unstable == b.fixed_unstable)


def test_sets_of_one_family_share_its_design_independent_part(paper_spec, monkeypatch):
    sc, probes, xs = _paper_sets(paper_spec)
    fam = mem.design_members(paper_spec)
    built = _counting(monkeypatch, nlp_stability, "_FamilyData")
    model = StabilityModel(paper_spec, sc)
    sets = [StabilitySet(model, fam, x, 1e-4, probes) for x in xs]
    assert len(built) == 1  # probes, fixed poles and zeros: once for the four designs
    StabilitySet(model, mem.concat([fam, fam.take([0])]), xs[0], 1e-4, probes)
    assert len(built) == 2  # another family: its own
    # bit for bit what a model without anything kept computes
    for x, kept in zip(xs, sets):
        assert _same(kept, StabilitySet(StabilityModel(paper_spec, sc), fam, x, 1e-4, probes))


def test_the_degree_at_the_reference_design_needs_no_more_roots(paper_spec, monkeypatch):
    sc, probes, xs = _paper_sets(paper_spec)
    fam = mem.design_members(paper_spec)
    model = StabilityModel(paper_spec, sc)
    roots = _counting(monkeypatch, nlp_stability, "_roots_ascending")
    sset = StabilitySet(model, fam, xs[0], 1e-4, probes)
    after_build = len(roots)
    at_ref = sset.pattern_degrees(xs[0])
    assert len(roots) == after_build  # the roots the scales were taken from
    elsewhere = sset.pattern_degrees(xs[1])
    assert len(roots) == after_build + len(sset.patterns)
    assert sset.pattern_degrees(xs[1]) is elsewhere and len(roots) == after_build + len(sset.patterns)
    # and equal to the degrees computed afresh at that design by a set normalized elsewhere
    other = StabilitySet(model, fam, xs[1], 1e-4, probes)
    assert all(np.array_equal(a, b) for a, b in zip(other.pattern_degrees(xs[0]), at_ref))
    assert sset.degree(xs[0]) == other.degree(xs[0])


def test_rows_at_a_design_are_evaluated_once_and_read_only(paper_spec, monkeypatch):
    sc, probes, xs = _paper_sets(paper_spec)
    model = StabilityModel(paper_spec, sc)
    sset = StabilitySet(model, mem.design_members(paper_spec), xs[0], 1e-4, probes)
    calls = _counting(monkeypatch, nlp_stability, "mapped")
    first = sset.values(xs[1])
    assert len(calls) == len(sset.patterns)
    assert sset.values(xs[1]) is first and sset.worst(xs[1]) == min(v.min() for v in first)
    assert len(calls) == len(sset.patterns)
    assert all(not v.flags.writeable for v in first)
    with pytest.raises(ValueError):
        first[0][0, 0] = 0.0
    sset.values(xs[1], sigma=0.5)  # another degree: evaluated
    assert len(calls) == 2 * len(sset.patterns)


def test_fixed_poles_are_cancelled_once_per_family():
    # TD = (1/s)/(1 + L) without an integrator in L: a pole at 0 that no K moves, for every K.
    raw = {"name": "origin", "parameters": {"c": 1.0}, "tunables": {"K": {"min": 0.1, "max": 10.0, "initial": 1.0}},
           "blocks": {"P": "1/((s + 1)*(s + 2))", "L": "K*P", "TD": "(1/s)/(1 + L)"},
           "specs": [{"name": "low", "kind": "upper", "expr": "TD", "bound": 1000, "omega": {"min": 0.01, "max": 0.1}}],
           "objective": "K", "check": {"random_members": 0}}
    spec = load_spec(raw)
    sc = Scaling(spec)
    model = StabilityModel(spec, sc)
    fam = mem.design_members(spec)
    for k in (0.5, 1.0, 4.0):
        sset = StabilitySet(model, fam, sc.to_x({"K": k}), 0.0, [])
        assert sset.fixed_unstable == [0] and sset.fixed_max_real[0] == 0.0
    (_, kept), = model._families.values()
    assert len(kept._cancelled) == 1


def test_sample_values_are_kept_for_the_last_designs(paper_spec, monkeypatch):
    solver = Exchange(paper_spec, SolveOptions(parallel=False))
    ss = solver.samples.sets[0]
    xs = [solver.scaling.to_x(d) for d in paper_spec.reference_designs.values()][:nlp.MEMO_DESIGNS]
    calls = _counting(monkeypatch, nlp, "frequency_response")
    first = [ss.values_db(x) for x in xs]
    assert len(calls) == len(xs)
    again = [ss.values_db(x) for x in reversed(xs)]
    assert len(calls) == len(xs) and all(a is b for a, b in zip(first, reversed(again)))


def test_a_solve_builds_each_family_part_once_and_no_set_it_keeps(monkeypatch):
    # Unity feedback of K/(s(s+1)(s+2)), maximizing K: stable only for K < 6 (Routh), so the
    # stability rows decide the answer.
    raw = {"name": "routh-cubic", "parameters": {"c": 1.0}, "tunables": {"K": {"min": 0.1, "max": 10.0, "initial": 1.0}},
           "blocks": {"P": "1/(s*(s + 1)*(s + 2))", "L": "K*P", "T": "L/(1 + L)"},
           "specs": [{"name": "low", "kind": "upper", "expr": "T", "bound": 1000, "omega": {"min": 0.01, "max": 0.1}}],
           "objective": "-K", "check": {"random_members": 0}}
    keys, families = [], []
    original_set, original_data = nlp_stability.StabilitySet.__init__, nlp_stability._FamilyData.__init__

    def counted_set(self, model, family, x_ref, sigma, probes):
        keys.append((id(model), id(family), np.asarray(x_ref, float).tobytes(), float(sigma)))
        original_set(self, model, family, x_ref, sigma, probes)

    def counted_data(self, model, family, probes):
        families.append((id(model), id(family)))
        original_data(self, model, family, probes)

    monkeypatch.setattr(nlp_stability.StabilitySet, "__init__", counted_set)
    monkeypatch.setattr(nlp_stability._FamilyData, "__init__", counted_data)
    r = qftopt.solve(raw, parallel=False)
    assert r.status == "verified" and 5.99 < r.design["K"] < 6.0
    # a set is built again only after the solver's cache of the last 16 has let it go
    for i, k in enumerate(keys):
        j = keys.index(k)
        assert j == i or i - j >= 16, (j, i)
    assert len(families) == len(set(families)) == len({k[:2] for k in keys})


def test_sample_values_evaluate_the_plant_once_per_sample_set(paper_spec, monkeypatch):
    """The tunable-free parts of a spec expression (the plant) are evaluated at the first design
    of a sample set only; the values at later designs are bit for bit those evaluated in full."""
    from qftopt.expressions import expr as ex
    sc, _, xs = _paper_sets(paper_spec)
    fam = mem.design_members(paper_spec)
    item = paper_spec.specs[0]
    model = nlp.SpecModel(paper_spec, item, sc)
    omega = item.omega.grid(20)
    data, bound = model.data(fam, omega), model.bound_db(omega)
    full = [nlp.SampleSet(model, omega, len(fam), data, bound, fam).values_db(x) for x in xs]
    ops = []
    for name in ("add", "sub", "mul", "div", "neg", "power"):
        original = getattr(ex.NUMPY, name)
        monkeypatch.setattr(ex.NUMPY, name, lambda *a, _f=original, _n=name: (ops.append(_n), _f(*a))[1])
    ss = nlp.SampleSet(model, omega, len(fam), data, bound, fam)
    counts = []
    for x, v in zip(xs, full):
        ops.clear()
        assert np.array_equal(ss.values_db(x), v)  # bit for bit the full evaluation
        counts.append(len(ops))
    # the first design evaluates the whole expression, later ones only what depends on the tunables
    assert all(0 < c < counts[0] / 2 for c in counts[1:]), counts
