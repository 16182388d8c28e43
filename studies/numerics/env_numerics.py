"""Cheaper numerics for the environment's scene: are they indistinguishable from the paper's?

    nice -n 10 python studies/numerics/env_numerics.py [--episodes 400] \\
        [--paper-episodes 100 100 100]
        [--out studies/numerics/results/env_numerics.jsonl] [--analyse-only]

The scene is the ``rl`` preset (N = 40, w/d = 3, phi_c = 1e-4, g_max = 0.04) driven through
``CohesiveHopperEnv(params=..., backend="numba")`` with fixed action schedules (no agent), so
what is compared is what an agent sees. Five settings (only the numerics and the removal depth
differ; each is written out in full in ``SETTINGS``):

* ``paper``: classical RK4 at 0.1 t0 with the lagged solve (the published integration), droplets
  removed 10 R below the exit (the original code's channel);
* ``rk4_2.0``: the environment's first numerics, RK4 at 2 t0 with 3 warm-started Jacobi sweeps;
* ``euler3.5``: explicit Euler at 3.5 t0, 3 Jacobi sweeps, settling at 3 t0 (``fast``);
* ``euler4.0``: the same at 4.0 t0;
* ``euler3.5_L3``: ``euler3.5`` with droplets removed 3 R below the exit instead of 10 R. A
  droplet 3 R below the exit is out of reach of every droplet still in the hopper (the pair
  range is 2 R + 2a = 2.09 R), so only the chain of droplets falling in the channel is shorter;
  it halves the droplets the engine carries on this scene, where a third of them are in the
  channel. The settled packings are the same as ``euler3.5``'s (the channel plays no part while
  the exit is closed), so the paired outflow difference against it isolates the channel.

Schedules (env steps of 25 time units, at most 200 steps as the registered env):

* ``const30``: a constant 30 degree tilt; ``const60``: 60 degrees;
* ``square``: 10 steps at 15 degrees, 10 at 90 degrees, repeated (clogs form and are broken).

Episode e of every setting resets with ``seed=SEED0 + e``, so it starts from the same random
placement (the trial seed is drawn from the reset seed); the settled packings then differ by the
numerics, so episodes are paired only through their start. Per episode the script records the
droplets out per step, the exit times and the clog indicator's events.

Statistics, each candidate against ``paper`` (and against ``euler3.5``, the env's numerics before
``euler3.5_L3``):

* clog probability: fraction of episodes whose clog indicator came on at least once before the
  hopper emptied, pooled two-proportion z; the number of clogs per episode, Welch z;
* discharge times: per episode the time (from the opening) at which half the droplets, and all
  of them, were out; two-sample Kolmogorov-Smirnov and k-sample Anderson-Darling tests (an
  episode that never got there within 200 steps counts as later than any that did; the horizon
  is the same in both arms, so the rank tests stay valid);
* per-step outflow: droplets out per env step over the first 40 steps, mean with a 95 % CI per
  setting, Welch z, and the paired difference over the episodes both settings ran (mean and
  95 % CI of the per-seed differences).

A candidate passes when none of its tests against ``paper`` rejects at the 5 % level after a
Holm correction over its tests (the raw p-values are printed beside); the detectable
difference of each design (80 % power, two-sided 5 %) is printed with it. The paper's numerics
cost about 20x more per env step, so it runs fewer episodes (``--paper-episodes``, one count
per schedule). Measured CPU cost per episode (numba, one core): paper 4.7 s (const30), 2.5 s
(const60), 2.5 s (square); rk4_2.0 0.37 / 0.13 / 0.20 s; either Euler setting 0.10 / 0.03 /
0.05 s.
The defaults (100 paper episodes per schedule, 400 of each other setting) thus cost about
970 + 420 = 1,390 CPU seconds (23 minutes of one core). Raw episodes go to a JSON-lines file,
appended episode by episode, in 16 interleaved rounds over every (setting, schedule); a new call
with the same file resumes it, and ``--analyse-only`` recomputes the report from it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy import stats

from cohesive_hopper import NumericalInstabilityError, Params, presets
from cohesive_hopper.analysis.observables import two_proportion_p, two_proportion_z

#: every setting in full (not relative to ``presets.rl``, which follows the chosen one), so the
#: stored episodes of a setting stay what its name says
_EULER = {"integrator": "euler", "solver": "jacobi", "sweeps": 3, "settle_dt": 3.0}
SETTINGS: dict[str, dict] = {
    "paper": {
        "integrator": "rk4",
        "numerics.dt": 0.1,
        "solver": "lagged",
        "settle_dt": None,
        "channel_length": 10.0,
    },
    "rk4_2.0": {
        "integrator": "rk4",
        "numerics.dt": 2.0,
        "solver": "jacobi",
        "sweeps": 3,
        "settle_dt": None,
        "channel_length": 10.0,
    },
    "euler3.5": {**_EULER, "numerics.dt": 3.5, "channel_length": 10.0},
    "euler4.0": {**_EULER, "numerics.dt": 4.0, "channel_length": 10.0},
    "euler3.5_L3": {**_EULER, "numerics.dt": 3.5, "channel_length": 3.0},
}
#: the reference of the second comparison: the env's numerics before ``euler3.5_L3``
CURRENT = "euler3.5"
SCHEDULES = ("const30", "const60", "square")
HORIZON = 200  # env steps, as max_episode_steps of the registered env
WINDOW = 40  # env steps over which the mean outflow per step is taken
SEED0 = 7000
Z80 = 2.8016  # z_{0.975} + z_{0.8}: detectable difference = Z80 x standard error


def schedule_tilt(name: str, step: int) -> float:
    """Tilt [deg] commanded at env step ``step`` (0-based) by schedule ``name``."""
    if name == "const30":
        return 30.0
    if name == "const60":
        return 60.0
    if name == "square":
        return 15.0 if (step // 10) % 2 == 0 else 90.0
    raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}; got {name!r}")


def setting_params(name: str) -> Params:
    """The ``rl`` scene with the numerics (and removal depth) of setting ``name``."""
    return presets.rl(**SETTINGS[name])


def run_episode(env, seed: int, schedule: str) -> dict:
    """One episode of ``env`` under ``schedule`` from ``reset(seed=seed)``; its record."""
    from cohesive_hopper_envs.baselines import tilt_action

    t0, c0 = time.perf_counter(), time.process_time()
    env.reset(seed=seed)
    out, exits, clog_steps = [], [], []
    n = env.unwrapped.core.params.droplets.n
    for s in range(HORIZON):
        a = np.array([tilt_action(schedule_tilt(schedule, s))], np.float32)
        _, _, term, _, info = env.step(a)
        out.append(int(info["discharged"]))
        exits += [float(x) for x in info["exit_times"]]
        if info["clog_formed"]:
            clog_steps.append(s)
        if term:
            break
    return {
        "seed": seed,
        "out": out,
        "exit_times": sorted(exits),
        "clog_steps": clog_steps,
        "n": n,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
    }


_WORKER_ENVS: dict[str, object] = {}


def run_task(task: tuple[str, str, int]) -> dict:
    """The record of one episode (setting, schedule, seed), with the env kept per process."""
    from cohesive_hopper_envs import CohesiveHopperEnv

    setting, schedule, seed = task
    env = _WORKER_ENVS.get(setting)
    if env is None:
        # every episode settles its own seed's placement (no packing pool), as when the stored
        # episodes of the first settings were run: episode e starts alike in every setting
        env = _WORKER_ENVS[setting] = CohesiveHopperEnv(
            params=setting_params(setting), backend="numba", packing_pool=None
        )
    rec = {"setting": setting, "schedule": schedule}
    try:
        rec.update(run_episode(env, seed, schedule))
    except NumericalInstabilityError as err:
        rec.update(seed=seed, error=str(err))
    return rec


def collect(path: str, counts: dict[str, dict[str, int]], rounds: int = 16, jobs: int = 1) -> None:
    """Run the missing episodes of every (setting, schedule) and append them to ``path``.

    The episodes are interleaved in ``rounds`` rounds, each running the next 1/rounds of every
    (setting, schedule), so a run stopped early (the file is appended episode by episode and a
    new call resumes it) still holds comparable samples of every setting. ``jobs`` > 1 runs the
    episodes in that many processes (an episode's record does not depend on which).
    """
    done: set[tuple[str, str, int]] = set()
    if os.path.exists(path):
        done = {(r["setting"], r["schedule"], r["seed"]) for r in load(path)}
    tasks = [
        (setting, schedule, SEED0 + e)
        for r in range(rounds)
        for schedule in SCHEDULES
        for setting in SETTINGS
        for e in range(
            r * counts[setting][schedule] // rounds, (r + 1) * counts[setting][schedule] // rounds
        )
        if (setting, schedule, SEED0 + e) not in done
    ]
    print(f"# {len(tasks)} episodes to run in {jobs} process(es)", flush=True)
    pool = None
    if jobs > 1:
        import multiprocessing

        pool = multiprocessing.get_context("fork").Pool(jobs)
        results = pool.imap(run_task, tasks, chunksize=1)
    else:
        results = map(run_task, tasks)
    cpu = 0.0
    with open(path, "a") as f:
        for i, rec in enumerate(results):
            f.write(json.dumps(rec) + "\n")
            f.flush()
            cpu += rec.get("cpu_s", 0.0)
            if (i + 1) % 100 == 0:
                print(f"# {i + 1}/{len(tasks)} episodes, {cpu:.0f} CPU s", flush=True)
    if pool is not None:
        pool.close()
        pool.join()


def load(path: str) -> list[dict]:
    """The episode records of ``path``."""
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


# -- per-episode observables ------------------------------------------------------------------
def clogged(rec: dict) -> bool:
    """The clog indicator came on at least once (a clog formed before the hopper emptied)."""
    return len(rec["clog_steps"]) > 0


def time_to(rec: dict, m: int, step_time: float) -> float:
    """Exit time of the m-th droplet [time, from the opening]; beyond the horizon if never."""
    t = rec["exit_times"]
    return t[m - 1] if len(t) >= m else (HORIZON + 1) * step_time


def mean_outflow(rec: dict) -> float:
    """Droplets out per env step over the first WINDOW steps (0 after the hopper emptied)."""
    return sum(rec["out"][:WINDOW]) / WINDOW


# -- tests ------------------------------------------------------------------------------------
def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """(z, two-sided normal p, detectable difference) of mean(a) - mean(b), Welch's error."""
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
    if se == 0:
        return 0.0, 1.0, 0.0
    z = (a.mean() - b.mean()) / se
    return z, math.erfc(abs(z) / math.sqrt(2)), Z80 * se


def ci95(x: np.ndarray) -> tuple[float, float]:
    """Mean and half-width of its 95 % t interval."""
    if len(x) < 2:
        return float(x.mean()), math.nan
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / len(x) ** 0.5)


