"""A random agent on the discharge task; saves the last frame as a PNG if matplotlib is present.

Usage::

    python examples/random_agent.py --seed 0 --frame frame.png
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from cohesive_hopper_envs import tasks  # importing the package registers the environments


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--task", default="discharge", choices=sorted(tasks.TASKS))
    ap.add_argument("--backend", default=None, help="engine backend (default: fastest available)")
    ap.add_argument("--frame", default=None, help="save the last frame to this PNG")
    a = ap.parse_args()
    env = gym.make("CohesiveHopper-v1", task=a.task, backend=a.backend, render_mode="rgb_array")
    env.action_space.seed(a.seed)
    obs, info = env.reset(seed=a.seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += reward
        steps += 1
        for size in info["avalanches"]:
            print(f"step {steps}: avalanche of {size} droplets (t = {info['time']:.0f})")
        if terminated or truncated:
            break
    print(
        f"return {total:+.3f} after {steps} steps, {info['n_discharged']} droplets out, "
        f"{'terminated' if terminated else 'truncated'}"
    )
    if a.frame:
        import matplotlib.pyplot as plt

        plt.imsave(a.frame, np.asarray(env.render()))
        print(f"frame saved to {a.frame}")
    env.close()


if __name__ == "__main__":
    main()
