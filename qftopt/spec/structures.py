"""Controller structures: a compact spec form expanded at load time.

:func:`expand_controllers` turns the top-level ``controller:`` list into ordinary ``blocks``
and ``tunables`` entries, so everything downstream (the optimizer, the checker) sees only the
generic form and the structures need no code of their own there (the QFT spec kinds, the other
sugar, are in :mod:`qftopt.kinds.loop`). Each structure is documented with a YAML snippet in
``docs/spec.md``.

Structures (``k`` the gain, ``z`` real zeros, ``p`` real poles, ``(ωn, ζ)`` complex pairs):

- ``gain_zero_pole``: ``k · Π(s + z_i) · Π(s² + 2ζωn s + ωn²) / (s^I · Π(s + p_j) · Π(...))``
  (``form: root``, the default; ``k`` is the high-frequency gain of a proper controller), or
  ``k · Π(s/z_i + 1) · Π(s²/ωn² + 2ζ s/ωn + 1) / (s^I · Π(s/p_j + 1) · Π(...))`` (``form: bode``;
  ``k`` is the low-frequency gain);
- ``lead_lag``: ``gain_zero_pole`` in Bode form with one zero and one pole per section;
- ``pi``: ``kp + ki/s``; ``pid``: ``kp + ki/s + kd·s/(tf·s + 1)`` (derivative filter ``tf``);
- ``complex_pair``: a unity-DC-gain factor ``s²/ωn² + 2ζ s/ωn + 1`` (``role: zero``) or its
  inverse (``role: pole``);
- in a sampled spec (``sampling_time``), controllers written in ``z``
  (:mod:`qftopt.spec.z_structures`): ``z_gain_zero_pole``, ``k · Π(z − z_i) / ((z − 1)^I · Π(z − p_j))``,
  and ``z_pi``, the incremental PI ``u_k = u_{k−1} + kp·(e_k − e_{k−1}) + ki·T·e_k``.

A ``controller:`` entry of a sampled spec may name its ``discretization`` map
(:mod:`qftopt.spec.sampled`).
"""

from __future__ import annotations

import difflib
from typing import Any, Mapping

from qftopt.errors import SpecError

STRUCTURES = ("gain_zero_pole", "lead_lag", "pi", "pid", "complex_pair", "z_gain_zero_pole", "z_pi")

FREQ_DEFAULT = {"min": 0.01, "max": 1000.0, "unit": "rad/s"}
"""Default bounds of a real pole or zero or a natural frequency (rad/s)."""
GAIN_DEFAULT = {"min": 0.0, "max": 1000.0}
ZETA_DEFAULT = {"min": 0.05, "max": 2.0}
TF_DEFAULT = {"min": 1.0e-4, "max": 1.0, "unit": "s"}

TUNABLE_KEYS = ("min", "max", "unit", "fixed", "initial", "scale", "log", "description")

ENTRY_KEYS = {
    "gain_zero_pole": ("zeros", "poles", "complex_zeros", "complex_poles", "integrator", "form"),
    "lead_lag": ("sections",),
    "pi": (),
    "pid": ("filter",),
    "complex_pair": ("role",),
    "z_gain_zero_pole": ("zeros", "poles", "integrator"),
    "z_pi": (),
}
"""Structure-specific keys of a ``controller`` entry (besides name, structure, prefix, log, bounds)."""


def _typename(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(type(value), type(value).__name__)


def _count(entry: Mapping, key: str, path: str, default: int = 0, lo: int = 0, hi: int = 20) -> int:
    value = entry.get(key, default)
    if isinstance(value, bool) and key == "integrator":
        return int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SpecError(f"expected a whole number in [{lo}, {hi}], got {value!r}", f"{path}.{key}")
    return value


class _Builder:
    """Collects the tunables of one controller entry with their bounds and checks."""

    def __init__(self, entry: Mapping, path: str, prefix: str):
        self.entry, self.path, self.prefix = entry, path, prefix
        self.tunables: dict = {}
        self.used_keys: set = set()

    def add(self, suffix: str, group: str, default: Mapping, positive: str = "", log_ok: bool = True) -> str:
        """Add tunable ``prefix + suffix``; bounds from ``entry[suffix]``, else ``entry[group]``, else ``default``.

        ``positive`` (a description of the factor) demands ``min > 0``: the structure divides by the
        value or changes meaning at or below zero.
        """
        spec = dict(default)
        key_path = f"{self.path}"
        for key in (group, suffix):
            if key in self.entry:
                given = self.entry[key]
                self.used_keys.add(key)
                if not isinstance(given, Mapping):
                    raise SpecError(f"expected a mapping of tunable settings (min, max, ...), got "
                                    f"{_typename(given)}", f"{self.path}.{key}")
                for k in given:
                    if k not in TUNABLE_KEYS:
                        close = difflib.get_close_matches(str(k), TUNABLE_KEYS, n=1)
                        hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(TUNABLE_KEYS)}"
                        raise SpecError(f"unknown key {k!r}{hint}", f"{self.path}.{key}.{k}")
                spec.update(given)
                key_path = f"{self.path}.{key}"
        if log_ok and self.entry.get("log") is True and "log" not in (self.entry.get(suffix) or {}) \
                and "log" not in (self.entry.get(group) or {}):
            spec["log"] = True
        if positive:
            from qftopt.expressions.expr import constant_value

            lo = constant_value(spec["min"], f"{key_path}.min")
            if lo <= 0:
                raise SpecError(f"min {lo:g} allows {positive} at or below 0 (division by zero or a sign "
                                f"change that breaks the structure); give min > 0", f"{key_path}.min")
        name = self.prefix + suffix
        self.tunables[name] = spec
        return name


