"""A result store that loses nothing: one SQLite row per finished trial.

Every finished trial is one row of the table ``trials``, keyed by the canonical key of its
parameter point (:func:`point_key`, a hash of the full
:class:`~cohesive_hopper.model.params.Params`), the engine backend and the trial index. The row
holds the trial's seed, outcome (status, clogged, avalanche size s, droplets left), its exit times
(JSON), simulated times and step counts, the version of the code that produced it
(:func:`version_tag`), the parameters as JSON, and a SHA-256 checksum of all of these.

Durability. The database runs in write-ahead-log mode with ``synchronous=FULL``; the trials of one
task are written in one transaction with ``INSERT OR IGNORE`` against the primary key. Killing
the writing process at any moment (SIGKILL included) therefore loses at most the trials whose
transaction had not committed (trials in flight), never a stored one, and a trial can never be
stored twice: a re-run that computes it again is ignored by the key. A write that fails (disk
full, I/O error) raises :class:`StoreWriteError` naming the store and the cause; the rows
committed before are intact.

Integrity. Every row carries a checksum of its columns, verified whenever rows are read
(:meth:`ResultStore.trials`, :meth:`ResultStore.rows`, :meth:`ResultStore.export_csv`,
:meth:`ResultStore.verify`); a damaged row raises :class:`CorruptStoreError` naming it, never a
silently wrong value.

Versions. Rows carry :func:`version_tag` (``cohesive_hopper.__version__`` and
:data:`MODEL_REVISION`, both defined in :mod:`cohesive_hopper._version`, the revision re-exported
here); a sweep refuses to add trials to a store holding trials of another
version unless asked to (:meth:`ResultStore.check_versions`), so that a resume never mixes
results of different models silently.

Concurrent sweeps. Sweeps on one store split the work: a sweep claims trials
(:meth:`ResultStore.claim`, table ``claims``: owner and lease expiry, taken in an ``IMMEDIATE``
transaction) before it runs them, keeps its claims alive with a heartbeat
(:meth:`ResultStore.heartbeat`), and releases them when it stores the trials. A claim whose
owner stopped renewing it (killed, crashed) expires after its lease and is taken over.

Safety. A table ``meta`` carries a schema id (:data:`SCHEMA`). An existing file that is not a
SQLite database, is corrupted, or lacks this schema id is refused with a ValueError naming the
file, and is never written to (it is first inspected through a read-only connection). A store
opened with ``readonly=True`` is never written (it works on a read-only file system), and
:meth:`ResultStore.export_csv` never overwrites a store and writes its CSV atomically. Neither a
read-only open nor a refused one leaves a new file beside the store: the -wal and -shm files its
read-only connection creates are removed when it closes, unless another connection still uses
them.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import sqlite3
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._version import MODEL_REVISION, __version__
from ..engine.state import TrialResult
from ..model.checks import check_bool, check_path
from ..model.params import Params

SCHEMA = "cohesive-hopper-results/2"
#: schema of stores written before rows carried checksums; upgraded in place when opened for
#: writing (one transaction), readable as they are
SCHEMA_V1 = "cohesive-hopper-results/1"
_MAGIC = b"SQLite format 3\x00"

#: default lease of a claim [s]: a sweep that stops renewing its claims for this long (killed,
#: crashed, hung) loses them to the next sweep; its heartbeat renews them every lease / 4
CLAIM_LEASE = 60.0


class StoreWriteError(OSError):
    """A write to the store failed (disk full, read-only, I/O error); rows stored before are
    intact."""


class CorruptStoreError(ValueError):
    """A stored row fails its checksum or cannot be read: the file is damaged."""


#: Columns that are a pure function of (parameters, backend, seed, code): identical for every
#: executor, order or batching. ``wall_time`` and ``created`` are measurements and are not.
DETERMINISTIC_COLUMNS = (
    "point_key",
    "backend",
    "trial",
    "seed",
    "status",
    "clogged",
    "avalanche",
    "left_count",
    "exit_times",
    "settle_time",
    "discharge_time",
    "settle_steps",
    "discharge_steps",
    "code_version",
    "point",
    "params",
)

#: every column a row's checksum covers, in table order
_SUMMED = DETERMINISTIC_COLUMNS + ("wall_time", "created")

_CREATE = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE trials (
    point_key TEXT NOT NULL,
    backend TEXT NOT NULL,
    trial INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL,
    clogged INTEGER NOT NULL,
    avalanche INTEGER NOT NULL,
    left_count INTEGER NOT NULL,
    exit_times TEXT NOT NULL,
    settle_time REAL NOT NULL,
    discharge_time REAL NOT NULL,
    settle_steps INTEGER NOT NULL,
    discharge_steps INTEGER NOT NULL,
    code_version TEXT NOT NULL,
    point TEXT NOT NULL,
    params TEXT NOT NULL,
    wall_time REAL NOT NULL,
    created REAL NOT NULL,
    checksum TEXT NOT NULL,
    PRIMARY KEY (point_key, backend, trial)
);
CREATE TABLE claims (
    point_key TEXT NOT NULL,
    backend TEXT NOT NULL,
    trial INTEGER NOT NULL,
    owner TEXT NOT NULL,
    expires REAL NOT NULL,
    PRIMARY KEY (point_key, backend, trial)
);
"""
_CLAIMS = _CREATE[_CREATE.index("CREATE TABLE claims") :]


