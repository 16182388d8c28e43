"""Evaluations to trust: controllers and agents on held-out starts, stored runs with their
provenance, and the tables of ``docs/environment.md`` rebuilt from the stored runs.

* :func:`evaluate` runs the first episode of every sub-hopper of a vector environment under a
  policy (observations [k, d] -> actions [k, 1]), from chosen starts of its split;
  :func:`evaluate_policy` builds the environment: by default the ``"test"`` split, starts
  0 ... E - 1, so every controller and every agent is scored on the same E held-out episodes,
  which no training seed can reach.
* :func:`provenance` is what a stored run records about what made it: the commit, the versions
  of the packages that set the numbers, the environment id and every environment argument and
  scene parameter.
* :class:`Run` is one stored evaluation (JSON); :func:`load_runs` reads a folder of them; the
  tables of the docs are functions of the stored runs (``examples/env_tables.py``).

Intervals: the 95 % t interval of a mean over episodes (:func:`ci95`), and for the advantage of
one policy over another on the same starts the paired t interval of the per-start differences
(:func:`paired_difference`, :func:`cohesive_hopper.analysis.paired_real`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import platform
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

Policy = Callable[[np.ndarray], np.ndarray]


def ci95(x: Sequence[float] | np.ndarray) -> float:
    """Half-width of the 95 % t interval of the mean of ``x`` (NaN for fewer than 2)."""
    from scipy import stats

    x = np.asarray(x, float)
    if len(x) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))


def paired_difference(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """Mean of a - b over the same starts with its 95 % paired t interval: (mean, lo, hi)."""
    from cohesive_hopper.analysis import paired_real

    # paired_real(x, y) is about y - x
    d = paired_real(np.asarray(b, float), np.asarray(a, float), level=0.95)
    return d.difference.value, d.difference.lo, d.difference.hi


@dataclass(frozen=True)
class Evaluation:
    """First-episode statistics of a policy over k sub-hoppers.

    Attributes:
        returns: episode returns [k].
        lengths: episode lengths in steps [k].
        discharged: droplets discharged at the end [k].
        terminated: episode ended by the task (not truncated) [k].
        starts: the start of each episode (index in the split; ``None`` for seeded resets).
    """

    returns: np.ndarray
    lengths: np.ndarray
    discharged: np.ndarray
    terminated: np.ndarray
    starts: list[int] | None = None

    def summary(self) -> str:
        """Mean return with its 95 % interval, mean length, mean discharged."""
        k = len(self.returns)
        return (
            f"return {self.returns.mean():+.3f} +- {ci95(self.returns):.3f} (95 %), length "
            f"{self.lengths.mean():.1f} steps, discharged {self.discharged.mean():.1f}, "
            f"terminated {int(self.terminated.sum())}/{k}"
        )


def _reset(policy: Any, k: int) -> None:
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(k)


def evaluate(
    envs: Any, policy: Policy, seed: int | None = None, starts: Sequence[int] | None = None
) -> Evaluation:
    """Run the first episode of every sub-env of a vector env under ``policy``.

    Returns and lengths come from Gymnasium's vector ``RecordEpisodeStatistics``. Sub-envs whose
    episode has ended keep stepping (their results are frozen) until every episode has ended.

    Args:
        envs: a :class:`~cohesive_hopper_envs.vector_env.CohesiveHopperVectorEnv` (or any vector
            env with the same observations and infos, e.g. ``gym.make_vec(..., "sync")``).
        policy: observations [k, d] -> actions [k, 1]; its ``reset(k)``, if any, is called first.
        seed: ``reset(seed=seed)``: sub-env i gets seed + i and a start drawn by that seed.
        starts: instead, start j of the env's split for sub-env j (``options={"start": ...}``).
    """
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    rec = RecordEpisodeStatistics(envs)
    k = envs.num_envs
    if starts is not None:
        starts = [int(s) for s in starts]
        if len(starts) != k:
            raise ValueError(f"starts must hold one start per sub-env ({k}), got {len(starts)}")
        obs, _ = rec.reset(seed=seed, options={"start": starts})
    else:
        obs, _ = rec.reset(seed=seed)
    _reset(policy, k)
    ret = np.zeros(k)
    length = np.zeros(k, np.int64)
    out = np.zeros(k, np.int64)
    term = np.zeros(k, bool)
    running = np.ones(k, bool)
    while running.any():
        obs, _, te, tr, info = rec.step(policy(obs))
        out[running] = info["n_discharged"][running]
        term[running] = te[running]
        ended = running & (te | tr)
        if ended.any():
            ret[ended] = info["episode"]["r"][ended]
            length[ended] = info["episode"]["l"][ended]
        running &= ~ended
    return Evaluation(ret, length, out, term, starts)


#: held-out episodes of every evaluation in the docs
EPISODES = 200
#: reset seed of episode 0 of an evaluation on the ``"fresh"`` split (episode j: + j)
FRESH_SEED0 = 3_000_000
MAX_EPISODE_STEPS = 200


def evaluate_policy(
    policy: Policy,
    task: str,
    episodes: int = EPISODES,
    split: str = "test",
    first_start: int = 0,
    batch: int = 200,
    backend: str | None = None,
    **env_kwargs: Any,
) -> Evaluation:
    """``policy`` on ``episodes`` starts of a split, first_start ... first_start + E - 1, in
    batches of at most ``batch`` sub-hoppers (one native vector env each; same results for any
    batch, since a sub-hopper's episode does not depend on its batch).

    The ``"fresh"`` split has no starts to pick: episode j is reset with the seed
    :data:`FRESH_SEED0` + j instead (a new packing placed and settled from the trial seed that
    the reset seed draws), the same episodes every time.

    ``env_kwargs`` go to the environment (e.g. ``sticky_actions``); ``max_episode_steps`` is
    :data:`MAX_EPISODE_STEPS` unless given.
    """
    from .vector_env import CohesiveHopperVectorEnv

    env_kwargs.setdefault("max_episode_steps", MAX_EPISODE_STEPS)
    parts = []
    for lo in range(first_start, first_start + episodes, batch):
        idx = list(range(lo, min(lo + batch, first_start + episodes)))
        envs = CohesiveHopperVectorEnv(
            num_envs=len(idx), task=task, start_split=split, backend=backend, **env_kwargs
        )
        if split == "fresh":
            ev = evaluate(envs, policy, seed=FRESH_SEED0 + lo)
            parts.append(dataclasses.replace(ev, starts=idx))
        else:
            parts.append(evaluate(envs, policy, starts=idx))
        envs.close()
    return Evaluation(
        returns=np.concatenate([p.returns for p in parts]),
        lengths=np.concatenate([p.lengths for p in parts]),
        discharged=np.concatenate([p.discharged for p in parts]),
        terminated=np.concatenate([p.terminated for p in parts]),
        starts=[s for p in parts for s in (p.starts or [])],
    )


def parse_pairs(items: Sequence[str], flag: str) -> dict[str, Any]:
    """``NAME=VALUE`` command-line items (``--env-arg``, ``--scene`` of the examples) as a dict,
    values read as JSON where they parse (numbers, true/false, null, lists), else as text.

    Raises:
        ValueError: for an item without ``=`` or a name, naming ``flag``.
    """
    out: dict[str, Any] = {}
    for kv in items:
        name, sep, value = kv.partition("=")
        if not sep or not name:
            raise ValueError(f"{flag} items must look like NAME=VALUE, got {kv!r}")
        try:
            out[name] = json.loads(value)
        except ValueError:
            out[name] = value
    return out


# -- provenance -------------------------------------------------------------------------------
def _git(*args: str) -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", *args], cwd=here, capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def _version(module: str) -> str | None:
    try:
        mod = __import__(module)
    except ImportError:
        return None
    return str(getattr(mod, "__version__", "unknown"))


def code_version() -> dict[str, Any]:
    """The commit this code is (``None`` outside a git checkout) and whether the tree differs."""
    commit = _git("rev-parse", "HEAD")
    dirty = None
    if commit is not None:
        status = _git("status", "--porcelain", "--untracked-files=no")
        dirty = bool(status)
    return {"commit": commit, "dirty": dirty}


def versions() -> dict[str, str | None]:
    """Versions of what sets the numbers of a run."""
    import cohesive_hopper

    out: dict[str, str | None] = {
        "cohesive_hopper": cohesive_hopper.__version__,
        "python": platform.python_version(),
    }
    for m in ("numpy", "scipy", "numba", "gymnasium", "stable_baselines3", "torch"):
        out[m] = _version(m)
    return out


#: arguments that change no episode's distribution (how it is run, stored, or shown)
NOT_IDENTITY = (
    "num",
    "backend",
    "packing_cache",
    "start_split",
    "obs_type",
    "image_size",
    "color_by",
)


def registered_id(core: Any) -> str | None:
    """The registered id this core was made as, whether by ``gym.make`` or directly: the same
    task, scene, resolved task settings and every other argument, except those that only say
    how an episode is run or shown (:data:`NOT_IDENTITY`: the batch, the backend, the cache, the
    split of the starts, the observation type); ``None`` if no id matches. Every argument is
    recorded beside it (:func:`env_record`)."""
    import inspect

    from . import ENV_IDS
    from . import tasks as task_mod
    from .core import HopperCore
    from .scene import default_params

    given = core.arguments()
    defaults = {k: p.default for k, p in inspect.signature(HopperCore).parameters.items()}
    n = core.params.droplets.n
    for env_id, kw in ENV_IDS.items():
        if kw["task"] != core.task or core.params != kw.get("params", default_params()):
            continue
        registered = {k: v for k, v in kw.items() if k in task_mod.TASK_SETTINGS}
        if dict(core.task_settings) != task_mod.get(core.task).settings(registered, n):
            continue
        keys = set(given) - set(NOT_IDENTITY) - set(task_mod.TASK_SETTINGS) - {"task", "params"}
        if all(given[k] == kw.get(k, defaults.get(k)) for k in keys):
            return env_id
    return None


def env_record(env: Any) -> dict[str, Any]:
    """Everything that defines an environment: the registered id it is (:func:`registered_id`),
    the class, every argument of its core (task settings included), the scene parameters and
    the backend."""
    u = getattr(env, "unwrapped", env)
    core = u.core
    return {
        "id": registered_id(core),
        "class": type(u).__name__,
        "task": core.task,
        "task_settings": dict(core.task_settings),
        "arguments": core.arguments(),
        "params": core.params.to_dict(),
        "backend": core.backend,
    }


def provenance(env: Any, **extra: Any) -> dict[str, Any]:
    """What a stored run records: code version, package versions, the environment, the machine,
    and ``extra`` (e.g. the training seed and hyperparameters)."""
    return {
        "code": code_version(),
        "versions": versions(),
        "env": env_record(env),
        "machine": {
            "system": platform.system(),
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
        },
        **extra,
    }


def provenance_key(prov: dict[str, Any]) -> str:
    """A short hash of the code, the versions and the environment of a provenance record: a
    cache of evaluations keyed by it goes stale when any of them changes."""
    keep = {k: prov[k] for k in ("code", "versions", "env") if k in prov}
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


# -- stored runs ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One stored evaluation.

    Attributes:
        kind: ``"open-loop"``, ``"closed-loop"``, ``"agent"`` or ``"planner"``.
        name: what was evaluated (a controller with its settings, an agent and its seed).
        task: the task.
        variant: the environment variant (``"default"``, ``"sticky"``...).
        split: the split of the starts; starts: the start of each episode.
        returns, lengths: per episode.
        provenance: :func:`provenance` of the environment it ran on.
        extra: anything else (training steps, CPU time, cost per decision...).
    """

    kind: str
    name: str
    task: str
    returns: list[float]
    lengths: list[int]
    starts: list[int]
    provenance: dict[str, Any]
    split: str = "test"
    variant: str = "default"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def ci95(self) -> float:
        return ci95(self.returns)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write as JSON (atomically)."""
        from cohesive_hopper.campaigns.store import atomic_write

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(p, lambda fh: json.dump(asdict(self), fh, indent=1, sort_keys=True))
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Run:
        with open(path) as fh:
            return cls(**json.load(fh))


def run_from(
    ev: Evaluation, kind: str, name: str, task: str, prov: dict[str, Any], **kw: Any
) -> Run:
    """A :class:`Run` of an :class:`Evaluation`."""
    return Run(
        kind=kind,
        name=name,
        task=task,
        returns=[float(x) for x in ev.returns],
        lengths=[int(x) for x in ev.lengths],
        starts=list(ev.starts or []),
        provenance=prov,
        **kw,
    )


def load_runs(folder: str | os.PathLike[str]) -> list[Run]:
    """Every stored run below ``folder`` (``*.json``), sorted by path."""
    return [Run.load(p) for p in sorted(Path(folder).rglob("*.json"))]


# -- the docs tables, from the stored runs ----------------------------------------------------
def _fmt(m: float, h: float) -> str:
    return f"{m:+.3f} +- {h:.3f}" if np.isfinite(h) else f"{m:+.3f}"


def _cost(costs: list[str]) -> str:
    """One cost for the seeds of an agent: ``"8-17 CPU min to train"`` where the seeds' costs are
    numbers with the same unit and differ, the cost itself where they agree, else the first."""
    parts = [c.split(" ", 1) for c in costs]
    if len(parts) > 1 and all(len(q) == 2 and q[0].isdigit() for q in parts):
        if len({q[1] for q in parts}) == 1:
            lo, hi = min(int(q[0]) for q in parts), max(int(q[0]) for q in parts)
            return f"{lo}-{hi} {parts[0][1]}" if lo != hi else costs[0]
    return costs[0] if costs else ""


def _best(runs: list[Run], kinds: tuple[str, ...]) -> Run | None:
    pick = [r for r in runs if r.kind in kinds]
    return max(pick, key=lambda r: r.mean) if pick else None


def _agents(runs: list[Run]) -> dict[str, list[Run]]:
    """Agent runs grouped by name without the seed (``"PPO, 1M steps, seed 0"`` -> ``"PPO,
    1M steps"``), sorted by seed."""
    out: dict[str, list[Run]] = {}
    for r in runs:
        if r.kind in ("agent", "planner"):
            out.setdefault(r.extra.get("group", r.name), []).append(r)
    return {k: sorted(v, key=lambda r: r.extra.get("seed", 0)) for k, v in out.items()}


def render_tables(runs: list[Run]) -> dict[str, str]:
    """The markdown tables of ``docs/environment.md`` from stored runs: ``baselines`` (every
    scripted controller), ``feedback`` (best closed loop against best open loop, paired),
    ``agents`` (agents and planners against the best scripted controller, paired), and
    ``variants`` (the controllers on the registered variants)."""
    tables: dict[str, str] = {}
    default = [r for r in runs if r.variant == "default" and r.split == "test"]
    task_names = list(dict.fromkeys(r.task for r in default))
    rows = [
        "| task | kind | controller (tuned on train starts) | return (95 % CI) | length [steps] |",
        "|---|---|---|---|---|",
    ]
    for t in task_names:
        rs = [r for r in default if r.task == t and r.kind in ("open-loop", "closed-loop")]
        for r in sorted(rs, key=lambda r: (r.kind, -r.mean)):
            rows.append(
                f"| {t} | {r.kind} | {r.name} | {_fmt(r.mean, r.ci95)} | {np.mean(r.lengths):.1f} |"
            )
    tables["baselines"] = "\n".join(rows)
    rows = [
        "| task | best open loop | best closed loop | closed - open (95 %, paired) | "
        "feedback pays |",
        "|---|---|---|---|---|",
    ]
    for t in task_names:
        rs = [r for r in default if r.task == t]
        o, c = _best(rs, ("open-loop",)), _best(rs, ("closed-loop",))
        if o is None or c is None:
            continue
        m, lo, hi = paired_difference(c.returns, o.returns)
        verdict = "yes" if lo > 0 else ("no: open loop is better" if hi < 0 else "not resolved")
        rows.append(
            f"| {t} | {o.name}: {_fmt(o.mean, o.ci95)} | {c.name}: {_fmt(c.mean, c.ci95)} | "
            f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}] | {verdict} |"
        )
    tables["feedback"] = "\n".join(rows)
    rows = [
        "| task | agent | return (95 % CI) | per seed | best scripted | agent - best scripted "
        "(95 %, paired) | cost |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in task_names:
        rs = [r for r in default if r.task == t]
        scripted = _best(rs, ("open-loop", "closed-loop"))
        for group, seeds in _agents([r for r in rs if r.task == t]).items():
            means = np.array([r.mean for r in seeds])
            if len(seeds) > 1:
                ret = f"{_fmt(means.mean(), ci95(means))} over {len(seeds)} seeds"
                per = ", ".join(f"{x:+.3f}" for x in means)
            else:
                ret, per = _fmt(seeds[0].mean, seeds[0].ci95), ""
            diff = ""
            if scripted is not None:
                # the agent's mean over seeds against the controller, start by start
                avg = np.mean([r.returns for r in seeds], axis=0)
                m, lo, hi = paired_difference(avg, scripted.returns)
                diff = f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}]"
            cost = _cost([r.extra.get("cost", "") for r in seeds])
            best = f"{scripted.name}: {scripted.mean:+.3f}" if scripted else ""
            rows.append(f"| {t} | {group} | {ret} | {per} | {best} | {diff} | {cost} |")
    tables["agents"] = "\n".join(rows)
    var = [r for r in runs if r.variant != "default" and r.split == "test"]
    rows = ["| variant | task | controller | return (95 % CI) |", "|---|---|---|---|"]
    for r in sorted(var, key=lambda r: (r.variant, r.task, r.kind, -r.mean)):
        rows.append(f"| {r.variant} | {r.task} | {r.name} | {_fmt(r.mean, r.ci95)} |")
    tables["variants"] = "\n".join(rows)
    return tables


def splice(doc: str, tables: dict[str, str]) -> str:
    """``doc`` with the text between ``<!-- table: NAME -->`` and ``<!-- /table -->`` replaced by
    ``tables[NAME]`` for every marker whose table exists."""
    import re

    def sub(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in tables:
            return m.group(0)
        return f"<!-- table: {name} -->\n{tables[name]}\n<!-- /table -->"

    return re.sub(r"<!-- table: (\w+) -->\n.*?<!-- /table -->", sub, doc, flags=re.S)