def _gain(b: _Builder, suffix: str = "k") -> str:
    name = b.add(suffix, suffix, GAIN_DEFAULT, log_ok=False)
    spec = b.tunables[name]
    from qftopt.expressions.expr import constant_value

    where = f"{b.path}.{suffix}" if suffix in b.entry else b.path
    lo = constant_value(spec["min"], f"{where}.min")
    hi = constant_value(spec["max"], f"{where}.max")
    if lo < 0 < hi:
        raise SpecError(f"the gain's bounds [{lo:g}, {hi:g}] include a sign change; give min ≥ 0 or max ≤ 0",
                        where)
    return name


def _gzp(b: _Builder, zeros: int, poles: int, czeros: int, cpoles: int, integrator: int, form: str) -> tuple:
    """Block text and high-frequency gain text of a gain-zero-pole controller."""
    k = _gain(b)
    num, den, hf_num, hf_den = [k], [], [k], []
    for i in range(1, zeros + 1):
        z = b.add(f"z{i}", "zero", FREQ_DEFAULT, positive="a zero")
        num.append(f"(s + {z})" if form == "root" else f"(s/{z} + 1)")
        hf_den.append(z)
    for i in range(1, poles + 1):
        p = b.add(f"p{i}", "pole", FREQ_DEFAULT, positive="a pole")
        den.append(f"(s + {p})" if form == "root" else f"(s/{p} + 1)")
        hf_num.append(p)
    for role, count, target, hf in (("zero", czeros, num, hf_den), ("pole", cpoles, den, hf_num)):
        for i in range(1, count + 1):
            wn = b.add(f"wn_{role}{i}", f"wn_{role}", FREQ_DEFAULT, positive=f"a complex {role} pair's ωn")
            zeta = b.add(f"zeta_{role}{i}", f"zeta_{role}", ZETA_DEFAULT,
                         positive="a damping ratio" if role == "pole" else "", log_ok=False)
            if form == "root":
                target.append(f"(s**2 + 2*{zeta}*{wn}*s + {wn}**2)")
            else:
                target.append(f"(s**2/{wn}**2 + 2*{zeta}*s/{wn} + 1)")
                hf.append(f"{wn}**2")
    if integrator:
        den.append("s" if integrator == 1 else f"s**{integrator}")
    text = "*".join(num) + ("/(" + "*".join(den) + ")" if den else "")
    if form == "root":
        hf_text = k
    else:
        hf_text = "*".join(hf_num) + ("/(" + "*".join(hf_den) + ")" if hf_den else "")
    return text, hf_text


