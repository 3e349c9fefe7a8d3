"""The instability search on unstable pockets the random members miss: small regions of the
parameter box (about 1e-4 of it) where two lightly damped modes coalesce, inside the box or on
a face of it, with the least stable sampled members elsewhere; and the surrogate it ascends
against the Hurwitz determinant (Orlando's formula)."""

import copy
import dataclasses
import os
import types

import numpy as np
import pytest

import qftopt
from qftopt.verify.instability import ORIGIN, abscissa, coalescence

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
W = {"w1": {"min": 0.8, "max": 1.2, "unit": "rad/s"}, "w2": {"min": 0.8, "max": 1.2, "unit": "rad/s"}}


def _family(parameters: dict, blocks: dict, bound: float = 10) -> dict:
    return {
        "name": "pocket",
        "parameters": parameters,
        "tunables": {"K": {"min": 0, "max": 1}},
        "blocks": dict(blocks, L="C*P", T="L/(1 + L)"),
        "loop": {"L": "L"},
        "specs": [{"name": "peak", "kind": "upper", "expr": "T", "bound": bound, "omega": {"min": 0.1, "max": 10}}],
        "objective": "K",
    }


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise product of polynomials (coefficients by descending power, shape (n, degree + 1))."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        out[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
    return out


def _add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise sum of polynomials of any degrees."""
    width = max(a.shape[1], b.shape[1])
    return np.pad(a, ((0, 0), (width - a.shape[1], 0))) + np.pad(b, ((0, 0), (width - b.shape[1], 0)))


def _quadratic(damping: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rows ``s² + 2·damping·w·s + w²``."""
    return np.stack([np.ones_like(w), 2 * damping * w, w ** 2], axis=1)


def _coupled(kappa: float, slope: float, power: int, face: bool = False) -> tuple:
    """specs/flexible_pocket.yaml's rational model of modal coupling, the modes coalescing at
    w1 = w2 = 1.1 rad/s (inside the box) and the first mode's damping growing with w1 by
    ``slope`` (so the least damped sampled members lie at w1 = 0.8 rad/s, away from the pocket):
    ``zeta1 = 0.02 + slope·(w1 − 0.8) − kappa/(1 + r2)``, ``r2 = (u² + v²)**power`` with ``u = (w1
    − w2)/0.003``, ``v = (w1 + w2 − 2.2)/0.006``; with ``face``, a third parameter g in [0.5, 1]
    adds ``((1 − g)/0.02)²`` to ``r2`` (the pocket on the face g = 1).

    Returns the spec and the characteristic polynomial ``d1·d2 + K·(d2 + 0.5·d1)`` by numpy."""
    p = dict(copy.deepcopy(W), zeta0=0.02, zeta2=0.02, u={"expr": "(w1 - w2)/0.003"},
             v={"expr": "(w1 + w2 - 2.2)/0.006"})
    r2 = "(u**2 + v**2)" if power == 1 else f"(u**2 + v**2)**{power}"
    if face:
        p["g"] = {"min": 0.5, "max": 1.0}
        r2 = f"{r2} + ((1 - g)/0.02)**2"
    p["zeta1"] = {"expr": f"zeta0 + {slope}*(w1 - 0.8) - {kappa}/(1 + {r2})"}
    spec = _family(p, {"P": "1/(s**2 + 2*zeta1*w1*s + w1**2) + 0.5/(s**2 + 2*zeta2*w2*s + w2**2)", "C": "K"})

    def char(m: dict, k: float) -> np.ndarray:
        w1, w2 = np.atleast_1d(m["w1"]), np.atleast_1d(m["w2"])
        r = (((w1 - w2) / 0.003) ** 2 + ((w1 + w2 - 2.2) / 0.006) ** 2) ** power
        if face:
            r = r + ((1 - np.atleast_1d(m["g"])) / 0.02) ** 2
        zeta1 = 0.02 + slope * (w1 - 0.8) - kappa / (1 + r)
        d1, d2 = _quadratic(zeta1, w1), _quadratic(np.full_like(w2, 0.02), w2)
        return _add(_mul(d1, d2), k * (d2 + 0.5 * d1))

    return spec, char


