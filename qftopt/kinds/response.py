"""What a *response* kind provides: a requirement judged on a response the kind computes itself.

A frequency-domain kind (:class:`~qftopt.kinds.base.Kind`) compares ``20·log10|f(jω)|`` with a
bound at each frequency. A response kind judges something else of each member: the crossings
of the loop (:mod:`~qftopt.kinds.margins`) or its step response in time
(:mod:`~qftopt.kinds.step`). It owns its keys like any kind, its requirements and their margins
(each in its own unit), the numpy functions whose local minima are the samples the exchange
adds, and its rows in the sampled NLP: every response kind enters the NLP as one or more
*channels*, each a smooth function of the design at a (member, point) sample — a frequency
(rad/s) or a time (s) — that must be ≥ 0, and whose being ≥ 0 at every point implies the
requirement (the channel is sufficient; the module of each kind says why). In the NLP a channel
is a lower bound of 0 on that function: the same rows, selection and margins as ``lower``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from qftopt.kinds.base import Kind
from qftopt.kinds.bound import LOWER


@dataclass(frozen=True)
class Arithmetic:
    """The functions a channel's value needs, of one library: numpy's for arrays, a symbolic
    library's for the NLP (the formulas are written once, in the kinds).

    Attributes
    ----------
    sqrt, atan2, log10, abs : callable
    where : callable
        ``where(condition, a, b)``: ``a`` where the condition holds, else ``b``.
    """

    sqrt: Callable
    atan2: Callable
    log10: Callable
    abs: Callable
    where: Callable


NUMPY = Arithmetic(np.sqrt, np.arctan2, np.log10, np.abs, np.where)
"""numpy's :class:`Arithmetic`."""


def abs_below(a, eps: float, ops: Arithmetic):
    """``|a|`` smoothed from below: ``|a|`` for ``|a| ≥ ε``, ``3a²/(2ε) − a⁴/(2ε³)`` inside.

    Continuously differentiable and at most ``|a|`` (``|a| − p(a) = ε·u(1 − u)²(u + 2)/2 ≥ 0``
    with ``u = |a|/ε``): a margin built with it is at most the true one, and equal to it away
    from the kink.
    """
    inner = 1.5 * a * a / eps - 0.5 * a * a * a * a / eps ** 3
    return ops.where(ops.abs(a) >= eps, ops.abs(a), inner)


def abs_above(a, eps: float, ops: Arithmetic):
    """``|a|`` smoothed from above: ``|a|`` for ``|a| ≥ ε``, ``a²/(2ε) + ε/2`` inside
    (continuously differentiable, at least ``|a|``)."""
    return ops.where(ops.abs(a) >= eps, ops.abs(a), 0.5 * a * a / eps + 0.5 * eps)


@dataclass(frozen=True)
class Requirement:
    """One requirement of a response kind's entry.

    Attributes
    ----------
    name : str
        Its key (``phase_margin_deg``, ``overshoot``, ...).
    limit : float
        What the entry asks (in ``unit``).
    unit : str
        The unit of the limit and of its margin (``deg``, ``dB``, ``s``, or ``""`` for a value
        of the response, per unit step).
    meaning : str
        The requirement in words, for the report.
    """

    name: str
    limit: float
    unit: str
    meaning: str


@dataclass(frozen=True)
class Channel:
    """One smooth function of a response kind in the sampled NLP (must be ≥ 0 at every point).

    Attributes
    ----------
    name : str
        ``nichols`` (the margins' exclusion region), ``overshoot``, ``rise``, ...
    domain : str
        ``frequency`` (points in rad/s) or ``time`` (points in s).
    span : tuple of float
        The points' range: where the requirement applies.
    """

    name: str
    domain: str
    span: tuple


class ResponseKind(Kind):
    """A kind judged on a response it computes itself (see the module docstring).

    Besides :class:`~qftopt.kinds.base.Kind`'s keys it says what it requires of an entry
    (:meth:`requirements`), the closed loop whose stability those requirements presume
    (:meth:`closed_loop`) and the NLP channels (:meth:`channels`). As a kind of the sampled NLP
    it is a lower bound of 0 on each channel's value: :meth:`sample_margins`, :meth:`select`
    and :meth:`nlp_rows` are those of ``lower``.
    """

    frame_keys: tuple = ()
    view: str = ""
    """The figure the views draw of an entry (``steps``: the family of responses; ``nichols``:
    the loops and the exclusion region on the Nichols chart)."""
    unit_scale: float = 1.0
    """A channel's NLP value is its margin times this (dB-like numbers for Ipopt)."""

    def expression(self, item: Mapping, loop: dict, path: str) -> str:
        """The text of the expression the kind judges (its ``expr``, or the loop's ``L``)."""
        return str(item["expr"])

    def closed_loop(self, expr_text: str) -> str:
        """The closed loop whose stability the requirements presume, as expression text."""
        return expr_text

    def requirements(self, item) -> list:
        """The entry's :class:`Requirement` objects, in key order."""
        raise NotImplementedError

    def channels(self, item) -> list:
        """The entry's :class:`Channel` objects in the NLP."""
        raise NotImplementedError

    def lowest_frequency(self, item) -> float | None:
        """The lowest frequency (rad/s) the entry constrains, for the default stability degree
        (:func:`qftopt.spec.format.stability_degree`); ``None`` when the entry does not say."""
        return None

    def exchange_points(self, channel: str, point: float) -> np.ndarray:
        """The points the exchange adds to a channel's samples for one critical point.

        Parameters
        ----------
        channel : str
            The channel's name.
        point : float
            The critical frequency (rad/s) or time (s) the checker found.

        Returns
        -------
        ndarray
            The critical point alone (a kind may add points about it).
        """
        return np.array([float(point)])

    def figure(self, requirement: str, value: float) -> str:
        """A member's own figure for a requirement, in words with its unit (the report's text)."""
        return f"{requirement} {value:.4g}"

    # -- as a lower bound of 0 on a channel's value, in the sampled NLP: ``lower``'s rows ------------

    def sample_margins(self, allowed: np.ndarray, f: np.ndarray) -> np.ndarray:
        return LOWER.sample_margins(allowed, f)

    def nlp_rows(self, builder, k: int, ss, act: np.ndarray, q: np.ndarray) -> None:
        LOWER.nlp_rows(builder, k, ss, act, q)

    def select(self, ss, f: np.ndarray, near_db: float, lv: float, spread_k: int) -> np.ndarray:
        return LOWER.select(ss, f, near_db, lv, spread_k)

    def tightened(self, allowed, backoff):
        return LOWER.tightened(allowed, backoff)