def row_checksum(values: Sequence[Any]) -> str:
    """SHA-256 (hex) of a row's values in the order of ``_SUMMED``.

    Floats enter by ``repr`` (exact), so the checksum of a row read back equals the one written
    unless a byte of it changed.
    """
    text = json.dumps([repr(v) if isinstance(v, float) else v for v in values], ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def canonical_params_json(params: Params) -> str:
    """The canonical JSON text of ``params``: sorted keys, no spaces, floats by ``repr``.

    Two :class:`Params` that compare equal give the same text; the text round-trips through
    :meth:`Params.from_dict`.
    """
    return json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)


def point_key(params: Params) -> str:
    """Canonical key of a parameter point: the first 128 bits (hex) of SHA-256 of its JSON."""
    return hashlib.sha256(canonical_params_json(params).encode()).hexdigest()[:32]


def version_tag() -> str:
    """The version stored with each row: ``"<__version__>/model-<MODEL_REVISION>"``."""
    return f"{__version__}/model-{MODEL_REVISION}"


_code_version = version_tag


@dataclass(frozen=True)
class StoredTrial:
    """One stored row.

    Attributes:
        point_key: key of the parameter point (:func:`point_key`).
        backend: engine backend that ran the trial.
        trial: trial index within its point.
        point: the swept values of the point, {name: value}.
        params: the full parameters as a nested dict (:meth:`Params.to_dict`).
        code_version: ``cohesive_hopper.__version__`` of the code that ran it.
        result: the :class:`~cohesive_hopper.engine.state.TrialResult`.
    """

    point_key: str
    backend: str
    trial: int
    point: dict[str, Any]
    params: dict[str, Any]
    code_version: str
    result: TrialResult


