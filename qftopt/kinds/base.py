"""What every generic spec kind provides, and the helpers the kinds share.

A generic kind says how one closed-loop expression ``f`` is judged against its bound(s). The
margin (dB, positive where the spec holds) is a *linear* function of the allowed level and of
one or two member responses ``20·log10|f|``, so the same :meth:`Kind.margin` serves the
checker's floats and arrays, the certifier's intervals and their gradients. The rest is what
the optimizer and the checker need of a kind: which member extremes bind, its rows in the
sampled NLP, which samples enter the exchange, and a proven violation from enclosures.

A kind also owns its keys: which keys of a spec entry it takes (:attr:`Kind.keys`), which of
them hold its bounds (:attr:`Kind.bound_keys`, read by the loader into ``SpecItem.bounds``)
and which are its own settings (:attr:`Kind.option_keys`, read by :meth:`Kind.read_options`
into ``SpecItem.options``, with key-path errors).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from qftopt.errors import SpecError, typename
from qftopt.expressions import expr as ex

COMMON_KEYS = ("name", "label", "kind")
"""Keys every spec entry may have, whatever its kind (``name`` and ``kind`` are required)."""

FREQUENCY_KEYS = ("expr", "omega", "design_frequencies")
"""The frame of a frequency-domain kind, read by the loader: the closed-loop expression judged,
its frequency range (rad/s) and its design frequencies (rad/s)."""

ROWS_PER_FREQUENCY = 4
"""Members per frequency and spec that enter the NLP at once (the worst ones)."""


def local_minima_rows(m: np.ndarray, below: float) -> np.ndarray:
    """Flat indices of the per-member local minima along frequency of ``m`` that are below ``below``."""
    left = np.concatenate([np.full((m.shape[0], 1), np.inf), m[:, :-1]], axis=1)
    right = np.concatenate([m[:, 1:], np.full((m.shape[0], 1), np.inf)], axis=1)
    return np.flatnonzero((m <= left) & (m <= right) & (m < below))


def read_number(value: Any, path: str, low: float = -math.inf, high: float = math.inf, unit: str = "") -> float:
    """A number of a kind's own key, checked to lie in ``[low, high]``.

    Parameters
    ----------
    value : Any
        As written: a number or a constant expression (``"1/15"``).
    path : str
        Its key path (``specs[2].overshoot``), named by the error.
    low, high : float
        The closed range it must lie in.
    unit : str
        Its unit, for the message.

    Returns
    -------
    float

    Raises
    ------
    SpecError
        For anything but a finite number in the range.
    """
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict)):
        raise SpecError(f"expected a number, got {typename(value)}", path)
    x = ex.constant_value(value, path)
    if not low <= x <= high:
        shown = f"[{low:g}, {high:g}]" + (f" {unit}" if unit else "")
        raise SpecError(f"expected a value in {shown}, got {x:g}", path)
    return x


class Kind:
    """A generic spec kind (``upper``, ``lower``, ``spread``).

    Attributes
    ----------
    name : str
        The ``kind:`` value in a spec.
    bound_keys : tuple of str
        The spec keys that hold its bounds (magnitudes, expressions in ``s``), in the order
        :meth:`allowed` takes their values. The loader validates them (proper, rational, free
        of parameters) into ``SpecItem.bounds``.
    option_keys : tuple of str
        The kind's own keys that are not bounds (numbers, lists), validated by
        :meth:`read_options` into ``SpecItem.options``.
    frame_keys : tuple of str
        The keys of :data:`FREQUENCY_KEYS` the kind takes (the loader reads them).
    required_keys : tuple of str
        The keys an entry of this kind must give besides ``name`` and ``kind``.
    extremes : tuple of str
        The member extremes of ``20·log10|f|`` (``"max"``, ``"min"``) that enter
        :meth:`margin`, in its order: the worst member(s) at one frequency.
    takes_bound_db : bool
        Whether a constant ``<key>_db:`` (dB) may stand for each bound key (``bound_db`` for
        ``bound``).
    fits_prefilter : bool
        Whether its bounds (:meth:`envelope`) bound ``|F·f|`` once the QFT views fit a
        prefilter ``F`` (the tracking spread), rather than ``|f|`` itself.
    meaning : str
        One line for the docs and the report.
    """

    name: str = ""
    bound_keys: tuple = ()
    option_keys: tuple = ()
    frame_keys: tuple = FREQUENCY_KEYS
    extremes: tuple = ()
    takes_bound_db: bool = False
    fits_prefilter: bool = False
    meaning: str = ""
    parts: tuple = ()
    """Names of the terms of a separable margin, one per response (see :meth:`part`); empty
    when the margin is not split."""

    @property
    def required_keys(self) -> tuple:
        """The keys an entry must give besides ``name`` and ``kind``: ``expr``, ``omega`` (those
        of its frame) and every bound key (or its ``_db`` form)."""
        return tuple(k for k in ("expr", "omega") if k in self.frame_keys) + self.bound_keys

    @property
    def db_keys(self) -> dict:
        """``<key>_db`` → bound key, for the bounds that may be given as a constant in dB."""
        return {f"{k}_db": k for k in self.bound_keys} if self.takes_bound_db else {}

    @property
    def keys(self) -> tuple:
        """Every key an entry of this kind may have."""
        return COMMON_KEYS + self.frame_keys + self.bound_keys + tuple(self.db_keys) + self.option_keys

    @property
    def responses(self) -> int:
        """How many member responses one margin compares (1: a bound; 2: a spread between two)."""
        return len(self.extremes)

    def read_options(self, item: Mapping, path: str) -> dict:
        """The kind's own settings from an entry (the keys of :attr:`option_keys` it gives).

        Parameters
        ----------
        item : Mapping
            The entry as written.
        path : str
            Its key path (``specs[2]``); an error names ``specs[2].<key>``.

        Returns
        -------
        dict
            Key → validated value; empty for a kind without options.

        Raises
        ------
        SpecError
            For a value the kind does not accept, with its key path.
        """
        if self.option_keys:
            raise NotImplementedError(f"kind {self.name!r} declares option keys but does not read them")
        return {}

    def allowed(self, bounds: list):
        """The allowed level (dB) from the bounds' ``20·log10|B|``, in :attr:`bound_keys` order."""
        raise NotImplementedError

    def margin(self, allowed, responses: list):
        """Margin (dB) of the responses ``20·log10|f|`` (one per entry of :attr:`extremes`).

        Linear in its arguments: valid for floats, arrays, intervals and gradients alike.
        """
        raise NotImplementedError

    def part(self, name: str, allowed, response):
        """One term of a separable margin: ``margin(allowed, [r_1, r_2, ...])`` is the sum of
        ``part(parts[i], allowed, r_i)``, so its minimum over members taken independently is the
        sum of the terms' minima (a certifier can bound each over one member's box)."""
        raise NotImplementedError

    def tightened(self, allowed, backoff):
        """The allowed level whose margins are ``backoff`` dB smaller (a kind may ask less
        where the full back-off would leave no design, and says so)."""
        raise NotImplementedError

    def bound_nodes(self, item) -> list:
        """The item's bound expressions, in :attr:`bound_keys` order (what :meth:`allowed` takes
        the magnitudes of); a kind may fold its options into them."""
        return [item.bounds[key] for key in self.bound_keys]

    def envelope(self, item) -> dict:
        """The bounds the item states on the magnitude of its expression, by side.

        Returns
        -------
        dict
            ``"upper"`` and/or ``"lower"`` → bound expression: ``|f| ≤ |upper|``,
            ``|f| ≥ |lower|`` (of ``|F·f|`` when :attr:`fits_prefilter`); empty for a kind that
            bounds no magnitude.
        """
        return {}

    def worst(self, allowed, fmax, fmin, imax, imin) -> tuple:
        """Worst margin over members at each frequency, and the binding member(s).

        Parameters
        ----------
        allowed : array
            :meth:`allowed` at each frequency.
        fmax, fmin : array
            The largest and smallest ``20·log10|f|`` over the members.
        imax, imin : array
            The members where they occur.

        Returns
        -------
        tuple
            ``(margin, member, second member or None)``.
        """
        pick = {"max": (fmax, imax), "min": (fmin, imin)}
        chosen = [pick[e] for e in self.extremes]
        members = [i for _, i in chosen] + [None]
        return self.margin(allowed, [f for f, _ in chosen]), members[0], members[1]

    def sample_margins(self, allowed: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Margins (dB) of sampled values ``f`` (members × frequencies): per sample when one
        member is judged alone, per frequency otherwise."""
        raise NotImplementedError

    def nlp_rows(self, builder, k: int, ss, act: np.ndarray, q: np.ndarray) -> None:
        """Add the rows of spec ``k``'s active samples ``act`` to an active-set NLP.

        ``builder`` is the :class:`~qftopt.synthesis.active_nlp.ActiveNLP` being built (its
        ``rows``, ``keys``, ``new_variables``, ``epi_layout``, ``least_violation``); ``q`` are
        the samples' positions in its value vector, ``ss`` the spec's sample set.
        """
        raise NotImplementedError

    def select(self, ss, f: np.ndarray, near_db: float, lv: float, spread_k: int) -> np.ndarray:
        """Flat sample indices of ``ss`` (values ``f`` at the current design) that bind or nearly
        bind: margins below ``near_db`` once ``lv`` is added."""
        raise NotImplementedError

    def proof_rows(self, n_omega: int, rows: np.ndarray, margins: np.ndarray, limit: int,
                   members: int) -> tuple:
        """The binding samples an infeasibility proof encloses, at most ``limit``.

        Returns ``(columns, n_members, rows)``: the frequency column of each proof sample set's
        frequency, its member count and the flat sample rows, member-major.
        """
        raise NotImplementedError

    def violation_bound(self, allowed: np.ndarray, enclose: Callable, n_members: int, n_omega: int,
                        rows) -> tuple:
        """A proven lower bound of the largest violation (dB) over boxes of designs.

        Parameters
        ----------
        allowed : array, shape (n_omega,)
        enclose : callable
            ``enclose(idx) → (f_lo, f_hi)``, shape (boxes, len(idx)): bounds of ``20·log10|f|``
            of the flat samples ``idx`` over each box.
        rows : array or None
            The samples (or frequency columns) to use; all when ``None``.

        Returns
        -------
        tuple
            ``(v, where)``: per box and candidate the bound (shape (boxes, candidates)), and the
            sample (or column) of each candidate; ``None`` when there are none.
        """
        raise NotImplementedError
