"""A result store that loses nothing: one SQLite row per finished trial.

Every finished trial is one row of the table ``trials``, keyed by the canonical key of its
parameter point (:func:`point_key`, a hash of the full :class:`~cohesive_hopper.params.Params`),
the engine backend and the trial index. The row holds the trial's seed, outcome (status, clogged,
avalanche size s, droplets left), its exit times (JSON), simulated times and step counts, the
code version that produced it and the parameters as JSON.

Durability. The database runs in write-ahead-log mode with ``synchronous=FULL``; the trials of one
task are written in one transaction with ``INSERT OR IGNORE`` against the primary key. Killing
the writing process at any moment (SIGKILL included) therefore loses at most the trials whose
transaction had not committed (trials in flight), never a stored one, and a trial can never be
stored twice: a re-run that computes it again is ignored by the key.

Safety. A table ``meta`` carries a schema id (:data:`SCHEMA`). An existing file that is not a
SQLite database, is corrupted, or lacks this schema id is refused with a ValueError naming the
file, and is never written to (it is first inspected through a read-only connection).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .params import Params
from .state import TrialResult

SCHEMA = "cohesive-hopper-results/1"
_MAGIC = b"SQLite format 3\x00"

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
    PRIMARY KEY (point_key, backend, trial)
);
"""


def canonical_params_json(params: Params) -> str:
    """The canonical JSON text of ``params``: sorted keys, no spaces, floats by ``repr``.

    Two :class:`Params` that compare equal give the same text; the text round-trips through
    :meth:`Params.from_dict`.
    """
    return json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)


def point_key(params: Params) -> str:
    """Canonical key of a parameter point: the first 128 bits (hex) of SHA-256 of its JSON."""
    return hashlib.sha256(canonical_params_json(params).encode()).hexdigest()[:32]


