"""The ``step`` kind: requirements on the unit step response of a closed-loop expression.

::

    - {name: step, kind: step, expr: T, overshoot: 0.15, settling_time: 2.5, settling_band: 0.02,
       rise_time: 1.0, horizon: 6}
    - {name: dist, kind: step, expr: SP, peak: 0.05, settling_time: 3, settling_band: 0.01, final: 0}
    - {name: env, kind: step, expr: T, upper_envelope: [[0, 1.2], [2, 1.05], [6, 1.02]],
       lower_envelope: [[1, 0.8], [2, 0.95], [6, 0.98]]}

``y(t)`` is the member's response to a unit step at ``t = 0`` (from rest), judged on
``[0, horizon]`` s. Its *target* is ``final`` when given, else the member's own final value
``f(0)``; the *reference* of the fractions is ``|target|``, or 1 (the unit step) when the
target is 0. With ``σ`` the target's sign (+1 for 0):

- ``overshoot: a`` (a fraction): ``σ·(y(t) − target) ≤ a·reference``;
- ``peak: p``: ``|y(t)| ≤ p``;
- ``settling_time: Ts`` with ``settling_band: b`` (a fraction, default 0.02):
  ``|y(t) − target| ≤ b·reference`` for every ``t ≥ Ts``;
- ``rise_time: tr`` (10–90 %): ``t90 − t10 ≤ tr``, with ``t10``/``t90`` the first times
  ``σ·y`` reaches 10 %/90 % of ``|target|``;
- ``final: v``: the member's final value ``f(0)`` is ``v``;
- ``upper_envelope`` / ``lower_envelope``: ``[[t, value], ...]`` with increasing times,
  linear in between: ``y(t) ≤ upper(t)`` / ``y(t) ≥ lower(t)`` from its first time to its last.

Every margin is a value of the response (per unit step): how far ``y`` stays inside (for the
rise time: ``max σ·y`` up to ``t10 + tr`` minus 90 % of ``|target|``); the checker's tolerance
for them is ``check.tolerance_step``.

**The NLP's channels** sample each requirement at (member, time) points, each a smooth
function ``≥ 0`` whose holding at every time implies the requirement: ``|a|`` smoothed from
above within ``ε`` of 0 (:func:`~qftopt.kinds.response.abs_above`) and ``max(a, b)`` as
``(a + b)/2 + |a − b|/2`` with ``|a − b|`` smoothed from below
(:func:`~qftopt.kinds.response.abs_below`) keep every channel at most the requirement's
margin, and equal to it beyond ``ε``. The rise time, which no single time
judges, is asked as *after 10 % the response is at 90 % one rise time later*:
``max(0.1·|target| − σ·y(t), σ·y(t + tr) − 0.9·|target|) ≥ 0`` for every ``t``. At ``t = t10``
that is the rise time itself; later it also asks the response not to fall back below 90 %
after ``t10 + tr`` (a sufficient condition, stronger than the rise time only for a response
that dips below 90 % after reaching it).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from qftopt.errors import SpecError, typename
from qftopt.kinds.base import read_number
from qftopt.kinds.response import NUMPY, Arithmetic, Channel, Requirement, ResponseKind, abs_above, abs_below

DEFAULT_BAND = 0.02
"""Settling band (fraction of the reference) when ``settling_time`` is given alone."""

RISE_LOW, RISE_HIGH = 0.1, 0.9
"""The rise time runs from the first time at 10 % of the target to the first at 90 %."""

SMOOTHING = 1e-4
"""The channels' smoothing ``ε``, as a fraction of the reference."""

PERCENT = 100.0
"""A channel's NLP value is its margin in percent of the reference."""

HORIZON_FACTORS = {"settling_time": 2.0, "rise_time": 5.0}
"""Without ``horizon``: twice the settling time, five rise times, or the envelopes' last time,
whichever is longest (without any of these the checker takes it from the closed-loop poles)."""

ENVELOPE_KEYS = ("upper_envelope", "lower_envelope")
REQUIREMENT_KEYS = ("overshoot", "peak", "settling_time", "rise_time", "final") + ENVELOPE_KEYS


