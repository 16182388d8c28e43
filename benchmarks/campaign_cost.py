"""Where the wall time of the full fig2 + fig3 campaign goes, from a stratified sample of it.

    python benchmarks/campaign_cost.py --sample 2 --out benchmarks/results/campaign_cost.txt

The campaign is ``cohesive-hopper reproduce fig2`` and ``fig3`` with ``--preset fast --trials
100`` on numba: 63 points, 6,300 trials (fig2's 19 points and fig3's 48, four of them shared).
Running it takes an hour of both cores; this script runs the first ``--sample`` trials of every
point instead (the same seeds, in the campaign's batches of 8 where a point's sample fills one),
through the campaign's own path: ``run_sweep`` into a fresh store, on an executor that runs each
task in this process, under ``cProfile``, numba on one thread as each of the campaign's two
worker processes runs. It reports the CPU time of each part (the compiled kernel, the Python
around each chunk of steps, placement, the store), and of settling alone (the same seeds run to
the opening, ``protocol.settled_piles``), and projects the campaign: each point's mean CPU per
trial x 100 trials, summed, over 2 workers. The projection's main uncertainty is the sample: a
point's trials differ by their discharge (a clog stops the trial early).

    python benchmarks/campaign_cost.py --store OUT/results.sqlite --wall SECONDS

reads a finished campaign's store instead (nothing is run): its droplet-steps (settling: N x the
settle steps; discharge: the steps x the mean number of droplets not yet exited, from the exit
times), the sum of the trials' own wall times per droplet-step, and, given the campaign's
``--wall`` time, the cost per droplet-step that a 20-minute campaign on ``--workers`` workers
would need.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import tempfile
import time
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from cohesive_hopper.campaigns.reproduce.points import plan  # noqa: E402
from cohesive_hopper.campaigns.run_config import RunConfig  # noqa: E402
from cohesive_hopper.campaigns.store import ResultStore  # noqa: E402
from cohesive_hopper.campaigns.sweep import expand_grid, run_sweep, sweep_seed  # noqa: E402
from cohesive_hopper.engine import protocol  # noqa: E402
from cohesive_hopper.engine.backends import make_simulator  # noqa: E402


class InlineExecutor(Executor):
    """Runs each task at submit, in this process (so one profile sees everything)."""

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future:
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # the sweep reports a failed task itself
            f.set_exception(e)
        return f


def campaign_points(trials: int) -> tuple[Any, list[dict[str, Any]]]:
    """The base parameters and the distinct points of fig2 + fig3 (``fast``)."""
    p2, p3 = plan("fig2", trials, preset="fast"), plan("fig3", trials, preset="fast")
    assert p2.base == p3.base
    seen: dict[str, dict[str, Any]] = {}
    for pt in p2.points + p3.points:
        seen.setdefault(repr(sorted(pt.items())), pt)
    return p2.base, list(seen.values())


def cumulative(stats: pstats.Stats, *names: str) -> float:
    """Cumulative seconds of the functions whose name ends with one of ``names``."""
    total = 0.0
    for (file, _line, func), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():
        label = f"{Path(file).name}:{func}"
        if any(label.endswith(n) for n in names):
            total += ct
    return total


def droplet_steps(store: Path) -> tuple[int, float, float, float]:
    """(trials, settling droplet-steps, discharge droplet-steps, summed trial wall time [s]) of
    a stored campaign. A droplet counts in a discharge step until its exit time (the few steps
    it takes to leave the channel below are not counted, so the discharge figure is a floor)."""
    n = 0
    settle = discharge = wall = 0.0
    with ResultStore(store, readonly=True) as db:
        for t in db.trials():
            r, size = t.result, t.params["droplets"]["n"]
            span = r.discharge_time
            gone = float(np.clip(span - r.exit_times, 0.0, None).sum()) / span if span > 0 else 0.0
            settle += r.settle_steps * size
            discharge += r.discharge_steps * (size - gone)
            wall += r.wall_time
            n += 1
    return n, settle, discharge, wall


def report_store(store: Path, wall: float | None, workers: int) -> list[str]:
    """The lines of the ``--store`` report."""
    n, settle, discharge, trial_wall = droplet_steps(store)
    total = settle + discharge
    lines = [
        f"# stored campaign {store}: {n} trials",
        f"droplet-steps: settling {settle:.3e}, discharge {discharge:.3e}, total {total:.3e}",
        f"trials' own wall time: {trial_wall:.0f} s = {trial_wall / total * 1e9:.1f} ns per "
        "droplet-step",
    ]
    if wall is not None:
        lines.append(
            f"campaign wall time {wall:.0f} s on {workers} workers: "
            f"{wall * workers / total * 1e9:.1f} ns per droplet-step per worker, all in; "
            f"20 minutes needs {1200 * workers / total * 1e9:.1f}"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=2, help="trials per point (the first ones)")
    ap.add_argument("--workers", type=int, default=2, help="workers of the projected campaign")
    ap.add_argument("--points", type=int, default=None, help="only the first K points (a check)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--store", type=Path, default=None, help="a finished campaign's store")
    ap.add_argument("--wall", type=float, default=None, help="its wall time [s] (with --store)")
    a = ap.parse_args()
    if a.store is not None and not a.store.is_file():
        ap.error(f"--store: {a.store} is not a file (a finished campaign's results.sqlite)")
    if a.wall is not None and (a.store is None or not a.wall > 0):
        ap.error(f"--wall must be a wall time > 0 [s], given with --store; got {a.wall}")
    lines = report_store(a.store, a.wall, a.workers) if a.store is not None else report_sample(a)
    text = "\n".join(lines)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


def report_sample(a: argparse.Namespace) -> list[str]:
    """The lines of the ``--sample`` report: the first ``a.sample`` trials of every point run
    under the profiler, and the projected campaign."""
    base, points = campaign_points(100)
    points = points[: a.points]
    lines = [f"# campaign cost: {len(points)} points x 100 trials, sample {a.sample} per point"]
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "sample.sqlite"
        run = RunConfig(backend="numba", executor=InlineExecutor(), progress=False, store=store)
        # compile first (the campaign's workers compile once each; not counted)
        run_sweep(
            base,
            points[:1],
            1,
            run=RunConfig(
                backend="numba",
                executor=InlineExecutor(),
                progress=False,
                store=Path(tmp) / "w.sqlite",
            ),
        )
        prof = cProfile.Profile(time.process_time)  # CPU time: the machine may be shared
        cpu0, wall0 = time.process_time(), time.perf_counter()
        per_point = []
        for pt in points:  # one sweep per point, so each point's CPU time is its own
            c0 = time.process_time()
            prof.enable()
            run_sweep(base, [pt], a.sample, run=run)
            prof.disable()
            per_point.append(time.process_time() - c0)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        with ResultStore(store, readonly=True) as db:
            n = sum(len(list(db.trials(p.key, "numba"))) for p in expand_grid(base, points))
    st = pstats.Stats(prof)
    kernel = cumulative(st, ":advance")
    init = cumulative(st, ":init")
    update = cumulative(st, "protocol.py:update")
    batch = cumulative(st, "protocol.py:run_batch_on")
    store_t = cumulative(
        st,
        "results.py:add",
        "results.py:add_many",
        "claims.py:claim",
        "claims.py:release",
        "claims.py:renew",
    )
    # settling alone, the same seeds and batches
    t0 = time.process_time()
    for pt in expand_grid(base, points):
        sim = make_simulator(pt.params, "numba")
        seeds = [sweep_seed(0, pt.key, i) for i in range(a.sample)]
        protocol.settled_piles(sim, seeds)
    settle = time.process_time() - t0
    lines += [
        f"sample: {n} trials, {cpu:.1f} CPU s, {wall:.1f} s wall ({cpu / n:.2f} CPU s per trial)",
        f"  compiled kernel (sim.advance): {kernel:.1f} s ({kernel / cpu:.0%})",
        f"  of which settling (the same seeds run to the opening): {settle:.1f} s"
        f" ({settle / cpu:.0%}); discharge {kernel + init - settle:.1f} s",
        f"  Python per chunk (protocol.update and the loop around the kernel): "
        f"{batch - kernel - init:.1f} s ({(batch - kernel - init) / cpu:.0%}),"
        f" update alone {update:.1f} s",
        f"  placement and set-up (sim.init): {init:.1f} s ({init / cpu:.0%})",
        f"  the store (writes, claims): {store_t:.1f} s ({store_t / cpu:.0%})",
        f"  everything else (sweep, seeds, serialising): {cpu - batch - store_t:.1f} s",
    ]
    # each point's CPU per trial x 100 trials
    total = sum(100 * c / a.sample for c in per_point)
    lines += [
        f"projected campaign: {total:.0f} CPU s = {total / a.workers / 60:.1f} min on "
        f"{a.workers} workers (perfect split; the paper's 6,300 trials at 100 per point)",
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end",
    ]
    return lines


if __name__ == "__main__":
    main()
