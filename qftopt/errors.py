"""Error hierarchy of qftopt.

Every error a user can cause by their input is a :class:`SpecError`; it carries the
file, the key path inside the spec (``specs[2].bound``) and what was expected, and its
``str`` is the single line the command-line interface prints before exiting with code 2.
"""

from __future__ import annotations


class QftoptError(Exception):
    """Base class of every error qftopt raises on purpose."""


class SpecError(QftoptError):
    """Invalid input: a spec, a design or an option.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : str, optional
        Key path inside the spec, e.g. ``"specs[2].bound"``.
    file : str, optional
        The file the spec came from (``"<dict>"`` for a Python mapping).
    line : int, optional
        1-based line number, when known (YAML syntax errors).
    """

    def __init__(self, message: str, path: str = "", file: str = "", line: int | None = None):
        self.message = message
        self.path = path
        self.file = file
        self.line = line
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as one line: ``file:line: path: message``."""
        where = self.file or "<spec>"
        if self.line is not None:
            where += f":{self.line}"
        if self.path:
            where += f": {self.path}"
        line = f"{where}: {self.message}"
        # keys and values from the input may hold newlines or other control characters: escape them
        return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in line)

    def with_file(self, file: str) -> "SpecError":
        """Return the same error with ``file`` filled in if it was empty."""
        if not self.file:
            self.file = file
            self.args = (self.one_line(),)
        return self

    def __str__(self) -> str:
        return self.one_line()


class SolverError(QftoptError):
    """The optimizer could not run (not: could not find a feasible point)."""


class OutputError(QftoptError):
    """An output file or folder cannot be written."""


def typename(value) -> str:
    """How an error message names the type of a value the user gave (``a mapping``, ``a list``)."""
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(type(value), type(value).__name__)
