"""The best open-loop and closed-loop scripted controllers of each task, tuned on training starts,
scored on held-out test starts; one stored run per controller.

Usage::

    python examples/baselines.py --task feed --out studies/env/runs
    python examples/baselines.py --task all --out studies/env/runs     # every task
    python examples/env_tables.py                                      # rebuild the docs tables

For each task, every family of controllers is tuned on ``--tune-episodes`` starts of the
*train* split and its best member scored on ``--episodes`` (200) starts of the *test* split
(starts 0 ... E - 1, the same for every controller and every agent), so the choice of the best
does not flatter its score:

* open loop: the best constant tilt (a scan of tilts), and the best fixed schedule (a tilt for
  each of ``--segments`` equal stretches of the episode, found by the cross-entropy method from
  the best constant; ``--cem-*``);
* open loop for ``dose`` also: the timed valve (full tilt for a tuned number of steps, then the
  lowest tilt), the valve without its feedback;
* closed loop: ``ClogBreaker`` (hold a tilt, kick while stalled), ``Valve`` (dose), ``Feeder``
  (proportional-integral on the deficit, kick on a clog), each over a grid of its settings.

Each scored controller is written as ``<out>/<task>/<family>.json``
(:class:`cohesive_hopper_envs.evaluation.Run`, with the provenance of the env and the tuning);
the paired advantage of the best closed-loop over the best open-loop controller on the same test
starts is printed.

``--variants`` scores the stored ``feed`` controllers, as tuned on the default id, on the test
starts of the registered variants (``CohesiveHopperFeedSticky-v1``, ``CohesiveHopperFeedHard-v1``),
written as ``<out>/feed-<variant>/<family>.json``.
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from cohesive_hopper_envs import baselines, evaluation, tasks
from cohesive_hopper_envs.vector_env import CohesiveHopperVectorEnv

Make = Callable[[Any], baselines.Controller]

#: the closed-loop families of each task: name -> (make(settings), grid of settings)
CLOSED: dict[str, dict[str, tuple[Make, dict[str, list]]]] = {
    "discharge": {
        "clog breaker": (
            lambda s: baselines.ClogBreaker(s["base_deg"], 1.0, s["stall"]),
            {"base_deg": [25.0, 30.0, 35.0], "stall": [0.1, 0.2, 0.4]},
        ),
    },
    "dose": {
        "valve": (
            lambda s: baselines.Valve(s["n"], s["lead"], s["flow"]),
            {"lead": [0, 1, 2, 3], "flow": [1.0, 0.5, 0.0]},
        ),
    },
    "feed": {
        "clog kick": (
            lambda s: baselines.ClogBreaker(s["base_deg"], 1.0, 10.0),
            {"base_deg": [15.0, 17.5, 20.0, 22.5, 25.0]},
        ),
        "PI feeder": (
            lambda s: baselines.Feeder(s["n"], s["base_deg"], s["kp"], s["ki"]),
            {"base_deg": [15.0, 20.0, 25.0], "kp": [0.1, 0.2, 0.3, 0.5], "ki": [0.0, 0.01]},
        ),
    },
}
TILTS = [10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 50.0, 60.0, 75.0, 90.0]


def switch(first_deg: float, steps: int, then_deg: float) -> baselines.Schedule:
    """Open loop: ``first_deg`` for the first ``steps`` steps, ``then_deg`` after."""
    acts = [baselines.tilt_action(first_deg)] * steps + [baselines.tilt_action(then_deg)]
    return baselines.Schedule(acts, 1)


#: open-loop families beyond the constant and the CEM schedule: name -> (make, grid). For dose,
#: the valve without feedback: full tilt for a fixed number of steps, then the lowest tilt
OPEN: dict[str, dict[str, tuple[Make, dict[str, list]]]] = {
    "dose": {
        "timed valve": (
            lambda s: switch(90.0, s["steps"], 5.0),
            {"steps": list(range(8, 62, 2))},
        ),
    },
}


def _grid(spec: dict[str, list]) -> list[dict[str, Any]]:
    keys = list(spec)
    return [dict(zip(keys, v, strict=True)) for v in itertools.product(*(spec[k] for k in keys))]


class Scorer:
    """Mean returns of controllers on a fixed set of starts of one split (one vector env)."""

    def __init__(self, task: str, split: str, episodes: int, backend: str | None, **kw: Any):
        self.envs = CohesiveHopperVectorEnv(
            num_envs=episodes,
            task=task,
            start_split=split,
            backend=backend,
            max_episode_steps=evaluation.MAX_EPISODE_STEPS,
            **kw,
        )
        self.starts = list(range(episodes))
        self.calls = 0

    def __call__(self, controller: baselines.Controller) -> evaluation.Evaluation:
        self.calls += 1
        return evaluation.evaluate(self.envs, controller, starts=self.starts)


def cem_schedule(
    score: Scorer, start: float, segments: int, iters: int, pop: int, elite: int, seed: int
) -> tuple[np.ndarray, list[float]]:
    """The cross-entropy method over fixed schedules (a tilt command per segment), from the
    best constant tilt; every candidate scored on the same training starts."""
    seg = -(-evaluation.MAX_EPISODE_STEPS // segments)
    rng = np.random.default_rng(seed)
    mu, sd = np.full(segments, start), np.full(segments, 0.5)
    best, best_r, history = mu.copy(), -np.inf, []
    for _ in range(iters):
        cand = np.clip(mu + sd * rng.standard_normal((pop, segments)), -1.0, 1.0)
        cand[0] = best  # the best so far stays in the population
        r = np.array([score(baselines.Schedule(c, seg)).returns.mean() for c in cand])
        order = np.argsort(-r)
        if r[order[0]] > best_r:
            best, best_r = cand[order[0]].copy(), float(r[order[0]])
        el = cand[order[:elite]]
        mu, sd = el.mean(axis=0), np.maximum(el.std(axis=0), 0.05)
        history.append(best_r)
    return best, history


def run_task(task: str, a: argparse.Namespace) -> None:
    out = Path(a.out) / task
    t0 = time.process_time()
    train = Scorer(task, "train", a.tune_episodes, a.backend, **a.env_kw)
    test = Scorer(task, "test", a.episodes, a.backend, **a.env_kw)
    n = train.envs.core.params.droplets.n
    prov = evaluation.provenance(test.envs)
    scored: dict[str, tuple[str, evaluation.Evaluation]] = {}

    def score_test(family: str, kind: str, ctrl: baselines.Controller, extra: dict) -> None:
        ev = test(ctrl)
        scored[family] = (kind, ev)
        run = evaluation.run_from(
            ev, kind, f"{family}: {extra['setting']}", task, prov, extra={"family": family, **extra}
        )
        run.save(out / f"{family.replace(' ', '_')}.json")
        print(
            f"{task:>9} | {kind:<11} | {family:<16} | {extra['setting']:<34} | {ev.summary()}",
            flush=True,
        )

    # open loop: constant tilts, then a schedule from the best of them
    tune = {
        deg: train(baselines.Constant(baselines.tilt_action(deg))).returns.mean() for deg in TILTS
    }
    best_deg = max(tune, key=tune.get)
    score_test(
        "constant tilt",
        "open-loop",
        baselines.Constant(baselines.tilt_action(best_deg)),
        {
            "setting": f"{best_deg:g} deg",
            "tuned_on": "train",
            "tuning": {f"{d:g}": float(r) for d, r in tune.items()},
        },
    )
    sched, hist = cem_schedule(
        train,
        baselines.tilt_action(best_deg),
        a.segments,
        a.cem_iters,
        a.cem_pop,
        a.cem_elite,
        a.seed,
    )
    seg = -(-evaluation.MAX_EPISODE_STEPS // a.segments)
    degs = ", ".join(f"{d:.0f}" for d in 5.0 + (sched + 1.0) / 2.0 * 85.0)
    score_test(
        "fixed schedule",
        "open-loop",
        baselines.Schedule(sched, seg),
        {
            "setting": f"{a.segments} x {seg} steps: {degs} deg",
            "tuned_on": "train",
            "actions": [float(x) for x in sched],
            "seg": seg,
            "cem_best_per_iter": hist,
        },
    )
    # the task's own families, open loop then closed loop, each tuned over its grid on the train
    # starts (closed-loop controllers are also told N)
    for kind, families, fixed in (("open-loop", OPEN, {}), ("closed-loop", CLOSED, {"n": n})):
        for family, (make, spec) in families.get(task, {}).items():
            res = {}
            for s in _grid(spec):
                s = {**s, **fixed}
                res[tuple(sorted(s.items()))] = train(make(s)).returns.mean()
            bs = dict(max(res, key=res.get))
            score_test(
                family,
                kind,
                make(bs),
                {
                    "setting": ", ".join(f"{k} = {v:g}" for k, v in bs.items() if k not in fixed),
                    "tuned_on": "train",
                    "settings": bs,
                    "tuning": [[dict(k), float(v)] for k, v in res.items()],
                },
            )
    # the advantage of feedback, paired over the test starts
    open_best = max(
        (v for v in scored.values() if v[0] == "open-loop"), key=lambda v: v[1].returns.mean()
    )
    closed = [v for v in scored.values() if v[0] == "closed-loop"]
    if closed:
        cl = max(closed, key=lambda v: v[1].returns.mean())
        m, lo, hi = evaluation.paired_difference(cl[1].returns, open_best[1].returns)
        print(
            f"{task:>9} | best closed-loop - best open-loop: {m:+.3f} [{lo:+.3f}, {hi:+.3f}] "
            "(95 %, paired over the test starts)"
        )
    print(
        f"{task:>9} | {train.calls + test.calls} evaluations, {time.process_time() - t0:.0f} CPU s",
        flush=True,
    )


#: the registered variants of the feed task: name -> environment arguments
VARIANTS = {
    "sticky": {"sticky_actions": 0.25},
    "hard": {"params_phi_c": 2e-4},
}


def controller_of(run: evaluation.Run) -> baselines.Controller:
    """The controller a stored baseline run scored, rebuilt from its record."""
    fam, ex = run.extra["family"], run.extra
    if fam == "constant tilt":
        return baselines.Constant(baselines.tilt_action(float(ex["setting"].split()[0])))
    if fam == "fixed schedule":
        return baselines.Schedule(ex["actions"], ex["seg"])
    task = run.task
    make, _ = {**OPEN.get(task, {}), **CLOSED.get(task, {})}[fam]
    return make(ex["settings"])


def run_variants(a: argparse.Namespace) -> None:
    from cohesive_hopper_envs import default_params

    stored = [r for r in evaluation.load_runs(Path(a.out) / "feed") if r.variant == "default"]
    if not stored:
        raise SystemExit(f"no stored feed controllers in {a.out}/feed: run --task feed first")
    for variant, spec in VARIANTS.items():
        kw: dict[str, Any] = dict(a.env_kw)
        if "sticky_actions" in spec:
            kw["sticky_actions"] = spec["sticky_actions"]
        if "params_phi_c" in spec:
            kw["params"] = default_params(**{**a.scene_kw, "phi_c": spec["params_phi_c"]})
        test = Scorer("feed", "test", a.episodes, a.backend, **kw)
        prov = evaluation.provenance(test.envs)
        for run in stored:
            ev = test(controller_of(run))
            new = evaluation.run_from(
                ev,
                run.kind,
                run.name,
                "feed",
                prov,
                variant=variant,
                extra={**run.extra, "tuned_on": "train split of the default id"},
            )
            new.save(
                Path(a.out) / f"feed-{variant}" / f"{run.extra['family'].replace(' ', '_')}.json"
            )
            print(
                f"feed ({variant}) | {run.kind:<11} | {run.name:<50} | {ev.summary()}", flush=True
            )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="all", choices=["all", *tasks.TASKS])
    ap.add_argument("--episodes", type=int, default=evaluation.EPISODES, help="test starts")
    ap.add_argument("--tune-episodes", type=int, default=100, help="train starts for tuning")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--cem-iters", type=int, default=8)
    ap.add_argument("--cem-pop", type=int, default=24)
    ap.add_argument("--cem-elite", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default=None)
    ap.add_argument("--out", default="studies/env/runs")
    ap.add_argument(
        "--env-arg", action="append", default=[], metavar="NAME=VALUE", help="env argument"
    )
    ap.add_argument(
        "--scene", action="append", default=[], metavar="NAME=VALUE", help="scene parameter"
    )
    ap.add_argument(
        "--variants",
        action="store_true",
        help="score the stored feed controllers on the registered variants instead",
    )
    a = ap.parse_args(argv)
    try:
        a.env_kw = evaluation.parse_pairs(a.env_arg, "--env-arg")
        a.scene_kw = scene = evaluation.parse_pairs(a.scene, "--scene")
    except ValueError as e:
        ap.error(str(e))
    if scene:
        from cohesive_hopper_envs import default_params

        a.env_kw["params"] = default_params(**scene)
    for name in ("episodes", "tune_episodes", "segments", "cem_iters", "cem_pop", "cem_elite"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1")
    if a.cem_elite > a.cem_pop:
        ap.error("--cem-elite must not exceed --cem-pop")
    if a.variants:
        run_variants(a)
        return
    for task in tasks.TASKS if a.task == "all" else [a.task]:
        run_task(task, a)


if __name__ == "__main__":
    main()