def _code_version() -> str:
    from . import __version__

    return __version__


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
        result: the :class:`~cohesive_hopper.state.TrialResult`.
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
        path: database file. A missing file is created (its folder must exist and be
            writable); an existing one must carry this package's schema id.

    Raises:
        ValueError: the folder is missing or not writable, or the file is not a result store of
            this package (foreign, corrupted or of another schema); the file is left untouched.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise ValueError(f"output folder {str(folder)!r} does not exist")
        if self.path.is_dir():
            raise ValueError(f"store path {str(self.path)!r} is a folder; give a file name")
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists:
            # an SQLite file without any table holds nothing to lose (e.g. a creation killed
            # before its first commit): it is initialised like a new one
            exists = _check_existing(self.path)
        if not exists and not os.access(folder, os.W_OK):
            raise ValueError(f"output folder {str(folder)!r} is not writable")
        self._conn = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
        try:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")
            if not exists:
                self._create()
        except BaseException:
            self._conn.close()
            raise

    def _create(self) -> None:
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            # another process may have created it between our check and now
            have = self._conn.execute(
                "SELECT name FROM sqlite_master WHERE type='table' AND name='meta'"
            ).fetchone()
            if have is None:
                for stmt in _CREATE.split(";"):
                    if stmt.strip():
                        self._conn.execute(stmt)
                self._conn.executemany(
                    "INSERT INTO meta VALUES (?, ?)",
                    [
                        ("schema", SCHEMA),
                        ("created_by", _code_version()),
                        ("created", repr(time.time())),
                    ],
                )
            self._conn.execute("COMMIT")
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise

    # -- context manager ------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection (committed rows are already on disk)."""
        self._conn.close()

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
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            row = self._conn.execute("SELECT value FROM meta WHERE key='root_seed'").fetchone()
            if row is None:
                self._conn.execute("INSERT INTO meta VALUES ('root_seed', ?)", (str(root_seed),))
            elif int(row[0]) != int(root_seed):
                raise ValueError(
                    f"root_seed {root_seed} differs from the root seed {row[0]} of the store "
                    f"{str(self.path)!r}; use that seed or another file"
                )
            self._conn.execute("COMMIT")
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise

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
        """Store the finished trials of one point in one transaction.

        Args:
            point_key: the point's key (:func:`point_key`).
            backend: engine backend name.
            point: the swept values of this point.
            params: its :class:`Params` (or their canonical JSON).
            trials: (trial index, result) pairs.
            code_version: defaults to ``cohesive_hopper.__version__``.

        Returns:
            The number of rows inserted (trials already stored are ignored, never duplicated).
        """
        pj = params if isinstance(params, str) else canonical_params_json(params)
        cv = code_version or _code_version()
        ptj = json.dumps(point, sort_keys=True, separators=(",", ":"))
        now = time.time()
        rows = [
            (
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
            for i, r in trials
        ]
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            before = self._conn.total_changes
            self._conn.executemany(
                "INSERT OR IGNORE INTO trials VALUES (" + ",".join("?" * 18) + ")", rows
            )
            n = self._conn.total_changes - before
            self._conn.execute("COMMIT")
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        return n

    # -- reading --------------------------------------------------------------------------
    def stored_trials(self, point_key: str, backend: str) -> set[int]:
        """Indices of the trials of a point already stored."""
        cur = self._conn.execute(
            "SELECT trial FROM trials WHERE point_key=? AND backend=?", (point_key, backend)
        )
        return {int(r[0]) for r in cur}

    def __len__(self) -> int:
        return int(self._conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def rows(self, columns: Sequence[str] = DETERMINISTIC_COLUMNS) -> list[tuple[Any, ...]]:
        """All rows as tuples of ``columns``, sorted by (point_key, backend, trial).

        The default columns exclude measurements (wall time, insertion time), so two stores
        filled by the same sweep on any executor give equal lists.
        """
        allowed = set(DETERMINISTIC_COLUMNS) | {"wall_time", "created"}
        bad = [c for c in columns if c not in allowed]
        if bad:
            raise ValueError(f"unknown column(s) {bad}; allowed: {sorted(allowed)}")
        q = f"SELECT {', '.join(columns)} FROM trials ORDER BY point_key, backend, trial"
        return [tuple(r) for r in self._conn.execute(q)]

    def trials(
        self, point_key: str | None = None, backend: str | None = None
    ) -> Iterator[StoredTrial]:
        """Stored trials (optionally of one point / backend) in key order."""
        q = (
            "SELECT point_key, backend, trial, point, params, code_version, seed, status, "
            "clogged, avalanche, left_count, exit_times, settle_time, discharge_time, "
            "settle_steps, discharge_steps, wall_time FROM trials"
        )
        cond, args = [], []
        if point_key is not None:
            cond.append("point_key=?")
            args.append(point_key)
        if backend is not None:
            cond.append("backend=?")
            args.append(backend)
        if cond:
            q += " WHERE " + " AND ".join(cond)
        q += " ORDER BY point_key, backend, trial"
        for r in self._conn.execute(q, args):
            res = TrialResult(
                seed=int(r[6]),
                status=r[7],
                clogged=bool(r[8]),
                avalanche=int(r[9]),
                left=int(r[10]),
                exit_times=np.asarray(json.loads(r[11]), float),
                settle_time=r[12],
                discharge_time=r[13],
                settle_steps=int(r[14]),
                discharge_steps=int(r[15]),
                wall_time=r[16],
            )
            yield StoredTrial(
                point_key=r[0],
                backend=r[1],
                trial=int(r[2]),
                point=json.loads(r[3]),
                params=json.loads(r[4]),
                code_version=r[5],
                result=res,
            )

    def export_csv(self, path: str | os.PathLike[str]) -> int:
        """Write every stored trial to a CSV file; returns the number of rows.

        One line per trial: the swept values (one column per swept name, ``point.NAME``), the
        key columns, the outcome, times, steps, code version; ``exit_times`` as a JSON list.
        """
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
        with open(path, "w", newline="") as fh:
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
        return len(trials)


def _times_json(x: Iterable[float]) -> str:
    vals = [float(v) for v in np.asarray(x, float).ravel()]
    if not all(math.isfinite(v) for v in vals):
        raise ValueError("exit_times must be finite")
    return json.dumps(vals, separators=(",", ":"))


def _check_existing(path: Path) -> bool:
    """Refuse, without writing, a file that is not a result store of this schema.

    Returns False for an SQLite database without any table (nothing to lose), True for a result
    store of this schema; raises ValueError otherwise."""
    with open(path, "rb") as fh:
        head = fh.read(len(_MAGIC))
    if head != _MAGIC:
        raise ValueError(
            f"{str(path)!r} is not a cohesive-hopper result store (not an SQLite database); "
            f"refusing to touch it: choose another output file"
        )
    try:
        conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=60.0)
        try:
            check = conn.execute("PRAGMA quick_check").fetchall()
            if check != [("ok",)]:
                raise sqlite3.DatabaseError("; ".join(str(r[0]) for r in check[:3]))
            names = {
                r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            schema = None
            if "meta" in names:
                row = conn.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
                schema = row[0] if row else None
        finally:
            conn.close()
    except sqlite3.DatabaseError as e:
        raise ValueError(
            f"{str(path)!r} is a corrupted SQLite file ({e}); refusing to touch it: choose "
            f"another output file"
        ) from None
    if not names:
        return False
    if schema != SCHEMA or "trials" not in names:
        raise ValueError(
            f"{str(path)!r} is an SQLite database but not a cohesive-hopper result store "
            f"(schema id {schema!r}, expected {SCHEMA!r}); refusing to touch it: choose another "
            f"output file"
        )
    return True
