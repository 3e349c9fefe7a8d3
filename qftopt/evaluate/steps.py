"""Exact unit step responses of members from their zero/pole/gain forms (numpy and scipy only).

Each member's exact form (:mod:`qftopt.expressions.zpk`, common factors cancelled) is realized
as a cascade of real first- and second-order sections (a series connection: a block
lower-triangular state matrix, well conditioned where a companion form of the whole
denominator is not). With the step input as one more state (``u̇ = 0``, ``u(0) = 1``) the
response is a matrix exponential: ``y(t) = [C D]·exp(M t)·e`` with
``M = [[A, B], [0, 0]]`` and ``e`` the last unit vector. On a uniform grid of step ``h`` that
is the exact propagation ``z_{k+1} = exp(M h) z_k``; anywhere else one matrix exponential
(:meth:`StepResponses.at`). A delay that stays a factor of the form (``e^{-τs}·R(s)``) is a
shift of ``R``'s response by ``τ``.

A closed loop with a delay inside has no such form; :func:`delayed_step_responses` takes the
delay's Padé models of :data:`PADE_ORDERS` and reports the largest difference of the two
responses on the grid as its *error estimate* (an estimate, not a proof: the higher order's
error is smaller than that difference when the Padé series converges, as it does for the
smooth signals of a stable loop).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from qftopt.expressions.zpk import Zpk

PADE_ORDERS = (8, 12)
"""The Padé orders of a delay inside a closed loop: the response of the higher one is judged,
their difference estimates its error."""

GRID_POINTS = 2000
"""Points of the checker's uniform time grid over the horizon."""


def _split(roots: np.ndarray) -> tuple:
    """Rows of dense roots (one signature) → complex roots of positive imaginary part and real
    roots (ascending), each ``(members, count)``."""
    tol = 1e-12 * np.maximum(np.abs(roots), 1.0)
    upper = roots.imag > tol
    real = np.abs(roots.imag) <= tol
    key = np.where(upper, 0, np.where(real, 1, 2))
    order = np.lexsort((np.where(real, roots.real, 0.0), key), axis=1)
    sorted_roots = np.take_along_axis(roots, order, axis=1)
    n_up, n_real = int(upper[0].sum()), int(real[0].sum())
    return sorted_roots[:, :n_up], sorted_roots[:, n_up:n_up + n_real].real


def _signature(roots: np.ndarray) -> np.ndarray:
    """Per member: how many complex roots of positive imaginary part and how many real ones."""
    present = ~np.isnan(roots)
    tol = 1e-12 * np.maximum(np.abs(np.nan_to_num(roots)), 1.0)
    upper = present & (np.nan_to_num(roots).imag > tol)
    real = present & (np.abs(np.nan_to_num(roots).imag) <= tol)
    return np.stack([upper.sum(axis=1), real.sum(axis=1)], axis=1)


def _quadratics(cplx: np.ndarray, real: np.ndarray) -> tuple:
    """Ascending monic factors: one per complex pair, one per two real roots, and a first-order
    one for an odd real root; ``(second-order (members, count, 3), first-order (members, 2) or None)``."""
    g = len(cplx)
    pairs = [np.stack([np.abs(cplx) ** 2, -2.0 * cplx.real, np.ones(cplx.shape)], axis=-1)]
    m = real.shape[1] // 2
    if m:
        a, b = real[:, 0:2 * m:2], real[:, 1:2 * m:2]
        pairs.append(np.stack([a * b, -(a + b), np.ones(a.shape)], axis=-1))
    second = np.concatenate(pairs, axis=1) if pairs else np.zeros((g, 0, 3))
    first = np.stack([-real[:, -1], np.ones(g)], axis=-1) if real.shape[1] % 2 else None
    return second, first


