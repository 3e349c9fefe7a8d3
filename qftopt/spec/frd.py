"""Measured frequency-response data (FRD) of a block, read from a CSV file.

A spec block may be given as measured data instead of a transfer function::

    blocks:
      Pm: {frd: data/motor.csv, rhp_poles: 0}

The CSV file holds several measured plants, the *members*, and is read by :func:`read_frd`
into an :class:`FrdData`. It is UTF-8 text (a leading byte-order mark is allowed) in the
``csv`` module's default dialect (comma-separated, ``"`` quotes). Its first row is a header
naming the columns in one of two layouts, in any column order:

``member, omega, real, imag``
    The response is ``real + j*imag``.
``member, omega, magnitude_db, phase_deg``
    The response is ``10**(magnitude_db/20) * exp(j*phase_deg*pi/180)``.

Header names are exact and case-sensitive (surrounding whitespace is ignored); the two layouts
cannot be mixed and no other column is allowed. ``member`` is a label, any non-empty text
(``1`` is the label ``"1"``); ``omega`` is a frequency in rad/s, greater than 0; every number
must be finite. Lines that are empty or blank, or whose first non-blank character is ``#``,
are comments: they are skipped but counted for line numbers.

The rows of one member need not be contiguous (members may be interleaved), but each member's
rows must come in strictly increasing ``omega`` order in file order: a repeated or decreasing
frequency is an error at its line. Every member needs at least 2 frequencies, and at least one
frequency must be measured on every member; members whose frequency sets differ from the
first member's are reported in :attr:`FrdData.notes`, since only the shared frequencies
(:meth:`FrdData.common_omega`) can be checked. Values are never interpolated.

Files larger than :data:`MAX_BYTES` or with more than :data:`MAX_ROWS` data rows are refused.
Every problem raises a :class:`~qftopt.errors.SpecError` naming the file, the spec key path
and, where the problem is on a line, the line number and the column.
"""

from __future__ import annotations

import csv
import difflib
import functools
import math
import os
import stat
from dataclasses import dataclass

import numpy as np

from qftopt.errors import SpecError

__all__ = ["FrdMember", "FrdData", "read_frd", "MAX_BYTES", "MAX_ROWS"]

MAX_BYTES = 200_000_000
"""Largest FRD file read, in bytes (200 MB); a larger file is refused as hostile input."""

MAX_ROWS = 1_000_000
"""Most data rows an FRD file may have; a file with more is refused as hostile input."""

MAX_NOTES = 20
"""Most members described one by one in :attr:`FrdData.notes`; the rest are summed up."""

AT_RTOL = 1e-12
"""Relative tolerance within which :meth:`FrdData.at` matches a frequency to a data frequency."""

MEMBER, OMEGA = "member", "omega"
CARTESIAN = ("real", "imag")
POLAR = ("magnitude_db", "phase_deg")
KNOWN = (MEMBER, OMEGA) + CARTESIAN + POLAR
LAYOUTS = "'member, omega, real, imag' or 'member, omega, magnitude_db, phase_deg' (in any order)"

_INF = math.inf


