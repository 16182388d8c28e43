"""Learning curves of train_ppo.py runs: mean and 95 % band over training seeds, with the
scripted baselines evaluated on the same held-out episodes as horizontal bands.

Usage::

    python examples/plot_learning.py runs/ppo/discharge_seed*.json --out learning_discharge.png

Every JSON must come from ``examples/train_ppo.py`` with the same task and held-out episodes.
At each evaluation point the curve is the mean over seeds of each seed's mean return on the
held-out episodes; the band is the 95 % t interval over seeds (none for a single seed). Each
baseline of ``cohesive_hopper_envs.baselines`` for the task runs through the same SB3
``evaluate_policy`` call on the same episodes (:func:`train_ppo.evaluate_controller`); its band
is the 95 % t interval over episodes. Baseline results are cached beside the PNG
(``<out>.baselines.json``) for the same task, episodes and backend. A markdown table of the
final points is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # train_ppo beside this file
import train_ppo  # noqa: E402


def baseline_controllers(task: str, n: int) -> dict:
    """The scripted controllers drawn for ``task`` (N = ``n`` droplets)."""
    from cohesive_hopper_envs import baselines

    if task == "discharge":
        return {
            "max tilt (90 deg)": baselines.constant(1.0),
            "constant 30 deg": baselines.constant(baselines.tilt_action(30.0)),
            "clog breaker": baselines.clog_breaker(30.0),
        }
    return {
        "max tilt (90 deg)": baselines.constant(1.0),
        "valve (lead 1)": baselines.valve(n, lead=1),
        "valve (lead 3)": baselines.valve(n, lead=3),
    }


def baseline_results(task: str, episodes: int, backend: str | None, cache: str) -> dict:
    """{name: evaluation} of every baseline on the held-out episodes (cached in ``cache``)."""
    key = {"task": task, "eval_reset_seeds": train_ppo.eval_seeds(episodes), "backend": backend}
    if os.path.exists(cache):
        with open(cache) as f:
            got = json.load(f)
        if got.get("key") == key:
            return got["results"]
    from cohesive_hopper_envs import default_params

    env = train_ppo.make_eval_env(task, episodes, backend)
    n = default_params().droplets.n
    out = {}
    for name, ctrl in baseline_controllers(task, n).items():
        out[name] = train_ppo.evaluate_controller(ctrl, env)
        print(f"  {name:<20} {out[name]['mean']:+.3f} +- {out[name]['ci95']:.3f}", flush=True)
    env.close()
    with open(cache, "w") as f:
        json.dump({"key": key, "results": out}, f)
    return out


def seed_band(curves: list[list[dict]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(timesteps, mean over seeds, 95 % half-width over seeds) on the common points."""
    from scipy import stats

    m = min(len(c) for c in curves)
    steps = np.array([c["timesteps"] for c in curves[0][:m]])
    means = np.array([[p["mean"] for p in c[:m]] for c in curves])  # [seeds, points]
    k = len(curves)
    half = (
        stats.t.ppf(0.975, k - 1) * means.std(axis=0, ddof=1) / math.sqrt(k)
        if k > 1
        else np.full(m, np.nan)
    )
    return steps, means.mean(axis=0), half


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="JSON files written by train_ppo.py")
    ap.add_argument("--out", default="learning.png")
    ap.add_argument("--backend", default=None)
    a = ap.parse_args(argv)
    recs = []
    for path in a.runs:
        with open(path) as f:
            recs.append(json.load(f))
    tasks = {r["task"] for r in recs}
    evals = {tuple(r["eval_reset_seeds"]) for r in recs}
    if len(tasks) != 1 or len(evals) != 1:
        raise SystemExit("all runs must share one task and one held-out episode set")
    task = tasks.pop()
    episodes = len(recs[0]["eval_reset_seeds"])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"baselines on the {episodes} held-out episodes:")
    base = baseline_results(task, episodes, a.backend, a.out + ".baselines.json")
    steps, mean, half = seed_band([r["curve"] for r in recs])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, (name, ev) in zip(colors[1:], base.items(), strict=False):
        ax.axhspan(ev["mean"] - ev["ci95"], ev["mean"] + ev["ci95"], color=c, alpha=0.25)
        ax.axhline(ev["mean"], color=c, lw=1, ls="--", label=f"{name} ({ev['mean']:+.3f})")
    ax.plot(steps, mean, color=colors[0], lw=2, label=f"PPO, mean of {len(recs)} seeds")
    if len(recs) > 1:
        ax.fill_between(steps, mean - half, mean + half, color=colors[0], alpha=0.3, lw=0)
    ax.set_xlabel("training steps")
    ax.set_ylabel(f"return on {episodes} held-out episodes")
    ax.set_title(
        f"{task}: PPO (95 % band over seeds), baselines (95 % CI over episodes)", fontsize=10
    )
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")
    print("\n| controller | return (95 % CI) |\n|---|---|")
    last = f"{mean[-1]:+.3f}" + (f" +- {half[-1]:.3f}" if len(recs) > 1 else "")
    print(f"| PPO at {steps[-1]} steps ({len(recs)} seeds) | {last} |")
    for name, ev in base.items():
        print(f"| {name} | {ev['mean']:+.3f} +- {ev['ci95']:.3f} |")


if __name__ == "__main__":
    main()