def _resonant() -> tuple:
    """Two modes of opposite residues (a non-collocated sensor), g·(1/d1 − 0.5/d2), under a
    resonant (band-pass) controller tuned at 1.1 rad/s: where the modes' frequencies meet at the
    largest plant gain g, the coupling splits their real parts and one pair crosses (flutter by
    mode coalescence).

    Returns the spec and the characteristic polynomial (s² + 0.22·s + 1.21)·d1·d2 +
    0.22·K·s·g·(d2 − 0.5·d1) by numpy."""
    p = dict(copy.deepcopy(W), g={"min": 0.5, "max": 1.0}, z=0.005, wc=1.1, zc=0.1)
    spec = _family(p, {"P": "g*(1/(s**2 + 2*z*w1*s + w1**2) - 0.5/(s**2 + 2*z*w2*s + w2**2))",
                       "C": "K*2*zc*wc*s/(s**2 + 2*zc*wc*s + wc**2)"}, bound=1000)

    def char(m: dict, k: float) -> np.ndarray:
        w1, w2, g = (np.atleast_1d(m[name]) for name in ("w1", "w2", "g"))
        d1, d2 = _quadratic(np.full_like(w1, 0.005), w1), _quadratic(np.full_like(w2, 0.005), w2)
        dc = _quadratic(np.full_like(w1, 0.1), np.full_like(w1, 1.1))
        nc = k * np.stack([np.full_like(w1, 2 * 0.1 * 1.1), np.zeros_like(w1)], axis=1)
        return _add(_mul(dc, _mul(d1, d2)), g[:, None] * _mul(nc, d2 - 0.5 * d1))

    return spec, char


# kappa and K were set so that each pocket fills about 1e-4 of its box (the unstable fraction of
# 1e5 uniform members by the checker's poles: 1.3e-4, 1.5e-4, 1.05e-4, 9e-5; the test asserts
# < 1e-3 on 50 000 members of its own, by numpy's roots)
POCKETS = {
    "interior": (_coupled(0.06325, 0.05, 1), {"K": 0.01}),
    "interior, sharper": (_coupled(0.06325, 0.05, 2), {"K": 0.01}),
    "on the face g = 1": (_coupled(0.35566, 0.05, 1, face=True), {"K": 0.01}),
    "flutter, resonant control": (_resonant(), {"K": 0.017703}),
}