def _group_realization(k: np.ndarray, zeros: np.ndarray, poles: np.ndarray) -> tuple:
    """The cascade realization of members that share one root signature (dense roots).

    Returns ``(M, c)``: the augmented matrices ``[[A, B], [0, 0]]`` (members, n+1, n+1) and the
    output rows ``[C D]`` (members, n+1).
    """
    g = len(k)
    p2, p1 = _quadratics(*_split(poles))
    z2, z1 = _quadratics(*_split(zeros))
    dens = [p2[:, i] for i in range(p2.shape[1])] + ([p1] if p1 is not None else [])
    nums = [np.ones((g, 1)) for _ in dens]
    for i in range(z2.shape[1]):         # a pair of zeros to each of the first second-order sections
        nums[i] = z2[:, i]
    if z1 is not None:
        free = next(j for j in range(len(dens)) if nums[j].shape[1] < dens[j].shape[1])
        nums[free] = z1
    n = sum(d.shape[1] - 1 for d in dens)
    A, B, C = np.zeros((g, n, n)), np.zeros((g, n)), np.zeros((g, n))
    D = k.astype(float).copy()          # the gain first: the input of the first section is k·u
    at = 0
    for b, a in zip(nums, dens):
        m = a.shape[1] - 1
        b = np.concatenate([b, np.zeros((g, m + 1 - b.shape[1]))], axis=1)
        d = b[:, m]
        Ai = np.zeros((g, m, m))
        Ai[:, :-1, 1:] = np.eye(m - 1)
        Ai[:, -1, :] = -a[:, :m]
        Ci = b[:, :m] - d[:, None] * a[:, :m]
        # the section's input is the output so far, y = C x + D u
        A[:, at:at + m, at:at + m] = Ai
        A[:, at + m - 1, :at] = C[:, :at]
        B[:, at + m - 1] = D
        C[:, :at] *= d[:, None]
        C[:, at:at + m] = Ci
        D = d * D
        at += m
    M = np.zeros((g, n + 1, n + 1))
    M[:, :n, :n], M[:, :n, n] = A, B
    return M, np.concatenate([C, D[:, None]], axis=1)


def realization(k: float, zeros: np.ndarray, poles: np.ndarray) -> tuple:
    """A real state-space ``(A, B, C, D)`` of ``k·Π(s − z)/Π(s − p)`` (proper), in cascade form.

    Parameters
    ----------
    k : float
    zeros, poles : arrays of complex
        Without ``nan`` (conjugate pairs complete).

    Returns
    -------
    A : array, shape (n, n)
    B : array, shape (n,)
    C : array, shape (n,)
    D : float
    """
    zeros, poles = np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex)
    if len(zeros) > len(poles):
        raise ValueError(f"not proper: {len(zeros)} zeros, {len(poles)} poles")
    M, c = _group_realization(np.array([float(k)]), zeros[None, :], poles[None, :])
    n = M.shape[1] - 1
    return M[0, :n, :n], M[0, :n, n], c[0, :n], float(c[0, n])


BLOCK = 64
"""Grid points propagated one by one before the rest follow in blocks (``z_{j+B} = Φ^B z_j``)."""


