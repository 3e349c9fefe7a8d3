"""The checker on a sampled loop: discrete closed-loop poles, the discrete Nyquist count, margins.

A sampled spec's closed-loop functions are rational in ``w = (2/T)(z − 1)/(z + 1)``
(:mod:`qftopt.spec.sampled`): a closed-loop pole ``w`` is the discrete pole
``z = (1 + wT/2)/(1 − wT/2)``, inside the unit circle exactly when ``Re w < 0``.

- **Poles.** Every member's closed-loop poles are those of its functions' w-plane forms
  (:attr:`~qftopt.spec.sampled.SampledLoop.characteristic`, common factors cancelled exactly);
  a member is stable when every ``|z| < 1`` (``Re w`` below ``−AXIS_RTOL·max(|w|, 1)``).
- **The discrete Nyquist count** cross-checks them from the frequency response alone: along
  the upper unit circle ``z = e^{jωT}``, ``0 < ω < π/T``, the phase change ``Δ`` of ``1 + L`` (the
  rewritten ``loop.L``, evaluated directly) gives the zeros of ``1 + L`` outside the unit circle,
  ``Z = P − (2Δ/π − k)/2``, with ``P`` the poles of ``L`` outside it and ``k`` its poles at
  ``z = 1``; ``1 + L`` ends at ``z = −1``, a real value. The count must say *unstable* exactly
  for the members the poles call unstable, or the disagreement is reported.
- **Margins** of ``L`` from its w-plane form, the frequencies mapped back to ``ω``.
"""

from __future__ import annotations

import numpy as np

from qftopt.evaluate.hold import unwarp
from qftopt.evaluate.response import frequency_response, transfer_functions
from qftopt.spec.members import Family
from dataclasses import dataclass

from qftopt.verify.stability import AXIS_RTOL, StabilityResult, _phase_change

SWEEP_PPD = 20
"""Points per decade of the discrete Nyquist sweep (steps of π/4 or more are subdivided)."""

TOP_GAP = 1e-9
"""The sweep ends at ``(1 − TOP_GAP)·π/T``; ``z = −1`` itself closes it."""


@dataclass
class SampledStability(StabilityResult):
    """:class:`~qftopt.verify.stability.StabilityResult` of a sampled loop.

    The fields that speak of poles in ``1/s`` read each discrete pole ``z`` as its continuous
    equivalent ``s = ln(z)/T`` (:func:`continuous_equivalent`): ``stability_degree`` is
    ``−ln(max |z|)/T``, the decay rate of the slowest discrete mode; ``least_damped`` and the
    ``warnings`` give the damping ratio and natural frequency of ``s``. ``max_real_pole`` is in
    the w-plane, as the optimizer's rows keep it.

    Attributes
    ----------
    max_pole_radius : float
        The largest closed-loop ``|z|`` over every member (``< 1``: stable).
    """

    max_pole_radius: float = 0.0


def continuous_equivalent(poles_w: np.ndarray, T: float) -> np.ndarray:
    """``s = ln(z)/T = (2/T)·artanh(wT/2)`` of w-plane roots (``z = 0``, ``w = −2/T``, gives
    ``−inf``; ``nan`` stays ``nan``)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return (2.0 / T) * np.arctanh(np.asarray(poles_w, dtype=complex) * (T / 2.0))


def forms(spec, family: Family, design: dict, nodes: dict | None = None) -> dict:
    """The w-plane forms of the closed-loop functions (:attr:`SampledLoop.characteristic`)."""
    nodes = spec.sampled.characteristic if nodes is None else nodes
    names = {item.expr_name for item in spec.specs if item.expr is not None}
    chosen = {k: v for k, v in nodes.items() if k in names}
    return transfer_functions(spec, family, design, chosen, plane="w", rational_only=False)  # measured: None


def z_radius(poles_w: np.ndarray, T: float) -> np.ndarray:
    """``|z|`` of w-plane roots (``nan`` stays ``nan``)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs((1.0 + poles_w * (T / 2.0)) / (1.0 - poles_w * (T / 2.0)))


def check_stability(spec, family: Family, design: dict, describe, tfs: dict | None = None) -> SampledStability:
    """Closed-loop stability of every member of a sampled loop (the discrete poles, cross-checked).

    Parameters
    ----------
    describe : callable
        ``describe(i)``: member ``i`` as a dict for the report.
    tfs : dict, optional
        The w-plane forms of :func:`forms` if already computed.
    """
    n = len(family)
    T = spec.sampled.sampling_time
    if spec.measured:
        return _measured(spec, family, design, describe)
    tfs = forms(spec, family, design) if tfs is None else tfs
    result = SampledStability(stable=True, functions=list(tfs), members_checked=n,
                              method="discrete poles (|z| < 1)")
    bad = np.zeros(n, dtype=bool)
    radius = np.full(n, 0.0)
    for name, tf in tfs.items():
        poles = tf.poles
        re = np.where(np.isnan(poles), -np.inf, poles.real)
        max_re = re.max(axis=1) if poles.shape[1] else np.full(n, -np.inf)
        marginal = (np.abs(poles.real) <= AXIS_RTOL * np.maximum(np.abs(poles), 1.0)).any(axis=1)
        unstable = (max_re >= 0) | marginal
        r = np.nanmax(np.where(np.isnan(poles), 0.0, z_radius(poles, T)), axis=1) if poles.shape[1] else radius
        radius = np.maximum(radius, r)
        result.max_real_pole = max(result.max_real_pole, float(np.max(max_re)) if n else -np.inf)
        for i in np.flatnonzero(unstable & ~bad)[: 10 - len(result.unstable_members)]:
            result.unstable_members.append({"member": describe(int(i)), "function": name,
                                            "max_real_pole": float(max_re[i]), "max_pole_radius_z": float(r[i])})
        bad |= unstable
    result.max_pole_radius = float(radius.max()) if n else 0.0
    _damping(spec, tfs, describe, result, bad)
    if "L" in spec.loop:
        counted = nyquist_unstable(spec, family, design, result, describe)
        differ = np.flatnonzero(counted != bad)
        if len(differ):
            result.nyquist_agrees = False
            for i in differ[:10]:
                result.disagreements.append({"member": describe(int(i)), "function": "1 + L (discrete Nyquist)",
                                             "unstable_by_poles": bool(bad[i]), "unstable_by_count": bool(counted[i])})
    else:
        result.nyquist_skipped = n
    result.unstable_count = int(bad.sum())
    result.stable = not bad.any()
    return result


