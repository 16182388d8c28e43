"""The result store: :class:`ResultStore`, one SQLite row per finished trial (see the package's
doc for what it guarantees).
"""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...engine.state import TrialResult
from ...model.checks import check_bool, check_path
from ...model.params import Params
from . import export
from .claims import Claims
from .errors import CorruptStoreError, write_error
from .files import check_existing, check_magic, drop_sidecars, has_sidecars, open_readonly
from .schema import (
    CREATE,
    DETERMINISTIC_COLUMNS,
    SCHEMA,
    SCHEMA_V1,
    SUMMED,
    StoredTrial,
    canonical_params_json,
    check_schema,
    row_checksum,
    times_json,
    upgrade_v1,
    version_tag,
)


def _use_wal(conn: sqlite3.Connection, timeout: float) -> None:
    """Put the store in WAL mode, waiting up to ``timeout`` seconds for other connections.

    Switching to WAL needs the file to itself, and SQLite answers "database is locked" at once,
    without its busy wait, when another connection opening the same new store holds it (two
    sweeps started together): so the switch is retried until the timeout. A store already in
    WAL mode (every store after its first opening) returns at the first try."""
    end = time.monotonic() + timeout
    while True:
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as e:
            if "locked" not in str(e) or time.monotonic() >= end:
                raise
            time.sleep(0.02)


