"""Every invalid input gets one clear line: the bad-input harness.

A table of invalid inputs across the command line (run in-process through ``cli.main``), the
Python API and the Gymnasium environment. Each case states the name the message must carry;
the test asserts the exit status (CLI: 2) or the exception type (API, env), that the message is
one line, and that it names the parameter. Where the case can be caught before any work, it is
given no chance to do work (the CLI cases would otherwise run trials for minutes).
"""

from __future__ import annotations

import math
import os
import sqlite3
import warnings
from concurrent.futures import Executor

import numpy as np
import pytest

from cohesive_hopper import Params, presets, run_trials
from cohesive_hopper.campaigns.store import ResultStore
from cohesive_hopper.campaigns.sweep import run_sweep, sweep_seed
from cohesive_hopper.cli import main
from cohesive_hopper.model.params import Droplets, Gravity, Hopper, Interactions, Numerics, Protocol

TRIAL = ["trial", "--n", "6", "--dt", "1.0", "--solver", "jacobi", "--trials", "1"]
# a tiny scene, so that a case that slipped through validation would cost seconds, not hours
CHEAP = ["--set", "n=6", "--set", "numerics.dt=2.0", "--set", "solver=jacobi"]
CHEAP += ["--set", "max_time=20", "--no-progress", "--backend", "numpy"]
SWEEP = ["sweep", "--grid", "g_s=0.03", "--trials", "1", "--workers", "1"] + CHEAP
REPRO = ["reproduce", "fig2", "--quick", "--no-progress", "--backend", "numpy"]
PCN = ["reproduce", "pcn", "--quick", "--no-progress", "--backend", "numpy"]
CAL = ["calibrate", "--quick", "--no-progress", "--backend", "numpy", "--out", "{tmp}/c"]


def _grid(*grid: str) -> list[str]:
    """A sweep command with these --grid items, one trial, a scratch store."""
    out = ["sweep"]
    for g in grid:
        out += ["--grid", g]
    return out + ["--trials", "1", "--store", "{tmp}/s", "--workers", "1"] + CHEAP


def _table(cases: list[tuple]) -> list:
    """Cases (id, values..., [mark]) as pytest params."""
    out = []
    for c in cases:
        marks = [v for v in c if isinstance(v, pytest.MarkDecorator)]
        vals = [v for v in c[1:] if not isinstance(v, pytest.MarkDecorator)]
        out.append(pytest.param(*vals, id=c[0], marks=marks))
    return out


