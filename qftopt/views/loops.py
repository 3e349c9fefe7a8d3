"""The loops of a multivariable design as QFT engineers read them: one Nichols chart per loop.

Loop ``i`` is shaped with its controller entry ``G[i,i]`` on the plant that entry drives with
every other entry in place, ``Peq[i]`` (:mod:`qftopt.expressions.matrix`), so its nominal loop
is ``G[i,i]·Peq[i]`` of the nominal member: QFT's equivalent loop with the other loops closed.
Every closed-loop element is a bilinear function of ``G[i,i]`` (the determinant and the
adjugate are affine in it), so the bounds of :mod:`qftopt.views.bounds` apply unchanged: at
each design frequency, the nominal-loop values for which every spec holds on every member,
the other loops at the design's values. The charts are a view; the design is found and judged
on the whole loop at once.
"""

from __future__ import annotations

from dataclasses import replace

from qftopt.expressions import expr as ex
from qftopt.spec.format import Spec
from qftopt.views.bounds import compute_bounds
from qftopt.views.settings import ViewSettings, resolve


def loop_settings(spec: Spec, i: int, settings: ViewSettings | None = None) -> ViewSettings:
    """The view settings of loop ``i`` (0-based): its controller entry on its equivalent plant."""
    st = resolve(spec, settings)
    loop = spec.mimo
    plant = loop.element(f"Peq[{i + 1}]")
    nodes = {k: v for k, v in st.nodes.items() if k != "inner"}
    nodes["plant"] = ex.Name(plant)
    return replace(st, controller=loop.loop_entries[i], plant=plant, inner_loop=None, nodes=nodes)


def shaped_loops(spec: Spec) -> list:
    """The loops (0-based) whose controller entry is not zero."""
    return [i for i, g in enumerate(spec.mimo.loop_entries) if g is not None]


def loop_bounds(spec: Spec, design: dict, settings: ViewSettings | None = None) -> dict:
    """Loop (0-based) → its QFT bounds (:class:`~qftopt.views.bounds.Bounds`) at the design."""
    return {i: compute_bounds(spec, design, loop_settings(spec, i, settings)) for i in shaped_loops(spec)}


def title(spec: Spec, i: int) -> str:
    """How a chart names its loop."""
    return (f"loop {i + 1}: {spec.mimo.loop_entries[i]} on Peq[{i + 1}], the other loops closed "
            "(QFT bounds and nominal loop)")

