"""What a stored row is: the tables, the columns a checksum covers, point keys, version tags, a
row read back (:class:`StoredTrial`), and the schema id that a file must carry (with the upgrade
of stores of the first schema).
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..._version import MODEL_REVISION, __version__
from ...engine.state import TrialResult
from ...model.params import Params
from .errors import damaged

SCHEMA = "cohesive-hopper-results/2"
#: schema of stores written before rows carried checksums; upgraded in place when opened for
#: writing (one transaction), readable as they are
SCHEMA_V1 = "cohesive-hopper-results/1"
MAGIC = b"SQLite format 3\x00"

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
SUMMED = DETERMINISTIC_COLUMNS + ("wall_time", "created")

CREATE = """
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
CREATE_CLAIMS = CREATE[CREATE.index("CREATE TABLE claims") :]


def row_checksum(values: Sequence[Any]) -> str:
    """SHA-256 (hex) of a row's values in the order of ``SUMMED``.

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


def times_json(x: Iterable[float]) -> str:
    vals = [float(v) for v in np.asarray(x, float).ravel()]
    if not all(math.isfinite(v) for v in vals):
        raise ValueError("exit_times must be finite")
    return json.dumps(vals, separators=(",", ":"))


def check_schema(conn: sqlite3.Connection, path: Path, reading: bool = False) -> str | None:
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
        raise damaged(path, e, reading) from None
    if not names:
        return None
    if schema not in (SCHEMA, SCHEMA_V1) or "trials" not in names:
        fix = "give a result store to read" if reading else "choose another output file"
        raise ValueError(
            f"{str(path)!r} is an SQLite database but not a cohesive-hopper result store "
            f"(schema id {schema!r}, expected {SCHEMA!r}); refusing to touch it: {fix}"
        )
    return schema


def upgrade_v1(c: sqlite3.Connection) -> None:
    """Schema 1 -> 2 inside the caller's transaction: a checksum per row, the claims table."""
    c.execute("ALTER TABLE trials ADD COLUMN checksum TEXT NOT NULL DEFAULT ''")
    cols = ", ".join(SUMMED)
    rows = c.execute(f"SELECT {cols} FROM trials").fetchall()
    c.executemany(
        "UPDATE trials SET checksum=? WHERE point_key=? AND backend=? AND trial=?",
        [(row_checksum(r), r[0], r[1], r[2]) for r in rows],
    )
    c.execute(CREATE_CLAIMS)
    c.execute("UPDATE meta SET value=? WHERE key='schema'", (SCHEMA,))