# (id, argv after the subcommand prefix, substring the one-line message must hold). "{tmp}" is
# a scratch folder, "{txt}" a text file, "{sql}" a foreign SQLite file, "{store}" a result store,
# "{damaged}" a result store whose SQLite structure is damaged (in the argv and the substring).
CLI_CASES = [
    # trial: scene values
    ("w_over_d-small", TRIAL + ["--w-over-d", "0.5"], "w_over_d"),
    ("w_over_d-negative", TRIAL + ["--w-over-d", "-1"], "w_over_d"),
    ("w_over_d-nan", TRIAL + ["--w-over-d", "nan"], "w_over_d"),
    ("w_over_d-inf", TRIAL + ["--w-over-d", "inf"], "w_over_d"),
    ("w_over_d-overflow", TRIAL + ["--w-over-d", "1e400"], "w_over_d"),
    ("w_over_d-huge", TRIAL + ["--w-over-d", "1000"], "w_over_d"),
    ("w_over_d-text", TRIAL + ["--w-over-d", "wide"], "--w-over-d"),
    ("w_over_d-below-droplet", TRIAL + ["--w-over-d", "0.9"], "w_over_d"),
    ("phi_c-negative-exp", TRIAL + ["--phi-c", "-1e-4"], "phi_c must lie in"),
    ("phi_c-negative", TRIAL + ["--phi-c", "-0.0001"], "phi_c"),
    ("phi_c-large", TRIAL + ["--phi-c", "0.2"], "phi_c"),
    ("phi_c-nan", TRIAL + ["--phi-c", "nan"], "phi_c"),
    ("phi_c-text", TRIAL + ["--phi-c", "lots"], "--phi-c"),
    ("phi_c-missing", TRIAL + ["--phi-c"], "--phi-c"),
    ("phi_c-negative-inf", TRIAL + ["--phi-c", "-inf"], "phi_c"),
    ("g-zero", TRIAL + ["--g", "0"], "g_s"),
    ("g-negative", TRIAL + ["--g", "-0.01"], "g_s"),
    ("g-negative-exp", TRIAL + ["--g", "-1e-2"], "g_s"),
    ("g-above-gmax", TRIAL + ["--g", "5"], "g_s"),
    ("g-huge", TRIAL + ["--g", "100"], "g_s"),
    ("g-text", TRIAL + ["--g", "strong"], "--g"),
    ("n-zero", TRIAL + ["--n", "0"], "n must be"),
    ("n-negative", TRIAL + ["--n", "-5"], "n must be"),
    ("n-float", TRIAL + ["--n", "1.5"], "--n"),
    ("n-huge", TRIAL + ["--n", "1000000"], "n must be"),
    ("n-text", TRIAL + ["--n", "many"], "--n"),
    ("dt-zero", TRIAL + ["--dt", "0"], "dt"),
    ("dt-negative", TRIAL + ["--dt", "-1"], "dt"),
    ("dt-denormal", TRIAL + ["--dt=1e-320"], "dt must lie in"),
    ("dt-huge", TRIAL + ["--dt", "1000"], "dt"),
    ("dt-nan", TRIAL + ["--dt", "nan"], "dt"),
    ("dt-text", TRIAL + ["--dt", "small"], "--dt"),
    ("solver", TRIAL + ["--solver", "magic"], "solver"),
    ("integrator", TRIAL + ["--integrator", "leapfrog"], "integrator"),
    ("trials-zero", TRIAL + ["--trials", "0"], "--trials"),
    ("trials-negative", TRIAL + ["--trials", "-1"], "--trials"),
    ("trials-text", TRIAL + ["--trials", "few"], "--trials"),
    ("seed-negative", TRIAL + ["--seed", "-1"], "--seed"),
    ("seed-float", TRIAL + ["--seed", "1.5"], "--seed"),
    ("seed-2^63", TRIAL + ["--seed", str(2**63)], "--seed"),
    ("batch-zero", TRIAL + ["--batch", "0"], "--batch"),
    ("batch-negative", TRIAL + ["--batch", "-3"], "--batch"),
    ("backend", TRIAL + ["--backend", "magic"], "--backend"),
    ("preset", TRIAL + ["--preset", "nope"], "preset"),
    ("json-missing-folder", TRIAL + ["--json", "{tmp}/no/such/r.json"], "--json"),
    ("json-folder", TRIAL + ["--json", "{tmp}"], "--json"),
    ("unknown-option", TRIAL + ["--bogus", "1"], "--bogus"),
    ("no-command", [], "command"),
    ("unknown-command", ["frobnicate"], "frobnicate"),
    # sweep
    ("grid-unknown", _grid("bogus=1"), "bogus"),
    ("grid-empty", _grid("g_s="), "g_s"),
    ("grid-no-equals", _grid("g_s"), "--grid"),
    ("grid-negative", _grid("g_s=-1"), "g_s"),
    ("grid-text", _grid("g_s=abc"), "g_s"),
    ("grid-mixed", _grid("phi_c=1e-4,x"), "phi_c"),
    ("grid-bool", _grid("dt=true"), "dt"),
    ("grid-n-float", _grid("n=1.5"), "n must"),
    ("grid-dotted-unknown", _grid("hopper.x=1"), "hopper.x"),
    ("grid-section-unknown", _grid("foo.bar=1"), "foo.bar"),
    ("set-height", SWEEP + ["--store", "{tmp}/s", "--set", "height=1"], "height"),
    ("set-no-equals", SWEEP + ["--store", "{tmp}/s", "--set", "height"], "--set"),
    (
        "set-bool-text",
        SWEEP + ["--store", "{tmp}/s", "--set", "wall_attraction=maybe"],
        "wall_attraction",
    ),
    (
        "set-bool-number",
        SWEEP + ["--store", "{tmp}/s", "--set", "wall_attraction=1"],
        "wall_attraction",
    ),
    ("set-wall-law", SWEEP + ["--store", "{tmp}/s", "--set", "wall_law=soft"], "wall_law"),
    (
        "set-contact-law",
        SWEEP + ["--store", "{tmp}/s", "--set", "contact_law=soft"],
        "contact_law must be one of durian, hertz",
    ),
    ("set-radius", SWEEP + ["--store", "{tmp}/s", "--set", "radius=1e-8"], "radius"),
    ("set-check-every", SWEEP + ["--store", "{tmp}/s", "--set", "check_every=0"], "check_every"),
    ("set-fill", SWEEP + ["--store", "{tmp}/s", "--set", "fill_fraction=0.9"], "fill_fraction"),
    ("set-max-time", SWEEP + ["--store", "{tmp}/s", "--set", "max_time=-5"], "max_time"),
    (
        "set-max-time-tiny",
        SWEEP + ["--store", "{tmp}/s", "--set", "max_time=1e-300"],
        "max_time must be > check_every * dt * t0",
    ),
    ("set-settle-dt", SWEEP + ["--store", "{tmp}/s", "--set", "settle_dt=1e-320"], "settle_dt"),
    ("set-unknown", SWEEP + ["--store", "{tmp}/s", "--set", "zeta=1"], "zeta"),
    (
        "sweep-trials-zero",
        ["sweep", "--grid", "g_s=0.03", "--trials", "0", "--store", "{tmp}/s"],
        "--trials",
    ),
    ("sweep-workers-zero", SWEEP + ["--store", "{tmp}/s", "--workers", "0"], "--workers"),
    ("sweep-workers-negative", SWEEP + ["--store", "{tmp}/s", "--workers", "-1"], "--workers"),
    ("sweep-batch-zero", SWEEP + ["--store", "{tmp}/s", "--batch", "0"], "--batch"),
    ("sweep-seed-negative", SWEEP + ["--store", "{tmp}/s", "--seed", "-1"], "--seed"),
    ("sweep-store-missing-folder", SWEEP + ["--store", "{tmp}/no/s.sqlite"], "does not exist"),
    ("sweep-store-folder", SWEEP + ["--store", "{tmp}"], "is a folder"),
    ("sweep-store-text", SWEEP + ["--store", "{txt}"], "not an SQLite database"),
    ("sweep-store-foreign", SWEEP + ["--store", "{sql}"], "not a cohesive-hopper result store"),
    ("sweep-backend", SWEEP + ["--store", "{tmp}/s", "--backend", "magic"], "--backend"),
    ("sweep-preset", SWEEP + ["--store", "{tmp}/s", "--preset", "nope"], "preset"),
    ("sweep-no-store", ["sweep", "--grid", "g_s=0.03", "--trials", "1"], "--store"),
    ("sweep-no-grid", ["sweep", "--trials", "1", "--store", "{tmp}/s"], "--grid"),
    ("sweep-scheduler-empty", SWEEP + ["--store", "{tmp}/s", "--scheduler", " "], "scheduler"),
    # export
    ("export-missing-store", ["export", "{tmp}/none.sqlite", "{tmp}/o.csv"], "does not exist"),
    ("export-onto-itself", ["export", "{store}", "{store}"], "refusing to overwrite"),
    ("export-onto-a-store", ["export", "{store}", "{sql}"], "refusing to overwrite"),
    ("export-text-store", ["export", "{txt}", "{tmp}/o.csv"], "not an SQLite database"),
    ("export-foreign-store", ["export", "{sql}", "{tmp}/o.csv"], "not a cohesive-hopper"),
    ("export-damaged", ["export", "{damaged}", "{tmp}/o.csv"], "store '{damaged}' is damaged"),
    ("export-store-folder", ["export", "{tmp}", "{tmp}/o.csv"], "is a folder"),
    ("export-csv-folder", ["export", "{store}", "{tmp}"], "is a folder"),
    ("export-csv-missing-folder", ["export", "{store}", "{tmp}/no/o.csv"], "does not exist"),
    ("export-no-args", ["export"], "store"),
    # reproduce
    ("repro-target", ["reproduce", "fig9"], "fig9"),
    ("repro-out-file", REPRO + ["--out", "{txt}"], "--out"),
    ("repro-out-missing-parent", REPRO + ["--out", "{tmp}/a/b"], "--out"),
    ("repro-trials-zero", REPRO + ["--trials", "0"], "--trials"),
    ("repro-workers-zero", REPRO + ["--workers", "0"], "--workers"),
    ("repro-workers-negative", REPRO + ["--workers", "-2"], "--workers"),
    ("repro-batch-zero", REPRO + ["--batch", "0"], "--batch"),
    ("repro-seed-negative", REPRO + ["--seed", "-1"], "--seed"),
    ("repro-set-unknown", REPRO + ["--set", "bogus=1"], "bogus"),
    ("repro-set-height", REPRO + ["--set", "height=1", "--out", "{tmp}/r"], "height"),
    ("repro-set-no-equals", REPRO + ["--set", "dt"], "--set"),
    ("repro-set-dt", REPRO + ["--set", "numerics.dt=-1"], "dt"),
    ("repro-set-max-time", REPRO + ["--set", "max_time=1e-300", "--out", "{tmp}/r"], "max_time"),
    ("repro-preset", REPRO + ["--preset", "nope"], "preset"),
    ("repro-backend", REPRO + ["--backend", "magic"], "--backend"),
    ("repro-out-store-text", REPRO + ["--out", "{txtdir}"], "not an SQLite database"),
    ("pcn-sizes-one", PCN + ["--sizes", "95"], "sizes"),
    ("pcn-sizes-text", PCN + ["--sizes", "95,many"], "--sizes"),
    ("pcn-sizes-zero", PCN + ["--sizes", "0,95"], "sizes"),
    ("pcn-sizes-huge", PCN + ["--sizes", "95,1000000"], "sizes"),
    ("pcn-sizes-on-fig2", REPRO + ["--sizes", "95,190"], "--sizes"),
    ("pcn-sigmoid-trials-zero", PCN + ["--sigmoid-trials", "0"], "--sigmoid-trials"),
    ("pcn-sigmoid-trials-on-fig2", REPRO + ["--sigmoid-trials", "4"], "--sigmoid-trials"),
    ("pcn-set-n", PCN + ["--set", "n=50"], "n"),
    ("pcn-set-g", PCN + ["--set", "g_s=0.02"], "g_s"),
    ("pcn-out-file", PCN + ["--out", "{txt}"], "--out"),
    # calibrate: its executor options are checked before any work, named as typed
    ("calibrate-workers-zero", CAL + ["--workers", "0"], "--workers"),
    ("calibrate-batch-zero", CAL + ["--batch", "0"], "--batch"),
    ("calibrate-seed-negative", CAL + ["--seed", "-1"], "--seed"),
    ("calibrate-scheduler-empty", CAL + ["--scheduler", " "], "scheduler"),
    ("calibrate-a-text", CAL + ["--a", "x"], "--a"),
    ("calibrate-out-missing-parent", ["calibrate", "--quick", "--out", "{tmp}/a/b"], "out"),
    # play (argument parsing only: no window opens)
    ("play-size", ["play", "--size", "10"], "--size"),
    ("play-until", ["play", "--until", "never"], "--until"),
    ("play-backend", ["play", "--backend", "magic"], "--backend"),
    ("play-tilt-text", ["play", "--tilt", "steep"], "--tilt"),
]


