"""Figures of the response specs: each step spec's family of responses with what it asks, and
each margins spec's exclusion region on the Nichols chart with the members' loops.

- :func:`step_family`: every member's exact unit step response (the checker's,
  :func:`qftopt.verify.responses.step_family`) with the envelopes, the overshoot and peak
  limits, the settling band from the settling time on and the 10 % / 90 % levels of the rise
  time.
- :func:`margins_chart`: the members' Nichols curves ``L(jω)`` near the critical point with the
  crossings the margins forbid (the cross through −180°, 0 dB) and the NLP's exclusion diamond
  (:mod:`qftopt.kinds.margins`), repeated every 360° the axis shows.
"""

from __future__ import annotations

import numpy as np

from qftopt.kinds import kind_of
from qftopt.kinds.step import ENVELOPE_KEYS, RISE_HIGH, RISE_LOW
from qftopt.spec.format import Spec
from qftopt.verify.responses import nichols_family, step_family as _step_family
from qftopt.views.plot import _colors, fixed_layout, plt
from qftopt.views.settings import nichols_phase

MAX_CURVES = 60
"""Members drawn at most per figure (the design members first)."""


def step_family(spec: Spec, item, design: dict, family, title: str = ""):
    """The unit step responses of ``family`` for one step spec, with its requirements.

    Returns
    -------
    fig, data : Figure, dict
        ``data``: ``t`` (s), ``y`` (members × times) and ``target`` (per member).
    """
    family = family.take(np.arange(min(len(family), MAX_CURVES)))
    t, y, target, horizon = _step_family(spec, item, spec.validate_design(design), family)
    kind, o = kind_of(item), item.options
    fig, ax = plt.subplots(figsize=(8, 5))
    for yi, c in zip(y, _colors(len(y))):
        ax.plot(t, yi, color=c, lw=1.0, alpha=0.8)
    ref, sg = kind.reference(target), kind.sign(target)
    level = float(np.median(target))
    r, s = float(np.median(ref)), float(np.median(sg))
    if "overshoot" in o:
        ax.axhline(level + s * o["overshoot"] * r, color="r", ls="--", lw=1.2,
                   label=f"overshoot limit ({100 * o['overshoot']:g} %)")
    if "peak" in o:
        for v in (o["peak"], -o["peak"]):
            ax.axhline(v, color="r", ls=":", lw=1.2, label="peak limit" if v > 0 else None)
    if "settling_time" in o:
        band = o["settling_band"] * r
        ax.fill_between([o["settling_time"], horizon], level - band, level + band, color="g", alpha=0.15,
                        label=f"settling band ±{100 * o['settling_band']:g} % from {o['settling_time']:g} s")
    if "rise_time" in o:
        for frac in (RISE_LOW, RISE_HIGH):
            ax.axhline(frac * level, color="0.5", ls="-.", lw=0.8)
        ax.plot([], [], color="0.5", ls="-.", lw=0.8, label=f"10 % and 90 % (rise time ≤ {o['rise_time']:g} s)")
    for key, color in zip(ENVELOPE_KEYS, ("r", "b")):
        if key in o:
            pts = np.asarray(o[key])
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=1.8, label=key.replace("_", " "))
    ax.set_xlim(0, horizon)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{item.expr_name}: response to a unit step")
    ax.set_title(title or f"{item.name}: step responses of {len(y)} members")
    ax.legend(loc="best", fontsize=8)
    fixed_layout(fig, left=0.8, right=0.2, bottom=0.6, top=0.4)
    return fig, {"t": t, "y": y, "target": target}


def margins_chart(spec: Spec, item, design: dict, family, title: str = "", omega: np.ndarray | None = None):
    """The members' Nichols curves with the margins' forbidden crossings and exclusion diamond.

    Returns
    -------
    fig, data : Figure, dict
        ``data``: ``phase_deg`` and ``mag_db`` (members × frequencies), ``diamond`` (GM dB, PM
        degrees).
    """
    family = family.take(np.arange(min(len(family), MAX_CURVES)))
    w = np.logspace(-3, 4, 1401) if omega is None else np.asarray(omega, dtype=float)
    L = nichols_family(spec, item, spec.validate_design(design), family, w)
    ph = np.vstack([nichols_phase(row) for row in L])
    with np.errstate(divide="ignore"):
        mg = 20.0 * np.log10(np.abs(L))
    kind = kind_of(item)
    gm, pm = kind.region(item)
    fig, ax = plt.subplots(figsize=(8, 6))
    for p, m, c in zip(ph, mg, _colors(len(ph))):
        ax.plot(p, m, color=c, lw=1.0, alpha=0.8)
    lo, hi = -360.0, 0.0
    near = (np.abs(mg) < 3 * max(gm, 6.0))
    if near.any():
        lo = min(lo, 180.0 * np.floor(np.nanmin(ph[near]) / 180.0))
        hi = max(hi, 180.0 * np.ceil(np.nanmax(ph[near]) / 180.0))
    for k in range(int(np.floor((lo + 180) / 360.0)), int(np.ceil((hi + 180) / 360.0)) + 1):
        c = -180.0 + 360.0 * k
        if not lo <= c <= hi:
            continue
        ax.fill([c - pm, c, c + pm, c], [0, gm, 0, -gm], color="r", alpha=0.15,
                label="NLP exclusion region" if k == 0 else None)
        asked = [r.name for r in kind.requirements(item)]
        if "phase_margin_deg" in asked:
            ax.plot([c - pm, c + pm], [0, 0], "r-", lw=2.0, label="forbidden gain crossovers" if k == 0 else None)
        if "gain_margin_db" in asked:
            ax.plot([c, c], [-gm, gm], "m-", lw=2.0, label="forbidden phase crossovers" if k == 0 else None)
    ax.set_xlim(lo, hi)
    ax.set_ylim(-3 * max(gm, 6.0), 3 * max(gm, 6.0))
    ax.set_xlabel("open-loop phase ∠L(jω) (deg)")
    ax.set_ylabel("open-loop magnitude |L(jω)| (dB)")
    ax.set_title(title or f"{item.name}: Nichols curves of {len(ph)} members and the margins' region")
    ax.legend(loc="lower left", fontsize=8)
    fixed_layout(fig, left=0.8, right=0.2, bottom=0.6, top=0.4)
    return fig, {"phase_deg": ph, "mag_db": mg, "diamond": (gm, pm)}


DRAW = {"steps": step_family, "nichols": margins_chart}
"""A response kind's view (:attr:`qftopt.kinds.response.ResponseKind.view`) → its figure."""


def response_figures(spec: Spec, design: dict, family, name: str = "") -> dict:
    """File stem → figure for every response spec at one design (the report's extra figures)."""
    out = {}
    for item in spec.responses:
        stem = f"{item.name}_{name}" if name else item.name
        draw = DRAW[kind_of(item).view]
        out[stem] = draw(spec, item, design, family, f"{name}: {item.name}" if name else "")[0]
    return out
