"""The expression language: rational arithmetic on numbers, names and ``s``, and time delays.

An expression such as ``"(Kp*s + Ki)/s"`` is parsed once with :mod:`ast` against a
whitelist (numbers, names, ``+ - * /``, ``**`` with an integer exponent, unary ``+ -``,
parentheses, and ``exp(-tau*s)``, a delay of ``tau`` seconds) into a small immutable tree.
Nothing is ever passed to ``eval``.

The tree is evaluated by interchangeable *backends*: an object with the methods of
:class:`Ops` (or :class:`OperatorOps`, for values with Python's arithmetic operators). Those
in the package:

- :class:`NumpyOps` in this module: complex numpy arrays that broadcast over members and
  frequencies (the checker's evaluator);
- :class:`qftopt.expressions.zpk.ZpkOps`: exact zero/pole/gain ratios, used for closed-loop poles;
- :mod:`qftopt.synthesis.nlp`: CasADi real/imaginary pairs (the optimizer's evaluator);
- :mod:`qftopt.synthesis.infeasibility`: complex values with gradients over boxes of tunables
  (the infeasibility proof);
- :mod:`qftopt.certify.jets` and :mod:`qftopt.certify.polynomial`: interval jets and exact
  polynomial forms (the certifier).
"""

from __future__ import annotations

import ast
import weakref
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from qftopt.errors import SpecError

S = "s"
"""The Laplace variable's reserved name."""


@dataclass(frozen=True)
class Num:
    """A numeric constant."""

    value: float


@dataclass(frozen=True)
class Name:
    """A reference to a parameter, tunable, block or the Laplace variable ``s``."""

    id: str


@dataclass(frozen=True)
class Bin:
    """A binary operation; ``op`` is one of ``+ - * /``."""

    op: str
    left: Any
    right: Any


@dataclass(frozen=True)
class Neg:
    """Unary minus."""

    operand: Any


@dataclass(frozen=True)
class Pow:
    """Integer power ``base ** exponent``."""

    base: Any
    exponent: int


@dataclass(frozen=True)
class Exp:
    """``exp(argument)``; the spec allows it only as a time delay ``exp(-tau*s)`` (:func:`delay_time`)."""

    argument: Any


Node = Num | Name | Bin | Neg | Pow | Exp

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}


def parse(text: Any, path: str = "") -> Node:
    """Parse an expression.

    Parameters
    ----------
    text : str or int or float
        The expression; a number is accepted as a constant.
    path : str
        Key path used in error messages.

    Returns
    -------
    Node
        The expression tree.

    Raises
    ------
    SpecError
        If the text is not an arithmetic expression of the whitelisted form.
    """
    if isinstance(text, bool):
        raise SpecError(f"expected an expression or a number, got {text!r}", path)
    if isinstance(text, (int, float)):
        return Num(_finite(text, path))
    if not isinstance(text, str):
        raise SpecError(f"expected an expression (a string) or a number, got {type(text).__name__}", path)
    if not text.strip():
        raise SpecError("expected an expression, got an empty string", path)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise SpecError(f"cannot parse expression {text!r}: {exc.msg}", path) from None
    except ValueError as exc:  # e.g. unencodable characters (lone surrogates)
        raise SpecError(f"cannot parse expression {text!r}: {exc}", path) from None
    except (RecursionError, MemoryError):
        raise SpecError(f"expression {text[:40]!r}... is nested too deeply", path) from None
    return _convert(tree.body, text, path)


MAX_DEPTH = 100
"""Deepest nesting of an expression tree (keeps evaluation far from Python's recursion limit)."""


def _finite(value: int | float, path: str, context: str = "") -> float:
    """``float(value)``, or a SpecError if it is not finite (integers beyond the float range included)."""
    try:
        out = float(value)
    except OverflowError:
        out = float("inf")
    if not np.isfinite(out):
        shown = repr(value) if isinstance(value, float) else "an integer beyond the float range"
        raise SpecError(f"{context}expected a finite number, got {shown}", path)
    return out


_INTERNED: "weakref.WeakValueDictionary" = weakref.WeakValueDictionary()