@pytest.fixture
def places(tmp_path):
    txt = tmp_path / "notes.txt"
    txt.write_text("not a store\n")
    sql = tmp_path / "foreign.sqlite"
    c = sqlite3.connect(sql)
    c.execute("CREATE TABLE stuff (a INTEGER)")
    c.commit()
    c.close()
    store = tmp_path / "store.sqlite"
    ResultStore(store).close()
    damaged = tmp_path / "damaged.sqlite"
    ResultStore(damaged).close()
    raw = bytearray(damaged.read_bytes())
    raw[4096 : 4096 + 100] = bytes(100)  # the header of its second page
    damaged.write_bytes(bytes(raw))
    txtdir = tmp_path / "textdir"
    txtdir.mkdir()
    (txtdir / "results.sqlite").write_text("a text file where the store would be\n")
    return {"tmp": str(tmp_path), "txt": str(txt), "sql": str(sql), "store": str(store),
            "txtdir": str(txtdir), "damaged": str(damaged)}  # fmt: skip


@pytest.mark.parametrize("argv, name", _table(CLI_CASES))
def test_cli_bad_input_is_one_line_and_status_2(argv, name, places, capsys):
    argv = [a.format(**places) for a in argv]
    name = name.format(**places)
    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error:" in lines[0] and name in lines[0], lines[0]
    assert "Traceback" not in err
    assert "trial clogged" not in out  # refused before any trial ran


