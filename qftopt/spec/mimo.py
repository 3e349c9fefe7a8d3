"""A square multivariable loop: ``plant:``, a matrix ``controller:`` and an optional ``prefilter:``.

The description (``docs/spec.md``, *MIMO loops*) is expanded when the spec is loaded, in two
steps:

1. :func:`expand` rewrites the mapping: every plant, controller and prefilter entry becomes a
   block (``P_i_j``; a controller structure keeps its name, ``G1``), the structures go to the
   ordinary ``controller:`` list, and the closed-loop elements the spec names (``S[1,2]``,
   ``T[i,j]``, ``SP[i,j]``, ``GS[i,j]``, ``L[i]``, ``Peq[i]``, and the entries ``P[i,j]``,
   ``G[i,j]``, ``F[i,j]``) become blocks derived once by sympy on the entries' names
   (:mod:`qftopt.expressions.matrix`), written in expressions as ``S_1_2``;
2. :meth:`Plan.finish`, once the parameters are read, derives the characteristic polynomial
   ``χ = φ_P·φ_G·det(I + PG)`` (:mod:`qftopt.spec.mimo_poles`) and returns the
   :class:`MimoLoop` every stage consumes.

Indices are 1-based, as in the QFT literature.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

from qftopt.errors import SpecError, typename
from qftopt.expressions import expr as ex
from qftopt.expressions.matrix import DET, closed_loop_formulas, loop_pattern
from qftopt.spec import mimo_poles as mp
from qftopt.spec import structures as st

MAX_SIZE = 4
"""The largest loop (``n × n``)."""

ELEMENTS = {"S": 2, "T": 2, "SP": 2, "GS": 2, "L": 1, "Peq": 1, "P": 2, "G": 2, "F": 2}
"""Element name → its number of indices."""

DETERMINANT = "det_I_PG"
"""The block holding ``det(I + PG)``."""

CHARACTERISTIC = "characteristic"
"""The name of the closed-loop characteristic function among a spec's stability functions."""

CONTROLLER_KEYS = ("diagonal", "matrix", "precompensator")
STATE_SPACE_KEYS = ("A", "B", "C", "D")

_REFERENCE = re.compile(r"\b([A-Za-z_]\w*)\s*\[([^\[\]]*)\]")


@dataclass
class MimoLoop:
    """A square loop ``y = P·u``, ``u = G·(F·r − y)``, as every stage sees it.

    Attributes
    ----------
    size : int
    plant, controller : tuple of tuple
        Block names of the entries (``None`` for a zero entry); the controller is the loop's
        (``G_α·G_β`` with a precompensator).
    prefilter : tuple of tuple or None
        Block names, or ``None`` for ``F = I``.
    diagonal : bool
        Whether the designed controller is diagonal.
    loop_entries : tuple of str
        The controller entries a loop ``i`` is shaped with (``G[i,i]``), by loop.
    rational : bool
        No delay and no measured block in the plant: ``characteristic`` is exact.
    characteristic : Node or None
        ``χ(s)`` (rational loops): a polynomial whose roots are the closed-loop poles.
    open_loop_poles : Node or None
        ``φ_P·φ_G`` (delays and measured blocks taken as opaque factors): its roots in the right
        half plane are the open-loop poles the Nyquist count on ``det(I + PG)`` needs.
    rhp_poles : int
        Right-half-plane poles declared by the plant's measured blocks.
    state_space : bool
        Whether the plant was given in state space (its pole polynomial ``det(sI − A)``).
    elements : dict
        Element as written (``"S[1,2]"``) → block name, for the elements the spec uses.
    """

    size: int
    plant: tuple
    controller: tuple
    prefilter: tuple | None
    diagonal: bool
    loop_entries: tuple
    rational: bool
    characteristic: Any = field(default=None, repr=False)
    open_loop_poles: Any = field(default=None, repr=False)
    rhp_poles: int = 0
    state_space: bool = False
    elements: dict = field(default_factory=dict)

    def stability_functions(self) -> dict:
        """Name → expression whose poles decide closed-loop stability: ``1/χ`` for a rational
        loop; ``1/det(I + PG)`` otherwise (no finite pole list: the checker counts by Nyquist,
        :mod:`qftopt.verify.mimo_stability`; the optimizer's rows use its Padé model)."""
        if self.rational:
            return {CHARACTERISTIC: ex.Bin("/", ex.Num(1.0), self.characteristic)}
        return {"det(I + PG)": ex.parse(f"1/{DETERMINANT}")}

    def element(self, name: str) -> str:
        """The block of an element as written (``S[1,2]``)."""
        return self.elements[name]


