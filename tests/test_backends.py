"""Every backend name through the front doors: the registry, run_trials and the command line."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from cohesive_hopper import (
    BACKEND_NAMES,
    Backend,
    make_simulator,
    presets,
    resolve_backend,
    run_trials,
    trial_seed,
)
from cohesive_hopper.cli import main

HAVE = {"numba": "numba", "pymunk": "pymunk", "pymunk-batched": "pymunk"}


def _scene():
    # a small, strongly driven cohesionless scene: every trial empties within ~1000 steps
    return presets.paper(
        n=6, w_over_d=3.0, phi_c=0.0, g_s=0.3, g_max=1.0, fill_fraction=0.5, channel_length=2.0
    ).updated({"numerics.dt": 1.0, "integrator": "euler", "solver": "jacobi", "settle_speed": 0.2})


def _needs(name):
    dep = HAVE.get(resolve_backend(name))
    if dep and importlib.util.find_spec(dep) is None:
        pytest.skip(f"{dep} not installed")


@pytest.mark.parametrize("name", BACKEND_NAMES)
def test_every_backend_runs_whole_trials(name):
    _needs(name)
    sim = make_simulator(_scene(), name)
    assert isinstance(sim, Backend)
    assert sim.backend == resolve_backend(name)
    res = run_trials(_scene(), [trial_seed(1, i) for i in range(2)], batch_size=2, backend=name)
    assert [r.status for r in res] == ["empty", "empty"]
    for r in res:
        assert r.avalanche == 6 and r.left == 0 and len(r.exit_times) == 6
        assert np.all(np.diff(r.exit_times) >= 0)


@pytest.mark.parametrize("name", BACKEND_NAMES)
def test_every_backend_through_the_command_line(name, capsys):
    _needs(name)
    rc = main(
        ["trial", "--backend", name, "--n", "4", "--phi-c", "0", "--g", "0.04", "--trials", "1",
         "--dt", "2.0", "--integrator", "euler", "--solver", "jacobi", "--w-over-d", "4"]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert rc in (0, None)
    rows = [line for line in out.splitlines() if line and not line.startswith(("#", "trial"))]
    assert len(rows) == 1, out


def test_unknown_backend_is_refused_with_the_names():
    with pytest.raises(ValueError, match="numpy, numba"):
        make_simulator(_scene(), "cuda")
    with pytest.raises(ValueError, match="auto"):
        resolve_backend("Numba")


def test_auto_is_numba_exactly_when_numba_imports():
    expect = "numba" if importlib.util.find_spec("numba") else "numpy"
    assert resolve_backend("auto") == expect


def test_pymunk_without_attraction_runs():
    pytest.importorskip("pymunk")
    from cohesive_hopper.engine.backends.pymunk import run_trials_pymunk

    (r,) = run_trials_pymunk(_scene(), [trial_seed(2, 0)], attraction="off")
    assert r.status == "empty" and r.avalanche == 6


def test_the_cli_refuses_bs32_trials_before_printing_anything(capsys):
    rc = main(["trial", "--integrator", "bs32", "--n", "4", "--trials", "1"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "to run trials with the integrator 'bs32'" in err


def _members(proto) -> set[str]:
    """The names a Protocol class declares (methods and annotated attributes, own and base)."""
    out: set[str] = set()
    for cls in proto.__mro__:
        if cls.__module__ != proto.__module__:
            continue
        out |= set(getattr(cls, "__annotations__", {}))
        out |= {k for k, v in vars(cls).items() if callable(v) and not k.startswith("_")}
    return out


def test_the_contract_declares_every_member_its_callers_use():
    """Every ``sim.<name>`` read outside the backends (the runner and protocol, the packings,
    campaigns, the renderer, the interactive session, the env layer) is declared by
    :class:`Backend`; the numerical-health checks and the linear stability analysis read only
    what :class:`~cohesive_hopper.engine.contract.Engine` adds."""
    import re
    from pathlib import Path

    from cohesive_hopper.engine.contract import Engine

    root = Path(__file__).resolve().parents[1]
    engine_only = {"diagnostics.py", "linear_stability.py"}
    pattern = re.compile(r"\b(?:self\.)?_?sim\.([A-Za-z_]\w*)")
    used: dict[str, set[str]] = {}
    for path in [*(root / "cohesive_hopper").rglob("*.py"), *(root / "envs").rglob("*.py")]:
        if "backends" in path.parts:
            continue
        for name in pattern.findall(path.read_text()):
            used.setdefault(name, set()).add(path.name)
    backend, engine = _members(Backend), _members(Engine)
    assert {"advance", "init", "open_exit", "max_speed_in_hopper", "band_profile"} <= backend
    assert {"params", "backend", "dt", "drops_removed", "placement_fit", "walls"} <= backend
    missing = {
        name: sorted(files)
        for name, files in used.items()
        if name not in (engine if files <= engine_only else backend)
    }
    assert not missing, f"read of simulators but not declared by the contract: {missing}"


@pytest.mark.parametrize("name", ["numpy", "numba", "pymunk"])
def test_every_simulator_has_every_member_of_the_contract(name):
    _needs(name)
    sim = make_simulator(_scene(), name)
    for member in sorted(_members(Backend)):
        assert hasattr(sim, member), f"{name} simulator has no {member}"
    if name != "pymunk":
        from cohesive_hopper.engine.contract import Engine

        for member in sorted(_members(Engine)):
            assert hasattr(sim, member), f"{name} simulator has no {member}"
