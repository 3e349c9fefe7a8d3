"""Properness of the controller and of the loop, checked when a spec is loaded.

A controller whose gain grows without bound with frequency (more zeros than poles, such as
``K*(s/zc + 1)``) cannot be built, and the answer found with it does not carry over to the
filtered controller that would be built; a loop with more zeros than poles means a block was
written wrong. A hand-written improper controller block and an improper loop are refused, as
the ``pid`` structure without a derivative filter is (:mod:`qftopt.spec.structures`). A
``controller:`` entry that asks for more zeros than poles in so many words (the published
problems of ``specs/literature/`` pose such controllers, a ``complex_pair`` zero is a notch's
numerator), or a block built from such entries, is kept, with a note saying so.

The controller blocks are ``loop.C`` and every block that depends on tunables and on no
plant parameter. The zeros and poles are counted in the exact zero/pole/gain form
(:mod:`qftopt.expressions.zpk`) of the nominal member with every tunable at a generic point of
its box (``initial``, else the middle), so an accidental cancellation at one value does not
hide the excess.
"""

from __future__ import annotations

import math

import numpy as np

from qftopt.errors import SpecError
from qftopt.expressions import expr as ex
from qftopt.expressions.zpk import ZpkOps, s_variable


def _generic_design(spec) -> dict:
    out = {}
    for name, t in spec.tunables.items():
        if t.fixed is not None:
            out[name] = t.fixed
        elif t.initial is not None:
            out[name] = t.initial
        elif t.log and t.min > 0:
            out[name] = math.sqrt(t.min * t.max)
        else:
            out[name] = 0.5 * (t.min + t.max)
    return out


def _degrees(spec, node, values: dict, design: dict):
    """(zeros, poles) of ``node`` for the nominal member, or ``None`` when it has no rational form."""
    ops = ZpkOps(1)
    cache: dict = {}

    def leaf(name):
        if name == ex.S:
            return s_variable(1)
        if name in values:
            return values[name]
        if name in design:
            return design[name]
        if name in spec.measured:
            raise ValueError("measured")
        if name not in cache:
            cache[name] = ex.evaluate(spec.blocks[name], ops, leaf)
        return cache[name]

    try:
        with np.errstate(all="ignore"):
            z = ops.lift(ex.evaluate(node, ops, leaf))
    except (ValueError, ZeroDivisionError, OverflowError, FloatingPointError, np.linalg.LinAlgError, KeyError):
        return None  # no rational form (measured, a sum of delays), or degenerate: the checker reports it
    if not np.isfinite(z.k[0]) or z.k[0] == 0:
        return None
    return int(np.sum(~np.isnan(z.zeros))), int(np.sum(~np.isnan(z.poles)))


def _excess(deg: tuple) -> str:
    n = deg[0] - deg[1]
    return f"{n} more zero{'s' if n > 1 else ''} than poles"


def _depends(spec, node) -> tuple:
    """(tunables, parameters or measured blocks) an expression reaches through its blocks."""
    seen = ex.reachable_names(node, spec.blocks)
    return seen & set(spec.tunables), seen & (set(spec.parameters) | set(spec.measured))


def check_proper(spec) -> None:
    """Refuse an improper hand-written controller block or an improper loop; note an improper
    ``controller:`` entry in ``spec.notes``.

    Raises
    ------
    SpecError
        ``blocks.<name>`` (or ``loop.C``) for a controller, ``loop.L`` for the loop.
    """
    from qftopt.spec.members import nominal

    if not spec.tunables:
        return
    fam = nominal(spec)
    values = {k: v for k, v in fam.values.items() if isinstance(k, str) and k.isidentifier()}
    design = _generic_design(spec)
    checks = []
    for name, node in spec.blocks.items():
        tuned, plant = _depends(spec, node)
        if tuned and not plant:
            checks.append((f"blocks.{name}", f"the controller block {name!r}", node, spec.block_text[name]))
    if "C" in spec.loop and spec.loop_text["C"] not in spec.blocks:
        checks.append(("loop.C", "the controller loop.C", spec.loop["C"], spec.loop_text["C"]))
    entries = spec.raw.get("controller") or []
    structured = {e.get("name"): i for i, e in enumerate(entries) if isinstance(e, dict)}
    for path, what, node, text in checks:
        deg = _degrees(spec, node, values, design)
        if deg is None or deg[0] <= deg[1]:
            continue
        name = path.split(".", 1)[1]
        built = sorted((ex.reachable_names(node, spec.blocks) | {name}) & set(structured))  # the controller entries in it
        if built:
            entries = ", ".join(f"controller[{structured[b]}] ({b})" for b in built)
            spec.notes.append(f"{path}: improper as asked ({_excess(deg)}, from {entries}): its gain grows "
                              "without bound with frequency; a built controller needs a filter pole beyond the "
                              "loop's bandwidth")
            continue
        raise SpecError(f"{what} is improper ({_excess(deg)}): its gain grows without bound with frequency, "
                        f"which no built controller does; add a filter pole, e.g. ({text})/(s/1000 + 1)", path,
                        file=spec.file)
    if "L" in spec.loop:
        deg = _degrees(spec, spec.loop["L"], values, design)
        if deg is not None and deg[0] > deg[1]:
            raise SpecError(f"the loop is improper ({_excess(deg)} for the nominal member): a "
                            "physical loop's gain falls at high frequency; check the plant and controller blocks",
                            "loop.L", file=spec.file)