def is_mimo(data: Mapping) -> bool:
    """Whether a spec mapping describes a multivariable loop (it has ``plant:``)."""
    return isinstance(data, Mapping) and "plant" in data


@dataclass
class Plan:
    """What :func:`expand` decided, finished into a :class:`MimoLoop` once parameters are read."""

    size: int
    plant: tuple
    controller: tuple
    designed: tuple
    precompensator: tuple | None
    prefilter: tuple | None
    diagonal: bool
    elements: dict
    state_space: tuple | None = None

    def finish(self, spec) -> MimoLoop:
        """The loop's description with its characteristic polynomial (sympy, once).

        Raises
        ------
        SpecError
            ``plant``: an entry depends on a tunable.
        """
        import sympy as sp

        for i, row in enumerate(self.plant):
            for j, name in enumerate(row):
                if name is not None and _reaches(spec, ex.Name(name), set(spec.tunables)):
                    raise SpecError("a plant entry may depend on s and parameters only, not on tunables",
                                    f"plant[{i}][{j}]")
        measured = {m: spec.measured[m].origin_poles for m in spec.measured}
        entries = [n for row in self.plant + (self.precompensator or ()) for n in row if n is not None]
        reached = set(entries).union(*[ex.reachable_names(ex.Name(n), spec.blocks) for n in entries])
        delayed = any(ex.has_delay(spec.blocks[n], spec.blocks) for n in entries if n in spec.blocks)
        rational = not delayed and not (reached & set(spec.measured))
        ctx = mp.SympyContext(spec.parameters, spec.blocks, measured)
        s = ctx.s
        if self.state_space is not None:
            A, B, C, D = (sp.Matrix([[ctx(ex.parse(v)) for v in row] for row in m]) for m in self.state_space)
            phi_p, m_p = mp.state_space_polynomials(A, B, C, D, s)
        else:
            P = sp.Matrix([[ctx(ex.Name(n)) if n is not None else 0 for n in row] for row in self.plant])
            phi_p, m_p = mp.minor_polynomials(P, s)
        m_pre = None
        phi_pre = sp.Integer(1)
        if self.precompensator is not None:
            Ga = sp.Matrix([[ctx(ex.Name(n)) if n is not None else 0 for n in row] for row in self.precompensator])
            phi_pre, m_pre = mp.minor_polynomials(Ga, s)
        trees = mp.TreeBuilder()
        plant = {k: trees.polynomial(v, s) for k, v in m_p.items()}
        plant[((), ())] = trees.polynomial(phi_p, s)
        pre = None
        if m_pre is not None:
            pre = {k: trees.polynomial(v, s) for k, v in m_pre.items()}
            pre[((), ())] = trees.polynomial(phi_pre, s)
        designed = [[spec.blocks[n] if n is not None else None for n in row] for row in self.designed]
        control = mp.controller_minors(designed, spec.blocks)
        chi = mp.characteristic(plant, pre, control, self.size) if rational else None
        rhp = sum(spec.measured[m].rhp_poles for m in sorted(reached & set(spec.measured)))
        poles = mp.balanced("*", [plant[((), ())]] + ([pre[((), ())]] if pre else []) + [control[((), ())]])
        loops = tuple(self.designed[i][i] for i in range(self.size))
        return MimoLoop(self.size, self.plant, self.controller, self.prefilter, self.diagonal, loops, rational,
                        chi, poles, rhp, self.state_space is not None, dict(self.elements))


