"""The exact-form magnitudes: conjugate pairs as one quadratic factor, equal to complex evaluation."""

import numpy as np
import pytest

from qftopt.expressions.zpk import Zpk, _magnitude_factors, magnitude_db, magnitude_extremes

OMEGA = np.logspace(-2, 5, 1401)
RNG = np.random.default_rng(20261212)
N = 120


def _pairs(count: int, zeta: float) -> np.ndarray:
    wn = 10.0 ** RNG.uniform(-1, 4, (N, count))
    re, im = -zeta * wn, wn * np.sqrt(1.0 - zeta ** 2)
    return np.concatenate([re + 1j * im, re - 1j * im], axis=1)


def _reference_db(tf: Zpk) -> np.ndarray:
    """``20log10|f(jω)|`` by plain complex arithmetic on each member (no pairing, no blocks)."""
    out = np.empty((len(tf), len(OMEGA)))
    s = 1j * OMEGA
    for i in range(len(tf)):
        k, z, p = tf.member(i)
        val = np.full(len(s), k, dtype=complex)
        for r in z:
            val *= s - r
        for r in p:
            val /= s - r
        out[i] = 20.0 * np.log10(np.abs(val))
    return out


CASES = {
    # resonances at ζ = 1e-3 and 1e-4 (the quadratic form's worst case near ω = |r|)
    "lightly damped": Zpk(RNG.uniform(0.1, 10, N), _pairs(1, 1e-3),
                          np.concatenate([_pairs(2, 1e-4), -RNG.uniform(0.1, 100, (N, 3))], axis=1)),
    # a repeated pair sorts as (p̄, p̄, p, p): not adjacent conjugates, so one factor at a time
    "repeated pair": Zpk(np.ones(N), np.zeros((N, 1)),
                         np.concatenate([np.repeat(_pairs(1, 0.1)[:, :1], 2, axis=1),
                                         np.repeat(_pairs(1, 0.1)[:, 1:], 2, axis=1)], axis=1)),
    # right-half-plane pair and zeros of both signs
    "unstable pair": Zpk(RNG.uniform(-5, 5, N), np.concatenate([RNG.uniform(-10, 10, (N, 2)), _pairs(1, -0.2)], axis=1),
                         _pairs(3, 0.3)),
    # a complex root without its conjugate (not from a real polynomial)
    "no conjugate": Zpk(np.ones(N), np.full((N, 1), -1.0 + 2.0j), _pairs(2, 0.5)),
    # high order, large gain: the separate pole product must not overflow
    "high order": Zpk(np.full(N, 1e30), -RNG.uniform(0.1, 1e4, (N, 4)),
                      np.concatenate([_pairs(6, 0.05), -RNG.uniform(1, 1e5, (N, 3))], axis=1)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_magnitudes_equal_complex_evaluation(name):
    tf = CASES[name]
    got, ref = magnitude_db(tf, OMEGA), _reference_db(tf)
    assert np.all(np.isfinite(got))
    # Relative rounding of |f|² near a resonance of damping ζ is about eps/ζ² for the quadratic
    # form (1e-8 at ζ = 1e-4, i.e. 4e-8 dB); elsewhere ~1e-14 dB. 1e-6 dB is far below the
    # checker's 0.01 dB tolerance.
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)


def test_pairs_are_used_only_for_exact_conjugates():
    degrees = {name: sorted({f[0] for _, zf, pf in _magnitude_factors(tf) for f in zf + pf})
               for name, tf in CASES.items()}
    assert degrees["lightly damped"] == [1, 2]
    assert degrees["repeated pair"] == [1]
    # the lone complex zero makes the member's roots asymmetric: no pairing at all
    assert degrees["no conjugate"] == [1]


def test_a_members_values_do_not_depend_on_the_others():
    # Mixed members (paired and not, different complex counts) in one batch give the same
    # values, bit for bit, as each subset on its own (the checker splits families freely).
    parts = [CASES["lightly damped"], CASES["repeated pair"], CASES["no conjugate"]]
    width = max(p.zeros.shape[1] for p in parts), max(p.poles.shape[1] for p in parts)

    def pad(a, w):
        return np.pad(a, ((0, 0), (0, w - a.shape[1])), constant_values=np.nan)

    mixed = Zpk(np.concatenate([p.k for p in parts]), np.concatenate([pad(p.zeros, width[0]) for p in parts]),
                np.concatenate([pad(p.poles, width[1]) for p in parts]))
    order = RNG.permutation(len(mixed))
    shuffled = Zpk(mixed.k[order], mixed.zeros[order], mixed.poles[order])
    whole = magnitude_db(mixed, OMEGA)
    assert np.array_equal(magnitude_db(shuffled, OMEGA), whole[order])
    for i, p in enumerate(parts):
        assert np.array_equal(magnitude_db(p, OMEGA), whole[i * N:(i + 1) * N])
    fmax, imax, fmin, imin, finite = magnitude_extremes(mixed, OMEGA)
    assert finite
    cols = np.arange(len(OMEGA))
    assert np.array_equal(fmax, whole.max(axis=0)) and np.array_equal(imax, whole.argmax(axis=0))
    assert np.array_equal(fmin, whole[imin, cols]) and np.array_equal(fmin, whole.min(axis=0))
