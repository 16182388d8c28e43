"""Paired statistics of the earlier comparison runs, whose settings shared their seeds.

    python studies/numerics/atlas_legacy.py [--out benchmarks/results]

``studies/numerics/results/reduced.jsonl`` and ``full.jsonl`` (written by
``studies/numerics/reduced_campaign.py``) hold settings run on the seeds trial_seed(2024, i) of the
same indices i: ``paper``, ``paper_early``, Euler + jacobi (3) at 3.5 t0 (= ``fast``) and 4.0 t0
on the reduced scene (200 each), ``paper_early`` and Euler + jacobi at 2.5, 3.5 and 4.0 t0 at the
full standard point (N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01; 100-200 each). The docs compared
them as independent samples; here they are compared pair by pair. Settings run on other roots
(heun_lagged_1: 3030, euler_jacobi_2.5 reduced: 4040) are independent of the reference and are
shown as the control: their discordance should be the chance level 2 P (1 - P). Writes
``atlas_legacy.txt``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cohesive_hopper.analysis import (  # noqa: E402
    detectable_difference_independent,
    detectable_difference_paired,
    detectable_mean_difference,
    paired_binary,
    paired_real,
)

RESULTS = Path(__file__).resolve().parent / "results"


def _load(path: Path) -> dict[tuple[str, int], dict[int, dict]]:
    out: dict[tuple[str, int], dict[int, dict]] = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        if "result" in r:
            out.setdefault((r["setting"], r["root"]), {})[r["index"]] = r["result"]
    return out


def compare(ref: dict[int, dict], other: dict[int, dict]) -> str:
    """One line of paired statistics of ``other`` against ``ref`` on their common indices."""
    idx = sorted(set(ref) & set(other))
    a = np.array([ref[i]["clogged"] for i in idx], float)
    b = np.array([other[i]["clogged"] for i in idx], float)
    pb = paired_binary(a, b)
    s = paired_real(
        np.array([ref[i]["avalanche"] for i in idx], float),
        np.array([other[i]["avalanche"] for i in idx], float),
    )
    n = len(idx)
    p = 0.5 * (a.mean() + b.mean())
    chance = 2 * p * (1 - p)
    # a trial that clogs before its first exit has no first exit time
    both = [i for i in idx if ref[i]["exit_times"] and other[i]["exit_times"]]
    first = paired_real(
        np.array([ref[i]["exit_times"][0] for i in both]),
        np.array([other[i]["exit_times"][0] for i in both]),
    )
    dd_p = detectable_difference_paired(n, pb.discordant.value)
    dd_i = detectable_difference_independent(n, p)
    ds_p = detectable_mean_difference(n, s.sd_difference)
    ds_i = detectable_mean_difference(n, float(np.hypot(s.sd_a, s.sd_b)))
    d = pb.discordant
    df = pb.difference
    return (
        f"{n:4d} {a.mean():5.3f} {b.mean():5.3f}  {d.value:.3f} [{d.lo:.3f}, {d.hi:.3f}] "
        f"(chance {chance:.3f})  {df.value:+.3f} [{df.lo:+.3f}, {df.hi:+.3f}] p={pb.p_value:.2f}  "
        f"{s.abs_difference.value:6.2f} corr(s) {s.correlation:+.2f}  first exit corr "
        f"{first.correlation:+.2f}  dd(P_c) {dd_p:.3f} / {dd_i:.3f}  "
        f"dd(<s>) {ds_p:.2f} / {ds_i:.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(RESULTS))
    a = ap.parse_args()
    lines = [
        "paired statistics of the earlier runs on shared seeds (95 % intervals): n, P_c(ref), "
        "P_c, discordant fraction (chance level 2P(1-P) for independent outcomes), "
        "dP_c with McNemar p, mean |ds|, correlation of s and of the first exit time, "
        "detectable dP_c and d<s> (5 %, 80 % power) paired / independent",
    ]
    for name, ref_name, others in (
        (
            "reduced",
            "paper",
            (
                "paper_early",
                "euler_jacobi_3.5",
                "euler_jacobi_4.0",
                "heun_lagged_1",
                "euler_jacobi_2.5",
            ),
        ),
        ("full", "paper_early", ("euler_jacobi_2.5", "euler_jacobi_3.5", "euler_jacobi_4.0")),
    ):
        data = _load(RESULTS / f"{name}.jsonl")
        ref = data[(ref_name, 2024)]
        lines.append("")
        lines.append(f"{name} scene, reference {ref_name} (root 2024)")
        for o in others:
            for (setting, root), d in sorted(data.items()):
                if setting == o:
                    tag = "" if root == 2024 else f" (root {root}: independent seeds, control)"
                    lines.append(f"  {o:18s}{tag}")
                    lines.append("    " + compare(ref, d))
    text = "\n".join(lines) + "\n"
    Path(a.out, "atlas_legacy.txt").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
