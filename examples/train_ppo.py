"""Train stable-baselines3 PPO on a task, evaluating it on held-out episodes; one JSON per seed.

Optional extra: stable-baselines3 needs PyTorch. For a CPU-only install, first

    pip install torch --index-url https://download.pytorch.org/whl/cpu
    pip install "stable-baselines3>=2.3"       # or: pip install cohesive-hopper[rl]

Usage::

    python examples/train_ppo.py --task discharge --seeds 0 1 2 --total-steps 500000 \\
        --eval-every 25000 --out runs/ppo
    python examples/plot_learning.py runs/ppo/discharge_seed*.json --out learning.png

Training seed s runs ``--n-envs`` environments in an SB3 vector env (``DummyVecEnv``, or
``SubprocVecEnv`` with ``--subproc``) whose first episodes are reset with seeds
``s * 10_000 + i``. Every ``--eval-every`` steps (and at 0) SB3's ``evaluate_policy`` runs the
deterministic policy on the held-out set: ``--eval-episodes`` environments reset with seeds
``EVAL_SEED0 + j`` (j = 0 .. E - 1), one episode each, the same set for every evaluation, every
training seed and the scripted baselines (:func:`evaluate_controller`); it is disjoint from the
training seeds (the script checks). Each point of the curve keeps every episode's return and
length; the JSON also records the settings and versions.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from typing import Any

import numpy as np

# the module prefix makes gym.make import (register) the envs, also in SubprocVecEnv workers
ENV_IDS = {
    "discharge": "cohesive_hopper_envs:CohesiveHopper-v0",
    "dose": "cohesive_hopper_envs:CohesiveHopperDose-v0",
}
EVAL_SEED0 = 1_000_000  # held-out episodes: reset seeds EVAL_SEED0 + j
TRAIN_SEED_STRIDE = 10_000  # training seed s resets env i with s * 10_000 + i
INSTALL_HINT = (
    "this example needs stable-baselines3 and PyTorch: pip install torch --index-url "
    "https://download.pytorch.org/whl/cpu && pip install 'stable-baselines3>=2.3'"
)


def _sb3() -> Any:
    try:
        import stable_baselines3
    except ImportError:
        raise SystemExit(INSTALL_HINT) from None
    return stable_baselines3


def train_seeds(seed: int, n_envs: int) -> list[int]:
    """Reset seeds of the first episodes of training seed ``seed``'s environments."""
    return [seed * TRAIN_SEED_STRIDE + i for i in range(n_envs)]


def eval_seeds(n: int) -> list[int]:
    """Reset seeds of the ``n`` held-out evaluation episodes."""
    return [EVAL_SEED0 + j for j in range(n)]


def make_eval_env(task: str, episodes: int, backend: str | None = None) -> Any:
    """An SB3 ``DummyVecEnv`` of ``episodes`` Monitor-wrapped envs, one per held-out episode."""
    _sb3()
    import cohesive_hopper_envs  # noqa: F401  (registers the environments)
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(ENV_IDS[task], n_envs=episodes, env_kwargs={"backend": backend})


def evaluate(model: Any, eval_env: Any) -> dict[str, Any]:
    """SB3's ``evaluate_policy`` on the held-out episodes: one episode per environment.

    Returns:
        ``{"mean", "ci95", "returns", "lengths"}``: mean return, half-width of its 95 % t
        interval over the episodes, and every episode's return and length [steps].
    """
    from stable_baselines3.common.evaluation import evaluate_policy

    n = eval_env.num_envs
    eval_env.seed(EVAL_SEED0)  # env j's next reset uses EVAL_SEED0 + j: the held-out set
    returns, lengths = evaluate_policy(
        model, eval_env, n_eval_episodes=n, deterministic=True, return_episode_rewards=True
    )
    r = np.asarray(returns, float)
    return {
        "mean": float(r.mean()),
        "ci95": ci95(r),
        "returns": [float(x) for x in r],
        "lengths": [int(x) for x in lengths],
    }


def ci95(x: np.ndarray) -> float:
    """Half-width of the 95 % t interval of the mean of ``x``."""
    from scipy import stats

    if len(x) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))