class StepResponses:
    """Exact unit step responses of the members of an exact form.

    Parameters
    ----------
    tf : Zpk
        Proper rational functions (a factor delay is a shift).
    horizon : float
        Judged on ``[0, horizon]`` s.
    points : int
        Points of the uniform grid.

    Attributes
    ----------
    t : array
        The grid, s.
    y : array, shape (members, len(t))
        The responses on it.
    final : array
        Each member's final value ``f(0)`` (the value a stable response tends to; ``inf`` with a
        pole at the origin).
    """

    def __init__(self, tf: Zpk, horizon: float, points: int = GRID_POINTS):
        self.tf = tf
        self.t = np.linspace(0.0, float(horizon), int(points))
        n = len(tf)
        self.delay = np.asarray(tf.delay, dtype=float)
        self.groups = []  # (rows, M, c)
        self.where = np.zeros((n, 2), dtype=int)  # member → (group, position)
        sig = np.concatenate([_signature(tf.zeros), _signature(tf.poles)], axis=1)
        keys, inverse = np.unique(sig, axis=0, return_inverse=True)
        for gi in range(len(keys)):
            rows = np.flatnonzero(inverse.ravel() == gi)
            z = _dense(tf.zeros[rows])
            p = _dense(tf.poles[rows])
            if z.shape[1] > p.shape[1]:
                raise ValueError(f"not proper: {z.shape[1]} zeros, {p.shape[1]} poles")
            M, c = _group_realization(tf.k[rows], z, p)
            self.where[rows, 0], self.where[rows, 1] = len(self.groups), np.arange(len(rows))
            self.groups.append((rows, M, c))
        with np.errstate(divide="ignore", invalid="ignore"):
            zp = np.prod(np.where(np.isnan(tf.zeros), 1.0, -tf.zeros), axis=1)
            pp = np.prod(np.where(np.isnan(tf.poles), 1.0, -tf.poles), axis=1)
            self.final = np.where(pp == 0, np.inf, np.real(tf.k * zp / np.where(pp == 0, 1.0, pp)))
        self.y = self._grid()

    def _grid(self) -> np.ndarray:
        """The responses on the grid: exact propagation by ``Φ = exp(M h)`` from each member's
        first grid point at or after its delay (reached by one exponential), the first
        :data:`BLOCK` points one by one and the rest in blocks."""
        t = self.t
        h = t[1] - t[0] if len(t) > 1 else 0.0
        out = np.zeros((len(self.delay), len(t)))
        for rows, Ms, cs in self.groups:
            size = Ms.shape[1]
            phi = expm(Ms * h) if h > 0 else np.broadcast_to(np.eye(size), Ms.shape).copy()
            d = self.delay[rows]
            first = np.searchsorted(t, d - 1e-15 * max(t[-1], 1.0))
            z0 = np.zeros((len(rows), size))
            z0[:, -1] = 1.0
            late = np.flatnonzero(first > 0)
            for r in late[first[late] < len(t)]:
                z0[r] = expm(Ms[r] * max(t[first[r]] - d[r], 0.0))[:, -1]
            # states at the grid points j = first + i, i = 0 .. len(t)-1 (beyond the grid dropped)
            count = len(t)
            block = min(BLOCK, count)
            states = np.empty((len(rows), size, count))
            z = z0
            for i in range(block):
                states[:, :, i] = z
                z = np.einsum("ijk,ik->ij", phi, z)
            power = np.linalg.matrix_power(phi, block) if block else phi
            for a in range(block, count, block):
                b = min(a + block, count)
                states[:, :, a:b] = power @ states[:, :, a - block:b - block]
            y = np.einsum("ij,ijk->ik", cs, states)
            for r, j0 in enumerate(first):
                if j0 < len(t):
                    out[rows[r], j0:] = y[r, :len(t) - j0]
        return out

    def _model(self, i: int) -> tuple:
        g, pos = self.where[i]
        _, M, c = self.groups[g]
        return M[pos], c[pos]

    def at(self, rows: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The responses of members ``rows`` at times ``t`` (one time per row), exactly."""
        rows = np.asarray(rows, dtype=int).ravel()
        t = np.broadcast_to(np.asarray(t, dtype=float).ravel(), rows.shape)
        out = np.zeros(len(rows))
        for j, (i, tj) in enumerate(zip(rows, t)):
            M, c = self._model(i)
            tau = tj - self.delay[i]
            if tau >= 0:
                out[j] = c @ expm(M * tau)[:, -1]
        return out

    def slope_at(self, rows: np.ndarray, t: np.ndarray) -> np.ndarray:
        """``dy/dt`` of members ``rows`` at times ``t`` (one per row): ``[C D]·M·exp(M t)·e``."""
        rows = np.asarray(rows, dtype=int).ravel()
        t = np.broadcast_to(np.asarray(t, dtype=float).ravel(), rows.shape)
        out = np.zeros(len(rows))
        for j, (i, tj) in enumerate(zip(rows, t)):
            M, c = self._model(i)
            tau = tj - self.delay[i]
            if tau >= 0:
                out[j] = c @ (M @ expm(M * tau)[:, -1])
        return out


def _dense(roots: np.ndarray) -> np.ndarray:
    """Rows of roots with the same count, ``nan`` padding dropped."""
    present = ~np.isnan(roots)
    count = int(present[0].sum()) if len(roots) else 0
    order = np.argsort(~present, axis=1, kind="stable")
    return np.take_along_axis(roots, order, axis=1)[:, :count]


def step_responses(tf: Zpk, horizon: float, points: int = GRID_POINTS) -> StepResponses:
    """:class:`StepResponses` of exact forms on ``[0, horizon]`` s."""
    return StepResponses(tf, horizon, points)