@dataclass(frozen=True)
class FrdMember:
    """One measured plant: its response at its frequencies.

    Attributes
    ----------
    label : str
        The member's label, as written in the file's ``member`` column.
    omega : numpy.ndarray
        Frequencies in rad/s, float, strictly increasing, shape ``(m,)``.
    values : numpy.ndarray
        The complex response at ``omega``, shape ``(m,)``.
    """

    label: str
    omega: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class FrdData:
    """The members of an FRD file, in order of first appearance in the file.

    Attributes
    ----------
    file : str
        The path as given to :func:`read_frd` (for messages).
    members : tuple of FrdMember
        The members, in order of first appearance.
    notes : tuple of str
        Things the user should be told that are not errors: members whose frequency set
        differs from the first member's.
    """

    file: str
    members: tuple
    notes: tuple

    @property
    def labels(self) -> list[str]:
        """The members' labels, in order of first appearance."""
        return [m.label for m in self.members]

    def common_omega(self) -> np.ndarray:
        """The frequencies present in every member.

        Returns
        -------
        numpy.ndarray
            Sorted float array of the frequencies (in rad/s) every member has, compared by exact
            float equality.
        """
        if not self.members:
            return np.empty(0)
        return functools.reduce(np.intersect1d, (m.omega for m in self.members))

    def at(self, label: str, omega: np.ndarray) -> np.ndarray:
        """The values of one member at some of its data frequencies.

        Parameters
        ----------
        label : str
            The member's label.
        omega : array_like
            Frequencies in rad/s; each must equal one of the member's data frequencies to within
            a relative ``1e-12``. Nothing is interpolated.

        Returns
        -------
        numpy.ndarray
            Complex values, of the shape of ``omega``.

        Raises
        ------
        KeyError
            If no member has this label.
        ValueError
            Naming the first frequency that is not one of the member's data frequencies.
        """
        member = next((m for m in self.members if m.label == label), None)
        if member is None:
            raise KeyError(f"{self.file}: no member {label!r}; the members are {_list(self.labels)}")
        w = np.asarray(omega, dtype=float)
        flat = w.ravel()
        data = member.omega
        if flat.size == 0:
            return np.empty(w.shape, dtype=complex)
        right = np.clip(np.searchsorted(data, flat), 0, data.size - 1)
        left = np.clip(right - 1, 0, data.size - 1)
        pick = np.where(np.abs(data[right] - flat) < np.abs(data[left] - flat), right, left)
        found = np.abs(data[pick] - flat) <= AT_RTOL * data[pick]
        if not found.all():
            k = int(np.argmin(found))
            raise ValueError(
                f"{self.file}: member {label!r} has no data at omega = {float(flat[k])!r} rad/s "
                f"(the nearest data frequency is {float(data[pick[k]])!r}); FRD data is never interpolated")
        return member.values[pick].reshape(w.shape)


class _Member:
    """A member's rows while the file is read."""

    __slots__ = ("omega", "values", "first_line", "last_line")

    def __init__(self, line: int):
        self.omega: list[float] = []
        self.values: list[complex] = []
        self.first_line = line
        self.last_line = line