def _max_real_root(char, members: dict, k: float) -> np.ndarray:
    """Per member, the largest real part of the characteristic roots (numpy's eigenvalues of
    the companion matrices)."""
    c = char(members, k)
    n = c.shape[1] - 1
    companion = np.zeros((len(c), n, n))
    companion[:, 0, :] = -c[:, 1:] / c[:, :1]
    companion[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(companion).real.max(axis=1)


def _fraction(spec, char, k: float, n: int = 50000) -> float:
    """The unstable fraction of the box from numpy's roots at ``n`` uniform members (seed 7)."""
    rng = np.random.default_rng(7)
    table = {name: rng.uniform(spec.parameters[name].min, spec.parameters[name].max, n) for name in spec.uncertain}
    return float(np.mean(_max_real_root(char, table, k) >= 0))


@pytest.mark.parametrize("name", list(POCKETS))
def test_a_pocket_the_random_members_miss_is_not_verified(name):
    (data, char), design = POCKETS[name]
    spec = qftopt.load_spec(copy.deepcopy(data))
    k = design["K"]
    assert _fraction(spec, char, k) < 1e-3  # a small pocket
    base = dataclasses.replace(spec.check, loop_margins=False)
    sampled = qftopt.check(spec, design, dataclasses.replace(base, worst_case_search=False, instability_search=False))
    assert sampled.verified and sampled.stable  # the 2000 random members (seed 0) miss it
    found = qftopt.check(spec, design, dataclasses.replace(base, worst_case_search=False))
    assert not found.verified and not found.stable
    assert found.instability_search["unstable_found"] >= 1 and found.instability_search["max_real_pole"] >= 0
    members = [u["member"] for u in found.stability.unstable_members if u["member"]["origin"] == ORIGIN]
    assert members
    for m in members:  # unstable by numpy's roots of the characteristic polynomial, at that member
        assert _max_real_root(char, m, k)[0] >= -1e-9
    default = qftopt.check(spec, design)  # as a user runs it
    assert not default.verified and "NOT VERIFIED" in default.verdict_summary


def test_the_search_judges_a_pocket_as_a_user_reads_it():
    """The text names the unstable member the search found."""
    from qftopt.views.text import format_report

    (data, _), design = POCKETS["interior"]
    spec = qftopt.load_spec(copy.deepcopy(data))
    r = qftopt.check(spec, design)
    text = format_report(spec, r)
    assert f"({ORIGIN})" in text and "NOT VERIFIED" in text
    assert r.to_dict()["instability_search"]["sobol_points"] == 16


def _hurwitz_minor(coeffs: np.ndarray, order: int) -> float:
    """The leading principal minor of the Hurwitz matrix, ``H[i, j] = a_{2(j+1) − (i+1)}``
    (coefficients ``a_0 … a_n`` by descending power, 0 outside), by its textbook definition."""
    n = len(coeffs) - 1
    h = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            m = 2 * (j + 1) - (i + 1)
            if 0 <= m <= n:
                h[i, j] = coeffs[m]
    return float(np.linalg.det(h[:order, :order]))


def test_the_surrogate_is_the_normalized_hurwitz_determinant():
    """``exp(−ψ)·∏(|λi| + |λj|) = |H_{n−1}|/|a_0|^{n−1}`` (Orlando's formula), on random polynomials
    of degree 2 to 8 whose roots include conjugate pairs and real roots of either sign."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        pairs, reals = int(rng.integers(0, 4)), int(rng.integers(0, 3))
        if 2 * pairs + reals < 2:
            reals = 2
        z = rng.normal(size=pairs) * 2 + 1j * rng.uniform(0.1, 5, size=pairs)
        roots = np.concatenate([z, z.conj(), rng.normal(size=reals) * 3])
        a0 = rng.uniform(0.5, 2.0)
        coeffs = a0 * np.real(np.poly(roots))
        tf = types.SimpleNamespace(poles=roots[None, :])
        psi = coalescence({"T": tf}, 1)[0]
        i, j = np.triu_indices(len(roots), 1)
        norm = np.prod(np.abs(roots[i]) + np.abs(roots[j]))
        n = len(roots)
        expected = abs(_hurwitz_minor(coeffs, n - 1)) / a0 ** (n - 1)
        assert np.exp(-psi) * norm == pytest.approx(expected, rel=1e-7, abs=1e-12 * norm)


def test_the_surrogate_rises_as_two_modes_meet_where_the_abscissa_is_flat():
    """Two pairs of equal real part −0.01: the abscissa cannot tell their frequencies apart, the
    surrogate grows as they meet (the term ``−2·log(|λ1 + λ̄2|/(|λ1| + |λ2|))``)."""
    def poles(w2):
        p = np.array([-0.01 + 1.0j, -0.01 - 1.0j, -0.01 + 1j * w2, -0.01 - 1j * w2])
        return {"T": types.SimpleNamespace(poles=p[None, :])}

    gaps = [0.2, 0.05, 0.01, 0.001]
    alpha = [abscissa(poles(1 + g), 1)[0] for g in gaps]
    psi = [coalescence(poles(1 + g), 1)[0] for g in gaps]
    assert np.allclose(alpha, -0.01, rtol=0, atol=1e-15)
    assert np.all(np.diff(psi) > 0.1)
    # padding (a member with fewer poles) contributes nothing
    padded = types.SimpleNamespace(poles=np.array([[-1 + 1j, -1 - 1j, np.nan, np.nan]]))
    assert coalescence({"T": padded}, 1)[0] == pytest.approx(-np.log(1 / np.sqrt(2)), rel=1e-12)


def test_a_pole_tending_to_the_axis_at_a_face_where_it_cancels_is_no_instability():
    """specs/paper_table_box.yaml lets the valve's leakage Cp2 range down to 0, where a closed-loop
    pole at about −γ·R·T·Cp2/V2o and a zero beside it cancel exactly; the ascent follows that pole
    toward the axis (a computed real part of 0 at Cp2 ≈ 1e-48), which is the limit of a stable
    pole, not a crossing: no member is added and the family stays stable."""
    spec = qftopt.load_spec(os.path.join(ROOT, "specs", "paper_table_box.yaml"))
    settings = dataclasses.replace(spec.check, random_members=200, loop_margins=False, worst_case_search=False)
    r = qftopt.check(spec, spec.reference_designs["hand"], settings)
    assert r.instability_search["max_real_pole"] > -1e-9  # it did reach the axis
    assert r.instability_search["unstable_found"] == 0 and r.stable
    off = qftopt.check(spec, spec.reference_designs["hand"], dataclasses.replace(settings, instability_search=False))
    assert r.members_checked == off.members_checked