def test_debug_shows_the_traceback():
    with pytest.raises(ValueError, match="w_over_d"):
        main(["--debug", "trial", "--w-over-d", "0.5"])
    with pytest.raises(ValueError, match="w_over_d"):
        main(["trial", "--w-over-d", "0.5", "--debug"])


def test_instability_at_the_cli_is_one_line(capsys):
    # dt = 40 t0 is far beyond the stability limit: found within the first steps
    argv = ["trial", "--n", "6", "--dt", "40", "--solver", "jacobi", "--trials", "1", "--g", "0.04"]
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "numerical instability" in lines[0] and "dt" in lines[0]


def test_a_failed_sweep_task_at_the_cli_is_one_line(tmp_path, capsys):
    # the point steps far beyond the stability limit: its task raises in the worker
    argv = _grid("numerics.dt=40") + ["--set", "max_time=2000", "--set", "g_s=0.04"]
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "1 of 1 tasks failed" in lines[0], lines
    assert "NumericalInstabilityError" in lines[0] and "dt" in lines[0]


# -- the Python API ----------------------------------------------------------------------------
P = presets.paper(n=8)


def _upd(**kw):
    return lambda: P.updated(kw)


class _NoWork(Executor):
    def submit(self, fn, /, *args, **kwargs):  # pragma: no cover - must not run
        raise AssertionError("work submitted for bad input")


_SCRATCH = object()  # the default store of a sweep case: a file in the test's scratch folder


def _sweep(**kw):
    args = {"base": P, "grid": {"g_s": [0.03]}, "trials": 1, "store": _SCRATCH}
    args.update(kw)

    def run(tmp):
        store = tmp / "s.sqlite" if args["store"] is _SCRATCH else args["store"]
        return run_sweep(executor=_NoWork(), progress=False, **{**args, "store": store})

    return run


V, T = ValueError, TypeError


