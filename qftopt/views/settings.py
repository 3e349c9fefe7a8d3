"""Settings shared by the QFT views (bounds, prefilter, time responses, plots, report).

:class:`ViewSettings` (how the loop is built: the controller shaped on the Nichols chart, the
plant it drives, an inner loop closed first) is read from the spec's ``views:`` section when
the spec is loaded, every key it does not give taken from the spec's own loop and specs
(:mod:`qftopt.spec.views`). :func:`resolve` gives the settings a view uses: the spec's, with
any fields of given settings over them.

:func:`evaluate_with` evaluates spec expressions at ``s = jω`` with some blocks replaced by
given values (the controller by ``L0 / Pe_nom`` for the Nichols bounds).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.spec.members import Family
from qftopt.evaluate.response import frequency_response
from qftopt.spec.format import Spec
from qftopt.spec.views import VIEW_KEYS, ViewSettings, require_loop, view_settings

__all__ = ["VIEW_KEYS", "ViewSettings", "equivalent_plant", "evaluate_with", "nichols_phase", "nominal_loop",
           "require_loop", "resolve"]


def resolve(spec: Spec, settings: ViewSettings | None = None) -> ViewSettings:
    """The view settings of a spec, with the fields ``settings`` gives (not ``None``) over them.

    Returns
    -------
    ViewSettings
        Every field filled in and ``nodes`` parsed (:func:`qftopt.spec.views.view_settings`).

    Raises
    ------
    SpecError
        If a name is unknown or the controller is not a block.
    """
    if settings is None:
        own = spec.views
        return own if own is not None else view_settings(spec)
    if settings.nodes:  # already resolved
        return settings
    return view_settings(spec, settings)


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
    require_loop(spec, settings)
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