def _intern(node: Node) -> Node:
    """The one live tree structurally equal to ``node`` (hash-consing).

    Equal sub-expressions of different blocks, ``1 + LO + LI`` in both ``T`` and ``TD``, become
    the same object, so an identity-keyed :func:`evaluate` cache evaluates them once. Children
    are interned first, so the key holds their identities (valid while the parent lives).
    """
    if isinstance(node, Num):
        key = ("n", node.value.hex())
    elif isinstance(node, Name):
        key = ("v", node.id)
    elif isinstance(node, Bin):
        key = ("b", node.op, id(node.left), id(node.right))
    elif isinstance(node, Neg):
        key = ("u", id(node.operand))
    elif isinstance(node, Exp):
        key = ("e", id(node.argument))
    else:
        key = ("p", id(node.base), node.exponent)
    found = _INTERNED.get(key)
    if found is None:
        _INTERNED[key] = found = node
    return found


def _convert(node: ast.AST, text: str, path: str, depth: int = 0) -> Node:
    return _intern(_convert_raw(node, text, path, depth))


def _convert_raw(node: ast.AST, text: str, path: str, depth: int) -> Node:
    if depth > MAX_DEPTH:
        raise SpecError(f"in {text[:40]!r}...: the expression is nested more than {MAX_DEPTH} levels deep", path)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise SpecError(f"in {text!r}: only numbers are allowed as constants, got {node.value!r}", path)
        return Num(_finite(node.value, path, f"in {text!r}: "))
    if isinstance(node, ast.Name):
        return Name(node.id)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _convert(node.operand, text, path, depth + 1)
        if isinstance(node.op, ast.UAdd):
            return inner
        return Num(-inner.value) if isinstance(inner, Num) else Neg(inner)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return Bin(_BINOPS[type(node.op)], _convert(node.left, text, path, depth + 1),
                   _convert(node.right, text, path, depth + 1))
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        base = _convert(node.left, text, path, depth + 1)
        exponent = _convert(node.right, text, path, depth + 1)
        if not isinstance(exponent, Num) or exponent.value != int(exponent.value):
            raise SpecError(
                f"in {text!r}: the exponent of ** must be an integer constant "
                "(the expression must be rational in s)",
                path,
            )
        if abs(exponent.value) > 64:
            raise SpecError(f"in {text!r}: exponent {int(exponent.value)} is too large (at most 64)", path)
        return Pow(base, int(exponent.value))
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "exp"
            and len(node.args) == 1 and not node.keywords):
        argument = _convert(node.args[0], text, path, depth + 1)
        if delay_time(argument) is None:
            raise SpecError(f"in {text!r}: exp() is allowed only as a time delay exp(-tau*s), tau free of s",
                            path)
        return Exp(argument)
    what = type(node).__name__
    if isinstance(node, ast.Call):
        what = "a function call"
    elif isinstance(node, ast.BinOp):
        what = f"the operator {type(node.op).__name__}"
    raise SpecError(
        f"in {text!r}: {what} is not allowed; expressions are rational: numbers, names, s, "
        "+ - * /, ** with an integer exponent, parentheses, and delays exp(-tau*s)",
        path,
    )


def _s_coefficient(node: Node) -> Node | None:
    """``c`` with ``node`` structurally ``c·s`` and ``c`` free of ``s``, else ``None``."""
    if isinstance(node, Name) and node.id == S:
        return Num(1.0)
    if isinstance(node, Neg):
        inner = _s_coefficient(node.operand)
        return None if inner is None else Neg(inner)
    if isinstance(node, Bin) and node.op in "*/":
        if node.op == "*" and S not in names(node.left):
            inner = _s_coefficient(node.right)
            return None if inner is None else Bin("*", node.left, inner)
        if S not in names(node.right):
            inner = _s_coefficient(node.left)
            return None if inner is None else Bin(node.op, inner, node.right)
    return None


def delay_time(argument: Node) -> Node | None:
    """The delay ``tau`` of ``exp(argument)`` when ``argument`` is ``-tau·s`` (``tau`` free of
    ``s``, as a tree), else ``None``."""
    c = _s_coefficient(argument)
    return None if c is None else Neg(c)


def delays(node: Node, blocks: Mapping[str, Node] | None = None) -> list:
    """The delay nodes ``exp(-tau*s)`` of an expression (and of the blocks it names, if given),
    each once."""
    blocks = blocks or {}
    seen: set[int] = set()
    found = []
    stack = [node]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        if isinstance(n, Exp):
            found.append(n)
        elif isinstance(n, Name) and n.id in blocks:
            stack.append(blocks[n.id])
        elif isinstance(n, Bin):
            stack += [n.left, n.right]
        elif isinstance(n, Neg):
            stack.append(n.operand)
        elif isinstance(n, Pow):
            stack.append(n.base)
    return found


