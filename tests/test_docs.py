"""The README and docs/: size, the two set-up commands, and links that resolve.

The README is what a new user meets first, so it stays short, its two set-up commands stay
exactly what CI runs, and every relative link in it and in ``docs/`` points at a file (and a
heading) that exists.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

pytestmark = pytest.mark.skipif(not README.is_file(), reason="not a source checkout")

SETUP_COMMANDS = (
    "pip install -e . && plan-from-image examples/demo_frame.png"
    " --camera examples/demo_camera.yaml",
    'pip install -e ".[test]" && pytest',
)
README_MAX_BYTES = 12 * 1024
IMAGE_MAX_BYTES = 300 * 1024

_FENCE = re.compile(r"^```")
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _documents() -> list[Path]:
    """README.md, CHANGELOG.md and every Markdown file under docs/."""
    docs = sorted((ROOT / "docs").rglob("*.md"))
    return [README, *([ROOT / "CHANGELOG.md"] if (ROOT / "CHANGELOG.md").is_file() else []), *docs]


def _prose_lines(text: str) -> list[str]:
    """The lines of a Markdown text outside fenced code blocks."""
    lines: list[str] = []
    fenced = False
    for line in text.splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def _fenced_blocks(text: str) -> list[str]:
    """The contents of the fenced code blocks, each stripped."""
    blocks: list[str] = []
    current: list[str] = []
    fenced = False
    for line in text.splitlines():
        if _FENCE.match(line.strip()):
            if fenced:
                blocks.append("\n".join(current).strip())
                current = []
            fenced = not fenced
        elif fenced:
            current.append(line)
    return blocks


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text
    text = re.sub(r"[^\w\- ]", "", text.lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file, duplicates numbered as GitHub does."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for line in _prose_lines(path.read_text(encoding="utf-8")):
        m = _HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def relative_links(path: Path) -> list[str]:
    """The link targets of a Markdown file that point inside the repository."""
    targets: list[str] = []
    for line in _prose_lines(path.read_text(encoding="utf-8")):
        line = re.sub(r"`[^`]*`", "", line)  # inline code is not a link
        for target in _LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
                continue
            targets.append(target)
    return targets


def test_slug_follows_github() -> None:
    assert slug("Oracle perception, CamVid val") == "oracle-perception-camvid-val"
    assert slug("The first ablation at equal budgets (gray, 96×192)") == (
        "the-first-ablation-at-equal-budgets-gray-96192"
    )
    assert slug("Where the grid errors are: `near_missed` and `far_lethal` by class") == (
        "where-the-grid-errors-are-near_missed-and-far_lethal-by-class"
    )


def test_readme_is_at_most_12_kb() -> None:
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes, more than {README_MAX_BYTES}"


@pytest.mark.parametrize("command", SETUP_COMMANDS)
def test_readme_has_each_setup_command_in_its_own_fenced_block(command: str) -> None:
    blocks = _fenced_blocks(README.read_text(encoding="utf-8"))
    assert command in blocks, f"no fenced block of exactly {command!r} in README.md"


def test_readme_shows_a_picture_that_exists_and_is_small() -> None:
    text = README.read_text(encoding="utf-8")
    pictures = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", text)
    assert pictures, "README.md shows no picture"
    for picture in pictures:
        path = ROOT / picture
        assert path.is_file(), picture
        assert path.stat().st_size <= IMAGE_MAX_BYTES, f"{picture} is over 300 KB"


@pytest.mark.parametrize("doc", _documents(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc: Path) -> None:
    broken: list[str] = []
    for target in relative_links(doc):
        file_part, _, anchor = target.partition("#")
        path = (doc.parent / file_part).resolve() if file_part else doc
        if not path.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{doc.relative_to(ROOT)}: " + ", ".join(broken)


def test_the_link_check_finds_a_broken_link(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    (tmp_path / "other.md").write_text("# A heading\n", encoding="utf-8")
    page.write_text(
        "# Title\n[ok](other.md#a-heading) [gone](missing.md) [web](https://x.org)\n"
        "```\n[in code](nowhere.md)\n```\n`[inline](nowhere.md)` [bad anchor](other.md#b)\n",
        encoding="utf-8",
    )
    assert relative_links(page) == ["other.md#a-heading", "missing.md", "other.md#b"]
    assert anchors(tmp_path / "other.md") == {"a-heading"}
