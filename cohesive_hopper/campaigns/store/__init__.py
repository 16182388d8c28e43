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

The package, one idea a module (its names are re-exported here):

* :mod:`~cohesive_hopper.campaigns.store.schema`: what a row is (tables, checksummed columns,
  point keys, version tags, :class:`StoredTrial`, the schema id and the upgrade from schema 1);
* :mod:`~cohesive_hopper.campaigns.store.results`: :class:`ResultStore` (opening, transactions,
  metadata, versions, writing and reading rows);
* :mod:`~cohesive_hopper.campaigns.store.claims`: how concurrent sweeps split the work;
* :mod:`~cohesive_hopper.campaigns.store.export`: the CSV export;
* :mod:`~cohesive_hopper.campaigns.store.files`: the file on disk (SQLite header, read-only
  connections, -wal and -shm files) and output files in general (:func:`atomic_write`,
  :func:`check_output_file`);
* :mod:`~cohesive_hopper.campaigns.store.errors`: :class:`StoreWriteError`,
  :class:`CorruptStoreError`.
"""

from ..._version import MODEL_REVISION
from .claims import CLAIM_LEASE
from .errors import CorruptStoreError, StoreWriteError
from .files import atomic_write, check_output_file
from .results import ResultStore
from .schema import (
    DETERMINISTIC_COLUMNS,
    SCHEMA,
    SCHEMA_V1,
    StoredTrial,
    canonical_params_json,
    point_key,
    row_checksum,
    version_tag,
)

__all__ = [
    "CLAIM_LEASE",
    "DETERMINISTIC_COLUMNS",
    "MODEL_REVISION",
    "SCHEMA",
    "SCHEMA_V1",
    "CorruptStoreError",
    "ResultStore",
    "StoreWriteError",
    "StoredTrial",
    "atomic_write",
    "canonical_params_json",
    "check_output_file",
    "point_key",
    "row_checksum",
    "version_tag",
]