API_CASES = [
    # Params fields: range (ValueError) and type (TypeError)
    ("radius-zero", _upd(radius=0.0), V, "radius"),
    ("radius-tiny", _upd(radius=1e-8), V, "radius"),
    ("radius-text", _upd(radius="1"), T, "radius"),
    ("poly-negative", _upd(polydispersity=-0.1), V, "polydispersity"),
    ("poly-large", _upd(polydispersity=0.5), V, "polydispersity"),
    ("n-bool", _upd(n=True), T, "n must"),
    ("n-float", _upd(n=8.0), T, "n must"),
    ("n-str", _upd(n="8"), T, "n must"),
    ("f0-zero", _upd(f0=0.0), V, "f0"),
    ("f0-none", _upd(f0=None), T, "f0"),
    ("b-negative", _upd(b=-1.0), V, "b must"),
    ("c-zero", _upd(c=0.0), V, "c must"),
    ("phi_c-str", _upd(phi_c="1e-4"), T, "phi_c"),
    ("phi_c-complex", _upd(phi_c=1e-4 + 0j), T, "phi_c"),
    ("phi_c-list", _upd(phi_c=[1e-4]), T, "phi_c"),
    ("a-zero", _upd(a=0.0), V, "a must"),
    ("kT-negative", _upd(kT=-0.1), V, "kT"),
    ("wall_law", _upd(wall_law="soft"), V, "wall_law"),
    ("wall_law-int", _upd(wall_law=1), V, "wall_law"),
    ("contact_law", _upd(contact_law="soft"), V, "contact_law must be one of durian, hertz"),
    ("contact_law-int", _upd(contact_law=0), V, "contact_law"),
    ("wall_attraction-maybe", _upd(wall_attraction="maybe"), T, "wall_attraction"),
    ("wall_attraction-no", _upd(wall_attraction="no"), T, "wall_attraction"),
    ("wall_attraction-int", _upd(wall_attraction=0), T, "wall_attraction"),
    ("wall_clamp", _upd(wall_clamp=0.0), V, "wall_clamp"),
    ("visc_range", _upd(visc_range=0.5), V, "visc_range"),
    ("w_over_d-bool", _upd(w_over_d=True), T, "w_over_d"),
    ("w_over_d-big-int", _upd(w_over_d=10**400), V, "w_over_d"),
    ("wall_angle", _upd(wall_angle_deg=90.0), V, "wall_angle_deg"),
    ("height-low", _upd(height=1.0), V, "height"),
    ("height-str", _upd(height="tall"), T, "height"),
    ("channel", _upd(channel_length=1.0), V, "channel_length"),
    ("g_s-above-gmax", _upd(g_s=0.05), V, "g_s"),
    ("g_max-zero", _upd(g_max=0.0), V, "g_max"),
    ("settle_speed", _upd(settle_speed=0.0), V, "settle_speed"),
    ("clog_speed", _upd(clog_speed=2.0), V, "clog_speed"),
    ("max_time", _upd(max_time=0.0), V, "max_time"),
    ("max_time-tiny", _upd(max_time=1e-300), V, "max_time must be > check_every * dt * t0"),
    ("max_time-first-check", _upd(max_time=0.4), V, "max_time must be >"),
    ("max_time-settle-dt", lambda: presets.fast(max_time=10.0), V, "check_every * settle_dt"),
    ("check_every-float", _upd(check_every=10.0), T, "check_every"),
    ("check_every-zero", _upd(check_every=0), V, "check_every"),
    ("fill_fraction", _upd(fill_fraction=0.0), V, "fill_fraction"),
    ("integrator", _upd(integrator="verlet"), V, "integrator"),
    ("dt-bool", _upd(dt=True), T, "dt"),
    ("dt-denormal", _upd(dt=1e-320), V, "dt"),
    ("solver-none", _upd(solver=None), V, "solver"),
    ("sweeps-float", _upd(sweeps=3.0), T, "sweeps"),
    ("cg_tol", _upd(cg_tol=0.5), V, "cg_tol"),
    ("rtol", _upd(rtol=0.0), V, "rtol"),
    ("skin", _upd(skin=-1.0), V, "skin"),
    ("settle_dt-str", _upd(settle_dt="1"), T, "settle_dt"),
    ("unknown-name", _upd(zeta=1), V, "zeta"),
    ("unknown-dotted", _upd(**{"hopper.zeta": 1}), V, "hopper.zeta"),
    ("section-type", lambda: Params(droplets="many"), T, "droplets"),
    ("from_dict-section", lambda: Params.from_dict({"drops": {}}), V, "drops"),
    ("from_dict-field", lambda: Params.from_dict({"droplets": {"m": 1}}), V, "m"),
    ("Droplets-direct", lambda: Droplets(n=-1), V, "n must"),
    ("Interactions-direct", lambda: Interactions(phi_c=math.inf), V, "phi_c"),
    ("Hopper-direct", lambda: Hopper(w_over_d=math.nan), V, "w_over_d"),
    ("Gravity-direct", lambda: Gravity(g_s=-1.0), V, "g_s"),
    ("Protocol-direct", lambda: Protocol(max_time=math.inf), V, "max_time"),
    ("Numerics-direct", lambda: Numerics(dt=np.float32("nan")), V, "dt"),
    ("from_tilt-zero", lambda: Gravity.from_tilt(0.0), V, "tilt_deg"),
    ("from_tilt-str", lambda: Gravity.from_tilt("30"), T, "tilt_deg"),
    ("preset", lambda: presets.get("nope"), V, "preset"),
    ("run_trials-batch", lambda: run_trials(P, [1], batch_size=0), V, "batch_size"),
    (
        "run_trials-params-dict",
        lambda: run_trials(P.to_dict(), [1]),
        T,
        "params must be a cohesive_hopper.Params",
    ),
    ("store-path-none", lambda: ResultStore(None), T, "path must be a path (str or os.PathLike)"),
    ("store-path-number", lambda: ResultStore(3, readonly=True), T, "path must be a path"),
    ("store-readonly-text", lambda: ResultStore("s.sqlite", readonly="yes"), T, "readonly"),
    ("sweep_seed-trial", lambda: sweep_seed(0, "0" * 32, -1), V, "trial"),
    ("sweep_seed-float", lambda: sweep_seed(0, "0" * 32, 1.5), T, "trial"),
]
SWEEP_CASES = [
    ("sweep-trials-zero", _sweep(trials=0), V, "trials"),
    ("sweep-trials-float", _sweep(trials=2.0), T, "trials"),
    ("sweep-batch-zero", _sweep(batch_size=0), V, "batch_size"),
    ("sweep-seed-negative", _sweep(root_seed=-1), V, "root_seed"),
    ("sweep-seed-float", _sweep(root_seed=1.5), T, "root_seed"),
    ("sweep-seed-2^63", _sweep(root_seed=2**63), V, "root_seed"),
    ("sweep-workers-zero", _sweep(max_workers=0), V, "max_workers"),
    ("sweep-workers-negative", _sweep(max_workers=-1), V, "max_workers"),
    ("sweep-grid-empty", _sweep(grid={}), V, "grid"),
    ("sweep-grid-unknown", _sweep(grid={"zeta": [1]}), V, "zeta"),
    ("sweep-grid-value", _sweep(grid={"g_s": ["x"]}), V, "g_s"),
    ("sweep-grid-no-list", _sweep(grid={"g_s": 0.03}), V, "g_s"),
    ("sweep-backend", _sweep(backend="magic"), V, "backend"),
    ("sweep-mix-flag", _sweep(allow_version_mix="yes"), T, "allow_version_mix"),
    ("sweep-lease", _sweep(lease=0.0), V, "lease"),
    ("sweep-store-none", _sweep(store=None), T, "store must be a path (str or os.PathLike)"),
    ("sweep-store-number", _sweep(store=3), T, "store must be a path"),
    ("sweep-base-dict", _sweep(base=P.to_dict()), T, "base must be a cohesive_hopper.Params"),
    ("sweep-base-none", _sweep(base=None), T, "base must be a cohesive_hopper.Params"),
    ("sweep-run-dict", _sweep(run={"backend": "numpy"}), T, "run must be a"),
]


