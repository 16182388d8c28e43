"""Train PPO (stable-baselines3) on a task and print its learning curve against the baselines.

Optional extra: stable-baselines3 needs PyTorch. For a CPU-only install, first

    pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
    pip install "stable-baselines3>=2.3"       # or: pip install cohesive-hopper[rl]

Usage::

    python examples/train_ppo.py --task discharge --timesteps 20000 --eval-every 4000

Every ``--eval-every`` timesteps the deterministic policy runs the first episode of each of
``--eval-seeds`` sub-hoppers of a native vector env (held-out seeds, the same for every
evaluation and for the baselines); the table shows mean return +- standard error.
"""

from __future__ import annotations

import argparse

import numpy as np
from cohesive_hopper_envs import CohesiveHopperVectorEnv, baselines

BASELINES = {
    "discharge": {
        "max tilt": lambda n: baselines.constant(1.0),
        "constant 30 deg": lambda n: baselines.constant(baselines.tilt_action(30.0)),
    },
    "dose": {
        "max tilt": lambda n: baselines.constant(1.0),
        "valve (lead 1)": lambda n: baselines.valve(n, lead=1),
    },
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="discharge", choices=["discharge", "dose"])
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--eval-every", type=int, default=4_000)
    ap.add_argument("--eval-seeds", type=int, default=8)
    ap.add_argument("--n-envs", type=int, default=4)
    ap.add_argument("--backend", default=None)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        raise SystemExit(
            "this example needs stable-baselines3 and PyTorch: pip install torch==2.13.0 "
            "--index-url https://download.pytorch.org/whl/cpu && pip install "
            "'stable-baselines3>=2.3'"
        ) from None
    import cohesive_hopper_envs  # noqa: F401  (registers the environments)

    kw = {"task": a.task, "backend": a.backend}
    train = make_vec_env("CohesiveHopper-v0", n_envs=a.n_envs, seed=a.seed, env_kwargs=kw)
    evals = CohesiveHopperVectorEnv(num_envs=a.eval_seeds, max_episode_steps=200, **kw)
    n = evals.core.params.droplets.n
    eval_seed = 10_000 + a.seed  # held out from training seeds

    print(f"task {a.task}: baselines on {a.eval_seeds} held-out seeds")
    for name, make in BASELINES[a.task].items():
        print(f"  {name:<16} {baselines.evaluate(evals, make(n), seed=eval_seed).summary()}")

    model = PPO("MlpPolicy", train, n_steps=256, batch_size=64, gamma=0.995, seed=a.seed, verbose=0)

    def policy(obs: np.ndarray) -> np.ndarray:
        act, _ = model.predict(obs, deterministic=True)
        return np.clip(np.asarray(act, np.float32).reshape(len(obs), 1), -1, 1)

    print("\n| timesteps | PPO return (mean +- s.e.) |\n|---|---|")
    print(f"| 0 | {baselines.evaluate(evals, policy, seed=eval_seed).summary()} |", flush=True)
    done = 0
    while done < a.timesteps:
        chunk = min(a.eval_every, a.timesteps - done)
        model.learn(chunk, reset_num_timesteps=False)
        done += chunk
        print(
            f"| {done} | {baselines.evaluate(evals, policy, seed=eval_seed).summary()} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