def read_frd(path: str | os.PathLike, where: str = "") -> FrdData:
    """Read an FRD file (the module docstring gives the format).

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file, opened as given (a relative path is relative to the working directory).
    where : str, optional
        The spec key path of the block's ``frd`` entry, e.g. ``"blocks.Pm.frd"``, for errors.

    Returns
    -------
    FrdData
        The members in order of first appearance, with notes on differing frequency sets.

    Raises
    ------
    SpecError
        For any problem with the file: it cannot be read, is too large, has no or a wrong
        header, a bad row or value, a member with fewer than 2 frequencies, or no frequency
        common to all members. ``file`` is the CSV path, ``path`` is ``where`` and ``line``
        the 1-based line number when the problem is on a line.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise SpecError(f"expected the path of an FRD file, got {type(path).__name__}", where)
    file = os.fsdecode(path)

    def error(message: str, line: int | None = None) -> SpecError:
        return SpecError(message, where, file=file or "<frd>", line=line)

    try:
        info = os.stat(path)
    except (OSError, ValueError) as exc:
        raise error(f"cannot read the FRD file: {_reason(exc)}") from None
    if not stat.S_ISREG(info.st_mode):
        raise error("cannot read the FRD file: it is not a regular file")
    if info.st_size > MAX_BYTES:
        raise error(f"the FRD file has {info.st_size:,} bytes, more than the limit of {MAX_BYTES:,} bytes; "
                    "it is not read")
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            members = _read_rows(fh, error)
    except OSError as exc:
        raise error(f"cannot read the FRD file: {_reason(exc)}") from None
    except UnicodeDecodeError:
        raise error("the FRD file is not UTF-8 text") from None

    for label, acc in members.items():
        if len(acc.omega) < 2:
            raise error(f"member {label!r} has 1 frequency (column '{OMEGA}'); each member needs at least 2",
                        acc.first_line)
    built = tuple(_frozen(label, acc) for label, acc in members.items())
    return FrdData(file, built, _notes(built, error))


def _read_rows(fh, error) -> dict[str, _Member]:
    """Parse the header and the data rows into members (label → rows, in order of appearance)."""
    starts: list[int] = []  # the physical line numbers csv has pulled for the current row
    reader = csv.reader(_content_lines(fh, starts, error), skipinitialspace=True, strict=True)

    def next_row():
        starts.clear()
        try:
            row = next(reader, None)
        except csv.Error as exc:
            raise error(f"malformed CSV: {exc}", starts[0] if starts else None) from None
        return row, (starts[0] if starts else None)

    header, header_line = next_row()
    if header is None:
        raise error(f"the FRD file is empty: it has no header row naming the columns {LAYOUTS}")
    names, columns = _header([h.strip() for h in header], header_line, error)
    i_member, i_omega, i_a, i_b = (columns[n] for n in names)
    cartesian = names[2] == CARTESIAN[0]
    width = len(header)

    members: dict[str, _Member] = {}
    rows = 0
    while True:
        row, line = next_row()
        if row is None:
            break
        rows += 1
        if rows > MAX_ROWS:
            raise error(f"more than {MAX_ROWS:,} data rows, the limit; the file is not read further", line)
        if len(row) != width:
            raise error(f"expected {width} fields ({', '.join(h.strip() for h in header)}), got {len(row)}", line)
        label = row[i_member].strip()
        try:
            w, a, b = float(row[i_omega]), float(row[i_a]), float(row[i_b])
        except ValueError:
            w = a = b = math.nan
        if not (label and 0.0 < w < _INF and -_INF < a < _INF and -_INF < b < _INF):
            _bad_field(row, header, columns, line, error)
        if cartesian:
            value = complex(a, b)
        else:
            try:
                magnitude = 10.0 ** (a / 20.0)
            except OverflowError:
                raise error(f"column {i_a + 1} '{POLAR[0]}': {_shown(row[i_a].strip())} dB is too large "
                            "(the magnitude overflows)", line) from None
            phase = b * math.pi / 180.0
            value = complex(magnitude * math.cos(phase), magnitude * math.sin(phase))
        acc = members.get(label)
        if acc is None:
            acc = members[label] = _Member(line)
        elif w <= acc.omega[-1]:
            how = "repeats" if w == acc.omega[-1] else "is below"
            raise error(f"column {i_omega + 1} '{OMEGA}': frequency {w!r} of member {label!r} {how} the "
                        f"previous one, {acc.omega[-1]!r} on line {acc.last_line}; each member's rows must "
                        "come in strictly increasing omega order", line)
        acc.omega.append(w)
        acc.values.append(value)
        acc.last_line = line
    if not members:
        raise error(f"the FRD file has a header (line {header_line}) but no data rows")
    return members


def _content_lines(fh, starts: list[int], error):
    """The file's lines that are not comments or blank; their line numbers are appended to ``starts``."""
    read = 0
    for number, text in enumerate(fh, 1):
        read += len(text)
        if read > MAX_BYTES:  # the file grew after it was measured
            raise error(f"the FRD file is larger than the limit of {MAX_BYTES:,} bytes; it is not read", number)
        stripped = text.strip()
        if stripped and not stripped.startswith("#"):
            starts.append(number)
            yield text


def _header(names: list[str], line: int, error) -> tuple[tuple[str, ...], dict[str, int]]:
    """Check the header; return the layout's column names (member, omega, two values) and their indices."""
    found = ", ".join(_shown(n) for n in names[:12]) + (", ..." if len(names) > 12 else "")
    if not any(name in KNOWN for name in names):
        raise error(f"no header row: line {line} should name the columns {LAYOUTS}; found {found}", line)
    for k, name in enumerate(names):
        if not name:
            raise error(f"column {k + 1} of the header has no name; found {found}; accepted layouts: {LAYOUTS}",
                        line)
    columns: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in columns:
            raise error(f"column {_shown(name)} appears twice (columns {columns[name] + 1} and {k + 1})", line)
        columns[name] = k
    unknown = [k for k, name in enumerate(names) if name not in KNOWN]
    if unknown:
        shown = []
        for k in unknown[:5]:
            close = difflib.get_close_matches(names[k], KNOWN, n=1)
            shown.append(f"column {k + 1} {_shown(names[k])}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise error(f"unknown column{'s' if len(unknown) > 1 else ''} {', '.join(shown)}{more}; "
                    f"accepted layouts: {LAYOUTS}", line)
    cartesian = [n for n in CARTESIAN if n in columns]
    polar = [n for n in POLAR if n in columns]
    if cartesian and polar:
        raise error(f"the header mixes the two layouts: {_list(cartesian)} and {_list(polar)}; "
                    f"accepted layouts: {LAYOUTS}", line)
    values = CARTESIAN if cartesian else POLAR if polar else ()
    missing = [n for n in (MEMBER, OMEGA) + values if n not in columns]
    if not values:
        missing.append("'real' and 'imag', or 'magnitude_db' and 'phase_deg'")
    if missing:
        listed = ", ".join(m if m.startswith("'") else repr(m) for m in missing)
        raise error(f"missing column{'s' if len(missing) > 1 else ''} {listed}; found {found}; "
                    f"accepted layouts: {LAYOUTS}", line)
    order = (MEMBER, OMEGA) + values
    return order, {n: columns[n] for n in order}


