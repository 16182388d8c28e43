"""Learning curves of stored agent runs beside the scripted controllers of the same task.

Usage::

    python examples/plot_learning.py studies/env/runs --task feed --out docs/img/learning_feed.png

Reads the stored runs (:class:`cohesive_hopper_envs.evaluation.Run`) of the folder: every agent
run of the task (``examples/train_agents.py``: one per training seed, with its learning curve on
the *fresh* split) is a curve, the mean over the seeds of a group with its 95 % t band over
seeds; the best open-loop and the best closed-loop scripted controllers (``examples/baselines.py``)
are horizontal bands at their scores on the *test* starts (95 % CI over the episodes), and each
agent group's final score on the same test starts is a marker at its last step. Nothing is
evaluated here, so the figure is a function of the stored runs alone; runs made by another commit
than the others are named in the title.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from cohesive_hopper_envs import evaluation


def seed_band(curves: list[list[dict]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(timesteps, mean over seeds, 95 % half-width over seeds) on the common points."""
    from scipy import stats

    m = min(len(c) for c in curves)
    steps = np.array([p["timesteps"] for p in curves[0][:m]])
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
    ap.add_argument("runs", help="folder of stored runs")
    ap.add_argument("--task", default="feed")
    ap.add_argument("--out", default="learning.png")
    a = ap.parse_args(argv)
    runs = [r for r in evaluation.load_runs(a.runs) if r.task == a.task and r.variant == "default"]
    agents: dict[str, list[evaluation.Run]] = {}
    for r in runs:
        if r.kind == "agent" and r.extra.get("curve"):
            agents.setdefault(r.extra["group"], []).append(r)
    if not agents:
        raise SystemExit(f"no agent run of task {a.task!r} with a learning curve in {a.runs}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    ci = iter(colors)
    for kind in ("open-loop", "closed-loop"):
        best = max((r for r in runs if r.kind == kind), key=lambda r: r.mean, default=None)
        if best is None:
            continue
        c = next(ci)
        ax.axhspan(best.mean - best.ci95, best.mean + best.ci95, color=c, alpha=0.2)
        ax.axhline(best.mean, color=c, ls="--", lw=1, label=f"best {kind}: {best.name}")
    for group, seeds in agents.items():
        c = next(ci)
        steps, mean, half = seed_band([r.extra["curve"] for r in seeds])
        ax.plot(steps, mean, color=c, lw=2, label=f"{group} ({len(seeds)} seeds, fresh starts)")
        if len(seeds) > 1:
            ax.fill_between(steps, mean - half, mean + half, color=c, alpha=0.25, lw=0)
        final = np.array([r.mean for r in seeds])
        ax.errorbar(
            [steps[-1]],
            [final.mean()],
            yerr=[evaluation.ci95(final) if len(final) > 1 else 0],
            fmt="D",
            color=c,
            ms=6,
            label=f"{group}: test starts",
        )
    commits = {r.provenance.get("code", {}).get("commit") for r in runs}
    title = f"{a.task}: return against training steps"
    if len(commits) > 1:
        title += f" (runs of {len(commits)} commits)"
    ax.set(xlabel="training steps", ylabel="episode return", title=title)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