@pytest.mark.parametrize("make, exc, name", _table(API_CASES))
def test_api_bad_input_names_the_parameter(make, exc, name):
    with pytest.raises(exc) as e:
        make()
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


@pytest.mark.parametrize("make, exc, name", _table(SWEEP_CASES))
def test_sweep_bad_input_names_the_parameter_before_work(make, exc, name, tmp_path):
    with pytest.raises(exc) as e:
        make(tmp_path)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


# -- the Gymnasium environment -----------------------------------------------------------------
gym = pytest.importorskip("gymnasium")
envs = pytest.importorskip("cohesive_hopper_envs")
ENV_P = envs.default_params(n=10)
ENV_KW = {"params": ENV_P, "backend": "numpy", "settle_max_time": 60.0, "step_time": 5.0}
ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"

ENV_CTOR_CASES = [
    ("task", {"task": "juggle"}, V, "task"),
    ("params", {"params": "scene"}, (V, T), "params"),
    ("backend", {"backend": "magic"}, V, "backend"),
    ("render_mode", {"render_mode": "ascii"}, V, "render_mode"),
    ("render_size", {"render_size": (0, 10)}, V, "render_size"),
    ("obs_type", {"obs_type": "voxels"}, V, "obs_type"),
    ("color_by", {"color_by": "mood"}, V, "color_by"),
    ("step_time-negative", {"step_time": -1.0}, V, "step_time"),
    ("step_time-str", {"step_time": "5"}, (V, T), "step_time"),
    ("theta_min", {"theta_min_deg": 0.0}, V, "theta_min_deg"),
    ("theta_max", {"theta_max_deg": 100.0}, V, "theta_max_deg"),
    ("theta-order", {"theta_min_deg": 50.0, "theta_max_deg": 40.0}, V, "theta_max_deg"),
    ("max_tilt_rate", {"max_tilt_rate": -1.0}, V, "max_tilt_rate"),
    ("initial_tilt", {"initial_tilt": 2.0}, V, "initial_tilt"),
    ("dose_target", {"task": "dose", "dose_target": 0}, V, "dose_target"),
    ("dose_target-float", {"task": "dose", "dose_target": 2.5}, (V, T), "dose_target"),
    ("time_cost-nan", {"time_cost": math.nan}, V, "time_cost"),
    ("n_bands", {"n_bands": 0}, V, "n_bands"),
    ("image_size", {"image_size": (0, 0), "obs_type": "rgb"}, V, "image_size"),
    ("unknown-kwarg", {"wobble": 1}, T, "wobble"),
    ("unknown-kwarg-lists-valid", {"wobble": 1}, T, "valid arguments: backend, band_height"),
    # scene parameters belong in params=: named, with the call that does it
    (
        "scene-n",
        {"n": 16},
        T,
        "n is a scene parameter: pass params=cohesive_hopper_envs.default_params(n=16)",
    ),
    ("scene-phi_c", {"phi_c": -1}, T, "phi_c is a scene parameter: pass params="),
    ("scene-g_s", {"g_s": 0.02}, T, "g_s is a scene parameter: pass params="),
    ("scene-dt", {"dt": 1.0}, T, "dt is a scene parameter"),
    ("scene-wall_angle", {"wall_angle_deg": 30.0}, T, "wall_angle_deg is a scene parameter"),
    ("scene-dotted", {"hopper.w_over_d": 4.0}, T, "hopper.w_over_d is a scene parameter"),
    # held-out starts and stochasticity
    ("start_split", {"start_split": "holdout"}, V, "start_split"),
    ("start_split-none", {"start_split": None}, V, "start_split"),
    ("test_pool-zero", {"start_split": "test", "test_pool": 0}, V, "test_pool"),
    ("test_pool-float", {"test_pool": 4.0}, T, "test_pool"),
    ("test_pool-no-pool", {"start_split": "test", "packing_pool": None}, V, "test_pool"),
    ("sticky_actions-one", {"sticky_actions": 1.0}, V, "sticky_actions"),
    ("sticky_actions-negative", {"sticky_actions": -0.1}, V, "sticky_actions"),
    ("sticky_actions-str", {"sticky_actions": "0.25"}, T, "sticky_actions"),
    ("tilt_noise-negative", {"tilt_noise": -1.0}, V, "tilt_noise"),
    ("tilt_noise-nan", {"tilt_noise": math.nan}, V, "tilt_noise"),
    ("packing_cache-int", {"packing_cache": 5}, T, "packing_cache"),
]


