"""Every subpackage is installed: pyproject lists the packages explicitly (envs/ is renamed)."""

from __future__ import annotations

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.skipif(sys.version_info < (3, 11), reason="tomllib is new in Python 3.11")
def test_every_subpackage_is_listed():
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "cohesive_hopper").rglob("__init__.py")
    }
    found.add("cohesive_hopper_envs")
    assert found == listed
    assert cfg["package-dir"]["cohesive_hopper_envs"] == "envs"