class ResultStore:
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
            _check_magic(self.path)
            # a read-only connection creates -wal and -shm beside the file but cannot remove
            # them: close() removes those it created (see _drop_sidecars)
            self._drop_sidecars = not _has_sidecars(self.path)
            try:
                self._conn = _open_readonly(self.path, reading=True)
            except BaseException:
                if self._drop_sidecars:
                    _drop_sidecars(self.path)
                raise
            try:
                self._schema = _check_schema(self._conn, self.path, reading=True)
                if self._schema is None:
                    raise ValueError(f"store {str(self.path)!r} holds no tables: nothing to read")
            except BaseException:
                self.close()
                raise
            return
        self._drop_sidecars = False  # a connection that may write removes them itself
        if exists:
            # an SQLite file without any table holds nothing to lose (e.g. a creation killed
            # before its first commit): it is initialised like a new one
            exists = _check_existing(self.path)
        # WAL mode writes beside the file (-wal, -shm): the folder must be writable as well
        for where in (folder,) + ((self.path,) if exists else ()):
            if not os.access(where, os.W_OK):
                raise ValueError(
                    f"store {str(self.path)!r} cannot be written ({str(where)!r} is not writable "
                    f"or on a read-only file system); read-only use (export) still works"
                )
        self._conn = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        try:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")
            self._create()
        except sqlite3.Error as e:
            self._conn.close()
            raise _write_error(self.path, e) from e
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
                raise _write_error(self.path, e) from e

    def _create(self) -> None:
        with self._write() as c:
            # another process may have created it between our check and now
            names = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if "meta" not in names:
                for stmt in _CREATE.split(";"):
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
                _upgrade_v1(c)

    # -- context manager ------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection (committed rows are already on disk). A read-only store also
        removes the -wal and -shm files its connection created beside the file."""
        self._conn.close()
        if self._drop_sidecars:
            self._drop_sidecars = False
            _drop_sidecars(self.path)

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

    # -- claims ---------------------------------------------------------------------------
    def claim(
        self,
        point_key: str,
        backend: str,
        trials: Iterable[int],
        owner: str,
        lease: float = CLAIM_LEASE,
    ) -> list[int]:
        """Claim the trials of a point that are neither stored nor claimed by a live owner.

        Taken in one IMMEDIATE transaction, so two sweeps never claim the same trial; a claim
        whose lease expired (its owner stopped renewing it) is taken over.

        Returns:
            The trial indices now claimed by ``owner``, in the order given.
        """
        want = [int(i) for i in trials]
        now = time.time()
        with self._write() as c:
            stored = self._stored(c, point_key, backend)
            held = {
                int(t): (o, e)
                for t, o, e in c.execute(
                    "SELECT trial, owner, expires FROM claims WHERE point_key=? AND backend=?",
                    (point_key, backend),
                )
            }
            dead = {o for o, _ in held.values() if o != owner and not _owner_alive(o)}
            mine = [
                i
                for i in want
                if i not in stored
                and (i not in held or held[i][0] in dead | {owner} or held[i][1] < now)
            ]
            c.executemany(
                "INSERT OR REPLACE INTO claims VALUES (?, ?, ?, ?, ?)",
                [(point_key, backend, i, owner, now + lease) for i in mine],
            )
        return mine

    def release(self, owner: str) -> None:
        """Drop every claim of ``owner`` (trials it will not store)."""
        with self._write() as c:
            c.execute("DELETE FROM claims WHERE owner=?", (owner,))

    def claimed(self, point_key: str, backend: str) -> dict[int, str]:
        """Live claims of a point: trial index -> owner."""
        cur = self._conn.execute(
            "SELECT trial, owner FROM claims WHERE point_key=? AND backend=? AND expires>=?",
            (point_key, backend, time.time()),
        )
        return {int(t): str(o) for t, o in cur}

    @contextlib.contextmanager
    def heartbeat(self, owner: str, lease: float = CLAIM_LEASE) -> Iterator[None]:
        """Keep ``owner``'s claims alive while the block runs (a thread renews them every
        ``lease / 4`` seconds through its own connection); release them at the end."""
        stop = threading.Event()

        def beat() -> None:
            conn = sqlite3.connect(str(self.path), timeout=lease / 4, isolation_level=None)
            try:
                while not stop.wait(lease / 4):
                    # a missed beat only risks a duplicate computation, never a duplicate row
                    with contextlib.suppress(sqlite3.Error):
                        conn.execute(
                            "UPDATE claims SET expires=? WHERE owner=?",
                            (time.time() + lease, owner),
                        )
            finally:
                conn.close()

        th = threading.Thread(target=beat, name="claims-heartbeat", daemon=True)
        th.start()
        try:
            yield
        finally:
            stop.set()
            th.join()
            with contextlib.suppress(StoreWriteError):
                self.release(owner)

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
                _times_json(r.exit_times),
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
        cols = _SUMMED + (("checksum",) if summed else ())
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
        allowed = set(_SUMMED)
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

    def export_csv(self, path: str | os.PathLike[str]) -> int:
        """Write every stored trial to a CSV file; returns the number of rows.

        One line per trial: the swept values (one column per swept name, ``point.NAME``), the
        key columns, the outcome, times, steps, code version; ``exit_times`` as a JSON list.
        The file is written to a temporary file beside it and renamed, so a failed export
        leaves any previous file as it was.

        Raises:
            ValueError: ``path`` is this store (or its journal), an SQLite database, a folder,
                or in a missing folder; nothing is written.
            CorruptStoreError: a row fails its checksum (nothing is written).
        """
        out = Path(path)
        check_output_file(out, "csv")
        for p in (self.path, *(Path(str(self.path) + s) for s in ("-wal", "-shm", "-journal"))):
            if out.exists() and p.exists() and os.path.samefile(out, p):
                raise ValueError(
                    f"csv: {str(out)!r} is the store being exported; refusing to overwrite it: "
                    f"give another file name"
                )
        if out.is_file():
            with open(out, "rb") as fh:
                if fh.read(len(_MAGIC)) == _MAGIC:
                    raise ValueError(
                        f"csv: {str(out)!r} is an SQLite database; refusing to overwrite it: "
                        f"give another file name"
                    )
        trials = list(self.trials())
        names: list[str] = []
        for t in trials:
            for k in t.point:
                if k not in names:
                    names.append(k)
        head = [f"point.{k}" for k in names] + [
            "point_key",
            "backend",
            "trial",
            "seed",
            "status",
            "clogged",
            "avalanche",
            "left",
            "settle_time",
            "discharge_time",
            "settle_steps",
            "discharge_steps",
            "wall_time",
            "code_version",
            "exit_times",
        ]

        def write(fh: Any) -> None:
            w = csv.writer(fh)
            w.writerow(head)
            for t in trials:
                r = t.result
                w.writerow(
                    [t.point.get(k, "") for k in names]
                    + [
                        t.point_key,
                        t.backend,
                        t.trial,
                        r.seed,
                        r.status,
                        int(r.clogged),
                        r.avalanche,
                        r.left,
                        repr(r.settle_time),
                        repr(r.discharge_time),
                        r.settle_steps,
                        r.discharge_steps,
                        repr(r.wall_time),
                        t.code_version,
                        _times_json(r.exit_times),
                    ]
                )

        atomic_write(out, write, newline="")
        return len(trials)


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


def _owner_alive(owner: str) -> bool:
    """Whether a claim's owner (``host:pid:nonce``) may still be running.

    An owner on this host whose process is gone (killed, crashed) is dead now, so a resume
    right after a ``kill -9`` does not wait out the lease; an owner elsewhere counts as alive
    until its lease expires.
    """
    import socket

    host, _, rest = owner.partition(":")
    pid = rest.partition(":")[0]
    if host != socket.gethostname() or not pid.isdigit():
        return True
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, but not ours to signal
        return True
    return True


def _write_error(path: Path, e: sqlite3.Error) -> StoreWriteError:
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


def _damaged(path: Path, e: sqlite3.Error, reading: bool) -> CorruptStoreError:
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


def _open_readonly(path: Path, reading: bool = False) -> sqlite3.Connection:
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
            raise _damaged(path, e, reading) from None
    raise AssertionError("unreachable")  # pragma: no cover


def _check_schema(conn: sqlite3.Connection, path: Path, reading: bool = False) -> str | None:
    """The schema id of an open store (None for an SQLite file without tables); raises
    :class:`CorruptStoreError` for a corrupted file and ValueError for one of another schema.
    ``reading``: the file is the input (export, analysis), so the refusal does not advise
    another output file."""
    try:
        check = conn.execute("PRAGMA quick_check").fetchall()
        if check != [("ok",)]:
            raise sqlite3.DatabaseError("; ".join(str(r[0]) for r in check[:3]))
        names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        schema = None
        if "meta" in names:
            row = conn.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
            schema = row[0] if row else None
    except sqlite3.OperationalError as e:  # cannot read, which is not damage
        raise ValueError(f"cannot read {str(path)!r} ({e})") from None
    except sqlite3.DatabaseError as e:
        raise _damaged(path, e, reading) from None
    if not names:
        return None
    if schema not in (SCHEMA, SCHEMA_V1) or "trials" not in names:
        fix = "give a result store to read" if reading else "choose another output file"
        raise ValueError(
            f"{str(path)!r} is an SQLite database but not a cohesive-hopper result store "
            f"(schema id {schema!r}, expected {SCHEMA!r}); refusing to touch it: {fix}"
        )
    return schema


def _upgrade_v1(c: sqlite3.Connection) -> None:
    """Schema 1 -> 2 inside the caller's transaction: a checksum per row, the claims table."""
    c.execute("ALTER TABLE trials ADD COLUMN checksum TEXT NOT NULL DEFAULT ''")
    cols = ", ".join(_SUMMED)
    rows = c.execute(f"SELECT {cols} FROM trials").fetchall()
    c.executemany(
        "UPDATE trials SET checksum=? WHERE point_key=? AND backend=? AND trial=?",
        [(row_checksum(r), r[0], r[1], r[2]) for r in rows],
    )
    c.execute(_CLAIMS)
    c.execute("UPDATE meta SET value=? WHERE key='schema'", (SCHEMA,))


