"""The ``views:`` section of a spec: how the QFT views (bounds, prefilter, steps) see the loop.

The spec says *what* must hold; the views also need to know *how the loop is built*: which
block is the controller shaped on the Nichols chart, which expression is the plant it drives,
and which loop is closed first (an inner loop). :func:`view_settings` reads the section and
fills every key it does not give from the spec itself:

- ``controller``, ``plant``: the ``loop:`` description's ``C`` and ``P``;
- ``design_frequencies``: the specs' own ``design_frequencies``, else round frequencies
  (1, 2, 5 per decade, fewer for wide ranges) over the union of the spec ranges;
- ``tracking_spec``: the first spec whose kind's bounds hold for a fitted prefilter (a
  ``spread``), else the first pair of specs on one expression, one bounding it from above and
  one from below (what a ``tracking`` spec expands to); the kinds say which
  (:meth:`~qftopt.kinds.base.Kind.envelope`, ``fits_prefilter``);
- ``reference``: the tracking spec's expression, else the loop's ``F·L/(1 + L)``;
- ``disturbance``: the expression of the first spec of a QFT kind that provides it
  (``input_disturbance``, :func:`qftopt.kinds.loop.views_from`).

It runs when the spec is loaded, so a bad entry is a :class:`~qftopt.errors.SpecError` with
the key path ``views.…`` before any work. Nothing here depends on a particular problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.kinds import kind_of
from qftopt.kinds.loop import views_from

PHASE_STEP_DEG = 1.0
"""Default phase grid of the bounds, degrees."""

MAGNITUDE_RANGE_DB = (-50.0, 70.0)
"""Default magnitudes searched for the spread bound and drawn, dB."""

MAX_DEFAULT_FREQUENCIES = 12
"""At most this many default design frequencies (1-2-5 per decade, thinned for wide ranges)."""


@dataclass(frozen=True)
class ViewSettings:
    """How the loop is built and where the views look.

    A field left ``None`` is taken from the spec (:func:`view_settings`); the settings a spec
    gives back have every field filled in (``None`` then means *none*: no inner loop, no
    disturbance response).

    Attributes
    ----------
    controller : str or None
        Block shaped on the Nichols chart (the outer-loop controller).
    plant : str or None
        Expression of the plant the controller drives.
    inner_loop : str or None
        Expression of an inner loop transmission, closed first: the controller sees the
        equivalent plant ``Pe = plant / (1 + inner_loop)``. ``""`` in overrides: none.
    design_frequencies : tuple of float or None
        Frequencies of the QFT bounds B(ω), rad/s.
    phase_step_deg : float or None
        Phase grid of the bounds on the Nichols plane, degrees.
    magnitude_range_db : tuple of float or None
        Magnitudes searched for the tracking-spread bound and drawn, dB.
    template_random : int or None
        Seeded random members per scenario added to the design members for the template.
    tracking_spec : str or None
        Name of the tracking spec: a ``spread`` spec (the prefilter is fitted for it), or an
        ``upper``/``lower`` pair on one expression, named by either spec or their common
        prefix (a ``tracking`` spec's name).
    reference : str or None
        Expression of the reference-to-output function (before a fitted prefilter).
    disturbance : str or None
        Expression of the disturbance-to-output function.
    time_random : int or None
        Seeded random members per scenario added to the design members for step responses.
    seed : int or None
        Seed of those random members.
    reference_prefilter : tuple or None
        A published prefilter ``(k, zeros, poles)`` (corner frequencies, rad/s) to compare the
        fitted one with, held fixed.
    reference_prefilter_label : str or None
        How the views name it (default ``"the reference prefilter"``).
    output_name, output_unit : str or None
        What the output is and its unit, for the step-response axes (default ``"output"``, no unit).
    disturbance_unit : str or None
        Unit of the disturbance input (the disturbance step is one of this unit).
    settling_time : float or None
        A required settling time of the disturbance step (2 % of its peak), s, drawn and
        reported beside the measured one.
    step_plot_duration : float or None
        The time axis of the step-response figures, s (default: the whole simulated time,
        eight of the slowest closed-loop time constants).
    nodes : dict
        Filled by :func:`view_settings`: ``plant``, ``inner``, ``reference``, ``disturbance`` as
        expression trees (those that apply), ``tracking`` (index of a spec whose bounds hold
        for a fitted prefilter: a spread) or ``band`` (indices of an upper and a lower spec),
        and then ``tracking_bounds``: the upper and the lower tracking bound (expressions in
        ``s``).
    """

    controller: str | None = None
    plant: str | None = None
    inner_loop: str | None = None
    design_frequencies: tuple | None = None
    phase_step_deg: float | None = None
    magnitude_range_db: tuple | None = None
    template_random: int | None = None
    tracking_spec: str | None = None
    reference: str | None = None
    disturbance: str | None = None
    time_random: int | None = None
    seed: int | None = None
    reference_prefilter: tuple | None = None
    reference_prefilter_label: str | None = None
    output_name: str | None = None
    output_unit: str | None = None
    disturbance_unit: str | None = None
    settling_time: float | None = None
    step_plot_duration: float | None = None
    nodes: dict = field(default_factory=dict, compare=False, repr=False)


VIEW_KEYS = tuple(f.name for f in fields(ViewSettings) if f.name != "nodes")
_TEXT_KEYS = ("controller", "plant", "inner_loop", "tracking_spec", "reference", "disturbance",
              "reference_prefilter_label", "output_name", "output_unit", "disturbance_unit")


def view_settings(spec, overrides: ViewSettings | None = None) -> ViewSettings:
    """The spec's view settings: its ``views:`` section, ``overrides`` over it, the rest from the spec.

    Parameters
    ----------
    spec : Spec
    overrides : ViewSettings, optional
        Fields given here (not ``None``) win over the section.

    Returns
    -------
    ViewSettings
        Every field filled in, ``nodes`` parsed.

    Raises
    ------
    SpecError
        With the key path ``views.…`` and the spec's file.
    """
    try:
        values = _section(spec.raw.get("views"))
        if overrides is not None:
            values.update({f: getattr(overrides, f) for f in VIEW_KEYS if getattr(overrides, f) is not None})
        return _complete(spec, values)
    except SpecError as err:
        raise err.with_file(spec.file) from None


SAMPLED_VIEWS = ("the QFT views (Nichols bounds, prefilter fit, step responses) are drawn for continuous loops; "
                 "a sampled loop (sampling_time) has none yet: its verdict is the checker's, on the discrete loop")


def require_loop(spec, settings: ViewSettings) -> None:
    """Raise unless the settings name the controller and the plant (the Nichols views need both),
    and the loop is continuous (:data:`SAMPLED_VIEWS`)."""
    if getattr(spec, "sampled", None) is not None:
        raise SpecError(SAMPLED_VIEWS, "sampling_time", file=spec.file)
    if settings.controller is None or "plant" not in settings.nodes:
        raise SpecError("the QFT bounds and the Nichols chart need the controller block and the plant it drives: "
                        "give views.controller and views.plant, or loop: {C: ..., P: ...}", "views.controller",
                        file=spec.file)


def _section(data: Any) -> dict:
    """The section's entries as Python values (checked for type and range)."""
    from qftopt.spec.format import _keys, _number

    if data is None:
        return {}
    _keys(data, "views", VIEW_KEYS)
    values = dict(data)
    if "design_frequencies" in values:
        v = values["design_frequencies"]
        if not isinstance(v, list) or not v:
            raise SpecError("expected a non-empty list of frequencies (rad/s)", "views.design_frequencies")
        values["design_frequencies"] = tuple(_number(w, f"views.design_frequencies[{i}]") for i, w in enumerate(v))
    if "magnitude_range_db" in values:
        v = values["magnitude_range_db"]
        if not isinstance(v, list) or len(v) != 2:
            raise SpecError("expected [min, max] in dB", "views.magnitude_range_db")
        values["magnitude_range_db"] = tuple(_number(w, f"views.magnitude_range_db[{i}]") for i, w in enumerate(v))
    if values.get("reference_prefilter") is not None:
        v = values["reference_prefilter"]
        path = "views.reference_prefilter"
        if not isinstance(v, Mapping) or set(v) - {"k", "zeros", "poles", "label"} or "k" not in v:
            raise SpecError("expected {k: gain, zeros: [rad/s...], poles: [rad/s...], label: text}", path)
        for key in ("zeros", "poles"):
            if not isinstance(v.get(key, []), list):
                raise SpecError("expected a list of corner frequencies (rad/s)", f"{path}.{key}")
        values["reference_prefilter"] = (
            _number(v["k"], f"{path}.k"),
            tuple(_number(z, f"{path}.zeros[{i}]") for i, z in enumerate(v.get("zeros", []))),
            tuple(_number(p, f"{path}.poles[{i}]") for i, p in enumerate(v.get("poles", []))),
        )
        if "label" in v:
            values.setdefault("reference_prefilter_label", v["label"])
    positive = ("phase_step_deg", "settling_time", "step_plot_duration")
    for key in positive + ("template_random", "time_random", "seed"):
        if values.get(key) is not None:
            x = _number(values[key], f"views.{key}")
            if key in positive:
                if not x > 0:
                    raise SpecError(f"expected a positive number, got {x:g}", f"views.{key}")
            elif x != int(x) or x < 0:
                raise SpecError(f"expected a whole number >= 0, got {x:g}", f"views.{key}")
            values[key] = x if key in positive else int(x)
    for key in _TEXT_KEYS:
        if key in values and values[key] is not None and not isinstance(values[key], str):
            raise SpecError("expected an expression or a name (a string)", f"views.{key}")
    return values


def _complete(spec, values: dict) -> ViewSettings:
    """Fill the keys not given from the spec, check every name, parse the expressions."""
    known = set(spec.parameters) | set(spec.tunables) | set(spec.blocks) | set(spec.measured) | {ex.S}
    loop = spec.loop_text
    nodes: dict = {}

    def parse(text: str, key: str):
        node = ex.parse(text, f"views.{key}")
        bad = ex.names(node) - known
        if bad:
            raise SpecError(f"unknown names {sorted(bad)} in {text!r}; blocks: {', '.join(spec.blocks)}",
                            f"views.{key}")
        return node

    mimo = spec.mimo
    if mimo is not None and mimo.loop_entries[0] is not None:  # a matrix loop: its first loop by default
        loop = {"C": mimo.loop_entries[0], "P": mimo.element("Peq[1]")}
    controller = values.get("controller", loop.get("C"))
    if controller is not None and controller not in spec.blocks:
        raise SpecError(f"the controller {controller!r} is not a block; blocks: {', '.join(spec.blocks)}",
                        "views.controller")
    plant = values.get("plant", loop.get("P"))
    if plant:
        nodes["plant"] = parse(plant, "plant")
    inner = values.get("inner_loop") or None
    if inner:
        nodes["inner"] = parse(inner, "inner_loop")
    tracking = _tracking(spec, values.get("tracking_spec"))
    nodes.update(tracking)
    reference = values.get("reference")
    if reference is None:
        if "tracking" in tracking:
            reference = spec.specs[tracking["tracking"]].expr_name
        elif "band" in tracking:
            reference = spec.specs[tracking["band"][0]].expr_name
        elif "L" in loop:
            reference = f"({loop['F']})*({loop['L']})/(1 + ({loop['L']}))" if "F" in loop else \
                f"({loop['L']})/(1 + ({loop['L']}))"
    if reference:
        nodes["reference"] = parse(reference, "reference")
    disturbance = values.get("disturbance", views_from(spec.specs).get("disturbance"))
    if disturbance:
        nodes["disturbance"] = parse(disturbance, "disturbance")
    freqs = values.get("design_frequencies") or default_design_frequencies(spec.specs)
    freqs = tuple(float(w) for w in freqs)
    if any(not math.isfinite(w) or w <= 0 for w in freqs):
        raise SpecError("expected positive design frequencies (rad/s)", "views.design_frequencies")
    if spec.measured:  # measured data is known at its frequencies only: the nearest measured ones
        data = spec.measured_omega()
        freqs = tuple({float(data[np.abs(np.log(data / w)).argmin()]) for w in freqs})
    mags = tuple(values.get("magnitude_range_db") or MAGNITUDE_RANGE_DB)
    if not mags[0] < mags[1]:
        raise SpecError(f"expected min < max, got [{mags[0]:g}, {mags[1]:g}] dB", "views.magnitude_range_db")
    return ViewSettings(
        controller=controller, plant=plant or None, inner_loop=inner, design_frequencies=tuple(sorted(set(freqs))),
        phase_step_deg=float(values.get("phase_step_deg") or PHASE_STEP_DEG), magnitude_range_db=mags,
        template_random=int(values.get("template_random") or 0), tracking_spec=values.get("tracking_spec"),
        reference=reference, disturbance=disturbance or None, time_random=int(values.get("time_random") or 0),
        seed=int(values.get("seed") or 0), reference_prefilter=values.get("reference_prefilter"),
        reference_prefilter_label=values.get("reference_prefilter_label") or "the reference prefilter",
        output_name=values.get("output_name") or "output", output_unit=values.get("output_unit") or "",
        disturbance_unit=values.get("disturbance_unit") or "", settling_time=values.get("settling_time"),
        step_plot_duration=values.get("step_plot_duration"), nodes=nodes)


def _tracking(spec, name: str | None) -> dict:
    """``{"tracking": i}`` for a spec whose bounds hold for a fitted prefilter (a spread),
    ``{"band": (i, j)}`` for a pair bounding one expression from above and from below, or ``{}``;
    with ``tracking_bounds``, the upper and the lower bound."""
    envelopes = [kind_of(it).envelope(it) for it in spec.specs]
    spread = [i for i, (it, e) in enumerate(zip(spec.specs, envelopes))
              if kind_of(it).fits_prefilter and set(e) == {"upper", "lower"}]
    one_side = [i for i, it in enumerate(spec.specs) if not kind_of(it).fits_prefilter]
    bands = [(i, j) for i in one_side if set(envelopes[i]) == {"upper"}
             for j in one_side if set(envelopes[j]) == {"lower"} and spec.specs[j].expr_name == spec.specs[i].expr_name]

    def tracking(i: int) -> dict:
        return {"tracking": i, "tracking_bounds": (envelopes[i]["upper"], envelopes[i]["lower"])}

    def band(i: int, j: int) -> dict:
        return {"band": (i, j), "tracking_bounds": (envelopes[i]["upper"], envelopes[j]["lower"])}

    if name is None:
        if spread:
            return tracking(spread[0])
        return band(*bands[0]) if bands else {}
    names = [it.name for it in spec.specs]
    for i in spread:
        if names[i] == name:
            return tracking(i)
    for i, j in bands:
        a, b = spec.specs[i], spec.specs[j]
        one_entry = a.origin.path == b.origin.path and a.origin.name == name
        if name in (names[i], names[j]) or one_entry or (names[i], names[j]) == (f"{name}_upper", f"{name}_lower"):
            return band(i, j)
    raise SpecError(f"no tracking spec named {name!r} (a spread spec, or an upper and a lower spec on one "
                    f"expression); specs: {', '.join(names)}", "views.tracking_spec")


NO_RANGE = (0.1, 100.0)
"""The range (rad/s) of the round design frequencies when no spec has a frequency range (a
spec of step and margins kinds only)."""


def default_design_frequencies(specs) -> tuple:
    """The specs' own design frequencies, else round ones over the union of their ranges, rad/s.

    Round frequencies are ``{1, 2, 5}·10^k`` (then ``{1, 3}·10^k``, then ``10^k``, the first
    with at most :data:`MAX_DEFAULT_FREQUENCIES`) inside ``[min, max]`` of every range,
    plus both ends when fewer than two fall inside.
    """
    given = sorted({float(w) for it in specs for w in (it.design_frequencies or ())})
    if given:
        return tuple(given)
    ranges = [it.omega for it in specs if it.omega is not None]
    lo = min((r.min for r in ranges), default=NO_RANGE[0])
    hi = max((r.max for r in ranges), default=NO_RANGE[1])
    decades = range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
    inside: list = []
    for mantissas in ((1, 2, 5), (1, 3), (1,)):
        inside = [m * 10.0 ** k for k in decades for m in mantissas if lo * (1 - 1e-12) <= m * 10.0 ** k <= hi * (1 + 1e-12)]
        if len(inside) <= MAX_DEFAULT_FREQUENCIES:
            break
    if len(inside) < 2:
        inside = sorted(set(inside) | {lo, hi})
    return tuple(float(f"{w:.12g}") for w in inside)