def has_delay(node: Node, blocks: Mapping[str, Node] | None = None) -> bool:
    """Whether an expression (with the blocks it names) holds a delay ``exp(-tau*s)``."""
    return bool(delays(node, blocks))


def names(node: Node) -> set[str]:
    """Return the set of names an expression refers to (``s`` included)."""
    if isinstance(node, Name):
        return {node.id}
    if isinstance(node, Bin):
        return names(node.left) | names(node.right)
    if isinstance(node, (Neg,)):
        return names(node.operand)
    if isinstance(node, Pow):
        return names(node.base)
    if isinstance(node, Exp):
        return names(node.argument)
    return set()


def reachable_names(node: Node, blocks: Mapping[str, Node]) -> set[str]:
    """Every name an expression reaches through the named ``blocks`` (the block names included).

    Parameters
    ----------
    node : Node
    blocks : mapping
        Block name → its expression.

    Returns
    -------
    set of str
    """
    seen: set = set()
    todo = list(names(node))
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            if n in blocks:
                todo.extend(names(blocks[n]))
    return seen


def substitute(node: Node, definitions: Mapping[str, Node]) -> Node:
    """Replace names by their definitions, recursively (definitions must be acyclic)."""
    if isinstance(node, Name):
        if node.id in definitions:
            return substitute(definitions[node.id], definitions)
        return node
    if isinstance(node, Bin):
        return Bin(node.op, substitute(node.left, definitions), substitute(node.right, definitions))
    if isinstance(node, Neg):
        return Neg(substitute(node.operand, definitions))
    if isinstance(node, Pow):
        return Pow(substitute(node.base, definitions), node.exponent)
    if isinstance(node, Exp):
        return Exp(substitute(node.argument, definitions))
    return node


def to_text(node: Node) -> str:
    """Render a tree back to a fully parenthesised expression string."""
    if isinstance(node, Num):
        return repr(node.value)
    if isinstance(node, Name):
        return node.id
    if isinstance(node, Neg):
        return f"(-{to_text(node.operand)})"
    if isinstance(node, Pow):
        return f"({to_text(node.base)})**{node.exponent}"
    if isinstance(node, Exp):
        return f"exp({to_text(node.argument)})"
    return f"({to_text(node.left)} {node.op} {to_text(node.right)})"


class Ops:
    """The interface of an evaluation backend.

    A backend turns constants and leaf values into its own objects and combines them.
    :func:`evaluate` calls only these methods.
    """

    def const(self, value: float) -> Any:  # pragma: no cover - interface
        """Lift a float."""
        raise NotImplementedError

    def add(self, a: Any, b: Any) -> Any:  # pragma: no cover - interface
        """``a + b``."""
        raise NotImplementedError

    def sub(self, a: Any, b: Any) -> Any:  # pragma: no cover - interface
        """``a - b``."""
        raise NotImplementedError

    def mul(self, a: Any, b: Any) -> Any:  # pragma: no cover - interface
        """``a * b``."""
        raise NotImplementedError

    def div(self, a: Any, b: Any) -> Any:  # pragma: no cover - interface
        """``a / b``."""
        raise NotImplementedError

    def neg(self, a: Any) -> Any:  # pragma: no cover - interface
        """``-a``."""
        raise NotImplementedError

    def exp(self, a: Any) -> Any:  # pragma: no cover - interface
        """``exp(a)``, ``a`` being ``-tau·s`` (a delay)."""
        raise NotImplementedError

    def power(self, a: Any, n: int) -> Any:
        """``a ** n`` for an integer ``n`` by repeated squaring."""
        if n < 0:
            return self.div(self.const(1.0), self.power(a, -n))
        result = self.const(1.0)
        base = a
        while n:
            if n & 1:
                result = self.mul(result, base)
            n >>= 1
            if n:
                base = self.mul(base, base)
        return result


_SHARED_MEMO: dict = {}
_SHARED_MEMO_SIZE = 64


def shared_subtrees(roots, blocks: Mapping[str, Node]) -> set[int]:
    """Identities of the sub-trees reached more than once from ``roots`` (blocks followed by name).

    Caching only these in :func:`evaluate` saves the repeated work without holding every
    intermediate array alive (which costs more in memory traffic than it saves). Memoized on
    the identities of the roots and blocks (the memo holds them, so the identities stay valid).
    """
    roots = list(roots)
    key = (tuple(id(r) for r in roots), id(blocks), tuple((k, id(v)) for k, v in blocks.items()))
    hit = _SHARED_MEMO.get(key)
    if hit is not None:
        return hit[0]
    out = _shared_subtrees(roots, blocks)
    if len(_SHARED_MEMO) >= _SHARED_MEMO_SIZE:
        _SHARED_MEMO.pop(next(iter(_SHARED_MEMO), None), None)  # another thread may have popped it
    _SHARED_MEMO[key] = (out, roots, blocks)  # holding them keeps the identities valid
    return out


