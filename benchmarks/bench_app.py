"""Interactive-hopper benchmarks, headless (SDL dummy video driver): start-up and frame rate.

    python benchmarks/bench_app.py                    # auto backend (numba if available), N = 190
    python benchmarks/bench_app.py --backend numpy --n 50 --seconds 5

Start-up is measured in a fresh interpreter, from its first line to the first frame drawn
(imports, numba's compiled-code cache or compilation, packing, warm-up step, window). Frame rates
are measured while the hopper discharges (the packing is first fast-forwarded through settling):

* ``target``: physics at the default target speed (500 time units per second);
* ``max``: physics as fast as the frame budget allows (speed 1e6, so every frame spends its
  whole budget on steps; the window sizes the budget to hold 40 frames per second);
* ``paused``: drawing only.

The frame-rate cap is lifted (the program itself caps at 60). Absolute numbers vary on a shared
machine; compare figures from one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

STARTUP_CHILD = """
import time
t0 = time.perf_counter()
import os
os.environ["SDL_VIDEODRIVER"] = "dummy"
from cohesive_hopper import resolve_backend
from cohesive_hopper.interactive.app import HopperApp
from cohesive_hopper.interactive.session import default_params
t_import = time.perf_counter()
backend = resolve_backend({backend!r})
app = HopperApp(params=default_params(backend, n={n}), backend=backend, seed=0)
t_build = time.perf_counter()
app.step_frame(1 / 60)
t_frame = time.perf_counter()
app.close()
print(repr((t_import - t0, t_build - t_import, t_frame - t_build, backend)))
"""


def startup(backend: str, n: int) -> dict:
    """Start-up of a fresh interpreter to the first frame [s], and its parts."""
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", STARTUP_CHILD.format(backend=backend, n=n)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    total = time.perf_counter() - t
    imp, build, frame, used = eval(out.strip().splitlines()[-1])  # noqa: S307 - our own output
    return {
        "backend": used,
        "total_s": round(total, 3),
        "import_s": round(imp, 3),
        "session_and_window_s": round(build, 3),
        "first_frame_s": round(frame, 3),
    }


def frame_rates(backend: str, n: int, seconds: float) -> list[dict]:
    """Frames per second and simulated time per second in the three modes (see module doc)."""
    from cohesive_hopper import resolve_backend
    from cohesive_hopper.interactive.app import HopperApp
    from cohesive_hopper.interactive.session import SETTLING, default_params

    backend = resolve_backend(backend)
    app = HopperApp(params=default_params(backend, n=n), backend=backend, seed=0)
    s = app.session
    # fast-forward through settling (drawing nothing) so the frames below show the discharge
    s.set_speed(1e6)
    s.budget = 0.5
    t = time.perf_counter()
    while s.phase == SETTLING and time.perf_counter() - t < 120:
        s.update(0.1)
    rows = []
    for mode, speed, paused in (
        ("target", 500.0, False),
        ("max", 1e6, False),
        ("paused", 500.0, True),
    ):
        s.set_speed(speed)
        s.paused = paused
        t0, sim0, steps = time.perf_counter(), s.sim_time, 0
        frames = 0
        while time.perf_counter() - t0 < seconds:
            real_dt = app.clock.tick() / 1000.0  # no cap, no sleep
            app.step_frame(real_dt)
            frames += 1
        wall = time.perf_counter() - t0
        steps = round((s.sim_time - sim0) / s.dt)
        rows.append(
            {
                "mode": mode,
                "backend": backend,
                "n": s.n,
                "phase_at_end": s.phase_name,
                "frames": frames,
                "fps": round(frames / wall, 1),
                "sim_time_per_s": round((s.sim_time - sim0) / wall, 1),
                "steps_per_frame": round(steps / max(frames, 1), 1),
                "us_per_step": round(1e6 * s._step_cost, 1),
            }
        )
    app.close()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--n", type=int, default=190)
    ap.add_argument("--seconds", type=float, default=5.0, help="wall seconds per mode")
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args()
    info = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    print(f"# {info}")
    st = [startup(args.backend, args.n) for _ in range(2)]  # the second one hits numba's cache
    for i, row in enumerate(st):
        print(f"start-up run {i + 1}: {row}")
    rows = frame_rates(args.backend, args.n, args.seconds)
    print(
        f"{'mode':>7} {'backend':>7} {'N':>4} {'fps':>7} {'sim t/s':>9} {'steps/frame':>11} "
        f"{'us/step':>8} {'phase':>9}"
    )
    for r in rows:
        print(
            f"{r['mode']:>7} {r['backend']:>7} {r['n']:>4} {r['fps']:>7} "
            f"{r['sim_time_per_s']:>9} {r['steps_per_frame']:>11} {r['us_per_step']:>8} "
            f"{r['phase_at_end']:>9}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"info": info, "startup": st, "frames": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
