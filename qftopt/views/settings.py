"""Settings shared by the QFT views (bounds, prefilter, time responses, plots, report).

The spec says *what* must hold; the views also need to know *how the loop is built*: which
block is the controller the outer loop is shaped with, which blocks form the plant, and
which block is the inner loop (closed before the outer loop is shaped, as the paper does
with the pressure loop). :class:`ViewSettings` carries that, with the paper's block names as
defaults; :func:`resolve` checks the names against a spec and parses the expressions.

:func:`evaluate_with` evaluates spec expressions at ``s = jω`` with some blocks replaced by
given values (the controller by ``L0 / Pe_nom`` for the Nichols bounds).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.errors import SpecError
from qftopt.spec.members import Family
from qftopt.evaluate.response import frequency_response
from qftopt.spec.format import Spec

PAPER_DESIGN_FREQUENCIES = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 35.0, 45.0, 100.0)
"""rad/s; the paper's Figs. 3, 5, 6 name B(35) and B(45)."""


@dataclass(frozen=True)
class ViewSettings:
    """How the loop is built and where the views look.

    Attributes
    ----------
    controller : str
        Block shaped on the Nichols chart (the outer-loop controller), e.g. ``"Gc"``.
    plant : str
        Expression of the plant the controller drives, e.g. ``"G1*G2"``.
    inner_loop : str or None
        Expression of the inner loop transmission (``"LI"``), closed first: the controller
        sees the equivalent plant ``Pe = plant / (1 + inner_loop)``. ``None``: no inner loop.
    design_frequencies : tuple of float
        Frequencies of the QFT bounds B(ω), rad/s.
    phase_step_deg : float
        Phase grid of the bounds on the Nichols plane, degrees (−360…0).
    magnitude_range_db : tuple of float
        Magnitudes searched for the tracking-spread bound and drawn, dB.
    template_random : int
        Seeded random members per scenario added to the design members for the template.
    tracking_spec : str or None
        Name of the spread spec the prefilter is fitted for (default: the first spread spec).
    reference : str or None
        Expression of the reference-to-output function before the prefilter (default: the
        tracking spec's ``expr``).
    disturbance : str or None
        Expression of the disturbance-to-output function (default ``"TD"`` if it is a block).
    time_random : int
        Seeded random members per scenario added to the design members for step responses.
    seed : int
        Seed of those random members.
    reference_prefilter : tuple or None
        A published prefilter ``(k, zeros, poles)`` (corner frequencies, rad/s) to compare the
        fitted one with, held fixed (the paper's F (16)).
    """

    controller: str = "Gc"
    plant: str = "G1*G2"
    inner_loop: str | None = "LI"
    design_frequencies: tuple = PAPER_DESIGN_FREQUENCIES
    phase_step_deg: float = 1.0
    magnitude_range_db: tuple = (-50.0, 70.0)
    template_random: int = 0
    tracking_spec: str | None = None
    reference: str | None = None
    disturbance: str | None = "TD"
    time_random: int = 0
    seed: int = 0
    reference_prefilter: tuple | None = None
    nodes: dict = field(default_factory=dict, compare=False, repr=False)

    def with_(self, **changes) -> "ViewSettings":
        """A copy with some fields changed."""
        return replace(self, **changes)


VIEW_KEYS = ("controller", "plant", "inner_loop", "design_frequencies", "phase_step_deg", "magnitude_range_db",
             "template_random", "tracking_spec", "reference", "disturbance", "time_random", "seed",
             "reference_prefilter")


def settings_from_spec(spec: Spec) -> ViewSettings:
    """The spec's ``views:`` section as :class:`ViewSettings`.

    Without a ``views`` section, a spec with a ``loop: {C, P}`` gets ``controller = C``,
    ``plant = P`` and no inner loop; otherwise the paper's defaults apply.
    """
    from qftopt.spec.format import _keys

    data = spec.raw.get("views")
    if data is None:
        loop = spec.raw.get("loop") or {}
        if isinstance(loop, Mapping) and "C" in loop and "P" in loop:
            return ViewSettings(controller=str(loop["C"]), plant=str(loop["P"]), inner_loop=None, disturbance=None)
        return ViewSettings()
    _keys(data, "views", VIEW_KEYS)
    values = dict(data)
    if "design_frequencies" in values:
        v = values["design_frequencies"]
        if not isinstance(v, list) or not v:
            raise SpecError("expected a non-empty list of frequencies (rad/s)", "views.design_frequencies",
                            file=spec.file)
        values["design_frequencies"] = tuple(ex.constant_value(w, f"views.design_frequencies[{i}]")
                                             for i, w in enumerate(v))
    if "magnitude_range_db" in values:
        v = values["magnitude_range_db"]
        if not isinstance(v, list) or len(v) != 2:
            raise SpecError("expected [min, max] in dB", "views.magnitude_range_db", file=spec.file)
        values["magnitude_range_db"] = tuple(ex.constant_value(w, "views.magnitude_range_db") for w in v)
    if "reference_prefilter" in values:
        v = values["reference_prefilter"]
        path = "views.reference_prefilter"
        if not isinstance(v, Mapping) or set(v) - {"k", "zeros", "poles"} or "k" not in v:
            raise SpecError("expected {k: gain, zeros: [rad/s...], poles: [rad/s...]}", path, file=spec.file)
        values["reference_prefilter"] = (
            ex.constant_value(v["k"], f"{path}.k"),
            tuple(ex.constant_value(z, f"{path}.zeros") for z in v.get("zeros", [])),
            tuple(ex.constant_value(p, f"{path}.poles") for p in v.get("poles", [])),
        )
    for key in ("phase_step_deg", "template_random", "time_random", "seed"):
        if key in values:
            values[key] = ex.constant_value(values[key], f"views.{key}")
            if key != "phase_step_deg":
                values[key] = int(values[key])
    for key in ("controller", "plant", "inner_loop", "tracking_spec", "reference", "disturbance"):
        if key in values and values[key] is not None and not isinstance(values[key], str):
            raise SpecError("expected an expression or a name (a string)", f"views.{key}", file=spec.file)
    return ViewSettings(**values)