class ControllerPolicy:
    """A scripted controller (``cohesive_hopper_envs.baselines``) in SB3's ``predict`` form, so
    ``evaluate_policy`` runs it on exactly the episodes the agents are evaluated on."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic=True
    ) -> tuple[np.ndarray, None]:
        return np.asarray(self.controller(obs), np.float32), None


def evaluate_controller(controller: Any, eval_env: Any) -> dict[str, Any]:
    """:func:`evaluate` of a scripted controller (observations [k, d] -> actions [k, 1])."""
    return evaluate(ControllerPolicy(controller), eval_env)


def train(a: argparse.Namespace, seed: int) -> dict[str, Any]:
    """One training run of seed ``seed``; returns the record written to JSON."""
    sb3 = _sb3()
    import cohesive_hopper_envs  # noqa: F401
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    tseeds = train_seeds(seed, a.n_envs)
    eseeds = eval_seeds(a.eval_episodes)
    if set(tseeds) & set(eseeds):
        raise SystemExit(f"training seeds of seed {seed} overlap the held-out evaluation seeds")
    torch.set_num_threads(1)  # small MLPs: threads cost more than they save on a shared machine
    train_env = make_vec_env(
        ENV_IDS[a.task],
        n_envs=a.n_envs,
        seed=tseeds[0],
        env_kwargs={"backend": a.backend},
        vec_env_cls=SubprocVecEnv if a.subproc else DummyVecEnv,
    )
    eval_env = make_eval_env(a.task, a.eval_episodes, a.backend)
    model = PPO(
        "MlpPolicy",
        train_env,
        n_steps=a.n_steps,
        batch_size=a.batch_size,
        gamma=a.gamma,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    curve = [{"timesteps": 0, "wall_s": 0.0, **evaluate(model, eval_env)}]
    print(f"seed {seed}: {curve[-1]['timesteps']:>8} steps  return {curve[-1]['mean']:+.3f}")
    done = 0
    while done < a.total_steps:
        chunk = min(a.eval_every, a.total_steps - done)
        model.learn(chunk, reset_num_timesteps=False)
        done = int(model.num_timesteps)
        curve.append(
            {"timesteps": done, "wall_s": time.perf_counter() - t0, **evaluate(model, eval_env)}
        )
        p = curve[-1]
        print(
            f"seed {seed}: {done:>8} steps  return {p['mean']:+.3f} +- {p['ci95']:.3f}  "
            f"({p['wall_s']:.0f} s)",
            flush=True,
        )
    train_env.close()
    eval_env.close()
    return {
        "task": a.task,
        "seed": seed,
        "total_steps": a.total_steps,
        "n_envs": a.n_envs,
        "train_reset_seeds": tseeds,
        "eval_reset_seeds": eseeds,
        "hyperparameters": {"n_steps": a.n_steps, "batch_size": a.batch_size, "gamma": a.gamma},
        "versions": {"stable_baselines3": sb3.__version__, "torch": torch.__version__},
        "wall_s": time.perf_counter() - t0,
        "curve": curve,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="discharge", choices=sorted(ENV_IDS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--total-steps", type=int, default=20_000)
    ap.add_argument("--eval-every", type=int, default=5_000)
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per env")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--gamma", type=float, default=0.995)
    ap.add_argument("--subproc", action="store_true", help="SubprocVecEnv for training")
    ap.add_argument("--backend", default=None)
    ap.add_argument("--out", default="runs/ppo")
    a = ap.parse_args(argv)
    for name, lo in (("total-steps", 1), ("eval-every", 1), ("eval-episodes", 2), ("n-envs", 1)):
        if getattr(a, name.replace("-", "_")) < lo:
            ap.error(f"--{name} must be >= {lo}")
    if any(not 0 <= s < EVAL_SEED0 // TRAIN_SEED_STRIDE for s in a.seeds):
        ap.error(f"--seeds must lie in [0, {EVAL_SEED0 // TRAIN_SEED_STRIDE}) (held-out seeds)")
    os.makedirs(a.out, exist_ok=True)
    for seed in a.seeds:
        rec = train(a, seed)
        path = os.path.join(a.out, f"{a.task}_seed{seed}.json")
        with open(path, "w") as f:
            json.dump(rec, f)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
