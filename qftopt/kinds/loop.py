"""QFT spec kinds: a spec written on the ``loop:`` description, expanded at load time.

A :class:`LoopKind` (``robust_stability``, ``sensitivity``, ``tracking``, ...) is a template on
the loop and the generic kind(s) it expands to. :func:`expand_spec_item` turns an entry of a
QFT kind into generic ``upper`` / ``lower`` / ``spread`` entries on expressions of the loop,
so everything downstream (the optimizer, the checker, the certifier) sees only generic kinds;
each expanded entry carries its :class:`Origin`, the entry as written.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from qftopt.errors import SpecError, typename as _typename
from qftopt.kinds.base import COMMON_KEYS, Kind
from qftopt.kinds.bound import LOWER, UPPER
from qftopt.kinds.spread import SPREAD

LOOP_KEYS = ("L", "P", "C", "F")


@dataclass(frozen=True)
class Origin:
    """Where a generic spec item comes from: the entry as the user wrote it.

    Attributes
    ----------
    path : str
        The entry's key path, ``specs[2]``.
    kind : str
        Its kind as written (``tracking``, or the generic kind itself).
    name : str
        Its name as written.
    part : str
        Which of the entry's generic items this is (``upper`` or ``lower`` of a ``tracking``
        entry); empty when the entry is one item.
    keys : tuple of (str, str)
        Generic key → the key as written, where they differ (a tracking entry's ``upper`` is
        its upper item's ``bound``).
    """

    path: str
    kind: str
    name: str
    part: str = ""
    keys: tuple = ()

    def key_path(self, key: str) -> str:
        """The key path, as written, of a generic item's ``key`` (``specs[2].upper``)."""
        return f"{self.path}.{dict(self.keys).get(key, key)}"


@dataclass(frozen=True)
class LoopKind:
    """A QFT kind: a closed-loop function of the loop description, bounded by generic kinds.

    Attributes
    ----------
    name : str
        The ``kind:`` value in a spec.
    needs : str
        The loop entries the template uses (``"LP"``: ``L`` and ``P``).
    template : str
        The closed-loop expression, with ``{L}``, ``{P}``, ``{C}``, ``{F}`` for the loop's entries.
    meaning : str
        One line for the docs.
    parts : tuple of (str, Kind, tuple)
        The generic items it expands to: ``(part, kind, keys)`` with ``keys`` the pairs
        (generic bound key, key as written). One part named ``""`` keeps the entry's name; more
        parts are named ``<name>_<part>``.
    extra_keys : tuple of str
        Keys it takes beyond its generic kinds' (``prefilter``: the ``F`` of this entry).
    view : str
        The expression of the QFT views that the first spec of this kind provides
        (``disturbance``), or empty.
    """

    name: str
    needs: str
    template: str
    meaning: str
    parts: tuple
    extra_keys: tuple = ()
    view: str = ""

    @property
    def bound_keys(self) -> tuple:
        """Its bound keys as written, over its parts."""
        return tuple(dict.fromkeys(own for _, _, keys in self.parts for _, own in keys))

    @property
    def db_keys(self) -> dict:
        """``<key>_db`` → bound key as written, for a one-part kind whose generic kind takes dB."""
        if len(self.parts) != 1:
            return {}
        _, kind, keys = self.parts[0]
        return {f"{own}_db": own for generic, own in keys if f"{generic}_db" in kind.db_keys}

    @property
    def keys(self) -> tuple:
        """Every key an entry of this kind may have (its expression comes from the loop)."""
        frame = tuple(dict.fromkeys(k for _, kind, _ in self.parts for k in kind.frame_keys if k != "expr"))
        options = tuple(dict.fromkeys(k for _, kind, _ in self.parts for k in kind.option_keys))
        return COMMON_KEYS + frame + self.bound_keys + tuple(self.db_keys) + options + self.extra_keys

    @property
    def required_keys(self) -> tuple:
        """The keys an entry must give besides ``name`` and ``kind``."""
        frame = tuple(dict.fromkeys(k for _, kind, _ in self.parts for k in kind.required_keys
                                    if k not in kind.bound_keys and k != "expr"))
        return frame + self.bound_keys

    def expand(self, item: Mapping, loop: dict, path: str) -> list:
        """The generic entries an entry of this kind stands for, each with its :class:`Origin`.

        Parameters
        ----------
        item : Mapping
            The entry as written (its keys already checked against :attr:`keys`).
        loop : dict
            The loop description, name → expression text.
        path : str
            The entry's key path.

        Returns
        -------
        list of (dict, Origin)

        Raises
        ------
        SpecError
            For an ``expr`` key, a missing loop description, or a loop entry it needs.
        """
        if "expr" in item:
            raise SpecError(f"a {self.name!r} spec takes its expression from the loop description; remove 'expr' "
                            "or use kind upper/lower/spread", f"{path}.expr")
        if not loop:
            raise SpecError(f"a {self.name!r} spec needs a top-level 'loop:' description, e.g. loop: {{L: L, P: P, "
                            "C: Gc}", f"{path}.kind")
        terms = dict(loop)
        if "prefilter" in item:
            terms["F"] = str(item["prefilter"])
        for key in self.needs:
            if key not in terms:
                what = {"P": "the plant P", "C": "the controller C", "F": "the prefilter F (loop.F or prefilter:)"}[key]
                raise SpecError(f"a {self.name!r} spec needs {what} in the loop description", f"{path}.kind")
        expr = self.template.format(**terms)
        own = set(self.bound_keys) | set(self.db_keys) | set(self.extra_keys) | {"kind", "name"}
        shared = {k: v for k, v in item.items() if k not in own}
        name = item.get("name")
        out = []
        for part, kind, keys in self.parts:
            generic = {**shared, "name": f"{name}_{part}" if part else name, "kind": kind.name, "expr": expr}
            for g, written in keys:
                if written in item:
                    generic[g] = item[written]
                if f"{written}_db" in self.db_keys and f"{written}_db" in item:
                    generic[f"{g}_db"] = item[f"{written}_db"]
            renamed = tuple((g, w) for g, w in keys if g != w)
            out.append((generic, Origin(path, self.name, str(name), part, renamed)))
        return out


def _bounded(kind: Kind, part: str = "") -> tuple:
    """One part bounded by a generic kind under the kind's own bound keys."""
    return part, kind, tuple((k, k) for k in kind.bound_keys)


QFT_KINDS = {k.name: k for k in (
    LoopKind("robust_stability", "L", "({L})/(1 + ({L}))", "|L/(1+L)| ≤ |B|", (_bounded(UPPER),)),
    LoopKind("sensor_noise", "L", "({L})/(1 + ({L}))", "|L/(1+L)| ≤ |B| (sensor noise to output)",
             (_bounded(UPPER),)),
    LoopKind("sensitivity", "L", "1/(1 + ({L}))", "|1/(1+L)| ≤ |B| (output disturbance)", (_bounded(UPPER),)),
    LoopKind("output_disturbance", "L", "1/(1 + ({L}))", "|1/(1+L)| ≤ |B|", (_bounded(UPPER),)),
    LoopKind("input_disturbance", "LP", "({P})/(1 + ({L}))", "|P/(1+L)| ≤ |B|", (_bounded(UPPER),),
             view="disturbance"),
    LoopKind("control_effort", "LC", "({C})/(1 + ({L}))", "|C/(1+L)| ≤ |B|", (_bounded(UPPER),)),
    LoopKind("tracking", "LF", "({F})*({L})/(1 + ({L}))", "|T_L| ≤ |F L/(1+L)| ≤ |T_U|",
             (("upper", UPPER, (("bound", "upper"),)), ("lower", LOWER, (("bound", "lower"),))),
             extra_keys=("prefilter",)),
    LoopKind("tracking_spread", "L", "({L})/(1 + ({L}))", "spread of |L/(1+L)| ≤ |T_U/T_L|", (_bounded(SPREAD),)),
)}
"""QFT kind name → :class:`LoopKind`."""


def origin_of(item: Any, path: str) -> Origin:
    """The :class:`Origin` of an entry written with a generic kind (it is its own origin)."""
    kind = item.get("kind") if isinstance(item, Mapping) else None
    name = item.get("name") if isinstance(item, Mapping) else None
    return Origin(path, str(kind), str(name))


def expand_spec_item(item: Any, loop: dict, path: str) -> list:
    """One spec entry → the generic entries it stands for, each with its :class:`Origin`.

    A QFT kind expands (:meth:`LoopKind.expand`; ``tracking`` becomes ``<name>_upper`` and
    ``<name>_lower``, its prefilter the entry's ``prefilter`` key or the loop's ``F``); an
    entry of a generic kind passes as it is.
    """
    if isinstance(item, Mapping) and isinstance(item.get("kind"), str) and item["kind"] in QFT_KINDS:
        return QFT_KINDS[item["kind"]].expand(item, loop, path)
    return [(item, origin_of(item, path))]


def views_from(items: list) -> dict:
    """The expressions the QFT views take from the specs: view name (``disturbance``) → the
    ``expr_name`` of the first item whose QFT kind provides it."""
    out: dict = {}
    for item in items:
        kind = QFT_KINDS.get(item.origin.kind) if item.origin is not None else None
        if kind is not None and kind.view and kind.view not in out:
            out[kind.view] = item.expr_name
    return out


def loop_description(data: Any) -> dict:
    """Validate the ``loop`` mapping (``L``, ``P``, ``C``, ``F``: expressions); ``L`` defaults to ``C*P``.

    Returns name → expression text; names are checked later against the blocks.
    """
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping such as {{L: L, P: P, C: Gc}}, got {_typename(data)}", "loop")
    out = {}
    for key, value in data.items():
        if key not in LOOP_KEYS:
            raise SpecError(f"unknown key {key!r}; allowed: {', '.join(LOOP_KEYS)} (loop, plant, controller, "
                            "prefilter)", f"loop.{key}")
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise SpecError(f"expected an expression (usually a block name), got {_typename(value)}", f"loop.{key}")
        out[key] = str(value)
    if "L" not in out:
        if "C" in out and "P" in out:
            out["L"] = f"({out['C']})*({out['P']})"
        else:
            raise SpecError("missing 'L' (the loop transfer function); give L, or C and P", "loop")
    return out