def _reaches(spec, node, names: set) -> bool:
    return node is not None and bool(ex.reachable_names(node, spec.blocks) & names)


# --------------------------------------------------------------------------- expansion


def expand(data: Mapping) -> tuple:
    """Rewrite a spec mapping with ``plant:`` into the generic form, and the plan of its loop.

    Returns
    -------
    data : dict
        Without ``plant`` and ``prefilter``; the entries and elements as ``blocks``, the
        controller (and prefilter) structures as the ``controller`` list, element references
        in ``specs``, ``blocks``, ``views`` and ``reference_designs`` rewritten to block names.
    plan : Plan

    Raises
    ------
    SpecError
        With the key path, for a plant that is not square or larger than 4 × 4, a bad entry,
        a bad element reference (``specs[2].expr: S[3,1]: index 3 is outside 1..2``).
    """
    out = dict(data)
    blocks = dict(_mapping(out.get("blocks"), "blocks"))
    structures: list = []
    taken = set(blocks) | set(_mapping(out.get("parameters"), "parameters")) | set(
        _mapping(out.get("tunables"), "tunables"))
    plant, state_space = _plant(out.pop("plant"), blocks, taken)
    n = len(plant)
    ctrl = out.get("controller")
    if ctrl is None:
        raise SpecError("a plant needs a controller: {diagonal: [...]} or {matrix: [[...]]}", "controller")
    if not isinstance(ctrl, Mapping):
        raise SpecError(f"with a plant, expected a mapping {{diagonal: [...]}} or {{matrix: [[...]]}}, got "
                        f"{typename(ctrl)}", "controller")
    _keys(ctrl, "controller", CONTROLLER_KEYS)
    if ("diagonal" in ctrl) == ("matrix" in ctrl):
        raise SpecError("give one of diagonal: (a list of n entries) or matrix: (n rows of n entries)", "controller")
    designed, diagonal = _controller(ctrl, n, "controller", "G", blocks, structures, taken)
    pre = None
    controller = designed
    if "precompensator" in ctrl:
        pre = _matrix(ctrl["precompensator"], n, "controller.precompensator", "Ga", blocks, structures, taken,
                      fixed=True)
        controller = _product(pre, designed, "G", blocks, taken)
    prefilter = None
    if out.get("prefilter") is not None:
        prefilter, _ = _controller(out["prefilter"], n, "prefilter", "F", blocks, structures, taken, matrix_ok=True)
    out.pop("prefilter", None)
    pattern = tuple(tuple(e is not None for e in row) for row in plant)
    gpat = tuple(tuple(e is not None for e in row) for row in controller)
    fpat = tuple(tuple(e is not None for e in row) for row in prefilter) if prefilter is not None else None
    formulas = closed_loop_formulas(n, pattern, gpat, fpat)
    names = {f"P_{i + 1}_{j + 1}": plant[i][j] for i in range(n) for j in range(n) if plant[i][j]}
    names.update({f"G_{i + 1}_{j + 1}": controller[i][j] for i in range(n) for j in range(n) if controller[i][j]})
    if prefilter is not None:
        names.update({f"F_{i + 1}_{j + 1}": prefilter[i][j] for i in range(n) for j in range(n) if prefilter[i][j]})
    lpat = loop_pattern(pattern, gpat)
    for i in range(n):
        for j in range(n):
            if lpat[i][j]:
                name = _fresh(f"PG_{i + 1}_{j + 1}", taken)
                terms = [f"{plant[i][k]}*{controller[k][j]}" for k in range(n) if plant[i][k] and controller[k][j]]
                blocks[name] = " + ".join(terms)
                names[f"PG_{i + 1}_{j + 1}"] = name
    names[DET] = _fresh(DETERMINANT, taken)
    blocks[names[DET]] = _rename(formulas.determinant, names)
    elements: dict = {}
    matrices = {"P": plant, "G": controller, "F": prefilter}

    def element(kind: str, index: tuple, path: str) -> str:
        key = f"{kind}[{','.join(str(i) for i in index)}]"
        if key in elements:
            return elements[key]
        if kind in matrices:
            m = matrices[kind]
            if m is None:  # F = I
                value = "1" if index[0] == index[1] else "0"
            else:
                value = m[index[0] - 1][index[1] - 1] or "0"
            elements[key] = value
            return value
        if key not in formulas.elements:
            raise SpecError(f"{key}: loop {index[0]}'s controller entry G[{index[0]},{index[0]}] is zero, so it has "
                            "no equivalent plant", path)
        name = _fresh(f"{kind}_{'_'.join(str(i) for i in index)}", taken)
        blocks[name] = _rename(formulas.elements[key], names)
        elements[key] = name
        return name

    for kind in ("S", "T", "SP", "GS"):  # every element is a block, for the views and the Python API
        for i in range(1, n + 1):
            for j in range(1, n + 1):
                element(kind, (i, j), "plant")
    for i in range(1, n + 1):
        element("L", (i,), "plant")
        if controller[i - 1][i - 1]:
            element("Peq", (i,), "plant")
    rewrite = _Rewriter(n, element)
    out["specs"] = rewrite.specs(out.get("specs"))
    for name, text in list(blocks.items()):
        if isinstance(text, str) and name not in names.values():
            blocks[name] = rewrite.text(text, f"blocks.{name}")
    if isinstance(out.get("views"), Mapping):
        out["views"] = {k: rewrite.text(v, f"views.{k}") if isinstance(v, str) else v for k, v in out["views"].items()}
    out["blocks"] = blocks
    if structures:
        out["controller"] = structures
    else:
        out.pop("controller", None)
    loops = tuple(tuple(row) for row in designed)
    plan = Plan(n, tuple(tuple(r) for r in plant), tuple(tuple(r) for r in controller), loops,
                tuple(tuple(r) for r in pre) if pre is not None else None,
                tuple(tuple(r) for r in prefilter) if prefilter is not None else None, diagonal, elements,
                state_space)
    return out, plan


