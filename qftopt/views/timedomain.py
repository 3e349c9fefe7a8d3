"""Step responses of the linear family (python-control) and their figures of merit.

- Reference step through the prefilter, ``F·T``: 90 % rise time (first time the output
  reaches 90 % of its final value) and overshoot (peak above the final value, % of it),
  against the step responses of the tracking bounds ``T_L`` (slowest allowed) and ``T_U``
  (fastest): those of a ``spread`` spec, or the bounds of an upper and a lower spec on one
  expression (a ``tracking`` spec, whose prefilter is part of the expression).
- Unit disturbance step through the disturbance function: the settling time, after which
  ``|y(t)|`` stays below 2 % of its peak.

The transfer functions are the exact zero/pole/gain forms of :mod:`qftopt.expressions.zpk` (common
factors cancelled), converted to :class:`control.TransferFunction`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from qftopt.spec import members as mem
from qftopt.spec.members import Family
from qftopt.evaluate.response import STEP_PADE_ORDER, transfer_functions
from qftopt.spec.format import ParameterKind, Spec
from qftopt.views.settings import ViewSettings, resolve

SETTLE_FRACTION = 0.02
"""Fraction of the peak the disturbance error must stay below."""



def tf_from_zpk(k: float, zeros: np.ndarray, poles: np.ndarray) -> control.TransferFunction:
    """A python-control transfer function from gain, zeros and poles (conjugate pairs → real)."""
    num = np.real_if_close(k * np.atleast_1d(np.poly(zeros)), tol=1e6).real
    den = np.real_if_close(np.atleast_1d(np.poly(poles)), tol=1e6).real
    return control.TransferFunction(num, den)


def step(sys: control.TransferFunction, t: np.ndarray) -> np.ndarray:
    """Unit step response on the time grid ``t`` (s)."""
    return np.asarray(control.step_response(sys, T=t).outputs, dtype=float).reshape(-1)


STEP_BATCH = 16
"""Members simulated together as one block-diagonal system by :func:`steps`."""


def steps(systems: list, t: np.ndarray) -> np.ndarray:
    """Unit step responses of SISO systems on the time grid ``t``, shape ``(len(systems), len(t))``.

    :data:`STEP_BATCH` at a time are one block-diagonal state-space system (``control.append``)
    with a unit step on every input: the blocks are decoupled, so output ``i`` is the step
    response of system ``i``, and python-control discretizes and steps through time once per
    batch instead of once per member (33 disturbance responses of ``specs/paper.yaml``:
    0.09-0.18 s instead of 0.45-0.53 s, equal to 1.4e-13 of their peak).
    """
    out = np.empty((len(systems), len(t)))
    for a in range(0, len(systems), STEP_BATCH):
        part = systems[a:a + STEP_BATCH]
        block = control.append(*[control.ss(sys) for sys in part])
        resp = control.forced_response(block, T=t, U=np.ones((len(part), len(t))))
        out[a:a + len(part)] = np.asarray(resp.outputs, dtype=float).reshape(len(part), len(t))
    return out


def rise_time(t: np.ndarray, y: np.ndarray, final: float, level: float = 0.9) -> float:
    """First time (s) the response reaches ``level·final`` (linear interpolation); nan if never."""
    target = level * final
    above = np.nonzero((y - target) * np.sign(final) >= 0)[0]
    if len(above) == 0:
        return float("nan")
    i = above[0]
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (target - y[i - 1]) * (t[i] - t[i - 1]) / (y[i] - y[i - 1]))


def overshoot(y: np.ndarray, final: float) -> float:
    """Peak above the final value, % of the final value (0 if none)."""
    return float(max(0.0, (np.max(y * np.sign(final)) - abs(final)) / abs(final) * 100.0))


def settling_time(t: np.ndarray, y: np.ndarray, fraction: float = SETTLE_FRACTION) -> float:
    """Time (s) after which ``|y|`` stays below ``fraction`` of its peak ``max|y|`` (for a response
    that returns to zero); interpolated at the last crossing."""
    a = np.abs(y)
    limit = fraction * a.max()
    over = np.nonzero(a > limit)[0]
    if len(over) == 0:
        return float(t[0])
    i = over[-1]
    if i == len(t) - 1:
        return float("inf")
    return float(t[i] + (a[i] - limit) * (t[i + 1] - t[i]) / (a[i] - a[i + 1]))


@dataclass
class StepFigures:
    """Step responses of the family and their figures of merit.

    Attributes
    ----------
    t : numpy.ndarray
        Time grid, s.
    family : Family
    reference : numpy.ndarray or None
        Reference unit-step responses through the prefilter, (members, len(t)), output per
        unit reference.
    disturbance : numpy.ndarray or None
        Unit disturbance step responses, (members, len(t)), output per unit disturbance.
    y_lower, y_upper : numpy.ndarray or None
        Step responses of ``T_L`` and ``T_U``.
    rise_time, overshoot_pct, settling_time, peak : numpy.ndarray
        Per member (s, %, s, output per unit disturbance); nan where not computed.
    bounds : dict
        ``rise_time_lower``/``rise_time_upper`` (s) and ``overshoot_upper`` (%) of the tracking bounds.
    units : dict
        ``output`` and ``disturbance``: the units of the output and of the disturbance input
        (``""`` when the spec's views do not say).
    """

    t: np.ndarray
    family: Family = field(repr=False)
    reference: np.ndarray | None
    disturbance: np.ndarray | None
    y_lower: np.ndarray | None
    y_upper: np.ndarray | None
    rise_time: np.ndarray
    overshoot_pct: np.ndarray
    settling_time: np.ndarray
    peak: np.ndarray
    bounds: dict
    units: dict = field(default_factory=dict)

    def summary(self, spec: Spec) -> dict:
        """Worst member and value of each figure, as plain data (JSON)."""
        keys = spec.uncertain + [p.name for p in spec.parameters.values() if p.kind is ParameterKind.DERIVED]

        def describe(i: int) -> dict:
            out = self.family.member(i, keys)
            out["origin"] = str(self.family.origin[i])
            return out

        out: dict = {"members": len(self.family), "bounds": dict(self.bounds)}

        def worst(name, values, unit, pick=np.nanargmax):
            if np.all(np.isnan(values)):
                return
            i = int(pick(values))
            out[name] = {"value": float(values[i]), "unit": unit, "member": describe(i),
                         "min": float(np.nanmin(values)), "max": float(np.nanmax(values))}

        worst("rise_time_90", self.rise_time, "s")
        worst("overshoot", self.overshoot_pct, "%")
        worst("disturbance_settling_2pct", self.settling_time, "s")
        worst("disturbance_peak", self.peak, per_unit(self.units.get("output", ""), self.units.get("disturbance", "")))
        if self.reference is not None and self.y_lower is not None:
            above = float(np.max(self.reference - self.y_upper[None, :]))
            below = float(np.max(self.y_lower[None, :] - self.reference))
            out_unit = self.units.get("output", "")
            out["envelope_excursion"] = {"above_upper": above, "below_lower": below,
                                         "unit": per_unit(out_unit, out_unit)}
        return out


def per_unit(numerator: str, denominator: str) -> str:
    """``"m/N"``; ``"m"`` without a denominator unit, ``"1/N"`` without a numerator unit."""
    if not denominator:
        return numerator
    return f"{numerator or '1'}/{denominator}"


def _horizon(poles_list: list) -> float:
    slow = min((np.min(np.abs(p.real)) for p in poles_list if len(p)), default=1.0)
    return float(np.clip(8.0 / max(slow, 1e-3), 2.0, 30.0))


def step_figures(spec: Spec, design: dict, prefilter=None, settings: ViewSettings | None = None,
                 family: Family | None = None, t: np.ndarray | None = None, points: int = 2001) -> StepFigures:
    """Reference and disturbance unit-step responses of every member, and their figures.

    Parameters
    ----------
    spec : Spec
    design : dict
    prefilter : Prefilter, optional
        Applied to the reference step (default: none, i.e. ``F = 1``).
    settings : ViewSettings, optional
    family : Family, optional
        Default: the design members plus ``settings.time_random`` random members.
    t : array, optional
        Time grid, s (default: ``points`` points up to 8 slowest time constants).
    """
    st = resolve(spec, settings)
    design = spec.validate_design(design)
    if family is None:
        family = mem.design_members(spec)
        rnd = mem.random_members(spec, st.time_random, st.seed + 1)
        if rnd is not None:
            family = mem.concat([family, rnd])
    nodes = {k: st.nodes[k] for k in ("reference", "disturbance") if k in st.nodes}
    tfs = transfer_functions(spec, family, design, nodes, pade_order=STEP_PADE_ORDER if spec.delayed else None)
    n = len(family)
    if t is None:
        t = np.linspace(0.0, _horizon([tf.member(i)[2] for tf in tfs.values() for i in range(n)]), points)
    nan = np.full(n, np.nan)
    rise, ovs, sett, peak = nan.copy(), nan.copy(), nan.copy(), nan.copy()
    ref = dist = y_lo = y_up = None
    bounds: dict = {}
    if "reference" in tfs:
        f_sys = control.TransferFunction(prefilter.num, prefilter.den) if prefilter is not None else 1
        systems = [f_sys * tf_from_zpk(*tfs["reference"].member(i)) for i in range(n)]
        ref = steps(systems, t)
        for i, sys in enumerate(systems):
            final = float(np.real(control.dcgain(sys)))
            rise[i], ovs[i] = rise_time(t, ref[i], final), overshoot(ref[i], final)
        if "tracking_bounds" in st.nodes:
            upper, lower = st.nodes["tracking_bounds"]
            bt = transfer_functions(spec, mem.nominal(spec), design, {"U": upper, "L": lower})
            up, lo = tf_from_zpk(*bt["U"].member(0)), tf_from_zpk(*bt["L"].member(0))
            y_up, y_lo = step(up, t), step(lo, t)
            bounds = {"rise_time_upper": rise_time(t, y_up, float(control.dcgain(up))),
                      "rise_time_lower": rise_time(t, y_lo, float(control.dcgain(lo))),
                      "overshoot_upper": overshoot(y_up, float(control.dcgain(up)))}
    if "disturbance" in tfs:
        dist = steps([tf_from_zpk(*tfs["disturbance"].member(i)) for i in range(n)], t)
        for i in range(n):
            sett[i], peak[i] = settling_time(t, dist[i]), np.max(np.abs(dist[i]))
    units = {"output": st.output_unit or "", "disturbance": st.disturbance_unit or ""}
    return StepFigures(t, family, ref, dist, y_lo, y_up, rise, ovs, sett, peak, bounds, units)
