"""What every search of the certifier is, and the one box queue they share.

The certifier runs four searches (:mod:`~qftopt.certify.branch` on a spec's margin,
:mod:`~qftopt.certify.separable` on a separable one, :mod:`~qftopt.certify.stability` and
:mod:`~qftopt.certify.delay` on a closed loop) side by side in rounds (:mod:`qftopt.certify.run`):
each is a :class:`Search`, which hands out a round of tasks and takes their results back.

They are assembled as ibex assembles its solver (G. Chabert and L. Jaulin, "Contractor
programming", Artificial Intelligence 173(11), 2009: a contractor, a bisector and a cell
buffer, each injected): :class:`BoxSearch` takes a *contractor* (a module-level function
``(target, lo, hi) → dict`` of per-box arrays that encloses a target on a batch of boxes), a
*bisector* (:class:`qftopt.certify.bisect.SmearBisector`) and a *buffer*, the
:class:`BoxQueue`. What a result does to the queue (prune, keep, stop at a counterexample) is
the search's own rule (:meth:`BoxSearch.take`, :meth:`BoxSearch.settle`).

Boxes are numbered in the order they enter the queue, and the queue is ordered by value (or
kept first in, first out) with that number breaking ties, so a budget in boxes gives the same
answer on any executor.
"""

from __future__ import annotations

import abc
from typing import Callable, Protocol, runtime_checkable

import numpy as np

CHUNK = 128
"""Boxes per task sent to the executor."""


@runtime_checkable
class Search(Protocol):
    """One search of the certifier, run in rounds by :func:`qftopt.certify.run.certify`.

    Attributes
    ----------
    boxes : int
        Boxes enclosed so far.
    """

    boxes: int

    @property
    def done(self) -> bool:
        """Nothing left to do (decided, or nothing left to refine)."""

    def tasks(self) -> list:
        """The next round: ``(function, arguments)`` pairs for the executor (empty when done)."""

    def absorb(self, results: list) -> None:
        """The results of the last round's tasks, in task order."""

    def left(self):
        """What is still undecided (:class:`qftopt.certify.certificate.OpenBoxes`)."""


class BoxQueue:
    """The boxes of one search and what is known on each (ibex's cell buffer).

    Rows stay in the order they were pushed; every box gets a creation number (column ``id``).
    :meth:`pop` takes the boxes with the smallest ``key`` column first, ties by creation, or
    (``key=None``) first in, first out.

    Parameters
    ----------
    key : str or None
        The column that orders :meth:`pop`.
    """

    def __init__(self, key: str | None = None):
        self.key = key
        self._columns: dict = {}
        self._incoming: list = []
        self._next_id = 0

    def _settle(self) -> dict:
        """The columns, with what was pushed since the last read appended in one go."""
        if self._incoming:
            parts = ([self._columns] if self._columns else []) + self._incoming
            self._columns = {name: np.concatenate([p[name] for p in parts]) for name in self._incoming[0]}
            self._incoming = []
        return self._columns

    def __len__(self) -> int:
        cols = self._settle()
        return len(cols["id"]) if cols else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self._settle()[name]

    def push(self, lo: np.ndarray, hi: np.ndarray, **columns) -> None:
        """Boxes ``lo, hi`` (shape ``(n, dims)``) and their columns (``n`` rows each), numbered
        next; every push carries the same columns."""
        n = len(lo)
        part = {"id": np.arange(self._next_id, self._next_id + n), "lo": lo, "hi": hi}
        part.update({name: np.asarray(v) for name, v in columns.items()})
        self._next_id += n
        self._incoming.append(part)

    def rows(self, index) -> dict:
        """The columns of the rows ``index`` (an index array or a mask), copied."""
        return {name: v[index] for name, v in self._settle().items()}

    def order(self) -> np.ndarray:
        """Row indices in the order :meth:`pop` takes them."""
        cols = self._settle()
        if self.key is None:
            return np.arange(len(cols["id"]))
        return np.lexsort((cols["id"], cols[self.key]))

    def pop(self, n: int) -> dict:
        """The first ``n`` boxes (see :meth:`order`), removed: their columns, in that order."""
        order = self.order()
        take, keep = order[:n], np.sort(order[n:])
        out = self.rows(take)
        self._columns = self.rows(keep)
        return out

    def remove(self, mask: np.ndarray) -> dict:
        """The rows where ``mask`` holds, removed: their columns."""
        out = self.rows(mask)
        self._columns = self.rows(~mask)
        return out

    def push_rows(self, rows: dict, **changes) -> None:
        """Rows taken from a queue (:meth:`rows`) pushed again as new boxes, with some columns
        replaced (``changes``)."""
        columns = {name: v for name, v in rows.items() if name not in ("id", "lo", "hi")}
        columns.update(changes)
        self.push(rows["lo"], rows["hi"], **columns)


