"""Branch and bound on one spec's margin over parameter × frequency boxes.

The boxes of every target of a spec (its scenarios, or scenario pairs for a spread) share one
queue. A round takes the boxes with the lowest lower bounds, halves each across the coordinate
that costs its bound most (the largest ``sup|∂m/∂x_i|·width_i``), and encloses the children
(:meth:`qftopt.certify.enclose.MarginTarget.enclose`). The smallest margin evaluated at a point
is an upper bound ``U`` of the worst margin; a box whose lower bound is within ``gap`` of ``U``
cannot change the answer by more than ``gap`` and leaves the queue, once its lower bound is
also at least the spec's ``floor`` (``−tolerance``, or 0 for a strict certificate: met or not is
decided). The proven bound is the smallest lower bound of every box ever left or still queued.

A :class:`~qftopt.certify.search.BoxSearch`: the contractor encloses a target on boxes, the
bisector is :class:`~qftopt.certify.bisect.SmearBisector`, and the queue is ordered by lower
bound and then by creation, so the same budget in boxes gives the same answer on any executor.
"""

from __future__ import annotations

import math

import numpy as np

from qftopt.certify.bisect import SmearBisector, initial_boxes
from qftopt.certify.certificate import NOTHING_OPEN, OpenBoxes
from qftopt.certify.search import BoxQueue, BoxSearch


def enclose_task(target, lo, hi):
    """One task: the enclosures of ``target`` on the boxes ``lo, hi`` (a module-level function,
    so worker processes can unpickle it)."""
    return target.enclose(lo, hi)


class MarginSearch(BoxSearch):
    """The branch and bound of one spec over all its targets.

    Parameters
    ----------
    name : str
        The spec.
    targets : list of MarginTarget
    gap : float
        Stop refining a box once its lower bound is within this of the best point (dB) ...
    floor : float
        ... and not below this (the margin that decides met or not: ``−tolerance``, or 0 for a
        strict certificate), unless a point below it is already known (then the spec fails,
        whatever the box holds).
    batch : int
        Boxes split per round.
    contractor : callable, optional
        Encloses a target on boxes (default :func:`enclose_task`).
    bisector : callable, optional
        Halves boxes (default: :class:`~qftopt.certify.bisect.SmearBisector` on each target's
        whole box).

    Attributes
    ----------
    best_ub : float
        The smallest margin evaluated at a point so far (dB).
    best_point : tuple or None
        ``(target index, point)`` of it.
    pruned_lb : float
        The smallest lower bound of the boxes that left the queue (dB).
    """

    def __init__(self, name: str, targets: list, gap: float = 0.02, floor: float = -math.inf, batch: int = 256,
                 contractor=enclose_task, bisector=None):
        boxes = [t.box() for t in targets]
        if bisector is None:
            bisector = SmearBisector([np.subtract(*b[::-1]) for b in boxes], [(b[0][-1], b[1][-1]) for b in boxes])
        super().__init__(targets, contractor, bisector, BoxQueue(key="lb"), batch)
        self.name = name
        self.gap = gap
        self.floor = floor
        self.best_ub = math.inf
        self.best_point: tuple | None = None
        self.pruned_lb = math.inf

    def initial(self) -> list:
        """The whole box of every target, in frequency cells."""
        return [(i, *initial_boxes(*t.box())) for i, t in enumerate(self.targets)]

    def take(self, t: int, lo: np.ndarray, hi: np.ndarray, result: dict, carried: dict) -> None:
        """The enclosures of boxes of target ``t`` queued; their best point kept if it is the best."""
        j = int(np.argmin(result["ub"]))
        if result["ub"][j] < self.best_ub:
            self.best_ub = float(result["ub"][j])
            self.best_point = (t, result["point"][j].copy())
        self.queue.push(lo, hi, t=np.full(len(lo), t), lb=result["lb"], smear=result["smear"])

    def settle(self) -> None:
        """The boxes that can no longer change the answer leave the queue."""
        lb = self.queue["lb"]
        keep = (lb < self.best_ub - self.gap) | ((lb < self.floor) & (self.best_ub >= self.floor))
        if np.any(~keep):
            self.pruned_lb = min(self.pruned_lb, float(np.min(self.queue.remove(~keep)["lb"])))

    def best_target(self):
        """The target :attr:`best_point` belongs to."""
        return self.targets[self.best_point[0]]

    @property
    def lower_bound(self) -> float:
        """The proven lower bound of the worst margin so far (dB)."""
        q = self.queue
        return float(min(self.pruned_lb, np.min(q["lb"]) if len(q) else math.inf))

    def left(self) -> OpenBoxes:
        """What is still undecided: boxes, their parameter-volume fraction, their frequencies."""
        q = self.queue
        if not len(q):
            return NOTHING_OPEN
        full_boxes = self.bisector.full
        frac = 0.0
        for i in range(len(self.targets)):
            sel = q["t"] == i
            if not np.any(sel):
                continue
            full = full_boxes[i][:-1]
            w = (q["hi"][sel, :-1] - q["lo"][sel, :-1]) / np.where(full > 0, full, 1.0)
            wf = (q["hi"][sel, -1] - q["lo"][sel, -1]) / full_boxes[i][-1]
            frac += float(np.sum(np.prod(np.where(full > 0, w, 1.0), axis=1) * wf))
        return OpenBoxes(int(len(q)), frac / len(self.targets),
                         [float(np.min(q["lo"][:, -1])), float(np.max(q["hi"][:, -1]))])
