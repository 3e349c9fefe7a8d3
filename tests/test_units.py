"""Units do not change the answer: the same problem in other time and gain units.

Time measured in units ``α`` times shorter turns every block ``G(s)`` into ``G(s/α)`` and
every frequency ``ω`` into ``αω`` (``G(s/α)`` at ``jαω`` is ``G`` at ``jω``): the design,
with the same tunable values, meets the same margins, so the optimum is the same design.
A plant ``β`` times stronger with a gain box ``β`` times lower has the optimum gain ``β``
times lower. Each problem is solved without its reference designs, as a new user would.
"""

import dataclasses
import os

import pytest

import qftopt
from qftopt.expressions import expr as ex

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _in_time_units(node, alpha: float):
    """``node`` with ``s`` replaced by ``s/alpha``."""
    if isinstance(node, ex.Name):
        return ex.Bin("/", node, ex.Num(alpha)) if node.id == "s" else node
    if isinstance(node, ex.Bin):
        return ex.Bin(node.op, _in_time_units(node.left, alpha), _in_time_units(node.right, alpha))
    if isinstance(node, ex.Neg):
        return ex.Neg(_in_time_units(node.operand, alpha))
    if isinstance(node, ex.Pow):
        return ex.Pow(_in_time_units(node.base, alpha), node.exponent)
    if isinstance(node, ex.Exp):
        return ex.Exp(_in_time_units(node.argument, alpha))
    return node


def _scaled_range(rng, alpha: float):
    values = None if rng.values is None else tuple(alpha * w for w in rng.values)
    return dataclasses.replace(rng, min=alpha * rng.min, max=alpha * rng.max, values=values)


def frequency_scaled(spec, alpha: float):
    """The spec with frequencies ``alpha`` times higher: ``s → s/alpha`` in every expression."""
    out = dataclasses.replace(spec, blocks={k: _in_time_units(v, alpha) for k, v in spec.blocks.items()},
                              loop={k: _in_time_units(v, alpha) for k, v in spec.loop.items()})
    items = []
    for item in spec.specs:
        bounds = {k: _in_time_units(v, alpha) for k, v in item.bounds.items()}
        design = None if item.design_frequencies is None else tuple(alpha * w for w in item.design_frequencies)
        items.append(dataclasses.replace(item, expr=_in_time_units(item.expr, alpha), bounds=bounds,
                                         omega=_scaled_range(item.omega, alpha), design_frequencies=design))
    out.specs = items
    out.reference_designs = {}
    return out


def gain_scaled(spec, beta: float, plant: str, gain: str):
    """The spec with the block ``plant`` ``beta`` times stronger and the tunable ``gain``'s box
    ``beta`` times lower."""
    blocks = dict(spec.blocks)
    blocks[plant] = ex.Bin("*", ex.Num(beta), blocks[plant])
    t = spec.tunables[gain]
    tunables = dict(spec.tunables)
    tunables[gain] = dataclasses.replace(t, min=t.min / beta, max=t.max / beta,
                                         initial=None if t.initial is None else t.initial / beta)
    out = dataclasses.replace(spec, blocks=blocks, tunables=tunables)
    out.reference_designs = {}
    return out


def _solve(spec, mode):
    r = qftopt.solve(spec, mode=mode, reference_starts=False, parallel=False)
    assert r.status in ("verified", "met_at_design_frequencies"), r.message
    return r


def _literature(name):
    return qftopt.load_spec(os.path.join(ROOT, "specs", "literature", name + ".yaml"))


def _check_scaled(name: str, mode: str, alphas=(0.01, 100.0)):
    base = _literature(name)
    base.reference_designs = {}
    r0 = _solve(base, mode)
    for alpha in alphas:
        r = _solve(frequency_scaled(base, alpha), mode)
        # the same problem: the same optimum, to the optimizer's and checker's accuracy (1 %)
        assert r.objective == pytest.approx(r0.objective, rel=0.01), (alpha, r.objective, r0.objective)


@pytest.mark.slow
def test_frequency_scaling_keeps_the_optimum_dcm_t33():
    _check_scaled("dcm-T33", "dense")


@pytest.mark.slow
def test_gain_scaling_scales_the_optimum_maglev_upper():
    base = _literature("maglev-upper")
    base.reference_designs = {}
    r0 = _solve(base, "dense")
    for beta in (1e-3, 1e3):
        r = _solve(gain_scaled(base, beta, "P", "C_k"), "dense")
        assert r.objective * beta == pytest.approx(r0.objective, rel=0.01), (beta, r.objective, r0.objective)


@pytest.mark.slow
@pytest.mark.parametrize("name, mode", [("fopdt", "dense"), ("dcm-ka-w8", "dense"), ("maglev-lower-extended", "design"),
                                        ("toolbox-1", "dense"), ("msf", "design")])
def test_frequency_scaling_keeps_the_optimum(name, mode):
    _check_scaled(name, mode)