def _damping(spec, tfs: dict, describe, result: SampledStability, unstable: np.ndarray) -> None:
    """The stability degree, the least damped pole and the damping warnings of the continuous
    equivalents of the discrete poles (:class:`SampledStability`)."""
    from types import SimpleNamespace

    from qftopt.spec.format import stability_degree
    from qftopt.verify.stability import _damping_warnings

    T = spec.sampled.sampling_time
    result.degree_asked = stability_degree(spec)
    radius = result.max_pole_radius
    result.stability_degree = float(-np.log(radius) / T) if radius > 0 else float("inf")
    equivalent = {name: SimpleNamespace(poles=continuous_equivalent(tf.poles, T)) for name, tf in tfs.items()}
    _damping_warnings(equivalent, describe, result, unstable)


def _measured(spec, family: Family, design: dict, describe) -> SampledStability:
    """A loop through measured data: the discrete Nyquist count on the measured frequencies
    (:func:`qftopt.verify.stability._nyquist_measured`, the rational part in ``w``: the poles of
    ``L`` outside the unit circle are its right-half-plane poles in ``w``)."""
    from qftopt.errors import SpecError
    from qftopt.verify.stability import _nyquist_measured

    if "L" not in spec.loop:
        raise SpecError("a sampled loop through measured data has no pole list: give loop.L, whose discrete Nyquist "
                        "count decides stability", "loop", file=spec.file)
    n = len(family)
    result = SampledStability(stable=True, functions=["1 + L"], members_checked=n,
                              method="nyquist", max_pole_radius=float("nan"))
    bad = _nyquist_measured(spec, family, design, describe, result, spec.measured_in(spec.loop["L"]))
    result.unstable_count = int(bad.sum())
    result.stable = not bad.any()
    return result


def nyquist_unstable(spec, family: Family, design: dict, result: StabilityResult, describe) -> np.ndarray:
    """Per member, whether ``1 + L`` has a zero on or outside the unit circle, by the discrete
    Nyquist count (see the module docstring)."""
    n = len(family)
    T = spec.sampled.sampling_time
    node = {"L": spec.loop["L"]}
    tf = transfer_functions(spec, family, design, node, plane="w")["L"]
    poles, zeros = tf.poles, tf.zeros
    k = np.maximum((poles == 0).sum(axis=1) - (zeros == 0).sum(axis=1), 0)
    p_out = (np.nan_to_num(poles.real, nan=-1.0) > 0).sum(axis=1)
    mags = np.abs(np.concatenate([zeros, poles], axis=1))
    mags = mags[np.isfinite(mags) & (mags > 0)]
    nyquist = np.pi / T
    low = unwarp(1e-3 * float(mags.min()), T) if mags.size else 1e-3 * nyquist
    low = min(low, 1e-3 * nyquist)
    top = nyquist * (1.0 - TOP_GAP)
    omega = np.logspace(np.log10(low), np.log10(top), int(np.log10(top / low) * SWEEP_PPD) + 1)
    omega = np.union1d(omega, np.linspace(low, top, 64))   # near π/T the phase turns on a linear scale
    f = 1.0 + frequency_response(spec, family, design, node, omega)["L"]

    def evaluate(rows, w):
        return 1.0 + frequency_response(spec, family.take(rows), design, node, w)["L"]

    order = (~np.isnan(poles)).sum(axis=1) - (~np.isnan(zeros)).sum(axis=1)
    end = 1.0 + np.where(order == 0, tf.k, 0.0)                      # 1 + L at z = −1 (w = ∞)
    delta = _phase_change(evaluate, omega, f) + np.angle(end / f[:, -1])
    value = (2 * delta / np.pi - k) / 2
    count = np.round(value).astype(int)
    for i in np.flatnonzero(np.abs(value - count) > 0.2)[:10]:
        result.nyquist_agrees = False
        result.disagreements.append({"member": describe(int(i)), "function": "1 + L (discrete Nyquist)",
                                     "count_not_integer": float(value[i])})
    touching = np.abs(f).min(axis=1) <= 1e-12
    return (p_out - count != 0) | touching


def margins(spec, family: Family, design: dict, describe):
    """Worst gain and phase margins of the sampled ``L`` (frequencies in rad/s, below π/T);
    ``None`` for a loop through measured data."""
    from dataclasses import replace

    from qftopt.verify.margins import loop_margins

    T = spec.sampled.sampling_time
    tf = transfer_functions(spec, family, design, {"L": spec.loop["L"]}, plane="w", rational_only=False)["L"]
    if tf is None:
        return None   # measured data: no margins from an exact form
    out = loop_margins(tf, spec.loop_text["L"], describe)
    back = {key: (None if getattr(out, key) is None else float(unwarp(getattr(out, key), T)))
            for key in ("gain_margin_omega", "phase_margin_omega")}
    return replace(out, **back)

