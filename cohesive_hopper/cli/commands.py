"""What each subcommand does: ``trial``, ``reproduce``, ``sweep``, ``export``, ``play`` and
``calibrate``, each a function of the parsed options returning the exit status (the grammar and
the error policy are :mod:`cohesive_hopper.cli`'s)."""

from __future__ import annotations

import argparse
import json
import sys
import time

from .. import TrialResult, run_trials, trial_seed
from ..campaigns.run_config import CLI_NAMES, RunConfig
from ..campaigns.store import atomic_write, check_output_file
from ..engine.backends import resolve_backend
from ..engine.protocol import check_runnable
from ..model import presets
from ..model.checks import check_int, check_seed
from ..model.cohesion import delta_over_d


def _progress(total: int, stream=sys.stderr):
    """A progress callback: tqdm if installed, else a plain counter line."""
    try:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="trial", file=stream, leave=False)

        def cb(res: TrialResult) -> None:
            bar.update(1)
            bar.set_postfix(clogs=cb.clogs + res.clogged)
            cb.clogs += res.clogged

        cb.clogs = 0
        cb.close = bar.close
        return cb
    except ImportError:  # pragma: no cover - tqdm is optional
        done = [0]
        t0 = time.perf_counter()

        def cb(res: TrialResult) -> None:
            done[0] += 1
            el = time.perf_counter() - t0
            eta = el / done[0] * (total - done[0])
            print(f"\r{done[0]}/{total} trials, eta {eta:.0f} s", end="", file=stream)

        cb.close = lambda: print(file=stream)
        return cb


def cmd_trial(args: argparse.Namespace) -> int:
    trials = check_int("--trials", args.trials, 1, 1_000_000)
    batch = check_int("--batch", args.batch, 1, 100_000)
    root = check_seed("--seed", args.seed)
    if args.json:  # before any trial runs, so that finished work is never lost to a bad path
        check_output_file(args.json, "--json")
    # the scene as given, the rest the preset's
    over = {"w_over_d": args.w_over_d, "phi_c": args.phi_c, "g_s": args.g, "n": args.n}
    over.update({"numerics.dt": args.dt, "solver": args.solver, "integrator": args.integrator})
    params = presets.get(args.preset, **{k: v for k, v in over.items() if v is not None})
    check_runnable(params)  # before the header: numerics the protocol cannot run are refused
    seeds = [trial_seed(root, i) for i in range(trials)]
    d = delta_over_d(params.interactions, params.gravity.g_s)
    print(
        f"# preset {args.preset}: N={params.droplets.n} w/d={params.hopper.w_over_d} "
        f"phi_c={params.interactions.phi_c} g_s={params.gravity.g_s} delta/d={d:.3f} "
        f"w/delta={params.hopper.w_over_d / d if d > 0 else float('inf'):.3f}"
    )
    print(f"{'trial':>5} {'clogged':>7} {'s':>4} {'left':>4} {'sim_time':>10} {'wall_s':>8}")
    cb = _progress(trials)
    results = []
    try:
        for i, res in enumerate(
            run_trials(params, seeds, batch_size=batch, backend=args.backend, progress=cb)
        ):
            results.append(res)
            print(
                f"{i:>5} {str(res.clogged):>7} {res.avalanche:>4} {res.left:>4} "
                f"{res.settle_time + res.discharge_time:>10.1f} {res.wall_time:>8.2f}"
            )
    finally:
        cb.close()
    n_to = sum(r.status == "timeout" for r in results)
    if n_to:  # a timeout is neither a clog nor an empty hopper: never let it pass unseen
        print(
            f"# {n_to} of {len(results)} trials timed out (max_time "
            f"{params.protocol.max_time:g}): neither clogged nor emptied"
        )
    if args.json:
        doc = {"params": params.to_dict(), "trials": [r.to_dict() for r in results]}
        atomic_write(args.json, lambda fh: json.dump(doc, fh))
    return 0


def reproduce_preset(target: str, preset: str | None) -> str:
    """The preset ``reproduce`` runs: the one given, else the paper's numerics for the paper's
    figures and ``fast`` for ``pcn`` (hundreds of droplets: the paper's RK4 at 0.1 t0 would take
    weeks)."""
    if preset is not None:
        return preset
    return "fast" if target == "pcn" else "paper"


def cmd_reproduce(args: argparse.Namespace) -> int:
    from ..campaigns.reproduce import reproduce

    targets = ("fig2", "fig3", "supp") if args.target == "all" else (args.target,)
    command = "cohesive-hopper " + " ".join(args.raw_argv)
    run = _run_config(args)
    if args.trials is not None:
        check_int("--trials", args.trials, 1, 1_000_000)
    extra: dict[str, object] = {}
    if args.sizes is not None:
        if args.target != "pcn":
            raise ValueError("--sizes belongs to the pcn target only")
        try:
            extra["sizes"] = [int(v) for v in args.sizes.split(",") if v.strip()]
        except ValueError:
            raise ValueError(
                f"--sizes must be comma-separated whole numbers, got {args.sizes!r}"
            ) from None
    if args.sigmoid_trials is not None:
        if args.target != "pcn":
            raise ValueError("--sigmoid-trials belongs to the pcn target only")
        extra["sigmoid_trials"] = check_int("--sigmoid-trials", args.sigmoid_trials, 1, 1_000_000)
    overrides = _parse_set(args.set)
    preset = reproduce_preset(args.target, args.preset)
    for t in targets:
        out = reproduce(
            t,
            args.out,
            trials=args.trials,
            quick=args.quick,
            preset=preset,
            command=command,
            overrides=overrides,
            run=run,
            **extra,
        )
        s = out.summary
        print(
            f"{t}: {s.points} points, ran {s.ran} trials ({s.skipped} stored), "
            f"{out.timeouts} timeouts, {s.wall_time:.0f} s; report {out.report}"
        )
    if args.target == "all" and not args.quick:
        from ..campaigns.reproduce import write_goals

        path, met = write_goals(args.out)
        print(f"goals of the reproduction {'met' if met else 'not met'}: {path}")
    return 0


