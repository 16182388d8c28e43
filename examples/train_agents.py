"""Train stable-baselines3 agents (PPO, SAC, TD3) on a task's training starts; score the final
policy on the held-out test starts; one stored run per training seed.

Optional extra: stable-baselines3 needs PyTorch. For a CPU-only install, first

    pip install torch==2.13.0        # or the CPU wheel index of pytorch.org
    pip install "stable-baselines3>=2.3"       # or: pip install cohesive-hopper[rl]

Usage::

    python examples/train_agents.py --task feed --algo ppo --seeds 0 1 2 --total-steps 1000000
    python examples/train_agents.py --task feed --algo sac --seeds 0 --total-steps 300000
    python examples/train_agents.py --task feed --algo ppo --obs rgb --seeds 0 --total-steps 500000
    python examples/env_tables.py      # the agents table of docs/environment.md

Training seed s trains on ``--n-envs`` environments of the *train* split (SB3 ``DummyVecEnv``),
whose episodes start from the starts their seeds draw (``s * 10_000 + i`` for the first); every
``--eval-every`` steps the deterministic policy runs on ``--curve-episodes`` starts of the
*fresh* split (newly placed packings, outside both pools) for the learning curve; at the end it is
scored on the ``--episodes`` (200) starts 0 ... E - 1 of the *test* split, the starts every scripted
controller is scored on (``examples/baselines.py``), which no training seed reaches. Options for
what PPO is known to need: ``--normalize`` (SB3 ``VecNormalize`` of observations and rewards;
the final policy sees observations normalised by the frozen training statistics),
``--frame-stack``, ``--gamma``, ``--reward-scale``. The run (``<out>/<task>/<group>_seed<s>.json``,
:class:`cohesive_hopper_envs.evaluation.Run`) records the test returns, the curve, the
hyperparameters, the CPU time, and the provenance of the environment (commit, versions of
gymnasium, numba, SB3 and torch, env id and every argument).
"""

from __future__ import annotations

import argparse
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from cohesive_hopper_envs import evaluation, task_id, tasks

TRAIN_SEED_STRIDE = 10_000
INSTALL_HINT = (
    "this example needs stable-baselines3 and PyTorch: pip install torch==2.13.0 && "
    "pip install 'stable-baselines3>=2.3'"
)


def _sb3() -> Any:
    try:
        import stable_baselines3
    except ImportError:
        raise SystemExit(INSTALL_HINT) from None
    return stable_baselines3


class AgentPolicy:
    """A trained SB3 model as a policy of :func:`cohesive_hopper_envs.evaluation.evaluate`:
    observations [k, d] -> deterministic actions [k, 1], through the frozen observation
    normalisation and the frame stack the model was trained with."""

    def __init__(self, model: Any, normalizer: Any = None, stack: int = 1) -> None:
        self.model, self.normalizer, self.stack = model, normalizer, stack
        self.frames: deque[np.ndarray] = deque(maxlen=stack)

    def reset(self, k: int) -> None:
        self.frames.clear()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        if self.stack > 1:
            if not self.frames:
                self.frames.extend([np.zeros_like(obs)] * (self.stack - 1))
            self.frames.append(obs)
            obs = np.concatenate(list(self.frames), axis=-1)
        a, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(a, np.float32).reshape(len(obs), 1)


def group_name(a: argparse.Namespace) -> str:
    """The agent's name in the tables: algorithm, observations, steps, the options it used."""
    steps = f"{a.total_steps / 1e6:g}M" if a.total_steps >= 1e6 else f"{a.total_steps // 1000}k"
    name = f"{a.algo.upper()}{' (pixels, CNN)' if a.obs == 'rgb' else ''}, {steps} steps"
    opts = []
    if a.normalize:
        opts.append("normalised")
    if a.frame_stack > 1:
        opts.append(f"{a.frame_stack} frames")
    if a.reward_scale != 1.0:
        opts.append(f"reward x {a.reward_scale:g}")
    if a.gamma is not None:
        opts.append(f"gamma {a.gamma:g}")
    return name + (f" ({', '.join(opts)})" if opts else "")