def expand_controllers(data: Any, sampling_time: float | None = None) -> tuple[dict, dict, dict]:
    """Expand the ``controller`` list into blocks and tunables.

    Parameters
    ----------
    data : list or None
        The ``controller`` entries of a spec.
    sampling_time : float or None
        The spec's ``sampling_time`` (s), which the structures written in ``z`` need.

    Returns
    -------
    blocks : dict
        Block name → expression text.
    tunables : dict
        Tunable name → settings (``min``, ``max``, ...; validated later like any tunable).
    hf_gain : dict
        Block name → the expression text of its high-frequency gain (for ``objective: {hf_gain: name}``).

    Raises
    ------
    SpecError
        With the key path (``controller[0].pole.min``) on a bad entry.
    """
    if data is None:
        return {}, {}, {}
    if not isinstance(data, list) or not data:
        raise SpecError(f"expected a non-empty list of controller entries, got {_typename(data)}", "controller")
    blocks: dict = {}
    tunables: dict = {}
    hf: dict = {}
    for i, entry in enumerate(data):
        path = f"controller[{i}]"
        if not isinstance(entry, Mapping):
            raise SpecError(f"expected a mapping (name, structure, ...), got {_typename(entry)}", path)
        for key in ("name", "structure"):
            if key not in entry:
                raise SpecError(f"missing required key {key!r}", path)
        name = entry["name"]
        if not isinstance(name, str) or not name.isidentifier() or name == "s":
            raise SpecError(f"expected a block name (letters, digits, _), got {name!r}", f"{path}.name")
        if name in blocks:
            raise SpecError(f"duplicate controller name {name!r}", f"{path}.name")
        structure = entry["structure"]
        if structure not in STRUCTURES:
            close = difflib.get_close_matches(str(structure), STRUCTURES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise SpecError(f"expected one of {', '.join(STRUCTURES)}, got {structure!r}{hint}",
                            f"{path}.structure")
        prefix = entry.get("prefix", f"{name}_")
        if not isinstance(prefix, str) or (prefix and not prefix.isidentifier()):
            raise SpecError(f"expected a name prefix (letters, digits, _), got {prefix!r}", f"{path}.prefix")
        log = entry.get("log", False)
        if not isinstance(log, bool):
            raise SpecError(f"expected true or false, got {_typename(log)}", f"{path}.log")
        b = _Builder(entry, path, prefix)
        if structure == "gain_zero_pole":
            form = entry.get("form", "root")
            if form not in ("root", "bode"):
                raise SpecError(f"expected 'root' (k·Π(s+z)/Π(s+p)) or 'bode' (k·Π(s/z+1)/Π(s/p+1)), got {form!r}",
                                f"{path}.form")
            text, hf_text = _gzp(b, _count(entry, "zeros", path), _count(entry, "poles", path),
                                 _count(entry, "complex_zeros", path), _count(entry, "complex_poles", path),
                                 _count(entry, "integrator", path, 0, 0, 3), form)
        elif structure == "lead_lag":
            n = _count(entry, "sections", path, 1, 1, 10)
            text, hf_text = _gzp(b, n, n, 0, 0, 0, "bode")
        elif structure == "pi":
            kp, ki = _gain(b, "kp"), _gain(b, "ki")
            text, hf_text = f"({kp}*s + {ki})/s", kp
        elif structure == "pid":
            kp, ki, kd = _gain(b, "kp"), _gain(b, "ki"), _gain(b, "kd")
            filt = entry.get("filter", True)
            if not isinstance(filt, bool):
                raise SpecError(f"expected true or false, got {_typename(filt)}", f"{path}.filter")
            if filt:
                tf = b.add("tf", "tf", TF_DEFAULT, positive="a derivative filter time constant")
                text, hf_text = f"{kp} + {ki}/s + {kd}*s/({tf}*s + 1)", f"({kp} + {kd}/{tf})"
            else:
                raise SpecError("a PID without derivative filter is improper (its gain grows without bound); "
                                "use filter: true", f"{path}.filter")
        elif structure.startswith("z_"):
            from qftopt.spec import z_structures

            text, hf_text = z_structures.expand(structure, b, entry, path, sampling_time)
        else:  # complex_pair
            role = entry.get("role", "pole")
            if role not in ("zero", "pole"):
                raise SpecError(f"expected 'zero' or 'pole', got {role!r}", f"{path}.role")
            wn = b.add("wn", "wn", FREQ_DEFAULT, positive="a natural frequency")
            zeta = b.add("zeta", "zeta", ZETA_DEFAULT, positive="a damping ratio" if role == "pole" else "",
                         log_ok=False)
            factor = f"(s**2/{wn}**2 + 2*{zeta}*s/{wn} + 1)"
            text, hf_text = (factor, f"1/{wn}**2") if role == "zero" else (f"1/{factor}", f"{wn}**2")
        allowed = {"name", "structure", "prefix", "log", "description", "discretization"} | set(ENTRY_KEYS[structure])
        for key in entry:
            if key not in allowed and key not in b.used_keys:
                suffixes = sorted({k[len(prefix):] for k in b.tunables} | _groups(structure))
                raise SpecError(f"unknown key {key!r} for a {structure!r} controller; structure keys: "
                                f"{', '.join(ENTRY_KEYS[structure]) or '-'}; bounds keys: {', '.join(suffixes)}",
                                f"{path}.{key}")
        for t in b.tunables:
            if t in tunables:
                raise SpecError(f"tunable name {t!r} is generated twice; give a different prefix", f"{path}.prefix")
        blocks[name] = text
        tunables.update(b.tunables)
        hf[name] = hf_text
    return blocks, tunables, hf


def _groups(structure: str) -> set:
    return {"gain_zero_pole": {"k", "zero", "pole", "wn_zero", "zeta_zero", "wn_pole", "zeta_pole"},
            "lead_lag": {"k", "zero", "pole"}, "pi": {"kp", "ki"}, "pid": {"kp", "ki", "kd", "tf"},
            "complex_pair": {"wn", "zeta"}, "z_gain_zero_pole": {"k", "zero", "pole"}, "z_pi": {"kp", "ki"}}[structure]
