"""A stabilizing start from the Nyquist count alone (measured or delayed loops).

Candidates (the start, the screened points of the box, earlier references, and
:data:`SOBOL_POINTS` points of the box of its own) are scored, nearest the start first, by how
many sampled members they give the required Nyquist count of ``1 + L``; the first that gives
it to every member is the answer. From the best, each
member it misses takes as its reference the nearest candidate that has its count, and one NLP
maximizes the smallest Nyquist row (:mod:`qftopt.synthesis.nyquist_rows`) of every member
around its own reference, ``t`` over the tunables with every row ``≥ t``: at ``t > 0`` each
member has its reference's count. The result joins the candidates and the pass repeats while
the number of members with the required count grows.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from qftopt.synthesis import global_search as gs

SOBOL_POINTS = 64
"""Scrambled Sobol' points of the box (seed 0) scored besides the given candidates."""

PASSES = 6
"""Passes of :func:`stabilizing_start` at most."""

KEEP = 16
"""Members that already have the required count and whose rows are the smallest enter each pass."""

T_CAP = 0.2
"""The smallest row is not pushed above this (the start need not be central, only stable)."""


def _nearest(cands: np.ndarray, ok: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per member, the index of the candidate nearest ``x`` (scaled box, max norm) that has its
    count, or −1."""
    span = np.where(hi > lo, hi - lo, 1.0)
    dist = np.max(np.abs((cands - x) / span), axis=1)
    order = np.argsort(dist, kind="stable")
    out = np.full(ok.shape[1], -1)
    for c in order[::-1]:  # nearest last: it wins
        out[ok[c]] = c
    return out


def stabilizing_start(model, family, x0: np.ndarray, bounds: tuple, candidates: list,
                      ipopt: dict | None = None) -> tuple[np.ndarray, int]:
    """A design with the required Nyquist count on every member of ``family``, or the best found.

    Parameters
    ----------
    model : NyquistModel
    family : Family
    x0 : array
        The start (scaled).
    bounds : tuple of arrays
        Lower and upper bounds of the scaled tunables.
    candidates : list of arrays
        Further scaled designs to score (screened points, references).
    ipopt : dict, optional
        Ipopt options.

    Returns
    -------
    x : array
        The scaled design.
    missed : int
        Members without the required count at ``x`` (0: stabilizing).
    """
    lo, hi = bounds
    own = gs.sobol_points(lo, hi, SOBOL_POINTS, 0)
    cands = [np.asarray(x0, dtype=float)] + [np.asarray(c, dtype=float) for c in [*candidates, *own]]
    cands = np.array(cands)
    span = np.where(hi > lo, hi - lo, 1.0)
    cands = cands[np.argsort(np.max(np.abs((cands - cands[0]) / span), axis=1), kind="stable")]
    ok = []
    for c in cands:  # nearest the start first; a candidate that stabilizes every member ends the scoring
        ok.append(model.counts_ok(family, c))
        if ok[-1].all():
            break
    cands, ok = cands[:len(ok)], np.array(ok)
    best = int(np.argmax(ok.sum(axis=1)))
    x, ok_x = cands[best], ok[best]
    for _ in range(PASSES):
        if ok_x.all():
            break
        near = _nearest(cands, ok, x, lo, hi)
        near[ok_x] = best
        helpable = np.flatnonzero((near >= 0) & ~ok_x)
        if not len(helpable):
            break
        refs = cands[np.maximum(near, 0)]
        kept = np.flatnonzero(ok_x)
        if len(kept):
            own = model.pattern(family.take(kept), refs[kept], _grid(model, family, x))
            vals = np.asarray(own.fn.map(len(kept))(x, own.data.T)).T.min(axis=1)
            kept = kept[np.argsort(vals, kind="stable")[:KEEP]]
        subset = np.union1d(helpable, kept)
        x_new = _maximize_smallest_row(model, family.take(subset), refs[subset], x, bounds, ipopt)
        ok_new = model.counts_ok(family, x_new)
        if ok_new.sum() <= ok_x.sum():
            break
        cands = np.vstack([cands, x_new])
        ok = np.vstack([ok, ok_new])
        best, x, ok_x = len(cands) - 1, x_new, ok_new
    return x, int((~ok_x).sum())


def _grid(model, family, x):
    return model.row_grid(family, x)


def _maximize_smallest_row(model, family, refs: np.ndarray, x0: np.ndarray, bounds: tuple,
                           ipopt: dict | None) -> np.ndarray:
    """Maximize ``t`` subject to every Nyquist row of every member ``≥ t`` (``t ≤ T_CAP``)."""
    omega = _grid(model, family, x0)
    pat = model.pattern(family, refs, omega)
    n, m = len(x0), len(family)
    z = ca.MX.sym("z", n + 1)
    rows = ca.reshape(pat.fn.map(m)(z[:n], ca.DM(pat.data.T)), -1, 1) - z[n]
    start = np.asarray(pat.fn.map(m)(x0, pat.data.T)).min()
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
            "ipopt.max_iter": 200, "ipopt.hessian_approximation": "limited-memory"}
    opts.update({f"ipopt.{a}" if not a.startswith("ipopt.") else a: v for a, v in (ipopt or {}).items()})
    solver = ca.nlpsol("nyquist_start", "ipopt", {"x": z, "f": -z[n], "g": rows}, opts)
    lo, hi = bounds
    sol = solver(x0=np.concatenate([x0, [min(start, T_CAP) - 1e-3]]), lbx=np.concatenate([lo, [-np.inf]]),
                 ubx=np.concatenate([hi, [T_CAP]]), lbg=0.0, ubg=np.inf)
    xs = np.asarray(sol["x"]).ravel()[:n]
    return np.clip(xs if np.all(np.isfinite(xs)) else x0, lo, hi)
