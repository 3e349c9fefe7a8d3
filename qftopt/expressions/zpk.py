"""Zero/pole/gain backend: exact rational functions, batched over members.

Closed-loop functions built from blocks carry many common factors: with ``L = n/d``,
``L/(1+L)`` is ``(n/d)·(d/(d+n))`` and the factor ``d`` must cancel, or a pole of the plant
would be read as a closed-loop pole. Working with roots makes the cancellation exact: the
roots of one factor are computed by the same float operations wherever it appears, so they
are bit-for-bit equal and cancel (a tight relative tolerance, :data:`MATCH_RTOL`, also pairs
roots that agree to about 1e-9). With Cp1 = Cp2 = 0 the paper's factors ``V·s`` have roots
exactly 0.0 and cancel.

A delay ``exp(-tau*s)`` is carried exactly as a per-member factor ``e^{-delay·s}`` as long
as the algebra keeps it a factor (``C·P`` with a delayed plant); a sum of terms with
different delays (``1 + L`` of a delayed loop) has no zero/pole/gain form and raises
:class:`NotRational`, unless the backend is asked for a Padé model of the delays
(``ZpkOps(n, pade_order=N)``, for step responses and the optimizer's stability model).

A :class:`Zpk` holds ``n`` members at once: gains of shape ``(n,)`` and roots of shape
``(n, r)``, with ``nan`` marking a root a member does not have (after cancellations the
members' root counts may differ). All operations are vectorized over members; polynomial
roots come from batched companion-matrix eigenvalues.
"""

from __future__ import annotations

import numpy as np

from qftopt.expressions.expr import Ops

MATCH_RTOL = 1e-9

POLES_PER_DIVISION = 8
"""Pole factors multiplied together before one complex division in :meth:`Zpk.__call__`: the
product stays within float64 range for |s − p| up to 1e38, and 8 poles cost 8 multiplications
and one division instead of 8 divisions."""

BLOCK_ELEMENTS = 50_000
"""Members × frequencies per block of :func:`magnitude_db`: the temporaries (400 kB) stay in
the CPU cache, about 3× faster than whole-array passes on the paper's 4033 × 801 grid."""


class NotRational(ValueError):
    """The expression has no zero/pole/gain form (a sum of differently delayed terms)."""


class NegativeDelay(ValueError):
    """A delay ``exp(-tau*s)`` with ``tau < 0`` for some member."""


