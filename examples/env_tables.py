"""Rebuild every baseline and agent table of docs/environment.md from the stored runs.

Usage::

    python examples/env_tables.py                 # rewrite the tables in place
    python examples/env_tables.py --check         # exit 1 if a table differs from its rebuild

The runs are the JSON files of ``studies/env/runs`` (:class:`cohesive_hopper_envs.evaluation.Run`,
written by ``examples/baselines.py``, ``examples/train_agents.py`` and ``examples/plan_cem.py``);
each table sits between ``<!-- table: NAME -->`` and ``<!-- /table -->`` in the document
(:func:`cohesive_hopper_envs.evaluation.render_tables`). ``tests/test_env_tables.py`` fails when
the document differs from the rebuild.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cohesive_hopper_envs import evaluation

ROOT = Path(__file__).resolve().parents[1]


def rebuilt(doc: Path, runs: Path) -> tuple[str, str]:
    """(the document as it is, the document with its tables rebuilt)."""
    text = doc.read_text()
    return text, evaluation.splice(text, evaluation.render_tables(evaluation.load_runs(runs)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", default=str(ROOT / "docs" / "environment.md"))
    ap.add_argument("--runs", default=str(ROOT / "studies" / "env" / "runs"))
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    a = ap.parse_args(argv)
    old, new = rebuilt(Path(a.doc), Path(a.runs))
    if a.check:
        if old != new:
            print(f"{a.doc}: tables differ from their rebuild from {a.runs}", file=sys.stderr)
            return 1
        print(f"{a.doc}: tables match the stored runs")
        return 0
    if old != new:
        Path(a.doc).write_text(new)
        print(f"rewrote the tables of {a.doc}")
    else:
        print(f"{a.doc}: already up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
