"""Spec kinds: what each kind of specification means, in one place per kind.

A *generic* kind (:mod:`~qftopt.kinds.bound`: ``upper``, ``lower``;
:mod:`~qftopt.kinds.spread`: ``spread``) owns its bound keys, its margin, which member
extremes bind, its rows in the sampled NLP, the samples the exchange adds and a proven
violation from enclosures (the interface is :class:`~qftopt.kinds.base.Kind`). The checker,
the optimizer, the infeasibility proof and the certifier ask the kind; none of them names one.
A *QFT* kind (:mod:`~qftopt.kinds.loop`: ``robust_stability``, ``tracking``, ...) is written on
the loop description and expands at load time into generic ones.

A new generic kind is one module with a :class:`~qftopt.kinds.base.Kind` and one line in
:data:`KINDS`.
"""

from qftopt.kinds.base import Kind
from qftopt.kinds.bound import LOWER, UPPER
from qftopt.kinds.spread import SPREAD

KINDS: dict = {k.name: k for k in (UPPER, LOWER, SPREAD)}
"""Generic kind name → :class:`~qftopt.kinds.base.Kind`."""


def kind_of(item) -> Kind:
    """The :class:`~qftopt.kinds.base.Kind` of a spec item (anything with a ``kind`` name)."""
    return KINDS[item.kind]


__all__ = ["KINDS", "Kind", "kind_of"]