class Zpk:
    """Rational functions ``k · Π(s - z) / Π(s - p)``, times ``e^{-delay·s}``, for ``n`` members.

    Parameters
    ----------
    k : array, shape (n,)
        Gains (ratio of leading coefficients); 0 for the zero function.
    zeros, poles : array, shape (n, r)
        Complex roots; ``nan`` where a member has fewer roots.
    delay : array, shape (n,), optional
        Time delay of each member (s); 0 by default.
    """

    __slots__ = ("k", "zeros", "poles", "delay", "_groups", "_magnitude")

    def __init__(self, k, zeros, poles, delay=None):
        self.k = np.asarray(k, dtype=float)
        self.zeros = _compact(np.asarray(zeros, dtype=complex).reshape(len(self.k), -1))
        self.poles = _compact(np.asarray(poles, dtype=complex).reshape(len(self.k), -1))
        self.delay = np.zeros(len(self.k)) if delay is None else np.broadcast_to(
            np.asarray(delay, dtype=float), self.k.shape)

    def __len__(self) -> int:
        return len(self.k)

    @property
    def delayed(self) -> bool:
        """Whether any member has a nonzero delay."""
        return bool(np.any(self.delay != 0))

    def take(self, rows) -> "Zpk":
        """The members ``rows`` (an index array or a slice)."""
        return Zpk(self.k[rows], self.zeros[rows], self.poles[rows], self.delay[rows])

    def groups(self) -> list:
        """Members grouped by which roots they have: ``[(rows, zeros, poles), ...]``.

        Within a group the root arrays are dense (no ``nan``); computed once per object.
        """
        cached = getattr(self, "_groups", None)
        if cached is not None:
            return cached
        present = np.concatenate([~np.isnan(self.zeros), ~np.isnan(self.poles)], axis=1)
        nz = self.zeros.shape[1]
        if present.shape[1] <= 62:
            keys = present.astype(np.int64) @ (np.int64(1) << np.arange(present.shape[1], dtype=np.int64))
            _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
            patterns = present[first]
        else:
            patterns, inverse = np.unique(present, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        out = []
        for g, pattern in enumerate(patterns):
            rows = np.flatnonzero(inverse == g)
            out.append((rows, self.zeros[rows][:, pattern[:nz]], self.poles[rows][:, pattern[nz:]]))
        self._groups = out
        return out

    def member(self, i: int) -> tuple[float, np.ndarray, np.ndarray]:
        """Gain, zeros and poles of member ``i`` (absent roots dropped)."""
        z = self.zeros[i]
        p = self.poles[i]
        return float(self.k[i]), z[~np.isnan(z)], p[~np.isnan(p)]

    def __call__(self, s) -> np.ndarray:
        """Evaluate at points ``s``; returns shape ``(n, len(s))``.

        Members are evaluated in cache-sized blocks (:meth:`blocks`); the pole factors are
        multiplied into a separate denominator that divides the numerator every
        :data:`POLES_PER_DIVISION` poles (a complex division costs numpy about nine
        multiplications), so high orders do not overflow either.
        """
        s = np.atleast_1d(np.asarray(s, dtype=complex)).ravel()
        out = np.empty((len(self), len(s)), dtype=complex)
        for r, zeros, poles in self.blocks(len(s)):
            acc = np.empty((len(r), len(s)), dtype=complex)
            acc[:] = self.k[r, None]
            if self.delay[r].any():
                acc *= np.exp(-self.delay[r, None] * s[None, :])
            with np.errstate(all="ignore"):
                out[r] = _fold_complex(acc, zeros, poles, s[None, :])
        return out

    def blocks(self, points: int):
        """Yield ``(rows, zeros, poles)`` for blocks of members that have the same roots, at most
        :data:`BLOCK_ELEMENTS` member × point values each for ``points`` points (the root arrays
        dense, without ``nan``)."""
        step = max(1, BLOCK_ELEMENTS // max(points, 1))
        for rows, zeros, poles in self.groups():
            for a in range(0, len(rows), step):
                yield rows[a:a + step], zeros[a:a + step], poles[a:a + step]


def _fold(acc: np.ndarray, den: np.ndarray, tmp: np.ndarray, zeros: list, poles: list,
          ones: bool = False) -> np.ndarray:
    """``acc · Π zero factors / Π pole factors`` in place, zero and pole factors alternating.

    Each factor is ``(degree, fill)``, ``fill(out)`` writing it into ``out`` and returning it.
    The pole factors multiply ``den``, which divides ``acc`` once their degrees reach
    :data:`POLES_PER_DIVISION` and at the end (one division instead of one per pole).
    With ``ones``, ``acc`` stands for ones and the first zero factor is written into it (the
    same values as ``1 ·`` that factor, one pass over the block fewer); its contents are not read.
    """
    pending = 0  # root degree of the poles multiplied into ``den`` since the last division
    for j in range(max(len(zeros), len(poles))):
        if j == 0 and ones and zeros:
            zeros[0][1](acc)
        elif j < len(zeros):
            acc *= zeros[j][1](tmp)
        if j < len(poles):
            degree, fill = poles[j]
            if pending:
                den *= fill(tmp)
            else:
                fill(den)
            pending += degree
            if pending >= POLES_PER_DIVISION:
                acc /= den
                pending = 0
    if pending:
        acc /= den
    return acc


def _fold_complex(acc: np.ndarray, zeros: np.ndarray, poles: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``acc · Π(s − z) / Π(s − p)`` in place, for complex ``acc`` and points ``s`` (:func:`_fold`)."""
    def factors(roots):
        return [(1, lambda out, r=roots[:, j:j + 1]: np.subtract(s, r, out=out)) for j in range(roots.shape[1])]

    return _fold(acc, np.empty_like(acc), np.empty_like(acc), factors(zeros), factors(poles))


def _compact(roots: np.ndarray) -> np.ndarray:
    """Drop columns that are absent (nan) for every member."""
    if roots.shape[1] == 0:
        return roots
    keep = ~np.all(np.isnan(roots), axis=0)
    if keep.all():
        return roots
    return roots[:, keep]


def _cancel(zeros: np.ndarray, poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove pairs of equal roots from the two batched multisets."""
    if zeros.shape[1] == 0 or poles.shape[1] == 0:
        return zeros, poles
    zeros = zeros.copy()
    poles = poles.copy()
    rows = np.arange(len(zeros))
    zabs = np.abs(zeros)
    for j in range(poles.shape[1]):
        p = poles[:, j:j + 1]
        tol = MATCH_RTOL * np.maximum(np.abs(p), zabs)
        hit = np.abs(zeros - p) <= tol  # nan compares False
        any_hit = hit.any(axis=1)
        if not any_hit.any():
            continue
        first = np.argmax(hit, axis=1)
        r = rows[any_hit]
        zeros[r, first[any_hit]] = np.nan
        zabs[r, first[any_hit]] = np.nan
        poles[r, j] = np.nan
    return _compact(zeros), _compact(poles)


def _poly(roots: np.ndarray) -> np.ndarray:
    """Monic polynomials of batched roots, shape ``(n, r+1)``, highest power first.

    An absent root leaves the degree lower: its row gets a leading zero instead.
    """
    n, r = roots.shape
    c = np.zeros((n, r + 1), dtype=complex)
    c[:, 0] = 1.0
    for j in range(r):
        z = roots[:, j:j + 1]
        absent = np.isnan(z)
        shifted = np.concatenate([np.zeros((n, 1)), c[:, :-1]], axis=1)  # c / s, as coefficients
        times = c - np.nan_to_num(z) * shifted
        c = np.where(absent, shifted, times)
    return c


def _polymul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched polynomial product (rows), highest power first."""
    n = max(len(a), len(b))
    out = np.zeros((n, a.shape[1] + b.shape[1] - 1), dtype=complex)
    for j in range(b.shape[1]):
        out[:, j:j + a.shape[1]] += a * b[:, j:j + 1]
    return out


def _pad_left(c: np.ndarray, width: int) -> np.ndarray:
    return np.concatenate([np.zeros((len(c), width - c.shape[1]), dtype=c.dtype), c], axis=1)


def roots_batched(coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leading coefficients and roots of batched real polynomials.

    Parameters
    ----------
    coeffs : array, shape (n, d+1)
        Highest power first; leading zeros lower a member's degree, trailing zeros give
        exact roots at 0.

    Returns
    -------
    lead : array, shape (n,)
        Leading (first nonzero) coefficient; 0 for the zero polynomial.
    roots : array, shape (n, d)
        Roots, ``nan`` where a member has fewer.
    """
    coeffs = np.real_if_close(coeffs, tol=1e6)
    if np.iscomplexobj(coeffs):
        coeffs = coeffs.real
    if not np.all(np.isfinite(coeffs)):
        raise np.linalg.LinAlgError("non-finite polynomial coefficients")
    n, width = coeffs.shape
    nonzero = coeffs != 0
    lead_idx = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1), width)
    trail = np.where(nonzero.any(axis=1), np.argmax(nonzero[:, ::-1], axis=1), 0)
    lead = np.where(lead_idx < width, coeffs[np.arange(n), np.minimum(lead_idx, width - 1)], 0.0)
    roots = np.full((n, max(width - 1, 0)), np.nan, dtype=complex)
    keys = lead_idx * (width + 1) + trail  # one integer per (leading, trailing) zero pattern
    for key in np.unique(keys):
        li, tr = divmod(int(key), width + 1)
        rows = np.flatnonzero(keys == key)
        deg = width - 1 - li - tr  # degree of the part without roots at 0
        if li >= width:
            continue
        if tr:
            roots[rows, :tr] = 0.0
        if deg == 1:
            roots[rows, tr] = -coeffs[rows, li + 1] / coeffs[rows, li]
        elif deg > 1:
            c = coeffs[rows, li:width - tr]
            comp = np.zeros((len(rows), deg, deg))
            comp[:, 0, :] = -c[:, 1:] / c[:, :1]
            comp[:, np.arange(1, deg), np.arange(deg - 1)] = 1.0
            roots[rows, tr:tr + deg] = np.linalg.eigvals(comp)
    return lead, roots


class ZpkOps(Ops):
    """Backend producing :class:`Zpk` values for a batch of ``n`` members.

    Names must evaluate to arrays of shape ``(n,)`` or ``(n, 1)``, floats, or ``Zpk``.
    """

    def __init__(self, n: int, pade_order: int | None = None):
        self.n = n
        self.pade_order = pade_order

    def exp(self, a) -> Zpk:
        """``exp(-tau·s)``: the delay as a factor, or its Padé model with ``pade_order``."""
        a = self.lift(a)
        present = ~np.isnan(a.zeros)
        linear = (a.k == 0) | ((present.sum(axis=1) == 1) & np.all(np.where(present, a.zeros == 0, True), axis=1))
        if a.poles.shape[1] or a.delayed or not np.all(linear):
            raise NotRational("exp() of something other than -tau*s")
        tau = np.where(a.k == 0, 0.0, -a.k)
        if np.any(tau < 0):
            raise NegativeDelay(f"a negative delay ({tau.min():g} s): exp(-tau*s) needs tau >= 0")
        if self.pade_order is None:
            empty = np.zeros((self.n, 0), dtype=complex)
            return Zpk(np.ones(self.n), empty, empty, tau)
        return pade(tau, self.pade_order)

    def const(self, value) -> Zpk:
        k = np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (self.n,))
        empty = np.zeros((self.n, 0), dtype=complex)
        return Zpk(k, empty, empty)

    def lift(self, value) -> Zpk:
        """Turn a number, an array of member values or a Zpk into a Zpk."""
        return value if isinstance(value, Zpk) else self.const(value)

    def mul(self, a, b) -> Zpk:
        a, b = self.lift(a), self.lift(b)
        delay = a.delay + b.delay
        if a.zeros.shape[1] + a.poles.shape[1] == 0:
            return Zpk(a.k * b.k, b.zeros, b.poles, delay)
        if b.zeros.shape[1] + b.poles.shape[1] == 0:
            return Zpk(a.k * b.k, a.zeros, a.poles, delay)
        z, p = _cancel(np.concatenate([a.zeros, b.zeros], axis=1), np.concatenate([a.poles, b.poles], axis=1))
        return Zpk(a.k * b.k, z, p, delay)

    def div(self, a, b) -> Zpk:
        a, b = self.lift(a), self.lift(b)
        if np.any(b.k == 0):
            raise ZeroDivisionError("division by the zero function")
        return self.mul(a, Zpk(1.0 / b.k, b.poles, b.zeros, -b.delay))

    def neg(self, a) -> Zpk:
        a = self.lift(a)
        return Zpk(-a.k, a.zeros, a.poles, a.delay)

    def add(self, a, b) -> Zpk:
        a, b = self.lift(a), self.lift(b)
        if np.all(a.k == 0):
            return b
        if np.all(b.k == 0):
            return a
        delay = np.where(a.k == 0, b.delay, a.delay)
        if np.any((a.k != 0) & (b.k != 0) & (a.delay != b.delay)):
            raise NotRational("a sum of terms with different delays has no zero/pole/gain form")
        only_b, only_a = _cancel(b.poles, a.poles)  # b's poles not in a; a's poles not in b
        den = np.concatenate([a.poles, only_b], axis=1)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow: roots_batched raises on it
            num_a = a.k[:, None] * _polymul(_poly(a.zeros), _poly(only_b))
            num_b = b.k[:, None] * _polymul(_poly(b.zeros), _poly(only_a))
            width = max(num_a.shape[1], num_b.shape[1])
            num = _pad_left(num_a, width) + _pad_left(num_b, width)
        lead, zeros = roots_batched(num)
        z, p = _cancel(zeros, den)
        return Zpk(lead, z, p, delay)

    def sub(self, a, b) -> Zpk:
        return self.add(a, self.neg(b))


