"""Values of the sampled loop's synthetic names (:mod:`qftopt.spec.sampled`) for the evaluators.

The rewritten expressions of a sampled spec hold three kinds of synthetic names:

- :data:`~qftopt.spec.sampled.W`, the w-plane variable: ``j·(2/T)·tan(ωT/2)`` at the frequency
  ``ω`` (:func:`~qftopt.evaluate.hold.warp`), and the variable itself in a w-plane form;
- the held paths: per member, the exact zero-order-hold equivalent of the plant path in the
  w-plane (:func:`~qftopt.evaluate.hold.zoh_forms`, the computation delay included), kept per
  member in the spec's sampled loop (so a member's forms are computed once);
- the continuous paths: the expression at ``s = jω``; they have no w-plane form.

:func:`response` serves :func:`qftopt.evaluate.response.frequency_response` (``s = jω``) and
:func:`form` serves :func:`qftopt.evaluate.response.transfer_functions` in the w-plane.
"""

from __future__ import annotations

import threading
from typing import Mapping

import numpy as np

from qftopt.errors import SpecError
from qftopt.evaluate.hold import warp, zoh_forms
from qftopt.expressions import expr as ex
from qftopt.expressions.zpk import NotRational, Zpk, s_variable
from qftopt.spec.sampled import HELD, W

_LOCK = threading.RLock()

CACHE_MEMBERS = 200_000
"""Members whose held-path forms a spec's sampled loop keeps (then it starts over)."""

RECENT = 64
"""Member sets (the chunks of the last evaluations) whose assembled forms are kept as they are."""


def is_leaf(spec, name: str) -> bool:
    """Whether ``name`` is a synthetic name of the spec's sampled loop."""
    return spec.sampled is not None and name in spec.sampled.leaves


def response(spec, name: str, values: Mapping, s: np.ndarray) -> np.ndarray:
    """The value of a synthetic name at ``s = jω`` for the members of ``values``.

    Parameters
    ----------
    values : mapping
        Parameter name → member values (rows), as :func:`~qftopt.evaluate.response.frequency_response` holds them.
    s : array
        ``jω``, shape ``(1, m)`` or one row per member.
    """
    loop = spec.sampled
    T = loop.sampling_time
    omega = np.imag(np.asarray(s))
    if name == W:
        return 1j * warp(omega, T)
    if name in loop.held and name not in loop.measured:
        forms = held_forms(spec, name, values)
        nu = 1j * warp(omega, T)
        if nu.ndim == 2 and nu.shape[0] > 1:
            return _per_member(forms, nu)
        return forms(np.ravel(nu))
    from qftopt.evaluate.response import _leaf_factory, _measured_response

    leaf = _leaf_factory(spec, values, {}, s, ex.NUMPY, {},
                         measured=lambda block: _measured_response(spec, block, values, s))
    node = loop.continuous[name] if name in loop.continuous else loop.held[name]
    with np.errstate(all="ignore"):
        value = ex.evaluate(node, ex.NUMPY, leaf)
    if name in loop.held:   # measured: the data, the hold applied to continuous data, the computation delay
        if not loop.measured[name]:
            value = value * hold_response(omega, T)
        value = value * np.exp(-1j * omega * T * loop.computation_delay)
    return value


def hold_response(omega, T: float) -> np.ndarray:
    """The zero-order hold's frequency response per sample, ``(1 − e^{−jωT})/(jωT)``
    (``e^{−jωT/2}·sinc(ωT/2)``): continuous data through the hold, the aliases above π/T left out."""
    x = np.asarray(omega, dtype=float) * T
    return np.exp(-0.5j * x) * np.sinc(x / (2 * np.pi))


def form(spec, name: str, family, measured_as_one: bool = False) -> Zpk:
    """The w-plane form of a synthetic name for the members of ``family``.

    With ``measured_as_one``, a held path through measured data is its rational part: ``z^{−d}``
    of the computation delay over ``w^k``, ``k`` the declared poles at the origin (``z = 1``).

    Raises
    ------
    NotRational
        For a continuous path (a function of ``jω``, not of ``w``), or measured data.
    """
    loop = spec.sampled
    n = len(family)
    if name == W:
        return s_variable(n)
    if name in loop.held and name not in loop.measured:
        return held_forms(spec, name, family.values)
    if name in loop.held and measured_as_one:
        from qftopt.evaluate.hold import delay_factor
        from qftopt.expressions.zpk import ZpkOps

        k = sum(spec.measured[b].origin_poles for b in ex.reachable_names(loop.held[name], spec.blocks) & set(spec.measured))
        ops = ZpkOps(n)
        return ops.mul(ops.power(s_variable(n), -k), delay_factor(n, np.full(n, loop.computation_delay), loop.sampling_time))
    what = "continuous path" if name in loop.continuous else "measured path"
    raise NotRational(f"the {what} {name} has no w-plane form")


