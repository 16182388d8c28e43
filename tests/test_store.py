"""The result store: keyed rows, no duplicates, foreign or corrupted files refused untouched."""

import hashlib
import sqlite3

import numpy as np
import pytest

from cohesive_hopper import TrialResult, presets
from cohesive_hopper.campaigns.store import SCHEMA, ResultStore, point_key
from cohesive_hopper.model.params import Params


def _res(seed: int, clogged: bool = True) -> TrialResult:
    return TrialResult(
        seed=seed,
        status="clogged" if clogged else "empty",
        clogged=clogged,
        avalanche=3,
        left=5,
        exit_times=np.array([0.5, 1.25, 2.0]),
        settle_time=10.0,
        discharge_time=4.5,
        settle_steps=100,
        discharge_steps=45,
        wall_time=0.1,
    )


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_rows_round_trip_and_duplicates_are_ignored(tmp_path):
    p = presets.paper(n=8)
    key = point_key(p)
    db = tmp_path / "r.sqlite"
    with ResultStore(db) as s:
        assert s.meta()["schema"] == SCHEMA
        assert s.add(key, "numpy", {"n": 8}, p, [(0, _res(11)), (1, _res(12, False))]) == 2
        # the same trials again (a re-run, or a task computed twice): nothing added
        assert s.add(key, "numpy", {"n": 8}, p, [(1, _res(12, False)), (2, _res(13))]) == 1
        assert len(s) == 3
        assert s.stored_trials(key, "numpy") == {0, 1, 2}
        assert s.stored_trials(key, "numba") == set()
    with ResultStore(db) as s:  # reopen: committed rows persist
        got = list(s.trials(key, "numpy"))
        assert [t.trial for t in got] == [0, 1, 2]
        r = got[1].result
        assert (r.seed, r.status, r.clogged, r.avalanche, r.left) == (12, "empty", False, 3, 5)
        assert np.array_equal(r.exit_times, [0.5, 1.25, 2.0])
        assert got[0].params == p.to_dict() and got[0].point == {"n": 8}
        n = s.export_csv(tmp_path / "r.csv")
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert n == 3 and len(lines) == 4
    assert lines[0].startswith("point.n,point_key,backend,trial,seed,status")
    assert lines[2].split(",")[:6] == ["8", key, "numpy", "1", "12", "empty"]


def test_point_key_is_canonical():
    a = presets.paper(n=8).updated(phi_c=2e-4)
    b = presets.paper(phi_c=2e-4).updated(n=8)
    assert point_key(a) == point_key(b)
    assert point_key(a) != point_key(a.updated(g_s=0.011))


#: the point keys of the two presets, as the code before ``contact_law`` existed made them
KEYS_BEFORE_CONTACT_LAW = {
    "paper": "78c81d9c93bc4600dde201890698e599",
    "fast": "36a801ad2f76036ce6ab1dc61c60fc53",
}


def test_a_parameter_at_its_default_keeps_the_stored_keys():
    """``contact_law`` was added after stores were written: at its default it is left out of
    the params dict, so the keys (and the stored params text) of earlier trials stay valid."""
    for name, key in KEYS_BEFORE_CONTACT_LAW.items():
        p = getattr(presets, name)()
        assert point_key(p) == key
        d = p.to_dict()
        assert "contact_law" not in d["interactions"]
        assert Params.from_dict(d) == p
        h = p.updated(contact_law="hertz")
        assert h.to_dict()["interactions"]["contact_law"] == "hertz"
        assert Params.from_dict(h.to_dict()) == h
        assert point_key(h) != key  # hertz trials are never mixed with durian ones


@pytest.mark.parametrize("kind", ["text", "truncated_sqlite", "foreign_sqlite", "other_schema"])
def test_foreign_or_corrupted_file_refused_and_untouched(tmp_path, kind):
    f = tmp_path / "x.sqlite"
    if kind == "text":
        f.write_text("point,trial\n1,2\n")
    else:
        good = tmp_path / "good.sqlite"
        if kind == "foreign_sqlite":
            c = sqlite3.connect(good)
            c.execute("CREATE TABLE stuff (a INTEGER)")
            c.execute("INSERT INTO stuff VALUES (1)")
            c.commit()
            c.close()
        else:
            with ResultStore(good) as s:
                s.add("k" * 32, "numpy", {}, presets.paper(n=8), [(0, _res(1))])
            c = sqlite3.connect(good)
            c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            if kind == "other_schema":
                c.execute("UPDATE meta SET value='something-else/9' WHERE key='schema'")
                c.commit()
                c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            c.close()
        raw = good.read_bytes()
        if kind == "truncated_sqlite":  # a valid header, then garbage pages
            raw = raw[:100] + bytes(range(256)) * 20
        f.write_bytes(raw)
    before = _digest(f)
    mtime = f.stat().st_mtime_ns
    with pytest.raises(ValueError, match="refusing to touch it") as e:
        ResultStore(f)
    assert str(f) in str(e.value)
    assert _digest(f) == before and f.stat().st_mtime_ns == mtime


def test_missing_folder_refused(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        ResultStore(tmp_path / "nope" / "r.sqlite")


def test_root_seed_bound_once(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as s:
        s.bind_root_seed(3)
        s.bind_root_seed(3)
        with pytest.raises(ValueError, match="root_seed 4 differs"):
            s.bind_root_seed(4)


def test_sqlite_file_without_tables_is_initialised(tmp_path):
    f = tmp_path / "empty.sqlite"
    c = sqlite3.connect(f)
    c.execute("PRAGMA user_version=0")
    c.commit()
    c.close()
    with ResultStore(f) as s:
        assert s.meta()["schema"] == SCHEMA and len(s) == 0