def holm(pvals: list[float], alpha: float = 0.05) -> list[bool]:
    """Holm's step-down rejections of the family ``pvals`` at family level ``alpha``."""
    order = np.argsort(pvals)
    reject = [False] * len(pvals)
    for rank, i in enumerate(order):
        if pvals[i] <= alpha / (len(pvals) - rank):
            reject[i] = True
        else:
            break
    return reject


def compare(
    cand: list[dict], ref: list[dict], step_time: float, emit: Callable[[str], None]
) -> list[tuple[str, float]]:
    """Print every test of ``cand`` against ``ref`` (one schedule); returns (name, p) pairs."""
    tests: list[tuple[str, float]] = []
    n = cand[0]["n"]
    kc, kr = sum(map(clogged, cand)), sum(map(clogged, ref))
    nc, nr = len(cand), len(ref)
    pool = (kc + kr) / (nc + nr)
    det = Z80 * math.sqrt(max(pool * (1 - pool), 1e-12) * (1 / nc + 1 / nr))
    z, p = two_proportion_z(kc, nc, kr, nr), two_proportion_p(kc, nc, kr, nr)
    emit(
        f"    P(clog)      {kc / nc:.3f} ({kc}/{nc}) vs {kr / nr:.3f} ({kr}/{nr}): z = {z:+.2f}, "
        f"p = {p:.3f}, detectable dP = {det:.3f}"
    )
    tests.append(("P(clog)", p))
    a = np.array([len(r["clog_steps"]) for r in cand], float)
    b = np.array([len(r["clog_steps"]) for r in ref], float)
    z, p, det = welch(a, b)
    emit(
        f"    clogs/episode {a.mean():.3f} vs {b.mean():.3f}: z = {z:+.2f}, p = {p:.3f}, "
        f"detectable {det:.3f}"
    )
    tests.append(("clogs/episode", p))
    for label, m in (("T(N/2)", n // 2), ("T(N)", n)):
        a = np.array([time_to(r, m, step_time) for r in cand])
        b = np.array([time_to(r, m, step_time) for r in ref])
        ks = stats.ks_2samp(a, b)
        ad = stats.anderson_ksamp([a, b], method=stats.PermutationMethod(n_resamples=999))
        # asymptotic 5 % critical value of the KS distance: the smallest gap in the CDFs the
        # design can call significant at all
        det = 1.358 * math.sqrt(1 / len(a) + 1 / len(b))
        emit(
            f"    {label:<12} median {np.median(a):7.0f} vs {np.median(b):7.0f}: "
            f"KS D = {ks.statistic:.3f} p = {ks.pvalue:.3f} (5 % critical D = {det:.2f}); "
            f"AD p = {ad.pvalue:.3f}"
        )
        tests += [(f"{label} KS", float(ks.pvalue)), (f"{label} AD", float(ad.pvalue))]
    a = np.array([mean_outflow(r) for r in cand])
    b = np.array([mean_outflow(r) for r in ref])
    (ma, ha), (mb, hb) = ci95(a), ci95(b)
    z, p, det = welch(a, b)
    emit(
        f"    outflow/step {ma:.4f} +- {ha:.4f} vs {mb:.4f} +- {hb:.4f} (95 % CI, first {WINDOW} "
        f"steps): Welch z = {z:+.2f}, p = {p:.3f}, detectable {det:.4f}"
    )
    tests.append(("outflow Welch", p))
    by_seed = {r["seed"]: mean_outflow(r) for r in ref}
    d = np.array([mean_outflow(r) - by_seed[r["seed"]] for r in cand if r["seed"] in by_seed])
    if len(d) > 1:
        md, hd = ci95(d)
        tp = float(stats.ttest_1samp(d, 0.0).pvalue) if d.std() > 0 else 1.0
        emit(
            f"    paired diff  {md:+.4f} +- {hd:.4f} droplets/step over {len(d)} shared seeds "
            f"(t-test p = {tp:.3f})"
        )
        tests.append(("outflow paired", tp))
    return tests


def analyse(records: list[dict], emit: Callable[[str], None]) -> None:
    """The report: per schedule, every candidate against ``paper`` and ``CURRENT``; verdicts."""
    step_time = 25.0
    errors = [r for r in records if "error" in r]
    ok = [r for r in records if "error" not in r]
    by: dict[tuple[str, str], list[dict]] = {}
    for r in ok:
        by.setdefault((r["setting"], r["schedule"]), []).append(r)
    emit("## episodes and cost per setting (numba backend, CPU time per episode, nice -n 10)")
    cpu_all = 0.0
    for (setting, schedule), recs in sorted(by.items()):
        w = np.array([r["wall_s"] for r in recs])
        # CPU time where recorded (the machine is shared: wall time depends on its load)
        c = np.array([r.get("cpu_s", r["wall_s"]) for r in recs])
        cpu_all += c.sum()
        steps = np.array([len(r["out"]) for r in recs])
        emit(
            f"  {setting:>9} {schedule:>8}: {len(recs):4d} episodes, {steps.mean():6.1f} steps, "
            f"{c.mean():6.2f} CPU s/episode, {c.sum():7.0f} CPU s, {w.sum():7.0f} wall s"
        )
    emit(f"  all episodes: {cpu_all:.0f} CPU s")
    for r in errors:
        emit(f"  ERROR {r['setting']} {r['schedule']} seed {r['seed']}: {r['error']}")
    verdict: dict[str, list[tuple[str, float]]] = {}
    for ref_name in ("paper", CURRENT):
        for cand_name in SETTINGS:
            if cand_name == ref_name or (ref_name == CURRENT and cand_name == "paper"):
                continue
            for schedule in SCHEDULES:
                cand, ref = by.get((cand_name, schedule)), by.get((ref_name, schedule))
                if not cand or not ref:
                    continue
                emit(f"\n## {cand_name} against {ref_name}, schedule {schedule}")
                tests = compare(cand, ref, step_time, emit)
                if ref_name == "paper":
                    verdict.setdefault(cand_name, []).extend(
                        (f"{schedule} {t}", p) for t, p in tests
                    )
    emit("\n## verdicts against paper (Holm over each candidate's tests, family level 5 %)")
    for cand_name, tests in verdict.items():
        lost = {r["setting"] for r in errors}
        rej = holm([p for _, p in tests])
        failed = [t for (t, _), r in zip(tests, rej, strict=True) if r]
        raw = [t for t, p in tests if p < 0.05]
        status = "PASSES" if not failed and cand_name not in lost else "FAILS"
        emit(
            f"  {cand_name:>9}: {status} ({len(tests)} tests; rejected after Holm: "
            f"{', '.join(failed) or 'none'}; raw p < 0.05: {', '.join(raw) or 'none'}"
            + ("; lost episodes to instability" if cand_name in lost else "")
            + ")"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=400, help="per schedule, cheap settings")
    ap.add_argument(
        "--paper-episodes", type=int, nargs=3, default=[100, 100, 100], help="per schedule"
    )
    ap.add_argument("--out", default="studies/numerics/results/env_numerics.jsonl")
    ap.add_argument("--report", default="studies/numerics/results/env_numerics.txt")
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    a = ap.parse_args()
    counts = {
        s: dict.fromkeys(SCHEDULES, a.episodes)
        if s != "paper"
        else dict(zip(SCHEDULES, a.paper_episodes, strict=True))
        for s in SETTINGS
    }
    t0 = time.perf_counter()
    if not a.analyse_only:
        collect(a.out, counts, jobs=a.jobs)
    lines: list[str] = []

    def emit(s: str) -> None:
        lines.append(s)
        print(s, flush=True)

    emit(f"# {' '.join(['python', *sys.argv])}")
    emit(
        f"# scene: presets.rl (N = 40), horizon {HORIZON} env steps of 25 time units, "
        f"reset seeds {SEED0} + e"
    )
    analyse(load(a.out), emit)
    if not a.analyse_only:
        emit(f"\n# collection and analysis: {time.perf_counter() - t0:.0f} s wall")
    with open(a.report, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
