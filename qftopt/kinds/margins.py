"""The ``margins`` kind: gain and phase margins of the loop ``L`` for every member.

::

    - {name: margins, kind: margins, gain_margin_db: 6, phase_margin_deg: 45}   # on loop.L

Meaning, for every member (and its closed loop ``L/(1+L)`` stable, which the checker and the
NLP ask of every spec's closed loop):

- ``phase_margin_deg: PM``: at every gain crossover (``|L(jω)| = 1``) the phase of ``L`` is at
  least ``PM`` away from −180° (mod 360°);
- ``gain_margin_db: GM``: at every phase crossover (``∠L(jω) = −180°`` mod 360°) ``|L|`` is at
  least ``GM`` dB away from 0 dB: below −GM dB (the gain may grow by GM dB) or, on a
  conditionally stable loop, above +GM dB (the gain may shrink by GM dB).

The checker finds every crossing of each member exactly (:mod:`qftopt.verify.margins`: the
dense grid, then root finding; delays included) and judges each requirement on the crossing
nearest the critical point; a margin is ``|PM_member| − PM`` degrees, ``|GM_member| − GM``
dB.

**The NLP's exclusion region.** In the Nichols plane (``ψ = ∠(−L)`` in degrees, 0 at −180°;
``v = 20·log10|L|``) the crossings the requirements forbid form a cross through the critical
point: the segment ``v = 0, |ψ| < PM`` and the segment ``ψ = 0, |v| < GM``. The NLP keeps every
sample outside the *diamond* ``|ψ|/PM + |v|/GM < 1``, the convex hull of that cross: with

    D(L) = GM·|ψ|/PM + |v| − GM    (dB)

each sample asks ``D ≥ 0``. Sufficient: a Nichols curve outside the diamond at every
frequency crosses neither arm, so every crossing meets both margins. Exact where it binds for
a curve that is straight near the critical point: a line that enters the diamond's interior
enters one of its four triangles through the outer edge and must leave through an arm (a line
crosses the outer edge once), so a straight curve that misses the cross misses the diamond;
only a Nichols curve bending towards the critical point between the arms is kept further away
than the margins ask. The absolute values are smoothed from below within ``ε`` of 0
(:func:`~qftopt.kinds.response.abs_below`: equal to ``|a|`` beyond ``ε``, below it inside), so
the smoothed ``D`` is at most ``D`` (still sufficient) and equal to it at the diamond's corners,
where the margins bind. Without a
``gain_margin_db`` the region's GM is :data:`REGION_GM_DB`, without a ``phase_margin_deg`` its
PM is :data:`REGION_PM_DEG` (the diamond needs both; the checker judges only what is asked).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from qftopt.errors import SpecError
from qftopt.kinds.base import read_number
from qftopt.kinds.response import NUMPY, Arithmetic, Channel, Requirement, ResponseKind, abs_below

REGION_GM_DB = 1.0
"""The exclusion region's gain half-width (dB) when the entry asks no gain margin."""

REGION_PM_DEG = 5.0
"""The exclusion region's phase half-width (degrees) when the entry asks no phase margin."""

SMOOTHING = 0.01
"""The smoothing width ``ε`` of ``|ψ|`` and ``|v|`` in ``D``, as a fraction of the region's PM and GM."""

NEIGHBOURS = 3
"""Samples either side of a member's local minimum of ``D`` that enter the NLP with it."""

CLUSTER = 8
"""Frequencies the exchange adds either side of a critical crossing."""

CLUSTER_STEP = 0.002
"""Their spacing, as a step of ``ln ω``."""

DEFAULT_OMEGA = (1e-2, 1e3)
"""The frequencies (rad/s) the NLP samples first without an ``omega`` and without other specs."""


