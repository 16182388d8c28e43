"""benchmarks/ab_speed.py: two trees' workers run alternately and report paired ratios."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "ab_speed.py"


def test_a_tree_against_itself_reports_the_paired_ratio() -> None:
    out = subprocess.run(
        [sys.executable, SCRIPT, "--a", ROOT, "--b", ROOT, "--reps", "4"]
        + ["step", "lagged", "1", "numpy", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    m = re.search(
        r"speed B/A median ([0-9.]+) \(quartiles ([0-9.]+) ([0-9.]+)\) over 4", out.stdout
    )
    assert m, out.stdout
    median, lo, hi = map(float, m.groups())
    assert 0 < lo <= median <= hi


def test_a_folder_that_is_no_source_tree_is_refused(tmp_path) -> None:
    out = subprocess.run(
        [sys.executable, SCRIPT, "--a", tmp_path, "--b", ROOT, "step", "lagged", "1", "numpy", "2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert f"{tmp_path} is not a source tree of this project" in out.stderr