@pytest.mark.parametrize("kw, exc, name", _table(ENV_CTOR_CASES))
@pytest.mark.parametrize("how", ["class", "gym.make"])
def test_env_constructor_names_the_parameter(kw, exc, name, how):
    args = {**ENV_KW, **kw}
    with pytest.raises(exc) as e:
        if how == "class":
            envs.CohesiveHopperEnv(**args)
        else:
            gym.make(ENV_ID, **args)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


@pytest.fixture(scope="module")
def env():
    e = envs.CohesiveHopperEnv(**ENV_KW)
    e.reset(seed=0)
    return e


ENV_STEP_CASES = [
    ("action-too-big", np.array([2.0], np.float32), "action"),
    ("action-nan", np.array([np.nan], np.float32), "action"),
    ("action-shape", np.zeros((2, 2), np.float32), "action"),
    ("action-text", "tilt", "action"),
    ("action-none", None, "action"),
    # real numbers only: nothing converted silently (or with a ComplexWarning)
    ("action-str-number", "0.5", "action must be real numbers"),
    ("action-str-array", np.array(["0.5"]), "action must be real numbers"),
    ("action-bytes", b"0.5", "action must be real numbers"),
    ("action-bool-array", np.array([True]), "action must be real numbers"),
    ("action-bool", True, "action must be real numbers"),
    ("action-numpy-bool", np.bool_(False), "action must be real numbers"),
    ("action-complex", [0.5 + 1j], "action must be real numbers"),
    ("action-complex-array", np.array([0.5 + 0j]), "action must be real numbers"),
    ("action-object", np.array([object()]), "action must be real numbers"),
    ("action-ragged", [[0.5], 0.1], "action"),
]


