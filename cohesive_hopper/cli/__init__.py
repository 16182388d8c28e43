"""Command line: ``cohesive-hopper trial ...`` (the only module that reads argv and prints).

Every user error (a bad option or value, an output that cannot be written, a store that must not
be touched, a step beyond the stability limit) is answered with one line on stderr naming the
parameter, the value and what is allowed, and exit status 2, before any work starts where it can
be known then. Tracebacks are for bugs; ``--debug`` shows them for every error.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import Any

from ..engine.backends import BACKEND_NAMES
from ..engine.diagnostics import NumericalInstabilityError
from ..model.checks import InvalidTypeError
from ..model.params import INTEGRATORS
from .commands import (
    cmd_calibrate,
    cmd_export,
    cmd_play,
    cmd_reproduce,
    cmd_sweep,
    cmd_trial,
    reproduce_preset,
)

__all__ = ["ArgumentParser", "build_parser", "main", "reproduce_preset"]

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


def _add_trial(sub: Any) -> None:
    """The ``trial`` command: trials of the protocol, their outcome printed."""
    t = sub.add_parser("trial", help="run trials of the hopper protocol and print their outcome")
    t.add_argument("--preset", default="paper", help="parameter preset (default: paper)")
    t.add_argument("--w-over-d", type=float, default=3.0, help="opening over diameter w/d")
    t.add_argument("--phi-c", type=float, default=None, help="cohesion strength phi_c")
    t.add_argument("--g", type=float, default=0.01, help="effective gravity g_s")
    t.add_argument("--n", type=int, default=None, help="droplets (default: the preset's)")
    t.add_argument("--dt", type=float, default=None, help="time step in units of t0")
    t.add_argument("--solver", default=None, help="exact, lagged, jacobi or none")
    t.add_argument("--integrator", default=None, help=", ".join(INTEGRATORS))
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


def _add_reproduce(sub: Any) -> None:
    """The ``reproduce`` command: one of the paper's figures, or P_c(N)."""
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
        "--sigmoid-trials",
        type=int,
        default=None,
        help="pcn only: trials per sigmoid point outside the scan (default half of --trials)",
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


def _add_store_commands(sub: Any) -> None:
    """The ``sweep`` and ``export`` commands: a grid into a store, a store to CSV."""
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


def _add_play(sub: Any) -> None:
    """The ``play`` command: the interactive hopper."""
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
    # the scene's options default to default_params' (None: not given)
    pl.add_argument("--w-over-d", type=float, default=None, help="opening over diameter w/d")
    pl.add_argument("--phi-c", type=float, default=None, help="cohesion strength phi_c")
    pl.add_argument(
        "--tilt", type=float, default=30.0, help="initial tilt [deg], g_s = g_max sin(tilt)"
    )
    pl.add_argument("--dt", type=float, default=None, help="time step in units of t0")
    pl.add_argument("--solver", default=None, help="exact, lagged, jacobi or none")
    pl.add_argument("--integrator", default=None, help=", ".join(INTEGRATORS))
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


def _add_calibrate(sub: Any) -> None:
    """The ``calibrate`` command: the depletion range a and kT fitted."""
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


def build_parser() -> argparse.ArgumentParser:
    """The command line: trial, reproduce, sweep, export, play and calibrate."""
    ap = ArgumentParser(prog="cohesive-hopper", description=__doc__)
    ap.add_argument("--debug", action="store_true", help="show the traceback of any error")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (_add_trial, _add_reproduce, _add_store_commands, _add_play, _add_calibrate):
        add(sub)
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
    from ..campaigns.sweep import SweepError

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