def _shared_subtrees(roots: list, blocks: Mapping[str, Node]) -> set[int]:
    seen: set[int] = set()
    shared: set[int] = set()
    done_blocks: set[str] = set()
    stack = list(roots)
    while stack:
        node = stack.pop()
        if isinstance(node, Num):
            continue
        if id(node) in seen:
            shared.add(id(node))
            continue
        seen.add(id(node))
        if isinstance(node, Name):
            if node.id in blocks and node.id not in done_blocks:
                done_blocks.add(node.id)
                stack.append(blocks[node.id])
        elif isinstance(node, Bin):
            stack += [node.left, node.right]
        elif isinstance(node, Neg):
            stack.append(node.operand)
        elif isinstance(node, Pow):
            stack.append(node.base)
        elif isinstance(node, Exp):
            stack.append(node.argument)
    return shared


def evaluate(node: Node, ops: Ops, leaf: Callable[[str], Any], cache: dict | None = None,
             keep: set | None = None) -> Any:
    """Evaluate a tree with a backend.

    Parameters
    ----------
    node : Node
        Expression tree.
    ops : Ops
        The backend.
    leaf : callable
        ``leaf(name)`` returns the backend value of a name (``s`` included).
    cache : dict, optional
        Memo of already evaluated sub-trees, keyed by node identity, shared across calls to
        evaluate common sub-expressions once (parsed trees are interned, so equal
        sub-expressions are the same object). Valid for one ``leaf`` only.
    keep : set of int, optional
        Store in ``cache`` only these node identities (:func:`shared_subtrees`); all if ``None``.
    """
    if cache is not None and id(node) in cache:
        return cache[id(node)]
    if isinstance(node, Num):
        out = ops.const(node.value)
    elif isinstance(node, Name):
        out = leaf(node.id)
    elif isinstance(node, Neg):
        out = ops.neg(evaluate(node.operand, ops, leaf, cache, keep))
    elif isinstance(node, Pow):
        out = ops.power(evaluate(node.base, ops, leaf, cache, keep), node.exponent)
    elif isinstance(node, Exp):
        out = ops.exp(evaluate(node.argument, ops, leaf, cache, keep))
    else:
        a = evaluate(node.left, ops, leaf, cache, keep)
        b = evaluate(node.right, ops, leaf, cache, keep)
        out = {"+": ops.add, "-": ops.sub, "*": ops.mul, "/": ops.div}[node.op](a, b)
    if cache is not None and (keep is None or id(node) in keep):
        cache[id(node)] = out
    return out


class OperatorOps(Ops):
    """A backend whose values combine with Python's arithmetic operators; only :meth:`const`
    (and ``exp`` where delays occur) is its own."""

    def add(self, a, b):
        return a + b

    def sub(self, a, b):
        return a - b

    def mul(self, a, b):
        return a * b

    def div(self, a, b):
        return a / b

    def neg(self, a):
        return -a


class NumpyOps(OperatorOps):
    """Backend on numpy arrays (real or complex), with numpy broadcasting."""

    def const(self, value: float) -> Any:
        return np.float64(value)  # numpy semantics (inf, nan) rather than Python's ZeroDivisionError

    def div(self, a, b):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.divide(a, b)

    def power(self, a, n):
        with np.errstate(all="ignore"):
            if n < 0:
                return np.divide(1.0, np.power(a, -n))
            return np.power(a, n)

    def exp(self, a):
        return np.exp(a)


NUMPY = NumpyOps()


def constant_value(text: Any, path: str = "") -> float:
    """Evaluate a constant expression such as ``"1/15"`` or ``"5e-5"`` to a float.

    Raises
    ------
    SpecError
        If the text refers to names, is not finite, or divides by zero.
    """
    node = parse(text, path)
    refs = names(node)
    if refs:
        raise SpecError(f"expected a number, got an expression with names {sorted(refs)}", path)
    with np.errstate(all="ignore"):
        value = evaluate(node, NUMPY, lambda n: None)
    value = float(np.real(value))
    if not np.isfinite(value):
        raise SpecError(f"expected a finite number, {text!r} evaluates to {value}", path)
    return value