class _Rewriter:
    """Element references (``S[1,2]``) in expression texts → block names, checked."""

    def __init__(self, n: int, element):
        self.n, self.element = n, element

    def text(self, value: Any, path: str) -> Any:
        """``value`` with every element reference replaced (non-strings unchanged)."""
        if not isinstance(value, str) or "[" not in value:
            return value

        def repl(m):
            kind, inside = m.group(1), m.group(2)
            if kind not in ELEMENTS:
                close = difflib.get_close_matches(kind, list(ELEMENTS), n=1)
                hint = f"; did you mean {close[0]}?" if close else ""
                listing = ", ".join(f"{k}[i,j]" if a == 2 else f"{k}[i]" for k, a in ELEMENTS.items())
                raise SpecError(f"unknown element {kind}[{inside}]{hint}; the elements are {listing}", path)
            parts = [p.strip() for p in inside.split(",")]
            arity = ELEMENTS[kind]
            if len(parts) != arity:
                want = "two indices, e.g. S[1,2]" if arity == 2 else "one index, e.g. L[1]"
                raise SpecError(f"{kind}[{inside}]: {kind} takes {want}", path)
            index = []
            for p in parts:
                if not p.isdigit():
                    raise SpecError(f"{kind}[{inside}]: expected whole-number indices (1-based), got {p!r}", path)
                k = int(p)
                if not 1 <= k <= self.n:
                    raise SpecError(f"{kind}[{inside}]: index {k} is outside 1..{self.n} (the loop is "
                                    f"{self.n} x {self.n}; indices are 1-based)", path)
                index.append(k)
            return self.element(kind, tuple(index), path)

        def wrapped(m):
            name = repl(m)
            return name if name.isidentifier() else f"({name})"

        return _REFERENCE.sub(wrapped, value)

    def specs(self, data: Any) -> Any:
        """The ``specs`` list with element references in its expressions replaced."""
        if not isinstance(data, list):
            return data
        out = []
        for i, item in enumerate(data):
            if isinstance(item, Mapping):
                item = {k: self.text(v, f"specs[{i}].{k}") if k in ("expr", "prefilter") else v for k, v in item.items()}
            out.append(item)
        return out


