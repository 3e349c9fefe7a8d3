"""Export a design's controllers as they run: difference equations, C, Python, JSON, python-control.

:func:`export` is what ``qftopt export RESULT.json --format c|python|json`` and
:meth:`qftopt.synthesis.outcome.Result.export` call: the controllers of a sampled spec are those
the checker verified in the sampled loop (:mod:`qftopt.export.controllers`); the code is in
:mod:`qftopt.export.code`.
"""

from __future__ import annotations

import json

from qftopt.errors import SpecError
from qftopt.export.code import to_c, to_python
from qftopt.export.controllers import DiscreteController, discrete_controllers

FORMATS = ("c", "python", "json", "control")


def export(spec, design: dict | None, format: str = "c", limits=None, anti_windup: str = "back_calculation",
           sampling_time: float | None = None, method: str = "tustin", prewarp: float | None = None,
           controllers: dict | None = None):
    """A design's controllers in one of :data:`FORMATS`.

    Parameters
    ----------
    spec : Spec or None
        ``None`` with ``controllers`` given.
    design : dict or None
        Tunable → value.
    format : str
        ``c`` and ``python``: source text; ``json``: JSON text (coefficients, difference
        equations); ``control``: name → ``control.TransferFunction(b, a, dt=T)``.
    limits : (float, float), optional
        Output saturation of the generated code, with ``anti_windup``
        (``back_calculation`` or ``clamping``).
    sampling_time, method, prewarp
        For a continuous spec: discretize after the fact (:func:`discrete_controllers`).
    controllers : dict, optional
        The discrete controllers, if already computed (name → DiscreteController).

    Returns
    -------
    str or dict

    Raises
    ------
    SpecError
        An unknown format, or the errors of :func:`discrete_controllers` and of the limits.
    """
    if format not in FORMATS:
        raise SpecError(f"expected one of {', '.join(FORMATS)}, got {format!r}", "--format", file="<command line>")
    if controllers is None:
        controllers = discrete_controllers(spec, design, sampling_time, method, prewarp)
    if format == "c":
        return to_c(controllers, limits, anti_windup)
    if format == "python":
        return to_python(controllers, limits, anti_windup)
    if format == "control":
        return {name: c.to_control() for name, c in controllers.items()}
    data = {"controllers": {name: c.to_dict() for name, c in controllers.items()}}
    if design is not None:
        data["design"] = design
    if spec is not None:
        data["spec"] = spec.file
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def controllers_from_dict(data: dict) -> dict:
    """Discrete controllers from the ``discrete_controllers`` of a solve's JSON (name → DiscreteController)."""
    out = {}
    for name, c in data.items():
        out[name] = DiscreteController(name, float(c["sampling_time"]), tuple(float(x) for x in c["b"]),
                                       tuple(float(x) for x in c["a"]), str(c["method"]),
                                       bool(c.get("verified_sampled_loop", True)), tuple(c.get("notes", ())))
    return out


__all__ = ["DiscreteController", "FORMATS", "controllers_from_dict", "discrete_controllers", "export"]
