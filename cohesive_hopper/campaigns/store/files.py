"""The store's file on disk, and output files in general: the SQLite header, read-only
connections that never write, the -wal and -shm files beside a WAL database, atomic writes and
the check of an output file before any work.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import damaged
from .schema import check_schema

MAGIC = b"SQLite format 3\x00"


def check_output_file(path: str | os.PathLike[str], what: str) -> Path:
    """Refuse, before any work, an output file that cannot be written.

    The folder must exist and accept a new file (tested by creating and removing one, which
    also catches read-only file systems and full quotas that permission bits do not show), and
    the path must not be a folder.

    Args:
        path: the output file.
        what: the option or argument it came from, named in the message (``"--json"``).

    Raises:
        ValueError: one line naming ``what``, the path and the problem.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ValueError(f"{what}: {str(p)!r} is a folder; give a file name")
    if not folder.is_dir():
        raise ValueError(f"{what}: folder {str(folder)!r} of {str(p)!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".check")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise ValueError(
            f"{what}: cannot write in folder {str(folder)!r} ({e.strerror or e})"
        ) from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{what}: {str(p)!r} is not writable")
    return p


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[Any], object], mode: str = "w", **kw: Any
) -> None:
    """Write a file through a temporary file in its folder, fsync, then rename over ``path``.

    ``write(fh)`` fills the open temporary file. A failure at any point (disk full, a bug in
    ``write``) removes the temporary file and leaves ``path`` as it was; readers never see a
    half-written file.
    """
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent if str(p.parent) else ".", prefix=f".{p.name}.")
    try:
        with os.fdopen(fd, mode, **kw) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        if p.exists():  # keep the mode of the file it replaces, else the umask's
            os.chmod(tmp, p.stat().st_mode & 0o777)
        else:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def open_readonly(path: Path, reading: bool = False) -> sqlite3.Connection:
    """A connection that never writes: ``mode=ro``, or, where even that needs a write (a WAL
    database on a read-only file system cannot create its -shm file), ``immutable=1``, which is
    safe there because nothing can change the file. ``reading``: the store is opened to be
    read, not inspected before a write (it only changes the advice of a refusal)."""
    uri = path.resolve().as_uri()
    for flags in ("mode=ro", "mode=ro&immutable=1"):
        conn = sqlite3.connect(f"{uri}?{flags}", uri=True, timeout=60.0, isolation_level=None)
        try:
            conn.execute("SELECT name FROM sqlite_master LIMIT 1").fetchall()
            return conn
        except sqlite3.OperationalError as e:
            conn.close()
            if "immutable" in flags:
                raise ValueError(f"cannot open {str(path)!r} for reading ({e})") from None
        except sqlite3.DatabaseError as e:
            conn.close()
            raise damaged(path, e, reading) from None
    raise AssertionError("unreachable")  # pragma: no cover


def check_magic(path: Path) -> None:
    """Refuse a file that does not start with the SQLite header (e.g. a CSV)."""
    with open(path, "rb") as fh:
        head = fh.read(len(MAGIC))
    if head != MAGIC:
        raise ValueError(
            f"{str(path)!r} is not a cohesive-hopper result store (not an SQLite database); "
            f"refusing to touch it: choose another file"
        )


def check_existing(path: Path) -> bool:
    """Refuse, without writing, a file that is not a result store of this schema.

    Returns False for an SQLite database without any table (nothing to lose), True for a result
    store (schema 1 or 2); raises ValueError otherwise. A refused file is left as it was, with
    no -wal or -shm file beside it that was not there before (:func:`drop_sidecars`)."""
    check_magic(path)
    fresh = not has_sidecars(path)
    try:
        conn = open_readonly(path)
        try:
            return check_schema(conn, path) is not None
        finally:
            conn.close()
    finally:
        if fresh:
            drop_sidecars(path)


def sidecars(path: Path) -> tuple[Path, Path]:
    """The write-ahead log and shared-memory index SQLite keeps beside a WAL database."""
    return Path(str(path) + "-wal"), Path(str(path) + "-shm")


def has_sidecars(path: Path) -> bool:
    return any(p.exists() for p in sidecars(path))


def drop_sidecars(path: Path) -> None:
    """Remove the -wal and -shm files a read-only connection created beside ``path``.

    A read-only connection to a WAL database creates both where the folder is writable, and
    cannot remove them when it closes: only the last connection that may write checkpoints the
    log and deletes them. So one such connection is opened for that alone and closed; SQLite
    itself decides, and leaves both files to any other connection still open. It runs only
    while the log is empty (a writer that came meanwhile keeps its frames, and nothing is copied
    into the database: the file is not written) and without a rollback journal (nothing to roll
    back). Callers call it only when neither file existed before their read-only connection.
    """
    wal, _ = sidecars(path)
    try:
        if wal.stat().st_size or Path(str(path) + "-journal").exists():
            return
    except FileNotFoundError:  # nothing was created (e.g. a read-only file system)
        return
    with contextlib.suppress(sqlite3.Error):
        conn = sqlite3.connect(
            f"{path.resolve().as_uri()}?mode=rw", uri=True, timeout=5.0, isolation_level=None
        )
        try:
            conn.execute("SELECT name FROM sqlite_master LIMIT 1").fetchall()
        finally:
            conn.close()
