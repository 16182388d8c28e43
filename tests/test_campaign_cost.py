"""benchmarks/campaign_cost.py --store: a finished campaign's droplet-steps, against a count
made step by step."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from cohesive_hopper import TrialResult, presets
from cohesive_hopper.campaigns.store import ResultStore
from cohesive_hopper.campaigns.sweep import expand_grid

ROOT = Path(__file__).resolve().parents[1]


def _load(monkeypatch):
    # the script sets NUMBA_NUM_THREADS=1 where it is unset, as its campaign workers run; in this
    # process numba's threads may already run with another count, which numba then refuses
    try:
        import numba
    except ImportError:  # no numba: no thread count to keep
        pass
    else:
        monkeypatch.setenv("NUMBA_NUM_THREADS", str(numba.config.NUMBA_NUM_THREADS))
    spec = importlib.util.spec_from_file_location(
        "campaign_cost", ROOT / "benchmarks" / "campaign_cost.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_droplet_steps_match_a_count_step_by_step(tmp_path, monkeypatch) -> None:
    cost = _load(monkeypatch)
    rng = np.random.default_rng(5)
    db = tmp_path / "c.sqlite"
    expected_settle = expected_discharge = 0.0
    with ResultStore(db) as st:
        for n in (12, 20):  # two points of different N
            (pt,) = expand_grid(presets.paper(), [{"n": n}])
            rows = []
            for i in range(4):
                steps, h = int(rng.integers(50, 200)), 0.5
                span = steps * h
                s = int(rng.integers(0, n + 1))
                exits = np.sort(rng.uniform(0.0, span, s))
                rows.append(
                    (
                        i,
                        TrialResult(
                            seed=i,
                            status="clogged" if s < n else "empty",
                            clogged=s < n,
                            avalanche=s,
                            left=n - s,
                            exit_times=exits,
                            settle_time=10.0,
                            discharge_time=span,
                            settle_steps=30 + i,
                            discharge_steps=steps,
                            wall_time=1.5,
                        ),
                    )
                )
                expected_settle += n * (30 + i)
                # step j runs from j h to (j + 1) h: the droplets not exited at its midpoint
                mid = (np.arange(steps) + 0.5) * h
                expected_discharge += float((n - (exits[None, :] < mid[:, None]).sum(1)).sum())
            st.add(pt.key, "numpy", pt.values, pt.params, rows)
    trials, settle, discharge, wall = cost.droplet_steps(db)
    assert trials == 8 and wall == pytest.approx(12.0)
    assert settle == expected_settle
    # the exit-time integral and the midpoint count differ by at most half a step per exit
    assert discharge == pytest.approx(expected_discharge, abs=0.5 * 2 * 20 * 4)
    assert abs(discharge - expected_discharge) < 0.01 * expected_discharge
    lines = cost.report_store(db, 100.0, 2)
    assert f"{settle + discharge:.3e}" in lines[1]
    assert f"{1200 * 2 / (settle + discharge) * 1e9:.1f}" in lines[3]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--store", "missing.sqlite"], "--store: missing.sqlite is not a file"),
        (["--wall", "10"], "--wall must be a wall time > 0 [s], given with --store"),
    ],
)
def test_bad_store_options_are_refused_before_work(tmp_path, args, message) -> None:
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, ROOT / "benchmarks" / "campaign_cost.py", *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert out.returncode == 2
    assert message in out.stderr