def pade(tau: np.ndarray, order: int) -> Zpk:
    """The ``[order/order]`` Padé model of ``exp(-tau·s)`` for each member's ``tau`` (s).

    The roots of python-control's ``pade(1, order)`` scaled by ``1/tau``: poles in the left
    half plane, zeros their mirror images, gain ``(-1)^order``; 1 where ``tau`` is 0.
    """
    import control

    tau = np.asarray(tau, dtype=float)
    num, den = control.pade(1.0, order)
    z1, p1 = np.roots(num), np.roots(den)
    k1 = num[0] / den[0]
    n = len(tau)
    zeros = np.full((n, len(z1)), np.nan, dtype=complex)
    poles = np.full((n, len(p1)), np.nan, dtype=complex)
    on = tau > 0
    zeros[on] = z1[None, :] / tau[on, None]
    poles[on] = p1[None, :] / tau[on, None]
    return Zpk(np.where(on, k1, 1.0), zeros, poles)


def s_variable(n: int) -> Zpk:
    """The Laplace variable ``s`` for ``n`` members."""
    return Zpk(np.ones(n), np.zeros((n, 1), dtype=complex), np.zeros((n, 0), dtype=complex))


def concat(parts: list) -> Zpk:
    """Join batches of members into one :class:`Zpk` (roots padded with ``nan``)."""
    def pad(arrays):
        width = max(a.shape[1] for a in arrays)
        return np.concatenate([np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=np.nan)
                               for a in arrays], axis=0)

    return Zpk(np.concatenate([p.k for p in parts]), pad([p.zeros for p in parts]), pad([p.poles for p in parts]),
               np.concatenate([p.delay for p in parts]))