def train(a: argparse.Namespace, seed: int) -> Path:
    """One training run of seed ``seed``; writes and returns its stored run."""
    sb3 = _sb3()
    import cohesive_hopper_envs  # noqa: F401  (registers the environments)
    import gymnasium as gym
    import torch
    from cohesive_hopper_envs import default_params, evaluation
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    torch.set_num_threads(1)  # small networks: threads cost more than they save on 2 cores
    kw: dict[str, Any] = {"backend": a.backend, "obs_type": a.obs, **a.env_args}
    if a.scene:
        kw["params"] = default_params(**a.scene)
    wrapper = None
    if a.reward_scale != 1.0:
        scale = a.reward_scale

        def wrapper(env: Any) -> Any:
            return gym.wrappers.TransformReward(env, lambda r: scale * r)

    venv = make_vec_env(
        task_id(a.task),
        n_envs=a.n_envs,
        seed=seed * TRAIN_SEED_STRIDE,
        env_kwargs={**kw, "start_split": "train"},
        wrapper_class=wrapper,
    )
    normalizer = None
    if a.normalize:
        venv = normalizer = VecNormalize(venv, gamma=a.gamma or 0.99)
    if a.frame_stack > 1:
        venv = VecFrameStack(venv, a.frame_stack)
    algo = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[a.algo]
    policy = "CnnPolicy" if a.obs == "rgb" else "MlpPolicy"
    hyper: dict[str, Any] = {}
    if a.algo == "ppo":
        hyper = {"n_steps": a.n_steps, "batch_size": a.batch_size}
    if a.gamma is not None:
        hyper["gamma"] = a.gamma
    model = algo(policy, venv, seed=seed, device="cpu", verbose=0, **hyper)
    stack = a.frame_stack

    def policy_now() -> AgentPolicy:
        if normalizer is not None:
            normalizer.training = False  # evaluation never updates the statistics
        return AgentPolicy(model, normalizer, stack)

    def done_training() -> None:
        if normalizer is not None:
            normalizer.training = True

    cpu0, wall0 = time.process_time(), time.perf_counter()
    curve = []
    done = 0
    while True:
        ev = evaluation.evaluate_policy(policy_now(), a.task, a.curve_episodes, "fresh", **kw)
        done_training()
        curve.append(
            {
                "timesteps": done,
                "mean": float(ev.returns.mean()),
                "ci95": evaluation.ci95(ev.returns),
                "cpu_s": time.process_time() - cpu0,
            }
        )
        print(
            f"{a.algo} seed {seed}: {done:>8} steps  fresh-split return "
            f"{curve[-1]['mean']:+.3f} +- {curve[-1]['ci95']:.3f}  "
            f"({curve[-1]['cpu_s']:.0f} CPU s)",
            flush=True,
        )
        if done >= a.total_steps:
            break
        model.learn(min(a.eval_every, a.total_steps - done), reset_num_timesteps=False)
        done = int(model.num_timesteps)
    cpu = time.process_time() - cpu0
    final = evaluation.evaluate_policy(policy_now(), a.task, a.episodes, "test", **kw)
    probe = gym.make(task_id(a.task), **kw)
    group = group_name(a)
    run = evaluation.run_from(
        final,
        "agent",
        f"{group}, seed {seed}",
        a.task,
        evaluation.provenance(
            probe,
            training={
                "start_split": "train",
                "seed": seed,
                "first_reset_seed": seed * TRAIN_SEED_STRIDE,
            },
        ),
        extra={
            "group": group,
            "seed": seed,
            "algo": a.algo,
            "policy": policy,
            "total_steps": int(model.num_timesteps),
            "n_envs": a.n_envs,
            "hyperparameters": {
                **hyper,
                "normalize": a.normalize,
                "frame_stack": a.frame_stack,
                "reward_scale": a.reward_scale,
            },
            "curve": curve,
            "train_cpu_s": cpu,
            "train_wall_s": time.perf_counter() - wall0,
            "cost": f"{cpu / 60:.0f} CPU min to train",
        },
    )
    probe.close()
    venv.close()
    slug = group.lower().replace(" ", "_").replace(",", "").replace("(", "").replace(")", "")
    path = run.save(Path(a.out) / a.task / f"{slug}_seed{seed}.json")
    print(f"{a.algo} seed {seed}: test return {run.mean:+.3f} +- {run.ci95:.3f}; wrote {path}")
    return path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="feed", choices=sorted(tasks.TASKS))
    ap.add_argument("--algo", default="ppo", choices=["ppo", "sac", "td3"])
    ap.add_argument("--obs", default="state", choices=["state", "rgb"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--total-steps", type=int, default=20_000)
    ap.add_argument("--eval-every", type=int, default=50_000)
    ap.add_argument("--curve-episodes", type=int, default=50)
    ap.add_argument("--episodes", type=int, default=200, help="test starts of the final score")
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per env")
    ap.add_argument("--batch-size", type=int, default=64, help="PPO minibatch")
    ap.add_argument("--gamma", type=float, default=None, help="discount (default: SB3's)")
    ap.add_argument("--normalize", action="store_true", help="VecNormalize obs and rewards")
    ap.add_argument("--frame-stack", type=int, default=1)
    ap.add_argument("--reward-scale", type=float, default=1.0)
    ap.add_argument("--backend", default=None)
    ap.add_argument(
        "--env-arg",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an environment argument for training and evaluation (repeatable), e.g. "
        "packing_pool=64",
    )
    ap.add_argument(
        "--scene",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a scene parameter of default_params (repeatable), e.g. n=12",
    )
    ap.add_argument("--out", default="studies/env/runs")
    a = ap.parse_args(argv)
    try:
        a.env_args = evaluation.parse_pairs(a.env_arg, "--env-arg")
        a.scene = evaluation.parse_pairs(a.scene, "--scene")
    except ValueError as e:
        ap.error(str(e))
    for name, lo in (
        ("total_steps", 1),
        ("eval_every", 1),
        ("curve_episodes", 2),
        ("episodes", 2),
        ("n_envs", 1),
        ("frame_stack", 1),
    ):
        if getattr(a, name) < lo:
            ap.error(f"--{name.replace('_', '-')} must be >= {lo}")
    if not a.reward_scale > 0:
        ap.error("--reward-scale must be > 0")
    for seed in a.seeds:
        if not 0 <= seed < 1000:
            ap.error("--seeds must lie in [0, 1000)")
        train(a, seed)


if __name__ == "__main__":
    main()