def _rename(text: str, names: Mapping) -> str:
    def repl(m):
        word = m.group(0)
        return names.get(word, word)

    return re.sub(r"\b[A-Za-z_]\w*\b", repl, text)


def _fresh(name: str, taken: set) -> str:
    if name in taken:
        raise SpecError(f"the name {name!r} is generated by the loop description (plant:, controller:); rename the "
                        "parameter, tunable or block of that name", "plant")
    taken.add(name)
    return name


def _keys(data: Mapping, path: str, allowed: tuple) -> None:
    for key in data:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(allowed)}"
            raise SpecError(f"unknown key {key!r}{hint}", f"{path}.{key}")


def _mapping(data: Any, path: str) -> Mapping:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise SpecError(f"expected a mapping, got {typename(data)}", path)
    return data


def _is_control(value: Any, kind: str) -> bool:
    return type(value).__module__.split(".")[0] == "control" and type(value).__name__ == kind


def _plant(data: Any, blocks: dict, taken: set) -> tuple:
    """The plant's entry blocks (rows; ``None`` for a zero entry) and its state-space texts."""
    if _is_control(data, "StateSpace"):
        data = {k: [[repr(float(v)) for v in row] for row in getattr(data, k)] for k in STATE_SPACE_KEYS}
    if _is_control(data, "TransferFunction"):
        from qftopt.spec.tf_text import tf_to_expr

        data = [[tf_to_expr(data[i, j], f"plant[{i}][{j}]") for j in range(data.ninputs)] for i in range(data.noutputs)]
    if isinstance(data, Mapping) and "frd" not in data:
        return _state_space(data, blocks, taken)
    if not isinstance(data, list) or not data or not all(isinstance(r, list) for r in data):
        raise SpecError(f"expected the plant as a list of rows (an n x n matrix, n <= {MAX_SIZE}) or a state-space "
                        f"mapping {{A, B, C, D}}, got {typename(data)}", "plant")
    n = len(data)
    _square(data, n, "plant")
    out = []
    for i, row in enumerate(data):
        names = []
        for j, entry in enumerate(row):
            path = f"plant[{i}][{j}]"
            if _is_control(entry, "TransferFunction"):
                from qftopt.spec.tf_text import tf_to_expr

                entry = tf_to_expr(entry, path)
            if _is_zero(entry):
                names.append(None)
                continue
            if not isinstance(entry, (str, int, float, Mapping)) or isinstance(entry, bool):
                raise SpecError(f"expected an expression in s and parameters, a measured block {{frd: file.csv}} or "
                                f"0, got {typename(entry)}", path)
            if isinstance(entry, str):
                ex.parse(entry, path)
            name = _fresh(f"P_{i + 1}_{j + 1}", taken)
            blocks[name] = entry if isinstance(entry, Mapping) else str(entry)
            names.append(name)
        out.append(names)
    return out, None


def _square(data: list, n: int, path: str) -> None:
    if n > MAX_SIZE:
        raise SpecError(f"a {n} x {n} {path}: loops up to {MAX_SIZE} x {MAX_SIZE} are supported", path)
    for i, row in enumerate(data):
        if not isinstance(row, list):
            raise SpecError(f"expected a row (a list of {n} entries), got {typename(row)}", f"{path}[{i}]")
        if len(row) != n:
            entries = "entry" if len(row) == 1 else "entries"
            raise SpecError(f"the {path} must be square (n x n): row {i + 1} has {len(row)} {entries}, there are {n} "
                            "rows", f"{path}[{i}]")


def _is_zero(entry: Any) -> bool:
    if isinstance(entry, bool) or isinstance(entry, Mapping):
        return False
    if isinstance(entry, (int, float)):
        return entry == 0
    if isinstance(entry, str):
        try:
            return ex.constant_value(entry) == 0
        except SpecError:
            return False
    return False