@pytest.mark.parametrize("action, name", _table(ENV_STEP_CASES))
def test_env_bad_action_names_it(env, action, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused, not converted with a warning
        with pytest.raises((ValueError, TypeError)) as e:
            env.step(action)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


@pytest.fixture(scope="module")
def venv():
    e = envs.CohesiveHopperVectorEnv(num_envs=2, **ENV_KW)
    e.reset(seed=0)
    return e


VEC_STEP_CASES = [
    ("vec-action-str", "0.5", "action must be real numbers"),
    ("vec-action-str-array", np.array([["0.5"], ["0.5"]]), "action must be real numbers"),
    ("vec-action-bool-array", np.array([[True], [False]]), "action must be real numbers"),
    ("vec-action-bool", True, "action must be real numbers"),
    ("vec-action-complex", [[0.5 + 1j], [0.1]], "action must be real numbers"),
    ("vec-action-mixed-objects", [[0.5], ["0.1"]], "action must be real numbers"),
    ("vec-action-shape", np.zeros((3, 1)), "action must have shape (2, 1)"),
    ("vec-action-nan", np.array([[0.0], [np.nan]]), "action"),
]


@pytest.mark.parametrize("action, name", _table(VEC_STEP_CASES))
def test_vector_env_bad_action_names_it(venv, action, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises((ValueError, TypeError)) as e:
            venv.step(action)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


@pytest.fixture(scope="module")
def fresh_env():
    e = envs.CohesiveHopperEnv(start_split="fresh", **ENV_KW)
    e.reset(seed=0)
    return e


# (id, options, which env, substring); the default pool has 512 packings: starts 0 .. 1023
ENV_RESET_CASES = [
    ("options-str", "x", "env", "options must be a dict or None, got 'x' (str)"),
    ("options-list", [("start", 0)], "env", "options must be a dict"),
    ("options-unknown-key", {"bogus": 1}, "env", "unknown reset option 'bogus'"),
    ("options-unknown-key-lists", {"bogus": 1}, "env", "valid keys: start"),
    ("options-seed-key", {"seed": 1}, "env", "unknown reset option 'seed'"),
    ("start-negative", {"start": -1}, "env", "options['start'] must be an integer in [0, 1023]"),
    ("start-too-big", {"start": 1024}, "env", "options['start'] must be an integer in [0, 1023]"),
    ("start-float", {"start": 1.0}, "env", "options['start']"),
    ("start-str", {"start": "3"}, "env", "options['start']"),
    ("start-bool", {"start": True}, "env", "options['start']"),
    ("start-list-length", {"start": [0, 1]}, "env", "options['start'] must be one int, got 2"),
    ("start-fresh", {"start": 0}, "fresh_env", "options['start'] picks a start of a packing pool"),
    ("vec-options-str", "x", "venv", "options must be a dict"),
    ("vec-options-unknown-key", {"bogus": 1}, "venv", "unknown reset option 'bogus'"),
    ("vec-start-length", {"start": [0, 1, 2]}, "venv", "one int or 2 ints"),
    ("vec-start-range", {"start": [0, 5000]}, "venv", "options['start'] must be an integer"),
]


@pytest.mark.parametrize("options, which, name", _table(ENV_RESET_CASES))
def test_env_bad_reset_options_name_them(request, options, which, name):
    target = request.getfixturevalue(which)
    with pytest.raises((ValueError, TypeError)) as e:
        target.reset(seed=1, options=options)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


def test_env_reset_options_none_and_empty_are_fine(env, venv):
    for options in (None, {}, {"start": None}):
        env.reset(seed=1, options=options)
        venv.reset(seed=1, options=options)
    _, info = env.reset(seed=1, options={"start": 1023})
    assert info["start"] == 1023


def _unwritable(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return str(d)


# (id, packing_cache from the scratch folder, substring of the message)
CACHE_CASES = [
    ("is-a-file", lambda t: str(t / "notes.txt"), "packing_cache must be a folder, but"),
    ("under-a-file", lambda t: str(t / "notes.txt" / "cache"), "packing_cache: cannot create"),
    ("unwritable", _unwritable, "packing_cache: cannot write"),
    ("proc", lambda t: "/proc/cohesive-hopper-cache", "packing_cache: cannot create"),
]


@pytest.mark.parametrize("path, name", _table(CACHE_CASES))
@pytest.mark.parametrize("how", ["class", "gym.make", "vector"])
def test_env_packing_cache_is_checked_when_made(path, name, how, tmp_path):
    (tmp_path / "notes.txt").write_text("a file, not a folder\n")
    if path(tmp_path).startswith("/proc/") and not os.path.isdir("/proc/self"):
        pytest.skip("no /proc")
    args = {**ENV_KW, "packing_cache": path(tmp_path)}
    with pytest.raises(ValueError) as e:
        if how == "class":
            envs.CohesiveHopperEnv(**args)
        elif how == "gym.make":
            gym.make(ENV_ID, **args)
        else:
            envs.CohesiveHopperVectorEnv(num_envs=2, **args)
    msg = str(e.value)
    assert name in msg and "\n" not in msg, msg


def test_env_packing_cache_is_created_and_unused_without_a_pool(tmp_path):
    target = tmp_path / "a" / "b"
    envs.CohesiveHopperEnv(**{**ENV_KW, "packing_cache": str(target)})
    assert target.is_dir()  # created at construction
    # the fresh split uses no pool, so its cache folder is neither needed nor checked
    envs.CohesiveHopperEnv(**{**ENV_KW, "start_split": "fresh", "packing_cache": "/proc/x/y"})


SEED_ERRORS = (ValueError, TypeError, gym.error.Error)


ENV_SEED_CASES = [
    ("negative", -1),
    ("float", 1.5),
    ("str", "7"),
    ("list", [1]),
    ("bool", True),
    ("2^63", 2**63),
]


@pytest.mark.parametrize("seed", _table(ENV_SEED_CASES))
def test_env_bad_seed_names_it(env, seed):
    with pytest.raises(SEED_ERRORS) as e:
        env.reset(seed=seed)
    assert "seed" in str(e.value).lower() and "\n" not in str(e.value)


def test_the_table_is_large():
    n = (
        len(CLI_CASES)
        + len(API_CASES)
        + len(SWEEP_CASES)
        + 2 * len(ENV_CTOR_CASES)
        + len(ENV_STEP_CASES)
        + len(VEC_STEP_CASES)
        + len(ENV_RESET_CASES)
        + 3 * len(CACHE_CASES)
        + len(ENV_SEED_CASES)
    )
    assert n >= 150, n


def test_env_packing_cache_that_cannot_be_written_fails_when_made(tmp_path, monkeypatch):
    # as root every folder is writable, so the refusal of the file system is simulated
    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("cohesive_hopper_envs.core.tempfile.TemporaryFile", refuse)
    with pytest.raises(ValueError) as e:
        envs.CohesiveHopperEnv(**{**ENV_KW, "packing_cache": str(tmp_path)})
    msg = str(e.value)
    assert "packing_cache: cannot write in the folder" in msg and "Permission denied" in msg
    assert "\n" not in msg