def magnitude_db(tf: Zpk, omega: np.ndarray) -> np.ndarray:
    """``20·log10|f(jω)|`` of every member, shape ``(n, len(omega))``, from the roots.

    ``|jω − r|² = Re(r)² + (ω − Im r)²`` per root (``Re(r)² + ω²`` for real roots), a conjugate
    pair as one factor ``(|r|² − ω²)² + 4Re(r)²ω²``, multiplied out in real arithmetic, zero and
    pole factors alternating so high orders do not overflow; members are grouped by which roots
    they have, so absent roots cost nothing, and evaluated in cache-sized blocks
    (:func:`_magnitude_blocks`).
    """
    omega = np.asarray(omega, dtype=float).ravel()
    out = np.empty((len(tf), len(omega)))
    for rows, block in _magnitude_blocks(tf, omega):
        out[rows] = block
    return out


def magnitude_extremes(tf: Zpk, omega: np.ndarray, visit=None) -> tuple:
    """Per frequency, the largest and smallest ``20·log10|f(jω)|`` over members, and which.

    The same values as :func:`magnitude_db` reduced block by block, without the full
    ``(n, len(omega))`` array. Ties go to the lowest member index (as ``numpy.argmax``).
    ``visit(rows, block, block_max, block_min)``, when given, sees each finite block of member
    rows with its per-frequency largest and smallest values (the block is a reused buffer: read
    it, do not keep it).

    Returns
    -------
    fmax, imax, fmin, imin : arrays of shape ``(len(omega),)``
    finite : bool
        No value is ``nan`` or ``+inf`` (``-inf``, a zero of ``f``, is allowed); when ``False``
        the extremes are meaningless and the caller evaluates the full array to report where.
    """
    omega = np.asarray(omega, dtype=float).ravel()
    m = len(omega)
    fmax, fmin = np.full(m, -np.inf), np.full(m, np.inf)
    imax, imin = np.full(m, len(tf), dtype=np.int64), np.full(m, len(tf), dtype=np.int64)
    cols = np.arange(m)
    for rows, block in _magnitude_blocks(tf, omega):
        j = block.argmax(axis=0)
        v, r = block[j, cols], rows[j]
        # argmax picks a column's first nan, else its +inf: the column maxima tell the block is finite
        if np.isnan(v).any() or np.isposinf(v).any():
            return fmax, imax, fmin, imin, False
        jj = block.argmin(axis=0)
        vv, rr = block[jj, cols], rows[jj]
        if visit is not None:
            visit(rows, block, v, vv)
        up = (v > fmax) | ((v == fmax) & (r < imax))
        fmax, imax = np.where(up, v, fmax), np.where(up, r, imax)
        down = (vv < fmin) | ((vv == fmin) & (rr < imin))
        fmin, imin = np.where(down, vv, fmin), np.where(down, rr, imin)
    return fmax, imax, fmin, imin, True