class Step(ResponseKind):
    """Unit step response requirements on a closed-loop expression (see the module docstring)."""

    name = "step"
    frame_keys = ("expr",)
    view = "steps"
    option_keys = ("overshoot", "settling_time", "settling_band", "rise_time", "horizon", "peak", "final",
                   "upper_envelope", "lower_envelope")
    meaning = "the unit step response: overshoot, peak, settling, 10–90 % rise time, final value, envelopes"
    unit_scale = PERCENT

    @property
    def required_keys(self) -> tuple:
        return ("expr",)

    def read_options(self, item: Mapping, path: str) -> dict:
        out: dict = {}
        if "overshoot" in item:
            out["overshoot"] = read_number(item["overshoot"], f"{path}.overshoot", 0.0, 10.0)
        if "peak" in item:
            out["peak"] = read_number(item["peak"], f"{path}.peak", 1e-12)
        if "final" in item:
            out["final"] = read_number(item["final"], f"{path}.final", -1e12, 1e12)
        for key in ("settling_time", "rise_time", "horizon"):
            if key in item:
                out[key] = read_number(item[key], f"{path}.{key}", 1e-12, 1e12, "s")
        if "settling_band" in item:
            if "settling_time" not in item:
                raise SpecError("settling_band needs settling_time (s)", f"{path}.settling_band")
            out["settling_band"] = read_number(item["settling_band"], f"{path}.settling_band", 1e-9, 1.0)
        elif "settling_time" in out:
            out["settling_band"] = DEFAULT_BAND
        for key in ENVELOPE_KEYS:
            if key in item:
                out[key] = _envelope(item[key], f"{path}.{key}")
        if not any(key in out for key in REQUIREMENT_KEYS):
            raise SpecError(f"a 'step' spec asks at least one of {', '.join(REQUIREMENT_KEYS)}", path)
        horizon = out.get("horizon")
        if horizon is not None:
            for key in ("settling_time", "rise_time"):
                if key in out and out[key] >= horizon:
                    raise SpecError(f"{key} {out[key]:g} s is not within the horizon {horizon:g} s", f"{path}.{key}")
            for key in ENVELOPE_KEYS:
                if key in out and out[key][0][0] >= horizon:
                    raise SpecError(f"the envelope starts at {out[key][0][0]:g} s, after the horizon {horizon:g} s",
                                    f"{path}.{key}")
        return out

    def requirements(self, item) -> list:
        o = item.options
        out = []
        if "overshoot" in o:
            out.append(Requirement("overshoot", o["overshoot"], "", f"overshoot ≤ {100 * o['overshoot']:g} %"))
        if "peak" in o:
            out.append(Requirement("peak", o["peak"], "", f"peak |y| ≤ {o['peak']:g}"))
        if "settling_time" in o:
            out.append(Requirement("settling_time", o["settling_time"], "s",
                                   f"within {100 * o['settling_band']:g} % from {o['settling_time']:g} s on"))
        if "rise_time" in o:
            out.append(Requirement("rise_time", o["rise_time"], "s", f"10–90 % rise time ≤ {o['rise_time']:g} s"))
        if "final" in o:
            out.append(Requirement("final", o["final"], "", f"final value {o['final']:g}"))
        for key in ENVELOPE_KEYS:
            if key in o:
                side = "≤ upper" if key == "upper_envelope" else "≥ lower"
                out.append(Requirement(key, float(o[key][0][1]), "", f"y {side} envelope from {o[key][0][0]:g} s to "
                                       f"{o[key][-1][0]:g} s"))
        return out

    def figure(self, requirement: str, value: float) -> str:
        if requirement == "overshoot":
            return f"overshoot {100 * value:.2f} %"
        if requirement == "settling_time":
            return f"settles at {value:.4g} s" if np.isfinite(value) else "not settled by the horizon"
        if requirement == "rise_time":
            return f"rise time {value:.4g} s" if np.isfinite(value) else "never rises to 90 %"
        if requirement == "peak":
            return f"peak |y| {value:.4g}"
        if requirement == "final":
            return f"final value {value:.6g}"
        return f"y = {value:.4g} at the envelope's worst point"

    def lowest_frequency(self, item) -> float | None:
        """One over the horizon (rad/s), ``None`` without one (:meth:`horizon`)."""
        h = self.horizon(item)
        return 1.0 / h if h else None

    def horizon(self, item) -> float | None:
        """The horizon (s): the entry's, or the longest time its keys reach; ``None`` without any."""
        o = item.options
        if "horizon" in o:
            return o["horizon"]
        reach = [HORIZON_FACTORS[k] * o[k] for k in HORIZON_FACTORS if k in o]
        reach += [o[k][-1][0] for k in ENVELOPE_KEYS if k in o]
        return max(reach) if reach else None

    def channels(self, item, horizon: float | None = None) -> list:
        o = item.options
        h = horizon if horizon is not None else self.horizon(item)
        out = []
        if "overshoot" in o:
            out.append(Channel("overshoot", "time", (0.0, h)))
        if "peak" in o:
            out.append(Channel("peak", "time", (0.0, h)))
        if "settling_time" in o:
            out.append(Channel("settling", "time", (o["settling_time"], h)))
        if "rise_time" in o:
            out.append(Channel("rise", "time", (0.0, max(h - o["rise_time"], 0.0))))
        if "final" in o:
            out.append(Channel("final", "time", (0.0, 0.0)))
        for key in ENVELOPE_KEYS:
            if key in o:
                out.append(Channel(key, "time", (o[key][0][0], min(o[key][-1][0], h))))
        return out

    # -- the target and the reference --------------------------------------------------------------

    def target(self, item, final_value):
        """The value the response should settle to: ``final``, else the member's final value."""
        return item.options["final"] if "final" in item.options else final_value

    @staticmethod
    def reference(target) -> np.ndarray:
        """``|target|``, or 1 (the unit step) where the target is 0."""
        t = np.abs(np.asarray(target, dtype=float))
        return np.where(t > 0, t, 1.0)

    @staticmethod
    def sign(target) -> np.ndarray:
        """The target's sign (+1 for 0)."""
        return np.where(np.asarray(target, dtype=float) < 0, -1.0, 1.0)

    def envelope(self, item, key: str, t: np.ndarray) -> np.ndarray:
        """An envelope's value at times ``t`` (``nan`` outside its span)."""
        pts = np.asarray(item.options[key], dtype=float)
        t = np.asarray(t, dtype=float)
        val = np.interp(t, pts[:, 0], pts[:, 1])
        return np.where((t >= pts[0, 0]) & (t <= pts[-1, 0]), val, np.nan)

    # -- the checker's pointwise margins -----------------------------------------------------------

    def pointwise(self, item, requirement: str, t: np.ndarray, y: np.ndarray, target: np.ndarray) -> np.ndarray:
        """A requirement's margin at each time (``inf`` where it does not apply), members × times.

        For every requirement but ``rise_time`` and ``final``, the member's margin is the
        minimum over times of this.
        """
        o = item.options
        target = np.asarray(target, dtype=float)[:, None]
        ref, sg = self.reference(target), self.sign(target)
        t = np.asarray(t, dtype=float)[None, :]
        if requirement == "overshoot":
            return o["overshoot"] * ref - sg * (y - target)
        if requirement == "peak":
            return o["peak"] - np.abs(y)
        if requirement == "settling_time":
            m = o["settling_band"] * ref - np.abs(y - target)
            return np.where(t >= o["settling_time"], m, np.inf)
        if requirement in ENVELOPE_KEYS:
            env = self.envelope(item, requirement, t[0])[None, :]
            m = env - y if requirement == "upper_envelope" else y - env
            return np.where(np.isnan(env), np.inf, m)
        raise ValueError(f"{requirement} has no pointwise margin")

    # -- the NLP's channels ------------------------------------------------------------------------

    def channel_value(self, item, channel: str, y, y_later, final_value, envelope, sign, ops: Arithmetic = NUMPY):
        """A channel's NLP value (percent of the reference) at one sample; generic arithmetic.

        Parameters
        ----------
        item : SpecItem
        channel : str
        y : value of the response at the sample's time
        y_later : the response one rise time later (the ``rise`` channel only)
        final_value : the member's final value ``f(0)``
        envelope : the envelope's value at the sample's time (envelope channels)
        sign : float
            The target's sign at the design the samples were made at (:meth:`sign`; the
            member's final value keeps its sign near it).
        ops : Arithmetic
            The arithmetic of the values (numpy's by default, a symbolic library's in the NLP).
        """
        o = item.options
        target = o["final"] if "final" in o else final_value
        if "final" in o:
            ref = float(self.reference(o["final"]))
        else:
            ref = sign * final_value
        eps = SMOOTHING * (ref if "final" in o else 1.0)
        if channel == "overshoot":
            m = o["overshoot"] * ref - sign * (y - target)
        elif channel == "peak":
            m = o["peak"] - abs_above(y, SMOOTHING * o["peak"], ops)
        elif channel == "settling":
            d = y - target
            m = o["settling_band"] * ref - abs_above(d, eps, ops)
        elif channel == "rise":
            high = sign * target
            a = RISE_LOW * high - sign * y
            b = sign * y_later - RISE_HIGH * high
            m = 0.5 * (a + b) + 0.5 * abs_below(a - b, eps, ops)
        elif channel == "final":
            tol = SMOOTHING * ref
            d = final_value - o["final"]
            m = tol - abs_above(d, 0.1 * tol, ops)
        elif channel == "upper_envelope":
            m = envelope - y
        elif channel == "lower_envelope":
            m = y - envelope
        else:
            raise ValueError(f"unknown channel {channel!r}")
        return PERCENT * m


def _envelope(value, path: str) -> tuple:
    """A piecewise-linear envelope ``[[t, value], ...]``: at least two points, times increasing, ≥ 0."""
    if not isinstance(value, list) or len(value) < 2:
        raise SpecError(f"expected a list of at least two [time, value] pairs, got {typename(value)}", path)
    out = []
    for i, pair in enumerate(value):
        if not isinstance(pair, list) or len(pair) != 2:
            raise SpecError(f"expected a [time (s), value] pair, got {typename(pair)}", f"{path}[{i}]")
        t = read_number(pair[0], f"{path}[{i}][0]", 0.0, 1e12, "s")
        v = read_number(pair[1], f"{path}[{i}][1]", -1e12, 1e12)
        if out and t <= out[-1][0]:
            raise SpecError(f"times must increase: {t:g} s after {out[-1][0]:g} s", f"{path}[{i}][0]")
        out.append((t, v))
    return tuple(out)


STEP = Step()
