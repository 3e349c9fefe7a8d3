"""Frequency responses and exact transfer functions of spec expressions (numpy, no CasADi).

:func:`frequency_response` evaluates expressions on a family of members and a frequency grid
as complex arrays of shape ``(members, frequencies)``, in chunks of members so memory stays
bounded. :func:`transfer_function` gives one member's exact zero/pole/gain form.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.errors import SpecError
from qftopt.kinds import kind_of
from qftopt.spec.members import Family
from qftopt.spec.format import MEASURED_KEY, Spec
from qftopt.expressions.zpk import NegativeDelay, NotRational, ZpkOps, s_variable

MAX_CHUNK_ELEMENTS = 16_384
"""Members × frequencies per chunk of :func:`frequency_response` (at least 8 members): the
complex temporaries (256 kB) stay in the CPU cache (docs/benchmarks.md, "Figures behind the
constants")."""


def _leaf_factory(spec: Spec, values: Mapping, design: Mapping, s_value, ops, cache: dict,
                  subtrees: dict | None = None, keep: set | None = None, measured=None, sampled=None):
    """``leaf(name)`` for :func:`qftopt.expressions.expr.evaluate`: member values, tunables, blocks (memoized
    in ``cache``); with ``subtrees``, equal sub-expressions of different blocks (``1 + LO + LI``
    in both ``T`` and ``TD``) are evaluated once too (only those in ``keep``). A measured
    block is ``measured(name)``, a synthetic name of a sampled loop ``sampled(name)``
    (:mod:`qftopt.evaluate.discrete`)."""

    def leaf(name: str):
        if name == ex.S:
            return s_value
        if name in spec.measured:
            if name not in cache:
                cache[name] = measured(name)
            return cache[name]
        if name in values:
            return values[name]
        if name in design:
            return design[name]
        if name in cache:
            return cache[name]
        if sampled is not None and name not in spec.blocks:
            cache[name] = sampled(name)
            return cache[name]
        out = ex.evaluate(spec.blocks[name], ops, leaf, subtrees, keep)
        cache[name] = out
        return out

    return leaf


def frequency_response(
    spec: Spec,
    family: Family,
    design: Mapping[str, float],
    nodes: Mapping[str, ex.Node],
    omega: np.ndarray,
    overrides: Mapping | None = None,
    constants: dict | None = None,
) -> dict:
    """Evaluate expressions at ``s = jω`` for every member.

    Parameters
    ----------
    spec : Spec
    family : Family
    design : mapping
        Tunable values (complete).
    nodes : mapping
        Key → expression tree.
    omega : array
        Frequencies in rad/s: shape ``(m,)`` for all members, or ``(len(family), m)`` for
        each member its own (then non-finite values are not repaired from the exact form).
    overrides : mapping, optional
        Block name → value used instead of the block, broadcastable to
        ``(len(family), len(omega))`` (the QFT bounds put a trial controller in place of ``Gc``).
    constants : dict, optional
        Kept by the caller between calls on the same family, frequencies and expressions at
        other designs: the values of the largest sub-trees that refer to no name of ``design``
        (or of ``overrides``), per chunk of members, computed on the first call and taken from
        here on later ones (the same arrays in the same operations, so the same results).
        Emptied when the family, the frequencies, the expressions or the design's names differ.

    Returns
    -------
    dict
        Key → complex array of shape ``(len(family), len(omega))``.
    """
    omega = np.asarray(omega, dtype=float)
    per_member = omega.ndim == 2
    n, m = len(family), omega.shape[-1]
    overrides = {k: np.asarray(v) for k, v in (overrides or {}).items()}
    out = {k: np.empty((n, m), dtype=complex) for k in nodes}
    chunk = max(8, MAX_CHUNK_ELEMENTS // max(m, 1))
    s_all = 1j * (omega if per_member else omega[None, :])
    keep = ex.shared_subtrees(nodes.values(), spec.blocks)
    free: set = set()
    if constants is not None:
        key = (id(family), n, omega.shape, omega.tobytes(), frozenset(design) | frozenset(overrides),
               tuple((k, id(v)) for k, v in nodes.items()), id(spec.blocks))
        if constants.get("key") != key:
            constants.clear()
            constants["key"] = key
            constants["free"] = _design_free(nodes.values(), spec.blocks, set(design) | set(overrides))
            constants["chunks"] = {}
        free = constants["free"]
        keep = keep | free
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        s = s_all[start:stop] if per_member else s_all
        values = {k: v[start:stop, None] for k, v in family.values.items()}
        cache: dict = {k: (v[start:stop] if v.ndim == 2 and v.shape[0] == n > 1 else v) for k, v in overrides.items()}
        known = constants["chunks"].get(start) if constants is not None else None
        subtrees: dict = dict(known) if known else {}
        leaf = _leaf_factory(spec, values, design, s, ex.NUMPY, cache, subtrees, keep,
                             lambda name, values=values, s=s: _measured_response(spec, name, values, s),
                             _sampled_response(spec, values, s))
        with np.errstate(all="ignore"):
            for key, node in nodes.items():
                val = ex.evaluate(node, ex.NUMPY, leaf, subtrees, keep)
                out[key][start:stop] = np.broadcast_to(val, (stop - start, m))
        if constants is not None and known is None:
            constants["chunks"][start] = {i: subtrees[i] for i in free if i in subtrees}
        # ``leaf`` refers to itself (a reference cycle): without this the chunk's block values
        # would live until the next garbage collection, and memory would grow with the family.
        cache.clear()
        subtrees.clear()
    if not overrides and not per_member:  # the exact forms know nothing of the overrides
        for key, node in nodes.items():
            _repair_non_finite(spec, family, design, key, node, omega, out[key])
    return out


def responses_at_designs(spec: Spec, family: Family, designs: list, node: ex.Node, omega: np.ndarray) -> np.ndarray:
    """One expression at several designs: for each design ``d``, what
    ``frequency_response(spec, family, d, {"f": node}, omega)["f"]`` gives, stacked.

    The designs' values enter as arrays along a first axis, so the tree is walked once per
    chunk of members for all of them (screening hundreds of designs on a few members is
    otherwise the walk's overhead); every sample is the same operations on the same numbers.

    Returns
    -------
    array, shape ``(len(designs), len(family), len(omega))``
    """
    omega = np.asarray(omega, dtype=float)
    n, m, count = len(family), len(omega), len(designs)
    out = np.empty((count, n, m), dtype=complex)
    if not count:
        return out
    stacked = {k: np.array([d[k] for d in designs], dtype=float)[:, None, None] for k in designs[0]}
    chunk = max(8, MAX_CHUNK_ELEMENTS // max(m * count, 1))
    s = 1j * omega[None, :]
    keep = ex.shared_subtrees([node], spec.blocks)
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        values = {k: v[start:stop, None] for k, v in family.values.items()}
        cache: dict = {}
        subtrees: dict = {}
        leaf = _leaf_factory(spec, values, stacked, s, ex.NUMPY, cache, subtrees, keep,
                             lambda name, values=values: _measured_response(spec, name, values, s),
                             _sampled_response(spec, values, s))
        with np.errstate(all="ignore"):
            val = ex.evaluate(node, ex.NUMPY, leaf, subtrees, keep)
        out[:, start:stop] = np.broadcast_to(val, (count, stop - start, m))
        cache.clear()
        subtrees.clear()
    for i, d in enumerate(designs):
        _repair_non_finite(spec, family, d, "f", node, omega, out[i])
    return out


def _design_free(roots, blocks: Mapping, bound: set) -> set[int]:
    """Identities of the largest sub-trees of ``roots`` (blocks followed by name) that refer to
    no name of ``bound``; numbers left out (nothing to keep)."""
    memo: dict = {}

    def children(node) -> list:
        if isinstance(node, ex.Name):
            return [blocks[node.id]] if node.id in blocks else []
        if isinstance(node, ex.Bin):
            return [node.left, node.right]
        if isinstance(node, ex.Neg):
            return [node.operand]
        if isinstance(node, ex.Pow):
            return [node.base]
        if isinstance(node, ex.Exp):
            return [node.argument]
        return []

    def is_free(node) -> bool:
        if id(node) not in memo:
            if isinstance(node, ex.Name) and node.id in bound:
                memo[id(node)] = False
            else:
                memo[id(node)] = all([is_free(c) for c in children(node)])
        return memo[id(node)]

    out: set = set()
    stack, seen = list(roots), set()
    while stack:
        node = stack.pop()
        if id(node) in seen or isinstance(node, ex.Num):
            continue
        seen.add(id(node))
        if is_free(node):
            out.add(id(node))
        else:
            stack += children(node)
    return out


def _sampled_response(spec: Spec, values: Mapping, s: np.ndarray):
    """``sampled(name)`` of :func:`_leaf_factory` at ``s = jω`` (``None`` for a continuous spec)."""
    if spec.sampled is None:
        return None
    from qftopt.evaluate import discrete

    return lambda name: discrete.response(spec, name, values, s)


def _measured_response(spec: Spec, name: str, values: Mapping, s: np.ndarray) -> np.ndarray:
    """A measured block's data for the members of ``values`` at the frequencies of ``s = jω``.

    Every frequency must be measured on every member
    (:meth:`~qftopt.spec.format.MeasuredBlock.response`): the grids of a spec over measured
    blocks are subsets of those.
    """
    index = np.asarray(values[MEASURED_KEY], dtype=float).reshape(-1).astype(int)
    return spec.measured[name].response(index, np.imag(s))


def _repair_non_finite(spec: Spec, family: Family, design: Mapping, key: str, node: ex.Node,
                       omega: np.ndarray, values: np.ndarray) -> None:
    """Re-evaluate non-finite samples from the exact zero/pole/gain form, in place.

    Evaluating block by block, ``L/(1 + L)`` is ``inf/inf = nan`` exactly at a jω-axis pole of
    the plant (the ACC benchmark's undamped pair, a double integrator at ω = 0), although the
    closed loop is finite there: its exact form has the common factor cancelled. Samples that
    stay non-finite in the exact form (a genuine pole on the axis) are left as they are.
    """
    bad = ~np.isfinite(values)
    if not bad.any():
        return
    rows = np.flatnonzero(bad.any(axis=1))
    try:
        tf = transfer_functions(spec, family.take(rows), design, {key: node})[key]
    except (SpecError, KeyError, ValueError, np.linalg.LinAlgError):
        return
    cols = np.flatnonzero(bad[rows].any(axis=0))
    with np.errstate(all="ignore"):
        exact = tf(1j * omega[cols])
        # a pole of the exact form at (or within rounding of) jω is genuine: stays infinite
        if tf.poles.shape[1]:
            dist = np.abs(1j * omega[cols][None, :, None] - tf.poles[:, None, :])
            near = np.nanmin(np.where(np.isnan(dist), np.inf, dist), axis=2) <= 1e-9 * np.maximum(omega[cols], 1.0)
            exact = np.where(near, complex(np.inf, np.nan), exact)
    sub = values[np.ix_(rows, cols)]
    fix = bad[np.ix_(rows, cols)]
    sub[fix] = exact[fix]
    values[np.ix_(rows, cols)] = sub


def bound_response(spec: Spec, node: ex.Node, omega: np.ndarray) -> np.ndarray:
    """Evaluate a bound (an expression of ``s`` only) at ``s = jω``; shape ``(len(omega),)``."""
    s = 1j * np.asarray(omega, dtype=float)
    leaf = _leaf_factory(spec, {}, {}, s, ex.NUMPY, {})
    with np.errstate(all="ignore"):
        val = ex.evaluate(node, ex.NUMPY, leaf)
    return np.broadcast_to(np.asarray(val, dtype=complex), s.shape).copy()


def allowed_db(spec: Spec, item, omega: np.ndarray) -> np.ndarray:
    """The allowed level (dB) of a spec item at ``omega``: ``20log10|B|`` of a bound, the
    allowed spread of a spread (:meth:`qftopt.kinds.base.Kind.allowed`)."""
    kind = kind_of(item)
    return kind.allowed([db(bound_response(spec, node, omega)) for node in kind.bound_nodes(item)])


STEP_PADE_ORDER = 8
"""Order of the Padé model of each delay in step responses and in the python-control systems
of :func:`qftopt.evaluate.interop.closed_loops`; every frequency-domain view and the checker
use the exact delay."""


def transfer_functions(spec: Spec, family: Family, design: Mapping[str, float],
                       nodes: Mapping[str, ex.Node], rational_only: bool = True,
                       pade_order: int | None = None, measured_as_one: bool = False, plane: str = "s") -> dict:
    """Exact zero/pole/gain forms of expressions for every member (batched).

    Parameters
    ----------
    rational_only : bool
        With ``False``, an expression without a zero/pole/gain form (a delayed loop closed,
        ``L/(1 + L)`` with ``L = P·exp(-tau*s)``) maps to ``None`` instead of raising.
    pade_order : int, optional
        Replace every delay by its Padé model of this order.
    measured_as_one : bool
        Take every measured block as 1, times ``1/s**origin_poles`` of its declared poles at the
        origin (the rational part of a loop, whose poles the Nyquist count needs); otherwise an
        expression with a measured block has no form.
    plane : {"s", "w"}
        ``w``: the forms of a sampled spec's rewritten expressions in the w-plane
        (:mod:`qftopt.evaluate.discrete`); in ``s`` they have none (:class:`NotRational`).

    Returns
    -------
    dict
        Key → :class:`~qftopt.expressions.zpk.Zpk` holding ``len(family)`` members (a delay
        that stays a factor is its ``delay``).

    Raises
    ------
    SpecError
        If an expression divides by the zero function for some member, or a delay is negative.
    NotRational
        If ``rational_only`` and an expression has no zero/pole/gain form.
    """
    n = len(family)
    ops = ZpkOps(n, pade_order)
    cache: dict = {}
    subtrees: dict = {}
    keep = ex.shared_subtrees(nodes.values(), spec.blocks)

    def measured(name):
        if measured_as_one:  # its declared poles at the origin stay: 1/s**origin_poles
            return ops.power(s_variable(n), -spec.measured[name].origin_poles)
        raise NotRational(f"the measured block {name} has no zero/pole/gain form")

    def sampled(name):
        from qftopt.evaluate import discrete

        if plane == "w":
            return discrete.form(spec, name, family, measured_as_one)
        raise NotRational(f"{name} belongs to the sampled loop: it has a w-plane form only")

    leaf = _leaf_factory(spec, family.values, design, s_variable(n), ops, cache, subtrees, keep, measured,
                         sampled if spec.sampled is not None else None)
    out = {}
    for key, node in nodes.items():
        try:
            out[key] = ops.lift(ex.evaluate(node, ops, leaf, subtrees, keep))
        except NegativeDelay as exc:
            raise SpecError(f"{key}: {exc}", "blocks") from None
        except NotRational:
            if rational_only:
                raise
            out[key] = None
        except ZeroDivisionError:
            raise SpecError(f"{key}: division by the zero function for some member; check the blocks",
                            "blocks") from None
        except np.linalg.LinAlgError:
            raise SpecError(f"{key}: polynomial coefficients overflow for some member (parameter values "
                            "too extreme for float64?)", "parameters") from None
    return out


def db(x: np.ndarray) -> np.ndarray:
    """``20·log10|x|`` with ``-inf`` for zero."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(x))
