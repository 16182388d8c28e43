"""The command line runs trials, prints one line per trial and writes JSON."""

from __future__ import annotations

import json
import subprocess
import sys

from cohesive_hopper import TrialResult
from cohesive_hopper.cli import main


def test_trial_command_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    args = [
        "trial",
        "--w-over-d",
        "3",
        "--phi-c",
        "1e-4",
        "--g",
        "0.04",
        "--trials",
        "2",
        "--seed",
        "1",
        "--n",
        "6",
        "--dt",
        "1.0",
        "--solver",
        "jacobi",
        "--json",
        str(out),
    ]
    assert main(args) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln and not ln.startswith("#")]
    assert lines[0].split()[:4] == ["trial", "clogged", "s", "left"]
    rows = [ln.split() for ln in lines[1:]]
    assert len(rows) == 2
    data = json.loads(out.read_text())
    trials = [TrialResult.from_dict(t) for t in data["trials"]]
    for row, t in zip(rows, trials, strict=True):
        assert row[1] == str(t.clogged) and int(row[2]) == t.avalanche and int(row[3]) == t.left
    assert data["params"]["droplets"]["n"] == 6


def test_bad_input_is_a_clear_error(capsys):
    assert main(["trial", "--w-over-d", "0.5"]) == 2
    assert "w_over_d" in capsys.readouterr().err
    assert main(["trial", "--solver", "magic"]) == 2
    assert "solver" in capsys.readouterr().err


def test_module_entry_point():
    r = subprocess.run(
        [sys.executable, "-m", "cohesive_hopper", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0 and "trial" in r.stdout


def test_sweep_sets_the_contact_law_and_stores_it(tmp_path, capsys):
    """``--set contact_law=hertz`` runs the hertz law and keys its trials apart from durian's."""
    from cohesive_hopper.campaigns.store import ResultStore

    argv = ["sweep", "--grid", "g_s=0.03", "--trials", "1", "--workers", "1", "--backend"]
    argv += ["numpy", "--no-progress", "--set", "n=6", "--set", "numerics.dt=2.0"]
    argv += ["--set", "solver=jacobi", "--set", "max_time=20"]
    for law in ("hertz", "durian"):
        store = tmp_path / law
        assert main([*argv, "--set", f"contact_law={law}", "--store", str(store)]) == 0
        (row,) = list(ResultStore(store).trials())
        assert row.params["interactions"].get("contact_law", "durian") == law
        assert ("contact_law" in row.params["interactions"]) == (law == "hertz")
