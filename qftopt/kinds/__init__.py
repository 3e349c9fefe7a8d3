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

A *response* kind (:mod:`~qftopt.kinds.margins`: ``margins``; :mod:`~qftopt.kinds.step`:
``step``; the interface is :class:`~qftopt.kinds.response.ResponseKind`) is judged on a
response it computes itself (the loop's crossings, the step response), not on a magnitude at
each frequency; its entries are the spec's ``responses`` (:data:`RESPONSE_KINDS`).
"""

from qftopt.kinds.base import Kind
from qftopt.kinds.bound import LOWER, UPPER
from qftopt.kinds.margins import MARGINS
from qftopt.kinds.response import ResponseKind
from qftopt.kinds.spread import SPREAD
from qftopt.kinds.step import STEP

KINDS: dict = {k.name: k for k in (UPPER, LOWER, SPREAD)}
"""Generic kind name → :class:`~qftopt.kinds.base.Kind`."""

RESPONSE_KINDS: dict = {k.name: k for k in (MARGINS, STEP)}
"""Response kind name → :class:`~qftopt.kinds.response.ResponseKind`."""


def kind_of(item) -> Kind:
    """The :class:`~qftopt.kinds.base.Kind` of a spec item (anything with a ``kind`` name)."""
    return KINDS[item.kind] if item.kind in KINDS else RESPONSE_KINDS[item.kind]


def is_response(item) -> bool:
    """Whether a spec item is of a response kind (judged on a response it computes itself)."""
    return item.kind in RESPONSE_KINDS


__all__ = ["KINDS", "RESPONSE_KINDS", "Kind", "ResponseKind", "is_response", "kind_of"]
