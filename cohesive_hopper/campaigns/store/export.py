"""A result store as CSV: one line per trial, written atomically, never over a store."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .files import MAGIC, atomic_write, check_output_file
from .schema import StoredTrial, times_json


def check_target(store: Path, path: str | os.PathLike[str]) -> Path:
    """The CSV file ``path`` an export of the store file ``store`` may write, checked before
    any row is read.

    Raises:
        ValueError: ``path`` is the store (or its journal), an SQLite database, a folder, or
            in a missing folder (one line naming ``csv``).
    """
    out = Path(path)
    check_output_file(out, "csv")
    for p in (store, *(Path(str(store) + s) for s in ("-wal", "-shm", "-journal"))):
        if out.exists() and p.exists() and os.path.samefile(out, p):
            raise ValueError(
                f"csv: {str(out)!r} is the store being exported; refusing to overwrite it: "
                f"give another file name"
            )
    if out.is_file():
        with open(out, "rb") as fh:
            if fh.read(len(MAGIC)) == MAGIC:
                raise ValueError(
                    f"csv: {str(out)!r} is an SQLite database; refusing to overwrite it: "
                    f"give another file name"
                )
    return out


def write_csv(out: Path, trials: Sequence[StoredTrial]) -> int:
    """Write ``trials`` to the CSV file ``out`` (checked by :func:`check_target`); returns the
    number of rows.

    One line per trial: the swept values (one column per swept name, ``point.NAME``), the
    key columns, the outcome, times, steps, code version; ``exit_times`` as a JSON list.
    The file is written to a temporary file beside it and renamed, so a failed export
    leaves any previous file as it was.
    """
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
                    times_json(r.exit_times),
                ]
            )

    atomic_write(out, write, newline="")
    return len(trials)
