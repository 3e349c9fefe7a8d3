"""Writing result files safely: folders created, atomic replace, inputs never overwritten."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Iterable

import numpy as np

from qftopt.errors import OutputError


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if np.isfinite(v) else str(v)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def to_json_text(data: Any) -> str:
    """Deterministic JSON text (sorted keys are not used: the order is the report's)."""
    return json.dumps(_jsonable(data), indent=2) + "\n"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _describe(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _blocking_file(folder: str) -> str | None:
    """The first component of ``folder`` that exists but is not a folder, if any."""
    probe = folder
    while probe and not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if probe and os.path.exists(probe) and not os.path.isdir(probe):
        return probe
    return None


def _is_input(target: str, protect: Iterable[str]) -> bool:
    if not os.path.exists(target):
        return False
    for p in protect:
        try:
            if p and os.path.exists(p) and os.path.samefile(p, target):
                return True
        except OSError:
            continue
    return False


def check_output_path(path: str, protect: Iterable[str] = (), folder: bool = False) -> str:
    """Check before any work that ``path`` can be written; return its absolute form.

    Parameters
    ----------
    path : str
        A file name (``folder=False``) or a folder that will receive files (``folder=True``).
    protect : iterable of str
        Input files that must never be overwritten (the spec).
    folder : bool

    Raises
    ------
    OutputError
        If the path is an input, of the wrong kind (file/folder), lies under a regular file,
        or its nearest existing folder is not writable.
    """
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise OutputError(f"{path!r}: expected a {'folder' if folder else 'file'} name")
    path = os.fspath(path)
    target = os.path.abspath(path)
    if folder:
        if os.path.exists(target) and not os.path.isdir(target):
            raise OutputError(f"{path}: is a file, expected a folder")
        parent = target
    else:
        if path.endswith(("/", os.sep)) or os.path.isdir(target):
            raise OutputError(f"{path}: is a folder, expected a file name")
        if _is_input(target, protect):
            raise OutputError(f"{path}: refusing to overwrite an input file")
        parent = os.path.dirname(target)
    blocker = _blocking_file(parent)
    if blocker is not None:
        raise OutputError(f"{path}: cannot write here ({blocker} is a file, not a folder)")
    existing = parent
    while not os.path.exists(existing) and os.path.dirname(existing) != existing:
        existing = os.path.dirname(existing)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: cannot write here ({existing}: permission denied)")
    return target


def write_text(path: str, text: str | bytes, protect: Iterable[str] = ()) -> str:
    """Write a file atomically (temporary file in the same folder, then rename).

    The file gets the permissions of a newly created file (``0o666`` less the umask), or
    keeps those of the file it replaces. A failure or an interrupt at any point leaves the
    destination as it was (absent or the previous version) and no temporary file behind.

    Parameters
    ----------
    path : str
        Destination; missing folders are created.
    text : str or bytes
    protect : iterable of str
        Input files that must never be overwritten (the spec).

    Raises
    ------
    OutputError
        If the path is an input, a folder, or cannot be written.
    """
    target = check_output_path(path, protect)
    folder = os.path.dirname(target)
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    try:
        mode = os.stat(target).st_mode & 0o7777 if os.path.isfile(target) else 0o666 & ~_umask()
    except OSError:
        mode = 0o666 & ~_umask()
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(target)}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write here ({_describe(exc)})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
            os.fchmod(fh.fileno(), mode)
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write ({_describe(exc)})") from None
        raise
    return target


def write_json(path: str, data: Any, protect: Iterable[str] = ()) -> str:
    """Write ``data`` as JSON atomically; see :func:`write_text`."""
    return write_text(path, to_json_text(data), protect)
