"""The store and the sweep under failure: inputs never overwritten, outputs never left
half-written, damage detected, versions not mixed, disk full and read-only file systems reported
with their cause, concurrent sweeps splitting the work, claims of a dead sweep taken over, pool
workers dying with their parent."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import threading
import time
from concurrent.futures import Executor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from test_sweep import BASE_KW  # the tiny scene of test_sweep: trials of a fraction of a second

from cohesive_hopper import TrialResult, presets
from cohesive_hopper.campaigns import store as store_mod
from cohesive_hopper.campaigns.store import (
    CorruptStoreError,
    ResultStore,
    StoreWriteError,
    point_key,
    version_tag,
)
from cohesive_hopper.campaigns.store import schema as store_schema  # where version_tag reads it
from cohesive_hopper.campaigns.sweep import expand_grid, run_sweep, sweep_seed


def _base():
    return presets.paper().updated(BASE_KW)


class _NoWork(Executor):
    """An executor that fails the test if any work reaches it."""

    def submit(self, fn, /, *args, **kwargs):  # pragma: no cover - must not run
        raise AssertionError("work was submitted although the sweep must refuse")


def _res(seed: int) -> TrialResult:
    return TrialResult(
        seed=seed,
        status="clogged",
        clogged=True,
        avalanche=3,
        left=5,
        exit_times=np.linspace(0.5, 2.0, 40),
        settle_time=10.0,
        discharge_time=4.5,
        settle_steps=100,
        discharge_steps=45,
        wall_time=0.1,
    )


def _filled(path: Path, n: int = 3, code_version: str | None = None) -> str:
    p = presets.paper(n=8)
    key = point_key(p)
    with ResultStore(path) as s:
        s.add(key, "numpy", {"n": 8}, p, [(i, _res(10 + i)) for i in range(n)], code_version)
    c = sqlite3.connect(path)
    c.execute("PRAGMA wal_checkpoint(TRUNCATE)")  # every row in the main file
    c.close()
    return key


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- never overwrite an input ----------------------------------------------------------------
def test_export_onto_its_own_store_is_refused_and_the_store_survives(tmp_path):
    db = tmp_path / "s.sqlite"
    _filled(db)
    before = _digest(db)
    other = tmp_path / "other.sqlite"
    _filled(other)
    with ResultStore(db, readonly=True) as s:
        with pytest.raises(ValueError, match="refusing to overwrite"):
            s.export_csv(db)
        with pytest.raises(ValueError, match="SQLite database; refusing to overwrite"):
            s.export_csv(other)
    assert _digest(db) == before
    with ResultStore(db) as s:
        assert len(s) == 3 and s.verify() == 3


def test_reading_a_missing_store_creates_nothing(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        ResultStore(tmp_path / "nope.sqlite", readonly=True)
    assert list(tmp_path.iterdir()) == []


def _beside(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_a_read_only_open_leaves_no_file_beside_the_store(tmp_path):
    """A read-only connection to a WAL database creates -wal and -shm beside it and cannot
    remove them; reading a store (export, analysis) once left both behind."""
    db = tmp_path / "s.sqlite"
    _filled(db)
    before, digest = _beside(tmp_path), _digest(db)
    assert before == ["s.sqlite"]
    (tmp_path / "out").mkdir()
    with ResultStore(db, readonly=True) as s:
        assert s.verify() == 3
        s.export_csv(tmp_path / "out" / "s.csv")
    assert _beside(tmp_path) == ["out", "s.sqlite"] and _digest(db) == digest
    # a writer that is open meanwhile keeps its files: only SQLite's last connection drops them
    with ResultStore(db) as w:
        with ResultStore(db, readonly=True) as s:
            assert len(s) == 3
        assert {"s.sqlite-wal", "s.sqlite-shm"} <= set(_beside(tmp_path))
        w.add("k" * 32, "numpy", {}, presets.paper(n=8), [(0, _res(1))])
    with ResultStore(db, readonly=True) as s:
        assert len(s) == 4
    assert _beside(tmp_path) == ["out", "s.sqlite"]


def _refused(path: Path, kind: str) -> None:
    """A file a store refuses to open: foreign, of another schema, or damaged (all WAL)."""
    if kind == "foreign":
        c = sqlite3.connect(path)
        c.execute("PRAGMA journal_mode=WAL")
        c.execute("CREATE TABLE stuff (a INTEGER)")
        c.commit()
        c.close()
        return
    _filled(path)
    if kind == "other-schema":
        c = sqlite3.connect(path)
        c.execute("UPDATE meta SET value='cohesive-hopper-results/9' WHERE key='schema'")
        c.commit()
        c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        c.close()
    else:
        _damage(path, "page")


@pytest.mark.parametrize("kind", ["foreign", "other-schema", "damaged"])
@pytest.mark.parametrize("readonly", [False, True])
def test_a_refused_open_leaves_no_file_beside_it(tmp_path, kind, readonly):
    """The file is inspected through a read-only connection before it is refused: that
    connection once left -wal and -shm beside a file the store promises not to touch."""
    db = tmp_path / "x.sqlite"
    _refused(db, kind)
    before, digest, mtime = _beside(tmp_path), _digest(db), db.stat().st_mtime_ns
    assert before == ["x.sqlite"]
    with pytest.raises(ValueError, match="refusing to touch it"):
        ResultStore(db, readonly=readonly)
    assert _beside(tmp_path) == before
    assert _digest(db) == digest and db.stat().st_mtime_ns == mtime


def test_a_resume_refused_for_another_version_leaves_no_file_beside_the_store(
    tmp_path, monkeypatch
):
    db = tmp_path / "s.sqlite"
    _filled(db)
    monkeypatch.setattr(store_schema, "MODEL_REVISION", store_mod.MODEL_REVISION + 1)
    with pytest.raises(ValueError, match="a resume would mix"):
        run_sweep(presets.paper(n=8), {"n": [8]}, 3, db, executor=_NoWork(), progress=False)
    assert _beside(tmp_path) == ["s.sqlite"]


def test_a_failed_export_leaves_the_previous_csv(tmp_path, monkeypatch):
    db = tmp_path / "s.sqlite"
    _filled(db)
    out = tmp_path / "s.csv"
    out.write_text("previous\n")

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with ResultStore(db, readonly=True) as s, pytest.raises(OSError, match="No space"):
        s.export_csv(out)
    assert out.read_text() == "previous\n"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary


def _stored_calibration(out: Path) -> dict:
    """Keyword arguments of a quick calibration into ``out`` whose trials are all stored
    already (made-up outcomes), so that a call runs no trial and only analyses and writes."""
    from cohesive_hopper.campaigns import calibrate as cal
    from cohesive_hopper.campaigns.run_config import RunConfig

    kw = {"a_values": [0.046], "quick": True, "trials": 3}
    pl = cal.plan(**kw)
    out.mkdir()
    with ResultStore(out / "calibration.sqlite") as db:
        for j, pt in enumerate(expand_grid(pl.base, pl.points())):
            res = [(i, _res(100 * j + i)) for i in range(3)]
            db.add(pt.key, "numpy", pt.values, pt.params, res)
    return {**kw, "run": RunConfig(backend="numpy", progress=False)}


def test_a_failed_calibration_figure_leaves_the_previous_one(tmp_path, monkeypatch):
    """A kill or a full disk while calibrate writes its figure once left a 0-byte
    calibration.png: every output now goes through a temporary file and a rename."""
    matplotlib = pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from cohesive_hopper.campaigns import calibrate as cal

    out = tmp_path / "cal"
    kw = _stored_calibration(out)
    first = cal.calibrate(out, **kw)
    assert first.summary.ran == 0 and first.figure is not None
    before = {f.name: _digest(f) for f in (first.table, first.figure, first.report)}
    assert first.figure.read_bytes().startswith(b"\x89PNG")

    def dies_mid_write(self, fname, *a, **k):  # half a PNG, then the disk is full
        if hasattr(fname, "write"):
            fname.write(b"\x89PNG\r\n")
        else:
            Path(fname).write_bytes(b"\x89PNG\r\n")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", dies_mid_write)
    with pytest.raises(OSError, match="No space"):
        cal.calibrate(out, **kw)
    assert {f.name: _digest(f) for f in (first.table, first.figure, first.report)} == before
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary
    assert matplotlib.pyplot.get_fignums() == []  # the failed figure was closed


def test_calibrate_honours_allow_version_mix(tmp_path, monkeypatch, capsys):
    """``calibrate --allow-version-mix`` was accepted and ignored: a calibration store of
    another model revision is refused unless it is given."""
    from cohesive_hopper import cli

    out = tmp_path / "cal"
    _stored_calibration(out)
    monkeypatch.setattr(store_schema, "MODEL_REVISION", store_mod.MODEL_REVISION + 1)
    argv = ["calibrate", "--quick", "--a", "0.046", "--trials", "3", "--out", str(out)]
    argv += ["--backend", "numpy", "--no-progress"]
    assert cli.main(argv) == 2
    assert "a resume would mix" in capsys.readouterr().err
    assert cli.main([*argv, "--allow-version-mix"]) == 0
    assert "ran 0 trials (57 stored)" in capsys.readouterr().out


# -- damage is detected ----------------------------------------------------------------------
def test_zeroed_bytes_inside_a_row_are_detected_before_use(tmp_path):
    db = tmp_path / "s.sqlite"
    _filled(db)
    raw = bytearray(db.read_bytes())
    at = raw.find(b'"interactions"')  # inside the params JSON of a row
    assert at > 0
    raw[at : at + 300] = bytes(300)
    db.write_bytes(bytes(raw))
    with pytest.raises((CorruptStoreError, ValueError), match="damaged|corrupted"):
        with ResultStore(db) as s:  # opening may already see it; reading must
            s.verify()
    with pytest.raises((CorruptStoreError, ValueError), match="damaged|corrupted"):
        run_sweep(presets.paper(n=8), {"n": [8]}, 3, db, executor=_NoWork(), progress=False)


def test_every_row_carries_a_checksum_of_its_values(tmp_path):
    db = tmp_path / "s.sqlite"
    key = _filled(db)
    c = sqlite3.connect(db)
    c.execute("UPDATE trials SET avalanche=4 WHERE trial=1")  # a silent change of one value
    c.commit()
    c.close()
    with ResultStore(db, readonly=True) as s:
        with pytest.raises(CorruptStoreError, match=rf"point '{key}', backend 'numpy', trial 1"):
            list(s.trials())
        with pytest.raises(CorruptStoreError):
            s.export_csv(tmp_path / "s.csv")
    assert not (tmp_path / "s.csv").exists()


def _damage(path: Path, kind: str) -> None:
    """Damage the SQLite structure of a store: a zeroed page header, or the file cut in half."""
    raw = bytearray(path.read_bytes())
    if kind == "page":
        raw[4096 : 4096 + 100] = bytes(100)  # the header of the second page
    else:
        raw = raw[: len(raw) // 2]
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("kind", ["page", "truncated"])
def test_a_damaged_store_is_refused_as_damaged_not_as_an_output(tmp_path, kind, capsys):
    """Exporting a damaged store once said "choose another output file": the store is the
    input, and the message must say that it is damaged, naming it."""
    from cohesive_hopper.cli import main

    db = tmp_path / "s.sqlite"
    _filled(db)
    _damage(db, kind)
    before = _digest(db)
    said = f"store {str(db)!r} is damaged"
    with pytest.raises(CorruptStoreError, match="restore it from a copy") as e:
        ResultStore(db, readonly=True)
    assert said in str(e.value) and "output" not in str(e.value)
    out = tmp_path / "s.csv"
    assert main(["export", str(db), str(out)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert said in line and "output" not in line, line
    # a sweep into it (the store is its output as well) is refused as damaged too
    with pytest.raises(CorruptStoreError, match="is damaged.*another output file") as e:
        run_sweep(presets.paper(n=8), {"n": [8]}, 3, db, executor=_NoWork(), progress=False)
    assert said in str(e.value)
    assert not out.exists() and _digest(db) == before


# -- versions are not mixed ------------------------------------------------------------------
def test_resume_across_code_versions_is_refused_unless_allowed(tmp_path, monkeypatch):
    db = tmp_path / "s.sqlite"
    _filled(db)  # rows of this code
    base, grid = presets.paper(n=8), {"n": [8]}
    # the same code: the three stored trials are simply skipped
    assert run_sweep(base, grid, 3, db, executor=_NoWork(), progress=False).skipped == 3
    stored = store_mod.MODEL_REVISION
    monkeypatch.setattr(store_schema, "MODEL_REVISION", stored + 1)
    with pytest.raises(ValueError, match=r"holds 3 trials of .*a resume would mix"):
        run_sweep(base, grid, 3, db, executor=_NoWork(), progress=False)
    s = run_sweep(base, grid, 3, db, executor=_NoWork(), progress=False, allow_version_mix=True)
    assert s.skipped == 3
    with ResultStore(db, readonly=True) as st:
        assert st.versions() == {f"{version_tag().rsplit('-', 1)[0]}-{stored}": 3}


# -- disk full, read-only --------------------------------------------------------------------
def test_disk_full_names_the_real_cause_and_keeps_the_stored_rows(tmp_path):
    db = tmp_path / "s.sqlite"
    key = _filled(db)
    with ResultStore(db) as s:
        pages = s._conn.execute("PRAGMA page_count").fetchone()[0]
        s._conn.execute(f"PRAGMA max_page_count={pages + 1}")  # the disk is full after one page
        many = [(i, _res(i)) for i in range(10, 400)]
        with pytest.raises(StoreWriteError, match="full.*stored before are intact") as e:
            s.add(key, "numpy", {"n": 8}, presets.paper(n=8), many)
        assert "no transaction is active" not in str(e.value)
    with ResultStore(db, readonly=True) as s:
        assert len(s) == 3 and s.verify() == 3


def _unshare_ok() -> bool:
    if sys.platform != "linux" or shutil.which("unshare") is None:
        return False
    r = subprocess.run(["unshare", "-rm", "true"], capture_output=True, check=False)
    return r.returncode == 0


READONLY_SCRIPT = textwrap.dedent(
    """
    import sys
    from cohesive_hopper.campaigns.store import ResultStore
    from cohesive_hopper.cli import main
    db, out = sys.argv[1], sys.argv[2]
    with ResultStore(db, readonly=True) as s:
        print("rows", len(s), s.verify())
    try:
        ResultStore(db)
    except ValueError as e:
        print("write refused:", e)
    folder = db.rsplit("/", 1)[0]
    # outputs on the read-only file system: refused in one line before any work
    print("json", main(["trial", "--n", "6", "--json", folder + "/r.json"]))
    print("out", main(["reproduce", "fig2", "--quick", "--out", folder + "/rep"]))
    sys.exit(main(["export", db, out]))
    """
)


@pytest.mark.skipif(not _unshare_ok(), reason="needs unshare -rm (user + mount namespaces)")
def test_store_on_a_read_only_file_system_is_read_and_exported(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    _filled(ro / "s.sqlite")
    script = tmp_path / "ro.py"
    script.write_text(READONLY_SCRIPT)
    out = tmp_path / "s.csv"
    cmd = (
        f"mount --bind {ro} {ro} && mount -o remount,ro,bind {ro} && "
        f"{sys.executable} {script} {ro / 's.sqlite'} {out}"
    )
    r = subprocess.run(
        ["unshare", "-rm", "sh", "-c", cmd], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert "rows 3 3" in r.stdout
    assert "write refused:" in r.stdout and "read-only" in r.stdout
    assert "corrupted" not in r.stdout + r.stderr
    assert len(out.read_text().splitlines()) == 4
    assert "json 2" in r.stdout and "out 2" in r.stdout
    errs = r.stderr.strip().splitlines()
    assert len(errs) == 2 and "--json" in errs[0] and "--out" in errs[1], r.stderr
    assert all("Read-only file system" in e for e in errs)


# -- concurrent sweeps -----------------------------------------------------------------------
def test_two_sweeps_on_one_store_split_the_work(tmp_path):
    db = tmp_path / "s.sqlite"
    grid, trials = {"g_s": [0.03, 0.04]}, 3
    out: list = [None, None]
    start = threading.Barrier(2)

    def sweep(j: int) -> None:
        with ThreadPoolExecutor(1) as ex:
            start.wait()
            out[j] = run_sweep(
                _base(), grid, trials, db, root_seed=3, batch_size=1, executor=ex, progress=False
            )

    th = [threading.Thread(target=sweep, args=(j,)) for j in range(2)]
    for t in th:
        t.start()
    for t in th:
        t.join(timeout=300)
    a, b = out
    assert a is not None and b is not None
    assert a.ran + b.ran == 2 * trials, "a trial was computed twice (or not at all)"
    assert a.ran >= 1 and b.ran >= 1, "one sweep did all the work"
    assert a.by_others == b.ran and b.by_others == a.ran
    with ResultStore(db, readonly=True) as s:
        rows = s.rows(("point_key", "trial", "seed"))
        assert s._conn.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0
    assert len(rows) == 2 * trials
    assert all(seed == sweep_seed(3, k, i) for k, i, seed in rows)


def test_a_dead_sweeps_claims_expire_and_are_taken_over(tmp_path):
    db = tmp_path / "s.sqlite"
    (pt,) = expand_grid(_base(), {"g_s": [0.04]})
    with ResultStore(db) as s:
        assert s.claim(pt.key, "numpy", [0, 1], owner="dead-host:1:x", lease=1.0) == [0, 1]
        assert s.claim(pt.key, "numpy", [0, 1], owner="someone-else") == []
    t0 = time.monotonic()
    with ThreadPoolExecutor(1) as ex:
        s = run_sweep(
            _base(), {"g_s": [0.04]}, 2, db, executor=ex, progress=False, lease=5.0, poll=0.1
        )
    assert s.ran == 2 and time.monotonic() - t0 >= 0.5  # it waited for the lease to run out
    with ResultStore(db, readonly=True) as st:
        assert st.stored_trials(pt.key, "numpy") == {0, 1}


def test_claims_of_a_dead_process_on_this_host_are_taken_at_once(tmp_path):
    import socket

    gone = subprocess.Popen(["true"])
    gone.wait()  # its pid now names no process
    db = tmp_path / "s.sqlite"
    (pt,) = expand_grid(_base(), {"g_s": [0.04]})
    with ResultStore(db) as s:
        dead = f"{socket.gethostname()}:{gone.pid}:x"
        assert s.claim(pt.key, "numpy", [0, 1], owner=dead, lease=3600.0) == [0, 1]
        assert s.claim(pt.key, "numpy", [0, 1], owner="me") == [0, 1]


def test_an_unreachable_scheduler_is_one_line_not_a_traceback():
    pytest.importorskip("distributed")
    from cohesive_hopper.campaigns.sweep import dask_executor

    with pytest.raises(ValueError, match=r"scheduler: no Dask scheduler answers at") as e:
        dask_executor("tcp://127.0.0.1:1", timeout=1.0)
    assert "\n" not in str(e.value)


def test_an_unreachable_scheduler_leaves_no_store_file(tmp_path, monkeypatch, capsys):
    """The sweep once created its store before it reached the scheduler, and an unreachable
    one left an empty store file behind; the scheduler is now reached first."""
    pytest.importorskip("distributed")
    from cohesive_hopper.campaigns import sweep as sweep_mod
    from cohesive_hopper.cli import main

    real = sweep_mod.dask_executor
    monkeypatch.setattr(sweep_mod, "dask_executor", lambda address: real(address, timeout=1.0))
    db, nobody = tmp_path / "s.sqlite", "tcp://127.0.0.1:1"  # nothing listens on port 1
    with pytest.raises(ValueError, match=r"scheduler: no Dask scheduler answers at"):
        run_sweep(_base(), {"g_s": [0.04]}, 1, db, scheduler=nobody, progress=False)
    assert _beside(tmp_path) == []
    argv = ["sweep", "--grid", "g_s=0.04", "--trials", "1", "--store", str(db)]
    argv += ["--set", "n=8", "--scheduler", nobody, "--no-progress"]
    assert main(argv) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "no Dask scheduler answers" in line and "--scheduler" in line, line
    assert _beside(tmp_path) == []


# -- pool workers die with their parent ------------------------------------------------------
LONG_SCRIPT = textwrap.dedent(
    """
    import sys
    from cohesive_hopper import presets
    from cohesive_hopper.campaigns.sweep import run_sweep
    if __name__ == "__main__":
        # a trial that runs for minutes: it is killed long before it ends
        base = presets.paper(n=60, phi_c=0.0, g_s=0.01, dt=0.5, solver="exact", max_time=1e6)
        run_sweep(base, {"g_s": [0.01]}, 1, sys.argv[1], max_workers=1, progress=False)
    """
)


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with open(task / "children") as fh:
            out |= {int(x) for x in fh.read().split()}
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_pool_workers_die_with_a_killed_sweep(tmp_path):
    script = tmp_path / "long.py"
    script.write_text(LONG_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path / "s.sqlite")])
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not workers:
            time.sleep(0.2)
            # the spawn pool: a resource tracker and the worker; the worker imports the package
            for c in _children(proc.pid):
                with contextlib.suppress(FileNotFoundError, ProcessLookupError):
                    if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text():
                        workers.add(c)
        assert workers, "no pool worker appeared"
        time.sleep(2.0)  # the worker is inside its task
        os.kill(proc.pid, signal.SIGKILL)  # the parent only, not its process group
        proc.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "a pool worker outlived its sweep"
    finally:
        if proc.poll() is None:
            proc.kill()
        for w in workers:  # never leave one behind, even when the test fails
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_a_schema_1_store_is_read_as_is_and_upgraded_when_written(tmp_path):
    db = tmp_path / "v1.sqlite"
    _filled(db)
    c = sqlite3.connect(db)  # turn it into the first schema: no checksums, no claims
    c.execute("ALTER TABLE trials DROP COLUMN checksum")
    c.execute("DROP TABLE claims")
    c.execute("UPDATE meta SET value=? WHERE key='schema'", (store_mod.SCHEMA_V1,))
    c.commit()
    c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    c.close()
    before = _digest(db)
    with ResultStore(db, readonly=True) as s:
        assert [t.trial for t in s.trials()] == [0, 1, 2]
    assert _digest(db) == before  # reading did not upgrade it
    with ResultStore(db) as s:
        assert s.meta()["schema"] == store_mod.SCHEMA and s.verify() == 3
        assert s.claim(s.rows(("point_key",))[0][0], "numpy", [5], owner="me") == [5]
