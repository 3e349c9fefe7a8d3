"""QFT spec kinds: a spec written on the ``loop:`` description, expanded at load time.

:func:`expand_spec_item` turns a spec of a QFT kind (``robust_stability``, ``sensitivity``,
...) into the generic ``upper`` / ``lower`` / ``spread`` specs on expressions of the loop, so
everything downstream (the optimizer, the checker, the certifier) sees only generic kinds.
"""

from __future__ import annotations

from typing import Any, Mapping

from qftopt.errors import SpecError, typename as _typename

QFT_KINDS = {
    "robust_stability": ("L", "({L})/(1 + ({L}))", "|L/(1+L)|"),
    "sensor_noise": ("L", "({L})/(1 + ({L}))", "|L/(1+L)| (sensor noise to output)"),
    "sensitivity": ("L", "1/(1 + ({L}))", "|1/(1+L)| (output disturbance)"),
    "output_disturbance": ("L", "1/(1 + ({L}))", "|1/(1+L)|"),
    "input_disturbance": ("LP", "({P})/(1 + ({L}))", "|P/(1+L)|"),
    "control_effort": ("LC", "({C})/(1 + ({L}))", "|C/(1+L)|"),
    "tracking": ("LF", "({F})*({L})/(1 + ({L}))", "|T_L| ≤ |F L/(1+L)| ≤ |T_U|"),
    "tracking_spread": ("L", "({L})/(1 + ({L}))", "spread of |L/(1+L)| ≤ |T_U/T_L|"),
}
"""QFT kind → (loop entries needed, expression template, meaning)."""

LOOP_KEYS = ("L", "P", "C", "F")


def loop_description(data: Any) -> dict:
    """Validate the ``loop`` mapping (``L``, ``P``, ``C``, ``F``: expressions); ``L`` defaults to ``C*P``.

    Returns name → expression text; names are checked later against the blocks.
    """
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping such as {{L: L, P: P, C: Gc}}, got {_typename(data)}", "loop")
    out = {}
    for key, value in data.items():
        if key not in LOOP_KEYS:
            raise SpecError(f"unknown key {key!r}; allowed: {', '.join(LOOP_KEYS)} (loop, plant, controller, "
                            "prefilter)", f"loop.{key}")
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise SpecError(f"expected an expression (usually a block name), got {_typename(value)}", f"loop.{key}")
        out[key] = str(value)
    if "L" not in out:
        if "C" in out and "P" in out:
            out["L"] = f"({out['C']})*({out['P']})"
        else:
            raise SpecError("missing 'L' (the loop transfer function); give L, or C and P", "loop")
    return out


def expand_spec_item(item: Any, loop: dict, path: str) -> list:
    """One spec entry → the generic entries it stands for (a QFT kind expands; generic ones pass).

    ``tracking`` becomes two entries, ``<name>_upper`` and ``<name>_lower``; its prefilter is
    the item's ``prefilter`` key or the loop's ``F``.
    """
    if not isinstance(item, Mapping) or not isinstance(item.get("kind"), str) or item["kind"] not in QFT_KINDS:
        return [item]
    kind = item["kind"]
    needs, template, _ = QFT_KINDS[kind]
    if "expr" in item:
        raise SpecError(f"a {kind!r} spec takes its expression from the loop description; remove 'expr' or "
                        "use kind upper/lower/spread", f"{path}.expr")
    if not loop:
        raise SpecError(f"a {kind!r} spec needs a top-level 'loop:' description, e.g. loop: {{L: L, P: P, C: Gc}}",
                        f"{path}.kind")
    terms = dict(loop)
    if kind == "tracking" and "prefilter" in item:
        terms["F"] = str(item["prefilter"])
    for key in needs:
        if key not in terms:
            what = {"P": "the plant P", "C": "the controller C", "F": "the prefilter F (loop.F or prefilter:)"}[key]
            raise SpecError(f"a {kind!r} spec needs {what} in the loop description", f"{path}.kind")
    expr = template.format(**terms)
    base = {k: v for k, v in item.items() if k not in ("kind", "prefilter")}
    if kind == "tracking":
        for key in ("upper", "lower"):
            if key not in item:
                raise SpecError(f"missing required key {key!r} for a 'tracking' spec", path)
        if "bound" in item:
            raise SpecError("a 'tracking' spec takes upper and lower, not 'bound'", f"{path}.bound")
        common = {k: v for k, v in base.items() if k not in ("upper", "lower", "name")}
        name = item.get("name")
        return [{**common, "name": f"{name}_upper", "kind": "upper", "expr": expr, "bound": item["upper"]},
                {**common, "name": f"{name}_lower", "kind": "lower", "expr": expr, "bound": item["lower"]}]
    generic = "spread" if kind == "tracking_spread" else "upper"
    return [{**base, "kind": generic, "expr": expr}]
