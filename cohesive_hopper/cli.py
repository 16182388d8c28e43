"""Command line: ``cohesive-hopper trial ...`` (the only module that reads argv and prints).

Every user error (a bad option or value, an output that cannot be written, a store that must not
be touched, a step beyond the stability limit) is answered with one line on stderr naming the
parameter, the value and what is allowed, and exit status 2, before any work starts where it can
be known then. Tracebacks are for bugs; ``--debug`` shows them for every error.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections.abc import Sequence
from typing import Any

from . import NumericalInstabilityError, TrialResult, run_trials, trial_seed
from .campaigns.run_config import CLI_NAMES, RunConfig
from .campaigns.store import atomic_write, check_output_file
from .engine.backends import BACKEND_NAMES, resolve_backend
from .engine.protocol import check_runnable
from .model import presets
from .model.checks import InvalidTypeError, check_int, check_seed
from .model.cohesion import delta_over_d

#: errors that are the user's input or environment, answered with one line and status 2
USER_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    InvalidTypeError,
    NumericalInstabilityError,
    OSError,
    ImportError,
)
#: a negative number as an option value (``--phi-c -1e-4``), exponents and inf included;
#: argparse's own pattern (``-1``, ``-.5``) takes ``-1e-4`` for an option and says "expected
#: one argument" instead of letting the value reach its range check
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf(inity)?$", re.I)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (``cohesive-hopper trial: error: ...``, status 2) and
    negative numbers in scientific notation taken as values."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {_one_line(message)}\n")


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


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
    over = {"w_over_d": args.w_over_d, "phi_c": args.phi_c, "g_s": args.g}
    if args.n is not None:
        over["n"] = args.n
    if args.dt is not None:
        over["numerics.dt"] = args.dt
    if args.solver is not None:
        over["solver"] = args.solver
    if args.integrator is not None:
        over["integrator"] = args.integrator
    params = presets.get(args.preset, **over)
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
    from .campaigns.reproduce import reproduce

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
        from .campaigns.reproduce import write_goals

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
    from .campaigns.sweep import run_sweep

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
    from .campaigns.store import ResultStore

    with ResultStore(args.store, readonly=True) as db:  # an export never writes its input
        n = db.export_csv(args.csv)
    print(f"wrote {n} trials to {args.csv}")
    return 0


def _executor_args(p: argparse.ArgumentParser, preset: str | None = "paper") -> None:
    p.add_argument(
        "--backend",
        default="auto",
        choices=BACKEND_NAMES,
        help="engine backend: auto (numba if installed; default), " + ", ".join(BACKEND_NAMES[1:]),
    )
    p.add_argument(
        "--preset",
        default=preset,
        help=f"parameter preset (default: {preset or 'paper; fast for pcn'})",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of a Dask scheduler (default: local process pool)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes of the local pool (default: all cores)"
    )
    p.add_argument("--batch", type=int, default=8, help="trials per task (default 8)")
    p.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--allow-version-mix",
        action="store_true",
        help="add trials to a store holding trials of another code version or model revision "
        "(refused by default: a resume would mix their results)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 1180x740, got {text!r}") from None
    return w, h


def cmd_play(args: argparse.Namespace) -> int:
    """The interactive hopper (``cohesive_hopper.interactive.app``); prints the loop statistics at
    exit."""
    import os

    if args.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
    from .interactive import app

    backend = resolve_backend(args.backend)
    params = app.default_params(
        backend,
        n=args.n,
        w_over_d=args.w_over_d,
        phi_c=args.phi_c,
        dt=args.dt,
        solver=args.solver,
        integrator=args.integrator,
    )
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
    from .campaigns.calibrate import calibrate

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


def build_parser() -> argparse.ArgumentParser:
    ap = ArgumentParser(prog="cohesive-hopper", description=__doc__)
    ap.add_argument("--debug", action="store_true", help="show the traceback of any error")
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("trial", help="run trials of the hopper protocol and print their outcome")
    t.add_argument("--preset", default="paper", help="parameter preset (default: paper)")
    t.add_argument("--w-over-d", type=float, default=3.0, help="opening over diameter w/d")
    t.add_argument("--phi-c", type=float, default=1e-4, help="cohesion strength phi_c")
    t.add_argument("--g", type=float, default=0.01, help="effective gravity g_s")
    t.add_argument("--n", type=int, default=None, help="droplets (default: the preset's)")
    t.add_argument("--dt", type=float, default=None, help="time step in units of t0")
    t.add_argument("--solver", default=None, help="exact, lagged, jacobi or none")
    t.add_argument("--integrator", default=None, help="euler, heun, rk4")
    t.add_argument("--trials", type=int, default=4)
    t.add_argument("--seed", type=int, default=0, help="root seed")
    t.add_argument("--batch", type=int, default=8, help="trials integrated together")
    t.add_argument(
        "--backend",
        default="numpy",
        choices=BACKEND_NAMES,
        help="engine backend (default numpy, the reference; auto: numba if installed)",
    )
    t.add_argument("--json", default=None, help="write the results to this JSON file")
    t.set_defaults(func=cmd_trial)

    r = sub.add_parser(
        "reproduce",
        help="run, fit and report one of the paper's figures (fig2, fig3, supp, all), or P_c(N) "
        "beyond the paper (pcn)",
    )
    r.add_argument("target", choices=("fig2", "fig3", "supp", "all", "pcn"))
    r.add_argument(
        "--trials",
        type=int,
        default=None,
        help="trials per point (default 100 as in the paper, 200 per scan point of pcn; 8 with "
        "--quick)",
    )
    r.add_argument(
        "--sizes",
        default=None,
        help="pcn only: droplet numbers N of the scan, comma-separated (default 95,190,380,760)",
    )
    r.add_argument(
        "--quick",
        action="store_true",
        help="reduced scene (N=16, dt=2 t0, fewer points and trials) finishing in minutes",
    )
    r.add_argument("--out", default="reproduction", help="output folder (default reproduction)")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        help="NAME=VALUE set on the preset for every point (repeatable), e.g. numerics.dt=2.5",
    )
    _executor_args(r, preset=None)
    r.set_defaults(func=cmd_reproduce)

    s = sub.add_parser("sweep", help="run a parameter grid into a result store")
    s.add_argument(
        "--grid",
        action="append",
        required=True,
        help="NAME=V1,V2,... (repeatable; names as in Params.updated)",
    )
    s.add_argument(
        "--set", action="append", default=[], help="NAME=VALUE fixed for every point (repeatable)"
    )
    s.add_argument("--trials", type=int, required=True, help="trials per point")
    s.add_argument("--store", required=True, help="SQLite result file")
    _executor_args(s)
    s.set_defaults(func=cmd_sweep)

    e = sub.add_parser("export", help="export a result store to CSV")
    e.add_argument("store", help="SQLite result file")
    e.add_argument("csv", help="CSV file to write")
    e.set_defaults(func=cmd_export)

    pl = sub.add_parser(
        "play",
        help="the interactive hopper: tilt it and tune cohesion live "
        "(needs pygame: pip install cohesive-hopper[render])",
    )
    pl.add_argument(
        "--backend",
        default="auto",
        choices=BACKEND_NAMES,
        help="engine backend (default auto: numba if installed)",
    )
    pl.add_argument(
        "--n",
        type=int,
        default=None,
        help="droplets (default 50 with numpy, 190 with a compiled backend)",
    )
    pl.add_argument("--w-over-d", type=float, default=3.0, help="opening over diameter w/d")
    pl.add_argument("--phi-c", type=float, default=1e-4, help="cohesion strength phi_c")
    pl.add_argument(
        "--tilt", type=float, default=30.0, help="initial tilt [deg], g_s = g_max sin(tilt)"
    )
    pl.add_argument("--dt", type=float, default=2.0, help="time step in units of t0")
    pl.add_argument("--solver", default="jacobi", help="exact, lagged, jacobi or none")
    pl.add_argument("--integrator", default="rk4", help="euler, heun, rk4")
    pl.add_argument("--speed", type=float, default=500.0, help="target simulated time per second")
    pl.add_argument(
        "--min-fps",
        type=float,
        default=40.0,
        help="frame rate to hold: the physics gets the rest of each frame (0: fixed budget)",
    )
    pl.add_argument(
        "--budget-ms",
        type=float,
        default=18.0,
        help="physics compute per frame [ms] with --min-fps 0 (and at start)",
    )
    pl.add_argument("--seed", type=int, default=0, help="root seed")
    pl.add_argument("--size", type=_size, default=(1180, 740), help="window WxH in pixels")
    pl.add_argument("--fps", type=float, default=60.0, help="frame-rate cap")
    pl.add_argument("--color-by", default="speed", help="speed, cluster or plain")
    pl.add_argument("--out-dir", default=".", help="folder for screenshots and recordings")
    pl.add_argument("--frames", type=int, default=None, help="quit after this many frames")
    pl.add_argument("--screenshot", default=None, help="save the last frame to this PNG")
    pl.add_argument(
        "--until",
        default=None,
        choices=("flowing", "clogged", "empty"),
        help="quit once the hopper reaches this phase (e.g. with --headless --screenshot)",
    )
    pl.add_argument(
        "--headless",
        action="store_true",
        help="no window (SDL dummy video driver), e.g. with --frames",
    )
    pl.set_defaults(func=cmd_play)
    c = sub.add_parser(
        "calibrate", help="fit the depletion range a and kT to Supp. Tables 1 and 2 (resumable)"
    )
    c.add_argument("--out", default="calibration", help="output folder (default calibration)")
    c.add_argument(
        "--a", default=None, help="micelle radii [R], comma-separated (default 0.01,...,0.2)"
    )
    c.add_argument(
        "--kt",
        default="table",
        choices=("table", "free"),
        help="kT from Table 2 at each a (table), or also over F_c factors (free)",
    )
    c.add_argument(
        "--force-factors",
        default="0.55,0.75,1.0",
        help="factors on F_c for --kt free (default 0.55,0.75,1.0)",
    )
    c.add_argument("--trials", type=int, default=None, help="trials per point (default 100)")
    c.add_argument(
        "--quick", action="store_true", help="reduced scene, few trials: not the calibration"
    )
    c.add_argument(
        "--reading", default="equilibrium", choices=("equilibrium", "pulloff"), help="F_c reading"
    )
    c.add_argument("--set", action="append", default=[], help="NAME=VALUE on the preset")
    _executor_args(c, preset="fast")
    c.set_defaults(func=cmd_calibrate)

    for sp in sub.choices.values():  # --debug after the command as well as before it
        sp.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0, or 2 for a user error, one line on
    stderr; 1 for a sweep whose tasks failed for another reason; 130 when interrupted)."""
    raw = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(raw)
    except SystemExit as e:  # --help (0) or a one-line usage error (2)
        return e.code if isinstance(e.code, int) else 0 if e.code is None else 2
    args.raw_argv = raw
    from .campaigns.sweep import SweepError

    try:
        return args.func(args)
    except SweepError as e:
        if args.debug:
            raise
        print(f"cohesive-hopper: error: {_one_line(e)}", file=sys.stderr)
        user = isinstance(e.__cause__, USER_ERRORS)
        if not user:
            print("cohesive-hopper: (run with --debug for the traceback)", file=sys.stderr)
        return 2 if user else 1
    except USER_ERRORS as e:
        if args.debug:
            raise
        print(f"cohesive-hopper: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("cohesive-hopper: interrupted (stored trials are kept)", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