def _state_space(data: Mapping, blocks: dict, taken: set) -> tuple:
    _keys(data, "plant", STATE_SPACE_KEYS)
    for key in ("A", "B", "C"):
        if key not in data:
            raise SpecError(f"a state-space plant needs A, B and C (D defaults to 0); missing {key}", "plant")
    mats = {}
    for key in STATE_SPACE_KEYS:
        m = data.get(key)
        if m is None:
            continue
        if not isinstance(m, list) or not m or not all(isinstance(r, list) and r for r in m):
            raise SpecError(f"expected a matrix (a list of rows), got {typename(m)}", f"plant.{key}")
        width = len(m[0])
        for i, r in enumerate(m):
            if len(r) != width:
                raise SpecError(f"row {i + 1} has {len(r)} entries, row 1 has {width}", f"plant.{key}[{i}]")
            for j, v in enumerate(r):
                if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                    raise SpecError(f"expected a number or an expression of parameters, got {typename(v)}",
                                    f"plant.{key}[{i}][{j}]")
                node = ex.parse(v, f"plant.{key}[{i}][{j}]")
                if ex.S in ex.names(node) or ex.delays(node):
                    raise SpecError("a state-space entry is a number or an expression of parameters (no s, no delay)",
                                    f"plant.{key}[{i}][{j}]")
        mats[key] = [[str(v) for v in r] for r in m]
    nx = len(mats["A"])
    if len(mats["A"][0]) != nx:
        raise SpecError(f"A must be square, got {nx} x {len(mats['A'][0])}", "plant.A")
    if len(mats["B"]) != nx:
        raise SpecError(f"B must have {nx} rows (one per state), got {len(mats['B'])}", "plant.B")
    m_in, p_out = len(mats["B"][0]), len(mats["C"])
    if len(mats["C"][0]) != nx:
        raise SpecError(f"C must have {nx} columns (one per state), got {len(mats['C'][0])}", "plant.C")
    if m_in != p_out:
        raise SpecError(f"the plant must be square: {m_in} inputs (B) and {p_out} outputs (C)", "plant")
    if p_out > MAX_SIZE:
        raise SpecError(f"a {p_out} x {p_out} plant: loops up to {MAX_SIZE} x {MAX_SIZE} are supported", "plant")
    if "D" not in mats:
        mats["D"] = [["0"] * m_in for _ in range(p_out)]
    elif len(mats["D"]) != p_out or len(mats["D"][0]) != m_in:
        raise SpecError(f"D must be {p_out} x {m_in}", "plant.D")
    texts = _state_space_texts(mats)
    out = []
    for i in range(p_out):
        names = []
        for j in range(m_in):
            if texts[i][j] is None:
                names.append(None)
                continue
            name = _fresh(f"P_{i + 1}_{j + 1}", taken)
            blocks[name] = texts[i][j]
            names.append(name)
        out.append(names)
    return out, tuple(tuple(tuple(r) for r in mats[k]) for k in STATE_SPACE_KEYS)


def _state_space_texts(mats: dict) -> list:
    """Each entry ``C·adj(sI − A)·B + D·det(sI − A)`` over ``det(sI − A)`` as text (sympy; the
    parameters stay names)."""
    import sympy as sp

    s = sp.Symbol(ex.S)

    def value(text):
        return sp.sympify(ex.to_text(ex.parse(text)), rational=True)

    A, B, C, D = (sp.Matrix([[value(v) for v in r] for r in mats[k]]) for k in STATE_SPACE_KEYS)
    entries = mp.state_space_entries(A, B, C, D, s)
    den = f"({sp.sstr(entries[0][0][1], order='none')})"
    return [[None if num == 0 else f"({sp.sstr(num, order='none')})/{den}" for num, _ in row] for row in entries]