def resolve(spec: Spec, settings: ViewSettings | None = None) -> ViewSettings:
    """Check the settings against a spec and parse their expressions.

    Returns
    -------
    ViewSettings
        With ``nodes`` filled: ``"plant"``, ``"inner"`` (or absent), ``"reference"``,
        ``"disturbance"`` (or absent) as expression trees, and ``"tracking"`` the index
        of the tracking spec (or absent).

    Raises
    ------
    SpecError
        If a name is unknown or the controller is not a block.
    """
    s = settings or settings_from_spec(spec)
    known = set(spec.parameters) | set(spec.tunables) | set(spec.blocks) | set(spec.measured) | {ex.S}
    nodes: dict = {}
    if s.controller not in spec.blocks:
        raise SpecError(f"the controller {s.controller!r} is not a block; blocks: {', '.join(spec.blocks)}",
                        "views.controller", file=spec.file)

    def parse(text: str, key: str):
        node = ex.parse(text, f"views.{key}")
        bad = ex.names(node) - known
        if bad:
            raise SpecError(f"unknown names {sorted(bad)} in {text!r}", f"views.{key}", file=spec.file)
        return node

    nodes["plant"] = parse(s.plant, "plant")
    if s.inner_loop:
        nodes["inner"] = parse(s.inner_loop, "inner_loop")
    spread = [i for i, it in enumerate(spec.specs) if it.kind == "spread"]
    if s.tracking_spec is not None:
        idx = [i for i, it in enumerate(spec.specs) if it.name == s.tracking_spec and it.kind == "spread"]
        if not idx:
            raise SpecError(f"no spread spec named {s.tracking_spec!r}", "views.tracking_spec", file=spec.file)
        spread = idx
    if spread:
        nodes["tracking"] = spread[0]
    ref = s.reference or (spec.specs[spread[0]].expr_name if spread else None)
    if ref:
        nodes["reference"] = parse(ref, "reference")
    if s.disturbance and (s.disturbance in spec.blocks or s.disturbance != "TD"):
        nodes["disturbance"] = parse(s.disturbance, "disturbance")
    freqs = tuple(float(w) for w in s.design_frequencies)
    if not freqs or any(not np.isfinite(w) or w <= 0 for w in freqs):
        raise SpecError("expected positive design frequencies (rad/s)", "views.design_frequencies", file=spec.file)
    if spec.measured:  # measured data is known at its frequencies only: the nearest measured ones
        data = spec.measured_omega()
        freqs = tuple(sorted({float(data[np.abs(np.log(data / w)).argmin()]) for w in freqs}))
    return replace(s, design_frequencies=tuple(sorted(freqs)), nodes=nodes)


def evaluate_with(spec: Spec, family: Family, design: Mapping[str, float], nodes: Mapping,
                  omega: np.ndarray, overrides: Mapping | None = None) -> dict:
    """Evaluate expressions at ``s = jω`` for every member, some blocks replaced.

    Parameters
    ----------
    spec : Spec
    family : Family
    design : mapping
        Tunable values (complete).
    nodes : mapping
        Key → expression tree.
    omega : array
        Frequencies, rad/s.
    overrides : mapping, optional
        Block name → value used instead of the block (broadcastable to
        ``(len(family), len(omega))``).

    Returns
    -------
    dict
        Key → complex array of shape ``(len(family), len(omega))``.
    """
    return frequency_response(spec, family, design, nodes, omega, overrides)


def equivalent_plant(spec: Spec, family: Family, design: Mapping, settings: ViewSettings,
                     omega: np.ndarray) -> np.ndarray:
    """``Pe = plant / (1 + inner_loop)`` at ``s = jω``, shape ``(len(family), len(omega))``."""
    nodes = {"plant": settings.nodes["plant"]}
    if "inner" in settings.nodes:
        nodes["inner"] = settings.nodes["inner"]
    r = evaluate_with(spec, family, design, nodes, omega)
    return r["plant"] / (1.0 + r["inner"]) if "inner" in r else r["plant"]


def nominal_loop(spec: Spec, design: Mapping, settings: ViewSettings, omega: np.ndarray) -> np.ndarray:
    """The nominal outer loop ``L0 = controller · Pe_nom`` at ``s = jω``, shape ``(len(omega),)``."""
    from qftopt.spec.members import nominal

    fam = nominal(spec)
    pe = equivalent_plant(spec, fam, design, settings, omega)[0]
    gc = evaluate_with(spec, fam, design, {"c": ex.Name(settings.controller)}, omega)["c"][0]
    return gc * pe


def nichols_phase(loop: np.ndarray) -> np.ndarray:
    """Unwrapped phase of a frequency response, degrees, the first point in (−360, 0]."""
    ph = np.degrees(np.unwrap(np.angle(loop)))
    if len(ph):
        ph = ph - 360.0 * np.ceil(ph[0] / 360.0)
    return ph