class ResultStore(Claims):
    """SQLite store of finished trials (see module doc). Use as a context manager.

    Args:
        path: database file. Opened for writing (the default), a missing file is created (its
            folder must exist and be writable) and an existing one must carry this package's
            schema id. With ``readonly=True`` the file must exist and is never written; this
            works on a read-only file system.
        readonly: open for reading only (export, analysis).

    Raises:
        ValueError: the file or folder is missing, not writable (for writing), or the file is
            not a result store of this package (foreign, corrupted or of another schema); the
            file is left untouched.
        TypeError: ``path`` is not a path (str or os.PathLike), or ``readonly`` not a bool.
    """

    def __init__(self, path: str | os.PathLike[str], readonly: bool = False) -> None:
        self.path = Path(check_path("path", path))
        self.readonly = check_bool("readonly", readonly)
        self._lock = threading.Lock()
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise ValueError(f"store folder {str(folder)!r} does not exist")
        if self.path.is_dir():
            raise ValueError(f"store path {str(self.path)!r} is a folder; give a file name")
        exists = self.path.exists() and self.path.stat().st_size > 0
        if self.readonly:
            if not exists:
                what = "is empty" if self.path.exists() else "does not exist"
                raise ValueError(f"store {str(self.path)!r} {what}: nothing to read")
            check_magic(self.path)
            # a read-only connection creates -wal and -shm beside the file but cannot remove
            # them: close() removes those it created (see drop_sidecars)
            self._own_sidecars = not has_sidecars(self.path)
            try:
                self._conn = open_readonly(self.path, reading=True)
            except BaseException:
                if self._own_sidecars:
                    drop_sidecars(self.path)
                raise
            try:
                self._schema = check_schema(self._conn, self.path, reading=True)
                if self._schema is None:
                    raise ValueError(f"store {str(self.path)!r} holds no tables: nothing to read")
            except BaseException:
                self.close()
                raise
            return
        self._own_sidecars = False  # a connection that may write removes them itself
        if exists:
            # an SQLite file without any table holds nothing to lose (e.g. a creation killed
            # before its first commit): it is initialised like a new one
            exists = check_existing(self.path)
        # WAL mode writes beside the file (-wal, -shm): the folder must be writable as well
        for where in (folder,) + ((self.path,) if exists else ()):
            if not os.access(where, os.W_OK):
                raise ValueError(
                    f"store {str(self.path)!r} cannot be written ({str(where)!r} is not writable "
                    f"or on a read-only file system); read-only use (export) still works"
                )
        self._conn = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        try:
            _use_wal(self._conn, 60.0)
            self._conn.execute("PRAGMA synchronous=FULL")
            self._create()
        except sqlite3.Error as e:
            self._conn.close()
            raise write_error(self.path, e) from e
        except BaseException:
            self._conn.close()
            raise
        self._schema = SCHEMA

    # -- transactions ---------------------------------------------------------------------
    @contextlib.contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One IMMEDIATE transaction; a failure rolls back (if SQLite has not already) and
        surfaces as :class:`StoreWriteError` with its real cause."""
        if self.readonly:
            raise ValueError(f"store {str(self.path)!r} was opened read-only")
        with self._lock:
            try:
                self._conn.execute("BEGIN IMMEDIATE")
                try:
                    yield self._conn
                    self._conn.execute("COMMIT")
                except BaseException:
                    # SQLite rolls back by itself after e.g. SQLITE_FULL: rolling back again
                    # would raise "no transaction is active" and hide the cause
                    if self._conn.in_transaction:
                        with contextlib.suppress(sqlite3.Error):
                            self._conn.execute("ROLLBACK")
                    raise
            except sqlite3.Error as e:
                raise write_error(self.path, e) from e

    def _create(self) -> None:
        with self._write() as c:
            # another process may have created it between our check and now
            names = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if "meta" not in names:
                for stmt in CREATE.split(";"):
                    if stmt.strip():
                        c.execute(stmt)
                c.executemany(
                    "INSERT INTO meta VALUES (?, ?)",
                    [
                        ("schema", SCHEMA),
                        ("created_by", version_tag()),
                        ("created", repr(time.time())),
                    ],
                )
                return
            schema = c.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
            if schema is not None and schema[0] == SCHEMA_V1:
                upgrade_v1(c)

    # -- context manager ------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection (committed rows are already on disk). A read-only store also
        removes the -wal and -shm files its connection created beside the file."""
        self._conn.close()
        if self._own_sidecars:
            self._own_sidecars = False
            drop_sidecars(self.path)

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- metadata -------------------------------------------------------------------------
    def meta(self) -> dict[str, str]:
        """The metadata table as a dict (``schema``, ``created_by``, ``root_seed`` once set)."""
        return dict(self._conn.execute("SELECT key, value FROM meta").fetchall())

    def bind_root_seed(self, root_seed: int) -> None:
        """Record the sweep's root seed, or check it against the recorded one.

        A store holds trials of one root seed, so that a trial's key alone fixes its seed.

        Raises:
            ValueError: the store was filled with a different root seed.
        """
        with self._write() as c:
            row = c.execute("SELECT value FROM meta WHERE key='root_seed'").fetchone()
            if row is None:
                c.execute("INSERT INTO meta VALUES ('root_seed', ?)", (str(root_seed),))
            elif int(row[0]) != int(root_seed):
                raise ValueError(
                    f"root_seed {root_seed} differs from the root seed {row[0]} of the store "
                    f"{str(self.path)!r}; use that seed or another file"
                )

    def versions(self) -> dict[str, int]:
        """Stored trials per code version (:func:`version_tag` of the code that ran them)."""
        q = "SELECT code_version, COUNT(*) FROM trials GROUP BY code_version"
        return {str(v): int(n) for v, n in self._conn.execute(q)}

    def check_versions(self, allow_mix: bool = False) -> None:
        """Refuse to add trials of this code to a store holding trials of another version.

        Args:
            allow_mix: accept it (the rows keep their own version tags, so they stay
                distinguishable in :meth:`trials` and the CSV export).

        Raises:
            ValueError: the store holds trials of another :func:`version_tag` and ``allow_mix``
                is False.
        """
        other = {v: n for v, n in self.versions().items() if v != version_tag()}
        if other and not allow_mix:
            held = ", ".join(f"{n} trials of {v}" for v, n in sorted(other.items()))
            raise ValueError(
                f"store {str(self.path)!r} holds {held}; this code is {version_tag()}, and a "
                f"resume would mix their results: use another store, or allow it explicitly "
                f"(--allow-version-mix, allow_version_mix=True)"
            )

    # -- writing --------------------------------------------------------------------------
    def add(
        self,
        point_key: str,
        backend: str,
        point: dict[str, Any],
        params: Params | str,
        trials: Sequence[tuple[int, TrialResult]],
        code_version: str | None = None,
    ) -> int:
        """Store the finished trials of one point in one transaction (and drop their claims).

        Args:
            point_key: the point's key (:func:`point_key`).
            backend: engine backend name.
            point: the swept values of this point.
            params: its :class:`Params` (or their canonical JSON).
            trials: (trial index, result) pairs.
            code_version: defaults to :func:`version_tag`.

        Returns:
            The number of rows inserted (trials already stored are ignored, never duplicated).

        Raises:
            StoreWriteError: the write failed (e.g. disk full); nothing of it was stored.
        """
        pj = params if isinstance(params, str) else canonical_params_json(params)
        cv = code_version or version_tag()
        ptj = json.dumps(point, sort_keys=True, separators=(",", ":"))
        now = time.time()
        rows = []
        for i, r in trials:
            vals = (
                point_key,
                backend,
                int(i),
                int(r.seed),
                r.status,
                int(bool(r.clogged)),
                int(r.avalanche),
                int(r.left),
                times_json(r.exit_times),
                float(r.settle_time),
                float(r.discharge_time),
                int(r.settle_steps),
                int(r.discharge_steps),
                cv,
                ptj,
                pj,
                float(r.wall_time),
                now,
            )
            rows.append(vals + (row_checksum(vals),))
        with self._write() as c:
            before = c.total_changes
            c.executemany("INSERT OR IGNORE INTO trials VALUES (" + ",".join("?" * 19) + ")", rows)
            n = c.total_changes - before
            c.executemany(
                "DELETE FROM claims WHERE point_key=? AND backend=? AND trial=?",
                [(point_key, backend, int(i)) for i, _ in trials],
            )
        return n

    # -- reading --------------------------------------------------------------------------
    @staticmethod
    def _stored(conn: sqlite3.Connection, point_key: str, backend: str) -> set[int]:
        cur = conn.execute(
            "SELECT trial FROM trials WHERE point_key=? AND backend=?", (point_key, backend)
        )
        return {int(r[0]) for r in cur}

    def stored_trials(self, point_key: str, backend: str) -> set[int]:
        """Indices of the trials of a point already stored."""
        return self._stored(self._conn, point_key, backend)

    def __len__(self) -> int:
        return int(self._conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def _select(self, where: str = "", args: Sequence[Any] = ()) -> Iterator[dict[str, Any]]:
        """Rows as dicts of every column, checksums verified, in key order."""
        summed = self._schema == SCHEMA
        cols = SUMMED + (("checksum",) if summed else ())
        q = f"SELECT {', '.join(cols)} FROM trials {where} ORDER BY point_key, backend, trial"
        try:
            for r in self._conn.execute(q, args):
                if summed and row_checksum(r[:-1]) != r[-1]:
                    raise CorruptStoreError(
                        f"store {str(self.path)!r} is damaged: the row of point {r[0]!r}, "
                        f"backend {r[1]!r}, trial {r[2]!r} fails its checksum; its values "
                        f"cannot be trusted (restore the file from a copy, or re-run that trial "
                        f"into a new store)"
                    )
                yield dict(zip(cols, r, strict=True))
        except sqlite3.DatabaseError as e:
            raise CorruptStoreError(
                f"store {str(self.path)!r} is damaged: reading it fails ({e})"
            ) from None

    def verify(self) -> int:
        """Read every row and check its checksum; returns the number of rows.

        Raises:
            CorruptStoreError: naming the first damaged row.
        """
        return sum(1 for _ in self._select())

    def rows(self, columns: Sequence[str] = DETERMINISTIC_COLUMNS) -> list[tuple[Any, ...]]:
        """All rows as tuples of ``columns``, sorted by (point_key, backend, trial).

        The default columns exclude measurements (wall time, insertion time), so two stores
        filled by the same sweep on any executor give equal lists.
        """
        allowed = set(SUMMED)
        bad = [c for c in columns if c not in allowed]
        if bad:
            raise ValueError(f"unknown column(s) {bad}; allowed: {sorted(allowed)}")
        return [tuple(r[c] for c in columns) for r in self._select()]

    def trials(
        self, point_key: str | None = None, backend: str | None = None
    ) -> Iterator[StoredTrial]:
        """Stored trials (optionally of one point / backend) in key order."""
        cond, args = [], []
        if point_key is not None:
            cond.append("point_key=?")
            args.append(point_key)
        if backend is not None:
            cond.append("backend=?")
            args.append(backend)
        where = ("WHERE " + " AND ".join(cond)) if cond else ""
        for r in self._select(where, args):
            try:
                res = TrialResult(
                    seed=int(r["seed"]),
                    status=r["status"],
                    clogged=bool(r["clogged"]),
                    avalanche=int(r["avalanche"]),
                    left=int(r["left_count"]),
                    exit_times=np.asarray(json.loads(r["exit_times"]), float),
                    settle_time=r["settle_time"],
                    discharge_time=r["discharge_time"],
                    settle_steps=int(r["settle_steps"]),
                    discharge_steps=int(r["discharge_steps"]),
                    wall_time=r["wall_time"],
                )
                yield StoredTrial(
                    point_key=r["point_key"],
                    backend=r["backend"],
                    trial=int(r["trial"]),
                    point=json.loads(r["point"]),
                    params=json.loads(r["params"]),
                    code_version=r["code_version"],
                    result=res,
                )
            except (TypeError, ValueError) as e:  # only unverified (schema 1) rows get here
                raise CorruptStoreError(
                    f"store {str(self.path)!r} is damaged: the row of point "
                    f"{r['point_key']!r}, trial {r['trial']!r} cannot be read ({e})"
                ) from None

    # -- export ---------------------------------------------------------------------------
    def export_csv(self, path: str | os.PathLike[str]) -> int:
        """Write every stored trial to a CSV file; returns the number of rows.

        One line per trial (:func:`~cohesive_hopper.campaigns.store.export.write_csv`), written
        to a temporary file beside it and renamed, so a failed export leaves any previous file
        as it was.

        Raises:
            ValueError: ``path`` is this store (or its journal), an SQLite database, a folder,
                or in a missing folder; nothing is written.
            CorruptStoreError: a row fails its checksum (nothing is written).
        """
        out = export.check_target(self.path, path)
        return export.write_csv(out, list(self.trials()))