def _magnitude_blocks(tf: Zpk, omega: np.ndarray):
    """Yield ``(member rows, 20·log10|f| of those rows)`` in cache-sized blocks.

    The yielded array is a reused buffer, valid until the next block is requested.
    ``|f|²/k²`` is the product of the zeros' squared factors over that of the poles'
    (:func:`_magnitude_factors`); the poles' product is kept apart and divides the zeros' every
    :data:`POLES_PER_DIVISION` root degrees (a real division costs about three multiplications).
    """
    w2 = omega * omega
    with np.errstate(divide="ignore"):
        gain_db = 20.0 * np.log10(np.abs(tf.k))
    step = max(1, BLOCK_ELEMENTS // max(len(omega), 1))
    buffers = np.empty((4, min(step, len(tf)), len(omega)))  # allocated once: no page faults per block
    for r, zero_factors, pole_factors in _magnitude_factors(tf):
        for a in range(0, len(r), step):
            rows = r[a:a + step]
            acc, den, tmp, aux = buffers[:, :len(rows)]
            if not zero_factors:
                acc.fill(1.0)

            def factors(listed):
                return [(f[0], lambda out, f=f: _factor(f, a, step, omega, w2, out, aux)) for f in listed]

            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                _fold(acc, den, tmp, factors(zero_factors), factors(pole_factors), ones=bool(zero_factors))
                np.log10(acc, out=acc)
                acc *= 10.0
                acc += gain_db[rows, None]
            yield rows, acc


def _factor(factor: tuple, a: int, step: int, omega, w2, out: np.ndarray, aux: np.ndarray) -> np.ndarray:
    """One squared factor ``|jω − r|²`` (or a conjugate pair's product) for rows ``a:a+step``.

    ``factor`` is ``(1, re², None)`` for a real root, ``(1, re², im)`` for a complex one and
    ``(2, |r|², 4re²)`` for a conjugate pair: ``(|r|² − ω²)² + 4re²·ω²``.
    """
    degree, c, d = factor
    c = c[a:a + step]
    if degree == 2:
        np.subtract(c, w2[None, :], out=out)
        np.square(out, out=out)
        np.multiply(d[a:a + step], w2[None, :], out=aux)
        out += aux
        return out
    if d is None:
        return np.add(w2[None, :], c, out=out)
    np.subtract(omega[None, :], d[a:a + step], out=out)
    np.square(out, out=out)
    out += c
    return out


def _magnitude_factors(tf: Zpk) -> list:
    """Members grouped for :func:`_magnitude_blocks`: ``[(rows, zero factors, pole factors)]``.

    Within a root-presence group (:meth:`Zpk.groups`), members are grouped further by how
    many of their zeros and poles are complex and whether those come in exact conjugate
    pairs (true for roots of real polynomials); then each pair is one quadratic factor,
    ``|jω − r|²·|jω − r̄|² = (|r|² − ω²)² + 4(Re r)²ω²``, which costs about half of two single
    factors. The grouping depends on each member's own roots only, so a member's values do
    not depend on which other members are evaluated with it.
    """
    cached = getattr(tf, "_magnitude", None)
    if cached is not None:
        return cached
    out = []
    for rows, zeros, poles in tf.groups():
        zs, zc, zok = _conjugate_layout(zeros)
        ps, pc, pok = _conjugate_layout(poles)
        keys = (zc * (zeros.shape[1] + 1) + pc) * 2 + (zok & pok)
        for key in np.unique(keys):
            sel = np.flatnonzero(keys == key)
            paired = bool(key % 2)
            out.append((rows[sel], _factors(zs[sel] if paired else zeros[sel], int(zc[sel[0]]) if paired else 0),
                        _factors(ps[sel] if paired else poles[sel], int(pc[sel[0]]) if paired else 0)))
    tf._magnitude = out
    return out


def _conjugate_layout(roots: np.ndarray) -> tuple:
    """Per member: roots sorted complex first (by real part, ``|Im|``, ``Im``), the number of
    complex roots, and whether each complex root at an even position is followed by its
    conjugate."""
    n, m = roots.shape
    if m == 0:
        return roots, np.zeros(n, dtype=np.int64), np.ones(n, dtype=bool)
    real = roots.imag == 0
    order = np.lexsort((roots.imag, np.abs(roots.imag), roots.real, real), axis=-1)
    ordered = np.take_along_axis(roots, order, axis=1)
    count = (~real).sum(axis=1)
    first, second = ordered[:, 0:m - 1:2], ordered[:, 1:m:2]
    conj = (second == np.conj(first)) & (first.imag < 0)
    inside = np.arange(first.shape[1])[None, :] < (count // 2)[:, None]
    ok = (count % 2 == 0) & np.all(conj | ~inside, axis=1)
    return ordered, count, ok


def _factors(roots: np.ndarray, paired: int) -> list:
    """The squared factors of :func:`_factor` for a group: the first ``paired`` roots (complex,
    in conjugate pairs) two at a time, the others one at a time."""
    out = []
    for j in range(0, paired, 2):
        r = roots[:, j:j + 1]
        out.append((2, r.real ** 2 + r.imag ** 2, 4.0 * r.real ** 2))
    for j in range(paired, roots.shape[1]):
        r = roots[:, j:j + 1]
        out.append((1, r.real ** 2, r.imag if r.imag.any() else None))
    return out
