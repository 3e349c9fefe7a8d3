"""python-control interoperability of the Python API.

- :func:`controller_tf` exports a block of a design (the controller, the prefilter) as a
  ``control.TransferFunction``; :func:`closed_loops` gives the per-member closed loops (or any
  expression) as python-control systems, for the user's own analysis.

The exact forms come from :mod:`qftopt.expressions.zpk` (common factors cancelled), so a closed loop has
the order the algebra gives, not the sum of its blocks' orders.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from qftopt.expressions import expr as ex
from qftopt.spec import members as mem
from qftopt.errors import SpecError
from qftopt.spec.members import Family
from qftopt.evaluate.response import STEP_PADE_ORDER, transfer_functions
from qftopt.spec.format import ParameterKind, load_spec


def _to_control(tf, i: int):
    import control

    k, z, p = tf.member(i)
    sys = control.zpk(z, p, k)
    # remove the tiny imaginary parts of real roots' products
    return control.tf(np.real_if_close(sys.num[0][0], tol=1e6).real, np.real_if_close(sys.den[0][0], tol=1e6).real)


def _family(spec, members: Any) -> Family:
    if members is None:
        return mem.design_members(spec)
    if isinstance(members, Family):
        return members
    if members == "nominal":
        return mem.nominal(spec)
    if isinstance(members, Mapping):
        members = [members]
    parts = []
    for j, m in enumerate(members):
        if not isinstance(m, Mapping):
            raise SpecError(f"expected a member as a mapping of parameter values, got {type(m).__name__}",
                            f"members[{j}]")
        scenario = m.get("scenario", spec.nominal_scenario or "")
        table = {}
        for name in spec.uncertain:
            p = spec.parameters[name]
            v = float(m.get(name, p.nominal))
            if not p.min <= v <= p.max:
                raise SpecError(f"{v:g} is outside [{p.min:g}, {p.max:g}]", f"members[{j}].{name}")
            table[name] = np.array([v])
        unknown = set(m) - set(spec.uncertain) - {"scenario", "origin"} - {
            n for n, p in spec.parameters.items() if p.kind is ParameterKind.DERIVED}
        if unknown:
            raise SpecError(f"unknown parameter(s) {sorted(unknown)}; uncertain: {', '.join(spec.uncertain)}",
                            f"members[{j}]")
        parts.append(mem.from_uncertain(spec, scenario, table, "given"))
    return mem.concat(parts)


def closed_loops(spec: Any, design: Mapping[str, float], expr: str = "T", members: Any = None,
                 pade_order: int | None = None) -> list:
    """Per-member transfer functions of an expression as python-control systems.

    A python-control transfer function holds no delay: an expression with a delay
    ``exp(-tau*s)`` is given through the Padé model of each delay that the step responses use
    (order :data:`~qftopt.evaluate.response.STEP_PADE_ORDER`), also a closed delayed loop
    ``L/(1 + L)``, which has no exact rational form.

    Parameters
    ----------
    spec : Spec or str or mapping
    design : mapping
        Tunable → value.
    expr : str
        A block name or an expression (``"T"``, ``"L/(1 + L)"``, ``"Gc/(1 + L)"``); the names of
        the spec's ``loop`` description (``L``, ``P``, ``C``, ``F``) may be used too.
    members : None, "nominal", Family, mapping or list of mappings
        The design members (default), the nominal member, a family, or members given by their
        uncertain parameter values (missing ones nominal; ``scenario`` optional).
    pade_order : int, optional
        Order of the Padé model of each delay (default :data:`~qftopt.evaluate.response.STEP_PADE_ORDER`).

    Returns
    -------
    list of (dict, control.TransferFunction)
        Each member (scenario and uncertain parameters) with its exact transfer function.
    """
    spec = load_spec(spec)
    design = spec.validate_design(design)
    node = ex.parse(expr, "expr")
    loop_names = {k: v for k, v in spec.loop.items()
                  if k not in spec.blocks and k not in spec.parameters and k not in spec.tunables}
    node = ex.substitute(node, loop_names)  # the loop's L, P, C, F may be used by name
    unknown = ex.names(node) - set(spec.parameters) - set(spec.tunables) - set(spec.blocks) - {ex.S}
    if unknown:
        raise SpecError(f"unknown name(s) {sorted(unknown)}", "expr")
    family = _family(spec, members)
    delayed = ex.has_delay(node, spec.blocks)
    if pade_order is not None and (isinstance(pade_order, bool) or int(pade_order) != pade_order or
                                   not 1 <= pade_order <= 20):
        raise SpecError(f"expected a Padé order from 1 to 20, got {pade_order!r}", "pade_order")
    order = (pade_order or STEP_PADE_ORDER) if delayed else None
    tf = transfer_functions(spec, family, design, {"f": node}, pade_order=order)["f"]
    return [(family.member(i, spec.uncertain), _to_control(tf, i)) for i in range(len(family))]


def controller_tf(spec: Any, design: Mapping[str, float], block: str = "Gc", member: Any = "nominal"):
    """A block of a design (a controller or a prefilter) as a ``control.TransferFunction``.

    Parameters
    ----------
    spec : Spec or str or mapping
    design : mapping
        Tunable → value (e.g. ``result.design``).
    block : str
        The block name.
    member : "nominal" or mapping
        The member whose parameter values are used if the block depends on plant parameters
        (a controller normally does not).
    """
    spec = load_spec(spec)
    if block not in spec.blocks:
        raise SpecError(f"unknown block {block!r}; blocks: {', '.join(spec.blocks)}", "block")
    return closed_loops(spec, design, block, member)[0][1]