def _bad_field(row: list[str], header: list[str], columns: dict[str, int], line: int, error) -> None:
    """Raise the error for the first bad field of a row (in column order)."""
    for name, k in sorted(columns.items(), key=lambda item: item[1]):
        text = row[k].strip()
        where = f"column {k + 1} {header[k].strip()!r}"
        if name == MEMBER:
            if not text:
                raise error(f"{where}: the member label is empty", line)
            continue
        try:
            number = float(text)
        except ValueError:
            number = None
        if number is None or not math.isfinite(number):
            raise error(f"{where}: expected a finite number, got {_shown(text)}", line)
        if name == OMEGA and number <= 0:
            raise error(f"{where}: expected a frequency > 0 rad/s, got {_shown(text)}", line)
    raise AssertionError("unreachable: the row has no bad field")  # pragma: no cover


def _frozen(label: str, acc: _Member) -> FrdMember:
    omega = np.array(acc.omega, dtype=float)
    values = np.array(acc.values, dtype=complex)
    omega.setflags(write=False)
    values.setflags(write=False)
    return FrdMember(label, omega, values)


def _notes(members: tuple, error) -> tuple[str, ...]:
    """Notes on members whose frequency set differs from the first member's.

    Raises the error when no frequency is common to all members.
    """
    first = members[0]
    first_set = set(first.omega.tolist())
    shared = first_set
    for k, m in enumerate(members[1:], 1):
        now = shared.intersection(m.omega.tolist())
        if not now:
            if k == 1:
                what = f"members {first.label!r} and {m.label!r} share no frequency"
            else:
                what = (f"none of the {_count(len(shared), 'frequency')} that members "
                        f"{_list([x.label for x in members[:k]], 6)} share is in member {m.label!r}")
            raise error(f"no frequency (column '{OMEGA}') is common to all members: {what}; "
                        "the checker needs frequencies measured on every member")
        shared = now
    notes = []
    differing = 0
    for m in members[1:]:
        own = set(m.omega.tolist())
        if own == first_set:
            continue
        differing += 1
        if differing > MAX_NOTES:
            continue
        extra, lacking = len(own - first_set), len(first_set - own)
        text = f"member {m.label!r} has {_count(len(own), 'frequency')}"
        if extra:
            text += f", {extra} of them not in member {first.label!r}'s set"
        if lacking:
            text += f"{',' if not extra else ' and'} lacks {lacking} of member {first.label!r}'s {len(first_set)}"
        text += f"; the checker uses the {_count(len(shared), 'frequency')} all members share"
        notes.append(text)
    if differing > MAX_NOTES:
        notes.append(f"{differing - MAX_NOTES} more members have frequency sets that differ from member "
                     f"{first.label!r}'s; the checker uses the {_count(len(shared), 'frequency')} all members share")
    return tuple(notes)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun[:-1]}ies" if noun.endswith("y") else f"{n} {noun}s"


def _list(labels: list[str], most: int = 10) -> str:
    shown = ", ".join(repr(x) for x in labels[:most])
    return shown + (f" and {len(labels) - most} more" if len(labels) > most else "")


def _shown(text: str, most: int = 40) -> str:
    """``text`` quoted for a message, shortened when long."""
    return repr(text if len(text) <= most else text[:most] + "...")


def _reason(exc: Exception) -> str:
    return getattr(exc, "strerror", None) or str(exc)