def held_forms(spec, name: str, values: Mapping) -> Zpk:
    """The w-plane forms of held path ``name`` for the members of ``values`` (computed once per member;
    the check's loop margins ask from a second thread)."""
    with _LOCK:
        return _held_forms(spec, name, values)


def _held_forms(spec, name: str, values: Mapping) -> Zpk:
    store = spec.sampled.cache.get("members")
    if store is None:
        store = spec.sampled.cache["members"] = _Store([n for n in spec.sampled.held if n not in spec.sampled.measured])
    cols = [np.asarray(values[k], dtype=float).reshape(-1) for k in sorted(values, key=str)]
    table = np.ascontiguousarray(np.stack(cols, axis=1) if cols else np.zeros((1, 0)))
    whole = table.tobytes() + bytes(str(table.shape), "ascii")
    hit = store.recent.get(whole)
    if hit is None:
        hit = (_lookup(spec, values, store, table), {})
        if len(store.recent) >= RECENT:
            store.recent.pop(next(iter(store.recent)))
        store.recent[whole] = hit
    rows, taken = hit
    if name not in taken:   # kept: its root layouts serve the next evaluations of these members
        taken[name] = store.take(name, rows)
    return taken[name]


def _lookup(spec, values: Mapping, store: "_Store", table: np.ndarray) -> np.ndarray:
    """The store's positions of the members of ``table`` (rows of their values), the new ones
    computed (every held path at once: their blocks are evaluated once)."""
    keys = table.view(np.dtype((np.void, table.dtype.itemsize * table.shape[1]))).ravel() if table.shape[1] \
        else np.zeros(len(table), dtype="V1")
    index = store.index
    rows = np.fromiter((index.get(key.tobytes(), -1) for key in keys), dtype=np.int64, count=len(keys))
    missing = np.flatnonzero(rows < 0)
    if len(missing):
        _, first = np.unique(keys[missing], return_index=True)
        firsts = missing[np.sort(first)]
        if store.count + len(firsts) > CACHE_MEMBERS:
            store.clear()
        computed = _compute(spec, store.paths, {k: np.asarray(values[k], dtype=float).reshape(-1)[firsts] for k in values})
        start = store.add(computed)
        for j, i in enumerate(firsts):
            index[keys[i].tobytes()] = start + j
        rows = np.fromiter((index[key.tobytes()] for key in keys), dtype=np.int64, count=len(keys))
    return rows


class _Store:
    """The held paths' forms of the members seen so far, stacked per path (``nan``-padded roots).

    Parameters
    ----------
    paths : list of str
        The held paths (those through measured data have no form).
    """

    def __init__(self, paths: list):
        self.paths = list(paths)
        self.clear()

    def clear(self) -> None:
        """Forget every member."""
        self.recent: dict = {}
        self.index: dict = {}
        self.parts: dict = {name: [] for name in self.paths}
        self.count = 0
        self._joined: dict = {}

    def add(self, forms: dict) -> int:
        """Keep ``forms`` (path → Zpk of the same members); the position of their first member."""
        start = self.count
        for name, f in forms.items():
            self.parts[name].append(f)
        self.count += len(next(iter(forms.values())))
        self._joined = {}
        return start

    def take(self, name: str, rows: np.ndarray) -> Zpk:
        """Path ``name``'s forms at positions ``rows``."""
        if name not in self._joined:
            from qftopt.expressions.zpk import concat

            parts = self.parts[name]
            self._joined[name] = concat(parts) if len(parts) > 1 else parts[0]
            self.parts[name] = [self._joined[name]]
        return self._joined[name].take(rows)


