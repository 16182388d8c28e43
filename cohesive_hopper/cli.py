"""Command line: ``cohesive-hopper trial ...`` (the only module that reads argv and prints)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

from . import presets
from .cohesion import delta_over_d
from .engine import TrialResult, run_trials, trial_seed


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
    if args.trials < 1:
        raise ValueError(f"--trials must be >= 1, got {args.trials}")
    seeds = [trial_seed(args.seed, i) for i in range(args.trials)]
    d = delta_over_d(params.interactions, params.gravity.g_s)
    print(
        f"# preset {args.preset}: N={params.droplets.n} w/d={params.hopper.w_over_d} "
        f"phi_c={params.interactions.phi_c} g_s={params.gravity.g_s} delta/d={d:.3f} "
        f"w/delta={params.hopper.w_over_d / d:.3f}"
    )
    print(f"{'trial':>5} {'clogged':>7} {'s':>4} {'left':>4} {'sim_time':>10} {'wall_s':>8}")
    cb = _progress(args.trials)
    results = []
    try:
        for i, res in enumerate(
            run_trials(params, seeds, batch_size=args.batch, backend=args.backend, progress=cb)
        ):
            results.append(res)
            print(
                f"{i:>5} {str(res.clogged):>7} {res.avalanche:>4} {res.left:>4} "
                f"{res.settle_time + res.discharge_time:>10.1f} {res.wall_time:>8.2f}"
            )
    finally:
        cb.close()
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"params": params.to_dict(), "trials": [r.to_dict() for r in results]}, fh)
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="cohesive-hopper", description=__doc__)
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
    t.add_argument("--backend", default="numpy")
    t.add_argument("--json", default=None, help="write the results to this JSON file")
    t.set_defaults(func=cmd_trial)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"cohesive-hopper: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
