"""RunConfig: how a campaign runs, validated once, the same for the command line and Python."""

from __future__ import annotations

import dataclasses
from concurrent.futures import Executor

import pytest

from cohesive_hopper import presets
from cohesive_hopper.campaigns.run_config import CLI_NAMES, FIELDS, RunConfig, as_run_config
from cohesive_hopper.campaigns.sweep import run_sweep
from cohesive_hopper.cli import build_parser
from cohesive_hopper.model.checks import InvalidTypeError


class _NoWork(Executor):
    def submit(self, fn, /, *args, **kwargs):  # pragma: no cover - must not run
        raise AssertionError("work submitted for bad input")


def test_the_defaults_and_the_fields():
    run = RunConfig()
    assert FIELDS == (
        "backend",
        "executor",
        "scheduler",
        "root_seed",
        "batch_size",
        "max_workers",
        "progress",
        "store",
        "allow_version_mix",
    )
    assert (run.backend, run.root_seed, run.batch_size, run.max_workers) == ("auto", 0, 8, None)
    assert run.progress is True and run.store is None and run.allow_version_mix is False
    assert run.resolved_backend in ("numpy", "numba")
    assert RunConfig(backend="numpy").resolved_backend == "numpy"
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.backend = "numpy"  # type: ignore[misc]


@pytest.mark.parametrize(
    "kw, exc, message",
    [
        ({"backend": "magic"}, ValueError, "backend must be one of auto, numpy"),
        ({"root_seed": -1}, ValueError, "root_seed must be an integer in [0, "),
        ({"root_seed": 1.5}, InvalidTypeError, "root_seed must be an integer"),
        ({"batch_size": 0}, ValueError, "batch_size must be an integer in [1, 100000], got 0"),
        ({"max_workers": 0}, ValueError, "max_workers must be an integer in [1, 4096], got 0"),
        ({"max_workers": 2.0}, InvalidTypeError, "max_workers must be an integer"),
        ({"scheduler": " "}, ValueError, "scheduler must be an address like tcp://host:8786"),
        ({"scheduler": "tcp://h:1", "executor": _NoWork()}, ValueError, "not both"),
        ({"executor": "pool"}, InvalidTypeError, "executor must be a concurrent.futures.Executor"),
        ({"progress": "yes"}, InvalidTypeError, "progress must be True, False or a callable"),
        ({"store": 3}, InvalidTypeError, "store must be a path (str or os.PathLike)"),
        ({"allow_version_mix": "yes"}, InvalidTypeError, "allow_version_mix must be True or"),
    ],
)
def test_a_bad_field_is_one_line_naming_it(kw, exc, message):
    with pytest.raises(exc) as e:
        RunConfig(**kw)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_the_command_line_names_its_options():
    for field, value, option in (
        ("max_workers", 0, "--workers"),
        ("batch_size", 0, "--batch"),
        ("root_seed", -1, "--seed"),
    ):
        with pytest.raises(ValueError, match=f"^{option} must be an integer"):
            RunConfig(**{field: value}, names=CLI_NAMES)
    # a replaced config is checked again, with the fields' own names
    with pytest.raises(ValueError, match="^batch_size must"):
        dataclasses.replace(RunConfig(names=CLI_NAMES), batch_size=0)


def test_the_command_line_builds_one_config_from_its_options(tmp_path):
    from cohesive_hopper.cli.commands import _run_config

    argv = ["sweep", "--grid", "g_s=0.01", "--trials", "1", "--store", str(tmp_path / "s")]
    argv += ["--backend", "numpy", "--workers", "3", "--batch", "2", "--seed", "5"]
    argv += ["--no-progress", "--allow-version-mix"]
    args = build_parser().parse_args(argv)
    run = _run_config(args, store=args.store)
    assert run == RunConfig(
        backend="numpy",
        root_seed=5,
        batch_size=2,
        max_workers=3,
        progress=False,
        store=str(tmp_path / "s"),
        allow_version_mix=True,
    )


def test_with_default_store_keeps_a_given_store(tmp_path):
    assert RunConfig().with_default_store(tmp_path / "a").store == tmp_path / "a"
    assert RunConfig(store="b").with_default_store(tmp_path / "a").store == "b"


def test_as_run_config():
    assert as_run_config(None) == RunConfig()
    with pytest.raises(InvalidTypeError, match="run must be a .*RunConfig"):
        as_run_config({"backend": "numpy"})


def test_run_sweep_takes_a_config_or_its_fields_as_keywords(tmp_path):
    base, grid = presets.paper(n=8), {"g_s": [0.03]}
    db = tmp_path / "s.sqlite"
    with pytest.raises(TypeError, match="unexpected keyword argument 'workers'"):
        run_sweep(base, grid, 1, db, workers=2)
    with pytest.raises(ValueError, match="either as run=RunConfig"):
        run_sweep(base, grid, 1, db, RunConfig(), root_seed=3)
    with pytest.raises(ValueError, match="store is given twice"):
        run_sweep(base, grid, 1, db, RunConfig(store=tmp_path / "other.sqlite"))
    with pytest.raises(InvalidTypeError, match="run must be"):
        run_sweep(base, grid, 1, db, 7)  # the old fifth positional argument, root_seed


def test_without_a_config_run_sweep_keeps_its_numpy_default(tmp_path, monkeypatch):
    from cohesive_hopper.campaigns import sweep

    seen = []

    def spy(points, trials, root_seed, backend, batch_size, skip=None):
        seen.append((backend, root_seed, batch_size))
        return []  # nothing to run

    monkeypatch.setattr(sweep, "make_tasks", spy)
    base, grid = presets.paper(n=8), {"g_s": [0.03]}
    a = run_sweep(base, grid, 1, tmp_path / "a.sqlite", progress=False)
    b = run_sweep(base, grid, 1, run=RunConfig(store=tmp_path / "b.sqlite", root_seed=4))
    assert seen == [("numpy", 0, 8), (RunConfig().resolved_backend, 4, 8)]
    assert (a.store, b.store) == (str(tmp_path / "a.sqlite"), str(tmp_path / "b.sqlite"))
