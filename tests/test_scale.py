"""Bounded memory at scale: the checker evaluates members in chunks, with identical results.

``qftopt.check`` folds the dense-grid evaluation (``check._Dense.add``) and the
argument-principle sweep (``stability._nyquist``) over chunks of members of at most
``CHUNK_ELEMENTS`` member × frequency values. These tests make the chunks tiny and compare
the whole report with the one-chunk evaluation, and run a 10 000-frequency check of a small
family while recording that no evaluation exceeds the chunk size. No timings are asserted
(the scale benchmark is ``bench/bench_scale.py``).
"""

import dataclasses
import importlib

import numpy as np
import pytest

import qftopt

check_mod = importlib.import_module("qftopt.verify.check")
stability_mod = importlib.import_module("qftopt.verify.stability")

UNCHUNKED = 10**12


def _comparable(report) -> dict:
    out = report.to_dict()
    out.pop("seconds")
    return out


def _spy(monkeypatch) -> list:
    """Record (members, frequencies) of every member × frequency evaluation the checker makes."""
    shapes: list = []

    def wrap(module, name):
        original = getattr(module, name)

        def spy(*args, **kwargs):
            out = original(*args, **kwargs)
            if name == "magnitude_extremes":  # reduces (members, frequencies) to per-frequency values
                shapes.append((module.__name__, (len(args[0]), len(args[1]))))
                return out
            for value in (out.values() if isinstance(out, dict) else [out]):
                shapes.append((module.__name__, value.shape))
            return out

        monkeypatch.setattr(module, name, spy)

    wrap(check_mod, "magnitude_db")
    wrap(check_mod, "magnitude_extremes")
    wrap(check_mod, "frequency_response")
    wrap(stability_mod, "frequency_response")
    return shapes


def _chunk(monkeypatch, elements: int) -> None:
    monkeypatch.setattr(check_mod, "CHUNK_ELEMENTS", elements)
    monkeypatch.setattr(stability_mod, "CHUNK_ELEMENTS", elements)


@pytest.fixture(scope="module")
def small_settings(paper_spec):
    # 33 design members + 2 x 40 random members (+ the worst-case search's), 50 points/decade
    return dataclasses.replace(paper_spec.check, random_members=40, points_per_decade=50)


@pytest.mark.parametrize("design", ["hand", "pi_only"])
def test_chunked_check_equals_unchunked(monkeypatch, paper_spec, small_settings, design):
    d = paper_spec.reference_designs[design]
    _chunk(monkeypatch, UNCHUNKED)
    whole = qftopt.check(paper_spec, d, small_settings)
    # 1000 elements: 4 members per chunk on the 201-point grid, 1 member per chunk in the
    # argument-principle sweep (thousands of points); uneven last chunks included.
    _chunk(monkeypatch, 1000)
    shapes = _spy(monkeypatch)
    chunked = qftopt.check(paper_spec, d, small_settings)
    assert _comparable(chunked) == _comparable(whole)  # bit-for-bit, not approximately
    dense = [s for m, s in shapes if m == "qftopt.verify.check" and s[1] == 201]
    sweep = [s for m, s in shapes if m == "qftopt.verify.stability"]
    assert dense and sweep
    assert max(s[0] for s in dense) == 4  # the chunks were really used
    assert all(s[0] * s[1] <= 1000 or s[0] == 1 for _, s in shapes)
    assert design != "pi_only" or not whole.verified  # a failing design is compared too


def test_chunked_direct_fallback_equals_unchunked(monkeypatch, paper_spec, small_settings):
    # With an impossible agreement tolerance the direct evaluation is used on the whole grid:
    # the fallback decision is taken over all chunks, so the chunked result is the same.
    monkeypatch.setattr(check_mod, "ZPK_AGREEMENT_DB", -1.0)
    settings = dataclasses.replace(small_settings, worst_case_search=False, loop_margins=False)
    d = paper_spec.reference_designs["hand"]
    _chunk(monkeypatch, UNCHUNKED)
    whole = qftopt.check(paper_spec, d, settings)
    _chunk(monkeypatch, 1500)
    chunked = qftopt.check(paper_spec, d, settings)
    assert _comparable(chunked) == _comparable(whole)


