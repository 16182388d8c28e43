"""Sweeps: bad input fails before work; SIGKILL loses nothing; any executor, same table."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import Executor, ThreadPoolExecutor

import pytest

from cohesive_hopper import presets
from cohesive_hopper.campaigns.run_config import RunConfig
from cohesive_hopper.campaigns.store import ResultStore, point_key
from cohesive_hopper.campaigns.sweep import expand_grid, run_sweep, sweep_seed

# A tiny scene: 8 droplets, big steps, quick opening; trials end by timeout after ~200 steps
# of discharge with a few droplets out, so rows carry real exit times.
BASE_KW = {
    "n": 8,
    "w_over_d": 3.0,
    "phi_c": 2e-4,
    "g_s": 0.04,
    "numerics.dt": 2.0,
    "solver": "jacobi",
    "settle_speed": 0.5,
    "clog_speed": 1e-3,
    "max_time": 100.0,
    "fill_fraction": 0.5,
    "check_every": 10,
}
GRID = {"g_s": [0.03, 0.04]}
TRIALS = 3


def _base():
    return presets.paper().updated(BASE_KW)


class _NoWork(Executor):
    """An executor that fails the test if any work reaches it."""

    def submit(self, fn, /, *args, **kwargs):  # pragma: no cover - must not run
        raise AssertionError("work was submitted although the input is bad")


@pytest.mark.parametrize(
    "grid, trials, match",
    [
        ({"no_such_param": [1]}, 2, "unknown parameter 'no_such_param'"),
        ({}, 2, "grid must be a non-empty"),
        ({"g_s": []}, 2, r"grid\['g_s'\] is empty"),
        ({"g_s": [0.03]}, 0, r"trials must be an integer in \[1, inf\], got 0"),
        ({"g_s": [-1.0]}, 2, "g_s must lie in"),
        ([], 2, "at least one point"),
    ],
)
def test_bad_input_fails_before_work(tmp_path, grid, trials, match):
    with pytest.raises(ValueError, match=match):
        run_sweep(_base(), grid, trials, tmp_path / "r.sqlite", executor=_NoWork())
    assert not (tmp_path / "r.sqlite").exists()


def test_unwritable_output_folder_fails_before_work(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        run_sweep(_base(), GRID, 2, tmp_path / "missing" / "r.sqlite", executor=_NoWork())
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        with pytest.raises(ValueError, match="not writable"):
            run_sweep(_base(), GRID, 2, ro / "r.sqlite", executor=_NoWork())
    finally:
        ro.chmod(0o755)


def test_seeds_depend_only_on_root_point_and_index():
    pts = expand_grid(_base(), GRID)
    k = pts[0].key
    assert sweep_seed(0, k, 1) == sweep_seed(0, k, 1)
    seeds = {sweep_seed(r, p.key, i) for r in (0, 1) for p in pts for i in range(4)}
    assert len(seeds) == 16
    # the list form of a grid gives the same points and keys as the product form
    assert [p.key for p in expand_grid(_base(), [{"g_s": 0.03}, {"g_s": 0.04}])] == [
        p.key for p in pts
    ]
    assert pts[0].key == point_key(_base().updated(g_s=0.03))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted sweep on the default process pool (2 workers, one trial per task)."""
    db = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    s = run_sweep(
        _base(), GRID, TRIALS, db, root_seed=7, batch_size=1, max_workers=2, progress=False
    )
    assert (s.ran, s.skipped, s.trials) == (2 * TRIALS, 0, 2 * TRIALS)
    with ResultStore(db) as st:
        rows = st.rows()
    assert len(rows) == 2 * TRIALS
    return rows


def test_reference_rows_are_real_trials(reference):
    import json

    outs = [json.loads(r[8]) for r in reference]  # exit_times
    assert any(len(o) > 0 for o in outs), "no droplet left in any trial: scene too short"
    assert len({r[3] for r in reference}) == 2 * TRIALS  # distinct seeds