def _compute(spec, names: list, values: dict) -> dict:
    """The forms of held paths ``names`` for members given by their values (no cache)."""
    from qftopt.evaluate.response import transfer_functions
    from qftopt.spec.members import Family

    n = len(next(iter(values.values()))) if values else 1
    family = Family(values, np.full(n, "", dtype=object), np.full(n, "", dtype=object))
    loop = spec.sampled
    nodes = {name: loop.held[name] for name in names}
    try:
        tfs = transfer_functions(spec, family, {}, nodes)
    except NotRational:
        raise SpecError(f"a plant path ({', '.join(_text(v) for v in nodes.values())}) has no zero/pole/gain form "
                        "(a sum of differently delayed terms): no hold equivalent", "sampling_time",
                        file=spec.file) from None
    out = {}
    for name, tf in tfs.items():
        try:
            out[name] = zoh_forms(tf, loop.sampling_time, loop.computation_delay)
        except ValueError as exc:
            raise SpecError(f"the plant path {_text(nodes[name])}: {exc}", "sampling_time", file=spec.file) from None
    return out


def _text(node) -> str:

    return ex.to_text(node)


def _per_member(forms: Zpk, s: np.ndarray) -> np.ndarray:
    """Each member's form at its own points (rows of ``s``): the members that have the same roots
    at once, each factor in the order that evaluating the member alone takes."""
    from qftopt.expressions.zpk import _fold_complex

    s = np.asarray(s, dtype=complex)
    out = np.empty(s.shape, dtype=complex)
    for rows, zeros, poles in forms.groups():
        at = s[rows]
        acc = np.empty(at.shape, dtype=complex)
        acc[:] = forms.k[rows, None]
        if forms.delay[rows].any():
            acc *= np.exp(-forms.delay[rows, None] * at)
        with np.errstate(all="ignore"):
            out[rows] = _fold_complex(acc, zeros, poles, at)
    return out


def held_names(spec) -> list:
    """The held paths of a sampled spec, in order (``[]`` for a continuous spec)."""
    return [] if spec.sampled is None else sorted(spec.sampled.held, key=lambda n: int(n[len(HELD):]))


def held_coefficients(spec, values: Mapping) -> tuple:
    """The held paths over one shared denominator, as polynomial coefficients per member.

    Every held path starts at the one hold, so their w-plane forms share the plant's poles: the
    shared denominator ``D(w)`` holds every pole of every path (each as often as the path that
    has it most often), and path ``k`` is ``N_k(w)/D(w)``.

    Returns
    -------
    den : array, shape (n, d + 1)
        Ascending coefficients of ``D`` (monic; zero-padded above each member's degree).
    nums : dict
        Held path name → ascending coefficients of ``N_k``, shape ``(n, d + 1)``.
    """
    from qftopt.expressions.zpk import MATCH_RTOL

    names = held_names(spec)
    forms = {name: held_forms(spec, name, values) for name in names}
    n = len(next(iter(forms.values()))) if forms else 0
    dens, nums = [], {name: [] for name in names}
    for i in range(n):
        shared: list = []
        own: dict = {}
        for name in names:
            _, _, poles = forms[name].member(i)
            used = [False] * len(shared)
            mine = []
            for p in poles:
                hit = next((j for j, q in enumerate(shared) if not used[j] and
                            abs(q - p) <= MATCH_RTOL * max(abs(p), abs(q), 1e-300) or (not used[j] and q == p)), None)
                if hit is None:
                    shared.append(p)
                    used.append(True)
                    hit = len(shared) - 1
                else:
                    used[hit] = True
                mine.append(hit)
            own[name] = mine
        dens.append(np.poly(np.array(shared, dtype=complex)).real[::-1] if shared else np.ones(1))
        for name in names:
            k, zeros, _ = forms[name].member(i)
            rest = [shared[j] for j in range(len(shared)) if j not in set(own[name])]
            roots = np.concatenate([zeros, np.array(rest, dtype=complex)])
            nums[name].append(k * np.poly(roots).real[::-1] if len(roots) else np.array([k]))
    width = max([len(d) for d in dens] + [len(c) for v in nums.values() for c in v] + [1])

    def table(rows):
        out = np.zeros((n, width))
        for i, c in enumerate(rows):
            out[i, :len(c)] = c
        return out

    return table(dens), {name: table(rows) for name, rows in nums.items()}