def _parse_value(text: str) -> object:
    """A grid value: int, float, true/false, none, or the text itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _parse_set(items: list[str]) -> dict[str, object]:
    """``--set NAME=VALUE`` items as a dict of parsed values."""
    out: dict[str, object] = {}
    for kv in items:
        name, sep, value = kv.partition("=")
        if not sep or not name:
            raise ValueError(f"--set items must look like NAME=VALUE; got {kv!r}")
        out[name] = _parse_value(value)
    return out


def _run_config(args: argparse.Namespace, store: str | None = None) -> RunConfig:
    """How the command runs its trials, from the options of ``_executor_args`` (and ``store``):
    checked before any work, its messages naming the options as typed."""
    return RunConfig(
        backend=args.backend,
        scheduler=args.scheduler,
        root_seed=args.seed,
        batch_size=args.batch,
        max_workers=args.workers,
        progress=not args.no_progress,
        store=store,
        allow_version_mix=args.allow_version_mix,
        names=CLI_NAMES,
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..campaigns.sweep import run_sweep

    run = _run_config(args, store=args.store)
    check_int("--trials", args.trials, 1, 1_000_000)
    grid: dict[str, list[object]] = {}
    for item in args.grid:
        name, sep, vals = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--grid items must look like NAME=V1,V2,...; got {item!r}")
        grid[name] = [_parse_value(v) for v in vals.split(",") if v != ""]
    base = presets.get(args.preset)
    if args.set:
        base = base.updated(_parse_set(args.set))
    s = run_sweep(base, grid, args.trials, run=run)
    others = f", {s.by_others} by concurrent sweeps" if s.by_others else ""
    print(
        f"{s.points} points x {args.trials} trials: ran {s.ran} ({s.clogged} clogged, "
        f"{s.timeouts} timeouts), {s.skipped} already stored{others}, {s.wall_time:.1f} s; "
        f"store {s.store}"
    )
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from ..campaigns.store import ResultStore

    with ResultStore(args.store, readonly=True) as db:  # an export never writes its input
        n = db.export_csv(args.csv)
    print(f"wrote {n} trials to {args.csv}")
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    """The interactive hopper (``cohesive_hopper.interactive.app``); prints the loop statistics at
    exit."""
    import os

    if args.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
    from ..interactive import app

    backend = resolve_backend(args.backend)
    scene = {"n": args.n, "w_over_d": args.w_over_d, "phi_c": args.phi_c, "dt": args.dt}
    scene.update(solver=args.solver, integrator=args.integrator)
    # options not given take default_params' defaults (n: by backend)
    params = app.default_params(backend, **{k: v for k, v in scene.items() if v is not None})
    session_kw = {
        "params": params,
        "backend": backend,
        "seed": args.seed,
        "tilt_deg": args.tilt,
        "speed": args.speed,
        "budget": args.budget_ms / 1e3,
    }
    try:
        stats = app.play(
            session_kw,
            size=args.size,
            fps=args.fps,
            min_fps=args.min_fps if args.min_fps > 0 else None,
            out_dir=args.out_dir,
            max_frames=args.frames,
            screenshot=args.screenshot,
            color_by=args.color_by,
            until=args.until,
        )
    except ImportError as e:
        print(f"cohesive-hopper: error: {e}", file=sys.stderr)
        return 1
    print(
        f"# {stats['backend']} N={stats['n']}: {stats['frames']} frames in "
        f"{stats['wall_s']:.1f} s ({stats['fps']:.1f} frames/s, "
        f"{stats['sim_time_per_s']:.0f} simulated time/s), start-up {stats['startup_s']:.2f} s"
    )
    if args.screenshot:
        print(f"# screenshot: {args.screenshot}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit a and kT to Supp. Tables 1 and 2 (``cohesive_hopper.campaigns.calibrate``); resumable."""
    from ..campaigns.calibrate import calibrate

    run = _run_config(args)

    def floats(text: str | None, what: str) -> list[float] | None:
        if text is None:
            return None
        try:
            return [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise ValueError(f"{what} must be comma-separated numbers, got {text!r}") from None

    out = calibrate(
        args.out,
        a_values=floats(args.a, "--a"),
        kt=args.kt,
        force_factors=floats(args.force_factors, "--force-factors") or (),
        trials=args.trials,
        quick=args.quick,
        preset=args.preset,
        reading=args.reading,
        command="cohesive-hopper " + " ".join(args.raw_argv),
        overrides=_parse_set(args.set),
        run=run,
    )
    s = out.summary
    e = out.a
    est = (
        f"a = {e.value:.4g} (-{e.err_lo:.2g} / +{e.err_hi:.2g})"
        if e.bracketed
        else f"a not bracketed ({e.note}), best grid point {e.value:.4g}"
    )
    print(
        f"calibrate{' (QUICK: not the calibration)' if args.quick else ''}: {s.points} points, "
        f"ran {s.ran} trials ({s.skipped} stored), {s.wall_time:.0f} s; {est}; report {out.report}"
    )
    return 0
