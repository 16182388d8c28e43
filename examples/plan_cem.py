"""A planning reference: model-predictive control by the cross-entropy method over tilt
sequences, with the environment itself as the model (``get_state`` / ``set_state``).

Usage::

    python examples/plan_cem.py --task feed --episodes 200 --out studies/env/runs

An upper reference for agents, not an agent: it plans with the exact dynamics. At every
decision (every ``--hold`` steps) each test episode's state is copied into ``--samples``
sub-hoppers of a model vector environment (``set_state``), which roll out candidate tilt
sequences of ``--horizon`` steps (the tilt held for ``--hold`` steps at a time) in one batched
engine call per step; the cross-entropy method refits the sequence distribution to the best
``--elite`` for ``--iters`` rounds, and the first tilt of the best sequence found is applied for
``--hold`` steps. Every test episode plans at once (the model env holds episodes x samples
sub-hoppers). The stored run records the cost per decision: sub-hopper steps simulated and CPU
seconds per decision per episode.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from cohesive_hopper_envs import evaluation
from cohesive_hopper_envs.vector_env import CohesiveHopperVectorEnv


def plan(a: argparse.Namespace) -> Path:
    E, M, H, hold = a.episodes, a.samples, a.horizon, a.hold
    segs = -(-H // hold)
    kw = {"task": a.task, "backend": a.backend, "max_episode_steps": None, **a.env_args}
    if a.scene:
        from cohesive_hopper_envs import default_params

        kw["params"] = default_params(**a.scene)
    real = CohesiveHopperVectorEnv(num_envs=E, start_split="test", **kw)
    model = CohesiveHopperVectorEnv(num_envs=E * M, start_split="test", **kw)
    obs, _ = real.reset(options={"start": list(range(E))})
    model.reset(options={"start": [0] * (E * M)})
    rng = np.random.default_rng(a.seed)
    returns = np.zeros(E)
    running = np.ones(E, bool)
    length = np.zeros(E, np.int64)
    mean_prev = np.zeros((E, segs))
    cpu0 = time.process_time()
    decisions = 0
    steps_done = 0
    while steps_done < evaluation.MAX_EPISODE_STEPS and running.any():
        states = [real.get_state(e) for e in range(E)]
        mu, sd = np.roll(mean_prev, -1, axis=1), np.full((E, segs), 0.6)
        mu[:, -1] = mu[:, -2] if segs > 1 else mu[:, -1]
        best_seq, best_ret = mu.copy(), np.full(E, -np.inf)
        for _ in range(a.iters):
            seq = np.clip(mu[:, None] + sd[:, None] * rng.standard_normal((E, M, segs)), -1, 1)
            seq[:, 0] = best_seq  # keep the best sequence so far in the population
            for e in range(E):
                model.set_state(states[e], list(range(e * M, (e + 1) * M)))
            ret = np.zeros((E, M))
            live = np.ones((E, M), bool)  # a rollout that terminates scores nothing after
            for t in range(min(H, evaluation.MAX_EPISODE_STEPS - steps_done)):
                act = seq[:, :, t // hold].reshape(E * M, 1).astype(np.float32)
                _, r, te, tr, _ = model.step(act)
                ret += np.where(live, r.reshape(E, M), 0.0)
                live &= ~(te | tr).reshape(E, M)
            i_best = ret.argmax(axis=1)
            better = ret[np.arange(E), i_best] > best_ret
            best_seq[better] = seq[np.arange(E), i_best][better]
            best_ret[better] = ret[np.arange(E), i_best][better]
            el = np.argsort(-ret, axis=1)[:, : a.elite]
            pick = np.take_along_axis(seq, el[:, :, None], axis=1)
            mu, sd = pick.mean(axis=1), np.maximum(pick.std(axis=1), 0.05)
        decisions += 1
        mean_prev = best_seq
        for _ in range(min(hold, evaluation.MAX_EPISODE_STEPS - steps_done)):
            obs, r, te, tr, info = real.step(best_seq[:, :1].astype(np.float32))
            returns += np.where(running, r, 0.0)
            length += running
            running &= ~te
            steps_done += 1
    cpu = time.process_time() - cpu0
    per = cpu / decisions / E
    sim_steps = M * min(H, evaluation.MAX_EPISODE_STEPS) * a.iters
    ev = evaluation.Evaluation(
        returns=returns,
        lengths=length,
        discharged=np.asarray(real.core.state.n_exited),
        terminated=~running,
        starts=list(range(E)),
    )
    name = f"CEM planner (exact model), {M} x {a.iters} sequences of {H} steps, hold {hold}"
    run = evaluation.run_from(
        ev,
        "planner",
        name,
        a.task,
        evaluation.provenance(real),
        extra={
            "group": name,
            "samples": M,
            "iters": a.iters,
            "elite": a.elite,
            "horizon": H,
            "hold": hold,
            "seed": a.seed,
            "decisions": decisions,
            "sub_hopper_steps_per_decision": sim_steps,
            "cpu_s_per_decision": per,
            "cpu_s": cpu,
            "cost": f"{sim_steps} simulated steps, {per:.2f} CPU s per decision",
        },
    )
    path = run.save(Path(a.out) / a.task / "cem_planner.json")
    print(
        f"{a.task}: planner {run.mean:+.3f} +- {run.ci95:.3f} on {E} test starts; "
        f"{per:.2f} CPU s per decision per episode; wrote {path}"
    )
    return path


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="feed")
    ap.add_argument("--episodes", type=int, default=evaluation.EPISODES)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--iters", type=int, default=2)
    ap.add_argument("--elite", type=int, default=6)
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--hold", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default=None)
    ap.add_argument(
        "--env-arg", action="append", default=[], metavar="NAME=VALUE", help="env argument"
    )
    ap.add_argument(
        "--scene", action="append", default=[], metavar="NAME=VALUE", help="scene parameter"
    )
    ap.add_argument("--out", default="studies/env/runs")
    a = ap.parse_args(argv)
    try:
        a.env_args = evaluation.parse_pairs(a.env_arg, "--env-arg")
        a.scene = evaluation.parse_pairs(a.scene, "--scene")
    except ValueError as e:
        ap.error(str(e))
    for name in ("episodes", "samples", "iters", "elite", "horizon", "hold"):
        if getattr(a, name) < 1:
            ap.error(f"--{name} must be >= 1")
    return plan(a)


if __name__ == "__main__":
    main()