class BoxSearch(abc.ABC):
    """A branch and bound over boxes of one or more targets: a contractor, a bisector and a queue.

    A round pops :attr:`batch` boxes from the queue, halves each with the bisector (per
    target), and sends the children to the contractor in tasks of :data:`CHUNK` boxes; the
    first round sends :meth:`initial` boxes instead. Each result comes back to :meth:`take`
    (the search's rule for one batch of boxes), then :meth:`settle` runs once per round.

    Parameters
    ----------
    targets : list
        What the contractor encloses; the queue's column ``t`` says whose box a row is.
    contractor : callable
        ``contractor(target, lo, hi)`` → dict of per-box arrays; a module-level function, as
        the executor may send it to other processes.
    bisector : callable
        ``bisector(lo, hi, smear, t)`` → the children ``(lo, hi)`` of boxes of target ``t``
        (:class:`qftopt.certify.bisect.SmearBisector`).
    queue : BoxQueue
    batch : int
        Boxes popped per round.
    """

    def __init__(self, targets: list, contractor: Callable, bisector: Callable, queue: BoxQueue, batch: int):
        self.targets = targets
        self.contractor = contractor
        self.bisector = bisector
        self.queue = queue
        self.batch = batch
        self.boxes = 0
        self._started = False
        self._pending: list = []

    @abc.abstractmethod
    def initial(self) -> list:
        """The first round's boxes: ``(t, lo, hi)`` per target."""

    @abc.abstractmethod
    def take(self, t: int, lo: np.ndarray, hi: np.ndarray, result: dict, carried: dict) -> None:
        """One task's result on boxes ``lo, hi`` of target ``t`` (``carried``: the columns sent
        with them, see :meth:`send`)."""

    def settle(self) -> None:
        """After every result of a round is taken (the default does nothing)."""

    @property
    def done(self) -> bool:
        """Nothing left to refine: started, and the queue is empty."""
        return self._started and not self._pending and len(self.queue) == 0

    def tasks(self) -> list:
        """The next round's tasks (empty when done)."""
        if self.done:
            return []
        if not self._started:
            parts = self.initial()
            self._started = True
        else:
            popped = self.queue.pop(self.batch)
            parts = []
            for t in range(len(self.targets)):
                sel = popped["t"] == t
                if np.any(sel):
                    parts.append((t, *self.bisector(popped["lo"][sel], popped["hi"][sel], popped["smear"][sel], t)))
        return self.send(parts)

    def send(self, parts: list) -> list:
        """Tasks of at most :data:`CHUNK` boxes for ``parts``, each ``(t, lo, hi)`` or ``(t, lo,
        hi, carried)`` with ``carried`` per-box columns that come back to :meth:`take`."""
        self._pending = []
        tasks = []
        for part in parts:
            t, lo, hi = part[:3]
            carried = part[3] if len(part) > 3 else {}
            for start in range(0, len(lo), CHUNK):
                sl = slice(start, start + CHUNK)
                self._pending.append((t, lo[sl], hi[sl], {name: v[sl] for name, v in carried.items()}))
                tasks.append((self.contractor, (self.targets[t], lo[sl], hi[sl])))
        return tasks

    def absorb(self, results: list) -> None:
        """Take the last round's results (in task order)."""
        for (t, lo, hi, carried), r in zip(self._pending, results):
            self.boxes += len(lo)
            self.take(t, lo, hi, r, carried)
        self._pending = []
        self.settle()
