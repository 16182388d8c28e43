"""The documentation holds together: a short README with its two set-up commands, and every
relative link of README.md and docs/*.md pointing at a file that exists and, with ``#anchor``, at a
heading of that file (GitHub's anchor rules)."""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted([README, *(ROOT / "docs").glob("*.md")])
MAX_README_LINES = 150

_FENCE = re.compile(r"^(```|~~~)")
_INLINE_CODE = re.compile(r"(`+)(.+?)\1")
# [text](target) and ![alt](target), with an optional "title"; text without nested brackets
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            out.append(line)
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text lower-cased, punctuation other than ``-``
    and ``_`` dropped, each space a hyphen."""
    text = _INLINE_CODE.sub(lambda m: m.group(2), heading)
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link renders as its text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.replace("*", "")
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: pathlib.Path) -> set[str]:
    """Every heading anchor of a markdown file; repeated headings get -1, -2, ... as on GitHub."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose_lines(path.read_text()):
        m = _HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: pathlib.Path) -> list[str]:
    """The link targets of a markdown file, outside code blocks and code spans."""
    out = []
    for line in _prose_lines(path.read_text()):
        out.extend(_LINK.findall(_INLINE_CODE.sub("", line)))
    return out


def broken_links(path: pathlib.Path) -> list[str]:
    """The relative links of ``path`` whose file, or heading, does not exist."""
    bad = []
    for target in links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto: ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            bad.append(f"{target}: no file {dest}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.name}")
    return bad


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES})"


def test_readme_setup_has_exactly_two_commands():
    text = README.read_text()
    m = re.search(r"^## Setup\s*$(.*?)(?=^## )", text, re.M | re.S)
    assert m, "README.md has no '## Setup' section"
    blocks = re.findall(r"^```[a-z]*\n(.*?)^```", m.group(1), re.M | re.S)
    commands = [
        line
        for block in blocks
        for line in block.splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert len(commands) == 2, commands


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    assert not broken_links(path), "\n".join(broken_links(path))


def test_slugs_follow_githubs_rules():
    assert slug("P_c(N): Eq. 6 beyond N = 190") == "p_cn-eq-6-beyond-n--190"
    assert slug("The paper's numbers against each other") == "the-papers-numbers-against-each-other"
    assert slug("Fig. 2: P_c against g_s") == "fig-2-p_c-against-g_s"
    assert slug("The interactive hopper: `cohesive-hopper play`") == (
        "the-interactive-hopper-cohesive-hopper-play"
    )


def test_a_broken_link_or_anchor_is_found(tmp_path):
    (tmp_path / "other.md").write_text("# Other\n\n## A section\n\n## A section\n")
    page = tmp_path / "page.md"
    page.write_text(
        "# Page\n\n"
        "[fine](other.md#a-section) [repeated](other.md#a-section-1) [here](#page)\n"
        "[no file](missing.md) ![no picture](img/none.png) [no heading](other.md#nowhere)\n"
        "[no local heading](#elsewhere) [web](https://example.org/x.md)\n"
        "`[in code](missing-too.md)`\n\n"
        "```\n[in a block](missing-three.md)\n```\n"
    )
    bad = broken_links(page)
    assert [b.split(":")[0] for b in bad] == [
        "missing.md",
        "img/none.png",
        "other.md#nowhere",
        "#elsewhere",
    ]