def test_extremes_merge_keeps_the_first_member_on_ties():
    # argmax keeps the first of equal values; the merge across chunks must do the same.
    f = np.array([[1.0, -np.inf, 3.0], [2.0, -np.inf, 3.0], [2.0, -np.inf, 0.0], [0.5, -np.inf, 3.0]])
    whole = check_mod._Extremes(f)
    parts = check_mod._Extremes(f[:1]).merge(check_mod._Extremes(f[1:3], 1)).merge(check_mod._Extremes(f[3:], 3))
    for key in ("fmax", "imax", "fmin", "imin"):
        np.testing.assert_array_equal(getattr(parts, key), getattr(whole, key))
    np.testing.assert_array_equal(whole.imax, [1, 0, 0])


def test_ten_thousand_frequency_check_runs_in_chunks(monkeypatch, paper_spec):
    # 2500 points/decade over the 4-decade specs: 10 001 frequencies (5001 for the 2-decade one).
    settings = dataclasses.replace(paper_spec.check, random_members=5, points_per_decade=2500,
                                   worst_case_search=False)
    _chunk(monkeypatch, 100_000)  # 9 members per chunk on the 10 001-point grid
    shapes = _spy(monkeypatch)
    r = qftopt.check(paper_spec, paper_spec.reference_designs["hand"], settings)
    assert r.grid_points == 10_001 + 10_001 + 5_001
    assert r.members_checked == 33 + 2 * 5
    assert all(s[0] * s[1] <= 100_000 or s[0] == 1 for _, s in shapes)
    assert max(s[1] for m, s in shapes if m == "qftopt.verify.check") == 10_001
    # the same worst margins as the 200-points/decade check of the full family in test_check
    # ((11) +0.34 dB, spread +0.06 dB), within 0.01 dB
    m = {s.name: s.worst_margin_db for s in r.specs}
    assert m["robust_stability"] == pytest.approx(0.34, abs=0.01)
    assert m["tracking_spread"] == pytest.approx(0.06, abs=0.01)
    assert r.verified and r.stable


def test_blockwise_extremes_equal_the_full_array(monkeypatch, paper_spec):
    # magnitude_extremes reduces block by block (members grouped by root pattern, blocks of
    # BLOCK_ELEMENTS): the values and members must be those of argmax/argmin over the full array,
    # ties (repeated members) going to the lowest index.
    from qftopt.spec import members as mem
    from qftopt.evaluate.response import transfer_functions
    from qftopt.expressions.zpk import magnitude_db, magnitude_extremes

    zpk_mod = importlib.import_module("qftopt.expressions.zpk")
    monkeypatch.setattr(zpk_mod, "BLOCK_ELEMENTS", 700)  # 3 members per block on 201 points
    base = mem.concat([mem.design_members(paper_spec), mem.random_members(paper_spec, 20, 1)])
    family = mem.concat([base, base.take(np.arange(5))])  # exact ties with members 0..4
    design = paper_spec.validate_design(paper_spec.reference_designs["hand"])
    tf = transfer_functions(paper_spec, family, design, {"TD": paper_spec.blocks["TD"]})["TD"]
    omega = np.logspace(-1, 3, 201)
    whole = check_mod._Extremes(magnitude_db(tf, omega))
    fmax, imax, fmin, imin, finite = magnitude_extremes(tf, omega)
    assert finite
    np.testing.assert_array_equal(fmax, whole.fmax)
    np.testing.assert_array_equal(imax, whole.imax)
    np.testing.assert_array_equal(fmin, whole.fmin)
    np.testing.assert_array_equal(imin, whole.imin)
