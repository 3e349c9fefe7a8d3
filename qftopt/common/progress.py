"""Progress of long work on stderr, with tqdm, only when stderr is a terminal.

Nothing is written when stderr is not a terminal (a pipe, a file, CI) or the caller is quiet,
so progress never mixes into JSON or other data on stdout, nor into logs.
"""

from __future__ import annotations

import sys
from typing import Iterable


def enabled(quiet: bool = False) -> bool:
    """Whether progress is shown: stderr is a terminal and the caller is not quiet."""
    stream = sys.stderr
    return not quiet and stream is not None and hasattr(stream, "isatty") and stream.isatty()


def progress(items: Iterable, desc: str, total: int | None = None, quiet: bool = False, unit: str = "item"):
    """``items`` wrapped in a tqdm bar on stderr (or returned as they are when disabled).

    Parameters
    ----------
    items : iterable
    desc : str
        What is being done ("report: designs").
    total : int, optional
        How many items (default: ``len(items)`` when it has one).
    quiet : bool
        No progress at all.
    unit : str
        The name of one item in the bar ("design", "member", "spec").
    """
    if not enabled(quiet):
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, total=total, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)


def status(bar, text: str) -> None:
    """Show which item is being worked on (no-op without a bar)."""
    if hasattr(bar, "set_postfix_str"):
        bar.set_postfix_str(text, refresh=True)