def _controller(data: Any, n: int, path: str, prefix: str, blocks: dict, structures: list, taken: set,
                matrix_ok: bool = False) -> tuple:
    """The entry blocks of a controller or prefilter (``{diagonal: [...]}``, ``{matrix: [[...]]}``,
    or for a prefilter also a plain list of rows) and whether it is diagonal."""
    if matrix_ok and isinstance(data, list):
        data = {"matrix": data}
    if not isinstance(data, Mapping):
        raise SpecError(f"expected {{diagonal: [...]}} or {{matrix: [[...]]}}, got {typename(data)}", path)
    if path != "controller":
        _keys(data, path, ("diagonal", "matrix"))
        if ("diagonal" in data) == ("matrix" in data):
            raise SpecError("give one of diagonal: (a list of n entries) or matrix: (n rows of n entries)", path)
    if "diagonal" in data:
        diag = data["diagonal"]
        if not isinstance(diag, list):
            raise SpecError(f"expected a list of {n} entries, got {typename(diag)}", f"{path}.diagonal")
        if len(diag) != n:
            raise SpecError(f"expected {n} entries (one per loop of the {n} x {n} plant), got {len(diag)}",
                            f"{path}.diagonal")
        out = [[None] * n for _ in range(n)]
        for i, entry in enumerate(diag):
            out[i][i] = _entry(entry, f"{path}.diagonal[{i}]", f"{prefix}{i + 1}", blocks, structures, taken)
        return out, True
    return _matrix(data["matrix"], n, f"{path}.matrix", prefix, blocks, structures, taken), False


def _matrix(data: Any, n: int, path: str, prefix: str, blocks: dict, structures: list, taken: set,
            fixed: bool = False) -> list:
    if not isinstance(data, list) or not all(isinstance(r, list) for r in data):
        raise SpecError(f"expected {n} rows of {n} entries, got {typename(data)}", path)
    if len(data) != n:
        raise SpecError(f"expected {n} rows (the plant is {n} x {n}), got {len(data)}", path)
    _square(data, n, path)
    out = []
    for i, row in enumerate(data):
        out.append([_entry(e, f"{path}[{i}][{j}]", f"{prefix}{i + 1}{j + 1}" if not fixed else f"{prefix}_{i + 1}_{j + 1}",
                           blocks, structures, taken, fixed) for j, e in enumerate(row)])
    return out


def _entry(entry: Any, path: str, default: str, blocks: dict, structures: list, taken: set,
           fixed: bool = False) -> str | None:
    """One controller or prefilter entry as a block name (``None`` for 0)."""
    if isinstance(entry, Mapping):
        if fixed:
            raise SpecError("a precompensator entry is a fixed expression (a number or an expression of s and "
                            "parameters), not a structure", path)
        entry = dict(entry)
        entry.setdefault("name", default)
        try:
            blocks_made, tunables_made, _ = st.expand_controllers([entry])
        except SpecError as err:
            raise SpecError(err.message, path + err.path[len("controller[0]"):]) from None
        for name in list(blocks_made) + list(tunables_made):
            if name in taken:
                raise SpecError(f"{name!r} is generated by this controller entry and is already a name of the spec",
                                f"{path}.name")
            taken.add(name)
        structures.append(entry)
        return entry["name"]
    if _is_zero(entry):
        return None
    if isinstance(entry, bool) or not isinstance(entry, (str, int, float)):
        raise SpecError(f"expected a controller structure (a mapping), an expression or 0, got {typename(entry)}", path)
    ex.parse(entry, path)
    name = _fresh(default, taken)
    blocks[name] = str(entry)
    return name


def _product(pre: list, designed: list, prefix: str, blocks: dict, taken: set) -> list:
    """The loop's controller ``G_α·G_β`` entry by entry, as blocks."""
    n = len(pre)
    out = []
    for i in range(n):
        row = []
        for j in range(n):
            terms = [f"{pre[i][k]}*{designed[k][j]}" for k in range(n) if pre[i][k] and designed[k][j]]
            if not terms:
                row.append(None)
                continue
            name = _fresh(f"{prefix}_{i + 1}_{j + 1}", taken)
            blocks[name] = " + ".join(terms)
            row.append(name)
        out.append(row)
    return out
