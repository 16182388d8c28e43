"""The store's errors: a write that failed, a file that is damaged."""

from __future__ import annotations

import sqlite3
from pathlib import Path


class StoreWriteError(OSError):
    """A write to the store failed (disk full, read-only, I/O error); rows stored before are
    intact."""


class CorruptStoreError(ValueError):
    """A stored row fails its checksum or cannot be read: the file is damaged."""


def write_error(path: Path, e: sqlite3.Error) -> StoreWriteError:
    text = str(e)
    hint = ""
    if "full" in text:
        hint = "; free space (or raise the quota) and run again to resume"
    elif "readonly" in text or "read-only" in text:
        hint = "; the file or its folder is read-only (read-only use, e.g. export, still works)"
    return StoreWriteError(
        f"cannot write to the result store {str(path)!r}: {text}{hint}; the trials stored "
        f"before are intact"
    )


def damaged(path: Path, e: sqlite3.Error, reading: bool) -> CorruptStoreError:
    """The refusal of a file SQLite finds malformed. The file was given as a store: reading
    (export, analysis) it is the input, and only a copy can replace it; writing (a sweep) it
    is also the output, and another file will do."""
    fix = "restore it from a copy"
    if not reading:
        fix += " or choose another output file"
    return CorruptStoreError(
        f"store {str(path)!r} is damaged: it is a corrupted SQLite file ({e}); refusing to touch "
        f"it: {fix}"
    )