def _times_json(x: Iterable[float]) -> str:
    vals = [float(v) for v in np.asarray(x, float).ravel()]
    if not all(math.isfinite(v) for v in vals):
        raise ValueError("exit_times must be finite")
    return json.dumps(vals, separators=(",", ":"))


def _check_magic(path: Path) -> None:
    """Refuse a file that does not start with the SQLite header (e.g. a CSV)."""
    with open(path, "rb") as fh:
        head = fh.read(len(_MAGIC))
    if head != _MAGIC:
        raise ValueError(
            f"{str(path)!r} is not a cohesive-hopper result store (not an SQLite database); "
            f"refusing to touch it: choose another file"
        )


def _check_existing(path: Path) -> bool:
    """Refuse, without writing, a file that is not a result store of this schema.

    Returns False for an SQLite database without any table (nothing to lose), True for a result
    store (schema 1 or 2); raises ValueError otherwise. A refused file is left as it was, with
    no -wal or -shm file beside it that was not there before (:func:`_drop_sidecars`)."""
    _check_magic(path)
    fresh = not _has_sidecars(path)
    try:
        conn = _open_readonly(path)
        try:
            return _check_schema(conn, path) is not None
        finally:
            conn.close()
    finally:
        if fresh:
            _drop_sidecars(path)


def _sidecars(path: Path) -> tuple[Path, Path]:
    """The write-ahead log and shared-memory index SQLite keeps beside a WAL database."""
    return Path(str(path) + "-wal"), Path(str(path) + "-shm")


def _has_sidecars(path: Path) -> bool:
    return any(p.exists() for p in _sidecars(path))


def _drop_sidecars(path: Path) -> None:
    """Remove the -wal and -shm files a read-only connection created beside ``path``.

    A read-only connection to a WAL database creates both where the folder is writable, and
    cannot remove them when it closes: only the last connection that may write checkpoints the
    log and deletes them. So one such connection is opened for that alone and closed; SQLite
    itself decides, and leaves both files to any other connection still open. It runs only
    while the log is empty (a writer that came meanwhile keeps its frames, and nothing is copied
    into the database: the file is not written) and without a rollback journal (nothing to roll
    back). Callers call it only when neither file existed before their read-only connection.
    """
    wal, _ = _sidecars(path)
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
