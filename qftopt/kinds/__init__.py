"""Spec kinds: what each kind of specification means, in one place per kind.

A *generic* kind (:mod:`~qftopt.kinds.bound`: ``upper``, ``lower``;
:mod:`~qftopt.kinds.spread`: ``spread``) owns its keys (its bound keys, its own settings and
their validation), its margin, which member extremes bind, its rows in the sampled NLP, the
samples the exchange adds, a proven violation from enclosures and what the QFT views draw of
it (the interface is :class:`~qftopt.kinds.base.Kind`). The loader, the checker, the
optimizer, the infeasibility proof, the certifier and the views ask the kind; none of them
names one. A *QFT* kind (:mod:`~qftopt.kinds.loop`: ``robust_stability``, ``tracking``, ...)
is written on the loop description and expands at load time into generic ones, each
recording its origin.

A new generic kind is one module with a :class:`~qftopt.kinds.base.Kind` and one line in
:data:`KINDS`: the loader reads the keys it declares.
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
