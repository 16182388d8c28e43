"""The public API: the names of the package root, the env layer's ids, and the command line.

Deep module paths may move between layers; these stay.
"""

from __future__ import annotations

import pytest

import cohesive_hopper
from cohesive_hopper import cli

API = {
    "BACKENDS",
    "BACKEND_NAMES",
    "Backend",
    "Droplets",
    "Gravity",
    "Hopper",
    "Interactions",
    "NumericalInstabilityError",
    "Numerics",
    "NumpySimulator",
    "Params",
    "Protocol",
    "Simulator",
    "State",
    "TrialResult",
    "__version__",
    "make_simulator",
    "presets",
    "resolve_backend",
    "run_batch",
    "run_trials",
    "trial_seed",
}


def test_the_root_exports_the_public_api():
    from cohesive_hopper import (  # noqa: F401
        BACKEND_NAMES,
        BACKENDS,
        Backend,
        Droplets,
        Gravity,
        Hopper,
        Interactions,
        NumericalInstabilityError,
        Numerics,
        NumpySimulator,
        Params,
        Protocol,
        Simulator,
        State,
        TrialResult,
        __version__,
        make_simulator,
        presets,
        resolve_backend,
        run_batch,
        run_trials,
        trial_seed,
    )

    assert set(cohesive_hopper.__all__) == API
    assert Simulator is NumpySimulator
    assert isinstance(presets.paper(), Params)
    assert __version__ == "0.1.0"
    assert "numpy" in BACKEND_NAMES and resolve_backend("numpy") == "numpy"


def test_the_env_layer_registers_its_ids():
    gym = pytest.importorskip("gymnasium")
    import cohesive_hopper_envs

    assert set(cohesive_hopper_envs.ENV_IDS) == {
        "CohesiveHopper-v1",
        "CohesiveHopperDose-v1",
        "CohesiveHopperFeed-v1",
        "CohesiveHopperFeedSticky-v1",
        "CohesiveHopperFeedHard-v1",
    }
    for env_id in cohesive_hopper_envs.ENV_IDS:
        assert env_id in gym.registry
    # the v0 ids are gone, and asking for one names its successor
    with pytest.raises(gym.error.DeprecatedEnv, match="CohesiveHopper-v1"):
        gym.make("cohesive_hopper_envs:CohesiveHopper-v0")


def _subcommands() -> list[str]:
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    return sorted(sub.choices)


def test_the_command_line_has_its_subcommands():
    assert _subcommands() == ["calibrate", "export", "play", "reproduce", "sweep", "trial"]


@pytest.mark.parametrize("argv", [[], *[[c] for c in _subcommands()]], ids=lambda a: " ".join(a))
def test_every_help_of_the_command_line(argv, capsys):
    assert cli.main([*argv, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: cohesive-hopper") and (not argv or argv[0] in out.split("\n")[0])
