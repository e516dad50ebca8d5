"""Every relative link of the README, data/README.md and the docs/ pages points to a file of the repository, and
every ``#anchor`` to a heading of its target, named as GitHub names it. Links to other sites are not fetched."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "data" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"")
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:


def _prose(text: str, code_spans: bool = False):
    """(line number, line) of each line outside fenced code blocks, its inline code spans blanked out unless
    ``code_spans`` (a heading's anchor keeps their text)."""
    fenced = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, line if code_spans else re.sub(r"(`+)(.+?)\1", lambda m: " " * len(m.group(0)), line)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup and punctuation dropped (hyphens and underscores kept), lower case,
    each space a hyphen."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading keeps its text
    text = re.sub(r"<[^>]+>", "", text).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor a page has: its headings' slugs, a repeated one numbered ``-1``, ``-2``, ... as GitHub
    numbers them, and any ``<a name=...>``."""
    found, counts = set(), {}
    text = path.read_text()
    for _, line in _prose(text, code_spans=True):
        match = HEADING.match(line)
        if match:
            base = slug(match.group(2))
            n = counts.get(base, 0)
            counts[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    found.update(HTML_ANCHOR.findall(text))
    return found


def links(path: Path):
    """(line number, target) of each markdown link and link reference of a page, outside code."""
    for number, line in _prose(path.read_text()):
        for target in LINK.findall(line):
            yield number, target
        match = REFERENCE.match(line)
        if match:
            yield number, match.group(1)


def broken_links(pages: list[Path], root: Path) -> list[str]:
    """``page:line: target: what is wrong`` for each relative link to a missing file or a missing heading."""
    problems = []
    for page in pages:
        for number, target in links(page):
            if not target or EXTERNAL.match(target):
                continue
            where = f"{page.relative_to(root)}:{number}: {target}"
            file, _, anchor = target.partition("#")
            linked = (page.parent / file).resolve() if file else page
            if not linked.exists():
                problems.append(f"{where}: no such file")
            elif anchor and linked.suffix == ".md" and anchor not in anchors(linked):
                problems.append(f"{where}: {linked.relative_to(root)} has no heading #{anchor}")
    return problems


def test_every_relative_link_and_anchor_resolves():
    assert len(PAGES) > 3
    assert broken_links(PAGES, ROOT) == []


@pytest.mark.parametrize(("heading", "anchor"), [
    ("Speed (`drive-bench`)", "speed-drive-bench"),
    ("`dad_features`: DAD's per-clip features", "dad_features-dads-per-clip-features"),
    ("The `ccd` and `a3d` layouts and their feature files", "the-ccd-and-a3d-layouts-and-their-feature-files"),
    ("DRIVE+ (the best combination, experiment=drive_plus) against every row (paired bootstrap)",
     "drive-the-best-combination-experimentdrive_plus-against-every-row-paired-bootstrap"),
    ("Scaling out", "scaling-out"),
])
def test_anchors_are_named_as_github_names_them(heading, anchor):
    assert slug(heading) == anchor


def test_a_broken_link_or_anchor_is_reported(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "other.md").write_text("# Other page\n\n## A section\n\n## A section\n")
    page = tmp_path / "README.md"
    page.write_text("# Title\n\n"
                    "[fine](docs/other.md#a-section) [repeated](docs/other.md#a-section-1) [here](#title)\n"
                    "[gone](docs/missing.md) [no heading](docs/other.md#nowhere) [no anchor here](#nowhere)\n"
                    "![figure](docs/missing.png) [site](https://example.org/x#y)\n\n"
                    "```bash\n# a comment, not a heading; [not](a-link.md)\n```\n"
                    "`[code](spans.md)` are not links\n\n[ref]: docs/gone.md\n")
    assert broken_links([page], tmp_path) == [
        "README.md:4: docs/missing.md: no such file",
        "README.md:4: docs/other.md#nowhere: docs/other.md has no heading #nowhere",
        "README.md:4: #nowhere: README.md has no heading #nowhere",
        "README.md:5: docs/missing.png: no such file",
        "README.md:12: docs/gone.md: no such file",
    ]
