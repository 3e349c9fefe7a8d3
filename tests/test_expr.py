"""The expression language: whitelist parsing and the numpy and exact (zpk) backends."""

import numpy as np
import pytest

from qftopt.expressions import expr as ex
from qftopt.errors import SpecError
from qftopt.expressions.zpk import ZpkOps, s_variable


def ev(text, **env):
    return ex.evaluate(ex.parse(text), ex.NUMPY, lambda n: env[n])


def test_arithmetic_and_precedence():
    assert ev("1 + 2*3 - 4/2") == pytest.approx(5.0)
    assert ev("-(2)**2") == pytest.approx(-4.0)  # Python precedence: -(2**2)
    assert ev("2**-2") == pytest.approx(0.25)
    assert ev("1.5e-3*2e3") == pytest.approx(3.0)
    assert ev("(a + b)*c", a=1.0, b=2.0, c=4.0) == pytest.approx(12.0)


def test_names_and_constants():
    node = ex.parse("(Kp*s + Ki)/s")
    assert ex.names(node) == {"Kp", "Ki", "s"}
    assert ex.constant_value("1/15") == pytest.approx(1 / 15, rel=1e-15)
    assert ex.constant_value("5e-5") == pytest.approx(5e-5, rel=1e-15)
    with pytest.raises(SpecError, match="names"):
        ex.constant_value("Kp")


@pytest.mark.parametrize("text", [
    "sqrt(s)", "s**0.5", "s**Kp", "__import__('os')", "a.b", "a[0]", "'x'", "a if b else c",
    "lambda: 1", "a < b", "2**s", "s % 2", "", "(", "s // 2", "True",
])
def test_rejects_anything_not_rational(text):
    with pytest.raises(SpecError):
        ex.parse(text, "blocks.G")


def test_rejection_names_the_path():
    with pytest.raises(SpecError) as info:
        ex.parse("sqrt(s)", "blocks.G")
    assert info.value.path == "blocks.G"
    assert "rational" in str(info.value)


def test_numpy_backend_broadcasts_members_by_frequencies():
    omega = np.array([1.0, 10.0])
    k = np.array([[1.0], [2.0], [3.0]])
    val = ex.evaluate(ex.parse("k/(s + 1)"), ex.NUMPY, {"k": k, "s": 1j * omega[None, :]}.__getitem__)
    assert val.shape == (3, 2)
    np.testing.assert_allclose(val, k / (1j * omega + 1), rtol=1e-15)


def _zpk(text, n=1, **env):
    ops = ZpkOps(n)
    env = {k: np.full(n, v) for k, v in env.items()}
    env["s"] = s_variable(n)
    return ops.lift(ex.evaluate(ex.parse(text), ops, env.__getitem__))


def test_zpk_cancels_the_loop_denominator_exactly():
    # L = 1/(s (s+1)): T = L/(1+L) = 1/(s^2 + s + 1); the plant poles 0 and -1 must cancel.
    t = _zpk("L/(1 + L)".replace("L", "(1/(s*(s + 1)))"))
    k, z, p = t.member(0)
    assert len(z) == 0 and len(p) == 2
    np.testing.assert_allclose(sorted(p.real), [-0.5, -0.5], atol=1e-12)
    np.testing.assert_allclose(sorted(abs(p.imag)), [np.sqrt(3) / 2] * 2, atol=1e-12)


def test_zpk_cancels_exact_s_factors():
    # (c + V s) with c = 0 gives an exact root at 0 that cancels against s: no pole at 0 remains.
    t = _zpk("(c + V*s)/(s*(s + 2))", c=0.0, V=3.0)
    k, z, p = t.member(0)
    assert k == pytest.approx(3.0)
    assert len(z) == 0 and list(p) == [-2.0]


def test_zpk_matches_numpy_evaluation():
    text = "(2*s + 3)/(s**2 + 0.4*s + 4) + 1/(s + 5)*(s - 1)"
    t = _zpk(text)
    s = 1j * np.logspace(-2, 2, 50)
    direct = ex.evaluate(ex.parse(text), ex.NUMPY, {"s": s}.__getitem__)
    np.testing.assert_allclose(t(s)[0], direct, rtol=1e-10)


def test_zpk_batches_members_with_different_root_counts():
    # Member 0 has c = 0 (the s factor cancels), member 1 has c = 1 (it does not).
    ops = ZpkOps(2)
    env = {"c": np.array([0.0, 1.0]), "s": s_variable(2)}
    t = ops.lift(ex.evaluate(ex.parse("(c + s)/(s*(s + 2))"), ops, env.__getitem__))
    assert len(t.member(0)[2]) == 1
    assert len(t.member(1)[2]) == 2
    s = 1j * np.array([0.5, 3.0])
    np.testing.assert_allclose(t(s)[1], (1 + s) / (s * (s + 2)), rtol=1e-12)