def test_rerun_skips_everything(tmp_path, reference):
    db = tmp_path / "r.sqlite"
    with ThreadPoolExecutor(2) as ex:
        # the options as one RunConfig, the reference's as keywords: the same rows
        run = RunConfig(backend="numpy", root_seed=7, batch_size=2, executor=ex, progress=False)
        s1 = run_sweep(_base(), GRID, TRIALS, db, run)
        s2 = run_sweep(_base(), GRID, TRIALS, db, root_seed=7, executor=_NoWork(), progress=False)
    assert s1.ran == 2 * TRIALS and (s2.ran, s2.skipped) == (0, 2 * TRIALS)
    with ResultStore(db) as st:
        assert st.rows() == reference  # batching and executor do not change a bit
    with pytest.raises(ValueError, match="root_seed 8 differs"):
        run_sweep(_base(), GRID, TRIALS, db, root_seed=8, executor=_NoWork())


SCRIPT = textwrap.dedent(
    """
    import sys
    from cohesive_hopper import presets
    from cohesive_hopper.campaigns.sweep import run_sweep
    if __name__ == "__main__":
        base = presets.paper().updated({base!r})
        run_sweep(base, {grid!r}, {trials}, sys.argv[1], root_seed=7, batch_size=1,
                  max_workers=2, progress=False)
    """
)


def test_sigkill_mid_sweep_then_restart_gives_the_uninterrupted_table(tmp_path, reference):
    db = tmp_path / "killed.sqlite"
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.format(base=BASE_KW, grid=GRID, trials=TRIALS))
    proc = subprocess.Popen([sys.executable, str(script), str(db)], start_new_session=True)
    n_before = 0
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if db.exists():
                try:
                    with ResultStore(db) as st:
                        n_before = len(st)
                except Exception:  # the writer may be mid-creation
                    continue
                if n_before >= 1:  # kill as soon as something is stored
                    break
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    assert 1 <= n_before < 2 * TRIALS, f"kill came too late or too early ({n_before} rows)"
    with ResultStore(db) as st:
        n_after_kill = len(st)
    assert n_after_kill >= n_before  # nothing committed was lost
    s = run_sweep(
        _base(), GRID, TRIALS, db, root_seed=7, batch_size=2, max_workers=2, progress=False
    )
    assert s.skipped == n_after_kill and s.ran == 2 * TRIALS - n_after_kill
    with ResultStore(db) as st:
        assert st.rows() == reference


def test_dask_local_cluster_gives_the_same_table(tmp_path, reference, dask_cluster):
    import distributed

    with distributed.Client(dask_cluster.scheduler_address) as client:
        db = tmp_path / "dask.sqlite"
        s = run_sweep(
            _base(),
            GRID,
            TRIALS,
            db,
            root_seed=7,
            batch_size=TRIALS,
            executor=client.get_executor(),
            progress=False,
        )
    assert s.ran == 2 * TRIALS
    with ResultStore(db) as st:
        assert st.rows() == reference


def test_a_failing_task_does_not_lose_the_others(tmp_path):
    from cohesive_hopper.campaigns.sweep import SweepError

    db = tmp_path / "r.sqlite"
    # dt = 40 t0 is far beyond the RK4 stability limit (~3 t0): that point raises
    with ThreadPoolExecutor(2) as ex, pytest.raises(SweepError, match="1 of 2 tasks failed"):
        run_sweep(_base(), {"numerics.dt": [2.0, 40.0]}, 1, db, executor=ex, progress=False)
    with ResultStore(db) as st:
        assert [t.point for t in st.trials()] == [{"numerics.dt": 2.0}]


def test_equal_values_spelled_differently_are_one_point():
    import numpy as np

    from cohesive_hopper.cli.commands import _parse_set

    pts = expand_grid(_base(), {"w_over_d": [3, 3.0, np.float32(3.0), np.float64(3.0)]})
    assert len(pts) == 1 and pts[0].key == point_key(_base().updated(w_over_d=3.0))
    # the command line's --set w_over_d=3 and =3.0 give one key (and so one seed per trial)
    a, b = (_base().updated(_parse_set([f"w_over_d={v}"])) for v in ("3", "3.0"))
    assert point_key(a) == point_key(b)
    assert sweep_seed(0, point_key(a), 0) == sweep_seed(0, point_key(b), 0)