class Margins(ResponseKind):
    """Gain and phase margins of ``loop.L`` (see the module docstring)."""

    name = "margins"
    frame_keys = ("omega",)
    view = "nichols"
    option_keys = ("gain_margin_db", "phase_margin_deg")
    meaning = "gain margin ≥ GM dB (both ways) and phase margin ≥ PM° at every crossing of loop.L"

    @property
    def required_keys(self) -> tuple:
        return ()

    def read_options(self, item: Mapping, path: str) -> dict:
        out = {}
        if "gain_margin_db" in item:
            out["gain_margin_db"] = read_number(item["gain_margin_db"], f"{path}.gain_margin_db", 1e-3, 60.0, "dB")
        if "phase_margin_deg" in item:
            out["phase_margin_deg"] = read_number(item["phase_margin_deg"], f"{path}.phase_margin_deg", 1e-3, 179.0,
                                                  "deg")
        if not out:
            raise SpecError("a 'margins' spec asks gain_margin_db (dB) and/or phase_margin_deg (degrees)", path)
        return out

    def expression(self, item: Mapping, loop: dict, path: str) -> str:
        if not loop:
            raise SpecError("a 'margins' spec needs a top-level 'loop:' description (its margins are those of "
                            "loop.L), e.g. loop: {L: L}", f"{path}.kind")
        return loop["L"]

    def closed_loop(self, expr_text: str) -> str:
        return f"({expr_text})/(1 + ({expr_text}))"

    def requirements(self, item) -> list:
        out = []
        if "phase_margin_deg" in item.options:
            pm = item.options["phase_margin_deg"]
            out.append(Requirement("phase_margin_deg", pm, "deg", f"phase margin ≥ {pm:g}° at every gain crossover"))
        if "gain_margin_db" in item.options:
            gm = item.options["gain_margin_db"]
            out.append(Requirement("gain_margin_db", gm, "dB",
                                   f"gain margin ≥ {gm:g} dB both ways at every phase crossover"))
        return out

    def figure(self, requirement: str, value: float) -> str:
        if not np.isfinite(value):
            return "no gain crossover" if requirement == "phase_margin_deg" else "no phase crossover"
        if requirement == "phase_margin_deg":
            return f"phase margin {abs(value):.2f}°"
        side = "" if value >= 0 else " (a gain reduction: conditionally stable)"
        return f"gain margin {abs(value):.2f} dB{side}"

    def select(self, ss, f: np.ndarray, near_db: float, lv: float, spread_k: int) -> np.ndarray:
        """The samples in or near the diamond: every sample whose ``D`` (plus ``lv``) is below
        ``near_db``, and each member's local minima along frequency (as ``lower``) with
        :data:`NEIGHBOURS` samples either side. A Nichols curve slides along frequency as the
        design moves, so its passage near the critical point is held, not only its closest
        sample (measured on a PID loop: holding only the closest samples let successive passes
        of a local solve move the curve through the diamond between them)."""
        m = f + lv
        near = np.flatnonzero(m.ravel() < near_db)
        rows = super().select(ss, f, near_db, lv, spread_k)
        cols = rows % m.shape[1]
        shifts = np.arange(-NEIGHBOURS, NEIGHBOURS + 1)
        around = (rows - cols)[:, None] + np.clip(cols[:, None] + shifts[None, :], 0, m.shape[1] - 1)
        return np.union1d(near, around.ravel())

    def lowest_frequency(self, item) -> float:
        """The entry's lowest frequency, else the lowest of :data:`DEFAULT_OMEGA` (rad/s)."""
        return item.omega.min if item.omega is not None else DEFAULT_OMEGA[0]

    def exchange_points(self, channel: str, point: float) -> np.ndarray:
        """A crossing and :data:`CLUSTER` frequencies either side of it, :data:`CLUSTER_STEP`
        apart (relative): the crossing moves as the design does, and ``D`` has a kink at it (the
        ``|v|`` of a 0 dB crossing), so a lone sample at the old crossing holds the new one only
        to first order in the shift."""
        return float(point) * np.exp(CLUSTER_STEP * np.arange(-CLUSTER, CLUSTER + 1))

    def region(self, item) -> tuple:
        """``(GM dB, PM deg)`` of the NLP's exclusion diamond."""
        return item.options.get("gain_margin_db", REGION_GM_DB), item.options.get("phase_margin_deg", REGION_PM_DEG)

    def channels(self, item) -> list:
        omega = item.omega
        span = (omega.min, omega.max) if omega is not None else ()
        return [Channel("nichols", "frequency", span)]

    def member_margins(self, item, gm: np.ndarray, pm: np.ndarray) -> dict:
        """Per requirement, each member's margin from its crossing nearest the critical point.

        Parameters
        ----------
        item : SpecItem
        gm, pm : arrays
            Per member the gain margin (dB) and the phase margin (degrees) nearest 0
            (:func:`qftopt.verify.margins.member_margins`; ``inf`` without a crossing).

        Returns
        -------
        dict
            Requirement name → margins (dB or degrees), ``inf`` where there is no crossing.
        """
        values = {"gain_margin_db": np.abs(gm), "phase_margin_deg": np.abs(pm)}
        return {r.name: values[r.name] - r.limit for r in self.requirements(item)}

    def scaled(self, item, requirement: str, margin):
        """A requirement's margin in the NLP's units (dB): the diamond's ``D`` at that crossing."""
        gm, pm = self.region(item)
        return margin * (gm / pm) if requirement == "phase_margin_deg" else margin

    def nichols(self, item, re, im, ops: Arithmetic = NUMPY):
        """The smoothed diamond value ``D`` (dB) of ``L = re + j·im`` (module docstring).

        ``ops``: the :class:`~qftopt.kinds.response.Arithmetic` of the values (numpy's by
        default; a symbolic library's in the NLP).
        """
        gm, pm = self.region(item)
        psi = ops.atan2(-im, -re) * (180.0 / np.pi)
        v = 10.0 * ops.log10(re * re + im * im)
        return gm / pm * abs_below(psi, SMOOTHING * pm, ops) + abs_below(v, SMOOTHING * gm, ops) - gm

    def nichols_exact(self, item, value: np.ndarray) -> np.ndarray:
        """The unsmoothed ``D`` (dB) of complex values of ``L`` (``< 0``: inside the diamond)."""
        gm, pm = self.region(item)
        psi = np.degrees(np.angle(-value))
        with np.errstate(divide="ignore"):
            v = 20.0 * np.log10(np.abs(value))
        return gm * np.abs(psi) / pm + np.abs(v) - gm


MARGINS = Margins()
